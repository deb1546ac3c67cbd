"""Closed-form closest points between primitives: batched numpy, and the scalar segment-point law.

All functions take numpy arrays that broadcast over leading dimensions (``...``)
with coordinates in the last axis, and do no input validation (the shapes of
:mod:`elbowroom.geometry.shapes` are validated when built). Cross and dot
products are written out by hand: ``np.cross`` and ``np.linalg`` cost far more
than the arithmetic at these sizes.

Conventions: a *segment* is ``a + s (b - a)``, ``s in [0, 1]``; a *box* is
given in its own frame by its half extents ``h`` (centre at the origin, axes
along x, y, z). Signed distances are negative when the primitives overlap and
the normal then points along the minimum translation that separates them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = [
    "EPS_LEN2",
    "capsules_distance",
    "core_normal",
    "cross",
    "dot",
    "foot_offset",
    "perpendicular",
    "point_box",
    "point_segment",
    "segment_box",
    "segment_point",
    "segment_segment",
    "sum3",
    "vecdot",
]

EPS_LEN2 = 1e-24
"""Squared length [m^2] below which a segment is treated as a point (1e-12 m)."""


def _einsum_vecdot(u: np.ndarray, v: np.ndarray) -> Any:
    return np.einsum("...i,...i->...", u, v)


vecdot: Callable[[np.ndarray, np.ndarray], Any] = getattr(np, "vecdot", _einsum_vecdot)
"""Dot product over the last axis with broadcasting (``np.vecdot`` on numpy >= 2, one call)."""


def dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise dot product over the last axis, ``(..., 3) x (..., 3) -> (...)`` (broadcasting)."""
    out: np.ndarray = vecdot(u, v)
    return out


def sum3(x: np.ndarray) -> np.ndarray:
    """Sum over a last axis of length 3, as two additions (numpy's short-axis reductions are slow)."""
    out: np.ndarray = x[..., 0] + x[..., 1] + x[..., 2]
    return out


def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise cross product ``u x v`` over the last axis, (..., 3)."""
    u0, u1, u2 = u[..., 0], u[..., 1], u[..., 2]
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    return np.stack((u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0), axis=-1)


def perpendicular(u: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to each row of ``u`` (..., 3); ``+z`` for zero rows.

    Uses ``u x e_k`` with ``e_k`` the axis along ``u``'s smallest component, so
    the result is well conditioned for every nonzero ``u``.
    """
    u = np.asarray(u, dtype=float)
    k = np.argmin(np.abs(u), axis=-1)
    e = np.zeros(u.shape)
    np.put_along_axis(e, k[..., None], 1.0, axis=-1)
    w = cross(u, e)
    n = np.sqrt(dot(w, w))
    zero = n < 1e-300
    out = np.where(
        zero[..., None], np.array([0.0, 0.0, 1.0]), w / np.where(zero, 1.0, n)[..., None]
    )
    return out


