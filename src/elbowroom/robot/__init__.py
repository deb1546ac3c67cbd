"""Robot models: DH tables and URDF into one Pinocchio model."""

from elbowroom.robot.description import DHJoint, DHRobotSpec
from elbowroom.robot.ik import IKSolution
from elbowroom.robot.library import BUILTINS
from elbowroom.robot.loader import load_robot, robot_from_table
from elbowroom.robot.model import Robot
from elbowroom.robot.parts import LinkCapsule

__all__ = [
    "BUILTINS",
    "DHJoint",
    "DHRobotSpec",
    "IKSolution",
    "LinkCapsule",
    "Robot",
    "load_robot",
    "robot_from_table",
]
