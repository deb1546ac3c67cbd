"""Velocity-level variant and the baselines, on ideal plants."""

from __future__ import annotations

import math

import numpy as np
import pytest

import elbowroom as er
from elbowroom.control.baselines import GradientProjection, NoAvoidance, VelocityDamperQP
from elbowroom.control.config import Avoidance, ControlOptions, TaskGains
from elbowroom.control.kinematic import VelocityController
from elbowroom.control.registry import CONTROLLERS, make_controller
from elbowroom.errors import ElbowroomError, MissingExtraError
from elbowroom.geometry.shapes import Sphere
from elbowroom.scene.obstacles import Obstacle, Waypoints, obstacle_set
from plant import simulate
from test_controller import beside_elbow, line_from

Q_ELBOW = np.radians([0, 50, 0, 25, 0, 40, 0])


@pytest.fixture(scope="module")
def seed7() -> er.Robot:
    return er.load_robot("seed7")


def kinematic_run(
    robot: er.Robot, ctl: object, q0: np.ndarray, steps: int, obstacles: object = ()
) -> dict[str, np.ndarray]:
    """A perfect velocity-controlled arm: q follows q_cmd exactly."""
    q = q0.copy()
    dq = np.zeros(robot.n)
    ctl.reset(q)  # type: ignore[attr-defined]
    out: dict[str, list[object]] = {"err": [], "d": [], "psi": [], "q": []}
    for k in range(steps):
        cmd = ctl.step(k * 1e-3, q, dq, obstacles)  # type: ignore[attr-defined]
        out["err"].append(cmd.info.ee_error)
        out["d"].append(cmd.info.distances.min() if cmd.info.distances.size else np.inf)
        out["psi"].append(cmd.info.psi)
        out["q"].append(q.copy())
        dq = cmd.dq_cmd
        q = cmd.q_cmd
    return {k: np.array(v) for k, v in out.items()}


def test_velocity_controller_tracks_and_avoids(seed7: er.Robot) -> None:
    ref = line_from(seed7, Q_ELBOW, [0.0, 0.0, 0.01], 1.0)
    free = VelocityController(
        seed7,
        ref,
        ControlOptions(gains=TaskGains(kp=20.0, kd=0.0), avoidance=Avoidance(enabled=False)),
    )
    log = kinematic_run(seed7, free, Q_ELBOW, 1200)
    assert log["err"].max() < 1e-5
    assert free.mode == "velocity"
    obs = obstacle_set([beside_elbow(seed7, Q_ELBOW, 0.015)])
    ctl = VelocityController(
        seed7, ref, ControlOptions(gains=TaskGains(kp=20.0, kd=0.0), avoidance=Avoidance(D_N=5.0))
    )
    log = kinematic_run(seed7, ctl, Q_ELBOW, 3000, obs)
    turn = math.degrees(np.unwrap(log["psi"])[-1] - log["psi"][0])
    assert abs(turn) > 20.0 and log["d"][-1] > 0.045
    assert log["err"].max() < 1e-4
    assert np.all(np.abs(np.diff(log["q"], axis=0)) <= seed7.dq_max * 1e-3 + 1e-12)


def test_no_avoidance_leaves_the_elbow_alone(seed7: er.Robot) -> None:
    obs = obstacle_set([beside_elbow(seed7, Q_ELBOW, 0.015)])
    ref = line_from(seed7, Q_ELBOW, [0.0, 0.0, 0.01], 1.0)
    log = simulate(seed7, NoAvoidance(seed7, ref), Q_ELBOW, 1500, obs)
    assert abs(log["psi"][-1] - log["psi"][0]) < 1e-3
    assert log["d"][-1] < 0.025, "nothing pushed the arm away"
    assert not log["emergency"].any()


def test_gradient_projection_escapes_in_the_null_space(seed7: er.Robot) -> None:
    obs = obstacle_set([beside_elbow(seed7, Q_ELBOW, 0.015)])
    ref = line_from(seed7, Q_ELBOW, [0.0, 0.0, 0.01], 1.0)
    log = simulate(seed7, GradientProjection(seed7, ref), Q_ELBOW, 2500, obs)
    assert log["d"][-1] > 0.045
    # The escape drives a joint to its velocity limit, where it is held (saturated):
    # the task then gives a little (measured 0.14 mm).
    assert log["err"].max() < 3e-4


def test_qp_dampers_keep_the_distance(seed7: er.Robot) -> None:
    """A ball driven at the elbow: the dampers never let the distance below d_lim."""
    q = Q_ELBOW
    start = beside_elbow(seed7, q, 0.06).shape.center
    _, E, _ = seed7.srs_points(q)
    target = E + (start - E) * 0.55
    ball = Obstacle(Sphere(start, 0.03), Waypoints([0.0, 2.0, 3.0], [start, target, target]))
    ref = line_from(seed7, q, [0.0, 0.0, 0.01], 1.0)
    ctl = VelocityDamperQP(seed7, ref)
    log = kinematic_run(seed7, ctl, q, 3000, obstacle_set([ball]))
    assert log["d"].min() >= 0.01 - 1e-4, log["d"].min()
    assert log["err"].max() < 1e-3
    assert ctl.qp_failures == 0


def test_velocity_gain_must_be_stable(seed7: er.Robot) -> None:
    ref = line_from(seed7, Q_ELBOW, [0.0, 0.0, 0.01], 1.0)
    with pytest.raises(ElbowroomError, match=r"gains\.kp.*unstable"):
        VelocityController(seed7, ref, ControlOptions())


def test_registry(seed7: er.Robot) -> None:
    ref = line_from(seed7, Q_ELBOW, [0.0, 0.0, 0.01], 1.0)
    for name in CONTROLLERS:
        try:
            ctl = make_controller(name, seed7, ref)
        except MissingExtraError as exc:  # a peer (neo) without its extra: said, not faked
            assert name == "neo" and "elbowroom[peers]" in str(exc)
            continue
        assert ctl.mode in ("torque", "velocity")
    with pytest.raises(ElbowroomError, match="unknown controller 'osc'"):
        make_controller("osc", seed7, ref)
