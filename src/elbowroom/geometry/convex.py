"""Signed distance between convex sets given only by their support functions (GJK), for shapes without a closed form.

A convex set ``K`` is described by its support function ``s_K(u)``: a point of
``K`` farthest along ``u`` (:meth:`~elbowroom.geometry.shape.Shape.support`).

- Separated sets: the Gilbert-Johnson-Keerthi iteration on the Minkowski
  difference ``C = A - B``: ``v`` is the point of the current simplex nearest
  to the origin, the next vertex is ``w = s_A(-v) - s_B(v)``; it stops when
  ``|v| - v.w / |v| <= 1e-10`` m (``v.w / |v|`` bounds the distance from
  below, ``|v|`` from above). The simplex's barycentric weights give the
  witness points on ``A`` and on ``B``.
- Overlapping sets: the penetration depth ``min_|u|=1 [u.s_B(u) - u.s_A(-u)]``
  (the shortest translation of ``A`` that separates them) by an expanding
  polytope (EPA) inside ``B - A``, grown by support points until the facet
  nearest the origin is within 1e-10 m of the boundary (:func:`_penetration`);
  the witness points are where ``A``, moved out along the normal by the depth,
  touches ``B``.

Capsules (the arm's links) are their segment's set grown by the radius:
``d = d(segment, K) - r``. Cost: about a millisecond per separated pair in
Python (ten or twenty iterations), about ten when they overlap: the fallback
that makes a new convex shape work; shapes on the hot path keep closed forms
(:mod:`elbowroom.geometry.closest`, :mod:`elbowroom.geometry.batch`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["capsules_vs_convex_table", "convex_distance", "segment_support"]

Support = Callable[[np.ndarray], np.ndarray]

_TOL = 1e-10
"""GJK stops when ``|v|`` is within this [m] of the distance's lower bound."""
_MAX_ITER = 128


# The faces of a simplex of n vertices, those with the newest vertex (n - 1) first: the
# nearest point lies on one of them (GJK's invariant); the others are for rounding.
def _faces(n: int) -> list[tuple[int, ...]]:
    every = [s for r in range(1, n + 1) for s in itertools.combinations(range(n), r)]
    return [s for s in every if n - 1 in s] + [s for s in every if n - 1 not in s]


_SUBSETS = {n: _faces(n) for n in range(1, 5)}
_NEWEST = {n: sum(1 for s in _SUBSETS[n] if n - 1 in s) for n in _SUBSETS}


def segment_support(a: np.ndarray, b: np.ndarray) -> Support:
    """The support function of the segment ``a -> b`` (an end; ``a`` on a tie)."""
    return lambda u: a if float(u @ a) >= float(u @ b) else b


def _solve(G: list[list[float]], r: list[float]) -> list[float] | None:
    """``G x = r`` for a 1x1, 2x2 or 3x3 ``G`` by Cramer's rule; None when singular."""
    n = len(r)
    if n == 1:
        return [r[0] / G[0][0]] if G[0][0] > 1e-300 else None
    if n == 2:
        det = G[0][0] * G[1][1] - G[0][1] * G[1][0]
        if abs(det) <= 1e-24 * max(1e-300, G[0][0] * G[1][1]):
            return None
        return [(r[0] * G[1][1] - G[0][1] * r[1]) / det, (G[0][0] * r[1] - r[0] * G[1][0]) / det]
    (a, b, c), (d, e, f), (g, h, k) = G
    det = a * (e * k - f * h) - b * (d * k - f * g) + c * (d * h - e * g)
    if abs(det) <= 1e-24 * max(1e-300, a * e * k):
        return None
    x0, x1, x2 = r
    return [
        (x0 * (e * k - f * h) - b * (x1 * k - f * x2) + c * (x1 * h - e * x2)) / det,
        (a * (x1 * k - f * x2) - x0 * (d * k - f * g) + c * (d * x2 - x1 * g)) / det,
        (a * (e * x2 - x1 * h) - b * (d * x2 - x1 * g) + x0 * (d * h - e * g)) / det,
    ]