def point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point on segment ``a -> b`` to ``p``: parameter ``s`` (...) and point (..., 3)."""
    ab = b - a
    L2 = dot(ab, ab)
    point_like = L2 <= EPS_LEN2
    s = dot(p - a, ab) / np.where(point_like, 1.0, L2)
    s = np.where(point_like, 0.0, np.clip(s, 0.0, 1.0))
    return s, a + s[..., None] * ab


def segment_point(
    ax: float,
    ay: float,
    az: float,
    abx: float,
    aby: float,
    abz: float,
    inv_len2: float,
    px: float,
    py: float,
    pz: float,
) -> tuple[float, float, float, float]:
    """The closest point of the segment ``a + s ab`` to ``p``, in plain floats: the offset
    ``g = p - (a + s ab)`` (three floats) and its length ``|g|`` [m], with
    ``s = clamp((p - a).(ab inv_len2), 0, 1)`` and ``inv_len2 = 1 / |ab|^2`` (0 for a point).

    The one source of this law for the plain-float and compiled paths (the few-spheres
    query, :func:`~elbowroom.geometry.batch.capsules_vs_spheres_few`, and its numba kernel,
    which jits this function); the batched numpy paths use :func:`point_segment`.
    """
    gx, gy, gz = px - ax, py - ay, pz - az
    s = gx * (abx * inv_len2) + gy * (aby * inv_len2) + gz * (abz * inv_len2)
    gx, gy, gz = foot_offset(s, gx, gy, gz, abx, aby, abz)
    return gx, gy, gz, math.sqrt(gx * gx + gy * gy + gz * gz)


def foot_offset(
    s: float, gx: float, gy: float, gz: float, abx: float, aby: float, abz: float
) -> tuple[float, float, float]:
    """``g - clamp(s, 0, 1) ab`` in plain floats: from ``g = p - a`` to the offset of ``p``
    from the segment's closest point, for a projection ``s`` (a NaN stays NaN and -0
    stays -0, as in numpy's ``clip``). Shared by :func:`segment_point` and the compiled
    batch kernel, which computes ``s`` with numpy's own rounding."""
    if s < 0.0:
        s = 0.0
    elif s > 1.0:
        s = 1.0
    return gx - s * abx, gy - s * aby, gz - s * abz


