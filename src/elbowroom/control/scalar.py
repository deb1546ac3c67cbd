# mypy: disable-error-code="no-untyped-def"
"""The fused step's small compiled helpers (numba): rotation log, arm angle, QR update.

- ``log3``: ``log(R)``, the rotation vector, without NaN near 0 or pi;
- ``arm_angle``: :func:`~elbowroom.robot.armangle.arm_angle_coords` compiled (the
  formula's one source);
- ``qr_update``: the r = 1 null-space update by a Householder QR of ``J^T`` where
  no damping is needed (the SVD update's ``lambda = 0`` case, the same matrices to
  rounding).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from elbowroom.control.nullspace_kernel import continue_null_vector_kernel
from elbowroom.jit import jit
from elbowroom.robot.armangle import arm_angle_coords

__all__ = ["build_scalar_kernels"]

#: The QR update's shared tail (:func:`~elbowroom.control.formulas.continue_null_vector`),
#: a module global so that the kernel is cached on disk. Set by :func:`build_scalar_kernels`.
_continue: Any = None


@functools.cache
def build_scalar_kernels() -> tuple[Any, Any, Any]:
    """``(log3, arm_angle, qr_update)``, compiled (needs numba)."""
    global _continue
    _continue = continue_null_vector_kernel()

    @jit(
        "void(float64, float64, float64, float64, float64, float64, float64, float64, "
        "float64, float64[::1])"
    )
    def log3(R00, R01, R02, R10, R11, R12, R20, R21, R22, err):
        """``err[3:6] = log(R)`` (the rotation vector), no NaN near 0 or pi."""
        tr = R00 + R11 + R22
        c = 0.5 * (tr - 1.0)
        if c > 1.0:
            c = 1.0
        elif c < -1.0:
            c = -1.0
        th = math.acos(c)
        vx, vy, vz = R21 - R12, R02 - R20, R10 - R01
        if th < 1e-4:
            f = 0.5 * (1.0 + th * th / 6.0)
            err[3], err[4], err[5] = f * vx, f * vy, f * vz
            return
        if math.pi - th > 1e-4:
            f = 0.5 * th / math.sin(th)
            err[3], err[4], err[5] = f * vx, f * vy, f * vz
            return
        # Near pi: the axis from the symmetric part (R = c I + (1 - c) a a^T + s [a]x).
        one_c = 1.0 - c
        d = (R00, R11, R22)
        big = 0
        if d[1] > d[big]:
            big = 1
        if d[2] > d[big]:
            big = 2
        ab = math.sqrt(max((d[big] - c) / one_c, 0.0))
        v = (vx, vy, vz)
        if v[big] < 0.0:
            ab = -ab
        sym = (
            (0.0, R01 + R10, R02 + R20),
            (R01 + R10, 0.0, R12 + R21),
            (R02 + R20, R12 + R21, 0.0),
        )
        ax = [0.0, 0.0, 0.0]
        for i in range(3):
            ax[i] = ab if i == big else sym[big][i] / (2.0 * one_c * ab)
        nrm = math.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
        err[3], err[4], err[5] = th * ax[0] / nrm, th * ax[1] / nrm, th * ax[2] / nrm

    # The arm angle: robot/armangle.py's one source of the formula, compiled.
    arm_angle = jit(
        "float64(float64, float64, float64, float64, float64, float64, float64, float64, "
        "float64, float64)"
    )(arm_angle_coords)

    @jit(
        "boolean(float64[:, ::1], float64, float64, float64[:, ::1], float64[:, ::1], "
        "float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1])"
    )
    def qr_update(J, dt, eps, N_prev, pinv, N, N_dot, A, Ri):
        """The r = 1 null-space update by a Householder QR of ``J^T`` where it is exact:
        ``J^T = Q R``, ``J^+ = Q_1 R^-T``, ``N = Q[:, m]`` (sign kept continuous with
        ``N_prev``), ``N_dot`` by difference. Only when ``s_min(J) >= 1 / |R^-1|_F >= eps``
        (no damping: the SVD update's ``lambda = 0`` case, the same matrices to rounding);
        False otherwise, nothing written but the scratch ``A`` (n, m) and ``Ri`` (m, m)."""
        m, n = J.shape
        for i in range(n):
            for j in range(m):
                A[i, j] = J[j, i]
        # Householder vectors stay in A's lower part (below the diagonal: v[1:], v[0] in d).
        d = np.empty(m)
        beta = np.empty(m)
        diag = np.empty(m)
        for j in range(m):
            nrm2 = 0.0
            for i in range(j, n):
                nrm2 += A[i, j] * A[i, j]
            nrm = math.sqrt(nrm2)
            if nrm == 0.0:
                return False
            alpha = -nrm if A[j, j] >= 0.0 else nrm
            v0 = A[j, j] - alpha
            vn2 = v0 * v0 + (nrm2 - A[j, j] * A[j, j])
            d[j] = v0
            beta[j] = 2.0 / vn2 if vn2 > 0.0 else 0.0
            diag[j] = alpha
            for c in range(j + 1, m):
                dot = v0 * A[j, c]
                for i in range(j + 1, n):
                    dot += A[i, j] * A[i, c]
                f = beta[j] * dot
                A[j, c] -= f * v0
                for i in range(j + 1, n):
                    A[i, c] -= f * A[i, j]
        # R^-1 (upper triangular), by columns.
        fro2 = 0.0
        for c in range(m):
            for r in range(m - 1, -1, -1):
                acc = 1.0 if r == c else 0.0
                for k in range(r + 1, c + 1):
                    acc -= A[r, k] * Ri[k, c]
                x = acc / diag[r] if r <= c else 0.0
                Ri[r, c] = x
                fro2 += x * x
        if not (fro2 > 0.0 and 1.0 / math.sqrt(fro2) >= eps):
            return False
        # pinv = H_0 ... H_{m-1} [R^-T; 0];  N = H_0 ... H_{m-1} e_m.
        for i in range(n):
            for j in range(m):
                pinv[i, j] = Ri[j, i] if i < m else 0.0
            N[0, i] = 1.0 if i == m else 0.0
        for j in range(m - 1, -1, -1):
            b = beta[j]
            v0 = d[j]
            for c in range(m):
                dot = v0 * pinv[j, c]
                for i in range(j + 1, n):
                    dot += A[i, j] * pinv[i, c]
                f = b * dot
                pinv[j, c] -= f * v0
                for i in range(j + 1, n):
                    pinv[i, c] -= f * A[i, j]
            dot = v0 * N[0, j]
            for i in range(j + 1, n):
                dot += A[i, j] * N[0, i]
            f = b * dot
            N[0, j] -= f * v0
            for i in range(j + 1, n):
                N[0, i] -= f * A[i, j]
        _continue(N, N_prev[0], True, N_prev, True, dt, N_dot)
        return True

    return log3, arm_angle, qr_update
