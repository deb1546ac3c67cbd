"""Joint limits of a trajectory: check where and by how much they break, and retime to fit.

Retiming stretches time uniformly, ``q_k(t) = q(t / k)``: the path is unchanged,
velocity scales by ``1/k``, acceleration by ``1/k^2``, jerk by ``1/k^3``. With a
robot, the torque along the path is ``tau_k = G + (M q'' + C q')/k^2 + F_v q'/k
+ F_c tanh(q'/(k eps))``, and the smallest ``k`` that keeps ``|tau_k| <= tau_max``
is searched (it need not be monotone in ``k``: gravity does not scale).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from elbowroom.errors import ElbowroomError, InputError

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.trajectory.base import Trajectory

#: Stretch added on top of the sampled ratio, for peaks between samples.
RETIME_MARGIN = 1e-6
QUANTITIES = ("velocity", "acceleration", "jerk", "torque")


def _positive(value: Any, n: int, field: str) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise InputError(field, value, f"expected a number or {n} numbers") from None
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise InputError(field, value, "limits must be > 0 (inf for none)")
    return arr


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits: ``velocity`` [rad/s], ``acceleration`` [rad/s^2], optional ``jerk``
    [rad/s^3] and ``torque`` [N m] (the last needs a robot to check). Shapes ``(n,)``."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None = None
    torque: np.ndarray | None = None

    @classmethod
    def from_robot(
        cls, robot: Robot, acceleration: Any, jerk: Any = None, torque: bool = True
    ) -> JointLimits:
        """The robot's velocity (and torque) limits with the given acceleration (and jerk) limits."""
        n = robot.n
        return cls(
            velocity=np.array(robot.dq_max, dtype=float),
            acceleration=_positive(acceleration, n, "limits.acceleration"),
            jerk=None if jerk is None else _positive(jerk, n, "limits.jerk"),
            torque=np.array(robot.tau_max, dtype=float) if torque else None,
        )


def as_limits(limits: JointLimits | Mapping[str, Any], n: int) -> JointLimits:
    """JointLimits from an instance or a mapping ``{velocity, acceleration, jerk?, torque?}``."""
    if isinstance(limits, JointLimits):
        for name in QUANTITIES:
            arr = getattr(limits, name)
            if arr is not None and np.shape(arr) != (n,):
                raise InputError(f"limits.{name}", arr, f"expected {n} values")
        return limits
    if not isinstance(limits, Mapping):
        raise InputError("limits", limits, "expected JointLimits or {velocity, acceleration, ...}")
    unknown = set(limits) - set(QUANTITIES)
    if unknown:
        key = sorted(unknown)[0]
        raise InputError(
            f"limits.{key}", limits[key], f"unknown limit; known: {', '.join(QUANTITIES)}"
        )
    for required in ("velocity", "acceleration"):
        if required not in limits:
            raise InputError(f"limits.{required}", None, "required")
    return JointLimits(
        velocity=_positive(limits["velocity"], n, "limits.velocity"),
        acceleration=_positive(limits["acceleration"], n, "limits.acceleration"),
        jerk=None if limits.get("jerk") is None else _positive(limits["jerk"], n, "limits.jerk"),
        torque=None
        if limits.get("torque") is None
        else _positive(limits["torque"], n, "limits.torque"),
    )


@dataclass(frozen=True)
class Violation:
    """The worst excess of one quantity on one joint."""

    quantity: str
    joint: int
    time: float
    value: float
    limit: float

    @property
    def ratio(self) -> float:
        """``|value| / limit`` (> 1)."""
        return abs(self.value) / self.limit

    def __str__(self) -> str:
        return (
            f"joint {self.joint} {self.quantity} {self.value:.4g} at t = {self.time:.4g} s "
            f"exceeds {self.limit:.4g} by {100 * (self.ratio - 1):.3g}%"
        )


@dataclass(frozen=True)
class LimitReport:
    """Result of :func:`check_limits`: ``ratios[q]`` is the largest ``|value|/limit`` of quantity ``q``."""

    violations: tuple[Violation, ...]
    ratios: dict[str, float]

    @property
    def ok(self) -> bool:
        """True when nothing exceeds its limit."""
        return not self.violations

    @property
    def worst(self) -> Violation | None:
        """The violation with the largest ratio, if any."""
        return max(self.violations, key=lambda v: v.ratio) if self.violations else None

    def __str__(self) -> str:
        if self.ok:
            return (
                "within limits (" + ", ".join(f"{k} {v:.3g}" for k, v in self.ratios.items()) + ")"
            )
        return "; ".join(str(v) for v in self.violations)