def _nearest_on_simplex(W: list[np.ndarray]) -> tuple[np.ndarray, list[int], np.ndarray]:
    """The point of ``conv(W)`` nearest to the origin, the vertices of the face that
    holds it and its barycentric weights: the least of the affine projections onto
    every face whose weights are all positive (the nearest point is one of them).
    Plain floats: a handful of numbers, where numpy's calls would cost more."""
    P = [w.tolist() for w in W]
    best_vv = math.inf
    best: tuple[list[int], list[float], list[float]] = ([0], [1.0], P[0])
    for count, sub in enumerate(_SUBSETS[len(P)]):
        if count == _NEWEST[len(P)] and best_vv < math.inf:
            break  # a face with the newest vertex holds the nearest point
        p0 = P[sub[0]]
        if len(sub) == 1:
            lam, v = [1.0], p0
        else:
            E = [[P[i][x] - p0[x] for x in range(3)] for i in sub[1:]]
            G = [[sum(ei[x] * ej[x] for x in range(3)) for ej in E] for ei in E]
            mu = _solve(G, [-sum(ei[x] * p0[x] for x in range(3)) for ei in E])
            if mu is None:
                continue
            lam = [1.0 - sum(mu), *mu]
            if min(lam) <= 0.0:
                continue
            v = [p0[x] + sum(m * ei[x] for m, ei in zip(mu, E, strict=True)) for x in range(3)]
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if vv < best_vv:
            best_vv, best = vv, (list(sub), lam, v)
    return np.array(best[2]), best[0], np.array(best[1])


