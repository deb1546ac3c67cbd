"""The arm against obstacles: Robot.proximity / ArmGeometry against per-pair references.

The reference for every check is independent of the batched code: capsule
ends from ``Robot.capsules_world`` (its own forward-kinematics path), one
:func:`elbowroom.distance` call per (capsule, obstacle) pair, Jacobians from
``Robot.point_jacobian`` and finite differences of the distance in ``q``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import elbowroom as er
from elbowroom.errors import InputError
from elbowroom.geometry import Box, Capsule, PointCloud, Sphere, distance
from elbowroom.scene.obstacles import Circle, ConstantVelocity, Obstacle, ObstacleSet, Waypoints
from elbowroom.scene.proximity import ArmGeometry, ArmProximity, arm_geometry, capsule_on_link


def scene(rng: np.random.Generator, cloud_points: int = 400) -> list[Obstacle]:
    """A mixed scene around the arm's workspace: every shape, every motion."""

    def c() -> np.ndarray:
        return rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 1.1])

    blob = c() + rng.normal(scale=0.05, size=(cloud_points, 3))
    return [
        Obstacle(Sphere(c(), rng.uniform(0.02, 0.1))),
        Obstacle(
            Sphere(c(), rng.uniform(0.02, 0.1)), ConstantVelocity(rng.normal(scale=0.2, size=3))
        ),
        Obstacle(Sphere(c(), 0.05), Circle(c(), 0.2, 3.0)),
        Obstacle(Capsule(c(), c(), 0.04), Waypoints([0, 1, 2], [c(), c(), c()])),
        Obstacle(Box(c(), rng.uniform(0.03, 0.15, 3), _rotation(rng))),
        Obstacle(Box(c(), rng.uniform(0.03, 0.15, 3)), ConstantVelocity([0.0, 0.1, 0.0])),
        Obstacle(PointCloud(blob), ConstantVelocity(rng.normal(scale=0.1, size=3))),
        Obstacle(PointCloud(np.zeros((0, 3)))),
    ]


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def reference(robot: er.Robot, q: np.ndarray, obstacles: list[Obstacle], t: float) -> list[Any]:
    A, B, r = arm_geometry(robot).capsules_world(q)
    caps = [Capsule(a, b, rr) for a, b, rr in zip(A, B, r, strict=True)]
    out = []
    for o in obstacles:
        shape = o.shape_at(t)
        res = [distance(cap, shape) for cap in caps]
        i = min(range(len(res)), key=lambda k: res[k].distance)
        out.append((i, res[i], [p.distance for p in res]))
    return out


def test_proximity_matches_pairwise_distances(robot: er.Robot) -> None:
    rng = np.random.default_rng(101)
    worst = 0.0
    for _ in range(25):
        obstacles = scene(rng)
        q = robot.random_configuration(rng)
        t = float(rng.uniform(0.0, 2.0))
        got = arm_geometry(robot).proximity(q, obstacles, t)
        ref = reference(robot, q, obstacles, t)
        assert len(got) == len(obstacles)
        for j, (g, (i, p, all_d)) in enumerate(zip(got, ref, strict=True)):
            assert g.obstacle == j
            if math.isinf(p.distance):
                assert math.isinf(g.distance) and g.capsule == -1 and g.link == -1
                continue
            worst = max(worst, abs(g.distance - p.distance))
            assert g.distance == pytest.approx(p.distance, abs=1e-9)
            assert all_d[g.capsule] == pytest.approx(p.distance, abs=1e-9)  # a minimizing capsule
            assert g.link == robot.capsules[g.capsule].link
            if sorted(all_d)[1] - all_d[i] > 1e-9 and abs(p.distance) > 1e-6:
                np.testing.assert_allclose(g.point_arm, p.point_a, atol=1e-9)
                np.testing.assert_allclose(g.point_obstacle, p.point_b, atol=1e-9)
                np.testing.assert_allclose(g.normal_obstacle_to_arm, p.normal, atol=1e-9)
            np.testing.assert_allclose(g.velocity_obstacle, obstacles[j].velocity(t))
    assert worst < 1e-9


def test_pair_table_matches_pairwise_distances(robot: er.Robot) -> None:
    rng = np.random.default_rng(5)
    geo = arm_geometry(robot)
    for _ in range(5):
        obstacles = scene(rng)
        q = robot.random_configuration(rng)
        table = geo.pairs(q, obstacles, 0.7)
        ref = reference(robot, q, obstacles, 0.7)
        assert table.distance.shape == (len(robot.capsules), len(obstacles))
        for j, (_, _, all_d) in enumerate(ref):
            np.testing.assert_allclose(table.distance[:, j], all_d, atol=1e-9)
        ok = np.isfinite(table.distance)
        gap = table.point_arm[ok] - table.point_obstacle[ok]
        np.testing.assert_allclose(gap, table.distance[ok][:, None] * table.normal[ok], atol=1e-9)


