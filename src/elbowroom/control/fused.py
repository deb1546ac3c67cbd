# mypy: disable-error-code="no-untyped-def"
"""The inverse-dynamics step from the measured state to ``q''`` in one compiled call (numba).

:class:`~elbowroom.control.osc.InverseDynamicsController` runs its step as a
chain of small terms: Pinocchio's kinematics, the task error, the arm angle,
the obstacle query and repulsion, the null-space update and the acceleration.
Each term is cheap; the Python between them is not. When numba is installed
(a dependency, where it has a wheel) and the case is the common one — a chain of
1-DoF revolute or prismatic joints, the r = 1 null space, the plain
mass-damping law, obstacles absent, spheres only or one point cloud small
enough for the brute-force cloud kernel — :class:`FusedStep` runs the whole
chain as one kernel:

1. forward kinematics of the joint placements (``oMi = oMi[parent] (M_i X(q_i))``,
   Pinocchio's own composition order), the world joint Jacobian (``data.J``),
   the end-effector pose, its world-aligned Jacobian and drift ``J' q'``
   (Pinocchio's classical acceleration at ``q'' = 0``);
2. the task error ``[p_d - p; log(R_d R^T)]`` and the arm angle (SRS arms);
3. the few-spheres query, or the cloud query, and the repulsion torque
   (:func:`~elbowroom.geometry.compiled.sphere_kernel`,
   :func:`~elbowroom.geometry.compiled.cloud_kernel`,
   :func:`~elbowroom.control.compiled.repulsion_kernel`);
4. the null-space update and the acceleration
   (:func:`~elbowroom.control.compiled.nullspace_kernel`,
   :func:`~elbowroom.control.compiled.acceleration_kernel`), the very kernels.

Pinocchio keeps the dynamics: the torque is its RNEA. The kinematics here are
held to Pinocchio's by ``tests/test_step_fused.py`` (1e-14 on placements,
Jacobians and drift, every built-in robot) and the step to the unfused one.
Anything else (the first step, which orients the null space; other obstacle
shapes, mixed sets, large clouds; a degenerate sphere or cloud point on a
capsule axis; LAPACK not converging) takes the unfused path, which gives the
same numbers.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import pinocchio as pin

from elbowroom.geometry.compiled import CLOUD_BRUTE_PAIRS
from elbowroom.geometry.shapes import PointCloud
from elbowroom.jit import jit, numba_enabled
from elbowroom.scene.obstacles import ObstacleSet

__all__ = ["FusedStep", "chain_kinematics", "fused_kernel", "kinematics_kernel"]

# Joint kinds of the compiled chain.
REVOLUTE, PRISMATIC = 0, 1

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def chain_kinematics(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(placements (n, 4, 4), axes (n, 3), [kind, parent] (n, 2))`` of a model whose
    joints are all 1-DoF revolute or prismatic (Pinocchio's RX/RY/RZ, PX/PY/PZ and the
    unaligned ones) with joint ``i`` at velocity index ``i - 1``; None otherwise."""
    n = model.njoints - 1
    if model.nq != n or model.nv != n:
        return None
    placements = np.empty((n, 4, 4))
    axes = np.empty((n, 3))
    ints = np.empty((n, 2), dtype=np.intp)
    for i in range(1, model.njoints):
        jm = model.joints[i]
        name = jm.shortname()
        if jm.idx_q != i - 1 or jm.idx_v != i - 1 or model.parents[i] >= i:
            return None
        if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
            kind, axis = REVOLUTE, _AXES[name[-1]]
        elif name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
            kind, axis = PRISMATIC, _AXES[name[-1]]
        elif name == "JointModelRevoluteUnaligned":
            kind, axis = REVOLUTE, tuple(np.asarray(jm.extract().axis, dtype=float).tolist())
        elif name == "JointModelPrismaticUnaligned":
            kind, axis = PRISMATIC, tuple(np.asarray(jm.extract().axis, dtype=float).tolist())
        else:
            return None
        placements[i - 1] = model.jointPlacements[i].homogeneous
        axes[i - 1] = axis
        ints[i - 1] = (kind, model.parents[i])
    return placements, axes, ints


