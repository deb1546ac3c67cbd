"""`elbowroom report DIR --figures`: the figures and the replay drawn again from a saved run."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from elbowroom.files import LOCK_NAME
from incli import run_cli

SHORT = ("--plant", "ideal", "--set", "sim.duration=0.5")


cli = run_cli  # elbowroom ARGS, in this process


def pngs(folder: Path) -> set[str]:
    return {p.name for p in folder.glob("*.png")}


def scene(page: Path) -> dict[str, Any]:
    """The replay page's embedded scene (its JSON data)."""
    found = re.search(
        r'<script type="application/json" id="scene-data">(.*?)</script>', page.read_text(), re.S
    )
    assert found is not None, page
    data: dict[str, Any] = json.loads(found.group(1))
    return data


def decode(blob: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(blob), dtype="<f4")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The seed (three variants), once with its figures and once with --no-figures."""
    root = tmp_path_factory.mktemp("report-figures")
    out = {"full": root / "full", "bare": root / "bare"}
    r = cli("run", "seed", *SHORT, "--out", str(out["full"]))
    assert r.returncode == 0, r.stderr
    r = cli("run", "seed", *SHORT, "--no-figures", "--out", str(out["bare"]))
    assert r.returncode == 0, r.stderr
    assert not pngs(out["bare"]) and not (out["bare"] / "replay.html").exists()
    return out


def copy_of(runs: dict[str, Path], tmp_path: Path) -> Path:
    return Path(shutil.copytree(runs["bare"], tmp_path / "run"))


def one_error_line(r: subprocess.CompletedProcess[str]) -> str:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("elbowroom: error:"), r.stderr
    return lines[0]


def test_report_figures_writes_what_a_run_with_figures_writes(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    import matplotlib.image as mpimg

    full, bare = runs["full"], copy_of(runs, tmp_path)
    r = cli("report", str(bare), "--figures")
    assert r.returncode == 0, r.stderr
    assert pngs(bare) == pngs(full)
    assert {"fig8_distance_force_arm_angle.png", "ee_error.png", "C_joint_velocity.png"} <= pngs(
        bare
    )
    for name in sorted(pngs(bare)):
        image = mpimg.imread(bare / name)
        assert image.ndim == 3 and min(image.shape[:2]) > 200, name
        assert float(np.ptp(image[..., :3])) > 0.5, name  # drawn, not blank
    printed = [Path(line).name for line in r.stdout.splitlines()]
    assert sorted(printed[:-2]) == sorted(pngs(bare))
    assert printed[-2:] == ["replay.html", "report.html"]
    assert not list(bare.glob(".*.tmp-*")) and not (bare / LOCK_NAME).exists()

    drawn, ran = scene(bare / "replay.html"), scene(full / "replay.html")
    assert drawn["title"] == ran["title"] == "seed"
    assert drawn["duration"] == pytest.approx(ran["duration"])
    assert [v["name"] for v in drawn["variants"]] == ["A", "B", "C"]
    for a, b in zip(drawn["variants"], ran["variants"], strict=True):
        assert a["frames"] == b["frames"] and a["frames"] >= 10
        assert [o["name"] for o in a["obstacles"]] == [o["name"] for o in b["obstacles"]]
        assert (a["controller"], a["plant"], a["force_source"]) == (
            b["controller"],
            b["plant"],
            b["force_source"],
        )
        for key in ("t", "caps", "joints", "d", "ee", "ref", "force", "offset"):
            np.testing.assert_allclose(
                decode(a[key]), decode(b[key]), atol=1e-5, equal_nan=True, err_msg=key
            )
    page = (bare / "report.html").read_text()
    assert page.count("data:image/png;base64,") == len(pngs(bare))
    assert "<iframe class=replay src='replay.html" in page


def test_report_figures_of_a_run_without_variants(tmp_path: Path) -> None:
    out = tmp_path / "seed5"
    r = cli("run", "seed5", *SHORT, "--no-figures", "--out", str(out))
    assert r.returncode == 0, r.stderr
    r = cli("report", str(out), "--figures")
    assert r.returncode == 0, r.stderr
    assert pngs(out) == {
        "fig8_distance_force_arm_angle.png",
        "ee_error.png",
        "joint_displacement.png",
        "joint_velocity.png",
        "joint_acceleration.png",
    }
    data = scene(out / "replay.html")
    assert [v["name"] for v in data["variants"]] == ["seed5"]
    assert data["variants"][0]["robot"] == "seed5"


def test_report_figures_errors_are_one_line_and_exit_2(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    folder = copy_of(runs, tmp_path)
    npz = folder / "timeseries.npz"
    data = npz.read_bytes()
    npz.unlink()
    line = one_error_line(cli("report", str(folder), "--figures"))
    assert "timeseries.npz: is missing" in line and str(npz) in line and "--overwrite" in line
    npz.write_bytes(data[: len(data) // 2])  # cut short
    line = one_error_line(cli("report", str(folder), "--figures"))
    assert "timeseries.npz: cannot be read" in line and "--overwrite" in line
    assert not pngs(folder) and not (folder / "replay.html").exists()
    r = cli("report", str(folder))  # the page alone still comes, without the runs' details
    assert r.returncode == 0 and (folder / "report.html").exists(), r.stderr
    npz.write_bytes(data)
    (folder / "scenario.toml").unlink()  # the robot and obstacles are built from it
    line = one_error_line(cli("report", str(folder), "--figures"))
    assert "scenario.toml: is missing" in line and "--overwrite" in line
    assert not pngs(folder)
    (folder / "metrics.json").unlink()
    line = one_error_line(cli("report", str(folder), "--figures"))
    assert "no metrics.json" in line


def test_report_figures_respects_the_folder_lock(runs: dict[str, Path], tmp_path: Path) -> None:
    folder = copy_of(runs, tmp_path)
    writer = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        (folder / LOCK_NAME).write_text(f"{writer.pid}\n")
        line = one_error_line(cli("report", str(folder), "--figures"))
        assert f"is locked ({LOCK_NAME}): process {writer.pid}" in line
        assert not pngs(folder) and not (folder / "replay.html").exists()
        assert (folder / LOCK_NAME).read_text().split() == [str(writer.pid)]  # left alone
    finally:
        writer.kill()
        writer.wait()
    r = cli("report", str(folder), "--figures")  # a dead process's lock is taken over
    assert r.returncode == 0, r.stderr
    assert pngs(folder) == pngs(runs["full"]) and not (folder / LOCK_NAME).exists()
