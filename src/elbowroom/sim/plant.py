"""The plant interface: what a controller drives in simulation.

A plant holds the true state of the arm and advances it under a held command::

    plant.reset(q0, dq0)            # (n,) [rad], (n,) [rad/s]
    plant.move_obstacles(t)         # obstacles where they are at time t [s]
    tau = plant.step(u, dt)         # hold u for dt [s] (zero-order hold), substeps inside
    q, dq = plant.state()           # true state (copies)
    plant.contacts()                # arm-obstacle contacts seen during the last step

``u`` is a joint torque (n,) [N m] for torque-controlled arms, or a
:class:`VelocityCommand` for velocity/position-controlled ones. Torques are
clipped to the robot's ``tau_max`` in every plant.

Velocity commands go through the drive's own joint servo, a stiff PD run at
the plant rate (every substep)::

    q_ref(s) = q_cmd - dq_cmd (dt - s)                (s: time since the period began)
    tau      = G_nom(q) + M_nom(q_k) (w^2 (q_ref - q) + 2 zeta w (dq_cmd - dq)),
               clipped to tau_max,   w = 2 pi servo_hz

``q_cmd`` is the position commanded for the end of the period, ``G_nom`` and
``M_nom`` the gravity torque and inertia matrix of the nominal model (the drive
compensates gravity with the robot's own model: a payload the model does not
know is not compensated), ``M_nom`` evaluated once per period at its start
``q_k``. The gains are matrices, not independent per-joint gains, because
the arm's inertia is strongly coupled: diagonal gains ``w^2 M_ii`` give
closed-loop modes up to ~3 w and damping that an explicit 1 ms integrator
cannot follow. With the default ``servo_hz = 20`` and ``zeta = 1`` every joint
error decays as a critically damped second-order system of 20 Hz.

Realism options, known to the plant only (the controller keeps its own model):
:class:`Friction` (extra viscous and Coulomb friction) and :class:`Payload`
(an extra mass at the end effector). Measurement noise and actuation delay
belong to the loop (:mod:`elbowroom.sim.loop`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin

from elbowroom.errors import ElbowroomError, InputError

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scene.obstacles import Obstacle

__all__ = [
    "Contact",
    "Friction",
    "Payload",
    "Plant",
    "SimulationError",
    "VelocityCommand",
    "per_joint",
]


class SimulationError(ElbowroomError):
    """The simulation cannot go on (state diverged, the physics engine gave up)."""


class VelocityCommand(NamedTuple):
    """A velocity/position command: ``q`` (n,) [rad] for the end of the period, ``dq`` (n,) [rad/s]."""

    q: np.ndarray
    dq: np.ndarray


class Contact(NamedTuple):
    """One arm-obstacle contact.

    Attributes:
        obstacle: index of the obstacle in the plant's obstacle list.
        capsule: index of the arm capsule (``robot.capsules``) in contact.
        depth: penetration depth [m] (>= 0).
        position: contact point (3,) [m], world.
    """

    obstacle: int
    capsule: int
    depth: float
    position: np.ndarray


def per_joint(value: Any, n: int, name: str, unit: str) -> np.ndarray:
    """A scalar or ``n`` values as a finite, non-negative (n,) array; InputError otherwise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, value, f"expected a number or {n} numbers [{unit}]") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(name, value, f"expected a number or {n} numbers [{unit}]")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InputError(name, value, f"must be finite and >= 0 [{unit}]")
    return arr


