"""From a depth frame's points to ball-shaped measurements: self-filter, clusters, sphere fits.

The three steps of :class:`~elbowroom.scene.tracker.ObstacleTracker` that look at
one frame alone (all lengths in metres, world frame):

1. :func:`self_filter` drops the points within ``r_i + margin`` of any of the
   arm's capsules ``(a_i, b_i, r_i)``: the distance from a point ``p`` to the
   segment is ``|p - a - s (b - a)|`` with ``s = clip((p - a).(b - a) / |b - a|^2, 0, 1)``.
2. :func:`clusters` groups the rest by Euclidean clustering: two points closer
   than ``tolerance`` belong to the same cluster (the connected components of
   that neighbour graph, by vectorized union-find); clusters of fewer than
   ``min_points`` are noise.
3. :func:`measure` turns a cluster into a centre and a conservative radius.
   The camera sees only the near surface, so the centroid lies in front of
   the obstacle's centre. With at least ``fit_min_points`` points, the
   algebraic sphere fit solves, in the least-squares sense over the points
   ``x_i`` (centred on their centroid ``m`` for conditioning),

       2 (x_i - m) . c' + k = |x_i - m|^2,     c = m + c',  r^2 = k + |c'|^2,

   and is kept when ``0 < r <= max_radius`` and the centre lies behind the
   surface as seen from the camera (``(c - m) . u > 0``, ``u`` the unit vector
   from the camera origin to ``m``). Otherwise the centre is the centroid
   pushed away from the camera by the cluster's spread ``s = max |x_i - m|``:
   ``c = m + s u``. Either way the radius is made conservative,
   ``R = max(r, max_i |x_i - c|)``: every seen point lies inside the ball.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from elbowroom.geometry.closest import dot, point_segment

__all__ = ["Measurement", "clusters", "measure", "self_filter"]


class Measurement(NamedTuple):
    """One cluster seen as a ball.

    Attributes:
        center: the ball's centre (3,) [m].
        radius: conservative radius [m]: every point of the cluster lies within it.
        residual: RMS of ``|x_i - c| - r`` over the cluster [m] (the spread about the fitted
            surface; for the fallback, the cluster's spread ``s`` itself).
        fitted: True when the sphere fit was kept, False for the pushed centroid.
        points: the cluster's points (n, 3) [m].
    """

    center: np.ndarray
    radius: float
    residual: float
    fitted: bool
    points: np.ndarray


def self_filter(
    points: np.ndarray, a: np.ndarray, b: np.ndarray, radius: np.ndarray, margin: float
) -> np.ndarray:
    """The points (M, 3) of ``points`` (N, 3) farther than ``radius + margin`` [m] from every
    capsule ``a`` (k, 3) -> ``b`` (k, 3) with radii ``radius`` (k,) [m]."""
    if points.shape[0] == 0 or a.shape[0] == 0:
        return points
    p = points[:, None, :]  # (N, 1, 3) against the capsules (k, 3)
    _, foot = point_segment(p, a, b)
    d = p - foot
    d2 = dot(d, d)
    reach = radius + margin
    keep = np.all(d2 > reach * reach, axis=1)
    out: np.ndarray = points[keep]
    return out


def clusters(points: np.ndarray, tolerance: float, min_points: int) -> list[np.ndarray]:
    """Euclidean clusters of ``points`` (N, 3): a list of (n_j, 3) arrays with
    ``n_j >= min_points``, largest first; points are linked when closer than ``tolerance`` [m]."""
    n = points.shape[0]
    if n < min_points or n == 0:
        return []
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    roots = _components(n, pairs)
    _, labels, sizes = np.unique(roots, return_inverse=True, return_counts=True)
    big = np.flatnonzero(sizes >= min_points)
    big = big[np.argsort(-sizes[big], kind="stable")]
    order = np.argsort(labels, kind="stable")
    starts = np.concatenate(([0], np.cumsum(sizes)))
    return [points[order[starts[j] : starts[j + 1]]] for j in big]


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    """The connected components of the graph of ``n`` nodes and edges ``pairs`` (M, 2): each
    node's root (the smallest node of its component), (n,).

    Union by hooking each edge's larger root under its smaller one, then full path
    compression by pointer jumping (``parent <- parent[parent]``), until every edge joins
    nodes of one root: a few vectorized passes (~6x faster here than building a sparse
    matrix for :func:`scipy.sparse.csgraph.connected_components`).
    """
    parent = np.arange(n)
    i, j = pairs[:, 0], pairs[:, 1]
    while True:
        pi, pj = parent[i], parent[j]
        apart = pi != pj
        if not apart.any():
            return parent
        pi, pj = pi[apart], pj[apart]
        np.minimum.at(parent, np.maximum(pi, pj), np.minimum(pi, pj))
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped


def measure(
    points: np.ndarray, origin: np.ndarray, fit_min_points: int, max_radius: float
) -> Measurement:
    """The ball (module docstring, step 3) of one cluster ``points`` (n, 3) [m] seen from ``origin`` (3,) [m]."""
    m = points.mean(axis=0)
    u = m - origin
    nu = math.sqrt(float(u @ u))
    u = u / nu if nu > 1e-12 else np.array([0.0, 0.0, 1.0])
    x = points - m
    spread = float(np.sqrt((x * x).sum(axis=1).max()))
    if points.shape[0] >= fit_min_points:
        A = np.empty((points.shape[0], 4))
        A[:, :3] = 2.0 * x
        A[:, 3] = 1.0
        rhs = (x * x).sum(axis=1)
        sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
        c_rel = sol[:3]
        r2 = float(sol[3] + c_rel @ c_rel)
        if r2 > 0.0:
            r = math.sqrt(r2)
            if r <= max_radius and float(c_rel @ u) > 0.0:
                e = np.sqrt(((x - c_rel) ** 2).sum(axis=1))
                res = float(np.sqrt(np.mean((e - r) ** 2)))
                return Measurement(m + c_rel, max(r, float(e.max())), res, True, points)
    c = m + spread * u
    e = np.sqrt(((points - c) ** 2).sum(axis=1))
    return Measurement(c, max(spread, float(e.max())), spread, False, points)
