"""Batched kernels: k capsules (the arm) against m obstacles of one kind.

The arm-vs-spheres query is the controller's hot path (SPEC §4: one query per
1 ms period). Every numpy call costs about a microsecond here whatever its
size, so the numpy path of :func:`capsules_vs_spheres` is a short, fixed
sequence of whole-array operations with no Python loop over pairs, and only the
winning capsule of each sphere gets its witness points; with numba a compiled
kernel (:mod:`elbowroom.geometry.compiled`) does the same arithmetic in one call.

The ``*_table`` kernels give every (capsule, obstacle) pair: ``distance``
(k, m) [m], the point on the capsule, the point on the obstacle and the unit
normal from the obstacle toward the capsule, each (k, m, 3).
"""

from __future__ import annotations

import math

import numpy as np

from elbowroom.geometry.closest import (
    capsules_distance,
    perpendicular,
    segment_box,
    segment_point,
    vecdot,
)
from elbowroom.geometry.compiled import (
    _build_batch_sphere_kernel,
    _numba_imports,
    batch_sphere_kernel,
)
from elbowroom.geometry.shape import Table

__all__ = [
    "capsules_vs_boxes_table",
    "capsules_vs_capsules_table",
    "capsules_vs_spheres",
    "capsules_vs_spheres_few",
    "capsules_vs_spheres_table",
    "inverse_lengths2",
]


