"""Poses and inverse-kinematics results: checking a pose, the error between two poses,
and :class:`IKSolution` (shared by the numerical and the closed-form solvers)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from elbowroom.errors import FieldError, InputError

__all__ = ["IKSolution", "check_pose", "pose_error", "rotation_error"]


@dataclass(frozen=True)
class IKSolution:
    """One inverse-kinematics solution.

    Attributes:
        q: joint values (n,) within the joint limits.
        position_error: |p(q) - p_target| [m].
        orientation_error: rotation angle between achieved and target orientation [rad]
            (0 for a position task).
        arm_angle: psi(q) [rad] for SRS arms, else None.
        iterations: iterations used (0 for the closed form).
        method: ``"closed-form"`` or ``"numerical"``.
        branch: closed form only: signs of joints 2, 4, 6 (shoulder, elbow, wrist).
    """

    q: np.ndarray
    position_error: float
    orientation_error: float
    arm_angle: float | None
    iterations: int
    method: Literal["closed-form", "numerical"]
    branch: tuple[int, ...] | None = None


def check_pose(
    pose: Any,
    name: str = "pose",
    *,
    error: type[FieldError] = InputError,
    expected: str = "a finite (4, 4) homogeneous matrix",
) -> np.ndarray:
    """``pose`` as a (4, 4) float array if it is a finite homogeneous transform (rotation
    orthonormal with det +1 to 1e-8, last row ``[0, 0, 0, 1]``), else ``error`` naming
    ``name`` (an :class:`InputError` for call arguments, a :class:`ModelError` for a
    robot description)."""
    T = np.asarray(pose, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise error(name, pose, f"expected {expected}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-8) or np.linalg.det(R) < 0:
        raise error(name, pose, "rotation part must be orthonormal with det +1")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise error(name, pose, "last row must be [0, 0, 0, 1]")
    return T


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector ``log(R_target R^T)`` (3,) [rad]."""
    return np.asarray(pin.log3(R_target @ R.T))


def pose_error(T: np.ndarray, T_target: np.ndarray) -> tuple[float, float]:
    """(position error [m], orientation angle error [rad]) between two poses."""
    pe = float(np.linalg.norm(T_target[:3, 3] - T[:3, 3]))
    oe = float(np.linalg.norm(rotation_error(T_target[:3, :3], T[:3, :3])))
    return pe, oe
