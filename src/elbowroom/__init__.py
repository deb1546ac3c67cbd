"""elbowroom: dynamic obstacle avoidance and trajectory planning for redundant robot arms."""

from elbowroom.errors import (
    ElbowroomError,
    InputError,
    MissingExtraError,
    ModelError,
    UnknownNameError,
    UnreachableError,
)
from elbowroom.robot import (
    DHJoint,
    IKSolution,
    LinkCapsule,
    Robot,
    load_robot,
)
from elbowroom.trajectory import (
    JointLimits,
    SpeedOverride,
    Trajectory,
    check_limits,
    plan_arc,
    plan_joint,
    plan_line,
    plan_path,
    retime,
)

__version__ = "0.1.0.dev0"

__all__ = [
    "DHJoint",
    "ElbowroomError",
    "IKSolution",
    "InputError",
    "JointLimits",
    "LinkCapsule",
    "MissingExtraError",
    "ModelError",
    "Robot",
    "SpeedOverride",
    "Trajectory",
    "UnknownNameError",
    "UnreachableError",
    "__version__",
    "check_limits",
    "load_robot",
    "plan_arc",
    "plan_joint",
    "plan_line",
    "plan_path",
    "retime",
]
