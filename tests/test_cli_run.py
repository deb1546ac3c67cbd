"""`elbowroom run`: files, metrics table, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from incli import run_cli

cli = run_cli  # elbowroom ARGS, in this process


def test_run_writes_metrics_series_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "seed"
    r = cli(
        "run", "seed", "--plant", "ideal", "--set", "sim.duration=1.5", "--out", str(out), "--csv"
    )
    assert r.returncode == 0, r.stderr
    for name in (
        "metrics.json",
        "timeseries.csv",
        "timeseries.npz",
        "ee_error.png",
        "fig8_distance_force_arm_angle.png",
        "A_joint_displacement.png",
        "C_joint_acceleration.png",
    ):
        assert (out / name).stat().st_size > 0, name
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["variants"]) == {"A", "B", "C"}
    # 1.5 s is before the closest approach (1.9 s): only that the figures are there and sane.
    assert 0.04 < metrics["variants"]["A"]["min_distance_m"] < 0.072
    assert "min distance" in r.stdout and " mm " in r.stdout and "A" in r.stdout


def test_run_default_folder_under_runs(tmp_path: Path) -> None:
    r = cli(
        "run",
        "seed5",
        "--plant",
        "ideal",
        "--set",
        "sim.duration=0.3",
        "--no-figures",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    runs = list((tmp_path / "runs").iterdir())
    assert len(runs) == 1 and (runs[0] / "metrics.json").exists()
    assert not (runs[0] / "timeseries.csv").exists()  # CSV only with --csv
    assert (runs[0] / "timeseries.npz").exists()


def test_the_run_table_fits_80_columns_with_prefixed_units(tmp_path: Path) -> None:
    import os

    env = {**os.environ, "COLUMNS": "80"}
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "elbowroom",
            "run",
            "seed",
            "--plant",
            "ideal",
            "--set",
            "sim.duration=1.0",
            "--no-figures",
            "--out",
            str(tmp_path / "x"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert r.returncode in (0, 1), r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    table = [ln for ln in lines if not ln.startswith("wrote ")]  # (a path may be long)
    assert max(len(ln) for ln in table) <= 80, max(table, key=len)
    assert "…" not in r.stdout  # nothing truncated
    row = next(ln for ln in lines if "ee error moving" in ln)
    assert ("µm" in row or "nm" in row) and "0.0000" not in row  # sub-mm errors, readable
    assert "mm" in next(ln for ln in lines if "min distance" in ln)


def test_version_help_and_folder_messages(tmp_path: Path) -> None:
    from elbowroom.version import __version__

    r = cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"elbowroom {__version__}"
    r = cli("run", "--help")
    assert "<bool>" not in r.stdout and "--csv" in r.stdout
    assert "unavoidable" in r.stdout and "seed5" in r.stdout  # the built-in scenarios listed
    for args, needle in (
        (("view", str(tmp_path / "missing")), "does not exist"),
        (("report", str(tmp_path)), "no metrics.json"),
    ):
        r = cli(*args)
        assert r.returncode == 2 and needle in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1


def test_run_bad_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    for args, needle in (
        (("run", "seed", "--plant", "bullet"), "--plant"),
        (("run", "seed", "--set", "avoidance.d_lim=0.2"), "d_lim"),
        (("run", "nope"), "nope"),
    ):
        r = cli(*args, "--out", str(tmp_path / "x"))
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("elbowroom: error:") and needle in lines[0]


def test_report_and_view_commands(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert (
        cli(
            "run", "seed5", "--plant", "ideal", "--set", "sim.duration=0.4", "--out", str(out)
        ).returncode
        == 0
    )
    for name in ("replay.html", "report.html", "scenario.toml"):
        assert (out / name).stat().st_size > 0
    (out / "report.html").unlink()
    r = cli("report", str(out))
    assert r.returncode == 0 and (out / "report.html").exists()
    r = cli("view", str(tmp_path))
    assert r.returncode == 2 and "no metrics.json" in r.stderr
    bare = tmp_path / "bare"
    args = ("run", "seed5", "--plant", "ideal", "--set", "sim.duration=0.2", "--no-figures")
    assert cli(*args, "--out", str(bare)).returncode == 0
    r = cli("view", str(bare))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"elbowroom report {bare} --figures" in r.stderr  # the fix it names works:
    assert cli("report", str(bare), "--figures").returncode == 0
    assert (bare / "replay.html").stat().st_size > 0
