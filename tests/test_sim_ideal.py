"""The ideal plant: agreement with MuJoCo, integrator order, substeps, geometric contacts."""

from __future__ import annotations

import numpy as np
import pytest

import elbowroom as er
from elbowroom.geometry import Sphere
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle
from elbowroom.sim import IdealPlant, MujocoPlant, Payload

Q0 = np.array([0.2, 0.6, -0.3, -1.3, 0.4, 0.8, 0.1])
AMPLITUDE = np.array([0.3, 0.2, 0.3, 0.3, 0.4, 0.4, 0.5])
DT = 1e-3


@pytest.fixture(scope="module")
def seed7() -> er.Robot:
    return er.load_robot("seed7")


def _torques(robot: er.Robot, seconds: float = 1.0) -> list[np.ndarray]:
    """Open-loop torques: inverse dynamics of q0 + A (1 - cos(pi t)) at the middle of each period."""
    w = np.pi
    out = []
    for k in range(round(seconds / DT)):
        t = (k + 0.5) * DT
        q = Q0 + AMPLITUDE * (1 - np.cos(w * t))
        dq = AMPLITUDE * w * np.sin(w * t)
        ddq = AMPLITUDE * w * w * np.cos(w * t)
        out.append(robot.inverse_dynamics(q, dq, ddq))
    return out


def _run(
    plant: IdealPlant | MujocoPlant, torques: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    plant.reset(Q0)
    for tau in torques:
        plant.step(tau, DT)
    return plant.state()


@pytest.fixture(scope="module")
def torques(seed7: er.Robot) -> list[np.ndarray]:
    return _torques(seed7)


def test_ideal_rk4_agrees_with_mujoco_rk4(seed7: er.Robot, torques: list[np.ndarray]) -> None:
    """Same torque sequence for 1 s at 1 ms: the plants agree to 1e-9 rad (measured ~1e-14)."""
    qi, dqi = _run(IdealPlant(seed7, integrator="RK4"), torques)
    qm, dqm = _run(MujocoPlant(seed7, integrator="RK4"), torques)
    assert np.abs(qi - Q0).max() > 0.3  # the arm really moved
    assert np.abs(qi - qm).max() < 1e-9
    assert np.abs(dqi - dqm).max() < 1e-8


def test_semi_implicit_euler_is_mujocos_euler(seed7: er.Robot, torques: list[np.ndarray]) -> None:
    qi, _ = _run(IdealPlant(seed7, integrator="Euler"), torques)
    qm, _ = _run(MujocoPlant(seed7, integrator="Euler"), torques)
    assert np.abs(qi - qm).max() < 1e-9


def test_open_loop_torques_reproduce_the_motion(seed7: er.Robot, torques: list[np.ndarray]) -> None:
    q, _ = _run(IdealPlant(seed7), torques)
    expected = Q0 + AMPLITUDE * (1 - np.cos(np.pi * 1.0))
    assert np.abs(q - expected).max() < 1e-3


def test_substeps_converge(seed7: er.Robot, torques: list[np.ndarray]) -> None:
    """Euler's error falls ~10x with 10 substeps; RK4 is converged at 1 ms (change < 1e-8 rad)."""
    ref, _ = _run(IdealPlant(seed7, integrator="RK4", substeps=4), torques)
    rk4, _ = _run(IdealPlant(seed7, integrator="RK4"), torques)
    e1, _ = _run(IdealPlant(seed7, integrator="Euler"), torques)
    e10, _ = _run(IdealPlant(seed7, integrator="Euler", substeps=10), torques)
    assert np.abs(rk4 - ref).max() < 1e-8
    err1 = np.abs(e1 - ref).max()
    err10 = np.abs(e10 - ref).max()
    assert err1 > 1e-3
    assert 0.07 < err10 / err1 < 0.13


def test_ideal_plant_copies_the_model(seed7: er.Robot) -> None:
    plant = IdealPlant(seed7, payload=Payload(mass=2.0))
    assert plant.model is not seed7.model
    assert seed7.model.inertias[7].mass == pytest.approx(0.2)
    assert plant.model.inertias[7].mass == pytest.approx(2.2)


def test_penetration_is_reported_as_a_contact(seed7: er.Robot) -> None:
    """A ball moving through the upper arm: contacts exactly while the signed distance is < 0."""
    q0 = np.zeros(7)  # arm upright: upper arm capsule along z from 0.09 to 0.45 m, radius 0.05
    ball = Obstacle(Sphere([-0.2, 0.0, 0.3], 0.05), ConstantVelocity([0.2, 0.0, 0.0]))
    plant = IdealPlant(seed7, [ball])
    plant.reset(q0)
    seen = []
    for k in range(2000):
        t = k * DT
        plant.move_obstacles(t)
        plant.step(seed7.gravity(q0), DT)
        seen.append(len(plant.contacts()))
    first = seen.index(1)
    # the ball's surface touches the capsule when its centre is 0.1 m from the axis: at t = 0.5 s
    assert abs(first * DT - 0.5) <= 2 * DT
    c = IdealPlant(seed7, [ball])
    c.reset(q0)
    c.move_obstacles(1.0)
    c.step(seed7.gravity(q0), DT)
    (contact,) = c.contacts()
    assert contact.obstacle == 0
    assert seed7.capsules[contact.capsule].joint == 3
    assert contact.depth == pytest.approx(0.1, abs=1e-6)
