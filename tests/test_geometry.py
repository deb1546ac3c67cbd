"""Shapes and distances against independent brute-force references.

For every shape combination, 10,000 random pairs (hypothesis draws 20 seeds,
each seed 500 pairs) are checked against a dense-sampling brute force that
uses only textbook point-to-shape formulas written here:

- a sphere or capsule is sampled along its core (its centre, or its
  segment): ``d(A, B) = min_{x in core A} sd_B(x) - r_A`` exactly for round
  ``B`` and for separated boxes;
- two boxes are sampled along all 24 edges (closest pairs of separated boxes
  always include a point on an edge of one of them);
- segments are sampled coarse to fine (41 samples, then 81 around the best:
  final spacing 1/1600 of the segment), which cannot miss the minimum
  because the signed distance to a convex set is convex along a line;
- point clouds are enumerated exactly.

Each result must be *feasible* (witness points on the two surfaces,
``point_a - point_b = distance * normal``, unit normal) and *optimal* (no
sample does better, and it is within the sampling resolution of the best
sample). Overlapping boxes are checked by the minimum-translation property
(moving ``a`` by ``-distance * normal`` makes the pair touch) and against
coal's EPA.
"""

from __future__ import annotations

import math
from typing import Any

import coal
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import cdist

import elbowroom.geometry as geo
from elbowroom.errors import ElbowroomError, InputError
from elbowroom.geometry import Box, Capsule, PointCloud, Sphere, distance
from elbowroom.geometry.batch import capsules_vs_spheres
from elbowroom.geometry.cloud import capsules_to_cloud_min, segments_to_cloud

PAIRS_PER_EXAMPLE = 500
EXAMPLES = 20  # 20 x 500 = 10,000 pairs per combination
FEAS = 1e-9  # feasibility tolerance [m]

COMBOS = [
    ("sphere", "sphere"),
    ("sphere", "capsule"),
    ("capsule", "capsule"),
    ("sphere", "box"),
    ("capsule", "box"),
    ("box", "box"),
    ("sphere", "cloud"),
    ("capsule", "cloud"),
    ("box", "cloud"),
    ("cloud", "cloud"),
]


# --------------------------------------------------------------- generators
def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_shape(rng: np.random.Generator, kind: str) -> Any:
    c = rng.uniform(-0.3, 0.3, 3)
    if kind == "sphere":
        return Sphere(c, 0.0 if rng.random() < 0.05 else rng.uniform(0.0, 0.15))
    if kind == "capsule":
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        L = 0.0 if rng.random() < 0.05 else rng.uniform(0.0, 0.5)
        r = 0.0 if rng.random() < 0.05 else rng.uniform(0.0, 0.12)
        return Capsule(c - 0.5 * L * u, c + 0.5 * L * u, r)
    if kind == "box":
        R = np.eye(3) if rng.random() < 0.2 else random_rotation(rng)
        return Box(c, rng.uniform(0.02, 0.25, 3), R)
    n = int(rng.integers(1, 200))
    if rng.random() < 0.5:  # a blob
        pts = c + rng.normal(scale=rng.uniform(0.01, 0.1), size=(n, 3))
    else:  # points on a sphere's surface
        d = rng.normal(size=(n, 3))
        pts = c + rng.uniform(0.02, 0.15) * d / np.linalg.norm(d, axis=1, keepdims=True)
    return PointCloud(pts)


