"""The MuJoCo plant: joint mapping, substeps and timestep, mocap obstacles, contact counting, friction."""

from __future__ import annotations

import numpy as np
import pytest

import elbowroom as er
from elbowroom.geometry import Box, Capsule, Sphere
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle
from elbowroom.sim import Friction, MujocoPlant, Payload

DT = 1e-3


@pytest.fixture(scope="module")
def seed7() -> er.Robot:
    return er.load_robot("seed7")


def test_state_round_trip_and_time(seed7: er.Robot) -> None:
    q0 = np.array([0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7])
    dq0 = np.linspace(-0.3, 0.3, 7)
    plant = MujocoPlant(seed7, substeps=4)
    plant.reset(q0, dq0)
    q, dq = plant.state()
    np.testing.assert_array_equal(q, q0)
    np.testing.assert_array_equal(dq, dq0)
    plant.step(seed7.gravity(q0), DT)
    assert plant.model.opt.timestep == pytest.approx(DT / 4)
    assert plant.data.time == pytest.approx(DT)
    assert plant.time == pytest.approx(DT)


def test_mocap_obstacles_follow_their_motion(seed7: er.Robot) -> None:
    moving = Obstacle(Sphere([0.5, 0.5, 0.5], 0.05), ConstantVelocity([0.1, 0.0, -0.2]))
    plant = MujocoPlant(seed7, [moving, Obstacle(Capsule([1, 1, 0], [1, 1, 0.2], 0.03))])
    plant.reset(np.zeros(7))
    plant.move_obstacles(2.0)
    k = plant.model.body("obstacle0").mocapid[0]
    np.testing.assert_allclose(plant.data.mocap_pos[k], [0.7, 0.5, 0.1])
    k1 = plant.model.body("obstacle1").mocapid[0]
    np.testing.assert_allclose(plant.data.mocap_pos[k1], [1.0, 1.0, 0.1])


def _hold(plant: MujocoPlant, robot: er.Robot, q0: np.ndarray, seconds: float) -> list[int]:
    """Computed-torque hold at q0 (30 rad/s, critically damped); contacts per period."""
    counts = []
    for k in range(round(seconds / DT)):
        plant.move_obstacles(k * DT)
        q, dq = plant.state()
        tau = robot.inverse_dynamics(q, dq, 900.0 * (q0 - q) - 60.0 * dq)
        plant.step(tau, DT)
        counts.append(len(plant.contacts()))
    return counts


@pytest.mark.parametrize(
    "shape",
    [
        Sphere([-0.2, 0.0, 0.3], 0.05),
        Capsule([-0.2, -0.1, 0.3], [-0.2, 0.1, 0.3], 0.05),
        Box([-0.2, 0.0, 0.3], [0.05, 0.1, 0.1]),
    ],
    ids=["sphere", "capsule", "box"],
)
def test_contact_counting_when_a_shape_is_driven_into_a_link(
    seed7: er.Robot, shape: object
) -> None:
    """The shape moves at 0.2 m/s toward the upright upper arm; its surface reaches the capsule at t = 0.5 s."""
    q0 = np.zeros(7)
    obstacle = Obstacle(shape, ConstantVelocity([0.2, 0.0, 0.0]))  # type: ignore[arg-type]
    plant = MujocoPlant(seed7, [obstacle])
    plant.reset(q0)
    counts = _hold(plant, seed7, q0, 0.7)
    first = next(k for k, c in enumerate(counts) if c)
    assert abs(first * DT - 0.5) <= 3 * DT
    assert all(c == 0 for c in counts[:first])
    after = np.array(counts[first:]) > 0
    assert after.mean() > 0.7  # the arm yields and is hit again: contact most of the time
    contact = plant.contacts()[0]
    assert contact.obstacle == 0
    assert seed7.capsules[contact.capsule].joint == 3  # the upper arm
    assert contact.depth > 0.0
    # the arm is pushed: contact forces act on the plant
    assert np.abs(plant.state()[0] - q0).max() > 1e-4


def test_point_clouds_get_no_body_and_no_contacts(seed7: er.Robot) -> None:
    cloud = er.geometry.PointCloud(np.tile([0.0, 0.0, 0.3], (5, 1)))
    plant = MujocoPlant(seed7, [Obstacle(cloud), Obstacle(Sphere([2, 0, 0], 0.1))])
    assert [b.obstacle for b in plant.bodies] == [1]
    plant.reset(np.zeros(7))
    assert _hold(plant, seed7, np.zeros(7), 0.01) == [0] * 10


def test_extra_friction_goes_into_the_model(seed7: er.Robot) -> None:
    plant = MujocoPlant(seed7, friction=Friction(viscous=[0.1] * 7, coulomb=0.5))
    np.testing.assert_allclose(plant.model.dof_damping[plant._vadr], 0.1)
    np.testing.assert_allclose(plant.model.dof_frictionloss[plant._vadr], 0.5)
    # Coulomb friction (a soft dry-friction constraint in MuJoCo) nearly holds a joint
    # against a torque below it: 0.3 N m on joint 1 moves it < 5 % as far as without.
    moved = []
    for extra in (None, Friction(coulomb=0.5)):
        p = MujocoPlant(seed7, friction=extra)
        p.reset(np.zeros(7))
        tau = seed7.gravity(np.zeros(7))
        tau[0] += 0.3
        for _ in range(100):
            p.step(tau, DT)
        moved.append(abs(p.state()[0][0]))
    assert moved[0] > 0.01
    assert moved[1] < 0.05 * moved[0]


def test_payload_body_is_added(seed7: er.Robot) -> None:
    plant = MujocoPlant(seed7, payload=Payload(mass=1.5, com=(0.0, 0.0, 0.02)))
    body = plant.model.body("payload")
    assert body.mass[0] == pytest.approx(1.5)
    assert plant.model.body_mass.sum() == pytest.approx(
        sum(seed7.model.inertias[j].mass for j in range(1, 8)) + 1.5
    )