def test_distance_gradient_in_joint_space_is_normal_times_point_jacobian(robot: er.Robot) -> None:
    """d d_j / dq = n_j^T J_p(p_j): central differences (h = 1e-6) against Robot.point_jacobian."""
    rng = np.random.default_rng(7)
    h = 1e-6
    checked = 0
    while checked < 20:
        obstacles = scene(rng)[:7]  # the empty cloud has no gradient
        q = robot.random_configuration(rng)
        base = arm_geometry(robot).proximity(q, obstacles, 0.3)
        pairs = arm_geometry(robot).pairs(q, obstacles, 0.3).distance
        for j, p in enumerate(base):
            d_sorted = np.sort(pairs[:, j])
            if d_sorted[1] - d_sorted[0] < 1e-4 or abs(p.distance) < 1e-4:
                continue  # another capsule about as near: the minimum has a kink here
            J = robot.point_jacobian(q, p.link, p.point_arm, world=True)
            g = np.zeros(robot.n)
            for i in range(robot.n):
                e = np.zeros(robot.n)
                e[i] = h
                dp = arm_geometry(robot).proximity(q + e, obstacles, 0.3)[j].distance
                dm = arm_geometry(robot).proximity(q - e, obstacles, 0.3)[j].distance
                g[i] = (dp - dm) / (2 * h)
            assert np.abs(g - p.normal_obstacle_to_arm @ J).max() < 1e-6, (j, g)
        checked += 1


def test_large_point_cloud_is_exact(robots: dict[str, er.Robot]) -> None:
    robot = robots["panda"]
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 1.2], (50_000, 3))
    cloud = PointCloud(pts)
    for _ in range(5):
        q = robot.random_configuration(rng)
        (p,) = arm_geometry(robot).proximity(q, [cloud])
        A, B, r = arm_geometry(robot).capsules_world(q)
        best = math.inf
        for a, b, rr in zip(A, B, r, strict=True):
            ab = b - a
            s = np.clip((pts - a) @ ab / (ab @ ab), 0.0, 1.0)
            best = min(best, float(np.linalg.norm(pts - a - s[:, None] * ab, axis=1).min()) - rr)
        assert p.distance == pytest.approx(best, abs=1e-12)
        assert any(
            np.array_equal(p.point_obstacle, x)
            for x in pts[np.abs(pts - p.point_obstacle).sum(1) < 1e-12]
        )


