"""The sweep's results file: ``DIR/results.sqlite``, one row per (case, controller).

The file (stdlib :mod:`sqlite3`, write-ahead log) holds a ``meta`` table (what
made it: ``format``, suite, n, seed, the elbowroom version, when it was created,
the controllers that could not run) and a ``runs`` table: per (case id,
controller) the case's family, robot, label and scenario digest, the outcome,
the sweep's verdict, the headline metrics as columns and the full metrics as
JSON. Each row is written in its own transaction as its run finishes, so a sweep
killed part-way keeps every finished run and ``--resume`` continues it.

A file that is not one of ours (no ``meta`` table, another format, not SQLite at
all) or that belongs to another suite, n or seed is an
:class:`~elbowroom.errors.InputError` naming it; nothing in it is changed.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import sqlite3
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from elbowroom.errors import InputError

__all__ = [
    "FORMAT",
    "METRIC_COLUMNS",
    "RESULTS_FILE",
    "WALL_CLOCK_KEYS",
    "ResultStore",
    "export_results",
]

#: The results file's name inside a sweep folder.
RESULTS_FILE = "results.sqlite"
#: ``meta.format`` of a file this module wrote.
FORMAT = "elbowroom-sweep/1"

#: Metrics stored as their own columns (SQL type), besides ``metrics_json``.
METRIC_COLUMNS: dict[str, str] = {
    "min_distance_m": "REAL",
    "contact_time_s": "REAL",
    "collisions": "INTEGER",
    "completed": "INTEGER",
    "ee_error_dynamic_max_m": "REAL",
    "ee_error_static_max_m": "REAL",
    "emergency_time_s": "REAL",
    "emergency_entries": "INTEGER",
    "joint_limit_margin_min_rad": "REAL",
    "control_step_us_median": "REAL",
    "control_step_us_p99": "REAL",
    "sim_wall_s": "REAL",
}
#: Metrics that are wall-clock measurements: the only ones two runs of a seed may differ in.
WALL_CLOCK_KEYS = ("control_step_us_median", "control_step_us_p99", "sim_wall_s", "realtime_factor")
_KEY_COLUMNS = {
    "case_id": "TEXT NOT NULL",
    "controller": "TEXT NOT NULL",
    "family": "TEXT NOT NULL",
    "robot": "TEXT NOT NULL",
    "label": "TEXT NOT NULL",
    "digest": "TEXT NOT NULL",
    "outcome": "TEXT NOT NULL",
    "success": "INTEGER NOT NULL",
    "error": "TEXT",
}
#: Every column of ``runs``, in order.
COLUMNS = (*_KEY_COLUMNS, *METRIC_COLUMNS, "metrics_json")


def _connect(path: Path) -> sqlite3.Connection:
    db = sqlite3.connect(path, timeout=30.0, isolation_level=None)
    db.execute("PRAGMA journal_mode=WAL")
    db.execute("PRAGMA synchronous=NORMAL")
    return db


class ResultStore:
    """An open results file (:meth:`create`, :meth:`resume` or :meth:`read` it)."""

    def __init__(self, path: Path, db: sqlite3.Connection) -> None:
        self.path = path
        self._db = db

    # -- opening --------------------------------------------------------------------
    @classmethod
    def create(
        cls, out: str | Path, *, suite: str, n: int | None, seed: int, missing: Mapping[str, str]
    ) -> ResultStore:
        """A new results file in ``out`` (created); refuses to replace an existing one."""
        from elbowroom.version import __version__

        path = Path(out) / RESULTS_FILE
        if path.exists():
            raise InputError(
                "--out", str(path), "already holds results; pass --resume or choose another --out"
            )
        path.parent.mkdir(parents=True, exist_ok=True)
        # Built under another name and renamed: a killed create leaves no half-made file.
        draft = path.with_name(f".{RESULTS_FILE}.{os.getpid()}.draft")
        draft.unlink(missing_ok=True)
        db = sqlite3.connect(draft, isolation_level=None)
        cols = ", ".join(
            f"{c} {t}"
            for c, t in {**_KEY_COLUMNS, **METRIC_COLUMNS, "metrics_json": "TEXT"}.items()
        )
        meta = {
            "format": FORMAT,
            "suite": suite,
            "n": "" if n is None else str(n),
            "seed": str(seed),
            "elbowroom_version": __version__,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "missing_controllers": json.dumps(dict(missing), sort_keys=True),
        }
        with db:
            db.execute("BEGIN")
            db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            db.execute(f"CREATE TABLE runs ({cols}, PRIMARY KEY (case_id, controller))")
            db.executemany("INSERT INTO meta VALUES (?, ?)", sorted(meta.items()))
        db.close()
        draft.replace(path)
        return cls(path, _connect(path))

    @classmethod
    def read(cls, out: str | Path) -> ResultStore:
        """The results file of the sweep folder ``out`` (or the file itself), checked to be ours."""
        path = Path(out)
        if path.is_dir() or not path.suffix:
            path = path / RESULTS_FILE
        if not path.is_file():
            raise InputError(
                "results", str(path), "no sweep results here (run 'elbowroom sweep run')"
            )
        try:
            db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
            rows = dict(db.execute("SELECT key, value FROM meta").fetchall())
            db.execute("SELECT case_id, controller, metrics_json FROM runs LIMIT 1").fetchall()
        except sqlite3.Error as exc:
            raise InputError(
                "results", str(path), f"is not an elbowroom sweep results file ({exc})"
            ) from None
        if rows.get("format") != FORMAT:
            db.close()
            raise InputError(
                "results", str(path), f"is not an elbowroom sweep results file (format {FORMAT})"
            )
        return cls(path, db)

    @classmethod
    def check(cls, out: str | Path, *, resume: bool, suite: str, n: int | None, seed: int) -> None:
        """Refuse, before anything is run or written, a folder :meth:`create` or :meth:`resume`
        would refuse."""
        path = Path(out) / RESULTS_FILE
        if not path.exists():
            return
        if not resume:
            raise InputError(
                "--out", str(path), "already holds results; pass --resume or choose another --out"
            )
        with cls.read(path) as store:
            found = store.meta()
        want = {"suite": suite, "n": "" if n is None else str(n), "seed": str(seed)}
        for key, value in want.items():
            if found.get(key) != value:
                raise InputError(
                    "results",
                    str(path),
                    f"holds another sweep ({key} {found.get(key) or '-'}, not {value or '-'}); "
                    "choose another --out",
                )

    @classmethod
    def resume(
        cls, out: str | Path, *, suite: str, n: int | None, seed: int, missing: Mapping[str, str]
    ) -> ResultStore:
        """The results file in ``out`` to continue (a new one if there is none).

        Raises:
            InputError: the file is not ours, or is of another suite, n or seed.
        """
        path = Path(out) / RESULTS_FILE
        if not path.exists():
            return cls.create(out, suite=suite, n=n, seed=seed, missing=missing)
        cls.check(out, resume=True, suite=suite, n=n, seed=seed)
        return cls(path, _connect(path))

    # -- reading and writing --------------------------------------------------------
    def meta(self) -> dict[str, str]:
        """The ``meta`` table as a dict."""
        return dict(self._db.execute("SELECT key, value FROM meta").fetchall())

    def missing_controllers(self) -> dict[str, str]:
        """Controllers the sweep could not run, and why."""
        out: dict[str, str] = json.loads(self.meta().get("missing_controllers", "{}"))
        return out

    def done(self) -> set[tuple[str, str]]:
        """The (case id, controller) pairs already stored."""
        return {(a, b) for a, b in self._db.execute("SELECT case_id, controller FROM runs")}

    def digests(self) -> dict[str, str]:
        """The scenario digest stored for each case id."""
        return dict(self._db.execute("SELECT DISTINCT case_id, digest FROM runs").fetchall())

    def write(self, row: Mapping[str, Any]) -> None:
        """Store one run's row (:func:`~elbowroom.sweep.execute.run_one`'s) in one transaction."""
        values = [_sql(row.get(c)) for c in COLUMNS]
        marks = ", ".join("?" for _ in COLUMNS)
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            self._db.execute(
                f"INSERT OR REPLACE INTO runs ({', '.join(COLUMNS)}) VALUES ({marks})", values
            )

    def rows(self) -> list[dict[str, Any]]:
        """Every stored row (``metrics`` parsed from ``metrics_json``), by case then controller."""
        cur = self._db.execute(
            f"SELECT {', '.join(COLUMNS)} FROM runs ORDER BY case_id, controller"
        )
        out = []
        for values in cur.fetchall():
            row = dict(zip(COLUMNS, values, strict=True))
            row["success"] = bool(row["success"])
            row["metrics"] = json.loads(row["metrics_json"] or "{}")
            out.append(row)
        return out

    def close(self) -> None:
        """Close the file."""
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _sql(value: Any) -> Any:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (dict, list)):
        return json.dumps(value, sort_keys=True)
    return value


def export_results(out: str | Path, fmt: str = "csv", dest: str | Path | None = None) -> Path:
    """The ``runs`` table of the sweep folder ``out`` as ``results.csv`` or ``results.parquet``.

    Raises:
        InputError: an unknown format, parquet without pyarrow, or ``out`` holds no
            results of ours.
    """
    if fmt not in ("csv", "parquet"):
        raise InputError("--format", fmt, "expected 'csv' or 'parquet'")
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise InputError(
                "--format", fmt, "needs pyarrow, which is not installed (pip install pyarrow)"
            ) from None
    with ResultStore.read(out) as store:
        rows = store.rows()
        folder = store.path.parent
    target = Path(dest) if dest is not None else folder / f"results.{fmt}"
    table = [{c: _sql(r[c]) for c in COLUMNS} for r in rows]
    if fmt == "csv":
        import csv

        with target.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=list(COLUMNS))
            writer.writeheader()
            writer.writerows(table)
    else:
        columns = {c: [r[c] for r in table] for c in COLUMNS}
        pq.write_table(pa.table(columns), target)
    return target
