"""NEO on Robotics Toolbox for Python (control/neo.py): the toolbox's model of the same robot,
NEO's terms against the toolbox's own, the closed loop on the crossing scenario.

Skipped, with the reason, without the ``peers`` extra (roboticstoolbox-python).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pytest

from elbowroom import Robot
from elbowroom.control.registry import CONTROLLERS
from elbowroom.errors import InputError, MissingExtraError
from elbowroom.robot.library import builtin

PEER = "roboticstoolbox-python is not installed (the peers extra: pip install 'elbowroom[peers]')"
# Found, not imported: the toolbox takes seconds to import, which every test worker would
# pay while collecting; the tests that use it import it (``_rtb()``).
needs_peer = pytest.mark.skipif(importlib.util.find_spec("roboticstoolbox") is None, reason=PEER)


def _rtb() -> Any:
    import roboticstoolbox

    return roboticstoolbox


ARM3 = Path(__file__).parent / "data" / "arm3.urdf"


@pytest.fixture(autouse=True)
def _quiet() -> Any:
    with warnings.catch_warnings():  # the toolbox's own deprecation notices
        warnings.simplefilter("ignore", DeprecationWarning)
        yield


def _crossing(controller: str, plant: str, tmp_path: Path, *extra: str) -> dict[str, Any]:
    from elbowroom.scenario import load_scenario, run_scenario

    overrides = [
        f"control.controller={controller}",
        "control.gains.kp=20",
        "control.gains.kd=0",
        "sim.duration=1.0",
        f"sim.plant={plant}",
        *extra,
    ]
    out = tmp_path / controller
    run_scenario(load_scenario("crossing", overrides), out, figures=False, progress=False)
    metrics = list(out.rglob("metrics.json"))
    assert len(metrics) == 1
    doc: dict[str, Any] = json.loads(metrics[0].read_text())
    return doc


def test_registry_row_and_lean_import() -> None:
    assert "neo" in CONTROLLERS and "peers extra" in CONTROLLERS["neo"]
    code = (
        "import sys, elbowroom, elbowroom.control.registry, elbowroom.control.neo; "
        "print(sorted(m for m in ('roboticstoolbox', 'qpsolvers', 'spatialmath') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_missing_peer_raises_missing_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    from elbowroom.control.neo import NeoController
    from elbowroom.trajectory import plan_line

    monkeypatch.setitem(sys.modules, "roboticstoolbox", None)  # import now fails
    robot = builtin("seed7")
    q0 = np.array([0.1, 0.5, 0.0, 1.2, 0.0, 0.6, 0.0])
    pose = robot.fk(q0)
    goal = pose.copy()
    goal[2, 3] += 0.05
    with pytest.raises(MissingExtraError, match="peers"):
        NeoController(robot, plan_line(pose, goal, 1.0))


@needs_peer
@pytest.mark.parametrize("name", ["seed7", "seed5", "panda", "iiwa14"])
def test_toolbox_model_equals_elbowroom_fk(name: str) -> None:
    from elbowroom.control.neo import rtb_chain

    robot = builtin(name)
    ets = rtb_chain(robot)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = robot.random_configuration(rng)
        assert np.max(np.abs(ets.eval(q) - robot.fk(q))) <= 1e-9
        assert np.max(np.abs(ets.jacob0(q) - robot.jacobian(q, "pose"))) <= 1e-9


@needs_peer
@pytest.mark.parametrize("name", ["panda", "iiwa14"])
def test_toolbox_model_from_urdf(name: str, tmp_path: Path) -> None:
    from elbowroom.control.neo import rtb_chain

    path = tmp_path / f"{name}.urdf"
    path.write_text(builtin(name).to_urdf())
    robot = Robot.from_urdf(path, ee_frame="ee")
    assert robot.convention == "urdf"
    ets = rtb_chain(robot)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = robot.random_configuration(rng)
        assert np.max(np.abs(ets.eval(q) - robot.fk(q))) <= 1e-9


@needs_peer
def test_toolbox_model_that_differs_is_refused() -> None:
    # arm3 turns about an unaligned axis, which the toolbox's URDF import re-frames.
    from elbowroom.control.neo import rtb_chain

    robot = Robot.from_urdf(ARM3, ee_frame="tool", locked_joints=["finger_left", "finger_right"])
    with pytest.raises(InputError, match=r"differs from robot\.fk"):
        rtb_chain(robot)


@needs_peer
@pytest.mark.parametrize("name", ["seed7", "seed5", "panda"])
def test_manipulability_jacobian_equals_toolbox(name: str) -> None:
    from elbowroom.control.neo import manipulability_jacobian, rtb_chain

    robot = builtin(name)
    ets = rtb_chain(robot)
    model = _rtb().Robot(ets)
    rows = slice(0, 6) if robot.task == "pose" else slice(0, 3)
    axes: Literal["all", "trans"] = "all" if robot.task == "pose" else "trans"
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = robot.random_configuration(rng)
        J = ets.jacob0(q)
        H = ets.hessian0(q, J0=J)
        ours = manipulability_jacobian(J[rows], H[:, rows])
        np.testing.assert_allclose(ours, model.jacobm(q, axes=axes).ravel(), atol=1e-12)


def _controller(name: str = "seed7", **own: Any) -> Any:
    from elbowroom.control.registry import make_controller
    from elbowroom.trajectory import plan_line

    robot = builtin(name)
    q0 = np.array([0.1, 0.5, 0.0, 1.2, 0.0, 0.6, 0.0])[: robot.n]
    pose = robot.fk(q0)
    goal = pose.copy()
    goal[:3, 3] += [0.0, 0.05, 0.05]
    return make_controller("neo", robot, plan_line(pose, goal, 1.0), None, **own), q0


@needs_peer
def test_joint_dampers_equal_toolbox() -> None:
    ctl, _ = _controller("panda")
    model = _rtb().Robot(ctl.ets)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = ctl.robot.random_configuration(rng)
        A, b = ctl.joint_dampers(q)
        A_t, b_t = model.joint_velocity_damper(q, ctl.ps, ctl.pi, ctl.n)
        active = np.flatnonzero(np.any(A_t != 0.0, axis=1))
        np.testing.assert_array_equal(A, A_t[active])
        np.testing.assert_allclose(b, b_t[active], atol=1e-12)


@needs_peer
def test_sphere_pairs_equal_proximity_pairs() -> None:
    from elbowroom.geometry import Box, Sphere
    from elbowroom.scene.obstacles import obstacle_set

    ctl, _ = _controller()
    shapes = [Sphere(np.array([0.3, 0.1, 0.4]), 0.07), Sphere(np.array([0.0, 0.3, 0.6]), 0.05)]
    q = ctl.robot.random_configuration(4)
    for obs in (
        obstacle_set(shapes),
        obstacle_set([*shapes, Box((0.5, -0.3, 0.2), (0.1, 0.1, 0.1))]),
    ):
        d, P, N = ctl.pair_table(0.3, q, obs)
        table = ctl.geometry.pairs(q, obs, 0.3)
        np.testing.assert_allclose(d, table.distance, atol=1e-12)
        np.testing.assert_allclose(P, table.point_arm, atol=1e-12)
        np.testing.assert_allclose(N, table.normal, atol=1e-12)


@needs_peer
def test_own_options_and_checks() -> None:
    ctl, q0 = _controller(di=0.2, ds=0.02, lambda_m=0.0)
    assert (ctl.di, ctl.ds, ctl.lambda_m) == (0.2, 0.02, 0.0)
    ctl.reset(q0)
    cmd = ctl.step(0.0, q0, np.zeros(7))
    assert cmd.dq_cmd is not None and cmd.q_cmd is not None and ctl.mode == "velocity"
    same, _ = _controller(elbowroom_distances=True)
    av = same.options.avoidance
    assert (same.di, same.ds) == (av.d_safe, av.d_lim)
    with pytest.raises(InputError, match=r"control\.options\.ds"):
        _controller(di=0.1, ds=0.2)


@needs_peer
def test_crossing_closed_loop_tracks_and_keeps_the_ball_away(tmp_path: Path) -> None:
    neo = _crossing("neo", "kinematic", tmp_path)
    assert neo["error"] is None and neo["steps"] == 1000
    assert neo["ee_error_dynamic_max_m"] < 1e-3
    # The ball started 12 cm from the arm plane: it crosses within the second.
    near = "obstacles[0].center=[0.1505, 0.12, 0.477]"
    neo_near = _crossing("neo", "kinematic", tmp_path / "near", near)
    none_near = _crossing("none", "ideal", tmp_path / "near", near)
    assert neo_near["error"] is None and neo_near["ee_error_dynamic_max_m"] < 1e-3
    assert none_near["collisions"] > 0 and none_near["min_distance_m"] < 0.0
    assert neo_near["collisions"] == 0 and neo_near["min_distance_m"] > 0.02


@needs_peer
def test_collision_damper_rows_are_the_distance_rates() -> None:
    # Each row is -d'(q') of its (capsule, obstacle) pair: checked by finite differences.
    import pinocchio as pin

    from elbowroom.geometry import Sphere
    from elbowroom.scene.obstacles import obstacle_set

    ctl, q = _controller()
    obs = obstacle_set([Sphere(ctl.robot.link_pose(q, 4)[:3, 3] + [0.0, 0.12, 0.0], 0.05)])
    pin.computeJointJacobians(ctl._model, ctl._data, q)
    A, b, closest = ctl.collision_dampers(0.0, q, obs)
    d0, _, _ = ctl.pair_table(0.0, q, obs)
    near = [(int(c), int(j)) for c, j in np.argwhere(d0 < ctl.di)]
    h = 1e-7
    dqs = np.random.default_rng(1).normal(size=(3, ctl.n))
    rates = []
    for dq in dqs:
        d1, _, _ = ctl.pair_table(0.0, q + h * dq, obs)
        rates.append([(d1[c, j] - d0[c, j]) / h for c, j in near])
    R = np.array(rates)  # (3, pairs)
    kept = np.abs(R).max(axis=0) > 1e-6  # a pair no joint moves has no damper
    assert 0 < kept.sum() == len(b) and closest[0] == d0[:, 0].min()
    np.testing.assert_allclose(-(A @ dqs.T).T, R[:, kept], atol=1e-6)
    gap = np.array([d0[c, j] for c, j in near])[kept]
    np.testing.assert_allclose(b, ctl.xi * (gap - ctl.ds) / (ctl.di - ctl.ds), atol=1e-12)
