"""A camera cloud whose sample queries find no point within the subset bound (regression)."""

from __future__ import annotations

import numpy as np

import elbowroom as er
from elbowroom.geometry.cloud import segments_to_cloud_fallback
from elbowroom.geometry.shapes import Sphere
from elbowroom.scene.camera import Camera
from elbowroom.scene.obstacles import Obstacle
from elbowroom.scene.proximity import arm_geometry


def test_sparse_camera_cloud_matches_brute_force() -> None:
    robot = er.load_robot("seed7")
    q = np.radians([-29.1, 36.8, 0, -49.1, 0, 94.1, -29.1])
    ball = Obstacle(Sphere([0.1665, 0.0732, 0.3891], 0.05))
    cam = Camera.look_at([0.8, -0.6, 0.9], [0.1665, 0.0732, 0.3891], fov_deg=45)
    seen = cam.frame(0, [ball]).as_obstacle()
    got = arm_geometry(robot).proximity(q, [seen])[0].distance
    a, b, r = arm_geometry(robot).capsules_world(q)
    assert abs(got - segments_to_cloud_fallback(a, b, r, seen.shape)[0]) < 1e-12
