"""SimLog: allocation, truncation, and the ground truth computed after the run."""

from __future__ import annotations

import numpy as np
import pytest

import elbowroom as er
from elbowroom.geometry import Sphere
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle
from elbowroom.scene.proximity import arm_geometry
from elbowroom.sim.log import STATUS_CODES, SimLog


def test_allocate_shapes_and_optional_columns() -> None:
    log = SimLog.allocate(10, 7, 1e-3, k=3, kc=1, r=1, mode="velocity", noise=True)
    assert log.q.shape == (10, 7) and log.x.shape == (10, 4, 4)
    assert log.d.shape == (10, 3) and log.d_seen.shape == (10, 1) and log.f_N.shape == (10, 1)
    assert log.tau_cmd is None and log.q_cmd is not None and log.dq_cmd is not None
    assert log.q_meas is not None and log.dq_meas is not None
    np.testing.assert_allclose(log.t, np.arange(10) * 1e-3)
    assert set(STATUS_CODES) == {"tracking", "emergency", "finished", "invalid_state"}
    torque = SimLog.allocate(4, 3, 0.002)
    assert torque.tau_cmd is not None and torque.q_cmd is None and torque.q_meas is None
    assert "q_cmd" not in torque.arrays() and "tau_cmd" in torque.arrays()


def test_truncate_cuts_every_array() -> None:
    log = SimLog.allocate(10, 7, 1e-3, k=1, kc=1, r=1)
    log.truncate(4)
    assert log.steps == 4 and log.duration == pytest.approx(0.004)
    assert all(a.shape[0] == 4 for a in log.arrays().values())


def test_finalize_computes_the_ground_truth() -> None:
    robot = er.load_robot("seed7")
    rng = np.random.default_rng(3)
    T = 6
    ball = Obstacle(Sphere([0.4, 0.0, 0.5], 0.05), ConstantVelocity([0.0, 0.1, 0.0]))
    log = SimLog.allocate(T, 7, 0.01, k=1)
    log.steps = T
    log.q = np.array([robot.random_configuration(rng) for _ in range(T)])
    log.dq = rng.normal(size=(T, 7))
    log.dq_end = rng.normal(size=7)
    target = robot.fk(log.q[0])
    target[:3, 3] += [0.003, -0.004, 0.0]
    log.x_d[:] = target
    log.finalize(robot, (ball,))
    for i in range(T):
        np.testing.assert_allclose(log.x[i], robot.fk(log.q[i]), atol=1e-12)
        assert log.psi[i] == pytest.approx(robot.arm_angle(log.q[i]), abs=1e-12)
        (p,) = arm_geometry(robot).proximity(log.q[i], [ball], float(log.t[i]))
        assert log.d[i, 0] == pytest.approx(p.distance, abs=1e-12)
    assert log.ee_error[0] == pytest.approx(0.005, abs=1e-12)
    assert log.ee_rot_error[0] == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(log.ddq[-1], (log.dq_end - log.dq[-1]) / 0.01)
    np.testing.assert_allclose(log.ddq[0], (log.dq[1] - log.dq[0]) / 0.01)
