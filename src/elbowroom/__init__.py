"""elbowroom: dynamic obstacle avoidance and trajectory planning for redundant robot arms."""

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
    SpeedOverride,
    Trajectory,
    check_limits,
    plan_arc,
    plan_joint,
    plan_line,
    plan_path,
    retime,
)
from elbowroom.version import __version__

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
