"""The generic convex distance (GJK on support functions) against the closed forms it stands
in for: boxes, spheres and capsules, separated and overlapping."""

from __future__ import annotations

import numpy as np
import pytest

from elbowroom.geometry import Box, Capsule, Cylinder, PointCloud, Sphere, distance
from elbowroom.geometry.convex import capsules_vs_convex_table, convex_distance, segment_support
from elbowroom.geometry.shape import ArmCapsules, Shape


def random_box(rng: np.random.Generator) -> Box:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return Box(rng.uniform(-0.2, 0.2, 3), rng.uniform(0.02, 0.2, 3), R)


def test_segment_box_by_gjk_equals_the_closed_form() -> None:
    rng = np.random.default_rng(11)
    for _ in range(60):
        box = random_box(rng)
        cap = Capsule(rng.uniform(-0.4, 0.4, 3), rng.uniform(-0.4, 0.4, 3), 0.01)
        ref = distance(cap, box)  # exact: segment_box (convex minimization or SAT)
        d, _, p_box, n = convex_distance(
            segment_support(cap.a, cap.b), box.support, cap.position - box.center
        )
        got = d - cap.radius
        if ref.distance > 1e-6:
            assert got == pytest.approx(ref.distance, abs=1e-9)
            np.testing.assert_allclose(p_box, ref.point_b, atol=1e-6)
        else:  # overlapping: the depth by the direction search
            assert got == pytest.approx(ref.distance, abs=1e-6)
        assert np.linalg.norm(n) == pytest.approx(1.0)


def test_spheres_and_capsules_by_gjk_equal_the_closed_form() -> None:
    rng = np.random.default_rng(12)
    for _ in range(40):
        a = Capsule(rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3), 0.0)
        s = Sphere(rng.uniform(-0.3, 0.3, 3), rng.uniform(0.0, 0.05))
        ref = distance(a, s)
        d, *_ = convex_distance(segment_support(a.a, a.b), s.support, a.position - s.center)
        if ref.distance > 1e-6:
            assert d == pytest.approx(ref.distance, abs=1e-9)


def test_the_default_capsule_table_is_the_pairwise_distance() -> None:
    rng = np.random.default_rng(13)
    A = rng.uniform(-0.4, 0.4, (3, 3))
    B = rng.uniform(-0.4, 0.4, (3, 3))
    r = np.array([0.01, 0.02, 0.0])
    shapes = [Cylinder([0.5, 0.0, 0.0], 0.05, 0.1), random_box(rng)]
    d, pa, po, n = capsules_vs_convex_table(A, B, r, shapes)
    for c in range(3):
        for j, s in enumerate(shapes):
            ref = distance(Capsule(A[c], B[c], r[c]), s)
            assert d[c, j] == pytest.approx(ref.distance, abs=1e-6)
            np.testing.assert_allclose(pa[c, j] - po[c, j], d[c, j] * n[c, j], atol=1e-6)
    arm = ArmCapsules(A, B, r, np.zeros(3), 0.04)
    offsets = np.zeros((2, 3))
    near = Shape.capsules_nearest.__func__(Cylinder, shapes, offsets, arm)  # type: ignore[attr-defined]
    np.testing.assert_allclose(near[0], d.min(axis=0))


def test_a_cloud_against_a_convex_shape_is_its_nearest_point() -> None:
    rng = np.random.default_rng(14)
    cyl = Cylinder([0.0, 0.0, 0.0], 0.1, 0.2, [0.0, 1.0, 0.0])
    pts = rng.uniform(-0.6, 0.6, (300, 3))
    got = distance(cyl, PointCloud(pts))
    each = [distance(cyl, Sphere(p, 0.0)).distance for p in pts]
    assert got.distance == pytest.approx(min(each), abs=1e-12)
