"""Controllers and their terms: repulsion, null space, self-motion, emergency, baselines.

Import cost stays low: the controllers themselves are imported on first use
through :func:`make_controller` or their modules.
"""

from elbowroom.control.base import Command, Controller, Status, StepInfo
from elbowroom.control.config import (
    Avoidance,
    ControlOptions,
    Emergency,
    JointLimitOptions,
    SensingOptions,
    TaskGains,
)
from elbowroom.control.disturbance import Observer
from elbowroom.control.potential import (
    RelativeVelocity,
    Repulsion,
    RepulsiveLaw,
    relative_velocity,
    repulsion,
    repulsive_force,
    repulsive_potential,
    self_motion_force,
)
from elbowroom.control.registry import CONTROLLERS, make_controller

__all__ = [
    "CONTROLLERS",
    "Avoidance",
    "Command",
    "ControlOptions",
    "Controller",
    "Emergency",
    "JointLimitOptions",
    "Observer",
    "RelativeVelocity",
    "Repulsion",
    "RepulsiveLaw",
    "SensingOptions",
    "Status",
    "StepInfo",
    "TaskGains",
    "make_controller",
    "relative_velocity",
    "repulsion",
    "repulsive_force",
    "repulsive_potential",
    "self_motion_force",
]
