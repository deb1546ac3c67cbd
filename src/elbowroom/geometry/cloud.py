"""Exact distances from segments to large point clouds with a k-d tree.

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
from typing import TYPE_CHECKING

import numpy as np

from elbowroom.geometry.closest import dot, point_segment
from elbowroom.geometry.compiled import CLOUD_BRUTE_PAIRS, cloud_kernel

if TYPE_CHECKING:
    from elbowroom.geometry.shapes import PointCloud

__all__ = ["DEFAULT_SPACING", "capsules_to_cloud_min", "point_to_cloud", "segments_to_cloud"]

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
    G = sub[None, :, :] - A[:, None, :]  # (k, s, 3)
    L2 = dot(D, D)
    s = dot(G, D[:, None, :]) / np.where(L2 > 1e-24, L2, 1.0)[:, None]
    np.clip(s, 0.0, 1.0, out=s)
    G -= s[:, :, None] * D[:, None, :]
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
