"""Obstacles as MuJoCo mocap bodies: one body and geom per sphere, capsule and box, sizes and collision bits."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import elbowroom as er
from elbowroom.geometry import Box, Capsule, PointCloud, Sphere
from elbowroom.robot.mujoco_export import (
    ARM_CONAFFINITY,
    ARM_CONTYPE,
    OBSTACLE_CONAFFINITY,
    OBSTACLE_CONTYPE,
)
from elbowroom.scene.obstacles import Obstacle
from elbowroom.sim.mjscene import add_obstacles, add_payload, obstacle_body_name
from elbowroom.sim.plant import Payload


@pytest.fixture(scope="module")
def seed7() -> er.Robot:
    return er.load_robot("seed7")


def _rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def test_each_shape_becomes_a_mocap_body(seed7: er.Robot) -> None:
    obstacles = [
        Obstacle(Sphere([0.5, 0.0, 0.4], 0.05)),
        Obstacle(PointCloud(np.ones((3, 3)))),
        Obstacle(Capsule([0.3, -0.1, 0.2], [0.3, 0.1, 0.2], 0.02)),
        Obstacle(Box([0.0, 0.6, 0.3], [0.1, 0.05, 0.02], _rot_z(30))),
    ]
    spec = mujoco.MjSpec.from_string(seed7.to_mjcf())
    bodies = add_obstacles(spec, obstacles)
    assert [b.obstacle for b in bodies] == [0, 2, 3]
    assert bodies[1].body == obstacle_body_name(2) == "obstacle2"
    model = spec.compile()
    assert model.nmocap == 3
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    sphere = model.geom("obstacle0_geom")
    assert sphere.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
    assert sphere.size[0] == pytest.approx(0.05)
    np.testing.assert_allclose(data.geom("obstacle0_geom").xpos, [0.5, 0.0, 0.4])
    cap = model.geom("obstacle2_geom")
    assert cap.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE
    np.testing.assert_allclose(cap.size[:2], [0.02, 0.1])  # radius, half length
    axis = data.geom("obstacle2_geom").xmat.reshape(3, 3)[:, 2]
    assert abs(abs(axis @ [0, 1, 0]) - 1) < 1e-9
    box = model.geom("obstacle3_geom")
    assert box.type[0] == mujoco.mjtGeom.mjGEOM_BOX
    np.testing.assert_allclose(box.size, [0.1, 0.05, 0.02])
    np.testing.assert_allclose(
        data.geom("obstacle3_geom").xmat.reshape(3, 3), _rot_z(30), atol=1e-9
    )
    for name in ("obstacle0_geom", "obstacle2_geom", "obstacle3_geom"):
        g = model.geom(name)
        assert (g.contype[0], g.conaffinity[0]) == (OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY)
    # arm-obstacle pairs collide; arm-arm and obstacle-obstacle pairs never do
    assert ARM_CONTYPE & OBSTACLE_CONAFFINITY or OBSTACLE_CONTYPE & ARM_CONAFFINITY
    assert not (ARM_CONTYPE & ARM_CONAFFINITY)
    assert not (OBSTACLE_CONTYPE & OBSTACLE_CONAFFINITY)


def test_obstacles_do_not_collide_with_each_other(seed7: er.Robot) -> None:
    overlapping = [Obstacle(Sphere([1.0, 1.0, 1.0], 0.1)), Obstacle(Sphere([1.05, 1.0, 1.0], 0.1))]
    spec = mujoco.MjSpec.from_string(seed7.to_mjcf())
    add_obstacles(spec, overlapping)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0


def test_payload_hangs_at_the_end_effector_site(seed7: er.Robot) -> None:
    spec = mujoco.MjSpec.from_string(seed7.to_mjcf())
    add_payload(spec, Payload(mass=0.7, com=(0.0, 0.0, 0.1)))
    model = spec.compile()
    data = mujoco.MjData(model)
    q = np.array([0.3, 0.5, -0.2, -1.0, 0.4, 0.6, 0.2])
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    T = seed7.fk(q)
    np.testing.assert_allclose(data.body("payload").xipos, T[:3, 3] + T[:3, 2] * 0.1, atol=1e-9)
    assert model.body("payload").mass[0] == pytest.approx(0.7)
