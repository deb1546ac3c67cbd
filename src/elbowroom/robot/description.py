"""Validated descriptions of a robot: DH rows, transforms, inertial parameters.

These pydantic models are the single place where a robot description is
checked, whether it comes from Python (``Robot.from_dh([...])``) or from a
TOML ``[robot]`` table. Every error names its field path
(``robot.joints[2].mass``), the value, and what is expected.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from elbowroom.errors import ModelError, key_path
from elbowroom.robot.pose import check_pose

#: Relative tolerance of the inertia checks (positive definite, triangle inequality).
INERTIA_RTOL = 1e-9


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)


class TransformSpec(_Strict):
    """A rigid transform: translation ``xyz`` [m] and fixed-axis roll-pitch-yaw ``rpy`` [rad].

    The rotation is ``Rz(yaw) Ry(pitch) Rx(roll)``, as in URDF.
    """

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @field_validator("xyz", "rpy")
    @classmethod
    def _finite(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(x) for x in v):
            raise ValueError("must be 3 finite numbers")
        return v

    def matrix(self) -> np.ndarray:
        """The (4, 4) homogeneous matrix."""
        r, p, y = self.rpy
        cr, sr, cp, sp, cy, sy = (
            math.cos(r),
            math.sin(r),
            math.cos(p),
            math.sin(p),
            math.cos(y),
            math.sin(y),
        )
        rot = np.array(
            [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ]
        )
        out = np.eye(4)
        out[:3, :3] = rot
        out[:3, 3] = self.xyz
        return out


def as_transform(value: Any, field: str) -> np.ndarray:
    """Read a transform given as a (4, 4) array, ``{xyz, rpy}`` mapping or ``None`` (identity)."""
    if value is None:
        return np.eye(4)
    if isinstance(value, TransformSpec):
        return value.matrix()
    if isinstance(value, Mapping):
        try:
            return TransformSpec(**value).matrix()
        except ValidationError as exc:
            raise _model_error(exc, field) from None
    expected = "a finite (4, 4) homogeneous matrix or {xyz, rpy}"
    return check_pose(value, field, error=ModelError, expected=expected).copy()


def inertia_matrix(value: Any) -> np.ndarray:
    """Inertia as a (3, 3) array from a 3x3 nested list or ``[ixx, iyy, izz, ixy, ixz, iyz]``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape == (6,):
        ixx, iyy, izz, ixy, ixz, iyz = arr
        arr = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    elif arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3):
        raise ValueError(
            "inertia must be [ixx, iyy, izz, ixy, ixz, iyz], principal [ixx, iyy, izz] or a 3x3 matrix"
        )
    return arr


def check_inertial(mass: float, inertia: np.ndarray) -> None:
    """Raise ValueError unless (mass, inertia about the COM) is physically consistent.

    mass >= 0; inertia symmetric; for mass > 0 positive definite and the principal
    moments satisfy the triangle inequality ``I1 + I2 >= I3``; a massless link has zero inertia.
    """
    if not math.isfinite(mass) or mass < 0:
        raise ValueError(f"mass must be >= 0 [kg], got {mass}")
    if not np.all(np.isfinite(inertia)):
        raise ValueError("inertia must be finite")
    scale = max(float(np.max(np.abs(inertia))), 1e-300)
    if not np.allclose(inertia, inertia.T, atol=INERTIA_RTOL * scale):
        raise ValueError("inertia must be symmetric")
    if mass == 0:
        if np.any(inertia != 0):
            raise ValueError("a massless link (mass = 0) must have zero inertia")
        return
    eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if eig[0] <= INERTIA_RTOL * scale:
        raise ValueError(
            f"inertia must be positive definite [kg m^2], principal moments {eig.tolist()}"
        )
    if eig[0] + eig[1] < eig[2] * (1 - 1e-9):
        raise ValueError(
            "inertia breaks the triangle inequality I1 + I2 >= I3 "
            f"(principal moments {eig.tolist()})"
        )


