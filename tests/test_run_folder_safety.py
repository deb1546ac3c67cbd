"""Run folders are safe to write: names, --out, earlier runs, a second writer, interrupts."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from elbowroom.errors import InputError
from elbowroom.files import LOCK_NAME, atomic_path, safe_name
from elbowroom.scenario.run import new_run_dir, prepare_out_dir, run_scenario
from test_interrupts import interrupt

FAST = ["sim.duration=0.2", "sim.plant=ideal"]


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "elbowroom", *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
    )


def test_names_cannot_leave_the_runs_folder(tmp_path: Path) -> None:
    for name in ("../../x", "/etc/passwd", "..", "a/../../b", "nul\x00evil", "", "." * 5):
        s = safe_name(name)
        assert "/" not in s and "\x00" not in s and not s.startswith(".") and s, (name, s)
        d = new_run_dir(tmp_path / "runs", name)
        assert d.resolve().parent == (tmp_path / "runs").resolve(), (name, d)
    assert safe_name("seed-A_1.5") == "seed-A_1.5"


def test_out_must_be_a_folder_and_an_earlier_run_needs_overwrite(tmp_path: Path) -> None:
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    with pytest.raises(InputError, match="names a file"):
        prepare_out_dir(a_file)
    out = tmp_path / "run"
    run_scenario("seed5", out, overrides=FAST, figures=False)
    (out / "notes.txt").write_text("mine")  # not a run file: kept by --overwrite
    with pytest.raises(InputError, match="--overwrite"):
        run_scenario("seed5", out, overrides=FAST, figures=False)
    (out / "ee_error.png").write_bytes(b"stale figure of the earlier run")
    run_scenario("seed5", out, overrides=FAST, figures=False, overwrite=True)
    assert not (out / "ee_error.png").exists()  # the earlier run's files are gone
    assert (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / "metrics.json").read_text())["steps"] == 200


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_an_unwritable_out_is_one_error(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(InputError, match="--out"):
            prepare_out_dir(ro / "run")
    finally:
        ro.chmod(0o700)


def test_cli_out_errors_are_one_line(tmp_path: Path) -> None:
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    r = cli("run", "seed5", "--set", FAST[0], "--set", FAST[1], "--out", str(a_file))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--out" in r.stderr and "names a file" in r.stderr


def test_a_second_writer_is_refused_and_a_dead_ones_lock_is_taken_over(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / LOCK_NAME).write_text(f"{sleeper.pid}\n")
        with pytest.raises(InputError, match="another run"):
            run_scenario("seed5", out, overrides=FAST, figures=False)
        assert not (out / "metrics.json").exists()
    finally:
        sleeper.kill()
        sleeper.wait()
    # The holder is gone: its lock is stale and taken over; released at the end.
    run_scenario("seed5", out, overrides=FAST, figures=False)
    assert (out / "metrics.json").exists() and not (out / LOCK_NAME).exists()


def test_atomic_path_keeps_the_old_file_on_an_interrupt(tmp_path: Path) -> None:
    p = tmp_path / "a.txt"
    p.write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_path(p) as tmp:
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert p.read_text() == "old" and list(tmp_path.iterdir()) == [p]


def _check_folder(out: Path) -> dict:
    """Every file present parses; metrics.json claims no more than the npz holds."""
    names = {p.name for p in out.iterdir()}
    assert not any(n.startswith(".") and ".tmp-" in n for n in names), names
    assert LOCK_NAME not in names
    info: dict = {"files": sorted(names)}
    if "timeseries.npz" in names:
        with np.load(out / "timeseries.npz", allow_pickle=False) as z:
            info["npz_keys"] = set(z.files)
            metas = json.loads(str(z["meta"]))
    if "metrics.json" in names:
        doc = json.loads((out / "metrics.json").read_text())
        assert "timeseries.npz" in names  # written after the data it describes
        claimed = set(doc.get("variants", {})) or {"run"}
        assert claimed <= set(metas), (claimed, metas)
        info["partial"] = doc.get("partial")
    for n in names:
        if n.endswith(".png"):
            assert (out / n).read_bytes().startswith(b"\x89PNG")
        if n.endswith(".toml"):
            import tomllib

            tomllib.loads((out / n).read_text())
        if n == "timeseries.npz":
            assert zipfile.is_zipfile(out / n)
    return info


#: The interrupted command: three variants, figures on (loading, simulating, writing).
SEED_RUN = ["run", "seed", "--plant", "ideal", "--set", "sim.duration=1.0"]


@pytest.fixture(scope="module")
def full_run_s(tmp_path_factory: pytest.TempPathFactory) -> float:
    """The command's wall time uninterrupted on this machine [s] (its folder checked
    whole), so that the interrupts land at the same phases on a fast or a slow one."""
    out = tmp_path_factory.mktemp("whole") / "run"
    start = time.monotonic()
    r = cli(*SEED_RUN, "--out", str(out))
    wall = time.monotonic() - start
    assert r.returncode == 0, r.stderr
    info = _check_folder(out)
    assert info["partial"] is None and "report.html" in info["files"], info
    return wall


@pytest.mark.parametrize("fraction", [0.05, 0.25, 0.5, 0.75, 0.9])
def test_an_interrupt_at_any_moment_leaves_valid_files(
    tmp_path: Path, fraction: float, full_run_s: float
) -> None:
    """SIGINT to ``elbowroom run seed`` (three variants, figures on) at several moments
    of its run (fractions of its uninterrupted wall time): one line, exit 130 (or a
    completed run, a late interrupt on a run that went faster), every file present
    valid."""
    out = tmp_path / "run"
    code, err = interrupt([*SEED_RUN, "--out", str(out)], fraction * full_run_s)
    assert "Traceback" not in err, err
    if code == 130:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("elbowroom: interrupted"), err
    else:
        assert code == 0 and fraction > 0.5, (code, err)
    if out.exists():
        _check_folder(out)