def _gjk(sa: Support, sb: Support, v: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Distance (0 when they overlap) and witness points on A and B."""
    W: list[np.ndarray] = []
    PA: list[np.ndarray] = []
    PB: list[np.ndarray] = []
    lam = np.ones(1)
    if not float(v @ v) > 0.0:
        v = np.array([1.0, 0.0, 0.0])
    for _ in range(_MAX_ITER):
        pa, pb = sa(-v), sb(v)
        w = pa - pb
        vv = float(v @ v)
        gap = vv - float(v @ w)  # |v| (|v| - lower bound on the distance)
        if W and (gap <= _TOL * math.sqrt(vv) or any(np.array_equal(w, x) for x in W)):
            break
        W.append(w)
        PA.append(pa)
        PB.append(pb)
        v, keep, lam = _nearest_on_simplex(W)
        W = [W[i] for i in keep]
        PA = [PA[i] for i in keep]
        PB = [PB[i] for i in keep]
        if len(W) == 4 or float(v @ v) <= 1e-30:
            return 0.0, lam @ np.array(PA), lam @ np.array(PB)
    return math.sqrt(float(v @ v)), lam @ np.array(PA), lam @ np.array(PB)


def _fibonacci(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    return np.stack((r * np.cos(phi), r * np.sin(phi), z), axis=1)


_DIRECTIONS = _fibonacci(128)


def _penetration(sa: Support, sb: Support) -> tuple[float, np.ndarray]:
    """``min_u [u.s_B(u) - u.s_A(-u)]`` over unit ``u`` and the minimizing ``u``.

    The function is the support function ``h_C`` of ``C = B - A`` (the origin inside it);
    its minimum is the distance from the origin to the boundary of ``C``. An expanding
    polytope (EPA, its hull by ``scipy.spatial.ConvexHull``): the support points of ``C``
    in 128 directions, then, while the facet nearest the origin (distance ``l``, a lower
    bound) has a support point beyond it (``h_C(n)``, an upper bound, more than 1e-10 m
    further), that point is added. A flat ``C`` (qhull refuses it) falls back on a local
    search from the best sampled directions.
    """

    def push(u: np.ndarray) -> float:
        return float(u @ sb(u)) - float(u @ sa(-u))

    pts = [sb(u) - sa(-u) for u in _DIRECTIONS]
    try:
        from scipy.spatial import ConvexHull

        for _ in range(_EPA_ITER):
            eq = ConvexHull(np.array(pts)).equations  # n.x + c = 0, n outward
            f = int(np.argmax(eq[:, 3]))
            n = eq[f, :3] / np.linalg.norm(eq[f, :3])
            w = sb(n) - sa(-n)
            upper = float(n @ w)
            if upper + eq[f, 3] <= 1e-10:
                return max(upper, 0.0), n
            pts.append(w)
    except Exception:  # qhull refuses a flat or degenerate set: the direction search
        pass
    vals = np.einsum("ij,ij->i", np.array(pts[: len(_DIRECTIONS)]), _DIRECTIONS)
    starts: list[np.ndarray] = []
    for k in np.argsort(vals, kind="stable"):
        if all(float(_DIRECTIONS[k] @ v) < _APART for v in starts):
            starts.append(_DIRECTIONS[k])
            if len(starts) == _STARTS:
                break
    best, u_best = math.inf, starts[0]
    for u0 in starts:
        val, u = _descend(push, u0.copy(), push(u0))
        if val < best:
            best, u_best = val, u
    return max(best, 0.0), u_best


_EPA_ITER = 64
_STARTS = 6
_APART = math.cos(math.radians(25.0))


def _descend(
    push: Callable[[np.ndarray], float], u: np.ndarray, best: float
) -> tuple[float, np.ndarray]:
    """Pattern search on the unit sphere from ``u``: eight moves in the tangent plane, the
    step halved when none improves, down to 1e-8 rad."""
    step = 0.2
    while step > 1e-8:
        e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        moved = False
        for du in (e1, -e1, e2, -e2, e1 + e2, e1 - e2, -e1 + e2, -e1 - e2):
            c = u + step * du
            c /= np.linalg.norm(c)
            val = push(c)
            if val < best:
                u, best, moved = c, val, True
        if not moved:
            step *= 0.5
    return best, u


def convex_distance(
    sa: Support, sb: Support, hint: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance between convex sets A and B given by their support functions.

    ``hint`` (3,): a vector from a point of B to a point of A (e.g. between
    their centres) to start from. Returns ``distance`` [m] (minus the
    penetration depth when they overlap), the witness points on A and on B
    (3,) and the unit normal from B toward A, with ``p_A - p_B = d n``.
    """
    d, pa, pb = _gjk(sa, sb, np.asarray(hint, dtype=float))
    if d > 1e-12:
        return d, pa, pb, (pa - pb) / d
    depth, n = _penetration(sa, sb)
    shift = (depth + 1e-9) * n
    _, pa2, pb2 = _gjk(lambda u: sa(u) + shift, sb, n)
    return -depth, pa2 - shift, pb2, n


def capsules_vs_convex_table(
    A: np.ndarray, B: np.ndarray, radius: np.ndarray, shapes: Sequence[Any]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every capsule (k: segments ``A -> B`` (k, 3), radii (k,)) against every convex
    shape (m, with ``support`` and ``position``): distance (k, m) [m], the point on the
    capsule, the point on the shape and the normal from the shape toward the capsule
    (k, m, 3) each."""
    k, m = A.shape[0], len(shapes)
    dist = np.empty((k, m))
    pa = np.empty((k, m, 3))
    po = np.empty((k, m, 3))
    nrm = np.empty((k, m, 3))
    for j, shape in enumerate(shapes):
        for c in range(k):
            a, b = A[c], B[c]
            d, p_seg, p_obs, n = convex_distance(
                segment_support(a, b), shape.support, 0.5 * (a + b) - shape.position
            )
            dist[c, j] = d - radius[c]
            pa[c, j] = p_seg - radius[c] * n
            po[c, j] = p_obs
            nrm[c, j] = n
    return dist, pa, po, nrm
