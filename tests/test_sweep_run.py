"""Sweeps: rows per (case, controller), determinism, resume after a kill, workers, Ray,
the summary and report, export, the reproduction of a row and the refusals of bad input."""

from __future__ import annotations

import csv
import importlib.util
import json
import signal
import sqlite3
import subprocess
import sys
import time
import tomllib
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest

from elbowroom.cli import main
from elbowroom.scenario import apply_overrides
from elbowroom.scenarios import scenario_path
from elbowroom.sweep.case import Case, Label
from elbowroom.sweep.controllers import SWEEP_CONTROLLERS, available_controllers, succeeded
from elbowroom.sweep.execute import run_one, run_sweep
from elbowroom.sweep.report import write_sweep_report
from elbowroom.sweep.store import RESULTS_FILE, WALL_CLOCK_KEYS, ResultStore, export_results
from elbowroom.sweep.suites import cases
from elbowroom.sweep.summary import percentile, summarize, wilson_interval

CONTROLLERS = ("A", "none", "velocity")
SUITE = "test"


def _case(scenario: str, family: str, label: Label, duration: float, k: int) -> Case:
    raw = tomllib.loads(scenario_path(scenario).read_text())
    raw.pop("variants", None)
    raw = apply_overrides(
        raw,
        [
            "sim.plant=ideal",
            f"trajectory[0].duration={duration}",
            f"sim.duration={duration + 0.3}",
        ],
    )
    return Case(f"{family}-seed7-{k:04d}", family, "seed7", label, raw)


def _short(table: dict[str, Any]) -> str:
    """The override that ends a case 0.3 s after its reference does (a generated case's
    3.6 s at rest would be most of the sweep tests' time)."""
    return f"sim.duration={sum(seg['duration'] for seg in table['trajectory']) + 0.3}"


def _generated() -> Case:
    """The generator's first smoke case, on the ideal plant, shortened (:func:`_short`)."""
    case = cases("smoke", n=1)[0]
    table = apply_overrides(case.table, ["sim.plant=ideal", _short(case.table)])
    return Case(case.id, case.family, case.robot, case.label, table, case.params)


CASES = [
    _generated(),
    _case("crossing", "crossing", "avoidable", 0.5, 0),
    _case("unavoidable", "unavoidable", "unavoidable", 0.8, 1),
]


def _sweep(out: Path, **kw: Any) -> Any:
    kw.setdefault("controllers", CONTROLLERS)
    kw.setdefault("progress", False)
    return run_sweep(SUITE, None, 0, out, case_list=CASES, **kw)


def _stored(out: Path) -> list[dict[str, Any]]:
    """The rows with the wall-clock figures taken out."""
    with ResultStore.read(out) as store:
        rows = store.rows()
    for r in rows:
        for key in WALL_CLOCK_KEYS:
            r.pop(key, None)
            r["metrics"].pop(key, None)
        r.pop("metrics_json")
    return rows


@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("baseline")
    result = _sweep(out, workers=1)
    assert result.ran == result.total == len(CASES) * len(CONTROLLERS)
    return out


def test_rows_per_case_and_controller(baseline: Path) -> None:
    rows = _stored(baseline)
    pairs = [(r["case_id"], r["controller"]) for r in rows]
    assert sorted(pairs) == sorted((c.id, k) for c in CASES for k in CONTROLLERS)
    by_id = {c.id: c for c in CASES}
    for r in rows:
        case = by_id[r["case_id"]]
        assert (r["family"], r["robot"], r["label"], r["digest"]) == (
            case.family,
            case.robot,
            case.label,
            case.digest,
        )
        assert r["outcome"] == r["metrics"]["outcome"]
        assert r["min_distance_m"] == r["metrics"]["min_distance_m"]
        assert r["success"] == succeeded(case.label, r["metrics"])
    with ResultStore.read(baseline) as store:
        meta = store.meta()
    assert meta["suite"] == SUITE and meta["seed"] == "0" and meta["format"].startswith("elbowroom")