@dataclass(frozen=True)
class Friction:
    """Joint friction added in the plant only: ``F_v dq + F_c sgn(dq)`` on top of the robot's own.

    ``viscous`` [N m s/rad] and ``coulomb`` [N m]: a number for every joint or
    one per joint. The ideal plant smooths the Coulomb term as
    ``F_c tanh(dq / eps)`` (``eps`` = the robot's ``coulomb_eps``); MuJoCo
    models it as dry friction (``frictionloss``).
    """

    viscous: Any = 0.0
    coulomb: Any = 0.0

    def arrays(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(F_v, F_c)`` as (n,) arrays, checked finite and >= 0."""
        return (
            per_joint(self.viscous, n, "sim.friction.viscous", "N m s/rad"),
            per_joint(self.coulomb, n, "sim.friction.coulomb", "N m"),
        )


@dataclass(frozen=True)
class Payload:
    """An extra rigid mass carried at the end effector, known to the plant only.

    Attributes:
        mass: [kg], > 0.
        com: centre of mass (3,) [m] in the end-effector frame.
        inertia: principal moments (3,) [kg m^2] about the COM along the end-effector
            axes; ``None``: a solid sphere of radius 3 cm (``2/5 m r^2``).
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise InputError("sim.payload.mass", self.mass, "must be > 0 [kg]")
        com = np.asarray(self.com, dtype=float)
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise InputError("sim.payload.com", self.com, "expected 3 finite numbers [m]")
        if self.inertia is not None:
            inertia = np.asarray(self.inertia, dtype=float)
            if inertia.shape != (3,) or not np.all(np.isfinite(inertia)) or np.any(inertia <= 0):
                raise InputError(
                    "sim.payload.inertia", self.inertia, "expected 3 numbers > 0 [kg m^2]"
                )

    @property
    def principal(self) -> np.ndarray:
        """Principal moments (3,) [kg m^2] about the COM."""
        if self.inertia is None:
            return np.full(3, 0.4 * self.mass * 0.03**2)
        return np.asarray(self.inertia, dtype=float)

    def inertia_in_joint(self, robot: Robot) -> tuple[int, pin.Inertia]:
        """The Pinocchio joint carrying the end effector and the payload's inertia in that joint's frame."""
        frame = robot.model.frames[robot.ee_frame_id]
        placement = frame.placement
        lever = placement.act(np.asarray(self.com, dtype=float))
        R = placement.rotation
        return int(frame.parentJoint), pin.Inertia(
            float(self.mass), lever, R @ np.diag(self.principal) @ R.T
        )


class Plant(ABC):
    """A simulated arm: true state, held commands, substeps, obstacles and contacts.

    Args:
        robot: the nominal robot (the plant may add friction and a payload to it).
        obstacles: the true obstacles (used for contacts; the controller gets its own view).
        substeps: plant steps per :meth:`step` call (plant rate = ``substeps / dt``).
        servo_hz: bandwidth [Hz] of the joint servo used for :class:`VelocityCommand`.
        servo_damping: damping ratio ``zeta`` of that servo.
    """

    #: Name used in logs and scenario files.
    name: str = "plant"

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle] = (),
        *,
        substeps: int = 1,
        servo_hz: float = 20.0,
        servo_damping: float = 1.0,
    ) -> None:
        if (
            isinstance(substeps, bool)
            or not isinstance(substeps, (int, np.integer))
            or substeps < 1
        ):
            raise InputError("sim.substeps", substeps, "expected an integer >= 1")
        if not (math.isfinite(servo_hz) and servo_hz > 0):
            raise InputError("sim.servo_hz", servo_hz, "must be > 0 [Hz]")
        if not (math.isfinite(servo_damping) and servo_damping > 0):
            raise InputError("sim.servo_damping", servo_damping, "must be > 0")
        from elbowroom.scene.obstacles import as_obstacles

        self.robot = robot
        self.n = robot.n
        self.obstacles: tuple[Obstacle, ...] = as_obstacles(obstacles)
        self.substeps = int(substeps)
        self.servo_hz = float(servo_hz)
        self.servo_damping = float(servo_damping)
        self.time = 0.0
        self._tau_max = np.where(np.isfinite(robot.tau_max), robot.tau_max, np.inf)
        self._tau_max_list: list[float] = self._tau_max.tolist()
        self._nominal = robot.model
        self._nominal_data = robot.model.createData()
        w = 2.0 * math.pi * self.servo_hz
        self._w2 = w * w
        self._2zw = 2.0 * self.servo_damping * w
        self._M = np.eye(self.n)

    # ----------------------------------------------------------------- state
    def reset(self, q0: Any, dq0: Any = None) -> None:
        """Start from ``q0`` (n,) [rad] and ``dq0`` (n,) [rad/s] (default rest) at time 0."""
        q = self.robot.check_q(q0, "q0")
        dq = np.zeros(self.n) if dq0 is None else self.robot.check_q(dq0, "dq0")
        self.time = 0.0
        self._reset(q, dq)
        self.move_obstacles(0.0)

    @abstractmethod
    def _reset(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Set the engine's state."""

    @abstractmethod
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """True ``(q, dq)``, each (n,) (copies)."""

    @abstractmethod
    def move_obstacles(self, t: float) -> None:
        """Place every obstacle where its motion has it at time ``t`` [s]."""

    @abstractmethod
    def contacts(self) -> tuple[Contact, ...]:
        """Arm-obstacle contacts (penetration) seen during the last :meth:`step`."""

    # ------------------------------------------------------------------ step
    def step(self, u: np.ndarray | VelocityCommand, dt: float) -> np.ndarray:
        """Hold ``u`` for ``dt`` [s] in ``substeps`` plant steps; return the mean applied torque (n,) [N m]."""
        if not (math.isfinite(dt) and dt > 0):
            raise InputError("dt", dt, "must be > 0 [s]")
        h = dt / self.substeps
        if isinstance(u, VelocityCommand):
            q_cmd = np.asarray(u.q, dtype=float)
            dq_cmd = np.asarray(u.dq, dtype=float)
            if q_cmd.shape != (self.n,) or dq_cmd.shape != (self.n,):
                raise InputError("command", u, f"expected q and dq of shape ({self.n},)")
            total = np.zeros(self.n)
            q0, _ = self._peek()
            M = pin.crba(self._nominal, self._nominal_data, q0)
            self._M = np.triu(M) + np.triu(M, 1).T
            for i in range(self.substeps):
                q, dq = self._peek()
                q_ref = q_cmd - dq_cmd * (dt - i * h)
                tau = self._servo(q, dq, q_ref, dq_cmd)
                self._advance(tau, h, i)
                total += tau
            self.time += dt
            out: np.ndarray = total / self.substeps
            return out
        tau = np.asarray(u, dtype=float)
        if tau.shape != (self.n,):
            raise InputError("tau", u, f"expected a torque of shape ({self.n},) [N m]")
        # Checked and clipped as floats (7 numbers: cheaper than numpy's reductions); the
        # clip copies, so the caller's array is never changed.
        values = tau.tolist()
        if not math.isfinite(sum(values)):
            raise SimulationError(f"torque command is not finite at t = {self.time:.4f} s: {tau}")
        for v, lim in zip(values, self._tau_max_list, strict=True):
            if v > lim or -v > lim:
                tau = np.clip(tau, -self._tau_max, self._tau_max)
                break
        for i in range(self.substeps):
            self._advance(tau, h, i)
        self.time += dt
        return tau

    def _servo(
        self, q: np.ndarray, dq: np.ndarray, q_ref: np.ndarray, dq_ref: np.ndarray
    ) -> np.ndarray:
        """The drive's joint servo torque (see the module docstring), clipped to tau_max."""
        g = pin.computeGeneralizedGravity(self._nominal, self._nominal_data, q)
        tau = g + self._M @ (self._w2 * (q_ref - q) + self._2zw * (dq_ref - dq))
        out: np.ndarray = np.clip(tau, -self._tau_max, self._tau_max)
        return out

    @abstractmethod
    def _peek(self) -> tuple[np.ndarray, np.ndarray]:
        """The current ``(q, dq)`` without copying (read only)."""

    @abstractmethod
    def _advance(self, tau: np.ndarray, h: float, substep: int) -> None:
        """One plant step of ``h`` [s] under torque ``tau`` (n,) [N m]."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.robot.name!r}, substeps={self.substeps})"
