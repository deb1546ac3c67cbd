"""Controllers by name: one table of what each is, which mode it commands and its own options.

:data:`CONTROLLER_KINDS` is read by :func:`make_controller`, the scenario schema
(``[control] controller`` and ``[control.options]``) and the command line. A
controller's own options are the keyword arguments its constructor takes after
``(robot, reference, options)`` (``v_escape``, ``xi``, ...), with their defaults;
adding a controller is one row here and its class.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from elbowroom.control.base import Controller
from elbowroom.control.baselines import GradientProjection, NoAvoidance, VelocityDamperQP
from elbowroom.control.config import ControlOptions
from elbowroom.control.kinematic import VelocityController
from elbowroom.control.neo import NeoController
from elbowroom.control.osc import InverseDynamicsController
from elbowroom.errors import InputError, UnknownNameError, relabel
from elbowroom.robot.model import Robot
from elbowroom.trajectory.base import Trajectory

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_KINDS",
    "ControllerKind",
    "controller_kind",
    "make_controller",
]


@dataclass(frozen=True)
class ControllerKind:
    """One controller: its class and what it is, in one line."""

    cls: type[Controller]
    summary: str

    @property
    def mode(self) -> str:
        """``"torque"`` or ``"velocity"``: what the controller commands."""
        return self.cls.mode

    def own_options(self) -> dict[str, Any]:
        """The controller's own options and their defaults (its constructor's keywords)."""
        params = list(inspect.signature(self.cls.__init__).parameters.values())[4:]
        return {
            p.name: p.default
            for p in params
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.default is not p.empty
        }

    def check_options(self, own: Mapping[str, Any], field: str = "control.options") -> None:
        """Refuse keys the controller does not take and values of the wrong kind."""
        known = self.own_options()
        for key, value in own.items():
            if key not in known:
                shown = ", ".join(known) if known else "none"
                raise InputError(
                    f"{field}.{key}", value, f"unknown option of this controller; known: {shown}"
                )
            default = known[key]
            if isinstance(default, bool) != isinstance(value, bool) or (
                isinstance(default, (int, float)) and not isinstance(value, (int, float))
            ):
                raise InputError(
                    f"{field}.{key}", value, f"expected a value like the default {default!r}"
                )


#: Every controller by name.
CONTROLLER_KINDS: dict[str, ControllerKind] = {
    "inverse_dynamics": ControllerKind(
        InverseDynamicsController,
        "the seed's method: inverse dynamics + mass-damping self-motion (torque)",
    ),
    "velocity": ControllerKind(
        VelocityController,
        "the same at velocity level, for position/velocity-controlled arms",
    ),
    "none": ControllerKind(
        NoAvoidance,
        "baseline: task tracking only, no avoidance (torque)",
    ),
    "gradient_projection": ControllerKind(
        GradientProjection,
        "baseline: Maciejewski-Klein escape velocity in the null space (torque)",
    ),
    "qp_dampers": ControllerKind(
        VelocityDamperQP,
        "baseline: NEO-style QP with velocity dampers (velocity)",
    ),
    "neo": ControllerKind(
        NeoController,
        "peer: NEO (Haviland & Corke 2021) on Robotics Toolbox for Python "
        "(velocity; the peers extra)",
    ),
}

#: Names accepted by :func:`make_controller`, with one line each.
CONTROLLERS = {name: kind.summary for name, kind in CONTROLLER_KINDS.items()}


def controller_kind(name: str) -> ControllerKind:
    """The table's row for ``name``."""
    if name not in CONTROLLER_KINDS:
        raise UnknownNameError("controller", name, CONTROLLERS)
    return CONTROLLER_KINDS[name]


def make_controller(
    name: str,
    robot: Robot,
    reference: Trajectory,
    options: ControlOptions | None = None,
    **own: Any,
) -> Controller:
    """Build the controller ``name`` (see :data:`CONTROLLERS`) with its own options ``own``.

    Raises:
        UnknownNameError: ``name`` is not in the table.
        InputError: an option the controller does not take, or a bad value; the field
            is ``control.options.<key>``, as in a scenario file.
    """
    kind = controller_kind(name)
    kind.check_options(own)
    try:
        build: Any = kind.cls  # every controller takes (robot, reference, options, **own)
        controller: Controller = build(robot, reference, options, **own)
        return controller
    except InputError as exc:
        if exc.field in own:
            raise relabel(exc, "control.options") from None
        raise
