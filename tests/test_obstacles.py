"""Obstacles: shapes bound to motions, translation of every shape, and the batched ObstacleSet."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from elbowroom.errors import ElbowroomError, InputError
from elbowroom.geometry import Box, Capsule, PointCloud, Sphere
from elbowroom.scene.obstacles import (
    Circle,
    ConstantVelocity,
    Obstacle,
    ObstacleSet,
    Static,
    Waypoints,
    as_obstacles,
)


def test_obstacle_binds_motion_to_its_shape() -> None:
    s = Sphere([1.0, 0.0, 0.5], 0.1)
    o = Obstacle(s)
    np.testing.assert_allclose(o.position(3.0), s.center)
    np.testing.assert_allclose(o.velocity(3.0), 0.0)
    assert not o.moving
    assert o.shape_at(3.0) is s
    o = Obstacle(s, ConstantVelocity([0.1, 0.0, 0.0]))
    assert o.moving
    np.testing.assert_allclose(o.position(2.0), [1.2, 0.0, 0.5])
    moved = o.shape_at(2.0)
    assert isinstance(moved, Sphere)
    np.testing.assert_allclose(moved.center, [1.2, 0.0, 0.5])
    # Capsules and boxes translate rigidly; their reference points follow the motion.
    cap = Capsule([0, 0, 0], [0, 0, 1], 0.05)
    oc = Obstacle(cap, Waypoints([0, 1], [[0, 0, 0.5], [1, 0, 0.5]]))
    c1 = oc.shape_at(1.0)
    assert isinstance(c1, Capsule)
    np.testing.assert_allclose(c1.a, [1, 0, 0])
    np.testing.assert_allclose(c1.b, [1, 0, 1])
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    ob = Obstacle(Box([0, 0, 0], [0.1, 0.2, 0.3], R), Circle([0, 0, 0], 1.0, 4.0))
    b1 = ob.shape_at(1.0)
    assert isinstance(b1, Box)
    np.testing.assert_allclose(b1.center, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(b1.R, R)
    pc = Obstacle(PointCloud([[0, 0, 0], [2, 0, 0]]), ConstantVelocity([0, 1, 0]))
    moved_pc = pc.shape_at(1.0)
    assert isinstance(moved_pc, PointCloud)
    np.testing.assert_allclose(moved_pc.points, [[0, 1, 0], [2, 1, 0]])


def test_obstacle_set_groups_and_offsets() -> None:
    obs = [
        Sphere([0, 0, 0], 0.1),
        Obstacle(Box([1, 0, 0], [0.1, 0.1, 0.1]), ConstantVelocity([0, 0, 1])),
        Obstacle(Sphere([0, 1, 0], 0.2), Circle([0, 1, 0], 0.5, 1.0)),
        Capsule([0, 0, 0], [1, 1, 1], 0.05),
        PointCloud([[0, 0, 0]]),
        Obstacle(Sphere([5, 5, 5], 0.1), Static([0, 0, 2])),
    ]
    s = ObstacleSet(obs)
    assert len(s) == 6
    assert s.spheres.tolist() == [0, 2, 5]
    assert s.indices(Box).tolist() == [1]
    assert s.indices(Capsule).tolist() == [3]
    assert s.indices(PointCloud).tolist() == [4]
    off, vel = s.offsets(0.25)
    np.testing.assert_allclose(off[1], [0, 0, 0.25])
    np.testing.assert_allclose(vel[1], [0, 0, 1])
    np.testing.assert_allclose(off[2], s.obstacles[2].offset(0.25))
    np.testing.assert_allclose(vel[2], s.obstacles[2].velocity(0.25))
    np.testing.assert_allclose(off[5], [-5, -5, -3])  # static, away from its shape's home
    np.testing.assert_allclose(off[[0, 3, 4]], 0.0)


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: Obstacle("sphere"), "obstacle.shape"),  # type: ignore[arg-type]
        (lambda: Obstacle(Sphere([0, 0, 0], 1), motion=3.0), "obstacle.motion"),
        (lambda: as_obstacles([Sphere([0, 0, 0], 1), (1, 2, 3)]), "obstacles[1]"),
    ],
)
def test_bad_obstacles_raise_input_errors(build: Any, field: str) -> None:
    with pytest.raises(InputError) as err:
        build()
    assert err.value.field == field
    assert isinstance(err.value, ElbowroomError)