class DHJoint(_Strict):
    """One row of a Denavit–Hartenberg table with the joint's and link's parameters.

    Geometry (standard: ``Rz(theta_i) Tz(d_i) Tx(a) Rx(alpha)``; modified/Craig:
    ``Rx(alpha) Tx(a) Rz(theta_i) Tz(d_i)``): ``theta_i = theta + q + offset`` for
    a revolute joint, ``d_i = d + q + offset`` for a prismatic one. ``d``, ``a``
    and ``alpha`` are required; lengths in [m], angles in [rad] (or [deg] when the
    robot says ``angles = "deg"``).

    The inertial parameters of the link this joint moves are expressed in the
    link's DH frame ``i``: ``mass`` [kg], ``com`` [m], ``inertia`` about the COM
    [kg m^2] as ``[ixx, iyy, izz, ixy, ixz, iyz]`` or a 3x3 matrix.
    """

    d: float
    a: float
    alpha: float
    type: Literal["revolute", "prismatic"] = "revolute"
    theta: float = 0.0
    offset: float = 0.0
    name: str | None = None
    q_min: float = -math.inf
    q_max: float = math.inf
    dq_max: float = Field(default=math.inf, gt=0)
    tau_max: float = Field(default=math.inf, gt=0)
    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: Any = Field(default=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), validate_default=True)
    viscous: float = Field(default=0.0, ge=0)
    coulomb: float = Field(default=0.0, ge=0)
    armature: float = Field(default=0.0, ge=0)
    radius: float | None = Field(default=None, gt=0)

    @field_validator("d", "a", "alpha", "theta", "offset")
    @classmethod
    def _finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("must be finite")
        return v

    @field_validator("mass")
    @classmethod
    def _mass(cls, v: float) -> float:
        if not math.isfinite(v) or v < 0:
            raise ValueError("must be >= 0 [kg]")
        return v

    @field_validator("inertia", mode="after")
    @classmethod
    def _inertia(cls, v: Any, info: ValidationInfo) -> np.ndarray:
        try:
            inertia = inertia_matrix(v)
        except (TypeError, ValueError) as exc:
            raise ValueError(str(exc)) from None
        if "mass" in info.data:  # absent when the mass itself was rejected
            check_inertial(info.data["mass"], inertia)
        return inertia

    @model_validator(mode="after")
    def _consistent(self) -> DHJoint:
        if not self.q_min < self.q_max:
            raise ValueError(f"q_min ({self.q_min}) must be < q_max ({self.q_max})")
        return self


class DHRobotSpec(_Strict):
    """A robot given by a DH table (the TOML ``[robot]`` table has these keys)."""

    name: str = "custom"
    convention: Literal["standard", "modified"]
    joints: list[DHJoint] = Field(min_length=1)
    angles: Literal["rad", "deg"] = "rad"
    base: TransformSpec | None = None
    tool: TransformSpec | None = None
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    task: Literal["pose", "position"] = "pose"
    radius: float = Field(default=0.05, gt=0)
    coulomb_eps: float = Field(default=0.01, gt=0)
    source: str = ""


def _model_error(exc: ValidationError, prefix: str) -> ModelError:
    """The first pydantic error as a ModelError naming its field path."""
    err = exc.errors()[0]
    loc = [p for p in err["loc"] if p not in ("function-after",)]
    msg = err["msg"]
    msg = msg.removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        msg = "unknown key; check its spelling"
    elif err["type"] == "missing":
        msg = "required field is missing"
    return ModelError(key_path(loc, prefix), err.get("input", None), msg)


def parse_dh_spec(data: Mapping[str, Any] | DHRobotSpec, prefix: str = "robot") -> DHRobotSpec:
    """Validate a mapping (a TOML ``[robot]`` table or keyword arguments) into a DHRobotSpec."""
    if isinstance(data, DHRobotSpec):
        return data
    try:
        return DHRobotSpec.model_validate(dict(data))
    except ValidationError as exc:
        raise _model_error(exc, prefix) from None