def _torque_terms(
    traj: Trajectory, robot: Robot, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gravity ``G`` and inertial part ``M q'' + C q'`` at each sample, and ``q'``."""
    s = traj.sample(t)
    G = np.array([robot.gravity(q) for q in s.pos])
    D = (
        np.array(
            [
                robot.inverse_dynamics(q, v, a, friction=False)
                for q, v, a in zip(s.pos, s.vel, s.acc, strict=True)
            ]
        )
        - G
    )
    return G, D, s.vel


def _torque_at(robot: Robot, G: np.ndarray, D: np.ndarray, V: np.ndarray, k: float) -> np.ndarray:
    Vk = V / k
    return G + D / k**2 + robot.viscous * Vk + robot.coulomb * np.tanh(Vk / robot.coulomb_eps)


def check_limits(
    traj: Trajectory,
    limits: JointLimits | Mapping[str, Any],
    robot: Robot | None = None,
    samples: int = 2001,
    rtol: float = 1e-9,
) -> LimitReport:
    """Check ``traj`` against ``limits`` at ``samples`` evenly spaced times.

    A value counts as a violation when ``|value| > limit (1 + rtol)`` (time-optimal
    profiles touch their limits exactly). Torque is checked when ``limits.torque``
    is set and a ``robot`` is given.
    """
    if traj.space != "joint":
        raise InputError("traj", traj.space, "limit checks apply to joint trajectories")
    lim = as_limits(limits, traj.dim)
    t = np.linspace(0.0, traj.duration, samples)
    s = traj.sample(t)
    values: dict[str, np.ndarray] = {"velocity": s.vel, "acceleration": s.acc}
    if lim.jerk is not None:
        values["jerk"] = traj.jerk(t)
    if lim.torque is not None and robot is not None:
        G, D, V = _torque_terms(traj, robot, t)
        values["torque"] = _torque_at(robot, G, D, V, 1.0)
    violations = []
    ratios = {}
    for name, val in values.items():
        limit = getattr(lim, name)
        r = np.abs(val) / limit
        ratios[name] = float(r.max())
        for j in range(traj.dim):
            i = int(np.argmax(r[:, j]))
            if r[i, j] > 1.0 + rtol:
                violations.append(
                    Violation(name, j, float(t[i]), float(val[i, j]), float(limit[j]))
                )
    return LimitReport(tuple(violations), ratios)


def retime(
    traj: Trajectory,
    limits: JointLimits | Mapping[str, Any],
    robot: Robot | None = None,
    samples: int = 2001,
    exact: bool = False,
) -> Trajectory:
    """``traj`` stretched uniformly in time so that it keeps ``limits`` (returned as is if it does).

    With ``exact=True`` the stretch factor may also be < 1 (the shortest uniform
    timing that keeps the limits). Raises ElbowroomError when no stretch can keep
    the torque limit (gravity alone exceeds it somewhere on the path).
    """
    lim = as_limits(limits, traj.dim)
    report = check_limits(
        traj, JointLimits(lim.velocity, lim.acceleration, lim.jerk), samples=samples
    )
    r = report.ratios
    k = max(r["velocity"], np.sqrt(r["acceleration"]), np.cbrt(r.get("jerk", 0.0)))
    if not exact:
        k = max(k, 1.0)
    if lim.torque is not None and robot is not None:
        t = np.linspace(0.0, traj.duration, samples)
        G, D, V = _torque_terms(traj, robot, t)

        def fits(kk: float) -> bool:
            return bool(np.all(np.abs(_torque_at(robot, G, D, V, kk)) <= lim.torque))

        if not fits(max(k, 1e-12) * 1e6):
            i, j = np.unravel_index(np.argmax(np.abs(G) / lim.torque), G.shape)
            raise ElbowroomError(
                f"retime: holding the path against gravity needs {G[i, j]:.4g} N m on joint {j} "
                f"at t = {t[i]:.4g} s, beyond its torque limit {lim.torque[j]:.4g} N m; "
                "no timing can fix that"
            )
        if not fits(k):
            grid = k * np.geomspace(1.0, 1e3, 200)
            ok = [g for g in grid if fits(g)]
            if not ok:
                raise ElbowroomError("retime: no time stretch up to 1000x keeps the torque limits")
            hi = ok[0]
            lo = grid[max(0, int(np.searchsorted(grid, hi)) - 1)]
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if fits(mid) else (mid, hi)
            k = hi
    k *= 1.0 + RETIME_MARGIN
    if not exact and k <= 1.0 + RETIME_MARGIN and report.ok:
        return traj
    return traj.scaled(k)  # each trajectory rebuilds itself natively where it can
