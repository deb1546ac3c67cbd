"""The step's fast paths give the numbers of the paths they replace, to 1e-12.

- the plain-float few-spheres kernel against the batched numpy kernel;
- ``ArmGeometry.query_placements`` (float path, compiled path, batched path) and ``query``;
- the optional numba kernels (geometry/compiled.py, control/compiled.py) against
  the numpy code (skipped without numba; the controller as a whole is held to the
  pinned values on both paths in test_controller_pinned.py).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import elbowroom as er
import elbowroom.scene.proximity as proximity
from elbowroom.control.nullspace import NullSpace
from elbowroom.control.potential import RepulsiveLaw
from elbowroom.geometry.batch import (
    capsules_vs_spheres,
    capsules_vs_spheres_few,
    inverse_lengths2,
)
from elbowroom.geometry.shapes import Sphere
from elbowroom.jit import compiled_kernels
from elbowroom.jit import numba_imports as _numba_imports
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, Waypoints, obstacle_set
from elbowroom.scene.proximity import ArmGeometry, ArmProximity, arm_geometry

needs_numba = pytest.mark.skipif(not _numba_imports(), reason="numba not installed")
TOL = {"rtol": 1e-12, "atol": 1e-12}


def random_case(
    rng: np.random.Generator, k: int, m: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    A = rng.normal(size=(k, 3)) * 0.3
    B = A + rng.normal(size=(k, 3)) * 0.2
    B[0] = A[0]  # a zero-length capsule (a sphere)
    r = rng.uniform(0.0, 0.06, k)
    C = rng.normal(size=(m, 3)) * 0.3
    C[0] = 0.5 * (A[1] + B[1]) + 0.01 * rng.normal(size=3)  # overlapping: negative distance
    R = rng.uniform(0.0, 0.05, m)
    return A, B, r, C, R


def test_few_spheres_kernel_matches_the_batched_kernel(rng: np.random.Generator) -> None:
    for _ in range(300):
        k, m = int(rng.integers(2, 8)), int(rng.integers(1, 5))
        A, B, r, C, R = random_case(rng, k, m)
        inv, rsum = inverse_lengths2(A, B), r[:, None] + R
        d, pc, ps, n, idx = capsules_vs_spheres(A, B, r, C, R, inv, rsum)
        few = capsules_vs_spheres_few(
            np.stack([A, B], axis=-1).tolist(), inv.tolist(), r.tolist(), rsum.tolist(),
            C.tolist(), R.tolist(),
        )  # fmt: skip
        assert few is not None
        rows, nearest = few
        F = np.array(rows)
        np.testing.assert_array_equal(nearest, idx)
        for got, want in ((F[:, 0], d), (F[:, 1:4], pc), (F[:, 4:7], ps), (F[:, 7:10], n)):
            np.testing.assert_allclose(got, want, **TOL)


def test_few_spheres_kernel_declines_a_centre_on_an_axis() -> None:
    A, B = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    args = (np.stack([A, B], axis=-1).tolist(), [1.0], [0.05], [[0.08]])
    assert capsules_vs_spheres_few(*args, [[0.0, 0.0, 0.5]], [0.03]) is None
    assert capsules_vs_spheres_few(*args, [[0.1, 0.0, 0.5]], [0.03]) is not None


def moving_spheres(robot: er.Robot, q: np.ndarray, generic: bool) -> object:
    a, b, _ = arm_geometry(robot).capsules_world(q)
    mid = 0.5 * (a[len(a) // 2] + b[len(b) // 2])
    obs = [
        Obstacle(Sphere(mid + np.array([0.0, 0.0, 0.09]), 0.03), ConstantVelocity([0, 0.04, 0])),
        Obstacle(Sphere(mid + np.array([0.0, 0.2, 0.0]), 0.02)),
        Sphere(mid + np.array([0.1, -0.1, 0.0]), 0.01),
    ]
    if generic:
        p0 = mid + np.array([0.0, -0.15, 0.0])
        obs.append(Obstacle(Sphere(p0, 0.02), Waypoints([0.0, 1.0], [p0, p0 + 0.1])))
    return obstacle_set(obs)


def assert_same(a: ArmProximity, b: ArmProximity) -> None:
    assert a.t == b.t
    for f in ("distance", "point_arm", "point_obstacle", "normal", "velocity_obstacle"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), **TOL, err_msg=f)
    for f in ("link", "capsule", "joint"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
@pytest.mark.parametrize("generic", [False, True])
def test_query_paths_agree(
    robots: dict[str, er.Robot],
    rng: np.random.Generator,
    monkeypatch: pytest.MonkeyPatch,
    compiled: bool,
    generic: bool,
) -> None:
    """Few-spheres path (floats or compiled) = the batched kernel = ``query(q)``."""
    for name in ("seed7", "panda"):
        robot = robots[name]
        with compiled_kernels(compiled):  # whatever ELBOWROOM_COMPILED says
            fast = ArmGeometry(robot, compiled=compiled)
        data = robot.model.createData()
        for _ in range(40):
            q = rng.uniform(robot.q_min, robot.q_max)
            obs = moving_spheres(robot, q, generic)
            t = float(rng.uniform(0.0, 2.0))
            pin.forwardKinematics(robot.model, data, q)
            got = fast.query_placements(data.oMi, obs, t)
            assert_same(got, fast.query(q, obs, t))
            with monkeypatch.context() as mp:
                mp.setattr(proximity, "FEW_PAIRS", 0)  # the batched numpy kernel
                assert_same(got, ArmGeometry(robot, compiled=False).query(q, obs, t))


@needs_numba
def test_compiled_null_space_matches_numpy(rng: np.random.Generator) -> None:
    a = NullSpace(6, 7, compiled=False)
    with compiled_kernels(True):
        b = NullSpace(6, 7, compiled=True)
    assert b._kernel is not None and a._kernel is None
    J = rng.normal(size=(6, 7))
    orient = rng.normal(size=7)
    damped = 0.0
    for k in range(400):
        J = J + 2e-3 * rng.normal(size=(6, 7))
        if 150 <= k < 170:  # towards a singularity: damped least squares
            J[5] = J[4] + 1e-3 * (k - 150) * rng.normal(size=7)
        for ns in (a, b):
            ns.update(J, 1e-3, orient if k == 0 else None)
        # The same LAPACK routine on the same matrix: the same singular values.
        assert b.sigma_min == a.sigma_min and b.damping2 == a.damping2
        damped = max(damped, a.damping2)
        for x, y in ((b.pinv, a.pinv), (b.N, a.N), (b.N_dot, a.N_dot)):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(y).max()))
    assert damped > 0.0, "the damped region was visited"


@needs_numba
def test_compiled_repulsion_law_is_the_law() -> None:
    from elbowroom.control.compiled import repulsion_kernel

    law = RepulsiveLaw(d_safe=0.05, d_lim=0.01, K=6.0)
    d = np.array([-0.01, 0.0, 0.005, 0.01, 0.02, 0.0499, 0.05, 0.3, math.inf])
    m = d.size
    normal = np.tile([0.0, 0.0, 1.0], (m, 1))
    point = np.tile([0.1, 0.2, 0.3], (m, 1))
    joint = np.full(m, 1, dtype=np.intp)
    J = np.asfortranarray(np.ones((6, 3)))
    support = np.zeros((2, 3))
    support[1, 0] = 1.0
    tau, forces = np.empty(3), np.empty(m)
    with compiled_kernels(True):
        kern = repulsion_kernel()
    kern(d, normal, point, joint, J, support, law.K, law.f_max, law.d_safe, law.d_lim, tau, forces)
    want = [law.force(float(x)) if math.isfinite(x) else 0.0 for x in d]
    np.testing.assert_array_equal(forces, want)
    assert tau[1] == tau[2] == 0.0 and tau[0] > 0.0