def segment_segment(
    a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segments ``a1 -> b1`` and ``a2 -> b2``.

    Minimizes ``|a1 + s d1 - a2 - t d2|`` over ``s, t in [0, 1]`` exactly: the
    unconstrained line solution with ``s`` clamped, then ``t`` for that ``s``,
    clamped, and ``s`` recomputed when ``t`` was clamped (Ericson, *Real-Time
    Collision Detection*, §5.1.9), with points and parallel segments handled.

    Returns ``s`` (...), ``t`` (...), ``c1`` (..., 3), ``c2`` (..., 3).
    """
    d1 = b1 - a1
    d2 = b2 - a2
    r = a1 - a2
    A = dot(d1, d1)
    E = dot(d2, d2)
    F = dot(d2, r)
    C = dot(d1, r)
    B = dot(d1, d2)
    p1 = A <= EPS_LEN2
    p2 = E <= EPS_LEN2
    A_ = np.where(p1, 1.0, A)
    E_ = np.where(p2, 1.0, E)
    denom = A * E - B * B
    general = denom > 1e-12 * A * E
    s = np.where(general, np.clip((B * F - C * E) / np.where(general, denom, 1.0), 0.0, 1.0), 0.0)
    t = (B * s + F) / E_
    s_lo = np.clip(-C / A_, 0.0, 1.0)
    s_hi = np.clip((B - C) / A_, 0.0, 1.0)
    s = np.where(t < 0.0, s_lo, np.where(t > 1.0, s_hi, s))
    t = np.clip(t, 0.0, 1.0)
    # Degenerate segments (points).
    s = np.where(p1, 0.0, np.where(p2, s_lo, s))
    t = np.where(p2, 0.0, np.where(p1, np.clip(F / E_, 0.0, 1.0), t))
    c1 = a1 + s[..., None] * d1
    c2 = a2 + t[..., None] * d2
    return s, t, c1, c2


def point_box(p: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance from ``p`` (..., 3) to the box ``|x| <= h`` (box frame).

    Returns ``distance`` (...) (negative inside: minus the distance to the
    nearest face), the closest point on the box surface (..., 3) and the unit
    normal from the box toward ``p`` (..., 3) (the gradient of the distance).
    """
    p = np.asarray(p, dtype=float)
    h = np.broadcast_to(h, p.shape)
    q = np.abs(p) - h
    c = np.clip(p, -h, h)
    diff = p - c
    dout = np.sqrt(dot(diff, diff))
    inside = dout <= 0.0
    # Inside: nearest face (largest q), normal along that face's axis.
    k = np.argmax(q, axis=-1)
    qk = np.take_along_axis(q, k[..., None], axis=-1)[..., 0]
    pk = np.take_along_axis(p, k[..., None], axis=-1)[..., 0]
    sign = np.where(pk >= 0.0, 1.0, -1.0)
    axis = np.zeros(p.shape)
    np.put_along_axis(axis, k[..., None], sign[..., None], axis=-1)
    hk = np.take_along_axis(h, k[..., None], axis=-1)[..., 0]
    face_point = np.where(axis != 0.0, (sign * hk)[..., None], p)
    dist = np.where(inside, qk, dout)
    point = np.where(inside[..., None], face_point, c)
    normal = np.where(inside[..., None], axis, diff / np.where(inside, 1.0, dout)[..., None])
    return dist, point, normal


def segment_box(
    a: np.ndarray, b: np.ndarray, h: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance between segments ``a -> b`` (N, 3) and boxes ``|x| <= h`` (box frames).

    Separated: exact minimization of the convex, piecewise-quadratic squared
    distance ``f(s) = |p(s) - clamp(p(s), -h, h)|^2`` over ``s in [0, 1]``: on
    every interval between the (at most six) slab crossings ``f`` is one
    quadratic, minimized in closed form; the least of the intervals' minima is
    the global one. Overlapping: the penetration depth (the shortest
    translation that separates them) by the separating-axis theorem over the
    six candidate axes (three face normals, three ``d x e_i``), which is exact
    for a segment and a box; the witness points are where the segment, moved
    out along the normal by the depth, touches the box.

    Returns ``distance`` (N,), the witness point on the segment (N, 3), the
    witness point on the box surface (N, 3) and the unit normal from the box
    toward the segment (N, 3), with ``p_seg - p_box = distance * normal``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    h = np.broadcast_to(h, a.shape)
    dist, p, c = _segment_box_outside(a, b, h)
    diff = p - c
    normal = diff / np.where(dist > 0.0, dist, 1.0)[:, None]
    overlap = dist <= 1e-12
    if np.any(overlap):
        idx = np.flatnonzero(overlap)
        ai, bi, hi = a[idx], b[idx], h[idx]
        depth, n = _segment_box_penetration(ai, bi, hi)
        shift = (depth + 1e-9)[:, None] * n
        _, p2, c2 = _segment_box_outside(ai + shift, bi + shift, hi)
        dist = dist.copy()
        dist[idx] = -depth
        p[idx] = p2 - shift
        c[idx] = c2
        normal[idx] = n
    return dist, p, c, normal


def _segment_box_outside(
    a: np.ndarray, b: np.ndarray, h: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unsigned distance (N,), closest point on the segment and on the box (N, 3) each."""
    N = a.shape[0]
    d = b - a
    # Slab crossings s = (+-h - a) / d, clamped to [0, 1]; d = 0 gives a harmless 0.
    inv = np.divide(1.0, d, out=np.zeros_like(d), where=d != 0.0)
    bp = np.empty((N, 8))
    bp[:, 0] = 0.0
    bp[:, 1] = 1.0
    np.multiply(-h - a, inv, out=bp[:, 2:5])
    np.multiply(h - a, inv, out=bp[:, 5:8])
    np.maximum(bp, 0.0, out=bp)
    np.minimum(bp, 1.0, out=bp)
    bp.sort(axis=1)
    lo = bp[:, :-1]
    hi = bp[:, 1:]
    a3 = a[:, None, :]
    d3 = d[:, None, :]
    h3 = h[:, None, :]
    x = a3 + (0.5 * (lo + hi))[..., None] * d3
    sigma = (x > h3).astype(float) - (x < -h3)  # side of each slab on each interval
    w = sigma * sigma
    off = a3 - sigma * h3
    wd = w * d3
    num = -sum3(wd * off)
    den = sum3(wd * d3)
    ok = den > 0.0
    s_star = np.where(ok, num / np.where(ok, den, 1.0), lo)
    np.maximum(s_star, lo, out=s_star)
    np.minimum(s_star, hi, out=s_star)
    res = off + s_star[..., None] * d3
    f = sum3(w * res * res)
    s = s_star[np.arange(N), np.argmin(f, axis=1)]
    p = a + s[:, None] * d
    c = np.minimum(np.maximum(p, -h), h)
    diff = p - c
    return np.sqrt(dot(diff, diff)), p, c


def _segment_box_penetration(
    a: np.ndarray, b: np.ndarray, h: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Penetration depth (M,) >= 0 and separating direction (M, 3): SAT over six axes."""
    M = a.shape[0]
    d = b - a
    axes = np.zeros((M, 6, 3))
    axes[:, 0, 0] = axes[:, 1, 1] = axes[:, 2, 2] = 1.0
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    axes[:, 3, 1], axes[:, 3, 2] = dz, -dy  # d x e_x
    axes[:, 4, 0], axes[:, 4, 2] = -dz, dx  # d x e_y
    axes[:, 5, 0], axes[:, 5, 1] = dy, -dx  # d x e_z
    norms = np.sqrt(dot(axes, axes))
    dlen = np.sqrt(dot(d, d))
    usable = norms > 1e-9 * np.maximum(dlen, 1e-300)[:, None]
    usable[:, :3] = True
    axes = axes / np.where(usable, norms, 1.0)[..., None]
    pa = dot(axes, a[:, None, :])
    pb = dot(axes, b[:, None, :])
    rho = sum3(np.abs(axes) * h[:, None, :])
    push_plus = rho - np.minimum(pa, pb)  # move the segment by +u this far
    push_minus = np.maximum(pa, pb) + rho  # or by -u this far
    depth = np.where(usable, np.minimum(push_plus, push_minus), np.inf)
    k = np.argmin(depth, axis=1)
    rows = np.arange(M)
    sign = np.where(push_plus[rows, k] <= push_minus[rows, k], 1.0, -1.0)
    return np.maximum(depth[rows, k], 0.0), axes[rows, k] * sign[:, None]


def core_normal(
    c1: np.ndarray, c2: np.ndarray, d1: np.ndarray, d2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normal from core point ``c2`` toward ``c1`` and the core distance, rows (..., 3).

    ``d1``, ``d2`` are the segments' directions (zero for points). Where the
    cores touch (distance 0, e.g. crossing segments) the normal is the common
    perpendicular ``d1 x d2``, else a vector orthogonal to the segment(s).
    """
    diff = c1 - c2
    dist = np.sqrt(dot(diff, diff))
    ok = dist > 1e-12
    if np.all(ok):
        return diff / dist[..., None], dist
    w = cross(d1, d2)
    wn = np.sqrt(dot(w, w))
    l1 = dot(d1, d1)
    base = np.where((l1 > EPS_LEN2)[..., None], d1, d2)
    fallback = np.where(
        (wn > 1e-9 * np.sqrt(l1 * dot(d2, d2)) + 1e-300)[..., None],
        w / np.where(wn > 0.0, wn, 1.0)[..., None],
        perpendicular(base),
    )
    n = np.where(ok[..., None], diff / np.where(ok, dist, 1.0)[..., None], fallback)
    return n, dist


def capsules_distance(
    a1: np.ndarray, b1: np.ndarray, r1: Any, a2: np.ndarray, b2: np.ndarray, r2: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance between capsules (broadcast over leading axes).

    ``d = |c1 - c2| - r1 - r2`` with ``c1, c2`` the closest points of the two
    segments. Returns ``distance`` (...), ``point_1`` and ``point_2`` on the
    surfaces (..., 3), and the unit normal from capsule 2 toward capsule 1 (..., 3).
    """
    _, _, c1, c2 = segment_segment(a1, b1, a2, b2)
    n, dc = core_normal(c1, c2, b1 - a1, b2 - a2)
    r1 = np.asarray(r1, dtype=float)
    r2 = np.asarray(r2, dtype=float)
    return dc - r1 - r2, c1 - r1[..., None] * n, c2 + r2[..., None] * n, n
