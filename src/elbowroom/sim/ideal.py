"""The ideal plant: the robot's own rigid-body model, integrated with RK4 or semi-implicit Euler.

``q'' = FD(q, q', tau - d(q'))`` by Pinocchio's articulated-body algorithm on a
copy of the robot's model (plus the payload, if any), with the friction

    d(q') = (F_v + F_v,extra) q' + (F_c + F_c,extra) tanh(q' / eps)

Integrators over a plant step ``h`` with the torque held:

- ``"RK4"``: classical fourth-order Runge-Kutta on ``(q, q')``;
- ``"Euler"``: semi-implicit (symplectic) Euler, ``q'+ = q' + h q''``, ``q+ = q + h q'+``.

There are no joint limits and no contact forces: the arm passes through
obstacles. :meth:`IdealPlant.contacts` reports penetrations geometrically
(signed capsule-obstacle distance < 0), so collisions are still counted.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from elbowroom.sim.plant import Contact, Friction, Payload, Plant, SimulationError
from elbowroom.sim.plants import PLANTS, check_integrator

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scene.obstacles import Obstacle

__all__ = ["INTEGRATORS", "IdealPlant"]

#: Integrators of the ideal plant (its entry in :data:`~elbowroom.sim.plants.PLANTS`).
INTEGRATORS = PLANTS["ideal"].integrators


class IdealPlant(Plant):
    """Pinocchio forward dynamics of ``robot`` (+ ``payload``, + ``friction``), see the module docstring.

    Args:
        robot: the robot; its model is copied, never changed.
        obstacles: true obstacles, for contact reporting.
        integrator: ``"RK4"`` (default) or ``"Euler"`` (semi-implicit).
        substeps: plant steps per :meth:`step` call.
        friction: extra friction in the plant only.
        payload: extra end-effector mass in the plant only.
        **servo: ``servo_hz``, ``servo_damping`` (velocity commands).
    """

    name = "ideal"

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle] = (),
        *,
        integrator: str = "RK4",
        substeps: int = 1,
        friction: Friction | None = None,
        payload: Payload | None = None,
        **servo: Any,
    ) -> None:
        super().__init__(robot, obstacles, substeps=substeps, **servo)
        check_integrator("ideal", integrator)
        self.integrator = integrator
        self.model: pin.Model = pin.Model(robot.model)
        if payload is not None:
            joint, inertia = payload.inertia_in_joint(robot)
            self.model.inertias[joint] = self.model.inertias[joint] + inertia
        self.data = self.model.createData()
        extra_v, extra_c = (np.zeros(self.n), np.zeros(self.n))
        if friction is not None:
            extra_v, extra_c = friction.arrays(self.n)
        self.viscous = np.asarray(robot.viscous) + extra_v
        self.coulomb = np.asarray(robot.coulomb) + extra_c
        self._eps = float(robot.coulomb_eps)
        self._has_friction = bool(np.any(self.viscous) or np.any(self.coulomb))
        self._q = np.zeros(self.n)
        self._dq = np.zeros(self.n)
        self._t_obstacles = 0.0
        self._contacts: tuple[Contact, ...] = ()
        self._obstacle_set: Any = None
        self._geometry: Any = None

    def _reset(self, q: np.ndarray, dq: np.ndarray) -> None:
        self._q = q.copy()
        self._dq = dq.copy()
        self._contacts = ()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._q.copy(), self._dq.copy()

    def _peek(self) -> tuple[np.ndarray, np.ndarray]:
        return self._q, self._dq

    def acceleration(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``q''`` (n,) [rad/s^2] of the plant at ``(q, dq)`` under torque ``tau`` (n,) [N m]."""
        total = tau
        if self._has_friction:
            total = tau - self.viscous * dq - self.coulomb * np.tanh(dq / self._eps)
        out: np.ndarray = pin.aba(self.model, self.data, q, dq, total)
        return out.copy()

    def _advance(self, tau: np.ndarray, h: float, substep: int) -> None:
        q, dq = self._q, self._dq
        f = self.acceleration
        if self.integrator == "RK4":
            a1 = f(q, dq, tau)
            v2 = dq + 0.5 * h * a1
            a2 = f(q + 0.5 * h * dq, v2, tau)
            v3 = dq + 0.5 * h * a2
            a3 = f(q + 0.5 * h * v2, v3, tau)
            v4 = dq + h * a3
            a4 = f(q + h * v3, v4, tau)
            q_new = q + (h / 6.0) * (dq + 2.0 * v2 + 2.0 * v3 + v4)
            dq_new = dq + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        else:
            dq_new = dq + h * f(q, dq, tau)
            q_new = q + h * dq_new
        if not (np.all(np.isfinite(q_new)) and np.all(np.isfinite(dq_new))):
            raise SimulationError(
                f"the ideal plant's state diverged at t = {self.time:.4f} s (torque {tau})"
            )
        self._q, self._dq = q_new, dq_new
        if substep == self.substeps - 1:
            self._contacts = self._penetrations()

    # ------------------------------------------------------------- obstacles
    def move_obstacles(self, t: float) -> None:
        self._t_obstacles = float(t)

    def contacts(self) -> tuple[Contact, ...]:
        return self._contacts

    def _penetrations(self) -> tuple[Contact, ...]:
        """Obstacles whose signed distance to the arm is < 0 at the current state (geometric)."""
        if not self.obstacles:
            return ()
        if self._obstacle_set is None:
            from elbowroom.scene.obstacles import ObstacleSet
            from elbowroom.scene.proximity import ArmGeometry

            # its own geometry (Pinocchio data): never the controller's cached one
            self._geometry = ArmGeometry(self.robot)
            self._obstacle_set = ObstacleSet(self.obstacles)
        res = self._geometry.query(self._q, self._obstacle_set, self._t_obstacles)
        hit = np.flatnonzero(res.distance < 0.0)
        return tuple(
            Contact(
                int(j),
                int(res.capsule[j]),
                float(-res.distance[j]),
                0.5 * (res.point_arm[j] + res.point_obstacle[j]),
            )
            for j in hit
        )
