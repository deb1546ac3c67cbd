"""Ray-shape intersections, vectorized over rays from one origin (the camera model's core).

Every function takes the ray origin ``o`` (3,) [m] and unit directions ``D``
(P, 3), and returns the ray parameter ``t`` (P,) [m] of the first surface hit
with ``t > T_MIN``, ``+inf`` where the ray misses.
"""

from __future__ import annotations

import numpy as np

__all__ = ["T_MIN", "ray_box", "ray_capsule", "ray_sphere"]

T_MIN = 1e-9
"""Hits closer than this [m] to the origin are ignored."""


def ray_sphere(o: np.ndarray, D: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """First hit of rays ``o + t D`` with the sphere ``|x - center| = radius``."""
    oc = o - center
    b = D @ oc
    c = float(oc @ oc) - radius * radius
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t_near = -b - root
    t_far = -b + root
    t = np.where(t_near > T_MIN, t_near, t_far)
    return np.where((disc >= 0.0) & (t > T_MIN), t, np.inf)


def ray_capsule(
    o: np.ndarray, D: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float
) -> np.ndarray:
    """First hit with the capsule (segment ``a -> b``, ``radius``).

    The capsule is the union of the end balls and the cylinder side between
    them; the first hit of a union is the least of the parts' first hits (the
    flat cylinder ends lie inside the balls, so they never come first). Only
    the rays that meet the capsule's bounding ball (centre ``(a + b) / 2``,
    radius ``|b - a| / 2 + radius``, which contains it) are tested: a camera
    frame's capsule covers a few per cent of its pixels.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    half = 0.5 * float(np.sqrt((b - a) @ (b - a)))
    oc = o - 0.5 * (a + b)
    bb = D @ oc
    R = half + radius
    disc = bb * bb - (float(oc @ oc) - R * R * (1.0 + 1e-9) - 1e-12)
    near = np.flatnonzero((disc >= 0.0) & (np.sqrt(np.maximum(disc, 0.0)) - bb > T_MIN))
    t = np.full(D.shape[0], np.inf)
    if near.size:
        t[near] = _ray_capsule_all(o, D[near], a, b, radius)
    return t


def _ray_capsule_all(
    o: np.ndarray, D: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float
) -> np.ndarray:
    """:func:`ray_capsule` for every ray of ``D``, no culling."""
    t = np.minimum(ray_sphere(o, D, a, radius), ray_sphere(o, D, b, radius))
    ab = b - a
    L = float(np.sqrt(ab @ ab))
    if L <= 1e-12:
        return t
    u = ab / L
    m = o - a
    d_par = D @ u
    m_par = float(m @ u)
    dp = D - d_par[:, None] * u
    mp = m - m_par * u
    A = np.einsum("pi,pi->p", dp, dp)
    Bq = dp @ mp
    Cq = float(mp @ mp) - radius * radius
    disc = Bq * Bq - A * Cq
    ok = (A > 1e-18) & (disc >= 0.0)
    root = np.sqrt(np.maximum(disc, 0.0))
    A_ = np.where(ok, A, 1.0)
    t_near = (-Bq - root) / A_
    t_far = (-Bq + root) / A_
    t_side = np.where(t_near > T_MIN, t_near, t_far)
    z = m_par + t_side * d_par
    side = ok & (t_side > T_MIN) & (z >= 0.0) & (z <= L)
    return np.where(side, np.minimum(t, t_side), t)


def ray_box(
    o: np.ndarray, D: np.ndarray, center: np.ndarray, R: np.ndarray, half: np.ndarray
) -> np.ndarray:
    """First hit with the oriented box (slab method in the box frame)."""
    ol = (o - center) @ R
    Dl = D @ R
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - ol) / Dl
        t2 = (half - ol) / Dl
    parallel = Dl == 0.0
    inside_slab = np.abs(ol) <= half
    lo = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t1, t2))
    t_near = np.maximum(np.maximum(lo[:, 0], lo[:, 1]), lo[:, 2])
    t_far = np.minimum(np.minimum(hi[:, 0], hi[:, 1]), hi[:, 2])
    t = np.where(t_near > T_MIN, t_near, t_far)
    return np.where((t_near <= t_far) & (t > T_MIN), t, np.inf)
