"""Motions of an obstacle's reference point: position, velocity, acceleration at time ``t``.

- :class:`Static`: ``p(t) = p0``;
- :class:`ConstantVelocity`: ``p(t) = p0 + v (t - t0)``;
- :class:`Waypoints`: a cubic spline through timed waypoints ``(t_i, p_i)``
  with zero velocity at the first and last waypoint (clamped ends), holding
  the first position before ``t_0`` and the last after ``t_N`` (C1 throughout);
- :class:`Circle`: ``p(t) = c + r (cos(w t + phi) u + sin(w t + phi) v)``,
  ``w = 2 pi / period``, ``(u, v, axis)`` right-handed.

Units: [s], [m], [m/s], [m/s^2]. Every motion is a frozen dataclass validated
at construction; :class:`~elbowroom.scene.obstacles.Obstacle` binds one to a shape.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from elbowroom.errors import InputError
from elbowroom.geometry.shape import vec3

__all__ = ["Circle", "ConstantVelocity", "Motion", "Static", "Waypoints"]

_ZERO = np.zeros(3)
_ZERO.flags.writeable = False


def _time(value: Any, field_name: str) -> float:
    try:
        t = float(value)
    except (TypeError, ValueError):
        raise InputError(field_name, value, "expected a finite time [s]") from None
    if not math.isfinite(t):
        raise InputError(field_name, value, "expected a finite time [s]")
    return t


class Motion(Protocol):
    """What an obstacle motion provides: the reference point's state at time ``t`` [s]."""

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and velocity (3,) [m/s] at ``t``."""
        ...

    def acceleration(self, t: float) -> np.ndarray:
        """Acceleration (3,) [m/s^2] at ``t``."""
        ...

    @property
    def moving(self) -> bool:
        """False when the position never changes."""
        ...


@dataclass(frozen=True, eq=False, init=False)
class Static:
    """Not moving: ``p(t) = position`` (the shape's own position when ``None``)."""

    position: np.ndarray | None = None

    def __init__(self, position: ArrayLike | None = None) -> None:
        object.__setattr__(self, "position", position)
        self.__post_init__()

    def __post_init__(self) -> None:
        if self.position is not None:
            object.__setattr__(self, "position", vec3(self.position, "static.position"))

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and zero velocity (3,) [m/s]."""
        if self.position is None:
            raise InputError(
                "static.position", None, "give a position, or use Static() in an Obstacle"
            )
        return self.position, _ZERO

    def acceleration(self, t: float) -> np.ndarray:
        """Zero (3,) [m/s^2]."""
        return _ZERO

    @property
    def moving(self) -> bool:
        return False


@dataclass(frozen=True, eq=False, init=False)
class ConstantVelocity:
    """Straight line at constant speed: ``p(t) = start + velocity (t - t0)``.

    ``velocity`` (3,) [m/s]; ``start`` (3,) [m] is the position at ``t0`` [s]
    (the shape's own position when ``None``).
    """

    velocity: np.ndarray
    start: np.ndarray | None = None
    t0: float = 0.0

    def __init__(
        self, velocity: ArrayLike, start: ArrayLike | None = None, t0: float = 0.0
    ) -> None:
        object.__setattr__(self, "velocity", velocity)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "t0", t0)
        self.__post_init__()

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "velocity",
            vec3(self.velocity, "constant_velocity.velocity", "3 finite numbers [m/s]"),
        )
        if self.start is not None:
            object.__setattr__(self, "start", vec3(self.start, "constant_velocity.start"))
        object.__setattr__(self, "t0", _time(self.t0, "constant_velocity.t0"))

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and velocity (3,) [m/s] at ``t`` [s]."""
        if self.start is None:
            raise InputError(
                "constant_velocity.start", None, "give a start, or use the motion in an Obstacle"
            )
        return self.start + self.velocity * (t - self.t0), self.velocity

    def acceleration(self, t: float) -> np.ndarray:
        """Zero (3,) [m/s^2]."""
        return _ZERO

    @property
    def moving(self) -> bool:
        return bool(np.any(self.velocity != 0.0))


@dataclass(frozen=True, eq=False, init=False)
class Waypoints:
    """A cubic spline through timed waypoints, at rest at the first and last one.

    ``times`` (N,) [s] strictly increasing, ``positions`` (N, 3) [m], N >= 2.
    Before ``times[0]`` the obstacle waits at ``positions[0]``, after
    ``times[-1]`` at ``positions[-1]``; position and velocity are continuous.
    """

    times: np.ndarray
    positions: np.ndarray
    _breaks: list[float] = field(init=False, repr=False)
    _coef: np.ndarray = field(init=False, repr=False)

    def __init__(self, times: ArrayLike, positions: ArrayLike) -> None:
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        self.__post_init__()

    def __post_init__(self) -> None:
        try:
            t = np.array(self.times, dtype=float).reshape(-1)
            p = np.array(self.positions, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                "waypoints",
                (self.times, self.positions),
                "expected times (N,) [s] and positions (N, 3) [m]",
            ) from None
        if t.size < 2:
            raise InputError("waypoints.times", self.times, "expected at least 2 waypoints")
        if p.shape != (t.size, 3):
            raise InputError(
                "waypoints.positions",
                self.positions,
                f"expected shape ({t.size}, 3), one row per time [m]",
            )
        if not np.all(np.isfinite(t)):
            raise InputError("waypoints.times", self.times, "times must be finite [s]")
        if not np.all(np.isfinite(p)):
            raise InputError("waypoints.positions", self.positions, "positions must be finite [m]")
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            i = int(np.flatnonzero(steps <= 0.0)[0]) + 1
            raise InputError(
                f"waypoints.times[{i}]",
                float(t[i]),
                f"times must be strictly increasing (times[{i - 1}] = {t[i - 1]!r})",
            )
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(t, p, bc_type="clamped", axis=0)
        t.flags.writeable = False
        p.flags.writeable = False
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "_breaks", [float(x) for x in t])
        # (segments, 4, 3): coefficients of dt^3, dt^2, dt, 1 on each interval.
        object.__setattr__(self, "_coef", np.ascontiguousarray(np.moveaxis(spline.c, 0, 1)))

    def _locate(self, t: float) -> tuple[int, float] | None:
        if t <= self._breaks[0] or t >= self._breaks[-1]:
            return None
        i = bisect.bisect_right(self._breaks, t) - 1
        return i, t - self._breaks[i]

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and velocity (3,) [m/s] at ``t`` [s]."""
        loc = self._locate(t)
        if loc is None:
            return (self.positions[0] if t <= self._breaks[0] else self.positions[-1]), _ZERO
        i, dt = loc
        c3, c2, c1, c0 = self._coef[i]
        return ((c3 * dt + c2) * dt + c1) * dt + c0, (3.0 * c3 * dt + 2.0 * c2) * dt + c1

    def acceleration(self, t: float) -> np.ndarray:
        """Acceleration (3,) [m/s^2] at ``t`` (piecewise linear; zero outside the waypoints)."""
        loc = self._locate(t)
        if loc is None:
            return _ZERO
        i, dt = loc
        c3, c2, _, _ = self._coef[i]
        out: np.ndarray = 6.0 * c3 * dt + 2.0 * c2
        return out

    @property
    def moving(self) -> bool:
        return bool(np.any(self.positions != self.positions[0]))


@dataclass(frozen=True, eq=False, init=False)
class Circle:
    """Periodic motion on a circle.

    ``p(t) = center + radius (cos(w t + phase) u + sin(w t + phase) v)`` with
    ``w = 2 pi / period`` [rad/s]; ``axis`` (3,) is the circle's normal (the
    motion turns counter-clockwise about it); ``u`` is world x projected onto
    the circle's plane (world y if the axis is along x), ``v = axis x u``.
    ``center`` [m], ``radius`` >= 0 [m], ``period`` > 0 [s], ``phase`` [rad].
    """

    center: np.ndarray
    radius: float
    period: float
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    phase: float = 0.0
    _u: np.ndarray = field(init=False, repr=False)
    _v: np.ndarray = field(init=False, repr=False)

    def __init__(
        self,
        center: ArrayLike,
        radius: float,
        period: float,
        axis: ArrayLike = (0.0, 0.0, 1.0),
        phase: float = 0.0,
    ) -> None:
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "period", period)
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "phase", phase)
        self.__post_init__()

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vec3(self.center, "circle.center"))
        try:
            r, T, ph = float(self.radius), float(self.period), float(self.phase)
        except (TypeError, ValueError):
            raise InputError(
                "circle", (self.radius, self.period, self.phase), "expected numbers"
            ) from None
        if not math.isfinite(r) or r < 0.0:
            raise InputError("circle.radius", self.radius, "must be a finite number >= 0 [m]")
        if not math.isfinite(T) or T <= 0.0:
            raise InputError("circle.period", self.period, "must be a finite number > 0 [s]")
        if not math.isfinite(ph):
            raise InputError("circle.phase", self.phase, "must be finite [rad]")
        n = vec3(self.axis, "circle.axis", "a nonzero direction (3,)")
        norm = math.sqrt(float(n @ n))
        if norm < 1e-12:
            raise InputError("circle.axis", self.axis, "must be a nonzero direction (3,)")
        n = n / norm
        ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = ref - (ref @ n) * n
        u /= math.sqrt(float(u @ u))
        v = np.array(
            [n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0]]
        )
        for arr in (n, u, v):
            arr.flags.writeable = False
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "period", T)
        object.__setattr__(self, "phase", ph)
        object.__setattr__(self, "axis", n)
        object.__setattr__(self, "_u", u)
        object.__setattr__(self, "_v", v)

    @property
    def omega(self) -> float:
        """Angular rate ``2 pi / period`` [rad/s]."""
        return 2.0 * math.pi / self.period

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and velocity (3,) [m/s] at ``t`` [s]."""
        w = self.omega
        ang = w * t + self.phase
        c, s = math.cos(ang), math.sin(ang)
        r = self.radius
        return (
            self.center + (r * c) * self._u + (r * s) * self._v,
            (-r * w * s) * self._u + (r * w * c) * self._v,
        )

    def acceleration(self, t: float) -> np.ndarray:
        """Centripetal acceleration (3,) [m/s^2] at ``t``."""
        w = self.omega
        ang = w * t + self.phase
        out: np.ndarray = (-self.radius * w * w) * (
            math.cos(ang) * self._u + math.sin(ang) * self._v
        )
        return out

    @property
    def moving(self) -> bool:
        return self.radius > 0.0