# -------------------------------------------------------- reference formulas
def ref_point_segment(P: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    L2 = float(ab @ ab)
    s = np.clip((P - a) @ ab / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(P))
    D = P - (a + s[:, None] * ab)
    return np.sqrt(D[:, 0] ** 2 + D[:, 1] ** 2 + D[:, 2] ** 2)


def ref_sd_box(P: np.ndarray, box: Box) -> np.ndarray:
    q = np.abs((P - box.center) @ box.R) - box.half_extents
    o = np.maximum(q, 0.0)
    qmax = np.maximum(np.maximum(q[:, 0], q[:, 1]), q[:, 2])
    outside = np.sqrt(o[:, 0] ** 2 + o[:, 1] ** 2 + o[:, 2] ** 2)
    return np.where(qmax > 0, outside, qmax)


def ref_sd(P: np.ndarray, s: Any) -> np.ndarray:
    """Signed distance from points (M, 3) to a shape (for a cloud: to its nearest point)."""
    if isinstance(s, Sphere):
        return np.linalg.norm(P - s.center, axis=1) - s.radius
    if isinstance(s, Capsule):
        return ref_point_segment(P, s.a, s.b) - s.radius
    if isinstance(s, Box):
        return ref_sd_box(P, s)
    if len(s) == 0:
        return np.full(len(P), np.inf)
    return cdist(P, s.points).min(axis=1)


def segments_minimum(P0: np.ndarray, E: np.ndarray, other: Any) -> tuple[float, float]:
    """min of ``sd_other`` over segments ``P0 + t E`` (s, 3): 41 samples, then 81 around the best.

    ``sd_other`` is convex along a line (signed distance to a convex set), so
    the minimum lies within one coarse spacing of the best coarse sample; the
    final spacing is 1/1600 of the segment. Returns the least sampled value
    and the resolution (half the final spacing) [m].
    """
    s = P0.shape[0]
    rows = np.arange(s)
    lo = np.zeros((s, 1))
    width = 1.0
    value = math.inf
    for unit in (_UNIT41, _UNIT81):
        n = unit.shape[1] - 1
        t = np.clip(lo + width * unit, 0.0, 1.0)
        X = P0[:, None] + t[..., None] * E[:, None]
        f = ref_sd(X.reshape(-1, 3), other).reshape(s, n + 1)
        j = f.argmin(axis=1)
        step = width / n
        lo, width = t[rows, j][:, None] - step, 2 * step
        value = min(value, float(f[rows, j].min()))
    return value, 0.5 * math.sqrt(float((E * E).sum(axis=1).max())) * width / 2


_UNIT41 = np.linspace(0.0, 1.0, 41)[None]
_UNIT81 = np.linspace(0.0, 1.0, 81)[None]
_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1])


def box_edges(box: Box) -> tuple[np.ndarray, np.ndarray]:
    """Start points and vectors (12, 3) of the box's edges."""
    C = box.corners()
    return C[_EDGES[:, 0]], C[_EDGES[:, 1]] - C[_EDGES[:, 0]]


def brute_force(a: Any, b: Any) -> tuple[float, float]:
    """(sampled distance, resolution [m]); clouds are enumerated exactly (resolution 0)."""
    if isinstance(a, PointCloud):
        return float(ref_sd(a.points, b).min()), 0.0
    if isinstance(b, PointCloud):
        return float(ref_sd(b.points, a).min()), 0.0
    if isinstance(a, Sphere):
        return float(ref_sd(a.center[None], b)[0]) - a.radius, 0.0
    if isinstance(a, Capsule):
        d, res = segments_minimum(a.a[None], (a.b - a.a)[None], b)
        return d - a.radius, res
    if isinstance(b, Sphere | Capsule):
        return brute_force(b, a)
    (da, ra), (db, rb) = segments_minimum(*box_edges(a), b), segments_minimum(*box_edges(b), a)
    return min(da, db), max(ra, rb)


def on_surface(p: np.ndarray, s: Any) -> float:
    """How far ``p`` is from the surface of ``s`` [m] (for a cloud: from its nearest point)."""
    return float(abs(ref_sd(p[None], s)[0]))


