"""The plant interface: torque clipping, the velocity servo, realism options, the plant factory."""

from __future__ import annotations

import math

import numpy as np
import pytest

import elbowroom as er
from elbowroom.errors import InputError, UnknownNameError
from elbowroom.sim.plant import Friction, Payload, SimulationError, VelocityCommand
from elbowroom.sim.plants import make_plant

Q0 = np.array([0.2, 0.6, -0.3, -1.3, 0.4, 0.8, 0.1])


@pytest.fixture(scope="module")
def seed7() -> er.Robot:
    return er.load_robot("seed7")


@pytest.mark.parametrize("name", ["ideal", "mujoco"])
def test_gravity_torque_holds_the_arm(seed7: er.Robot, name: str) -> None:
    plant = make_plant(name, seed7, integrator="RK4")
    plant.reset(Q0)
    for _ in range(200):
        plant.step(seed7.gravity(plant.state()[0]), 1e-3)
    q, _ = plant.state()
    assert np.abs(q - Q0).max() < 1e-9
    assert plant.time == pytest.approx(0.2)


@pytest.mark.parametrize("name", ["ideal", "mujoco"])
def test_torques_are_clipped_to_the_limits(seed7: er.Robot, name: str) -> None:
    plant = make_plant(name, seed7)
    plant.reset(Q0)
    applied = plant.step(np.full(7, 1e4), 1e-3)
    np.testing.assert_array_equal(applied, seed7.tau_max)


def test_non_finite_torque_is_refused(seed7: er.Robot) -> None:
    plant = make_plant("ideal", seed7)
    plant.reset(Q0)
    with pytest.raises(SimulationError, match="not finite"):
        plant.step(np.full(7, np.nan), 1e-3)
    with pytest.raises(InputError, match="shape"):
        plant.step(np.zeros(3), 1e-3)


@pytest.mark.parametrize("name", ["ideal", "mujoco"])
def test_velocity_servo_follows_a_ramp(seed7: er.Robot, name: str) -> None:
    """q_cmd moving at 0.2 rad/s on joint 1: after 1 s the servo lags by < 2 mrad (20 Hz, zeta 1)."""
    plant = make_plant(name, seed7, integrator="RK4", substeps=2)
    plant.reset(Q0)
    rate = np.zeros(7)
    rate[0] = 0.2
    dt = 1e-3
    for k in range(1000):
        plant.step(VelocityCommand(Q0 + rate * (k + 1) * dt, rate), dt)
    q, dq = plant.state()
    assert abs(q[0] - (Q0[0] + 0.2)) < 2e-3
    assert abs(dq[0] - 0.2) < 1e-3
    assert np.abs(q[1:] - Q0[1:]).max() < 2e-3


@pytest.mark.parametrize("name", ["ideal", "mujoco"])
def test_servo_settles_as_a_critically_damped_20_hz_system(seed7: er.Robot, name: str) -> None:
    """From 1e-4 rad off on every joint (small enough not to saturate), holding q_cmd:
    e(t) = e0 (1 + w t) exp(-w t), w = 2 pi 20 rad/s, on every joint. The servo torque is held
    over each plant step: at 10 kHz that costs < 1 % (at 1 kHz the decay is ~6 % faster)."""
    plant = make_plant(name, seed7, integrator="RK4", substeps=10)
    plant.reset(Q0 + 1e-4)
    w = 2 * math.pi * 20.0
    for k in range(1, 101):
        plant.step(VelocityCommand(Q0, np.zeros(7)), 1e-3)
        if k in (20, 50, 100):
            t = k * 1e-3
            expected = 1e-4 * (1 + w * t) * math.exp(-w * t)
            err = plant.state()[0] - Q0
            np.testing.assert_allclose(err, expected, rtol=0.01, atol=2e-8)


