"""The benchmark document's summary keys, its targets, the printed tables and the JSON file.

Summary keys (top level of the document; ``None`` where not measured):

- ``controller_step_us_median``, ``controller_step_us_p99``: the controller step
  on ``seed7`` with 2 spheres; ``panda_step_us_median``: the same on the Panda.
- ``floor_us_median``: Pinocchio's ``computeAllTerms`` + frame Jacobian on
  ``seed7``; ``ratio_step_over_floor``: the seed7 step over it.
- ``neo_step_us_median``: NEO on the Panda with 2 spheres (null without the
  ``peers`` extra); ``ratio_neo_over_step``: it over ``panda_step_us_median``.
- ``qp_dampers_step_us_median``: elbowroom's QP baseline on the same scene.
- ``cloud_50k_step_us_median``: the seed7 step with a 50k-point cloud.
- ``realtime_factor_seed``: the seed scenario on the MuJoCo plant (median
  over its variants).

``targets`` holds the performance targets, each with the measured value,
the target and ``met`` (a report, never an assertion).
"""

from __future__ import annotations

import json
import math
import os
import statistics
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from elbowroom.errors import InputError

__all__ = ["check_json_path", "print_report", "summary", "targets", "write_json"]


def _find(rows: Iterable[dict[str, Any]], **match: Any) -> dict[str, Any] | None:
    for row in rows:
        if all(row.get(k) == v for k, v in match.items()):
            return row
    return None


def _get(row: dict[str, Any] | None, key: str = "median_us") -> float | None:
    if row is None:
        return None
    value = row.get(key)
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or b <= 0:
        return None
    return round(a / b, 2)


def _rtf(rows: list[dict[str, Any]], scenario: str, plant: str) -> float | None:
    values = [
        r["realtime_factor"]
        for r in rows
        if r["scenario"] == scenario
        and r["plant"] == plant
        and r.get("realtime_factor") is not None
    ]
    return round(statistics.median(values), 2) if values else None


def summary(sections: dict[str, Any]) -> dict[str, Any]:
    """The summary keys (see the module docstring) from the measured sections."""
    ctl = sections["controller"]
    floor = sections["floor"]
    peers = sections["peers"]
    sims = sections["simulation"]
    seed2 = _find(ctl, robot="seed7", obstacles="spheres", count=2)
    panda2 = _find(ctl, robot="panda", obstacles="spheres", count=2)
    neo = peers["neo"]
    neo2 = _find(neo["cases"], count=2)
    same = neo.get("same_distances")
    qp2 = _find(peers["qp_dampers"], count=2)
    step, panda = _get(seed2), _get(panda2)
    floor_seed = _get(floor.get("seed7"))
    neo_med, qp_med = _get(neo2), _get(qp2)
    return {
        "controller_step_us_median": step,
        "controller_step_us_p99": _get(seed2, "p99_us"),
        "panda_step_us_median": panda,
        "floor_us_median": floor_seed,
        "panda_floor_us_median": _get(floor.get("panda")),
        "neo_step_us_median": neo_med,
        "neo_step_us_p99": _get(neo2, "p99_us"),
        "neo_same_distances_step_us_median": _get(same),
        "qp_dampers_step_us_median": qp_med,
        "cloud_50k_step_us_median": _get(
            _find(ctl, robot="seed7", obstacles="cloud", points=50_000)
        ),
        "ratio_neo_over_step": _ratio(neo_med, panda),
        "ratio_neo_same_distances_over_step": _ratio(_get(same), panda),
        "ratio_neo_over_qp_dampers": _ratio(neo_med, qp_med),
        "ratio_qp_dampers_over_step": _ratio(qp_med, panda),
        "ratio_step_over_floor": _ratio(step, floor_seed),
        "realtime_factor_seed": _rtf(sims, "seed", "mujoco"),
        "realtime_factor_seed_ideal": _rtf(sims, "seed", "ideal"),
        "ratio_protection_on_over_off": _get(
            _find(sections.get("protection", []), robot="seed7"), "ratio_on_over_off"
        ),
    }


def _target(
    description: str, measured: float | None, op: str, limit: float, unit: str = ""
) -> dict[str, Any]:
    met = None if measured is None else (measured <= limit if op == "<=" else measured >= limit)
    return {
        "description": description,
        "measured": measured,
        "target": f"{op} {limit:g}{(' ' + unit) if unit else ''}",
        "met": met,
    }


