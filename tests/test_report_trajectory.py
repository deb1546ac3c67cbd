"""Joint motion figures: three PNGs in the manner of the seed's Fig. 5-7."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import elbowroom as er
from elbowroom.errors import InputError
from elbowroom.report.trajectory import plot_trajectory


def test_three_figures_written(tmp_path: Path) -> None:
    q0 = np.radians([10, 40, -20, 70, 15, 30, 0])
    traj = er.plan_joint([q0, q0 + 0.3], [0.0, 2.0])
    paths = plot_trajectory(traj, tmp_path, title="test")
    assert [p.name for p in paths] == [
        "joint_displacement.png",
        "joint_velocity.png",
        "joint_acceleration.png",
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    end = np.eye(4)
    end[0, 3] = 0.1
    with pytest.raises(InputError, match="joint trajectories"):
        plot_trajectory(er.plan_line(np.eye(4), end, 1.0), tmp_path)