def coal_distance(a: Any, b: Any) -> float:
    def geom(s: Any) -> tuple[Any, Any]:
        if isinstance(s, Sphere):
            return coal.Sphere(s.radius), coal.Transform3s(np.eye(3), s.center.copy())
        if isinstance(s, Capsule):
            d = s.b - s.a
            L = float(np.linalg.norm(d))
            z = d / L if L > 0 else np.array([0.0, 0.0, 1.0])
            x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
            x /= np.linalg.norm(x)
            R = np.column_stack((x, np.cross(z, x), z))
            return coal.Capsule(s.radius, L), coal.Transform3s(R, s.position.copy())
        return coal.Box(*(2 * s.half_extents)), coal.Transform3s(s.R.copy(), s.center.copy())

    ga, ta = geom(a)
    gb, tb = geom(b)
    req = coal.DistanceRequest()
    req.gjk_tolerance = 1e-10
    req.epa_tolerance = 1e-10
    return float(coal.distance(ga, ta, gb, tb, req, coal.DistanceResult()))


# --------------------------------------------------------------------- tests
@pytest.mark.parametrize("kinds", COMBOS, ids=["-".join(k) for k in COMBOS])
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(seed=st.integers(0, 2**32 - 1))
def test_distance_matches_brute_force(kinds: tuple[str, str], seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(PAIRS_PER_EXAMPLE):
        a, b = random_shape(rng, kinds[0]), random_shape(rng, kinds[1])
        p = distance(a, b)
        d = p.distance
        assert math.isfinite(d)
        feas = 1e-6 if kinds == ("box", "box") else FEAS  # coal's GJK/EPA tolerance
        assert abs(np.linalg.norm(p.normal) - 1.0) < 1e-9
        assert np.abs(p.point_a - p.point_b - d * p.normal).max() < feas
        assert on_surface(p.point_a, a) < feas
        assert on_surface(p.point_b, b) < feas
        d_bf, res = brute_force(a, b)
        boxes = isinstance(a, Box) or isinstance(b, Box)
        overlap_box = (
            boxes and d < 0 and not (isinstance(a, PointCloud) or isinstance(b, PointCloud))
        )
        # No sample beats the result (overlapping boxes: the deepest point is a lower bound).
        assert d <= d_bf + feas, (a, b, d, d_bf)
        if not overlap_box:
            assert d_bf - d <= res + feas, (a, b, d, d_bf, res)
        else:
            # Minimum translation: moving a out by |d| along the normal makes them touch.
            moved = a.translated(-d * p.normal)
            d_moved, res_m = brute_force(moved, b)
            assert abs(d_moved) <= res_m + 1e-6, (a, b, d, d_moved)
            assert abs(d - coal_distance(a, b)) < 1e-6
        if kinds == ("capsule", "box") and rng.random() < 0.1:  # an independent engine too
            assert abs(d - coal_distance(a, b)) < 1e-6


@pytest.mark.parametrize("kinds", COMBOS, ids=["-".join(k) for k in COMBOS])
def test_swapped_arguments_flip_the_normal(kinds: tuple[str, str]) -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        a, b = random_shape(rng, kinds[0]), random_shape(rng, kinds[1])
        p, r = distance(a, b), distance(b, a)
        assert abs(p.distance - r.distance) < 1e-6
        if abs(p.distance) > 1e-6:
            np.testing.assert_allclose(p.normal, -r.normal, atol=1e-6)


@pytest.mark.parametrize("kinds", COMBOS, ids=["-".join(k) for k in COMBOS])
def test_gradient_of_distance_is_the_normal(kinds: tuple[str, str]) -> None:
    """Central differences (h = 1e-6) of d w.r.t. translating a (and b) equal n (and -n) to 1e-6."""
    rng = np.random.default_rng(11)
    h = 1e-6
    checked = 0
    while checked < 300:
        a, b = random_shape(rng, kinds[0]), random_shape(rng, kinds[1])
        p = distance(a, b)
        if not _regular(a, b, p):
            continue
        for sign, shape_moves in ((1.0, "a"), (-1.0, "b")):
            g = np.zeros(3)
            for i in range(3):
                e = np.zeros(3)
                e[i] = h
                if shape_moves == "a":
                    dp, dm = distance(a.translated(e), b), distance(a.translated(-e), b)
                else:
                    dp, dm = distance(a, b.translated(e)), distance(a, b.translated(-e))
                g[i] = (dp.distance - dm.distance) / (2 * h)
            assert np.abs(g - sign * p.normal).max() < 1e-6, (a, b, p, g)
        checked += 1


def _regular(a: Any, b: Any, p: geo.Proximity) -> bool:
    """Away from degenerate cases: not touching, cores apart, unique nearest cloud point, unique SAT axis."""
    if abs(p.distance) < 1e-4:
        return False
    for s in (a, b):
        if isinstance(s, PointCloud) and len(s) > 1:
            other = b if s is a else a
            dd = np.sort(ref_sd(s.points, other))
            if dd[1] - dd[0] < 1e-4:
                return False
    rounds = [s for s in (a, b) if isinstance(s, Sphere | Capsule)]
    r_sum = sum(s.radius for s in rounds)
    if len(rounds) == 2 and p.distance + r_sum < 1e-3:  # cores (nearly) touch
        return False
    if isinstance(a, Box) or isinstance(b, Box):
        if p.distance < 0:
            # Overlap: the separating axis must be unique (translate a little and compare).
            for i in range(3):
                e = np.zeros(3)
                e[i] = 1e-4
                q = distance(a.translated(e), b)
                if np.abs(q.normal - p.normal).max() > 1e-9:
                    return False
        round_ = next((s for s in (a, b) if isinstance(s, Sphere | Capsule)), None)
        if round_ is not None and p.distance + round_.radius < 1e-3:  # core touches the box
            return False
    return True


def test_sphere_penetration_depth_is_exact() -> None:
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(2000):
        c1, c2 = rng.uniform(-0.1, 0.1, (2, 3))
        r1, r2 = rng.uniform(0.05, 0.2, 2)
        p = distance(Sphere(c1, r1), Sphere(c2, r2))
        sep = float(np.linalg.norm(c1 - c2))
        worst = max(worst, abs(p.distance - (sep - r1 - r2)))
        if sep > 1e-9:
            np.testing.assert_allclose(p.normal, (c1 - c2) / sep, atol=1e-12)
            np.testing.assert_allclose(p.point_a, c1 - r1 * p.normal, atol=1e-12)
            np.testing.assert_allclose(p.point_b, c2 + r2 * p.normal, atol=1e-12)
    assert worst < 1e-15


def test_degenerate_configurations_have_unit_normals() -> None:
    # Concentric spheres, a centre on a capsule's axis, crossing and collinear segments.
    cases = [
        (Sphere([0, 0, 0], 0.1), Sphere([0, 0, 0], 0.2)),
        (Sphere([0.3, 0, 0], 0.1), Capsule([0, 0, 0], [1, 0, 0], 0.05)),
        (Capsule([-1, 0, 0], [1, 0, 0], 0.1), Capsule([0, -1, 0], [0, 1, 0], 0.1)),
        (Capsule([0, 0, 0], [1, 0, 0], 0.1), Capsule([0.5, 0, 0], [2, 0, 0], 0.1)),
        (Capsule([0, 0, 0], [0, 0, 0], 0.1), Capsule([0, 0, 0], [0, 0, 0], 0.1)),
        (Sphere([0, 0, 0], 0.05), Box([0, 0, 0], [0.1, 0.2, 0.3])),
        (Capsule([-1, 0, 0], [1, 0, 0], 0.0), Box([0, 0, 0], [0.1, 0.2, 0.3])),
        (Capsule([0, 0, -1], [0, 0, 1], 0.0), Box([0, 0, 0], [0.1, 0.1, 0.1])),
    ]
    for a, b in cases:
        p = distance(a, b)
        assert abs(np.linalg.norm(p.normal) - 1.0) < 1e-12, (a, b, p)
        assert np.abs(p.point_a - p.point_b - p.distance * p.normal).max() < 1e-9
    crossing = distance(cases[2][0], cases[2][1])
    assert crossing.distance == pytest.approx(-0.2)
    assert abs(crossing.normal[2]) == pytest.approx(1.0)  # the common perpendicular
    # A segment through a box centre: depth is the smallest way out, sideways.
    p = distance(cases[6][0], cases[6][1])
    assert p.distance == pytest.approx(-0.2)
    assert abs(p.normal[1]) == pytest.approx(1.0)


def test_empty_point_cloud_is_infinitely_far() -> None:
    empty = PointCloud(np.zeros((0, 3)))
    assert len(empty) == 0 and len(PointCloud([])) == 0
    for other in (
        Sphere([0, 0, 0], 0.1),
        Capsule([0, 0, 0], [1, 0, 0], 0.1),
        Box([0, 0, 0], [1, 1, 1]),
        empty,
    ):
        for p in (distance(empty, other), distance(other, empty)):
            assert p.distance == math.inf
            assert np.all(np.isnan(p.point_a)) and np.all(np.isnan(p.normal))


def test_capsules_vs_spheres_kernel_matches_pairwise_distance() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        k, m = int(rng.integers(1, 9)), int(rng.integers(1, 12))
        caps = [random_shape(rng, "capsule") for _ in range(k)]
        sph = [random_shape(rng, "sphere") for _ in range(m)]
        A = np.array([c.a for c in caps])
        B = np.array([c.b for c in caps])
        r = np.array([c.radius for c in caps])
        d, pc, ps, n, idx = capsules_vs_spheres(
            A, B, r, np.array([s.center for s in sph]), np.array([s.radius for s in sph])
        )
        for j, s in enumerate(sph):
            ref = [distance(c, s) for c in caps]
            best = min(range(k), key=lambda i: ref[i].distance)
            assert d[j] == pytest.approx(ref[best].distance, abs=1e-12)
            assert ref[idx[j]].distance == pytest.approx(d[j], abs=1e-12)
            if ref[best].distance + caps[best].radius + s.radius > 1e-9:
                np.testing.assert_allclose(n[j], ref[idx[j]].normal, atol=1e-9)
                np.testing.assert_allclose(pc[j], ref[idx[j]].point_a, atol=1e-12)
                np.testing.assert_allclose(ps[j], ref[idx[j]].point_b, atol=1e-12)


def test_segments_to_large_cloud_is_exact() -> None:
    rng = np.random.default_rng(9)
    pts = rng.uniform(-0.5, 0.5, (50_000, 3))
    cloud = PointCloud(pts)
    A = rng.uniform(-0.7, 0.7, (7, 3))
    B = A + rng.normal(scale=0.3, size=(7, 3))
    d, idx, foot = segments_to_cloud(A, B, cloud)
    for i in range(7):
        ref = ref_point_segment(pts, A[i], B[i])
        assert d[i] == pytest.approx(ref.min(), abs=1e-12)
        assert ref[idx[i]] == pytest.approx(ref.min(), abs=1e-12)
        assert np.linalg.norm(pts[idx[i]] - foot[i]) == pytest.approx(d[i], abs=1e-12)
    # The spacing parameter trades speed only.
    for spacing in (0.005, 0.2, 5.0):
        d2, _, _ = segments_to_cloud(A, B, cloud, spacing=spacing)
        np.testing.assert_allclose(d2, d, atol=1e-12)


def test_nearest_capsule_to_a_cloud_is_exact() -> None:
    """The pruned arm query (nearest capsule only) against brute force over every point."""
    rng = np.random.default_rng(21)
    for trial in range(60):
        k = int(rng.integers(1, 8))
        A = rng.uniform(-0.5, 0.5, (k, 3))
        B = A + rng.normal(scale=0.25, size=(k, 3)) * (rng.random((k, 1)) > 0.1)
        r = rng.uniform(0.0, 0.08, k)
        n = int(rng.integers(1, 20_000))
        if trial % 3 == 0:  # a plane, like a wall or a table a camera sees
            pts = np.column_stack(
                (rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), np.full(n, rng.uniform(-0.6, 0.3)))
            )
        elif trial % 3 == 1:
            pts = rng.uniform(-0.8, 0.8, (n, 3))
        else:
            pts = rng.normal(rng.uniform(-1, 1, 3), 0.1, (n, 3))
        d, c, i, foot = capsules_to_cloud_min(A, B, r, PointCloud(pts), spacing=0.04)
        per = np.array([ref_point_segment(pts, A[j], B[j]).min() - r[j] for j in range(k)])
        assert d == pytest.approx(per.min(), abs=1e-12)
        assert per[c] == pytest.approx(d, abs=1e-12)
        assert np.linalg.norm(pts[i] - foot) - r[c] == pytest.approx(d, abs=1e-12)
    assert capsules_to_cloud_min(A, B, r, PointCloud([]))[1] == -1


