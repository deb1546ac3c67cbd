# mypy: disable-error-code="no-untyped-def"
"""Optional compiled kernels (numba) for the per-period hot path: the few-spheres query.

numba is an optional dependency (``pip install elbowroom[fast]``), imported
lazily by :func:`numba_enabled` the first time a kernel is asked for; the
kernels compile once (cached on disk). Without numba, or with the environment
variable ``ELBOWROOM_COMPILED=0``, the plain-float and numpy paths run instead;
both give the same numbers to rounding (``tests/test_compiled.py``).

:func:`spheres_few` is :func:`~elbowroom.geometry.batch.capsules_vs_spheres_few`
with the capsule ends placed and the sphere centres moved inside the kernel,
the same operations in the same order.
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

__all__ = ["compiled_kernels", "numba_enabled", "sphere_kernel"]

#: Columns of a sphere row (the ``P`` argument): start (3), motion velocity (3), t0,
#: home (3), home centre (3), reported velocity (3). A static sphere has its centre
#: as start and zeros elsewhere but the reported velocity.
SPHERE_ROW = 16


_switch = {"on": os.environ.get("ELBOWROOM_COMPILED", "1") != "0"}


def numba_enabled() -> bool:
    """True when numba imports and the kernels are switched on (``ELBOWROOM_COMPILED``
    not ``0``; :func:`compiled_kernels`). Read when a controller or geometry is built."""
    return _switch["on"] and _numba_imports()


@functools.cache
def _numba_imports() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


@contextlib.contextmanager
def compiled_kernels(on: bool) -> Iterator[None]:
    """Switch the compiled kernels on or off for what is built inside the block
    (tests run both paths this way)."""
    before = _switch["on"]
    _switch["on"] = on
    try:
        yield
    finally:
        _switch["on"] = before


def jit(signature: str, cache: bool = True) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit`` with an explicit signature: compiled when defined (cached on disk
    unless ``cache=False``), so the first control period does not wait for a compiler."""
    import numba

    return numba.njit(signature, cache=cache, nogil=True, error_model="numpy")


def sphere_kernel() -> Any:
    """The compiled few-spheres kernel, or None without numba (or switched off)."""
    return _build_sphere_kernel() if numba_enabled() else None


@functools.cache
def _build_sphere_kernel() -> Any:
    import math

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
                abx, aby, abz = E[c, 0, 1] - ax, E[c, 1, 1] - ay, E[c, 2, 1] - az
                il = inv_len2[c]
                gx, gy, gz = cx - ax, cy - ay, cz - az
                s = gx * (abx * il) + gy * (aby * il) + gz * (abz * il)
                if s < 0.0:
                    s = 0.0
                elif s > 1.0:
                    s = 1.0
                gx -= s * abx
                gy -= s * aby
                gz -= s * abz
                dc = math.sqrt(gx * gx + gy * gy + gz * gz)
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