def test_two_workers_same_rows(baseline: Path, tmp_path: Path) -> None:
    """A second sweep with the same seed stores the same metrics (wall times aside), here
    on two workers against the baseline's one: the same seed gives the same rows whatever
    runs them (also Ray's and a resumed sweep's, below)."""
    result = _sweep(tmp_path, workers=2)
    assert result.workers == 2
    assert _stored(tmp_path) == _stored(baseline)


_KILLED_RUN = """
import json, sys
from elbowroom.sweep.case import Case, Label
from elbowroom.sweep.execute import run_sweep
cases = [Case(**d) for d in json.load(open(sys.argv[1]))]
run_sweep("test", None, 0, sys.argv[2], workers=1, controllers=sys.argv[3].split(","),
          progress=False, case_list=cases)
"""


def test_resume_after_kill(baseline: Path, tmp_path: Path) -> None:
    spec = tmp_path / "cases.json"
    spec.write_text(json.dumps([asdict(c) for c in CASES]))
    out = tmp_path / "sweep"
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILLED_RUN, str(spec), str(out), ",".join(CONTROLLERS)]
    )
    db = out / RESULTS_FILE
    stored = 0
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if db.exists():
                con = sqlite3.connect(db, timeout=10)
                stored = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
                con.close()
                if stored >= 2:
                    break
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    total = len(CASES) * len(CONTROLLERS)
    assert 2 <= stored < total, "the sweep was not killed part-way"
    result = _sweep(out, workers=1, resume=True)
    assert result.skipped >= 2 and result.ran == total - result.skipped
    assert _stored(out) == _stored(baseline)
    again = _sweep(out, workers=1, resume=True)
    assert again.ran == 0 and again.skipped == total


@pytest.mark.skipif(
    importlib.util.find_spec("ray") is None,
    reason="ray is not installed (pip install 'elbowroom[cluster]')",
)
def test_ray_same_rows(baseline: Path, tmp_path: Path) -> None:
    result = _sweep(tmp_path, backend="ray", workers=2)
    assert result.backend == "ray"
    assert _stored(tmp_path) == _stored(baseline)


def test_worker_exception_is_a_stored_error(tmp_path: Path) -> None:
    bad = Case("broken-seed7-0000", "broken", "seed7", "avoidable", {"robot": {"builtin": "seed7"}})
    row = run_one(bad, SWEEP_CONTROLLERS["none"])
    assert row["outcome"] == "error" and not row["success"] and row["error"]
    run_sweep(SUITE, None, 0, tmp_path, controllers=["none"], progress=True, case_list=[bad])
    (stored,) = _stored(tmp_path)
    assert stored["outcome"] == "error" and "initial" in stored["error"]


def test_success_definition() -> None:
    ok = {"outcome": "success", "emergency_entries": 0, "collisions": 0}
    stopped = {"outcome": "success", "emergency_entries": 2, "collisions": 0}
    assert succeeded("avoidable", ok) and succeeded("avoidable", stopped)
    assert not succeeded("unavoidable", ok) and succeeded("unavoidable", stopped)
    assert not succeeded("unavoidable", {**stopped, "outcome": "protective_stop"})
    assert not succeeded("avoidable", {"outcome": "collision"})


def test_neo_listed_or_reported_missing() -> None:
    runnable, missing = available_controllers()
    names = [c.name for c in runnable]
    assert set(names) | set(missing) == set(SWEEP_CONTROLLERS)
    assert "neo" in names or "neo" in missing


def test_wilson_interval_by_hand() -> None:
    # 7 of 10, z = 1.96: centre (0.7 + 1.9208/10) / 1.38415 = 0.64455,
    # half 1.96 / 1.38415 * sqrt(0.021 + 0.0096040) = 0.24773 (z rounded to 1.96).
    lo, hi = wilson_interval(7, 10)
    assert lo == pytest.approx(0.39678, abs=2e-4) and hi == pytest.approx(0.89221, abs=2e-4)
    assert wilson_interval(0, 5)[0] == 0.0 and wilson_interval(5, 5)[1] == 1.0
    assert wilson_interval(0, 5)[1] == pytest.approx(0.43448, abs=1e-4)


