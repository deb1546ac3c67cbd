"""The repulsive law (SPEC §4), its potential, tau_v and f_N, and the relative velocity."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import elbowroom as er
from elbowroom.control.potential import (
    RepulsiveLaw,
    relative_velocity,
    repulsion,
    repulsive_force,
    repulsive_potential,
    self_motion_force,
)
from elbowroom.errors import ElbowroomError, InputError
from elbowroom.geometry import PointCloud, Sphere
from elbowroom.scene.obstacles import Circle, ConstantVelocity, Obstacle, ObstacleSet
from elbowroom.scene.proximity import arm_geometry

SEED = {"d_safe": 0.05, "d_lim": 0.01, "K": 6.0}


def test_seed_numbers() -> None:
    law = RepulsiveLaw(**SEED)
    assert law.f_max == pytest.approx(480.0, rel=1e-15)
    assert law.force(1.0 / 24.0) == pytest.approx(24.0, rel=1e-12)
    assert repulsive_force(1.0 / 24.0, **SEED) == pytest.approx(24.0, rel=1e-12)
    assert law.force(0.0417) == pytest.approx(6.0 * (1 / 0.0417 - 20.0))  # ~24 N at 41.7 mm
    # Giving f_max instead gives back K.
    assert pytest.approx(6.0, rel=1e-15) == RepulsiveLaw(0.05, 0.01, f_max=480.0).K
    assert law.total([1 / 24, 1 / 24, 1.0, math.inf]) == pytest.approx(48.0)


@pytest.mark.parametrize("params", [SEED, {"d_safe": 0.2, "d_lim": 0.03, "f_max": 50.0}])
def test_force_is_continuous_and_piecewise(params: dict[str, float]) -> None:
    law = RepulsiveLaw(**params)
    eps = 1e-12
    assert law.force(law.d_safe) == 0.0
    assert law.force(law.d_safe - eps) == pytest.approx(0.0, abs=1e-6)
    assert law.force(law.d_lim) == law.f_max
    assert law.force(law.d_lim + eps) == pytest.approx(law.f_max, rel=1e-8)
    d = np.linspace(-0.1, 0.3, 4001)
    f = law.force(d)
    assert np.all(np.diff(f) <= 1e-12)  # never increases with distance
    assert np.max(np.abs(np.diff(f))) < law.f_max * 0.05  # no jump on this grid
    mid = (d > law.d_lim) & (d < law.d_safe)
    np.testing.assert_allclose(f[mid], law.K * (1 / d[mid] - 1 / law.d_safe), rtol=1e-14)
    assert np.all(f[d <= law.d_lim] == law.f_max)
    assert np.all(f[d >= law.d_safe] == 0.0)


def test_force_is_vectorized_and_shape_preserving() -> None:
    law = RepulsiveLaw(**SEED)
    assert isinstance(law.force(0.03), float)
    assert isinstance(law.force(np.float64(0.03)), float)
    assert law.force(np.full((2, 3), 0.03)).shape == (2, 3)
    np.testing.assert_array_equal(law.force(np.array([math.inf, -1.0, 0.0])), [0.0, 480.0, 480.0])
    assert repulsive_force([0.02, 0.06], **SEED).tolist() == [law.force(0.02), 0.0]


def test_potential_is_the_integral_of_the_force() -> None:
    law = RepulsiveLaw(**SEED)
    d = np.concatenate([np.linspace(-0.02, 0.0099, 50), np.linspace(0.0101, 0.0499, 200), [0.06]])
    h = 1e-7
    slope = (law.potential(d + h) - law.potential(d - h)) / (2 * h)
    np.testing.assert_allclose(-slope, law.force(d), rtol=1e-6, atol=1e-6)
    assert law.potential(law.d_safe) == 0.0
    # Continuous at d_lim.
    assert law.potential(law.d_lim + 1e-12) == pytest.approx(law.potential(law.d_lim), abs=1e-9)
    assert repulsive_potential(0.02, **SEED) == pytest.approx(law.potential(0.02))


def near_scene(
    robot: er.Robot, q: np.ndarray, rng: np.random.Generator, gaps: list[float]
) -> list[Sphere]:
    """Spheres at the given surface gaps [m] from random points of random capsules."""
    A, B, r = arm_geometry(robot).capsules_world(q)
    out = []
    for gap in gaps:
        i = int(rng.integers(len(r)))
        foot = A[i] + rng.uniform(0.2, 0.8) * (B[i] - A[i])
        axis = B[i] - A[i]
        u = rng.normal(size=3)
        if np.linalg.norm(axis) > 0:
            u -= (u @ axis) / (axis @ axis) * axis
        u /= np.linalg.norm(u)
        R = 0.03
        out.append(Sphere(foot + (r[i] + gap + R) * u, R))
    return out


def _clear_minimum(robot: er.Robot, q: np.ndarray, obstacles: list[Any], law: RepulsiveLaw) -> bool:
    """The nearest capsule of every active obstacle is unique (V is smooth in q there)."""
    table = arm_geometry(robot).pairs(q, obstacles).distance
    for j in range(table.shape[1]):
        d = np.sort(table[:, j])
        if d[0] < law.d_safe and d[1] - d[0] < 1e-3:
            return False
        if abs(d[0] - law.d_lim) < 1e-4 or abs(d[0] - law.d_safe) < 1e-4:
            return False
    return True


def test_tau_v_is_minus_the_gradient_of_the_potential(robot: er.Robot) -> None:
    """tau_v = sum_j J_p(p_j)^T f_v(d_j) n_j = -dV/dq with V = sum_j U(d_j(q)) (central differences)."""
    law = RepulsiveLaw(**SEED)
    rng = np.random.default_rng(17)
    h = 1e-6
    checked = 0
    while checked < 15:
        q = robot.random_configuration(rng)
        obstacles = near_scene(robot, q, rng, [0.02, 0.035, 0.005, 0.2])
        if not _clear_minimum(robot, q, obstacles, law):
            continue
        res = repulsion(robot, q, arm_geometry(robot).proximity(q, obstacles), law)
        assert res.magnitudes[-1] == 0.0 and res.magnitudes[2] == law.f_max

        def V(x: np.ndarray, obs: list[Any] = obstacles) -> float:
            return float(
                law.potential(
                    np.array([p.distance for p in arm_geometry(robot).proximity(x, obs)])
                ).sum()
            )

        grad = np.zeros(robot.n)
        for i in range(robot.n):
            e = np.zeros(robot.n)
            e[i] = h
            grad[i] = (V(q + e) - V(q - e)) / (2 * h)
        scale = max(1.0, float(np.abs(res.tau).max()))
        assert np.abs(res.tau + grad).max() < 1e-6 * scale, (res.tau, -grad)
        checked += 1


def test_tau_v_matches_explicit_point_jacobians(robot: er.Robot) -> None:
    law = RepulsiveLaw(**SEED)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = robot.random_configuration(rng)
        obstacles = near_scene(robot, q, rng, [0.03, 0.015])
        prox = arm_geometry(robot).proximity(q, obstacles)
        ref = np.zeros(robot.n)
        for p in prox:
            J = robot.point_jacobian(q, p.link, p.point_arm, world=True)
            ref += J.T @ (law.force(p.distance) * p.normal_obstacle_to_arm)
        res = repulsion(robot, q, prox, law)
        np.testing.assert_allclose(res.tau, ref, atol=1e-10)
        batched = repulsion(arm_geometry(robot), q, arm_geometry(robot).query(q, obstacles), law)
        np.testing.assert_allclose(batched.tau, ref, atol=1e-10)
        np.testing.assert_allclose(res.forces, batched.forces)
        assert res.total == pytest.approx(sum(law.force(p.distance) for p in prox))


def test_tau_v_with_explicit_capsules(robots: dict[str, er.Robot]) -> None:
    from elbowroom.scene.proximity import ArmGeometry, capsule_on_link

    robot = robots["seed7"]
    geo = ArmGeometry(robot, [capsule_on_link(robot, "link6", [0, 0, 0], [0, 0.12, 0], 0.04)])
    law = RepulsiveLaw(**SEED)
    rng = np.random.default_rng(6)
    q = robot.random_configuration(rng)
    A, B, _ = geo.capsules_world(q)
    obstacle = Sphere(0.5 * (A[0] + B[0]) + [0.0, 0.0, 0.09], 0.03)
    for prox in (geo.query(q, [obstacle]), geo.proximity(q, [obstacle])):
        res = repulsion(geo, q, prox, law)
        (p,) = geo.proximity(q, [obstacle])
        J = robot.point_jacobian(q, "link6", p.point_arm, world=True)
        ref = J.T @ (law.force(p.distance) * p.normal_obstacle_to_arm)
        assert np.abs(ref).max() > 1e-3
        np.testing.assert_allclose(res.tau, ref, atol=1e-10)


def test_no_obstacle_in_range_and_empty_clouds_give_no_force(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    law = RepulsiveLaw(**SEED)
    q = np.zeros(7)
    prox = arm_geometry(robot).proximity(
        q, [PointCloud(np.zeros((0, 3))), Sphere([2.0, 0, 0], 0.1)]
    )
    res = repulsion(robot, q, prox, law)
    assert np.all(res.tau == 0.0) and np.all(res.forces == 0.0) and res.total == 0.0
    rel = relative_velocity(robot, q, np.ones(7), prox)
    assert np.all(np.isfinite(rel.v_rel)) and rel.distance_rate[0] == 0.0
    assert repulsion(robot, q, (), law).tau.shape == (7,)


def test_self_motion_force(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    law = RepulsiveLaw(**SEED)
    rng = np.random.default_rng(8)
    q = robot.random_configuration(rng)
    res = repulsion(
        robot, q, arm_geometry(robot).proximity(q, near_scene(robot, q, rng, [0.02])), law
    )
    J = robot.jacobian(q)
    _, _, Vt = np.linalg.svd(J)
    N = Vt[6:]  # (1, 7): orthonormal rows, J N^T = 0
    fN = self_motion_force(N, res.tau)
    assert fN.shape == (1,)
    assert fN[0] == pytest.approx(float(N[0] @ res.tau))
    with pytest.raises(InputError, match="N"):
        self_motion_force(N[:, :6], res.tau)
    with pytest.raises(InputError):
        self_motion_force(np.full((1, 7), np.nan), res.tau)


def test_relative_velocity_is_the_distance_rate(robots: dict[str, er.Robot]) -> None:
    """d_j' = n_j . (J_p dq - v_obstacle): central differences along (q + s dq, t + s)."""
    rng = np.random.default_rng(12)
    for name in ("seed7", "panda"):
        robot = robots[name]
        for _ in range(10):
            q = robot.random_configuration(rng)
            dq = rng.normal(size=robot.n)
            spheres = near_scene(robot, q, rng, [0.03, 0.05])
            obstacles = ObstacleSet(
                [
                    Obstacle(spheres[0], ConstantVelocity(rng.normal(size=3))),
                    Obstacle(spheres[1], Circle(spheres[1].center - [0.05, 0, 0], 0.05, 1.5)),
                ]
            )
            t = 0.0
            prox = arm_geometry(robot).proximity(q, obstacles, t)
            rel = relative_velocity(robot, q, dq, prox)
            h = 1e-6
            dp = arm_geometry(robot).proximity(q + h * dq, obstacles, t + h)
            dm = arm_geometry(robot).proximity(q - h * dq, obstacles, t - h)
            fd = np.array(
                [(a.distance - b.distance) / (2 * h) for a, b in zip(dp, dm, strict=True)]
            )
            table = arm_geometry(robot).pairs(q, obstacles, t).distance
            ok = np.sort(table, axis=0)[1] - table.min(axis=0) > 1e-3
            np.testing.assert_allclose(rel.distance_rate[ok], fd[ok], atol=1e-5)
            for j, p in enumerate(prox):
                np.testing.assert_allclose(rel.v_obstacle[j], obstacles.obstacles[j].velocity(t))
                J = robot.point_jacobian(q, p.link, p.point_arm, world=True)
                np.testing.assert_allclose(rel.v_arm[j], J @ dq, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"d_safe": 0.05, "d_lim": 0.05, "K": 6.0}, "d_lim"),
        ({"d_safe": 0.05, "d_lim": 0.06, "K": 6.0}, "d_lim"),
        ({"d_safe": 0.05, "d_lim": 0.01, "K": 6.0, "f_max": 480.0}, "K, f_max"),
        ({"d_safe": 0.05, "d_lim": 0.01}, "K, f_max"),
        ({"d_safe": 0.05, "d_lim": 0.01, "K": -6.0}, "K"),
        ({"d_safe": 0.05, "d_lim": 0.01, "f_max": float("nan")}, "f_max"),
        ({"d_safe": float("inf"), "d_lim": 0.01, "K": 6.0}, "d_safe"),
        ({"d_safe": 0.05, "d_lim": 0.0, "K": 6.0}, "d_lim"),
    ],
)
def test_bad_law_parameters(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(InputError) as err:
        RepulsiveLaw(**kwargs)
    assert err.value.field == field
    with pytest.raises(ElbowroomError):
        repulsive_force(0.02, **kwargs)


def test_nan_distance_is_rejected() -> None:
    law = RepulsiveLaw(**SEED)
    with pytest.raises(InputError, match="NaN"):
        law.force(float("nan"))
    with pytest.raises(InputError, match="NaN"):
        law.force(np.array([0.02, np.nan]))