def test_friction_arrays_and_errors() -> None:
    v, c = Friction(viscous=0.5, coulomb=[0, 1, 2]).arrays(3)
    np.testing.assert_array_equal(v, [0.5, 0.5, 0.5])
    np.testing.assert_array_equal(c, [0, 1, 2])
    with pytest.raises(InputError, match=r"sim\.friction\.viscous"):
        Friction(viscous=-1).arrays(3)
    with pytest.raises(InputError, match=r"sim\.friction\.coulomb"):
        Friction(coulomb=[1, 2]).arrays(3)


@pytest.mark.parametrize("name", ["ideal", "mujoco"])
def test_viscous_friction_slows_a_free_joint(seed7: er.Robot, name: str) -> None:
    """Joint 7 spun at 1 rad/s under gravity compensation: extra F_v decays its speed."""
    dq0 = np.zeros(7)
    dq0[6] = 1.0
    speeds = []
    for fv in (0.0, 0.002):
        plant = make_plant(name, seed7, integrator="RK4", friction=Friction(viscous=fv))
        plant.reset(Q0, dq0)
        for _ in range(100):
            plant.step(seed7.gravity(plant.state()[0]), 1e-3)
        speeds.append(plant.state()[1][6])
    assert speeds[0] > 0.95
    assert speeds[1] < 0.9 * speeds[0]


def test_payload_validation_and_inertia(seed7: er.Robot) -> None:
    with pytest.raises(InputError, match=r"sim\.payload\.mass"):
        Payload(mass=0.0)
    with pytest.raises(InputError, match=r"sim\.payload\.com"):
        Payload(mass=1.0, com=(0.0, 0.0))  # type: ignore[arg-type]
    p = Payload(mass=2.0, com=(0.0, 0.0, 0.05))
    np.testing.assert_allclose(p.principal, 0.4 * 2.0 * 0.03**2)
    joint, inertia = p.inertia_in_joint(seed7)
    assert joint == seed7.n
    np.testing.assert_allclose(inertia.lever, [0.0, 0.0, 0.15 + 0.05])


@pytest.mark.parametrize("name", ["ideal", "mujoco"])
def test_payload_sags_an_arm_held_by_the_nominal_gravity_torque(seed7: er.Robot, name: str) -> None:
    """1 kg the model does not know, arm reaching out: held by G_nom(q) the tool drops (mostly the wrist)."""
    q0 = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    drops = []
    for payload in (None, Payload(mass=1.0)):
        plant = make_plant(name, seed7, integrator="RK4", payload=payload)
        plant.reset(q0)
        for _ in range(200):
            plant.step(seed7.gravity(plant.state()[0]), 1e-3)
        drops.append(seed7.fk(q0)[2, 3] - seed7.fk(plant.state()[0])[2, 3])
    assert abs(drops[0]) < 1e-9
    assert drops[1] > 0.05  # measured 0.096 m in 0.2 s


def test_both_plants_sag_the_same_under_a_payload(seed7: er.Robot) -> None:
    q0 = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    out = []
    for name in ("ideal", "mujoco"):
        plant = make_plant(
            name, seed7, integrator="RK4", payload=Payload(mass=1.0, com=(0, 0, 0.05))
        )
        plant.reset(q0)
        for _ in range(200):
            plant.step(seed7.gravity(plant.state()[0]), 1e-3)
        out.append(plant.state()[0])
    assert np.abs(out[0] - out[1]).max() < 1e-9


def test_make_plant_names(seed7: er.Robot) -> None:
    with pytest.raises(UnknownNameError, match="known: mujoco, ideal"):
        make_plant("bullet", seed7)
    with pytest.raises(InputError, match=r"sim\.integrator"):
        make_plant("ideal", seed7, integrator="implicitfast")
    with pytest.raises(InputError, match=r"sim\.integrator"):
        make_plant("mujoco", seed7, integrator="rk4")
    with pytest.raises(InputError, match=r"sim\.substeps"):
        make_plant("ideal", seed7, substeps=0)
