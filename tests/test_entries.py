"""The scenario form: [[trajectory]] entries planned one after the other."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

import elbowroom as er
import elbowroom.trajectory as tj
from elbowroom.errors import ElbowroomError, InputError, UnreachableError

Q0 = np.radians([10, 40, -20, 70, 15, 30, 0])

TOML = """
[[trajectory]]
kind = "line"
to = [0.05, -0.04, -0.03]
relative = true
duration = 2.0

[[trajectory]]
kind = "arc"
via = [0.02, 0.03, 0.0]
to = [0.0, 0.06, 0.0]
relative = true
duration = 1.5
profile = "jerk"

[[trajectory]]
kind = "joint"
to = [0, 30, 0, 60, 0, 30, 0]
angles = "deg"
limits = { acceleration = 4.0 }
profile = "trapezoid"

[[trajectory]]
kind = "spline"
via = [[10, 35, 5, 65, 0, 30, 0], [20, 30, 10, 70, 0, 25, 10]]
to = [10, 40, -20, 70, 15, 30, 0]
angles = "deg"
duration = 3.0
"""


@pytest.fixture(scope="module")
def robot() -> er.Robot:
    return er.load_robot("seed7")


def test_entries_chain_into_one_task_reference(robot: er.Robot) -> None:
    entries = tomllib.loads(TOML)["trajectory"]
    traj, q_end = tj.plan_entries(entries, robot, Q0)
    assert traj.space == "pose"
    np.testing.assert_allclose(traj.start, robot.fk(Q0), atol=1e-12)
    np.testing.assert_allclose(q_end, Q0, atol=1e-12)
    np.testing.assert_allclose(traj.end, robot.fk(Q0), atol=1e-9)
    t = np.linspace(0, traj.duration, 4001)
    s = traj.sample(t)
    assert np.all(np.isfinite(s.vel)) and np.all(np.isfinite(s.acc))
    # Continuous position throughout (joins included): no step beyond speed * dt.
    steps = np.linalg.norm(np.diff(s.pos[:, :3, 3], axis=0), axis=1)
    speed = np.linalg.norm(s.vel[:, :3], axis=1).max()
    assert steps.max() <= speed * (t[1] - t[0]) * 1.01
    first = traj.parts[0]
    np.testing.assert_allclose(
        first.end[:3, 3], robot.fk(Q0)[:3, 3] + [0.05, -0.04, -0.03], atol=1e-12
    )
    # The joint entry keeps the robot's velocity limits.
    joint = traj.parts[2].joint
    assert er.check_limits(joint, {"velocity": robot.dq_max, "acceleration": 4.0}).ok


def test_entry_errors_name_the_entry(robot: er.Robot) -> None:
    with pytest.raises(ElbowroomError, match=r"trajectory\[0\]\.kind"):
        tj.plan_entries([{"kind": "circle", "to": [0, 0, 0], "duration": 1.0}], robot, Q0)
    with pytest.raises(ElbowroomError, match=r"trajectory\[0\]\.durations"):
        tj.plan_entries([{"kind": "line", "to": [0, 0, 0], "durations": 1.0}], robot, Q0)
    with pytest.raises(ElbowroomError, match=r"trajectory\[0\]\.duration"):
        tj.plan_entries([{"kind": "line", "to": [0.1, 0, 0], "duration": -1.0}], robot, Q0)
    with pytest.raises(ElbowroomError, match=r"trajectory\[0\]\.profile"):
        tj.plan_entries(
            [{"kind": "line", "to": [0.1, 0, 0], "duration": 1.0, "profile": "quintik"}], robot, Q0
        )
    with pytest.raises(UnreachableError, match=r"trajectory\[1\].*out of reach"):
        tj.plan_entries(
            [
                {"kind": "line", "to": [0.01, 0, 0], "relative": True, "duration": 1.0},
                {"kind": "line", "to": [1.2, 0.0, 0.4], "duration": 1.0},
            ],
            robot,
            Q0,
        )
    with pytest.raises(InputError, match=r"trajectory\[0\]\.to.*7 finite"):
        tj.plan_entries([{"kind": "joint", "to": [0, 0], "duration": 1.0}], robot, Q0)
    with pytest.raises(InputError, match=r"trajectory\[0\]\.to.*joint limits"):
        tj.plan_entries(
            [{"kind": "joint", "to": [3, 0, 0, 0, 0, 0, 0], "duration": 1.0}], robot, Q0
        )
    with pytest.raises(InputError, match=r"trajectory\[0\]\.via"):
        tj.plan_entries([{"kind": "arc", "to": [0.4, 0, 0.4], "duration": 1.0}], robot, Q0)
    with pytest.raises(InputError, match="trajectory"):
        tj.plan_entries([], robot, Q0)
