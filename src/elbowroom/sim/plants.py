"""The plants by name: one table that the factory, the scenario schema and the CLI read.

Each entry names the plant's module and class (imported only when the plant is built,
so a scenario validates without loading MuJoCo) and its integrators, the first the
default. A new plant is a class deriving :class:`~elbowroom.sim.plant.Plant` and one
entry here.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scene.obstacles import Obstacle
    from elbowroom.sim.plant import Plant

__all__ = ["PLANTS", "PlantKind", "check_integrator", "make_plant"]


@dataclass(frozen=True)
class PlantKind:
    """One plant: ``module.cls`` built as ``cls(robot, obstacles, **options)``.

    Attributes:
        module, cls: where the class lives.
        integrators: the integrators it accepts, the default first.
        summary: one line for help texts.
        modes: the commands it takes: ``"torque"`` and/or ``"velocity"``.
    """

    module: str
    cls: str
    integrators: tuple[str, ...]
    summary: str
    modes: tuple[str, ...] = ("torque", "velocity")


#: Plant names accepted by :func:`make_plant`, scenario files and ``--plant``.
PLANTS: dict[str, PlantKind] = {
    "mujoco": PlantKind(
        "elbowroom.sim.mjplant",
        "MujocoPlant",
        ("implicitfast", "RK4", "Euler", "implicit"),
        "MuJoCo: an independent physics engine, reports real contacts",
    ),
    "ideal": PlantKind(
        "elbowroom.sim.ideal",
        "IdealPlant",
        ("RK4", "Euler"),
        "Pinocchio's forward dynamics of the controller's own model",
    ),
    "kinematic": PlantKind(
        "elbowroom.sim.kinematic",
        "KinematicPlant",
        ("exact",),
        "joints that follow a velocity command exactly (velocity-level controllers)",
        modes=("velocity",),
    ),
}


def check_integrator(plant: str, integrator: str) -> str:
    """``integrator`` if the plant ``plant`` integrates with it, else the error naming its
    integrators (``sim.integrator``)."""
    known = PLANTS[plant].integrators
    if integrator not in known:
        from elbowroom.errors import InputError

        raise InputError(
            "sim.integrator",
            integrator,
            f"the {plant} plant integrates with one of {', '.join(known)}",
        )
    return integrator


def make_plant(
    name: str, robot: Robot, obstacles: Sequence[Obstacle] = (), **options: Any
) -> Plant:
    """A plant by name (:data:`PLANTS`): ``"mujoco"``
    (:class:`~elbowroom.sim.mjplant.MujocoPlant`), ``"ideal"``
    (:class:`~elbowroom.sim.ideal.IdealPlant`) or ``"kinematic"``
    (:class:`~elbowroom.sim.kinematic.KinematicPlant`); ``options`` go to its constructor
    (``integrator``, ``substeps``, ``friction``, ``payload``, ``servo_hz``, ``servo_damping``)."""
    kind = PLANTS.get(name)
    if kind is None:
        from elbowroom.errors import UnknownNameError

        raise UnknownNameError("plant", name, tuple(PLANTS))
    cls = getattr(importlib.import_module(kind.module), kind.cls)
    plant: Plant = cls(robot, obstacles, **options)
    return plant