def kinematics_kernel() -> Any:
    """:func:`_kinematics_kernel`, or None without numba (or switched off)."""
    return _kinematics_kernel() if numba_enabled() else None


@functools.cache
def _kinematics_kernel() -> Any:
    """The compiled chain kinematics: placements, world Jacobian, frame pose, Jacobian, drift."""

    @jit(
        "void(float64[::1], float64[::1], float64[:, :, ::1], float64[:, ::1], intp[:, ::1], "
        "float64[:, :, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1])"
    )
    def placements(q, dq, M, axis, kp, H, Jw, omega, pdot):
        """``H[i + 1]`` the world placement of joint ``i + 1`` (``H[0]`` the identity),
        ``Jw`` (6, n) the world joint Jacobian (Pinocchio's ``data.J``: linear rows the
        velocity of the point at the world origin), and per joint the world angular
        velocity ``omega[i + 1]`` and the velocity of its origin ``pdot[i + 1]``."""
        n = q.shape[0]
        for r in range(4):
            for c in range(4):
                H[0, r, c] = 1.0 if r == c else 0.0
        for c in range(3):
            omega[0, c] = 0.0
            pdot[0, c] = 0.0
        L = np.empty((4, 4))
        for i in range(n):
            x, y, z = axis[i, 0], axis[i, 1], axis[i, 2]
            qi = q[i]
            # L = M_i X(q_i): the joint's placement in its parent.
            if kp[i, 0] == 0:
                s, c = math.sin(qi), math.cos(qi)
                t = 1.0 - c
                X00, X01, X02 = c + x * x * t, x * y * t - z * s, x * z * t + y * s
                X10, X11, X12 = x * y * t + z * s, c + y * y * t, y * z * t - x * s
                X20, X21, X22 = x * z * t - y * s, y * z * t + x * s, c + z * z * t
                for r in range(3):
                    a0, a1, a2 = M[i, r, 0], M[i, r, 1], M[i, r, 2]
                    L[r, 0] = a0 * X00 + a1 * X10 + a2 * X20
                    L[r, 1] = a0 * X01 + a1 * X11 + a2 * X21
                    L[r, 2] = a0 * X02 + a1 * X12 + a2 * X22
                    L[r, 3] = M[i, r, 3]
            else:
                for r in range(3):
                    L[r, 0] = M[i, r, 0]
                    L[r, 1] = M[i, r, 1]
                    L[r, 2] = M[i, r, 2]
                    L[r, 3] = M[i, r, 3] + qi * (M[i, r, 0] * x + M[i, r, 1] * y + M[i, r, 2] * z)
            p = kp[i, 1]
            for r in range(3):
                a0, a1, a2 = H[p, r, 0], H[p, r, 1], H[p, r, 2]
                for c in range(3):
                    H[i + 1, r, c] = a0 * L[0, c] + a1 * L[1, c] + a2 * L[2, c]
                H[i + 1, r, 3] = a0 * L[0, 3] + a1 * L[1, 3] + a2 * L[2, 3] + H[p, r, 3]
            H[i + 1, 3, 0] = 0.0
            H[i + 1, 3, 1] = 0.0
            H[i + 1, 3, 2] = 0.0
            H[i + 1, 3, 3] = 1.0
            # World axis and the joint's column.
            ax = H[i + 1, 0, 0] * x + H[i + 1, 0, 1] * y + H[i + 1, 0, 2] * z
            ay = H[i + 1, 1, 0] * x + H[i + 1, 1, 1] * y + H[i + 1, 1, 2] * z
            az = H[i + 1, 2, 0] * x + H[i + 1, 2, 1] * y + H[i + 1, 2, 2] * z
            px, py, pz = H[i + 1, 0, 3], H[i + 1, 1, 3], H[i + 1, 2, 3]
            wpx, wpy, wpz = omega[p, 0], omega[p, 1], omega[p, 2]
            # The joint's origin is fixed in its parent body (prismatic: plus its slide).
            rx, ry, rz = px - H[p, 0, 3], py - H[p, 1, 3], pz - H[p, 2, 3]
            vx = pdot[p, 0] + (wpy * rz - wpz * ry)
            vy = pdot[p, 1] + (wpz * rx - wpx * rz)
            vz = pdot[p, 2] + (wpx * ry - wpy * rx)
            if kp[i, 0] == 0:
                Jw[0, i] = py * az - pz * ay
                Jw[1, i] = pz * ax - px * az
                Jw[2, i] = px * ay - py * ax
                Jw[3, i] = ax
                Jw[4, i] = ay
                Jw[5, i] = az
                omega[i + 1, 0] = wpx + ax * dq[i]
                omega[i + 1, 1] = wpy + ay * dq[i]
                omega[i + 1, 2] = wpz + az * dq[i]
            else:
                Jw[0, i] = ax
                Jw[1, i] = ay
                Jw[2, i] = az
                Jw[3, i] = 0.0
                Jw[4, i] = 0.0
                Jw[5, i] = 0.0
                omega[i + 1, 0] = wpx
                omega[i + 1, 1] = wpy
                omega[i + 1, 2] = wpz
                vx += ax * dq[i]
                vy += ay * dq[i]
                vz += az * dq[i]
            pdot[i + 1, 0] = vx
            pdot[i + 1, 1] = vy
            pdot[i + 1, 2] = vz

    @jit(
        "void(float64[:, :, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1], "
        "float64[::1], intp[:, ::1], float64[:, ::1], intp, float64[::1], intp, "
        "float64[:, ::1], float64[:, :], float64[::1])"
    )
    def frame(H, Jw, omega, pdot, dq, kp, F, parent, support, m, T, J, drift):
        """The frame at placement ``F`` (4, 4) in joint ``parent``: its world pose ``T``,
        its world-aligned Jacobian ``J`` (first ``m`` rows of ``[v; w]``, columns of the
        joints in ``support``) and drift ``J' q'`` (``drift[:m]``)."""
        n = dq.shape[0]
        for r in range(3):
            a0, a1, a2 = H[parent, r, 0], H[parent, r, 1], H[parent, r, 2]
            for c in range(3):
                T[r, c] = a0 * F[0, c] + a1 * F[1, c] + a2 * F[2, c]
            T[r, 3] = a0 * F[0, 3] + a1 * F[1, 3] + a2 * F[2, 3] + H[parent, r, 3]
        T[3, 0] = 0.0
        T[3, 1] = 0.0
        T[3, 2] = 0.0
        T[3, 3] = 1.0
        ex, ey, ez = T[0, 3], T[1, 3], T[2, 3]
        # Velocity of the frame's origin (fixed in its joint's body).
        wx, wy, wz = omega[parent, 0], omega[parent, 1], omega[parent, 2]
        rx, ry, rz = ex - H[parent, 0, 3], ey - H[parent, 1, 3], ez - H[parent, 2, 3]
        vex = pdot[parent, 0] + (wy * rz - wz * ry)
        vey = pdot[parent, 1] + (wz * rx - wx * rz)
        vez = pdot[parent, 2] + (wx * ry - wy * rx)
        d0 = d1 = d2 = d3 = d4 = d5 = 0.0
        for i in range(n):
            if support[i] == 0.0:
                for r in range(m):
                    J[r, i] = 0.0
                continue
            wx_, wy_, wz_ = Jw[3, i], Jw[4, i], Jw[5, i]
            # v + w x p_frame (the linear rows at the frame's origin).
            lx = Jw[0, i] + (wy_ * ez - wz_ * ey)
            ly = Jw[1, i] + (wz_ * ex - wx_ * ez)
            lz = Jw[2, i] + (wx_ * ey - wy_ * ex)
            vals = (lx, ly, lz, wx_, wy_, wz_)
            for r in range(m):
                J[r, i] = vals[r]
            p = kp[i, 1]
            # d/dt of the joint's world axis: omega_parent x a.
            opx, opy, opz = omega[p, 0], omega[p, 1], omega[p, 2]
            if kp[i, 0] == 0:
                ax, ay, az = wx_, wy_, wz_
            else:
                ax, ay, az = Jw[0, i], Jw[1, i], Jw[2, i]
            adx, ady, adz = opy * az - opz * ay, opz * ax - opx * az, opx * ay - opy * ax
            qd = dq[i]
            if kp[i, 0] == 0:
                # d/dt [a x (p_e - p_i)] = a' x (p_e - p_i) + a x (v_e - v_i)
                jx, jy, jz = ex - H[i + 1, 0, 3], ey - H[i + 1, 1, 3], ez - H[i + 1, 2, 3]
                ux, uy, uz = vex - pdot[i + 1, 0], vey - pdot[i + 1, 1], vez - pdot[i + 1, 2]
                d0 += qd * ((ady * jz - adz * jy) + (ay * uz - az * uy))
                d1 += qd * ((adz * jx - adx * jz) + (az * ux - ax * uz))
                d2 += qd * ((adx * jy - ady * jx) + (ax * uy - ay * ux))
                d3 += qd * adx
                d4 += qd * ady
                d5 += qd * adz
            else:
                d0 += qd * adx
                d1 += qd * ady
                d2 += qd * adz
        vals = (d0, d1, d2, d3, d4, d5)
        for r in range(m):
            drift[r] = vals[r]

    return placements, frame