def test_shapes_are_frozen_and_translate() -> None:
    s = Sphere([0, 0, 1], 0.1)
    with pytest.raises(ValueError):
        s.center[0] = 5.0  # read-only array
    with pytest.raises(AttributeError):
        s.radius = 2.0  # type: ignore[misc]
    c = Capsule([0, 0, 0], [0, 0, 1], 0.1).translated([1, 0, 0])
    np.testing.assert_allclose(c.position, [1, 0, 0.5])
    b = Box([0, 0, 0], [0.1, 0.2, 0.3], random_rotation(np.random.default_rng(0)))
    assert np.abs(b.R.T @ b.R - np.eye(3)).max() < 1e-15
    np.testing.assert_allclose(b.translated([1, 2, 3]).center, [1, 2, 3])
    pc = PointCloud([[0, 0, 0], [2, 0, 0]])
    np.testing.assert_allclose(pc.position, [1, 0, 0])
    assert pc.tree is pc.tree  # built once


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: Sphere([0, 0, 0], -0.1), "sphere.radius"),
        (lambda: Sphere([0, np.nan, 0], 0.1), "sphere.center"),
        (lambda: Sphere([0, 0], 0.1), "sphere.center"),
        (lambda: Sphere([0, 0, 0], float("inf")), "sphere.radius"),
        (lambda: Capsule([0, 0, 0], [1, 0, 0], -1.0), "capsule.radius"),
        (lambda: Capsule([0, 0, float("nan")], [1, 0, 0], 0.1), "capsule.a"),
        (lambda: Capsule([0, 0, 0], "abc", 0.1), "capsule.b"),
        (lambda: Box([0, 0, 0], [0.1, 0.0, 0.1]), "box.half_extents"),
        (lambda: Box([0, 0, 0], [0.1, -0.2, 0.1]), "box.half_extents"),
        (lambda: Box([np.nan, 0, 0], [0.1, 0.1, 0.1]), "box.center"),
        (lambda: Box([0, 0, 0], [0.1, 0.1, 0.1], np.diag([1.0, 1.0, -1.0])), "box.rotation"),
        (lambda: Box([0, 0, 0], [0.1, 0.1, 0.1], np.ones((3, 3))), "box.rotation"),
        (lambda: PointCloud([[0, 0, 0], [1, np.nan, 0]]), "point_cloud.points[1]"),
        (lambda: PointCloud([[0, 0], [1, 0]]), "point_cloud.points"),
    ],
)
def test_bad_shapes_raise_input_errors(build: Any, field: str) -> None:
    with pytest.raises(InputError) as err:
        build()
    assert err.value.field == field
    assert isinstance(err.value, ElbowroomError)
    assert field in str(err.value)


def test_distance_rejects_non_shapes() -> None:
    with pytest.raises(InputError, match="shape_b"):
        distance(Sphere([0, 0, 0], 1.0), (0, 0, 0))  # type: ignore[arg-type]
