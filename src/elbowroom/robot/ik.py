"""Inverse kinematics: closed form for SRS arms, damped least squares for any arm.

The numerical solver is a Levenberg–Marquardt iteration with the damping of
Sugihara (IEEE T-RO 2011), ``dq = (J^T J + (lambda_0 + ½|e|^2) I)^-1 J^T e``,
joint values clipped to the limits after each step, restarted from random
configurations within limits when it stalls. Pose error: position difference
and the rotation log ``log(R_d R^T)`` (world-aligned).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from elbowroom.errors import InputError, UnreachableError
from elbowroom.robot.pose import IKSolution, check_pose, pose_error, rotation_error

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot, Task

__all__ = ["IKSolution", "check_pose", "pose_error", "rotation_error", "solve_ik"]


def _numerical(
    robot: Robot,
    T: np.ndarray,
    q_start: np.ndarray,
    rows: slice,
    psi: float | None,
    tol: float,
    max_iter: int,
    lam0: float,
) -> tuple[np.ndarray, float, int]:
    from elbowroom.robot.armangle import arm_angle_jacobian

    q = q_start.copy()
    err = math.inf
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -1e9)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, 1e9)
    for it in range(1, max_iter + 1):
        Tq = robot.fk(q)
        e6 = np.concatenate([T[:3, 3] - Tq[:3, 3], rotation_error(T[:3, :3], Tq[:3, :3])])
        e = e6[rows]
        J = robot.jacobian(q)[rows]
        if psi is not None:
            p, Jp = arm_angle_jacobian(robot, q)
            e = np.append(e, math.remainder(psi - p, 2 * math.pi))
            J = np.vstack([J, Jp])
        err = float(np.linalg.norm(e))
        if err < tol:
            return q, err, it
        H = J.T @ J + (lam0 + 0.5 * err * err) * np.eye(robot.n)
        q = np.clip(q + np.linalg.solve(H, J.T @ e), lo, hi)
    return q, err, max_iter


def solve_ik(
    robot: Robot,
    pose: Any,
    *,
    arm_angle: float | None = None,
    q0: Any = None,
    task: Task | None = None,
    tol: float = 1e-11,
    max_iter: int = 200,
    restarts: int = 30,
    damping: float = 1e-6,
    seed: int = 0,
) -> IKSolution:
    """Inverse kinematics to ``pose`` (4, 4), optionally at arm angle ``arm_angle`` [rad].

    Closed form (the branch nearest ``q0``) for standard-DH SRS arms with an arm
    angle; otherwise damped least squares from ``q0`` (default: mid-range), then from
    random configurations within limits (``restarts``, generator ``seed``).
    ``task`` (``"pose"``/``"position"``, default the robot's) selects the rows that
    must match; ``tol`` is on the stacked error norm.

    Raises:
        UnreachableError: no solution within the joint limits was found.
    """
    from elbowroom.robot.armangle import srs_ik_branches
    from elbowroom.robot.dh import is_srs_standard

    T = check_pose(pose)
    rows = robot.task_rows(task)
    if arm_angle is not None and not math.isfinite(arm_angle):
        raise InputError("arm_angle", arm_angle, "expected a finite angle [rad] or None")
    ref = None if q0 is None else robot.check_q(q0, "q0")
    if (
        arm_angle is not None
        and rows == slice(0, 6)
        and is_srs_standard(robot.convention, list(robot.dh_rows))
    ):
        sols = srs_ik_branches(robot, T, arm_angle, q0=ref)
        if not sols:
            raise UnreachableError(
                f"pose at arm angle {arm_angle:.4f} rad is out of reach of {robot.name!r} "
                "or breaks its joint limits on every branch; move the target closer or "
                "try another arm angle"
            )
        return sols[0]
    if arm_angle is not None:
        from elbowroom.robot.armangle import require_srs

        require_srs(robot)
    bounded = np.isfinite(robot.q_min) & np.isfinite(robot.q_max)
    mid = np.zeros(robot.n)
    mid[bounded] = 0.5 * (robot.q_min[bounded] + robot.q_max[bounded])
    start = mid if ref is None else ref
    rng = np.random.default_rng(seed)
    best = (start, math.inf, 0)
    total = 0
    for attempt in range(restarts + 1):
        if attempt > 0:
            start = robot.random_configuration(rng)
        q, err, its = _numerical(robot, T, start, rows, arm_angle, tol, max_iter, damping)
        total += its
        if err < best[1]:
            best = (q, err, total)
        if err < tol:
            break
    q, err, _ = best
    if err >= max(tol, 1e-9):
        raise UnreachableError(
            f"no joint configuration of {robot.name!r} within its limits reaches the pose "
            f"(best residual {err:.3g}); move the target closer or relax the limits"
        )
    pe, oe = pose_error(robot.fk(q), T)
    psi = robot.arm_angle(q) if robot.srs is not None else None
    return IKSolution(
        q=q,
        position_error=pe,
        orientation_error=oe if rows == slice(0, 6) else 0.0,
        arm_angle=psi,
        iterations=total,
        method="numerical",
    )