def fused_kernel() -> Any:
    """:func:`_fused_kernel`, or None without numba, switched off, or without LAPACK."""
    return _fused_kernel() if numba_enabled() else None


#: The kernels the fused step calls, module globals so that the step is cached on disk
#: (numba keys its cache on the pickled closure; a dispatcher pickles afresh in every
#: process). Set by :func:`_fused_kernel`.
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
def _fused_kernel() -> Any:
    from elbowroom.control.compiled import (
        _acceleration_kernel,
        _nullspace_kernel,
        _repulsion_kernel,
    )
    from elbowroom.geometry.compiled import _build_cloud_kernel, sphere_kernel

    global _update, _accelerate, _repulse, _spheres_few, _placements, _frame
    global _log3, _arm_angle, _qr_update, _cloud
    _update = _nullspace_kernel()
    if _update is None:
        return None
    _accelerate = _acceleration_kernel()
    _repulse = _repulsion_kernel()
    _spheres_few = sphere_kernel()
    _placements, _frame = _kinematics_kernel()
    _log3, _arm_angle, _qr_update = _helpers()
    _cloud = _build_cloud_kernel()

    @jit(
        "intc(float64, float64[::1], float64[::1], float64[:, ::1], float64[::1], "
        "float64[::1], float64[:, ::1], float64[:, ::1], float64[::1], float64, "
        "float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], intp[::1], "
        "intc[::1], int8[::1], float64[::1], intp[:, ::1], "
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
        I,
        C,
        cl,
    ):
        """One step to ``q''``; returns 0, or 1 (degenerate sphere or cloud point) / 2
        (LAPACK) with no state changed. ``W``/``IW``: the constants and scratch laid out
        by :class:`FusedStep`; ``R``: this step's results (see :class:`FusedStep`).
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
        kpg = W[o[16] : o[16] + m]
        kdg = W[o[17] : o[17] + m]
        Mi = W[o[18] : o[18] + 1].reshape((1, 1))
        Dm = W[o[19] : o[19] + 1].reshape((1, 1))
        Km = W[o[20] : o[20] + 1].reshape((1, 1))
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
        # Results: ddq, tau_v, dx_N, f_N, T, err, psi|smin|lam2, forces, F rows, pinv, N.
        r0 = 0
        ddq = R[r0 : r0 + n]
        tau = R[r0 + n : r0 + 2 * n]
        dx_N = R[2 * n : 2 * n + 1]
        f_N = R[2 * n + 1 : 2 * n + 2]
        T = R[2 * n + 2 : 2 * n + 18].reshape((4, 4))
        err = R[2 * n + 18 : 2 * n + 24]
        misc = R[2 * n + 24 : 2 * n + 28]
        b = 2 * n + 28
        forces = R[b : b + mo]
        F = R[b + mo : b + 14 * mo].reshape((mo, 13))
        b2 = b + 14 * mo
        pinv = R[b2 : b2 + n * m].reshape((n, m))
        N = R[b2 + n * m : b2 + n * m + n].reshape((1, n))
        J_out = R[b2 + n * m + n : b2 + 2 * n * m + n].reshape((m, n))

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
        misc[3] = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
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
        misc[0] = psi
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
            misc[1] = math.nan  # s_min not computed (NullSpace.sigma_min computes it on demand)
            misc[2] = 0.0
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
            misc[1] = out[0]
            misc[2] = out[1]
        _accelerate(
            J,
            dq,
            vel_d,
            acc_d,
            err,
            kpg,
            kdg,
            gain,
            drift,
            pinv,
            N,
            N_dot,
            tau,
            Mi,
            Dm,
            Km,
            x_N,
            consts[8],
            IW[6] == 1,
            IW[7] == 1,
            dt,
            ddq,
            dx_N,
            f_N,
        )
        return 0

    return step


@functools.cache
def _helpers() -> tuple[Any, Any, Any]:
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

    @jit(
        "float64(float64, float64, float64, float64, float64, float64, float64, float64, "
        "float64, float64)"
    )
    def arm_angle(sx, sy, sz, Ex, Ey, Ez, Wx, Wy, Wz, vertical_tol):
        """:func:`~elbowroom.robot.armangle.arm_angle_from_points`, the same operations."""
        wx, wy, wz = Wx - sx, Wy - sy, Wz - sz
        L = math.sqrt(wx * wx + wy * wy + wz * wz)
        ux, uy, uz = wx / L, wy / L, wz / L
        rx, ry, rz = Ex - sx, Ey - sy, Ez - sz
        ru = rx * ux + ry * uy + rz * uz
        ex, ey, ez = rx - ru * ux, ry - ru * uy, rz - ru * uz
        if ex * ex + ey * ey + ez * ez < 1e-24:
            return 0.0
        if math.hypot(ux, uy) < vertical_tol:
            zu = ux
            vx, vy, vz = 1.0 - zu * ux, -zu * uy, -zu * uz
        else:
            zu = uz
            vx, vy, vz = -zu * ux, -zu * uy, 1.0 - zu * uz
        y = ux * (vy * ez - vz * ey) + uy * (vz * ex - vx * ez) + uz * (vx * ey - vy * ex)
        return math.atan2(y, vx * ex + vy * ey + vz * ez)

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
        dot = 0.0
        for i in range(n):
            dot += N[0, i] * N_prev[0, i]
        if dot < 0.0:
            for i in range(n):
                N[0, i] = -N[0, i]
        for i in range(n):
            N_dot[0, i] = (N[0, i] - N_prev[0, i]) / dt
        return True

    return log3, arm_angle, qr_update


class FusedStep:
    """The compiled step of one :class:`~elbowroom.control.osc.InverseDynamicsController`.

    Built by :meth:`build` (None where the case is not the common one, see the
    module docstring). :meth:`run` takes the state and this period's reference
    and returns the step's results, or None where the unfused path must run.
    It reads and updates the controller's null space (``pinv``, ``N``,
    ``N_dot``) and self-motion state (``x_N``) exactly as the unfused step does.
    """

    def __init__(
        self, ctl: Any, kernel: Any, chain: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> None:
        from elbowroom.robot.armangle import VERTICAL_TOL

        self.ctl = ctl
        self.kernel = kernel
        robot, geo, ns, sm = ctl.robot, ctl.geometry, ctl.nullspace, ctl.selfmotion
        model = robot.model
        n, m, k = ctl.n, ctl.m, geo.k
        self.n, self.m = n, m
        placements, axes, kinds = chain
        frames = [robot._ee, *(robot._srs_frames or ())]
        Fp = np.zeros((4, 4, 4))
        fparent = np.zeros(4, dtype=np.intp)
        for i, f in enumerate(frames):
            Fp[i] = model.frames[f].placement.homogeneous
            fparent[i] = model.frames[f].parentJoint
        ee_support = np.zeros(n)
        for s in model.supports[int(fparent[0])]:
            if s > 0:
                ee_support[model.joints[s].idx_v] = 1.0
        law = ctl.law
        consts = np.zeros(16)
        consts[:9] = (
            law.K,
            law.f_max,
            law.d_safe,
            law.d_lim,
            ctl.period,
            VERTICAL_TOL,
            ns.eps,
            ns.lambda_max2,
            sm.k_v,
        )
        Mi = np.zeros((1, 1)) if sm.M_inv is None else sm.M_inv
        D = sm.D_inv if sm.first_order else sm.D
        floats = [
            placements,  # 0
            axes,  # 1
            Fp,  # 2
            np.zeros((n + 1, 4, 4)),  # 3 H
            np.zeros((6, n)),  # 4 Jw
            np.zeros((m, n)),  # 5 J
            np.zeros(6),  # 6 drift
            np.zeros((n + 1, 3)),  # 7 omega
            np.zeros((n + 1, 3)),  # 8 pdot
            ee_support,  # 9
            np.zeros((k, 4, 4)),  # 10 capsule placements
            geo._ends,  # 11
            geo._inv_len2,  # 12
            geo.radius,  # 13
            geo._support,  # 14
            consts,  # 15
            ctl.kp,  # 16
            ctl.kd,  # 17
            Mi,  # 18
            D,  # 19
            sm.K,  # 20
            np.zeros(n),  # 21 orient (unused: the first step runs unfused)
            *ns._scratch,  # 22-25 a, s, u, vt
            np.zeros(2),  # 26 out
            np.zeros((n, m)),  # 27 QR scratch (J^T and its reflectors)
            np.zeros((m, m)),  # 28 R^-1
        ]
        offsets, size = [], 0
        for a in floats:
            offsets.append(size)
            size += np.asarray(a).size
        W = np.empty(size)
        for off, a in zip(offsets, floats, strict=True):
            a = np.asarray(a, dtype=float)
            W[off : off + a.size] = a.reshape(-1)
        head = 16 + 33
        ints_tail = [kinds, geo.joint, geo._ids_array, fparent]
        int_offsets, isize = [], head
        for a in ints_tail:
            int_offsets.append(isize)
            isize += np.asarray(a).size
        IW = np.zeros(isize, dtype=np.intp)
        IW[:8] = (
            n,
            m,
            k,
            int(ctl.repulsion_on),
            int(robot._srs_frames is not None),
            geo._support.shape[0],
            int(sm.first_order),
            int(sm.has_spring),
        )
        IW[16 : 16 + 29] = offsets
        IW[16 + 29 : 16 + 33] = int_offsets
        for off, a in zip(int_offsets, ints_tail, strict=True):
            a = np.asarray(a, dtype=np.intp)
            IW[off : off + a.size] = a.reshape(-1)
        self.W, self.IW = W, IW
        #: The world joint Jacobian (6, n) of the last run (Pinocchio's ``data.J``), a view
        #: of the kernel's buffer: the emergency's monitoring reads the arm's velocities.
        self.Jw = W[offsets[4] : offsets[4] + 6 * n].reshape(6, n)
        self._no_rows = np.zeros((0, 16))
        self._no_rsum = np.zeros((k, 0))
        self._no_radii = np.zeros(0)
        self._base = 2 * n + 28
        self._no_I = np.zeros((0, 3), dtype=np.intp)
        self._no_cloud = np.zeros((0, 3))
        self._no_cloud.flags.writeable = False
        self._no_cl = np.zeros(7)
        self._cl = np.zeros(7)
        self._cloud_pairs = CLOUD_BRUTE_PAIRS // max(1, k)

    def _cloud_args(self, obstacles: Any, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """``(points, [offset, velocity, 1])`` when ``obstacles`` is an ObstacleSet of one
        point cloud small enough for the brute-force kernel (and not empty); else None."""
        if type(obstacles) is not ObstacleSet or len(obstacles) != 1:
            return None
        shape = obstacles.obstacles[0].shape
        if type(shape) is not PointCloud or not 0 < len(shape) <= self._cloud_pairs:
            return None
        pts = shape.points
        if not (pts.flags.c_contiguous and pts.dtype == np.float64):
            return None
        off, vel = obstacles.offsets(t)
        cl = self._cl
        cl[0:3] = off[0]
        cl[3:6] = vel[0]
        cl[6] = 1.0
        return pts, cl

    @classmethod
    def build(cls, ctl: Any) -> FusedStep | None:
        """The fused step for ``ctl``, or None (no numba, r != 1, a joint the compiled
        chain does not know). Whether ``ctl``'s law is the one the kernel holds is the
        controller's to say (``InverseDynamicsController.keeps_fused_terms``): it builds
        this only then."""
        kernel = fused_kernel()
        if kernel is None or ctl.r != 1 or ctl.nullspace._kernel is None:
            return None
        if ctl.selfmotion.r != 1:
            return None
        chain = chain_kinematics(ctl.robot.model)
        if chain is None:
            return None
        return cls(ctl, kernel, chain)

    def run(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        pose_d: np.ndarray,
        vel_d: np.ndarray,
        acc_d: np.ndarray,
        obstacles: Any,
        gain: float,
    ) -> tuple[np.ndarray, np.ndarray, Any] | None:
        """``(R, I, plan)``: the step's results (``R`` floats: ``q''`` (n), ``tau_v`` (n),
        ``x_N'``, ``f_N``, ``T`` (16), ``e`` (6), ``[psi, s_min, lambda^2, |e_p|]``, ``f_v``
        (k), the query rows (k, 13), ``J^+`` (n m), ``N`` (n), ``J`` (m n); ``I`` the query's
        ``[capsule, link, joint]`` rows), or None: run the unfused step."""
        ctl = self.ctl
        if not math.isfinite(t):  # the unfused path says what is wrong with it
            return None
        C, cl = self._no_cloud, self._no_cl
        if obstacles is None or (isinstance(obstacles, (tuple, list)) and not obstacles):
            P, rsum, radii = self._no_rows, self._no_rsum, self._no_radii
        else:
            plan = ctl.geometry.sphere_plan(obstacles)
            if plan is not None:
                P, rsum, radii = plan.rows(obstacles, t), plan.radius_sum_array, plan.radii_array
            else:
                cloud = self._cloud_args(obstacles, t)
                if cloud is None:
                    return None
                C, cl = cloud
                P, rsum, radii = self._no_rows, self._no_rsum, self._no_radii
        mo = P.shape[0] + int(cl[6] > 0.0)
        R = np.empty(self._base + 14 * mo + self.n * (2 * self.m + 1))
        I = np.empty((mo, 3), dtype=np.intp) if mo else self._no_I
        ns, sm = ctl.nullspace, ctl.selfmotion
        try:
            code = self.kernel(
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
                ns.N,
                ns.N_dot,
                sm.x_N,
                self.W,
                self.IW,
                ns._ints,
                ns._jobs,
                R,
                I,
                C,
                cl,
            )
        except TypeError:  # an argument of another layout (e.g. a strided q): unfused
            return None
        if code != 0:
            return None
        n, m = self.n, self.m
        b = self._base + 14 * mo
        ns.pinv = R[b : b + n * m].reshape(n, m)
        ns.N = R[b + n * m : b + n * m + n].reshape(1, n)
        ns.set_factored(
            float(R[2 * n + 25]), float(R[2 * n + 26]), R[b + n * m + n :].reshape(m, n)
        )
        return R, I, mo
