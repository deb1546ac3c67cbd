# mypy: disable-error-code="no-untyped-def"
"""The compiled r = 1 null-space update (numba), LAPACK's ``dgesvd`` called directly.

:func:`nullspace_kernel` is :meth:`NullSpace.update
<elbowroom.control.nullspace.NullSpace.update>` for one redundant degree of
freedom, with LAPACK's ``dgesvd`` called through SciPy's Cython table: the very
routine, with the same workspace (:func:`dgesvd_lwork`), that
``scipy.linalg.lapack.dgesvd`` calls, so the factors are the same numbers. It is
called by a registered symbol name, so this kernel too is cached on disk: a
process loads every kernel instead of compiling it.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from elbowroom.control.formulas import continue_null_vector, damping2
from elbowroom.jit import jit, numba_enabled

__all__ = [
    "DGESVD_SYMBOL",
    "build_nullspace_kernel",
    "continue_null_vector_kernel",
    "dgesvd_lwork",
    "nullspace_kernel",
]

#: ``dgesvd`` of SciPy's Cython LAPACK table as a numba external function: the kernel
#: calls it by a symbol name registered in every process (:func:`_lapack_dgesvd`), not
#: by an address, so that it can be cached on disk (a module global: numba keys its
#: disk cache on the pickled closure, and an external function pickles afresh).
_dgesvd: Any = None
#: :func:`~elbowroom.control.formulas.damping2` and
#: :func:`~elbowroom.control.formulas.continue_null_vector` compiled (module globals likewise).
_damping2: Any = None
_continue: Any = None


def dgesvd_lwork(m: int, n: int) -> int:
    """The workspace size ``scipy.linalg.lapack.dgesvd`` uses by default (both paths pass it)."""
    mn = min(m, n)
    return max(3 * mn + max(m, n), 5 * mn, 1)


@functools.cache
def continue_null_vector_kernel() -> Any:
    """:func:`~elbowroom.control.formulas.continue_null_vector` compiled (needs numba)."""
    return jit(
        "void(float64[:, ::1], float64[:], boolean, float64[:, ::1], boolean, float64, "
        "float64[:, ::1])"
    )(continue_null_vector)


def nullspace_kernel() -> Any:
    """:func:`build_nullspace_kernel`, or None without numba (or switched off)."""
    return build_nullspace_kernel() if numba_enabled() else None


#: The symbol :func:`_lapack_dgesvd` registers.
DGESVD_SYMBOL = "elbowroom_scipy_dgesvd"


def _lapack_dgesvd() -> Any:
    """Register SciPy's ``dgesvd`` under :data:`DGESVD_SYMBOL`; its numba external function.

    ``dgesvd(jobu, jobvt, m, n, a, lda, s, u, ldu, vt, ldvt, work, lwork, info)``, every
    argument a pointer. None without SciPy's Cython LAPACK table.
    """
    import llvmlite.binding as ll
    from numba import types
    from numba.extending import get_cython_function_address

    try:
        addr = get_cython_function_address("scipy.linalg.cython_lapack", "dgesvd")
    except (ImportError, ValueError):
        return None
    ll.add_symbol(DGESVD_SYMBOL, addr)
    return types.ExternalFunction(DGESVD_SYMBOL, types.void(*([types.voidptr] * 14)))


@functools.cache
def build_nullspace_kernel() -> Any:
    """The compiled r = 1 null-space update (None without SciPy's Cython LAPACK table)."""
    global _dgesvd, _damping2, _continue
    if _dgesvd is None:
        _dgesvd = _lapack_dgesvd()
        if _dgesvd is None:
            return None
    _damping2 = jit("float64(float64, float64, float64)")(damping2)
    _continue = continue_null_vector_kernel()

    @jit(
        "intc(float64[:, :], float64, float64[::1], boolean, float64, float64, "
        "float64[:, ::1], boolean, float64[:, ::1], float64[:, ::1], float64[:, ::1], "
        "float64[::1], intc[::1], int8[::1], float64[::1], float64[::1], float64[::1], "
        "float64[::1])"
    )
    def update(
        J,
        dt,
        orient,
        has_orient,
        eps,
        lambda_max2,
        N_prev,
        has_prev,
        pinv,
        N,
        N_dot,
        out,
        ints,
        jobs,
        a,
        s,
        u,
        vt,
    ):
        """``pinv`` (n, m), ``N`` (1, n), ``N_dot`` (1, n); ``out = [s_min, lambda^2]``.

        ``ints = [m, n, lda, ldu, ldvt, lwork, info]``, ``jobs = b"AA"`` (full U and
        V^T); ``a`` (m n), ``s`` (m), ``u`` (m m), ``vt`` (n n) are scratch in
        Fortran order. Returns LAPACK's ``info`` (nonzero: not converged).
        """
        m, n = J.shape
        for j in range(n):
            for i in range(m):
                a[i + j * m] = J[i, j]
        work = np.empty(ints[5])
        _dgesvd(
            jobs[0:].ctypes,
            jobs[1:].ctypes,
            ints[0:].ctypes,
            ints[1:].ctypes,
            a.ctypes,
            ints[2:].ctypes,
            s.ctypes,
            u.ctypes,
            ints[3:].ctypes,
            vt.ctypes,
            ints[4:].ctypes,
            work.ctypes,
            ints[5:].ctypes,
            ints[6:].ctypes,
        )
        info = ints[6]
        if info != 0:
            return info
        smin = s[m - 1]
        lam2 = _damping2(smin, eps, lambda_max2)
        out[0] = smin
        out[1] = lam2
        # pinv = (Vt[:m].T * inv) @ U.T,  inv = s / (s^2 + lambda^2)
        for i in range(n):
            for j in range(m):
                acc = 0.0
                for k in range(m):
                    acc += (vt[k + i * n] * (s[k] / (s[k] * s[k] + lam2))) * u[j + k * m]
                pinv[i, j] = acc
        # N = Vt[m:] (one row), its sign kept continuous (or set by orient at the start).
        for i in range(n):
            N[0, i] = vt[m + i * n]
        _continue(
            N,
            N_prev[0] if has_prev else orient,
            has_prev or has_orient,
            N_prev,
            has_prev,
            dt,
            N_dot,
        )
        return 0

    return update