def test_summary_numbers() -> None:
    rows = [
        {
            "case_id": f"c{i}",
            "controller": "A",
            "family": "f",
            "success": i < 7,
            "outcome": "success" if i < 7 else "collision",
            "min_distance_m": 0.01 * i,
            "ee_error_dynamic_max_m": 0.001,
            "ee_error_static_max_m": None,
            "emergency_time_s": 0.5,
            "control_step_us_median": 100.0 + i,
        }
        for i in range(10)
    ]
    doc = summarize(rows)
    g = doc["groups"]["A"]["f"]
    assert g["runs"] == 10 and g["successes"] == 7 and g["success_rate"] == 0.7
    assert g["success_ci95"] == list(wilson_interval(7, 10))
    assert g["collision_rate"] == pytest.approx(0.3)
    assert g["clearance_p50_m"] == pytest.approx(0.045)
    assert g["clearance_p1_m"] == pytest.approx(0.0009)  # 1 % of the way from 0 to 0.01
    assert g["step_us_median"] == pytest.approx(104.5)
    assert g["ee_error_static_p50_m"] is None
    assert doc["groups"]["A"]["all"] == g
    assert percentile([None, 1.0, 3.0], 50) == 2.0


def test_report_and_export(baseline: Path) -> None:
    summary, paths = write_sweep_report(baseline)
    assert json.loads(paths["summary"].read_text()) == json.loads(json.dumps(summary))
    assert summary["runs"] == len(CASES) * len(CONTROLLERS)
    rows = _stored(baseline)
    for c in CONTROLLERS:
        mine = [r for r in rows if r["controller"] == c]
        wins = sum(r["success"] for r in mine)
        assert summary["groups"][c]["all"]["successes"] == wins
        assert summary["groups"][c]["all"]["success_ci95"] == list(wilson_interval(wins, len(mine)))
    page = paths["report"].read_text()
    assert page.count("data:image/png;base64,") == 3 and "<table>" in page
    target = export_results(baseline, "csv")
    with target.open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows)
    assert {(r["case_id"], r["controller"]) for r in table} == {
        (r["case_id"], r["controller"]) for r in rows
    }
    if importlib.util.find_spec("pyarrow") is not None:
        import pyarrow.parquet as pq

        assert pq.read_table(export_results(baseline, "parquet")).num_rows == len(rows)


