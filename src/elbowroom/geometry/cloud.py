"""Point clouds: the :class:`PointCloud` shape and its exact distances to segments (k-d tree).

A :class:`PointCloud` is what a depth camera saw: a set of points, not a surface.
The cloud's ``cKDTree`` is built once per cloud (:attr:`PointCloud.tree`); a
query never touches all the points. For a segment of length ``L``, sampled at
``n = ceil(L / spacing) + 1`` points (both ends included, spacing
``h = L / (n - 1)``):

1. an upper bound ``U`` on the segment's distance comes from a fixed subset
   of about 64 cloud points (brute force), then from each sample's nearest
   cloud point within ``sqrt(U^2 + (h/2)^2)`` (bounded tree queries: far from
   the cloud they return at once);
2. every cloud point ``p`` with ``dist(p, segment) <= U`` lies within
   ``sqrt(U^2 + (h/2)^2)`` of some sample (its foot on the segment is at most
   ``h/2`` from a sample along the segment, and ``p`` minus its foot is
   orthogonal to the segment, or the foot is an end, which is a sample), so a
   ball query of that radius around every sample returns a candidate set that
   contains the true nearest point;
3. the exact point-segment distance over the candidates gives the answer.

The result is exact (not limited by the sampling); ``spacing`` only trades
tree queries against candidates. :func:`capsules_to_cloud_min` wants only the
nearest capsule (the arm query), so it bounds every capsule by the best one
so far: capsules that cannot win are dropped after step 1 and the ball radii
shrink to what could still beat the best.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from elbowroom.errors import InputError
from elbowroom.geometry.closest import core_normal, dot, point_segment
from elbowroom.geometry.compiled import CLOUD_BRUTE_PAIRS, cloud_kernel
from elbowroom.geometry.shape import ArmCapsules, Nearest, Shape, Table

__all__ = [
    "DEFAULT_SPACING",
    "PointCloud",
    "capsules_to_cloud_min",
    "capsules_vs_cloud_table",
    "point_to_cloud",
    "segments_to_cloud",
]

DEFAULT_SPACING = 0.04
"""Default sample spacing [m] along a segment for :func:`segments_to_cloud`."""

_SUBSET = 64


def point_to_cloud(p: np.ndarray, cloud: PointCloud) -> tuple[np.ndarray, np.ndarray]:
    """Distance (M,) from points ``p`` (M, 3) to their nearest cloud point, and its index (M,).

    An empty cloud gives ``+inf`` and index ``-1``.
    """
    p = np.atleast_2d(np.asarray(p, dtype=float))
    if len(cloud) == 0:
        return np.full(len(p), np.inf), np.full(len(p), -1, dtype=np.intp)
    dist, idx = cloud.tree.query(p, k=1)
    return np.asarray(dist, dtype=float), np.asarray(idx, dtype=np.intp)


def _subset_bound(A: np.ndarray, D: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Upper bound (k,) on each segment's distance: the exact distance to a fixed point subset."""
    sub = pts[:: max(1, len(pts) // _SUBSET)]
    a = A[:, None, :]
    _, foot = point_segment(sub[None, :, :], a, a + D[:, None, :])  # (k, s, 3)
    G = sub[None, :, :] - foot
    out: np.ndarray = np.sqrt(dot(G, G).min(axis=1))
    return out


class _Samples:
    """Sample points along k segments, grouped by segment."""

    def __init__(self, A: np.ndarray, D: np.ndarray, spacing: float) -> None:
        k = A.shape[0]
        L = np.sqrt(dot(D, D))
        self.n = np.maximum(np.ceil(L / spacing).astype(np.intp), 1) + 1
        self.h = L / (self.n - 1)
        self.starts = np.zeros(k, dtype=np.intp)
        np.cumsum(self.n[:-1], out=self.starts[1:])
        self.seg = np.repeat(np.arange(k), self.n)
        frac = (np.arange(self.seg.size) - self.starts[self.seg]) / (self.n[self.seg] - 1)
        self.A = A[self.seg]
        self.D = D[self.seg]
        self.S = self.A + frac[:, None] * self.D


def _reach_radius(U: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``sqrt(U^2 + (h/2)^2)`` with a little slack for rounding."""
    out: np.ndarray = np.sqrt(U * U + 0.25 * h * h) * (1.0 + 1e-9) + 1e-12
    return out


def _refine(
    smp: _Samples, pts: np.ndarray, tree: object, U: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tighten ``U`` (k,) with nearest-point queries from the samples ``rows``.

    One tree call, bounded by the largest ``sqrt(U^2 + (h/2)^2)`` of the rows.
    Returns the new bounds, which segments found a point within their bound, and
    a lower bound (k,) on each segment's distance to the cloud: every point of a
    segment is within ``h/2`` of one of its samples, so its distance is at least
    the least sample distance minus ``h/2`` (``inf`` for segments not queried).
    """
    U = U.copy()
    hit = np.zeros(U.size, dtype=bool)
    lower = np.full(U.size, np.inf)
    if rows.size == 0:
        return U, hit, lower
    seg = smp.seg[rows]
    bound = float(_reach_radius(U[seg], smp.h[seg]).max())
    dd, idx = tree.query(smp.S[rows], k=1, distance_upper_bound=bound)  # type: ignore[attr-defined]
    np.minimum.at(lower, seg, np.where(np.isfinite(dd), dd, bound))
    lower = np.maximum(lower - 0.5 * smp.h - 1e-12, 0.0)
    found = np.flatnonzero(np.isfinite(dd))
    if found.size:
        r = rows[found]
        P = pts[idx[found]]
        _, f = point_segment(P, smp.A[r], smp.A[r] + smp.D[r])
        e = P - f
        d = np.sqrt(dot(e, e))
        near = np.full(U.size, np.inf)
        np.minimum.at(near, smp.seg[r], d)
        hit = near <= U * (1.0 + 1e-9) + 1e-12
        U = np.minimum(U, near)
    return U, hit, lower


def _candidates(
    smp: _Samples, pts: np.ndarray, tree: object, reach: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ball-query candidates around ``rows``: (point index, segment index, foot (M, 3), distance)."""
    rho = _reach_radius(reach[smp.seg[rows]], smp.h[smp.seg[rows]])
    lists = tree.query_ball_point(smp.S[rows], r=rho, return_sorted=False)  # type: ignore[attr-defined]
    counts = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(lists))
    cand = np.fromiter(itertools.chain.from_iterable(lists), dtype=np.intp, count=int(counts.sum()))
    cseg = np.repeat(smp.seg[rows], counts)  # non-decreasing: samples are grouped by segment
    Ac = smp.A[np.repeat(rows, counts)]
    _, foot = point_segment(pts[cand], Ac, Ac + smp.D[np.repeat(rows, counts)])
    e = pts[cand] - foot
    return cand, cseg, foot, np.sqrt(dot(e, e))


def segments_to_cloud(
    A: np.ndarray, B: np.ndarray, cloud: PointCloud, spacing: float = DEFAULT_SPACING
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact distance from each segment ``A[i] -> B[i]`` (k, 3) to the nearest cloud point.

    Returns ``distance`` (k,) [m] (from the segment itself, no radius), the index
    (k,) of the nearest cloud point and the closest point on each segment (k, 3).
    An empty cloud gives ``+inf``, index ``-1`` and NaN points.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    k = A.shape[0]
    if len(cloud) == 0 or k == 0:
        return np.full(k, np.inf), np.full(k, -1, dtype=np.intp), np.full((k, 3), np.nan)
    pts, tree = cloud.points, cloud.tree
    D = B - A
    smp = _Samples(A, D, spacing)
    every = np.arange(smp.seg.size)
    U, _, _ = _refine(smp, pts, tree, _subset_bound(A, D, pts), every)
    cand, cseg, foot, dist = _candidates(smp, pts, tree, U, every)
    bounds = np.searchsorted(cseg, np.arange(k + 1))
    out_d = np.empty(k)
    out_i = np.empty(k, dtype=np.intp)
    out_p = np.empty((k, 3))
    for i in range(k):
        lo, hi = bounds[i], bounds[i + 1]
        j = lo + int(np.argmin(dist[lo:hi]))
        out_d[i], out_i[i], out_p[i] = dist[j], cand[j], foot[j]
    return out_d, out_i, out_p


def capsules_to_cloud_min(
    A: np.ndarray,
    B: np.ndarray,
    radius: np.ndarray,
    cloud: PointCloud,
    spacing: float = DEFAULT_SPACING,
) -> tuple[float, int, int, np.ndarray]:
    """The capsule nearest to the cloud, exactly: ``min_c (dist(segment_c, cloud) - r_c)``.

    Capsules ``A[c] -> B[c]`` (k, 3) [m] with radii (k,) [m]. Returns the signed
    distance [m], the capsule index, the cloud point index and the closest
    point on that capsule's segment (3,). An empty cloud gives
    ``(inf, -1, -1, NaN)``.

    With numba, up to :data:`~elbowroom.geometry.compiled.CLOUD_BRUTE_PAIRS`
    capsule-point pairs are searched by a compiled brute force
    (:func:`~elbowroom.geometry.compiled.cloud_kernel`: every point, no tree) and
    larger clouds by the tree as above; both are exact, and may name different
    points where two are equally near.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    radius = np.asarray(radius, dtype=float)
    k = A.shape[0]
    if len(cloud) == 0 or k == 0:
        return math.inf, -1, -1, np.full(3, np.nan)
    if k * len(cloud) <= CLOUD_BRUTE_PAIRS:
        kernel = cloud_kernel()
        if kernel is not None:
            ci, foot = np.empty(2, dtype=np.intp), np.empty(3)
            d = kernel(
                np.ascontiguousarray(A),
                np.ascontiguousarray(B),
                np.ascontiguousarray(radius),
                np.ascontiguousarray(cloud.points),
                ci,
                foot,
            )
            if ci[0] >= 0:
                return float(d), int(ci[0]), int(ci[1]), foot
    pts, tree = cloud.points, cloud.tree
    D = B - A
    smp = _Samples(A, D, spacing)
    U0 = _subset_bound(A, D, pts)
    G = float((U0 - radius).min())
    # A capsule can only win with points closer than G + r_c to its axis.
    reach = np.minimum(U0, G + radius)
    hopeful = np.flatnonzero((reach >= 0.0)[smp.seg])
    U, hit, lower = _refine(smp, pts, tree, np.maximum(reach, 0.0), hopeful)
    if hit.any():
        G = min(G, float((U[hit] - radius[hit]).min()))
    reach = np.minimum(U, G + radius)
    # A capsule can still win only if its lower bound allows it (lower - r <= G);
    # "no point within the bound from a sample" is not enough to drop it.
    alive = np.flatnonzero(((reach >= 0.0) & (lower - radius <= G + 1e-12))[smp.seg])
    cand, cseg, foot, dist = _candidates(smp, pts, tree, reach, alive)
    if cand.size == 0:  # cannot happen for exact bounds; stay safe on rounding
        return segments_to_cloud_fallback(A, B, radius, cloud)
    sd = dist - radius[cseg]
    j = int(np.argmin(sd))
    return float(sd[j]), int(cseg[j]), int(cand[j]), foot[j].copy()


def segments_to_cloud_fallback(
    A: np.ndarray, B: np.ndarray, radius: np.ndarray, cloud: PointCloud
) -> tuple[float, int, int, np.ndarray]:
    """Exact brute force over every point (the slow path, for degenerate bound cases)."""
    pts = cloud.points
    best = (math.inf, -1, -1, np.full(3, np.nan))
    for c in range(A.shape[0]):
        _, f = point_segment(
            pts, np.broadcast_to(A[c], pts.shape), np.broadcast_to(B[c], pts.shape)
        )
        e = pts - f
        d = np.sqrt(dot(e, e)) - radius[c]
        i = int(np.argmin(d))
        if d[i] < best[0]:
            best = (float(d[i]), c, i, f[i].copy())
    return best


def capsules_vs_cloud_table(
    A: np.ndarray,
    B: np.ndarray,
    radius: np.ndarray,
    cloud: PointCloud,
    offset: np.ndarray | None = None,
    spacing: float = DEFAULT_SPACING,
) -> Table:
    """Every capsule (k) against one point cloud moved by ``offset`` (3,) [m]: arrays (k,) and (k, 3).

    The cloud is not moved: the capsules are shifted by ``-offset`` instead, so
    its k-d tree stays valid. An empty cloud gives ``inf`` and NaN rows.
    """
    k = A.shape[0]
    if len(cloud) == 0:
        nan = np.full((k, 3), np.nan)
        return np.full(k, np.inf), nan, nan.copy(), nan.copy()
    o = np.zeros(3) if offset is None else offset
    dc, idx, foot = segments_to_cloud(A - o, B - o, cloud, spacing)
    P = cloud.points[idx]
    n, _ = core_normal(foot, P, B - A, np.zeros((k, 3)))
    return dc - radius, foot - radius[:, None] * n + o, P + o, n


@dataclass(frozen=True, eq=False, init=False)
class PointCloud(Shape):
    """A set of surface points (N, 3) [m], e.g. what a depth camera saw.

    ``N = 0`` is valid: nothing seen, every distance to it is ``+inf``. A
    k-d tree (``scipy.spatial.cKDTree``) over the points is built on the first
    distance query and kept, so build one ``PointCloud`` per sensor frame and
    query it many times.
    """

    kind = "cloud"

    points: np.ndarray
    _tree: Any = field(default=None, init=False, repr=False, compare=False)
    _centroid: Any = field(default=None, init=False, repr=False, compare=False)

    def __init__(self, points: ArrayLike) -> None:
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "_tree", None)
        self.__post_init__()

    def __post_init__(self) -> None:
        try:
            pts = np.array(self.points, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                "point_cloud.points", self.points, "expected an (N, 3) array [m]"
            ) from None
        if pts.size == 0:
            pts = pts.reshape(0, 3)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError("point_cloud.points", self.points, "expected an (N, 3) array [m]")
        if not np.all(np.isfinite(pts)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
            raise InputError(
                f"point_cloud.points[{bad}]", pts[bad], "points must be finite (no NaN or inf)"
            )
        pts = np.ascontiguousarray(pts)
        pts.flags.writeable = False
        object.__setattr__(self, "points", pts)
        centroid = pts.mean(axis=0) if len(pts) else np.zeros(3)
        centroid.flags.writeable = False
        object.__setattr__(self, "_centroid", centroid)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def position(self) -> np.ndarray:
        """Reference point: the centroid (3,) [m] (the origin for an empty cloud)."""
        c: np.ndarray = self._centroid
        return c

    @property
    def tree(self) -> Any:
        """The ``scipy.spatial.cKDTree`` of the points (built once, on first use)."""
        if self._tree is None:
            from scipy.spatial import cKDTree

            object.__setattr__(self, "_tree", cKDTree(self.points))
        return self._tree

    def translated(self, offset: Any) -> PointCloud:
        """The same cloud moved by ``offset`` (3,) [m] (a new cloud, a new tree)."""
        return PointCloud(self.points + np.asarray(offset, dtype=float))

    def bounds(self) -> np.ndarray:
        """The least and greatest point coordinates (2, 3) [m]; (0, 3) when empty."""
        if not len(self):
            return np.zeros((0, 3))
        return np.array([self.points.min(axis=0), self.points.max(axis=0)])

    @classmethod
    def capsules_table(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Table:
        """Exact, by k-d tree (:func:`capsules_vs_cloud_table`),
        one cloud at a time; the clouds are not moved (the capsules are)."""
        k, m = arm.a.shape[0], len(packed)
        dist = np.full((k, m), np.inf)
        pa, po, nrm = (np.full((k, m, 3), np.nan) for _ in range(3))
        for j, cloud in enumerate(packed):
            dist[:, j], pa[:, j], po[:, j], nrm[:, j] = capsules_vs_cloud_table(
                arm.a, arm.b, arm.radius, cloud, offsets[j], arm.cloud_spacing
            )
        return dist, pa, po, nrm

    @classmethod
    def capsules_nearest(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Nearest:
        """The nearest capsule only (:func:`capsules_to_cloud_min`,
        which drops the capsules that cannot win); an empty cloud is at ``+inf``, capsule -1."""
        m = len(packed)
        dist = np.full(m, np.inf)
        pa, po, nrm = (np.full((m, 3), np.nan) for _ in range(3))
        cap = np.full(m, -1, dtype=np.intp)
        A, B, radius = arm.a, arm.b, arm.radius
        for j, cloud in enumerate(packed):
            o = offsets[j]
            d, c, i, foot = capsules_to_cloud_min(A - o, B - o, radius, cloud, arm.cloud_spacing)
            if c < 0:
                continue
            p = cloud.points[i]
            n, _ = core_normal(foot, p, B[c] - A[c], np.zeros(3))
            dist[j], pa[j], po[j], nrm[j], cap[j] = d, foot - radius[c] * n + o, p + o, n, c
        return dist, pa, po, nrm, cap

    def ray_cast(self, o: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Points have no area: no ray hits them (the camera projects them instead)."""
        return np.full(D.shape[0], np.inf)

    def measured_points(self) -> np.ndarray:
        """The points (N, 3) [m]."""
        return self.points

    def mujoco_geom(self) -> None:
        """None: a cloud is a measurement, not a body."""
        return None

    def replay_description(self, max_points: int) -> dict[str, Any]:
        """``cloud``: ``count`` and ``points`` (at most ``max_points``, evenly subsampled)."""
        pts = np.asarray(self.points, dtype=float).reshape(-1, 3)
        if len(pts) > max_points:
            pts = pts[np.linspace(0, len(pts) - 1, max_points).astype(int)]
        return {"kind": "cloud", "count": len(pts), "points": pts}

    def __repr__(self) -> str:
        return f"PointCloud({len(self)} points)"