def _growth(ctl: list[dict[str, Any]]) -> float | None:
    """Worst step-time growth per 10x more spheres (seed7: 1 -> 10, 10 -> 100)."""
    t = {c: _get(_find(ctl, robot="seed7", obstacles="spheres", count=c)) for c in (1, 10, 100)}
    ratios = [_ratio(t[b], t[a]) for a, b in ((1, 10), (10, 100))]
    known = [r for r in ratios if r is not None]
    return max(known) if known else None


def targets(doc: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The performance targets with the measured figure, the target and ``met``."""
    ctl = doc["controller"]
    cloud = {
        p: _get(_find(ctl, robot="seed7", obstacles="cloud", points=p)) for p in (10_000, 50_000)
    }
    return {
        "step_median": _target(
            "controller step, seed7, 2 spheres, median",
            doc["controller_step_us_median"],
            "<=",
            50,
            "us",
        ),
        "step_p99": _target(
            "controller step, seed7, 2 spheres, p99", doc["controller_step_us_p99"], "<=", 150, "us"
        ),
        "faster_than_neo": _target(
            "NEO step / elbowroom step, Panda, 2 spheres, same run (x)",
            doc["ratio_neo_over_step"],
            ">=",
            40,
        ),
        "floor": _target(
            "elbowroom step / Pinocchio floor, seed7 (x)", doc["ratio_step_over_floor"], "<=", 10
        ),
        "linear_in_obstacles": _target(
            "worst step growth per 10x more spheres, seed7 (1->10, 10->100) (x)",
            _growth(ctl),
            "<=",
            10,
        ),
        "linear_in_cloud": _target(
            "step with 50k points / with 10k points, seed7 (x)",
            _ratio(cloud[50_000], cloud[10_000]),
            "<=",
            5,
        ),
        "cloud_50k": _target(
            "controller step, seed7, 50k-point cloud, median", cloud[50_000], "<=", 1000, "us"
        ),
        "realtime_factor_seed": _target(
            "real-time factor, seed scenario, MuJoCo plant (median of its variants)",
            doc["realtime_factor_seed"],
            ">=",
            20,
        ),
        "protection_cost": _target(
            "step with joint limits and SSM / without, seed7, 2 spheres, same run (x)",
            doc.get("ratio_protection_on_over_off"),
            "<=",
            1.15,
        ),
    }


# ------------------------------------------------------------------ printing
def _f(value: Any, fmt: str = ".1f") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, fmt)


def _spheres(count: int) -> str:
    return f"{count} sphere" if count == 1 else f"{count} spheres"


def print_report(doc: dict[str, Any], console: Console) -> None:
    """The document as rich tables: steps, floor and peers, simulations, targets."""
    title = "elbowroom bench" + (" (--quick)" if doc.get("quick") else "")
    m = doc["machine"]
    console.print(
        f"{title}: {m['cpu']}, {m['cores']} cores, Python {m['python']}, numpy {m['numpy']}, "
        f"numba kernels {'on' if m['numba_kernels'] else 'off'}",
        markup=False,
        highlight=False,
    )
    steps = Table(title="controller step (inverse_dynamics, pose task) [us]")
    for col in ("robot", "obstacles", "median", "p99", "closest [mm]", "mean inside d_safe"):
        steps.add_column(col, justify="left" if col in ("robot", "obstacles") else "right")
    for r in doc["controller"]:
        scene = (
            _spheres(r["count"]) if r["obstacles"] == "spheres" else f"cloud, {r['points']} points"
        )
        closest = None if r["min_distance_m"] is None else r["min_distance_m"] * 1e3
        steps.add_row(
            r["robot"],
            scene,
            _f(r["median_us"]),
            _f(r["p99_us"]),
            _f(closest),
            _f(r["inside_d_safe_mean"], ".2f"),
        )
    console.print(steps)
    for r in doc.get("protection", []):
        console.print(
            f"{r['robot']}: the step with joint limits and SSM {_f(r['on_median_us'])} us, "
            f"without {_f(r['off_median_us'])} us ({_f(r['ratio_on_over_off'], '.3f')}x)",
            markup=False,
            highlight=False,
        )

    peers = Table(title="floor and peers [us]")
    for col in ("what", "robot, scene", "median", "p99", "/ elbowroom step"):
        peers.add_column(col, justify="left" if col in ("what", "robot, scene") else "right")
    step_of = {
        r: doc.get(k)
        for r, k in (("seed7", "controller_step_us_median"), ("panda", "panda_step_us_median"))
    }
    for name, f in doc["floor"].items():
        peers.add_row(
            "Pinocchio floor",
            name,
            _f(f["median_us"], ".2f"),
            _f(f["p99_us"], ".2f"),
            _f(_ratio(f["median_us"], step_of.get(name)), ".3f"),
        )
    panda = doc.get("panda_step_us_median")

    def peer_row(what: str, r: dict[str, Any]) -> None:
        """A peer's row on the Panda, with its ratio to elbowroom's Panda step."""
        peers.add_row(
            what,
            f"panda, {_spheres(r['count'])}",
            _f(r["median_us"]),
            _f(r["p99_us"]),
            _f(_ratio(r["median_us"], panda), ".1f"),
        )

    for r in doc["peers"]["qp_dampers"]:
        peer_row("qp_dampers (elbowroom QP)", r)
    neo = doc["peers"]["neo"]
    if not neo["available"]:
        peers.add_row(
            "NEO (Robotics Toolbox)", "panda", "-", "-", escape(f"not installed: {neo['install']}")
        )
    else:
        for r in neo["cases"]:
            peer_row("NEO (Robotics Toolbox)", r)
        same = neo.get("same_distances")
        if same:
            peer_row("NEO, di/ds = d_safe/d_lim", same)
    console.print(peers)

    sims = Table(title="simulation real-time factor (simulated / wall time)")
    for col in ("scenario", "run", "mujoco", "ideal"):
        sims.add_column(col, justify="left" if col in ("scenario", "run") else "right")
    seen: dict[tuple[str, str], dict[str, Any]] = {}
    for r in doc["simulation"]:
        key = (r["scenario"], r.get("run") or "-")
        seen.setdefault(key, {})[r["plant"]] = r
    for (scenario, run), by_plant in seen.items():
        cells = []
        for plant in ("mujoco", "ideal"):
            r = by_plant.get(plant)
            cells.append(
                "-" if r is None else ("error" if r.get("error") else _f(r.get("realtime_factor")))
            )
        sims.add_row(scenario, run, *cells)
    console.print(sims)

    tt = Table(title="targets (reported, not asserted)")
    for col in ("target", "measured", "wanted", "met"):
        tt.add_column(col, justify="left" if col == "target" else "right")
    for t in doc["targets"].values():
        met = "-" if t["met"] is None else ("yes" if t["met"] else "NO")
        tt.add_row(escape(t["description"]), _f(t["measured"], ".2f"), escape(t["target"]), met)
    console.print(tt)
    for note in doc.get("notes", []):
        console.print(f"note: {note}", markup=False, highlight=False)


# ---------------------------------------------------------------------- JSON
def check_json_path(path: str | Path) -> Path:
    """``path`` if a JSON file can be written there; else an InputError naming ``--json``."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise InputError(
            "--json", str(path), f"is a folder; give a file path such as {p / 'bench.json'}"
        )
    if not parent.exists():
        raise InputError(
            "--json",
            str(path),
            f"the folder {parent} does not exist; create it (mkdir -p {parent}) or choose a path in an existing folder",
        )
    if not parent.is_dir():
        raise InputError(
            "--json", str(path), f"{parent} is not a folder; choose a path in a folder"
        )
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise InputError(
            "--json", str(path), "is not writable; choose a path in a folder you can write to"
        )
    return p


def _plain(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers and NaN/inf as None (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else None
    return str(value)


def write_json(doc: dict[str, Any], path: str | Path) -> Path:
    """Write ``doc`` as indented strict JSON to ``path`` (InputError naming ``--json`` if it cannot)."""
    p = check_json_path(path)
    text = json.dumps(_plain(doc), indent=2, allow_nan=False) + "\n"
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(
            "--json", str(path), f"cannot be written ({exc.strerror}); choose a writable path"
        ) from None
    return p
