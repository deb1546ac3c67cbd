"""elbowroom: dynamic obstacle avoidance and trajectory planning for redundant robot arms.

The names below are imported on first use (PEP 562), so ``import elbowroom`` and the
command line start without loading Pinocchio, MuJoCo or numba until they are needed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from elbowroom.lazy import lazy_names
from elbowroom.version import __version__

if TYPE_CHECKING:
    from elbowroom.control import (
        Avoidance,
        ControlOptions,
        Emergency,
        TaskGains,
        make_controller,
        repulsive_force,
    )
    from elbowroom.errors import (
        ElbowroomError,
        InputError,
        MissingExtraError,
        ModelError,
        UnknownNameError,
        UnreachableError,
    )
    from elbowroom.geometry import (
        Box,
        Capsule,
        Cylinder,
        PointCloud,
        Proximity,
        Shape,
        Sphere,
        distance,
    )
    from elbowroom.robot import (
        DHJoint,
        IKSolution,
        LinkCapsule,
        Robot,
        load_robot,
    )
    from elbowroom.scenario import load_scenario, run_scenario
    from elbowroom.scene.camera import Camera
    from elbowroom.scene.obstacles import (
        Circle,
        ConstantVelocity,
        Obstacle,
        ObstacleSet,
        Static,
        Waypoints,
    )
    from elbowroom.scene.proximity import ArmGeometry, ObstacleProximity
    from elbowroom.trajectory import (
        JointLimits,
        OnlineReference,
        SpeedOverride,
        Trajectory,
        check_limits,
        plan_arc,
        plan_joint,
        plan_line,
        plan_path,
        retime,
    )

#: Where each public name lives: ``{name: module}``.
_HOME: dict[str, str] = {
    "ArmGeometry": "elbowroom.scene.proximity",
    "Avoidance": "elbowroom.control",
    "Box": "elbowroom.geometry",
    "Camera": "elbowroom.scene.camera",
    "Capsule": "elbowroom.geometry",
    "Circle": "elbowroom.scene.obstacles",
    "ConstantVelocity": "elbowroom.scene.obstacles",
    "ControlOptions": "elbowroom.control",
    "Cylinder": "elbowroom.geometry",
    "DHJoint": "elbowroom.robot",
    "ElbowroomError": "elbowroom.errors",
    "Emergency": "elbowroom.control",
    "IKSolution": "elbowroom.robot",
    "InputError": "elbowroom.errors",
    "JointLimits": "elbowroom.trajectory",
    "LinkCapsule": "elbowroom.robot",
    "MissingExtraError": "elbowroom.errors",
    "ModelError": "elbowroom.errors",
    "Obstacle": "elbowroom.scene.obstacles",
    "ObstacleProximity": "elbowroom.scene.proximity",
    "ObstacleSet": "elbowroom.scene.obstacles",
    "OnlineReference": "elbowroom.trajectory",
    "PointCloud": "elbowroom.geometry",
    "Proximity": "elbowroom.geometry",
    "Robot": "elbowroom.robot",
    "Shape": "elbowroom.geometry",
    "SpeedOverride": "elbowroom.trajectory",
    "Sphere": "elbowroom.geometry",
    "Static": "elbowroom.scene.obstacles",
    "TaskGains": "elbowroom.control",
    "Trajectory": "elbowroom.trajectory",
    "UnknownNameError": "elbowroom.errors",
    "UnreachableError": "elbowroom.errors",
    "Waypoints": "elbowroom.scene.obstacles",
    "check_limits": "elbowroom.trajectory",
    "distance": "elbowroom.geometry",
    "load_robot": "elbowroom.robot",
    "load_scenario": "elbowroom.scenario",
    "make_controller": "elbowroom.control",
    "plan_arc": "elbowroom.trajectory",
    "plan_joint": "elbowroom.trajectory",
    "plan_line": "elbowroom.trajectory",
    "plan_path": "elbowroom.trajectory",
    "repulsive_force": "elbowroom.control",
    "retime": "elbowroom.trajectory",
    "run_scenario": "elbowroom.scenario",
}

__all__ = [
    "ArmGeometry",
    "Avoidance",
    "Box",
    "Camera",
    "Capsule",
    "Circle",
    "ConstantVelocity",
    "ControlOptions",
    "Cylinder",
    "DHJoint",
    "ElbowroomError",
    "Emergency",
    "IKSolution",
    "InputError",
    "JointLimits",
    "LinkCapsule",
    "MissingExtraError",
    "ModelError",
    "Obstacle",
    "ObstacleProximity",
    "ObstacleSet",
    "OnlineReference",
    "PointCloud",
    "Proximity",
    "Robot",
    "Shape",
    "SpeedOverride",
    "Sphere",
    "Static",
    "TaskGains",
    "Trajectory",
    "UnknownNameError",
    "UnreachableError",
    "Waypoints",
    "__version__",
    "check_limits",
    "distance",
    "load_robot",
    "load_scenario",
    "make_controller",
    "plan_arc",
    "plan_joint",
    "plan_line",
    "plan_path",
    "repulsive_force",
    "retime",
    "run_scenario",
]


__getattr__, __dir__ = lazy_names(__name__, _HOME)
