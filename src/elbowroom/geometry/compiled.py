# mypy: disable-error-code="no-untyped-def"
"""Optional compiled kernels (numba) for the per-period hot path: the sphere queries.

numba is a dependency (where it has wheels: Python < 3.15), imported
lazily by :func:`numba_enabled` the first time a kernel is asked for; the
kernels compile once (cached on disk). Without numba, or with the environment
variable ``ELBOWROOM_COMPILED=0``, the plain-float and numpy paths run instead;
both give the same numbers to rounding (``tests/test_compiled.py``,
``tests/test_batch_compiled.py``).

- :func:`sphere_kernel` (``spheres_few``) is
  :func:`~elbowroom.geometry.batch.capsules_vs_spheres_few` with the capsule
  ends placed and the sphere centres moved inside the kernel, the same
  operations in the same order.
- :func:`batch_sphere_kernel` (``spheres_batch``) is the numpy path of
  :func:`~elbowroom.geometry.batch.capsules_vs_spheres`, the same operations in
  the same order, the rounding of its 3-term dot products included (probed by
  :func:`numpy_dot_is_fused`): bit for bit the numpy path's numbers, so that
  both pick the same capsule where two tie in exact arithmetic (a sphere beyond
  the joint shared by two links of equal radius); to rounding only if the probe
  finds neither of the two sums it knows.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from elbowroom.jit import compiled_kernels, jit, numba_enabled
from elbowroom.jit import numba_imports as _numba_imports  # noqa: F401 (geometry/batch.py)

__all__ = [
    "batch_sphere_kernel",
    "compiled_kernels",
    "numba_enabled",
    "numpy_dot_is_fused",
    "sphere_kernel",
]

#: Columns of a sphere row (the ``P`` argument): start (3), motion velocity (3), t0,
#: home (3), home centre (3), reported velocity (3). A static sphere has its centre
#: as start and zeros elsewhere but the reported velocity.
SPHERE_ROW = 16


def sphere_kernel() -> Any:
    """The compiled few-spheres kernel, or None without numba (or switched off)."""
    return _build_sphere_kernel() if numba_enabled() else None


#: :func:`~elbowroom.geometry.closest.segment_point` and :func:`~elbowroom.geometry.closest.foot_offset`
#: compiled, for the kernels that call them (module globals, like ``_fma`` below, so that
#: the callers' disk cache stays valid).
_segment_point: Any = None
_foot_offset: Any = None


def _compile_segment_point() -> None:
    from numba.extending import register_jitable

    from elbowroom.geometry import closest

    global _segment_point, _foot_offset
    if _foot_offset is None:
        register_jitable(closest.foot_offset)  # callable from segment_point once it is jitted
        _foot_offset = jit("UniTuple(float64, 3)(" + ", ".join(["float64"] * 7) + ")")(
            closest.foot_offset
        )
    if _segment_point is None:
        _segment_point = jit("UniTuple(float64, 4)(" + ", ".join(["float64"] * 10) + ")")(
            closest.segment_point
        )


@functools.cache
def _build_sphere_kernel() -> Any:
    import math

    _compile_segment_point()

    @jit(
        "boolean(float64[:, :, ::1], float64[:, :, ::1], float64[::1], float64[::1], "
        "float64[:, ::1], float64[:, ::1], float64, float64[::1], intp[:, ::1], "
        "float64[:, ::1], intp[:, ::1])"
    )
    def spheres_few(H, ends, inv_len2, radius, rsum, P, t, radii, ids, F, I):
        """Rows ``[d, p_capsule, p_sphere, normal, velocity]`` (m, 13) into ``F`` and
        ``[capsule, link, joint]`` (m, 3) into ``I``; False on a centre on an axis or NaN."""
        k = H.shape[0]
        E = np.empty((k, 3, 2))
        for c in range(k):
            for r in range(3):
                for e in range(2):
                    E[c, r, e] = (
                        H[c, r, 0] * ends[c, 0, e]
                        + H[c, r, 1] * ends[c, 1, e]
                        + H[c, r, 2] * ends[c, 2, e]
                        + H[c, r, 3] * ends[c, 3, e]
                    )
        for j in range(P.shape[0]):
            dt = t - P[j, 6]
            cx = P[j, 10] + ((P[j, 0] + P[j, 3] * dt) - P[j, 7])
            cy = P[j, 11] + ((P[j, 1] + P[j, 4] * dt) - P[j, 8])
            cz = P[j, 12] + ((P[j, 2] + P[j, 5] * dt) - P[j, 9])
            best = math.inf
            bc = -1
            bx_ = by_ = bz_ = bd = 0.0
            for c in range(k):
                ax, ay, az = E[c, 0, 0], E[c, 1, 0], E[c, 2, 0]
                gx, gy, gz, dc = _segment_point(
                    ax, ay, az, E[c, 0, 1] - ax, E[c, 1, 1] - ay, E[c, 2, 1] - az,
                    inv_len2[c], cx, cy, cz,
                )  # fmt: skip
                sd = dc - rsum[c, j]
                if sd < best:
                    best, bc, bx_, by_, bz_, bd = sd, c, gx, gy, gz, dc
            if bc < 0 or not bd > 1e-12:
                return False
            nx, ny, nz = bx_ / -bd, by_ / -bd, bz_ / -bd
            rc, rs = radius[bc], radii[j]
            F[j, 0] = best
            F[j, 1] = (cx - bx_) - rc * nx
            F[j, 2] = (cy - by_) - rc * ny
            F[j, 3] = (cz - bz_) - rc * nz
            F[j, 4] = cx + rs * nx
            F[j, 5] = cy + rs * ny
            F[j, 6] = cz + rs * nz
            F[j, 7] = nx
            F[j, 8] = ny
            F[j, 9] = nz
            F[j, 10] = P[j, 13]
            F[j, 11] = P[j, 14]
            F[j, 12] = P[j, 15]
            I[j, 0] = ids[bc, 0]
            I[j, 1] = ids[bc, 1]
            I[j, 2] = ids[bc, 2]
        return True

    return spheres_few


def batch_sphere_kernel() -> Any:
    """The compiled kernel behind :func:`~elbowroom.geometry.batch.capsules_vs_spheres`,
    or None without numba (or switched off)."""
    return _build_batch_sphere_kernel() if numba_enabled() else None


@functools.cache
def numpy_dot_is_fused() -> bool | None:
    """How numpy rounds the 3-term row dot products of
    :func:`~elbowroom.geometry.batch.capsules_vs_spheres` (``vecdot``, which calls
    BLAS ``ddot``): True when it is the sequential sum with one fused multiply-add
    per term after the first, ``fma(x2, y2, fma(x1, y1, x0 y0))`` (OpenBLAS's ddot
    on an x86-64 with FMA, for one), False when it rounds every product and sum,
    ``(x0 y0 + x1 y1) + x2 y2``, None when it is neither.

    Probed once on two rows whose exact dot product, ``2^-60``, survives only the
    fused sum: ``-(1 + 2^-29) + (1 + 2^-30)^2`` with the square second, then third.
    """
    from elbowroom.geometry.closest import vecdot

    e = 2.0**-30
    x = np.array([[-(1.0 + 2.0 * e), 1.0 + e, 0.0], [-(1.0 + 2.0 * e), 0.0, 1.0 + e]])
    y = np.array([[1.0, 1.0 + e, 0.0], [1.0, 0.0, 1.0 + e]])
    got = np.asarray(vecdot(x[None], y), dtype=float).ravel().tolist()
    if got == [e * e, e * e]:
        return True
    if got == [0.0, 0.0]:
        return False
    return None


#: ``Array(float64, ndim, 'A', readonly=True)``: accepts any float64 array of that
#: rank (C-ordered, strided view, read-only) without a copy.
_RO1 = "Array(float64, 1, 'A', readonly=True)"
_RO2 = "Array(float64, 2, 'A', readonly=True)"


#: ``_fma(x, y, z)``: ``x * y + z`` rounded once (LLVM's ``llvm.fma.f64``), a numba
#: intrinsic made with the batch kernel. A module global, not a closure variable: numba
#: keys its disk cache on the pickled closure, and an intrinsic pickles with a fresh
#: uuid in every process (the kernel would compile again each time).
_fma: Any = None


def _make_fma() -> Any:
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def fma(typingctx, x, y, z):
        def codegen(context, builder, signature, args):
            return builder.fma(*args)

        return types.float64(types.float64, types.float64, types.float64), codegen

    return fma


@functools.cache
def _build_batch_sphere_kernel() -> Any:
    import math

    global _fma
    if _fma is None:
        _fma = _make_fma()
    _compile_segment_point()
    fused = numpy_dot_is_fused() is True

    @jit(
        f"boolean({_RO2}, {_RO2}, {_RO1}, {_RO2}, {_RO1}, {_RO1}, {_RO2}, boolean, "
        "float64[::1], float64[:, :, ::1], intp[::1])"
    )
    def spheres_batch(A, B, radius, centers, radii, inv_len2, rsum, have_rsum, d, P, index):
        """:func:`capsules_vs_spheres` into ``d`` (m,), ``P`` (3, m, 3) (point on the
        capsule, point on the sphere, normal) and ``index`` (m,); ``rsum`` is used when
        ``have_rsum``, else ``radius[c] + radii[j]``. False, with the outputs partly
        written, when the shapes are not the plain ones ((k, 3), (k,), (m, 3), (m,),
        (k, m); k, m > 0), a distance is NaN, all of a sphere's distances are +inf, or
        a centre is within 1e-12 of its nearest capsule's segment: the numpy path
        decides those."""
        k = A.shape[0]
        m = centers.shape[0]
        if (
            k == 0
            or m == 0
            or A.shape[1] != 3
            or B.shape[0] != k
            or B.shape[1] != 3
            or radius.shape[0] != k
            or inv_len2.shape[0] != k
            or centers.shape[1] != 3
            or radii.shape[0] != m
            or (have_rsum and (rsum.shape[0] != k or rsum.shape[1] != m))
            or d.shape[0] != m
            or P.shape[0] != 3
            or P.shape[1] != m
            or P.shape[2] != 3
            or index.shape[0] != m
        ):
            return False
        for j in range(m):
            cx, cy, cz = centers[j, 0], centers[j, 1], centers[j, 2]
            best = math.inf
            bc = -1
            bx_ = by_ = bz_ = bd = 0.0
            for c in range(k):
                ax, ay, az = A[c, 0], A[c, 1], A[c, 2]
                abx, aby, abz = B[c, 0] - ax, B[c, 1] - ay, B[c, 2] - az
                il = inv_len2[c]
                wx, wy, wz = abx * il, aby * il, abz * il
                gx, gy, gz = cx - ax, cy - ay, cz - az
                # numpy's vecdot: 0.0 + BLAS ddot (the 0.0 turns a -0 sum into +0)
                if fused:
                    s = 0.0 + _fma(gz, wz, _fma(gy, wy, gx * wx))
                else:
                    s = 0.0 + (gx * wx + gy * wy + gz * wz)
                gx, gy, gz = _foot_offset(s, gx, gy, gz, abx, aby, abz)  # numpy's clip
                if fused:
                    dc = math.sqrt(0.0 + _fma(gz, gz, _fma(gy, gy, gx * gx)))
                else:
                    dc = math.sqrt(0.0 + (gx * gx + gy * gy + gz * gz))
                sd = dc - (rsum[c, j] if have_rsum else radius[c] + radii[j])
                if sd < best:  # the first of equal minima, like argmin
                    best, bc, bx_, by_, bz_, bd = sd, c, gx, gy, gz, dc
                elif sd != sd:  # argmin would pick the NaN
                    return False
            if bc < 0 or not bd > 1e-12:
                return False
            nx, ny, nz = bx_ / -bd, by_ / -bd, bz_ / -bd
            rc, rs = radius[bc], radii[j]
            d[j] = best
            P[0, j, 0] = (cx - bx_) - rc * nx
            P[0, j, 1] = (cy - by_) - rc * ny
            P[0, j, 2] = (cz - bz_) - rc * nz
            P[1, j, 0] = cx + rs * nx
            P[1, j, 1] = cy + rs * ny
            P[1, j, 2] = cz + rs * nz
            P[2, j, 0] = nx
            P[2, j, 1] = ny
            P[2, j, 2] = nz
            index[j] = bc
        return True

    return spheres_batch


#: Largest ``capsules x points`` for which :func:`cloud_kernel` answers the arm-vs-cloud
#: query by brute force (measured: ~1.5-6 ns per pair after the box test, against a
#: k-d tree query's ~180 us of fixed cost; the two meet near 40,000 points on 4 capsules).
CLOUD_BRUTE_PAIRS = 160_000


def cloud_kernel() -> Any:
    """The compiled brute-force arm-vs-cloud kernel, or None without numba (or switched off)."""
    return _build_cloud_kernel() if numba_enabled() else None


@functools.cache
def _build_cloud_kernel() -> Any:
    import math

    ro2, ro1 = "Array(float64, 2, 'C', readonly=True)", "Array(float64, 1, 'C', readonly=True)"

    @jit(f"float64({ro2}, {ro2}, {ro1}, {ro2}, intp[::1], float64[::1])")
    def capsules_cloud(A, B, radius, pts, ci, foot):
        """``min_c (dist(segment_c, cloud) - r_c)`` over every point, exactly.

        Capsules ``A[c] -> B[c]`` (k, 3), radii (k,), points (M, 3). Returns the
        signed distance (``inf`` if k or M is 0); ``ci = [capsule, point]`` (-1 if
        none) and ``foot`` (3,) the closest point on that capsule's segment. A first
        sweep over about 64 evenly strided points gives a bound; the full sweep then
        skips every point outside the arm's bounding box grown by the bound plus the
        largest radius, and every pair whose squared distance cannot beat it (no
        square root). The first of equal minima in sweep order wins.
        """
        k = A.shape[0]
        M = pts.shape[0]
        ci[0] = -1
        ci[1] = -1
        foot[0] = foot[1] = foot[2] = math.nan
        if k == 0 or M == 0 or B.shape[0] != k or radius.shape[0] != k:
            return math.inf
        D = np.empty((k, 3))
        il = np.empty(k)
        lo = np.full(3, math.inf)
        hi = np.full(3, -math.inf)
        rmax = 0.0
        for c in range(k):
            for a in range(3):
                D[c, a] = B[c, a] - A[c, a]
                lo[a] = min(lo[a], A[c, a], B[c, a])
                hi[a] = max(hi[a], A[c, a], B[c, a])
            L2 = D[c, 0] * D[c, 0] + D[c, 1] * D[c, 1] + D[c, 2] * D[c, 2]
            il[c] = 1.0 / L2 if L2 > 1e-24 else 0.0
            rmax = max(rmax, radius[c])
        best = math.inf
        stride = max(1, M // 64)
        for sweep in range(2):
            step = stride if sweep == 0 else 1
            for i in range(0, M, step):
                px, py, pz = pts[i, 0], pts[i, 1], pts[i, 2]
                reach = best + rmax
                if (
                    px < lo[0] - reach
                    or px > hi[0] + reach
                    or py < lo[1] - reach
                    or py > hi[1] + reach
                    or pz < lo[2] - reach
                    or pz > hi[2] + reach
                ):
                    continue
                for c in range(k):
                    g = best + radius[c]  # the axis distance a point must beat
                    if g < 0.0:
                        continue
                    gx, gy, gz = px - A[c, 0], py - A[c, 1], pz - A[c, 2]
                    s = (gx * D[c, 0] + gy * D[c, 1] + gz * D[c, 2]) * il[c]
                    if s < 0.0:
                        s = 0.0
                    elif s > 1.0:
                        s = 1.0
                    ex, ey, ez = gx - s * D[c, 0], gy - s * D[c, 1], gz - s * D[c, 2]
                    e2 = ex * ex + ey * ey + ez * ez
                    if e2 < g * g:
                        d = math.sqrt(e2) - radius[c]
                        if d < best:
                            best = d
                            ci[0] = c
                            ci[1] = i
                            foot[0] = A[c, 0] + s * D[c, 0]
                            foot[1] = A[c, 1] + s * D[c, 1]
                            foot[2] = A[c, 2] + s * D[c, 2]
        return best

    return capsules_cloud
