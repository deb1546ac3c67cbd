"""Signed distance, closest points and normal between two shapes.

``distance(a, b)`` returns a :class:`Proximity` with

- ``distance`` [m]: the minimum distance between the surfaces, negative when
  they overlap (minus the penetration depth: the length of the shortest
  translation of ``a`` that separates them);
- ``point_a``, ``point_b`` (3,) [m]: witness points on the two surfaces;
- ``normal`` (3,): unit vector from ``b`` toward ``a``, the gradient of the
  distance with respect to a translation of ``a``; ``point_a - point_b =
  distance * normal``. When the shapes overlap it is the separating direction.

Method per pair: spheres and capsules reduce to their cores (a point or a
segment) with ``d = |c_a - c_b| - r_a - r_b`` (exact, also in penetration);
segment-box by exact convex minimization or the separating-axis theorem
(:func:`~elbowroom.geometry.closest.segment_box`); box-box by ``coal``'s GJK/EPA;
point clouds through their k-d tree (:mod:`elbowroom.geometry.cloud`). An empty
point cloud is at ``+inf`` with NaN points and normal.

Dispatch: a table of the closed forms keyed by the two shapes' classes (either
order); any other pair of convex shapes falls back on their support functions
(GJK, :mod:`elbowroom.geometry.convex`), a sphere or capsule entering as its core
point or segment grown by its radius; a convex shape and a point cloud, as the
least distance from the cloud's points.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from elbowroom.errors import InputError
from elbowroom.geometry.closest import (
    EPS_LEN2,
    capsules_distance,
    core_normal,
    point_box,
    segment_box,
)
from elbowroom.geometry.cloud import point_to_cloud, segments_to_cloud
from elbowroom.geometry.convex import convex_distance, segment_support
from elbowroom.geometry.shape import Shape
from elbowroom.geometry.shapes import Box, Capsule, PointCloud, Sphere

__all__ = ["Proximity", "capsules_distance", "core_normal", "distance"]


class Proximity(NamedTuple):
    """Result of :func:`distance`: signed ``distance`` [m], ``point_a``, ``point_b`` (3,) [m], unit ``normal`` (3,) from b toward a."""

    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray

    def swapped(self) -> Proximity:
        """The same result seen from the other shape (points swapped, normal flipped)."""
        return Proximity(self.distance, self.point_b, self.point_a, -self.normal)


_NAN3 = np.full(3, np.nan)
_NAN3.flags.writeable = False


def _nothing() -> Proximity:
    return Proximity(float("inf"), _NAN3.copy(), _NAN3.copy(), _NAN3.copy())


def _round_round(a: Sphere | Capsule, b: Sphere | Capsule) -> Proximity:
    """One pair in plain floats: the same closed form as :func:`segment_segment`, ~10x faster here."""
    a1, b1 = a.core
    a2, b2 = b.core
    p1 = a1.tolist()
    p2 = a2.tolist()
    d1 = (b1 - a1).tolist()
    d2 = (b2 - a2).tolist()
    r = [p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]]
    A = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    E = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    F = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2]
    if A <= EPS_LEN2 and E <= EPS_LEN2:
        s = t = 0.0
    elif A <= EPS_LEN2:
        s, t = 0.0, min(max(F / E, 0.0), 1.0)
    else:
        C = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2]
        if E <= EPS_LEN2:
            s, t = min(max(-C / A, 0.0), 1.0), 0.0
        else:
            B = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
            den = A * E - B * B
            s = min(max((B * F - C * E) / den, 0.0), 1.0) if den > 1e-12 * A * E else 0.0
            t = (B * s + F) / E
            if t < 0.0:
                t, s = 0.0, min(max(-C / A, 0.0), 1.0)
            elif t > 1.0:
                t, s = 1.0, min(max((B - C) / A, 0.0), 1.0)
    c1 = [p1[i] + s * d1[i] for i in range(3)]
    c2 = [p2[i] + t * d2[i] for i in range(3)]
    diff = [c1[i] - c2[i] for i in range(3)]
    dc = math.sqrt(diff[0] * diff[0] + diff[1] * diff[1] + diff[2] * diff[2])
    if dc > 1e-12:
        n = np.array(diff) / dc
    else:
        n, _ = core_normal(np.array(c1), np.array(c2), np.array(d1), np.array(d2))
    ra, rb = a.radius, b.radius
    return Proximity(dc - ra - rb, np.array(c1) - ra * n, np.array(c2) + rb * n, n)


def _round_box(a: Sphere | Capsule, box: Box) -> Proximity:
    R, c = box.R, box.center
    a1, b1 = a.core
    la = ((a1 - c) @ R)[None]
    lb = ((b1 - c) @ R)[None]
    d, ps, pbx, n = segment_box(la, lb, box.half_extents)
    nw = R @ n[0]
    return Proximity(float(d[0]) - a.radius, c + R @ ps[0] - a.radius * nw, c + R @ pbx[0], nw)


def _box_box(a: Box, b: Box) -> Proximity:
    import coal

    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-10
    req.epa_tolerance = 1e-10
    res = coal.DistanceResult()
    ta = coal.Transform3s(np.ascontiguousarray(a.R), np.ascontiguousarray(a.center))
    tb = coal.Transform3s(np.ascontiguousarray(b.R), np.ascontiguousarray(b.center))
    d = coal.distance(
        coal.Box(*(2.0 * a.half_extents)), ta, coal.Box(*(2.0 * b.half_extents)), tb, req, res
    )
    pa = np.array(res.getNearestPoint1(), dtype=float)
    pb = np.array(res.getNearestPoint2(), dtype=float)
    n = -np.array(res.normal, dtype=float)  # coal: from shape 1 toward shape 2
    n /= np.sqrt(n @ n)
    return Proximity(float(d), pa, pb, n)


def _sphere_cloud(a: Sphere, cloud: PointCloud) -> Proximity:
    if len(cloud) == 0:
        return _nothing()
    _, near = cloud.tree.query(a.center)
    return _foot_cloud(a, a.center, cloud.points[int(near)])


def _capsule_cloud(a: Capsule, cloud: PointCloud) -> Proximity:
    if len(cloud) == 0:
        return _nothing()
    _, idx, feet = segments_to_cloud(a.a[None], a.b[None], cloud)
    return _foot_cloud(a, feet[0], cloud.points[idx[0]])


def _foot_cloud(a: Sphere | Capsule, foot: np.ndarray, p: np.ndarray) -> Proximity:
    a1, b1 = a.core
    n, dc = core_normal(foot, p, b1 - a1, np.zeros(3))
    return Proximity(float(dc) - a.radius, foot - a.radius * n, p.copy(), n)


def _box_cloud(box: Box, cloud: PointCloud) -> Proximity:
    if len(cloud) == 0:
        return _nothing()
    local = (cloud.points - box.center) @ box.R
    d, on_box, n = point_box(local, box.half_extents)
    i = int(np.argmin(d))
    # Normal from the cloud point toward the box: minus the box's outward normal.
    return Proximity(
        float(d[i]), box.center + box.R @ on_box[i], cloud.points[i].copy(), -(box.R @ n[i])
    )


def _cloud_cloud(a: PointCloud, b: PointCloud) -> Proximity:
    if len(a) == 0 or len(b) == 0:
        return _nothing()
    small, large, flip = (a, b, False) if len(a) <= len(b) else (b, a, True)
    dist, idx = point_to_cloud(small.points, large)
    i = int(np.argmin(dist))
    ps, pl = small.points[i].copy(), large.points[idx[i]].copy()
    pa, pb = (pl, ps) if flip else (ps, pl)
    diff = pa - pb
    dn = float(np.sqrt(diff @ diff))
    n = diff / dn if dn > 0.0 else np.array([0.0, 0.0, 1.0])
    return Proximity(dn, pa, pb, n)


_Pair = Callable[[Any, Any], Proximity]
_PAIRS: dict[tuple[type, type], _Pair] = {
    (Sphere, Sphere): _round_round,
    (Sphere, Capsule): _round_round,
    (Capsule, Sphere): _round_round,
    (Capsule, Capsule): _round_round,
    (Sphere, Box): _round_box,
    (Capsule, Box): _round_box,
    (Box, Box): _box_box,
    (Sphere, PointCloud): _sphere_cloud,
    (Capsule, PointCloud): _capsule_cloud,
    (Box, PointCloud): _box_cloud,
    (PointCloud, PointCloud): _cloud_cloud,
}


def distance(shape_a: Shape, shape_b: Shape) -> Proximity:
    """Signed distance between two shapes, with witness points and the normal from b toward a.

    Args:
        shape_a, shape_b: :class:`Sphere`, :class:`Capsule`, :class:`Box` or
            :class:`PointCloud` (world coordinates [m]).

    Returns:
        :class:`Proximity` ``(distance, point_a, point_b, normal)`` with
        ``point_a - point_b = distance * normal`` (up to rounding; for two
        overlapping boxes up to coal's EPA tolerance).
    """
    fn = _PAIRS.get((type(shape_a), type(shape_b)))
    if fn is not None:
        return fn(shape_a, shape_b)
    fn = _PAIRS.get((type(shape_b), type(shape_a)))
    if fn is not None:
        return fn(shape_b, shape_a).swapped()
    for shape, which in ((shape_a, "shape_a"), (shape_b, "shape_b")):
        if not isinstance(shape, Shape):
            raise InputError(
                which, shape, "expected a shape (Sphere, Capsule, Box, PointCloud, ...)"
            )
    if shape_a.measured_points() is not None:
        return _convex_cloud(shape_b, shape_a).swapped()
    if shape_b.measured_points() is not None:
        return _convex_cloud(shape_a, shape_b)
    return _convex_convex(shape_a, shape_b)


def _convex_parts(shape: Shape) -> tuple[Callable[[np.ndarray], np.ndarray], float]:
    """A support function and the radius to grow it by: a sphere or capsule is its core."""
    if not shape.convex:
        raise InputError(shape.kind, shape, "has no distance to other shapes (not convex)")
    core = getattr(shape, "core", None)
    if core is not None:
        return segment_support(*core), float(getattr(shape, "radius", 0.0))
    return shape.support, 0.0


def _convex_convex(a: Shape, b: Shape) -> Proximity:
    """Any two convex shapes by GJK, spheres and capsules grown from their cores."""
    sa, ra = _convex_parts(a)
    sb, rb = _convex_parts(b)
    d, pa, pb, n = convex_distance(sa, sb, a.position - b.position)
    return Proximity(d - ra - rb, pa - ra * n, pb + rb * n, n)


def _convex_cloud(a: Shape, cloud: Shape) -> Proximity:
    """A convex shape and a point cloud: the least distance over the cloud's points, taken
    in order of their distance to the shape's bounding box (a lower bound on their distance
    to the shape), stopping at the first point whose bound cannot beat the best so far."""
    pts = cloud.measured_points()
    if pts is None or len(pts) == 0:
        return _nothing()
    lo, hi = a.bounds()
    gap = pts - np.clip(pts, lo, hi)
    bound = np.sqrt(np.einsum("ij,ij->i", gap, gap))
    best: Proximity | None = None
    for i in np.argsort(bound, kind="stable"):
        if best is not None and bound[i] > best.distance:
            break
        r = _convex_convex(a, Sphere(pts[i], 0.0))
        if best is None or r.distance < best.distance:
            best = r
    assert best is not None
    return best
