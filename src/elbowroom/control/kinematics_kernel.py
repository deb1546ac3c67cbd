# mypy: disable-error-code="no-untyped-def"
"""Compiled forward kinematics of a chain of 1-DoF joints (numba), Pinocchio's numbers.

:func:`chain_kinematics` reads a Pinocchio model into arrays (joint placements,
axes, kinds and parents) where every joint is 1-DoF revolute or prismatic;
:func:`kinematics_kernel` gives two kernels on them:

- ``placements``: the world placement of every joint (``oMi = oMi[parent] (M_i X(q_i))``,
  Pinocchio's own composition order), the world joint Jacobian (``data.J``) and
  each joint's world angular velocity and origin velocity;
- ``frame``: a frame's world pose, its world-aligned Jacobian and drift ``J' q'``
  (Pinocchio's classical acceleration at ``q'' = 0``).

Held to Pinocchio by ``tests/test_fused_kinematics.py`` (1e-14 on placements,
Jacobians and drift, every built-in robot). The fused step
(:mod:`~elbowroom.control.fused_kernel`) calls them.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import pinocchio as pin

from elbowroom.jit import jit, numba_enabled

__all__ = [
    "PRISMATIC",
    "REVOLUTE",
    "build_kinematics_kernels",
    "chain_kinematics",
    "kinematics_kernel",
]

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
    """:func:`build_kinematics_kernels`, or None without numba (or switched off)."""
    return build_kinematics_kernels() if numba_enabled() else None


@functools.cache
def build_kinematics_kernels() -> tuple[Any, Any]:
    """``(placements, frame)``: the compiled chain kinematics (placements, world Jacobian;
    a frame's pose, Jacobian, drift). Needs numba."""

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
