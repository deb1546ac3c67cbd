"""The step's scalar formulas, one source for the numpy paths and the compiled kernels.

Plain Python on floats. The numpy (reference) paths call these functions as they
are; the compiled kernels (numba) compile these very functions
(:func:`~elbowroom.control.compiled.build_repulsion_kernel`,
:func:`~elbowroom.control.nullspace_kernel.build_nullspace_kernel`), so each
formula is written once and both paths compute it by the same operations. (The
arm angle's formula is :func:`~elbowroom.robot.armangle.arm_angle_coords`, the
robot's; :func:`continue_null_vector` is the compiled null-space updates' shared
tail.) A bottom module: it imports nothing from elbowroom.
"""

from __future__ import annotations

from typing import Any

__all__ = ["continue_null_vector", "damping2", "point_wrench", "repulsive_magnitude"]


def repulsive_magnitude(d: float, K: float, f_max: float, d_safe: float, d_lim: float) -> float:
    """``f_v(d)`` [N] of SPEC §4 for a distance ``d`` [m] that is not NaN:
    0 at and beyond ``d_safe``, ``f_max`` at and below ``d_lim``, ``K (1/d - 1/d_safe)``
    between (:class:`~elbowroom.control.potential.RepulsiveLaw`)."""
    if d >= d_safe:
        return 0.0
    if d <= d_lim:
        return f_max
    return K * (1.0 / d - 1.0 / d_safe)


def point_wrench(
    f: float, nx: float, ny: float, nz: float, px: float, py: float, pz: float
) -> tuple[float, float, float, float, float, float]:
    """The wrench ``[F; p x F]`` (world frame, about the origin) of the force ``F = f n``
    at the point ``p``: ``J^T`` of it (``J`` the world joint Jacobian, Pinocchio's
    ``data.J``) is the force's joint torque."""
    Fx, Fy, Fz = f * nx, f * ny, f * nz
    return Fx, Fy, Fz, py * Fz - pz * Fy, pz * Fx - px * Fz, px * Fy - py * Fx


def damping2(s_min: float, eps: float, lambda_max2: float) -> float:
    """``lambda^2`` of the damped pseudo-inverse: ``(1 - (s_min / eps)^2) lambda_max^2``
    below ``eps``, else 0 (smooth in ``s_min``; :class:`~elbowroom.control.nullspace.NullSpace`)."""
    if s_min < eps:
        return (1.0 - (s_min / eps) ** 2) * lambda_max2
    return 0.0


def continue_null_vector(
    N: Any, ref: Any, has_ref: bool, N_prev: Any, has_prev: bool, dt: float, N_dot: Any
) -> None:
    """The r = 1 null-space basis ``N`` (1, n) kept continuous, in place: its sign flipped
    where ``N ref < 0`` (``ref``: the previous basis, or at the first update the
    orientation vector; no reference, ``has_ref`` False: kept), then
    ``N_dot = (N - N_prev) / dt`` (zeros without a previous basis). Loops over plain
    floats: the compiled updates (SVD and QR) both compile this function."""
    n = N.shape[1]
    dot = 0.0
    if has_ref:
        for i in range(n):
            dot += N[0, i] * ref[i]
    if dot < 0.0:
        for i in range(n):
            N[0, i] = -N[0, i]
    for i in range(n):
        N_dot[0, i] = (N[0, i] - N_prev[0, i]) / dt if has_prev else 0.0