def test_a_row_is_reproduced_by_elbowroom_run(
    baseline: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import tomli_w

    case, controller = CASES[0], SWEEP_CONTROLLERS["A"]
    path = tmp_path / "case.toml"
    path.write_text(tomli_w.dumps(case.table))
    args = [f"--set={o}" for o in controller.overrides]
    _cli(monkeypatch, "run", str(path), "--no-figures", "--out", str(tmp_path / "run"), *args)
    ran = json.loads((tmp_path / "run" / "metrics.json").read_text())
    (row,) = [r for r in _stored(baseline) if (r["case_id"], r["controller"]) == (case.id, "A")]
    assert {k: ran[k] for k in row["metrics"]} == row["metrics"]


def test_show_then_run_reproduces_the_row(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    case = cases("smoke", n=1)[0]
    _cli(monkeypatch, "sweep", "show", "smoke", case.id, "--n", "1")
    text = capsys.readouterr().out
    assert tomllib.loads(text) == case.table
    assert "--set control.controller=velocity" in text
    path = tmp_path / f"{case.id}.toml"
    path.write_text(text)
    controller = SWEEP_CONTROLLERS["A"]
    # Both sides end 0.3 s after the reference (the same override on the sweep's case
    # and on the printed file): what is compared is the file against the sweep's table.
    short = _short(case.table)
    shortened = Case(
        case.id, case.family, case.robot, case.label, apply_overrides(case.table, [short])
    )
    row = run_one(shortened, controller)
    args = [f"--set={o}" for o in (*controller.overrides, short)]
    _cli(monkeypatch, "run", str(path), "--no-figures", "--out", str(tmp_path / "run"), *args)
    ran = json.loads((tmp_path / "run" / "metrics.json").read_text())
    stored = json.loads(row["metrics_json"])
    for key in WALL_CLOCK_KEYS:
        stored.pop(key, None)
    assert {k: ran[k] for k in stored} == stored


def _cli(monkeypatch: pytest.MonkeyPatch, *argv: str) -> int:
    monkeypatch.setattr(sys, "argv", ["elbowroom", *argv])
    try:
        main()
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def _refused(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *argv: str
) -> str:
    assert _cli(monkeypatch, "sweep", *argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("elbowroom: error:")
    return err


def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "new")
    assert "nosuch" in _refused(monkeypatch, capsys, "run", "nosuch", "--out", out)
    assert "--n" in _refused(monkeypatch, capsys, "run", "smoke", "--n", "0", "--out", out)
    assert "bogus" in _refused(
        monkeypatch, capsys, "run", "smoke", "--out", out, "--controllers", "A,bogus"
    )
    assert "--workers" in _refused(
        monkeypatch, capsys, "run", "smoke", "--out", out, "--workers", "0"
    )
    assert not Path(out).exists()
    assert "results" in _refused(monkeypatch, capsys, "report", str(tmp_path))
    assert "--format" in _refused(monkeypatch, capsys, "export", str(tmp_path), "--format", "xls")


def test_foreign_or_unreadable_results_are_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / RESULTS_FILE).write_bytes(b"not a database at all" * 100)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    with sqlite3.connect(foreign / RESULTS_FILE) as con:
        con.execute("CREATE TABLE things (x)")
    for folder in (garbage, foreign):
        before = (folder / RESULTS_FILE).read_bytes()
        for argv in (
            ("run", "smoke", "--out", str(folder), "--resume"),
            ("run", "smoke", "--out", str(folder)),
            ("report", str(folder)),
            ("export", str(folder)),
        ):
            assert RESULTS_FILE in _refused(monkeypatch, capsys, *argv)
        assert (folder / RESULTS_FILE).read_bytes() == before
        assert sorted(p.name for p in folder.iterdir()) == [RESULTS_FILE]


def test_another_sweeps_results_are_refused(baseline: Path) -> None:
    from elbowroom.errors import InputError

    before = (baseline / RESULTS_FILE).stat().st_mtime_ns
    with pytest.raises(InputError, match="another sweep"):
        run_sweep(SUITE, None, 1, baseline, resume=True, progress=False, case_list=CASES)
    with pytest.raises(InputError, match="already holds results"):
        _sweep(baseline)
    changed = [_case("crossing", "crossing", "avoidable", 0.6, 0)]
    with pytest.raises(InputError, match="digest"):
        run_sweep(SUITE, None, 0, baseline, resume=True, progress=False, case_list=changed)
    assert (baseline / RESULTS_FILE).stat().st_mtime_ns == before


def test_ray_missing_or_unreachable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "r")
    if importlib.util.find_spec("ray") is not None:
        err = _refused(
            monkeypatch, capsys, "run", "smoke", "--out", out, "--ray-address", "127.0.0.1:9"
        )
        assert "does not answer" in err
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails
    err = _refused(monkeypatch, capsys, "run", "smoke", "--out", out, "--ray")
    assert "pip install 'elbowroom[cluster]'" in err
    assert not Path(out).exists()


def test_report_command_prints_the_table(
    baseline: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _cli(monkeypatch, "sweep", "report", str(baseline)) == 0
    text = capsys.readouterr().out
    assert "clearance p1 [mm]" in text and "95 % CI [%]" in text
    assert all(c in text for c in CONTROLLERS) and "report.html" in text
