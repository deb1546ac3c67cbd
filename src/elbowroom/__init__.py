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

__version__ = "0.1.0.dev0"

__all__ = [
    "DHJoint",
    "ElbowroomError",
    "IKSolution",
    "InputError",
    "LinkCapsule",
    "MissingExtraError",
    "ModelError",
    "Robot",
    "UnknownNameError",
    "UnreachableError",
    "__version__",
    "load_robot",
]
