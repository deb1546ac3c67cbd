# mypy: disable-error-code="no-untyped-def"
"""Optional compiled kernels (numba) for the controller's step: repulsion torque, acceleration.

Same switch as :mod:`elbowroom.geometry.compiled` (numba installed with
a dependency; ``ELBOWROOM_COMPILED=0`` turns it off). Each
kernel is the numpy code it replaces written out as loops, the same
operations in the same order but for the summation order inside matrix
products; ``tests/test_compiled.py`` holds both paths to 1e-12.

- :func:`repulsion_kernel`: ``f_v(d_j)`` (the law of
  :class:`~elbowroom.control.potential.RepulsiveLaw`) and
  ``tau_v = sum_j J_p(p_j)^T f_v(d_j) n_j`` (``RedundancyController._repulsion``).
- :func:`acceleration_kernel`: the inverse-dynamics step from the inner loop to ``q''``;
- :func:`proximity_repulsion_kernel`, :func:`null_acceleration_kernel`: two kernels
  in one call (the few-spheres query and the repulsion; the null-space update of
  :mod:`~elbowroom.control.nullspace_kernel` and the acceleration).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from elbowroom.control.formulas import point_wrench, repulsive_magnitude
from elbowroom.control.nullspace_kernel import build_nullspace_kernel
from elbowroom.jit import jit, numba_enabled

__all__ = [
    "acceleration_kernel",
    "null_acceleration_kernel",
    "proximity_repulsion_kernel",
    "repulsion_kernel",
]


def repulsion_kernel() -> Any:
    """:func:`build_repulsion_kernel`, or None without numba (or switched off)."""
    return build_repulsion_kernel() if numba_enabled() else None


@functools.cache
def build_repulsion_kernel() -> Any:
    """The compiled repulsion kernel."""
    import math

    global _magnitude, _wrench
    _magnitude = jit("float64(float64, float64, float64, float64, float64)")(repulsive_magnitude)
    _wrench = jit(
        "UniTuple(float64, 6)(float64, float64, float64, float64, float64, float64, float64)"
    )(point_wrench)

    @jit(
        "void(float64[:], float64[:, :], float64[:, :], intp[:], float64[:, :], "
        "float64[:, ::1], float64, float64, float64, float64, float64[::1], float64[::1])"
    )
    def repulse(d, normal, point, joint, J, support, K, f_max, d_safe, d_lim, tau, forces):
        """``forces[j] = f_v(d_j)``; ``tau = sum_j (J^T [F_j; p_j x F_j]) * support[joint_j]``."""
        n = tau.shape[0]
        for i in range(n):
            tau[i] = 0.0
        for j in range(d.shape[0]):
            x = d[j]
            f = _magnitude(x, K, f_max, d_safe, d_lim) if math.isfinite(x) else 0.0
            forces[j] = f
            if f <= 0.0:
                continue
            w0, w1, w2, w3, w4, w5 = _wrench(
                f, normal[j, 0], normal[j, 1], normal[j, 2], point[j, 0], point[j, 1], point[j, 2]
            )
            row = joint[j]
            for i in range(n):
                v = (
                    w0 * J[0, i]
                    + w1 * J[1, i]
                    + w2 * J[2, i]
                    + w3 * J[3, i]
                    + w4 * J[4, i]
                    + w5 * J[5, i]
                )
                tau[i] += v * support[row, i]

    return repulse


#: The kernels that other kernels call, module globals (``_update``, ``_accelerate``, ...):
#: numba keys its disk cache on the pickled closure, and a dispatcher pickles afresh in
#: every process.
_update: Any = None
_magnitude: Any = None
_wrench: Any = None
_accelerate: Any = None
_spheres_few: Any = None
_repulse: Any = None


def proximity_repulsion_kernel() -> Any:
    """:func:`build_proximity_repulsion_kernel`, or None without numba (or switched off)."""
    return build_proximity_repulsion_kernel() if numba_enabled() else None


@functools.cache
def build_proximity_repulsion_kernel() -> Any:
    """The few-spheres query and the repulsion torque in one call (one dispatch, no glue):
    :func:`~elbowroom.geometry.compiled.sphere_kernel`, then :func:`repulsion_kernel`
    on its rows, the very kernels called one after the other."""
    from elbowroom.geometry.compiled import sphere_kernel

    global _spheres_few, _repulse
    _spheres_few = sphere_kernel()
    _repulse = build_repulsion_kernel()

    @jit(
        "boolean(float64[:, :, ::1], float64[:, :, ::1], float64[::1], float64[::1], "
        "float64[:, ::1], float64[:, ::1], float64, float64[::1], intp[:, ::1], "
        "float64[:, ::1], intp[:, ::1], float64[:, :], float64[:, ::1], float64[::1], "
        "float64[::1], float64[::1])"
    )
    def query_repulse(
        H, ends, inv_len2, radius, rsum, P, t, radii, ids, F, I, J, support, law, tau, forces
    ):
        """``spheres_few(...)`` into ``F``, ``I``; then ``repulse`` with
        ``law = [K, f_max, d_safe, d_lim]`` into ``tau``, ``forces`` (False: not handled)."""
        if not _spheres_few(H, ends, inv_len2, radius, rsum, P, t, radii, ids, F, I):
            return False
        _repulse(
            F[:, 0],
            F[:, 7:10],
            F[:, 1:4],
            I[:, 2],
            J,
            support,
            law[0],
            law[1],
            law[2],
            law[3],
            tau,
            forces,
        )
        return True

    return query_repulse


def acceleration_law(
    kp: np.ndarray,
    kd: np.ndarray,
    selfmotion: Any,
    dt: float,
) -> np.ndarray:
    """The acceleration kernel's constants as one array: ``[k_v, first_order, has_spring,
    dt, K_P (m), K_D (m), M_N^-1 (r r), D (r r), K_N (r r)]``, ``D`` the damping
    ``D_N`` or, first order, ``D_N^-1`` (``selfmotion``: a
    :class:`~elbowroom.control.selfmotion.SelfMotionFilter`; ``M_N^-1`` zeros when first
    order)."""
    sm = selfmotion
    r = sm.r
    M_inv = np.zeros((r, r)) if sm.M_inv is None else sm.M_inv
    D = sm.D_inv if sm.first_order else sm.D
    head = [sm.k_v, float(sm.first_order), float(sm.has_spring), dt]
    parts = [np.asarray(x, dtype=float).reshape(-1) for x in (head, kp, kd, M_inv, D, sm.K)]
    return np.concatenate(parts)


def acceleration_kernel() -> Any:
    """:func:`build_acceleration_kernel`, or None without numba (or switched off)."""
    return build_acceleration_kernel() if numba_enabled() else None


@functools.cache
def build_acceleration_kernel() -> Any:
    """The compiled joint acceleration of the inverse-dynamics step."""

    @jit(
        "void(float64[:, :], float64[:], float64[:], float64[:], float64[:], float64, "
        "float64[:], float64[:, :], float64[:, :], float64[:, :], float64[:], "
        "float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])"
    )
    def accelerate(
        J, dq, vel_d, acc_d, err, gain, drift, pinv, N, N_dot, tau_v, law, x_N, ddq, dx_N, f_N
    ):
        """``InverseDynamicsController`` from the inner loop to ``q''`` (see its step):

        ``a* = x_d'' + g (K_D (x_d' - J q') + K_P e)``; ``x_N' = N q'``, ``f_N = N tau_v``,
        ``h_N = N' q'``; ``lambda`` by the self-motion law; ``x_N += x_N' dt``;
        ``q'' = J^+ (a* - h) + N^T lambda``. Writes ``ddq`` (n,), ``dx_N``, ``f_N`` (r,).
        ``law``: the constants, :func:`acceleration_law`.
        """
        m, n = J.shape
        r = N.shape[0]
        k_v, first_order, has_spring, dt = law[0], law[1] != 0.0, law[2] != 0.0, law[3]
        kp = law[4 : 4 + m]
        kd = law[4 + m : 4 + 2 * m]
        o, rr = 4 + 2 * m, r * r
        M_inv = law[o : o + rr].reshape((r, r))
        D_or_Dinv = law[o + rr : o + 2 * rr].reshape((r, r))
        K = law[o + 2 * rr : o + 3 * rr].reshape((r, r))
        rhs = np.empty(m)
        for i in range(m):
            jdq = 0.0
            for k in range(n):
                jdq += J[i, k] * dq[k]
            inner = kd[i] * (vel_d[i] - jdq) + kp[i] * err[i]
            a_star = acc_d[i] + (inner if gain == 1.0 else gain * inner)
            rhs[i] = a_star - drift[i]
        h = np.empty(r)
        for i in range(r):
            a = 0.0
            b = 0.0
            c = 0.0
            for k in range(n):
                a += N[i, k] * dq[k]
                b += N[i, k] * tau_v[k]
                c += N_dot[i, k] * dq[k]
            dx_N[i] = a
            f_N[i] = b
            h[i] = c
        force = np.empty(r)
        for i in range(r):
            kx = 0.0
            if has_spring:
                for k in range(r):
                    kx += K[i, k] * x_N[k]
            force[i] = f_N[i] - kx if has_spring else f_N[i]
        lam = np.empty(r)
        if first_order:
            for i in range(r):
                v = 0.0
                for k in range(r):
                    v += D_or_Dinv[i, k] * force[k]
                lam[i] = k_v * (v - dx_N[i]) - h[i]
        else:
            tmp = np.empty(r)
            for i in range(r):
                v = 0.0
                for k in range(r):
                    v += D_or_Dinv[i, k] * dx_N[k]
                tmp[i] = force[i] - v
            for i in range(r):
                v = 0.0
                for k in range(r):
                    v += M_inv[i, k] * tmp[k]
                lam[i] = v - h[i]
        for i in range(r):
            x_N[i] += dx_N[i] * dt
        for i in range(n):
            v = 0.0
            for k in range(m):
                v += pinv[i, k] * rhs[k]
            w = 0.0
            for k in range(r):
                w += N[k, i] * lam[k]
            ddq[i] = v + w

    return accelerate


def null_acceleration_kernel() -> Any:
    """:func:`build_null_acceleration_kernel`, or None without numba (or switched off)."""
    return build_null_acceleration_kernel() if numba_enabled() else None


@functools.cache
def build_null_acceleration_kernel() -> Any:
    """:func:`nullspace_kernel` then :func:`acceleration_kernel` in one call (one dispatch):
    the very kernels, one after the other (None without SciPy's Cython LAPACK table)."""
    global _update, _accelerate
    _update = build_nullspace_kernel()
    if _update is None:
        return None
    _accelerate = build_acceleration_kernel()

    @jit(
        "intc(float64[:, :], float64, float64[::1], boolean, float64, float64, "
        "float64[:, ::1], boolean, float64[:, ::1], float64[:, ::1], float64[:, ::1], "
        "float64[::1], intc[::1], int8[::1], float64[::1], float64[::1], float64[::1], "
        "float64[::1], float64[:], float64[:], float64[:], float64[:], float64, "
        "float64[:], float64[:], float64[::1], float64[::1], float64[::1], float64[::1], "
        "float64[::1])",
    )
    def null_accelerate(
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
        dq,
        vel_d,
        acc_d,
        err,
        gain,
        drift,
        tau_v,
        law,
        x_N,
        ddq,
        dx_N,
        f_N,
    ):
        """``update(J, ..., vt)``, then (converged) ``accelerate`` on its ``pinv``, ``N``,
        ``N_dot``; returns LAPACK's ``info`` (nonzero: nothing else done)."""
        info = _update(
            J, dt, orient, has_orient, eps, lambda_max2, N_prev, has_prev, pinv, N, N_dot, out,
            ints, jobs, a, s, u, vt,
        )  # fmt: skip
        if info != 0:
            return info
        _accelerate(
            J, dq, vel_d, acc_d, err, gain, drift, pinv, N, N_dot, tau_v, law, x_N, ddq, dx_N, f_N
        )
        return 0

    return null_accelerate