def inverse_lengths2(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``1 / |B - A|^2`` per segment (k,), 0 for zero-length segments (constant under rigid motion)."""
    AB = np.asarray(B, dtype=float) - np.asarray(A, dtype=float)
    L2 = np.einsum("ki,ki->k", AB, AB)
    return np.divide(1.0, L2, out=np.zeros_like(L2), where=L2 > 1e-24)


def capsules_vs_spheres(
    A: np.ndarray,
    B: np.ndarray,
    radius: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    inv_len2: np.ndarray | None = None,
    radius_sum: np.ndarray | None = None,
    *,
    compiled: bool | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For each sphere, the nearest of ``k`` capsules.

    Capsule ``c``: segment ``A[c] -> B[c]`` (k, 3) [m], radius ``radius[c]`` (k,);
    sphere ``j``: ``centers[j]`` (m, 3) [m], ``radii[j]`` (m,). Per pair, with
    ``s = clamp((C - A).(B - A) / |B - A|^2, 0, 1)`` and foot ``F = A + s (B - A)``:
    ``d = |C - F| - r_c - R_j`` (exact, negative when overlapping).

    With numba (:func:`~elbowroom.geometry.compiled.numba_enabled`, read at every
    call) a compiled kernel gives the numpy path's numbers bit for bit (the same
    operations in the same order; :mod:`elbowroom.geometry.compiled`) in a few
    microseconds, its three (m, 3) arrays being the rows of one (3, m, 3) block.
    The numpy path runs when it is off, and for what the kernel leaves to it: a
    centre within 1e-12 m of its nearest capsule's segment, a NaN distance, arguments
    other than float64 ndarrays of exactly the shapes above (k, m > 0).

    Args:
        inv_len2: ``1 / |B - A|^2`` (k,) if known (constant for link capsules;
            see :func:`inverse_lengths2`).
        radius_sum: ``radius[:, None] + radii`` (k, m) if known (constant for a
            given arm and obstacle set).
        compiled: True or False to use the compiled kernel (when numba imports) or
            not, whatever the switch says; None: as the switch says.

    Returns:
        ``distance`` (m,) [m]; point on the capsule (m, 3) [m]; point on the
        sphere (m, 3) [m]; unit normal from the sphere toward the capsule (m, 3);
        index of the nearest capsule (m,), the first of equal minima. A centre
        exactly on a capsule's axis gets a normal orthogonal to that axis.
    """
    if inv_len2 is None:
        inv_len2 = inverse_lengths2(A, B)
    if compiled is None:
        kernel = batch_sphere_kernel()
    else:
        kernel = _build_batch_sphere_kernel() if compiled and _numba_imports() else None
    nd = np.ndarray
    if (
        kernel is not None
        and type(A) is nd
        and type(B) is nd
        and type(radius) is nd
        and type(centers) is nd
        and type(radii) is nd
        and type(inv_len2) is nd
        and (radius_sum is None or type(radius_sum) is nd)
        and centers.ndim == 2
    ):
        m = centers.shape[0]
        d = np.empty(m)
        P = np.empty((3, m, 3))
        index = np.empty(m, dtype=np.intp)
        have = radius_sum is not None
        try:
            ok = kernel(A, B, radius, centers, radii, inv_len2, radius_sum if have else _NO_RSUM, have, d, P, index)  # fmt: skip
        except Exception:  # arguments numba does not take (dtype, rank, byte order): numpy's rules
            ok = False
        if ok:
            return d, P[0], P[1], P[2], index
    return _capsules_vs_spheres_numpy(A, B, radius, centers, radii, inv_len2, radius_sum)


_NO_RSUM = np.empty((0, 0))
_NO_RSUM.flags.writeable = False


def _capsules_vs_spheres_numpy(
    A: np.ndarray,
    B: np.ndarray,
    radius: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    inv_len2: np.ndarray,
    radius_sum: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`capsules_vs_spheres` in numpy, the pairs laid out (m, k), sphere-major:
    the capsule arrays broadcast as they are (fewer, cheaper numpy calls) and each
    sphere's row is contiguous. The numbers are those of the (k, m) layout."""
    if radius_sum is None:
        rs = radii[:, None] + radius  # (m, k)
    else:  # (k, m), transposed; 1-D or scalar: per sphere, as it broadcast against (k, m)
        rs = np.asarray(radius_sum)
        rs = rs.T if rs.ndim == 2 else rs[..., None]
    m, k = centers.shape[0], A.shape[0]
    AB = B - A
    G = centers[:, None, :] - A  # (m, k, 3): capsule start -> centre
    s = vecdot(G, AB * inv_len2[:, None])  # (m, k)
    s.clip(0.0, 1.0, out=s)
    G -= s[..., None] * AB  # now: closest axis point -> centre
    dc = np.sqrt(vecdot(G, G))
    sd = dc - rs
    i = sd.argmin(axis=1)
    flat = _row_starts(m, k) + i
    Dm = G.reshape(-1, 3).take(flat, axis=0)
    dm = dc.take(flat)
    if dm.min() > 1e-12:
        normal = Dm / -dm[:, None]  # sphere -> capsule
    else:  # a centre exactly on a capsule's axis: any direction orthogonal to it
        ok = dm > 1e-12
        normal = np.where(ok[:, None], Dm / -np.where(ok, dm, 1.0)[:, None], perpendicular(AB[i]))
    point_capsule = centers - Dm
    point_capsule -= radius.take(i)[:, None] * normal
    point_sphere = centers + radii[:, None] * normal
    return sd.take(flat), point_capsule, point_sphere, normal, i


def capsules_vs_spheres_few(
    ends: list[list[list[float]]],
    inv_len2: list[float],
    radius: list[float],
    radius_sum: list[list[float]],
    centers: list[list[float]],
    radii: list[float],
) -> tuple[list[list[float]], list[int]] | None:
    """:func:`capsules_vs_spheres` for a few pairs, in plain floats: no numpy call at all.

    The same law, evaluated in the same order; for a handful of pairs this is
    several times faster than the batched numpy path, whose cost is a fixed ~20
    numpy calls. Its dot products round every product and sum, so it gives the
    batched kernel's numbers to rounding, bit for bit only where numpy's dot
    products do the same (:func:`~elbowroom.geometry.compiled.numpy_dot_is_fused`
    False); where two capsules tie exactly, the two may name different ones.
    Arguments are Python lists: ``ends[c] = [[ax, bx], [ay, by], [az, bz]]``
    (capsule ``c``'s ends, per axis), ``inv_len2[c]``, ``radius[c]``,
    ``radius_sum[c][j]``, ``centers[j] = [x, y, z]``, ``radii[j]``.

    Returns ``(rows, nearest)``: one row per sphere, ``[d, p_capsule (3),
    p_sphere (3), normal (3)]``, and the index of its nearest capsule; or None
    when a centre lies on a capsule's axis (or a distance is NaN): call
    :func:`capsules_vs_spheres` then.
    """
    rows = []
    nearest = []
    for j, (cx, cy, cz) in enumerate(centers):
        best = math.inf
        bc = -1
        bx_ = by_ = bz_ = bd = 0.0
        for c, ((ax, bx), (ay, by), (az, bz)) in enumerate(ends):
            gx, gy, gz, dc = segment_point(
                ax, ay, az, bx - ax, by - ay, bz - az, inv_len2[c], cx, cy, cz
            )
            sd = dc - radius_sum[c][j]
            if sd < best:  # the first of equal minima, like argmin
                best, bc, bx_, by_, bz_, bd = sd, c, gx, gy, gz, dc
        if bc < 0 or not bd > 1e-12:
            return None
        nx, ny, nz = bx_ / -bd, by_ / -bd, bz_ / -bd
        rc, rs = radius[bc], radii[j]
        rows.append(
            [
                best,
                (cx - bx_) - rc * nx,
                (cy - by_) - rc * ny,
                (cz - bz_) - rc * nz,
                cx + rs * nx,
                cy + rs * ny,
                cz + rs * nz,
                nx,
                ny,
                nz,
            ]
        )
        nearest.append(bc)
    return rows, nearest


_ROW_STARTS: dict[tuple[int, int], np.ndarray] = {}


def _row_starts(m: int, k: int) -> np.ndarray:
    """``[0, k, 2k, ..., (m - 1) k]``: the flat index of each row of an (m, k) array (cached)."""
    a = _ROW_STARTS.get((m, k))
    if a is None:
        a = np.arange(0, m * k, k) if k else np.zeros(m, dtype=np.intp)
        a.flags.writeable = False
        if len(_ROW_STARTS) < 64:
            _ROW_STARTS[(m, k)] = a
    return a


def capsules_vs_spheres_table(
    A: np.ndarray, B: np.ndarray, radius: np.ndarray, centers: np.ndarray, radii: np.ndarray
) -> Table:
    """Every capsule (k) against every sphere (m, centres (m, 3), radii (m,))."""
    C = centers[None]
    d, p_obs, p_arm, n = capsules_distance(
        C, C, radii[None], A[:, None], B[:, None], radius[:, None]
    )
    return d, p_arm, p_obs, -n


def capsules_vs_capsules_table(
    A: np.ndarray, B: np.ndarray, radius: np.ndarray, a2: np.ndarray, b2: np.ndarray, r2: np.ndarray
) -> Table:
    """Every capsule (k) against every other capsule (m: ends ``a2``, ``b2`` (m, 3), radii (m,))."""
    return capsules_distance(A[:, None], B[:, None], radius[:, None], a2[None], b2[None], r2[None])


def capsules_vs_boxes_table(
    A: np.ndarray,
    B: np.ndarray,
    radius: np.ndarray,
    centers: np.ndarray,
    rotations: np.ndarray,
    half_extents: np.ndarray,
) -> Table:
    """Every capsule (k) against every box (m: centres (m, 3), rotations (m, 3, 3), half extents (m, 3)).

    Exact: :func:`~elbowroom.geometry.closest.segment_box` in each box's frame, minus the radius.
    """
    k, mb = A.shape[0], centers.shape[0]
    la = np.einsum("kmj,mjl->kml", A[:, None, :] - centers[None], rotations).reshape(-1, 3)
    lb = np.einsum("kmj,mjl->kml", B[:, None, :] - centers[None], rotations).reshape(-1, 3)
    h = np.broadcast_to(half_extents[None], (k, mb, 3)).reshape(-1, 3)
    d, ps, pb, n = segment_box(la, lb, h)
    nw = np.einsum("mlj,kmj->kml", rotations, n.reshape(k, mb, 3))
    psw = np.einsum("mlj,kmj->kml", rotations, ps.reshape(k, mb, 3)) + centers[None]
    pbw = np.einsum("mlj,kmj->kml", rotations, pb.reshape(k, mb, 3)) + centers[None]
    return d.reshape(k, mb) - radius[:, None], psw - radius[:, None, None] * nw, pbw, nw
