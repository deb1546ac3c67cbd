"""Controllers by name, for scenario files and the command line."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from elbowroom.control.base import Controller
from elbowroom.control.config import ControlOptions
from elbowroom.errors import UnknownNameError
from elbowroom.robot.model import Robot
from elbowroom.trajectory.base import Trajectory


def _factories() -> dict[str, Callable[..., Controller]]:
    from elbowroom.control.baselines import GradientProjection, NoAvoidance, VelocityDamperQP
    from elbowroom.control.kinematic import VelocityController
    from elbowroom.control.osc import InverseDynamicsController

    return {
        "inverse_dynamics": InverseDynamicsController,
        "velocity": VelocityController,
        "none": NoAvoidance,
        "gradient_projection": GradientProjection,
        "qp_dampers": VelocityDamperQP,
    }


#: Names accepted by :func:`make_controller`, with one line each.
CONTROLLERS = {
    "inverse_dynamics": "the seed's method: inverse dynamics + mass-damping self-motion (torque)",
    "velocity": "the same at velocity level, for position/velocity-controlled arms",
    "none": "baseline: task tracking only, no avoidance (torque)",
    "gradient_projection": "baseline: Maciejewski-Klein escape velocity in the null space (torque)",
    "qp_dampers": "baseline: NEO-style QP with velocity dampers (velocity)",
}


def make_controller(
    name: str,
    robot: Robot,
    reference: Trajectory,
    options: ControlOptions | None = None,
    **extra: Any,
) -> Controller:
    """Build the controller ``name`` (see :data:`CONTROLLERS`)."""
    factories = _factories()
    if name not in factories:
        raise UnknownNameError("controller", name, CONTROLLERS)
    return factories[name](robot, reference, options, **extra)
