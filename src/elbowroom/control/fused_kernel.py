# mypy: disable-error-code="no-untyped-def"
"""The fused step kernel (numba): from the measured state to ``q''`` in one compiled call.

One kernel runs the inverse-dynamics step's terms one after the other, each by
its own compiled kernel: the chain kinematics
(:mod:`~elbowroom.control.kinematics_kernel`), the task error and arm angle
(:mod:`~elbowroom.control.scalar`), the few-spheres or cloud query
(:mod:`~elbowroom.geometry.compiled`) and the repulsion, the null-space update
(QR where exact, else the SVD) and the acceleration
(:mod:`~elbowroom.control.compiled`). Its constants and scratch come packed by
:class:`~elbowroom.control.fused.FusedStep`; its results go to one buffer laid
out by :class:`~elbowroom.control.fused_layout.ResultLayout`.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from elbowroom.control.fused_layout import (
    DAMPING2,
    DDQ,
    DX_N,
    EE_ERROR,
    ERR,
    F_N,
    FORCES,
    JAC,
    NULL,
    PINV,
    POSE,
    PSI,
    QUERY,
    ROW_WIDTH,
    SIGMA_MIN,
    TAU_V,
)
from elbowroom.control.kinematics_kernel import build_kinematics_kernels
from elbowroom.control.scalar import build_scalar_kernels
from elbowroom.jit import jit, numba_enabled

__all__ = ["build_fused_kernel", "fused_kernel"]


def fused_kernel() -> Any:
    """:func:`build_fused_kernel`, or None without numba, switched off, or without LAPACK."""
    return build_fused_kernel() if numba_enabled() else None


#: The kernels the fused step calls, module globals so that the step is cached on disk
#: (numba keys its cache on the pickled closure; a dispatcher pickles afresh in every
#: process). Set by :func:`build_fused_kernel`.
_update: Any = None
_accelerate: Any = None
_repulse: Any = None
_spheres_few: Any = None
_placements: Any = None
_frame: Any = None
_log3: Any = None
_arm_angle: Any = None
_qr_update: Any = None
_cloud: Any = None


@functools.cache
def build_fused_kernel() -> Any:
    """The compiled step (None without SciPy's Cython LAPACK table). Needs numba."""
    from elbowroom.control.compiled import build_acceleration_kernel, build_repulsion_kernel
    from elbowroom.control.nullspace_kernel import build_nullspace_kernel
    from elbowroom.geometry.compiled import _build_cloud_kernel, sphere_kernel

    global _update, _accelerate, _repulse, _spheres_few, _placements, _frame
    global _log3, _arm_angle, _qr_update, _cloud
    _update = build_nullspace_kernel()
    if _update is None:
        return None
    _accelerate = build_acceleration_kernel()
    _repulse = build_repulsion_kernel()
    _spheres_few = sphere_kernel()
    _placements, _frame = build_kinematics_kernels()
    _log3, _arm_angle, _qr_update = build_scalar_kernels()
    _cloud = _build_cloud_kernel()

    @jit(
        "intc(float64, float64[::1], float64[::1], float64[:, ::1], float64[::1], "
        "float64[::1], float64[:, ::1], float64[:, ::1], float64[::1], float64, "
        "float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], intp[::1], "
        "intc[::1], int8[::1], float64[::1], intp[:, ::1], intp[:, ::1], "
        "Array(float64, 2, 'C', readonly=True), float64[::1])",
    )
    def step(
        t,
        q,
        dq,
        pose_d,
        vel_d,
        acc_d,
        P,
        rsum,
        radii,
        gain,
        N_prev,
        N_dot,
        x_N,
        W,
        IW,
        ints,
        jobs,
        R,
        rb,
        I,
        C,
        cl,
    ):
        """One step to ``q''``; returns 0, or 1 (degenerate sphere or cloud point) / 2
        (LAPACK) with no state changed. ``W``/``IW``: the constants and scratch laid out
        by :class:`~elbowroom.control.fused.FusedStep`; ``R``: this step's results, ``rb`` the
        bounds of its fields (:class:`~elbowroom.control.fused_layout.ResultLayout`).
        The obstacles are the sphere rows ``P`` or, with ``cl[6] = 1``, one point cloud:
        its home points ``C`` (M, 3), translated by ``cl[0:3]``, moving at ``cl[3:6]``."""
        n, m, k, ms = IW[0], IW[1], IW[2], P.shape[0]
        has_cloud = cl[6] > 0.0
        mo = ms + 1 if has_cloud else ms
        o = IW[16:]
        M = W[o[0] : o[0] + 16 * n].reshape((n, 4, 4))
        axis = W[o[1] : o[1] + 3 * n].reshape((n, 3))
        Fp = W[o[2] : o[2] + 64].reshape((4, 4, 4))
        H = W[o[3] : o[3] + 16 * (n + 1)].reshape((n + 1, 4, 4))
        Jw = W[o[4] : o[4] + 6 * n].reshape((6, n))
        J = W[o[5] : o[5] + m * n].reshape((m, n))
        drift = W[o[6] : o[6] + 6]
        omega = W[o[7] : o[7] + 3 * (n + 1)].reshape((n + 1, 3))
        pdot = W[o[8] : o[8] + 3 * (n + 1)].reshape((n + 1, 3))
        ee_support = W[o[9] : o[9] + n]
        Hc = W[o[10] : o[10] + 16 * k].reshape((k, 4, 4))
        ends = W[o[11] : o[11] + 8 * k].reshape((k, 4, 2))
        inv_len2 = W[o[12] : o[12] + k]
        radius = W[o[13] : o[13] + k]
        nj = IW[5]
        support = W[o[14] : o[14] + nj * n].reshape((nj, n))
        consts = W[o[15] : o[15] + 16]
        # The acceleration's constants (compiled.acceleration_law): consts[12:16], then
        # the gains and the self-motion law (entries 16-20), contiguous.
        law = W[o[15] + 12 : o[21]]
        orient = W[o[21] : o[21] + n]
        a = W[o[22] : o[22] + m * n]
        s = W[o[23] : o[23] + m]
        u = W[o[24] : o[24] + m * m]
        vt = W[o[25] : o[25] + n * n]
        out = W[o[26] : o[26] + 2]
        kp = IW[o[29] : o[29] + 2 * n].reshape((n, 2))
        cap_joint = IW[o[30] : o[30] + k]
        ids = IW[o[31] : o[31] + 3 * k].reshape((k, 3))
        fparent = IW[o[32] : o[32] + 4]
        # Results: the fields of ResultLayout, bounds rb (control/fused_layout.py).
        ddq = R[rb[DDQ, 0] : rb[DDQ, 1]]
        tau = R[rb[TAU_V, 0] : rb[TAU_V, 1]]
        dx_N = R[rb[DX_N, 0] : rb[DX_N, 1]]
        f_N = R[rb[F_N, 0] : rb[F_N, 1]]
        T = R[rb[POSE, 0] : rb[POSE, 1]].reshape((4, 4))
        err = R[rb[ERR, 0] : rb[ERR, 1]]
        forces = R[rb[FORCES, 0] : rb[FORCES, 1]]
        F = R[rb[QUERY, 0] : rb[QUERY, 1]].reshape((mo, ROW_WIDTH))
        pinv = R[rb[PINV, 0] : rb[PINV, 1]].reshape((n, m))
        N = R[rb[NULL, 0] : rb[NULL, 1]].reshape((1, n))
        J_out = R[rb[JAC, 0] : rb[JAC, 1]].reshape((m, n))

        _placements(q, dq, M, axis, kp, H, Jw, omega, pdot)
        _frame(H, Jw, omega, pdot, dq, kp, Fp[0], fparent[0], ee_support, m, T, J, drift)
        # Task error: p_d - p; log(R_d R^T).
        for r in range(3):
            err[r] = pose_d[r, 3] - T[r, 3]
        Rm = np.empty((3, 3))
        for r in range(3):
            for c in range(3):
                Rm[r, c] = pose_d[r, 0] * T[c, 0] + pose_d[r, 1] * T[c, 1] + pose_d[r, 2] * T[c, 2]
        _log3(
            Rm[0, 0],
            Rm[0, 1],
            Rm[0, 2],
            Rm[1, 0],
            Rm[1, 1],
            Rm[1, 2],
            Rm[2, 0],
            Rm[2, 1],
            Rm[2, 2],
            err,
        )
        R[rb[EE_ERROR, 0]] = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
        for r in range(m):
            for c in range(n):
                J_out[r, c] = J[r, c]
        # Arm angle.
        psi = math.nan
        if IW[4] == 1:
            pts = np.empty((3, 3))
            for f in range(3):
                p = fparent[f + 1]
                for r in range(3):
                    pts[f, r] = (
                        H[p, r, 0] * Fp[f + 1, 0, 3]
                        + H[p, r, 1] * Fp[f + 1, 1, 3]
                        + H[p, r, 2] * Fp[f + 1, 2, 3]
                        + H[p, r, 3]
                    )
            psi = _arm_angle(
                pts[0, 0],
                pts[0, 1],
                pts[0, 2],
                pts[1, 0],
                pts[1, 1],
                pts[1, 2],
                pts[2, 0],
                pts[2, 1],
                pts[2, 2],
                consts[5],
            )
        R[rb[PSI, 0]] = psi
        # Obstacles: the few-spheres query and the repulsion.
        for i in range(n):
            tau[i] = 0.0
        if mo > 0:
            for c in range(k):
                j = cap_joint[c]
                for r in range(4):
                    for cc in range(4):
                        Hc[c, r, cc] = H[j, r, cc]
            if ms > 0:
                if not _spheres_few(Hc, ends, inv_len2, radius, rsum, P, t, radii, ids, F, I):
                    return 1
            else:  # one cloud: the brute-force kernel on the capsule ends less its offset
                A = np.empty((k, 3))
                B = np.empty((k, 3))
                for c in range(k):
                    for r in range(3):
                        xa = 0.0
                        xb = 0.0
                        for l4 in range(4):
                            xa += Hc[c, r, l4] * ends[c, l4, 0]
                            xb += Hc[c, r, l4] * ends[c, l4, 1]
                        A[c, r] = xa - cl[r]
                        B[c, r] = xb - cl[r]
                ci = np.empty(2, dtype=np.intp)
                foot = np.empty(3)
                d = _cloud(A, B, radius, C, ci, foot)
                c = ci[0]
                if c < 0:
                    return 1
                ex = foot[0] - C[ci[1], 0]
                ey = foot[1] - C[ci[1], 1]
                ez = foot[2] - C[ci[1], 2]
                dist = math.sqrt(ex * ex + ey * ey + ez * ez)
                if not dist > 1e-12:  # the point on the capsule's axis: the unfused path
                    return 1
                nrm = (ex / dist, ey / dist, ez / dist)
                F[0, 0] = d
                for r in range(3):
                    F[0, 1 + r] = foot[r] - radius[c] * nrm[r] + cl[r]
                    F[0, 4 + r] = C[ci[1], r] + cl[r]
                    F[0, 7 + r] = nrm[r]
                    F[0, 10 + r] = cl[3 + r]
                for r in range(3):
                    I[0, r] = ids[c, r]
            if IW[3] == 1:
                _repulse(
                    F[:, 0],
                    F[:, 7:10],
                    F[:, 1:4],
                    I[:, 2],
                    Jw,
                    support,
                    consts[0],
                    consts[1],
                    consts[2],
                    consts[3],
                    tau,
                    forces,
                )
            else:
                for j in range(mo):
                    forces[j] = 0.0
        dt = consts[4]
        qa = W[o[27] : o[27] + n * m].reshape((n, m))
        qr = W[o[28] : o[28] + m * m].reshape((m, m))
        if _qr_update(J, dt, consts[6], N_prev, pinv, N, N_dot, qa, qr):
            R[rb[SIGMA_MIN, 0]] = (
                math.nan
            )  # s_min not computed (NullSpace.sigma_min computes it on demand)
            R[rb[DAMPING2, 0]] = 0.0
            info = 0
        else:
            info = _update(
                J,
                dt,
                orient,
                False,
                consts[6],
                consts[7],
                N_prev,
                True,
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
            )
            if info != 0:
                return 2
            R[rb[SIGMA_MIN, 0]] = out[0]
            R[rb[DAMPING2, 0]] = out[1]
        _accelerate(
            J, dq, vel_d, acc_d, err, gain, drift, pinv, N, N_dot, tau, law, x_N, ddq, dx_N, f_N
        )
        return 0

    return step