def test_obstacle_set_and_list_agree(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    rng = np.random.default_rng(2)
    obstacles = scene(rng)
    s = ObstacleSet(obstacles)
    q = robot.random_configuration(rng)
    geo = arm_geometry(robot)
    a, b = geo.query(q, s, 1.1), geo.query(q, obstacles, 1.1)
    assert isinstance(a, ArmProximity)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    # Spheres only takes the fast path; mixed groups the general one: same numbers.
    spheres = [o for o in obstacles if isinstance(o.shape, Sphere)]
    fast = geo.query(q, spheres, 0.4)
    mixed = geo.query(q, [*spheres, obstacles[4]], 0.4)
    np.testing.assert_allclose(fast.distance, mixed.distance[: len(spheres)], atol=1e-15)
    np.testing.assert_allclose(fast.point_arm, mixed.point_arm[: len(spheres)], atol=1e-15)
    assert a.min_distance == pytest.approx(min(float(np.min(a.distance)), math.inf))
    assert geo.query(q, []).distance.shape == (0,)


def test_query_can_reuse_the_callers_kinematics(robots: dict[str, er.Robot]) -> None:
    import pinocchio as pin

    robot = robots["iiwa14"]
    geo = arm_geometry(robot)
    data = robot.model.createData()
    rng = np.random.default_rng(9)
    obstacles = ObstacleSet(scene(rng))
    for _ in range(5):
        q = robot.random_configuration(rng)
        pin.computeJointJacobians(robot.model, data, q)
        a, b = geo.query(q, obstacles, 0.2, data=data), geo.query(q, obstacles, 0.2)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
        per = a.per_obstacle()
        assert [p.obstacle for p in per] == list(range(len(obstacles)))
        assert per[0].distance == a.distance[0] and per[0].normal is per[0].normal_obstacle_to_arm


def test_sphere_on_a_capsule_axis_gets_a_valid_normal(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    q = np.zeros(7)  # the arm stands straight up along z
    (p,) = arm_geometry(robot).proximity(q, [Sphere([0.0, 0.0, 0.3], 0.02)])
    assert p.distance == pytest.approx(-0.07)
    assert abs(np.linalg.norm(p.normal) - 1.0) < 1e-12
    assert abs(p.normal[2]) < 1e-12  # orthogonal to the axis


def test_explicit_capsules(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    cap = capsule_on_link(robot, "link4", [0.0, 0.0, 0.0], [0.0, 0.1, 0.0], 0.03)
    geo = ArmGeometry(robot, [cap])
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = robot.random_configuration(rng)
        A, B, r = geo.capsules_world(q)
        T = robot.link_pose(q, "link4")
        np.testing.assert_allclose(A[0], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(B[0], T[:3, :3] @ [0.0, 0.1, 0.0] + T[:3, 3], atol=1e-12)
        assert r[0] == 0.03
    with pytest.raises(InputError, match=r"capsules\[0\]\.radius"):
        ArmGeometry(robot, [er.LinkCapsule(1, 1, np.zeros(3), np.ones(3), -0.1)])
    with pytest.raises(InputError, match=r"capsules\[0\]\.joint"):
        ArmGeometry(robot, [er.LinkCapsule(1, 99, np.zeros(3), np.ones(3), 0.1)])
    with pytest.raises(InputError, match=r"capsules\[0\]\.a"):
        ArmGeometry(robot, [er.LinkCapsule(1, 1, np.array([np.nan, 0, 0]), np.ones(3), 0.1)])
    with pytest.raises(InputError, match=r"capsule\.radius"):
        capsule_on_link(robot, 2, [0, 0, 0], [0, 0, 1], -1.0)


def test_joint_torque_and_point_velocities_match_point_jacobians(robot: er.Robot) -> None:
    rng = np.random.default_rng(4)
    geo = arm_geometry(robot)
    k = len(robot.capsules)
    for _ in range(10):
        q = robot.random_configuration(rng)
        dq = rng.normal(size=robot.n)
        caps = rng.integers(0, k, 4)
        pts = rng.uniform(-0.5, 0.5, (4, 3))
        F = rng.normal(size=(4, 3))
        ref_tau = np.zeros(robot.n)
        ref_v = np.zeros((4, 3))
        for i, c in enumerate(caps):
            J = robot.point_jacobian(q, robot.capsules[c].link, pts[i], world=True)
            ref_tau += J.T @ F[i]
            ref_v[i] = J @ dq
        joints = geo.joint[caps]
        np.testing.assert_array_equal(geo.link_joints(geo.link[caps]), joints)
        np.testing.assert_allclose(geo.joint_torque(q, pts, joints, F), ref_tau, atol=1e-12)
        np.testing.assert_allclose(geo.point_velocities(q, dq, pts, joints), ref_v, atol=1e-12)
    assert np.all(geo.joint_torque(q, pts, [-1] * 4, F) == 0.0)
    with pytest.raises(InputError, match="joints"):
        geo.joint_torque(q, pts, [99] * 4, F)
    with pytest.raises(InputError, match="joints"):
        geo.joint_torque(q, pts, [1, 2], F)


def test_builtin_capsules_are_sensible(robots: dict[str, er.Robot]) -> None:
    radii = {name: [c.radius for c in r.capsules] for name, r in robots.items()}
    assert all(0.04 <= x <= 0.05 for x in radii["seed7"])
    assert all(0.04 <= x <= 0.065 for x in radii["panda"])  # Panda castings ~0.11-0.13 m across
    assert all(0.055 <= x <= 0.08 for x in radii["iiwa14"])  # iiwa castings ~0.12-0.16 m across
    # The capsules form one chain from the base to the flange at any configuration.
    rng = np.random.default_rng(1)
    for r in robots.values():
        q = r.random_configuration(rng)
        A, B, _ = arm_geometry(r).capsules_world(q)
        joined = np.linalg.norm(A[1:] - B[:-1], axis=1)
        assert joined.max() < 1e-12, r.name
        np.testing.assert_allclose(B[-1], r.fk(q)[:3, 3], atol=1e-12)
        np.testing.assert_allclose(A[0], r.base[:3, 3], atol=1e-12)


def test_bad_input(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    obs = [Sphere([0.3, 0, 0.6], 0.05)]
    with pytest.raises(InputError, match="q"):
        arm_geometry(robot).proximity(np.zeros(6), obs)
    with pytest.raises(InputError, match="q"):
        arm_geometry(robot).proximity([0, 0, 0, np.nan, 0, 0, 0], obs)
    with pytest.raises(InputError, match=r"^t"):
        arm_geometry(robot).proximity(np.zeros(7), obs, t=float("nan"))
    with pytest.raises(InputError, match=r"obstacles\[0\]"):
        arm_geometry(robot).proximity(np.zeros(7), ["sphere"])  # type: ignore[list-item]
    # Lists and integer q are fine.
    assert arm_geometry(robot).proximity([0] * 7, obs)[0].distance == pytest.approx(
        0.3 - 0.045 - 0.05
    )
