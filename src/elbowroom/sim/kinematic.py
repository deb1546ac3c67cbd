"""The kinematic plant: joints that follow a velocity command exactly (no dynamics).

What a velocity-level controller (``velocity``, ``qp_dampers``, NEO) assumes of the
arm: over a control period the joints move at the commanded velocity, the position
advancing by ``dq_cmd * dt`` (held, zero-order) and the velocity being ``dq_cmd``.
Contacts are the ideal plant's (the arm's capsules against the true obstacles).
Torque commands have no meaning here and are refused; friction, payload and the
servo options are accepted and have no effect. The torque it reports is zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from elbowroom.errors import InputError
from elbowroom.sim.ideal import IdealPlant
from elbowroom.sim.plant import SimulationError, VelocityCommand
from elbowroom.sim.plants import check_integrator

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scene.obstacles import Obstacle

__all__ = ["KinematicPlant"]


class KinematicPlant(IdealPlant):
    """Joints that move at the commanded velocity (see the module docstring).

    Args:
        robot: the robot (its joint count and capsules).
        obstacles: true obstacles, for contact reporting.
        integrator: ``"exact"`` (the only one: the held velocity integrated exactly).
        **options: the other plants' options (``substeps``, ``friction``, ``payload``,
            ``servo_hz``, ``servo_damping``), accepted and without effect.
    """

    name = "kinematic"

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle] = (),
        *,
        integrator: str = "exact",
        **options: Any,
    ) -> None:
        check_integrator("kinematic", integrator)
        options.pop("friction", None)
        options.pop("payload", None)
        super().__init__(robot, obstacles, **options)
        self.integrator = "exact"

    def step(self, u: np.ndarray | VelocityCommand, dt: float) -> np.ndarray:
        """Move at ``u.dq`` for ``dt`` [s]; return zero torque (n,)."""
        if not isinstance(u, VelocityCommand):
            raise SimulationError(
                "the kinematic plant takes joint velocity commands; use a velocity-level "
                "controller (control.controller = 'velocity' or 'qp_dampers') or another plant"
            )
        if not (np.isfinite(dt) and dt > 0):
            raise InputError("dt", dt, "must be > 0 [s]")
        dq = np.asarray(u.dq, dtype=float)
        if dq.shape != (self.n,) or not np.all(np.isfinite(dq)):
            raise SimulationError(f"velocity command is not finite at t = {self.time:.4f} s: {dq}")
        self._q = self._q + dq * dt
        self._dq = dq.copy()
        self._contacts = self._penetrations()
        self.time += dt
        return np.zeros(self.n)
