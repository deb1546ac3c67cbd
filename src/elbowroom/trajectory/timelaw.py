"""Point-to-point time laws ``p(u)`` on normalized time ``u in [0, 1]``, ``p(0) = 0``, ``p(1) = 1``.

Each law returns the value and its first and second derivatives with respect to
``u`` (and :meth:`TimeLaw.jerk` the third); outside ``[0, 1]`` the value is held
at 0 or 1 with zero derivatives. A motion of duration ``T`` from ``a`` to ``b``
is ``a + (b - a) p(t / T)``, its velocity ``(b - a) p'(t/T) / T`` and so on.

- ``cubic``: ``3u^2 - 2u^3`` (ADAMS ``STEP``); acceleration jumps at the ends.
- ``quintic``: ``10u^3 - 15u^4 + 6u^5`` (ADAMS ``STEP5``, the seed's choice).
- ``trapezoid``: trapezoidal velocity (constant acceleration phases).
- ``jerk``: jerk-limited double-S (seven phases of constant jerk), after
  Biagiotti & Melchiorri, *Trajectory Planning for Automatic Machines and Robots*, 2008.
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from elbowroom.errors import InputError, UnknownNameError

PROFILES = ("quintic", "cubic", "trapezoid", "jerk")
Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Peaks:
    """Largest ``|p'|``, ``|p''|``, ``|p'''|`` over ``u in [0, 1]`` (inf where a derivative jumps)."""

    velocity: float
    acceleration: float
    jerk: float


class TimeLaw(ABC):
    """A rest-to-rest normalized motion ``p(u)``."""

    name: str
    peaks: Peaks

    def __call__(self, u: np.ndarray | float) -> Triple:
        """``(p, p', p'')`` at ``u`` (array-like, any shape)."""
        u = np.asarray(u, dtype=float)
        inside = (u > 0.0) & (u < 1.0)
        uc = np.clip(u, 0.0, 1.0)
        p, dp, ddp = self._eval(uc)
        p = np.where(u >= 1.0, 1.0, np.where(u <= 0.0, 0.0, p))
        return p, np.where(inside, dp, 0.0), np.where(inside, ddp, 0.0)

    def scalar(self, u: float) -> tuple[float, float, float]:
        """``(p, p', p'')`` at one ``u`` with plain floats (the per-period fast path)."""
        if u <= 0.0:
            return 0.0, 0.0, 0.0
        if u >= 1.0:
            return 1.0, 0.0, 0.0
        return self._eval_one(u)

    def _eval_one(self, u: float) -> tuple[float, float, float]:
        p, dp, ddp = self._eval(np.array([u]))
        return float(p[0]), float(dp[0]), float(ddp[0])

    def jerk(self, u: np.ndarray | float) -> np.ndarray:
        """``p'''(u)``, zero outside ``(0, 1)``."""
        u = np.asarray(u, dtype=float)
        return np.where((u > 0.0) & (u < 1.0), self._jerk(np.clip(u, 0.0, 1.0)), 0.0)

    @abstractmethod
    def _eval(self, u: np.ndarray) -> Triple: ...

    @abstractmethod
    def _jerk(self, u: np.ndarray) -> np.ndarray: ...

    def min_duration(
        self,
        distance: np.ndarray,
        velocity: np.ndarray | None,
        acceleration: np.ndarray | None,
        jerk: np.ndarray | None = None,
    ) -> float:
        """Shortest duration [s] for which ``distance * p(t/T)`` keeps every given limit.

        ``distance``, and the limits, broadcast per coordinate (absolute values).
        """
        h = np.abs(np.asarray(distance, dtype=float))
        T = 0.0
        if velocity is not None:
            T = max(T, float(np.max(h * self.peaks.velocity / velocity)))
        if acceleration is not None:
            T = max(T, float(np.max(np.sqrt(h * self.peaks.acceleration / acceleration))))
        if jerk is not None:
            if not math.isfinite(self.peaks.jerk):
                raise InputError(
                    "profile",
                    self.name,
                    "cannot keep a jerk limit (its acceleration jumps); use 'quintic' or 'jerk'",
                )
            T = max(T, float(np.max(np.cbrt(h * self.peaks.jerk / jerk))))
        return T


class Cubic(TimeLaw):
    """``p = 3u^2 - 2u^3``: peaks ``p' = 1.5``, ``p'' = 6`` (jumps at the ends)."""

    name = "cubic"
    peaks = Peaks(1.5, 6.0, math.inf)

    def _eval(self, u: np.ndarray) -> Triple:
        return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u), 6.0 - 12.0 * u

    def _eval_one(self, u: float) -> tuple[float, float, float]:
        return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u), 6.0 - 12.0 * u

    def _jerk(self, u: np.ndarray) -> np.ndarray:
        return np.full_like(u, -12.0)


class Quintic(TimeLaw):
    """``p = 10u^3 - 15u^4 + 6u^5``: peaks ``p' = 1.875``, ``p'' = 10/sqrt(3)``, ``p''' = 60``."""

    name = "quintic"
    peaks = Peaks(1.875, 10.0 / math.sqrt(3.0), 60.0)

    def _eval(self, u: np.ndarray) -> Triple:
        u2 = u * u
        return (
            u2 * u * (10.0 + u * (-15.0 + 6.0 * u)),
            u2 * (30.0 + u * (-60.0 + 30.0 * u)),
            u * (60.0 + u * (-180.0 + 120.0 * u)),
        )

    def _eval_one(self, u: float) -> tuple[float, float, float]:
        u2 = u * u
        return (
            u2 * u * (10.0 + u * (-15.0 + 6.0 * u)),
            u2 * (30.0 + u * (-60.0 + 30.0 * u)),
            u * (60.0 + u * (-180.0 + 120.0 * u)),
        )

    def _jerk(self, u: np.ndarray) -> np.ndarray:
        return 60.0 + u * (-360.0 + 360.0 * u)


class _PiecewiseJerk(TimeLaw):
    """Phases of constant jerk; state (p, v, a) given at each phase start."""

    def _setup(
        self, breaks: list[float], p0: list[float], v0: list[float], a0: list[float], j: list[float]
    ) -> None:
        self._breaks = np.array(breaks)
        self._p0, self._v0 = np.array(p0), np.array(v0)
        self._a0, self._j = np.array(a0), np.array(j)
        self._rows = list(zip(breaks, p0, v0, a0, j, strict=True))
        self._break_list = list(breaks)

    def _eval_one(self, u: float) -> tuple[float, float, float]:
        k = max(0, bisect.bisect_right(self._break_list, u) - 1)
        b, p0, v0, a0, j = self._rows[k]
        dt = u - b
        return (
            p0 + dt * (v0 + dt * (a0 / 2.0 + dt * j / 6.0)),
            v0 + dt * (a0 + dt * j / 2.0),
            a0 + dt * j,
        )

    def _phase(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.clip(np.searchsorted(self._breaks, u, side="right") - 1, 0, len(self._j) - 1)
        return k, u - self._breaks[k]

    def _eval(self, u: np.ndarray) -> Triple:
        k, dt = self._phase(u)
        p0, v0, a0, j = self._p0[k], self._v0[k], self._a0[k], self._j[k]
        return (
            p0 + dt * (v0 + dt * (a0 / 2.0 + dt * j / 6.0)),
            v0 + dt * (a0 + dt * j / 2.0),
            a0 + dt * j,
        )

    def _jerk(self, u: np.ndarray) -> np.ndarray:
        return self._j[self._phase(u)[0]]


class Trapezoid(_PiecewiseJerk):
    """Trapezoidal velocity: accelerate for ``accel_fraction`` of the time, cruise, decelerate.

    Peaks ``p' = 1/(1 - f)``, ``p'' = p'/f`` with ``f = accel_fraction`` in (0, 0.5].
    """

    name = "trapezoid"

    def __init__(self, accel_fraction: float = 0.25) -> None:
        f = float(accel_fraction)
        if not 0.0 < f <= 0.5:
            raise InputError("accel_fraction", accel_fraction, "must be in (0, 0.5]")
        self.accel_fraction = f
        v = 1.0 / (1.0 - f)
        a = v / f
        self.peaks = Peaks(v, a, math.inf)
        self._setup(
            [0.0, f, 1.0 - f],
            [0.0, a * f * f / 2.0, 1.0 - a * f * f / 2.0],
            [0.0, v, v],
            [a, 0.0, -a],
            [0.0, 0.0, 0.0],
        )

    @classmethod
    def for_limits(
        cls, distance: float, velocity: float, acceleration: float
    ) -> tuple[Trapezoid, float]:
        """The time-optimal trapezoid (or triangle) over ``distance`` and its duration [s]."""
        h = abs(distance)
        if h == 0.0:
            return cls(), 0.0
        if h * acceleration < velocity * velocity:  # triangular: never reaches velocity
            ta = math.sqrt(h / acceleration)
            return cls(0.5), 2.0 * ta
        ta = velocity / acceleration
        T = h / velocity + ta
        return cls(ta / T), T


class DoubleS(_PiecewiseJerk):
    """Jerk-limited double-S: acceleration phases of ``accel_fraction`` of the time, each with
    jerk phases of ``jerk_fraction`` of the acceleration phase (both in (0, 0.5]).

    Peaks ``p' = 1/(1 - fa)``, ``p'' = p'/(fa (1 - fj))``, ``p''' = p''/(fa fj)``.
    """

    name = "jerk"

    def __init__(self, accel_fraction: float = 0.25, jerk_fraction: float = 0.5) -> None:
        fa, fj = float(accel_fraction), float(jerk_fraction)
        if not 0.0 < fa <= 0.5:
            raise InputError("accel_fraction", accel_fraction, "must be in (0, 0.5]")
        if not 0.0 < fj <= 0.5:
            raise InputError("jerk_fraction", jerk_fraction, "must be in (0, 0.5]")
        self.accel_fraction, self.jerk_fraction = fa, fj
        v = 1.0 / (1.0 - fa)
        a = v / (fa * (1.0 - fj))
        J = a / (fa * fj)
        self.peaks = Peaks(v, a, J)
        tj = fa * fj
        breaks = [0.0, tj, fa - tj, fa, 1.0 - fa, 1.0 - fa + tj, 1.0 - tj]
        jerks = [J, 0.0, -J, 0.0, -J, 0.0, J]
        p0, v0, a0 = [0.0], [0.0], [0.0]
        for i in range(len(breaks) - 1):
            dt = breaks[i + 1] - breaks[i]
            jj = jerks[i]
            p0.append(p0[-1] + dt * (v0[-1] + dt * (a0[-1] / 2.0 + dt * jj / 6.0)))
            v0.append(v0[-1] + dt * (a0[-1] + dt * jj / 2.0))
            a0.append(a0[-1] + dt * jj)
        # Symmetry: the second half mirrors the first; pin it so p(1) = 1 exactly.
        p0[4:] = [1.0 - p0[3 - i] for i in range(3)]
        v0[4:] = [v0[3 - i] for i in range(3)]
        a0[4:] = [-a0[3 - i] for i in range(3)]
        self._setup(breaks, p0, v0, a0, jerks)

    @classmethod
    def for_limits(
        cls, distance: float, velocity: float, acceleration: float, jerk: float
    ) -> tuple[DoubleS, float]:
        """The time-optimal rest-to-rest double-S over ``distance`` and its duration [s]."""
        h = abs(distance)
        if h == 0.0:
            return cls(), 0.0
        v, a, j = velocity, acceleration, jerk
        if v * j >= a * a:
            tj = a / j
            ta = tj + v / a
        else:
            tj = math.sqrt(v / j)
            ta = 2.0 * tj
        tv = h / v - ta
        if tv < 0.0:
            tv = 0.0
            if h >= 2.0 * a**3 / j**2:
                tj = a / j
                ta = tj / 2.0 + math.sqrt((tj / 2.0) ** 2 + h / a)
            else:
                tj = (h / (2.0 * j)) ** (1.0 / 3.0)
                ta = 2.0 * tj
        T = 2.0 * ta + tv
        return cls(ta / T, min(0.5, tj / ta)), T


def time_law(profile: str) -> TimeLaw:
    """The default-shaped law named ``profile`` (``quintic``, ``cubic``, ``trapezoid``, ``jerk``)."""
    laws: dict[str, type[TimeLaw]] = {
        "quintic": Quintic,
        "cubic": Cubic,
        "trapezoid": Trapezoid,
        "jerk": DoubleS,
    }
    if profile not in laws:
        raise UnknownNameError("profile", str(profile), PROFILES)
    return laws[profile]()


_CUBIC, _QUINTIC = Cubic(), Quintic()


def cubic(s: np.ndarray | float) -> Triple:
    """``(3s^2 - 2s^3, 6s - 6s^2, 6 - 12s)`` on ``[0, 1]``, held outside."""
    return _CUBIC(s)


def quintic(s: np.ndarray | float) -> Triple:
    """``(10s^3 - 15s^4 + 6s^5, 30s^2 - 60s^3 + 30s^4, 60s - 180s^2 + 120s^3)`` on ``[0, 1]``."""
    return _QUINTIC(s)


def _step(
    law: TimeLaw, t: np.ndarray | float, t0: float, h0: float, t1: float, h1: float, order: int
) -> np.ndarray:
    if not t1 > t0:
        raise InputError("t1", t1, f"must be > t0 = {t0}")
    if order not in (0, 1, 2):
        raise InputError("order", order, "must be 0 (value), 1 or 2 (derivative in t)")
    T = t1 - t0
    p = law((np.asarray(t, dtype=float) - t0) / T)[order]
    return (h0 if order == 0 else 0.0) + (h1 - h0) * p / T**order


def step(
    t: np.ndarray | float, t0: float, h0: float, t1: float, h1: float, order: int = 0
) -> np.ndarray:
    """ADAMS ``STEP``: ``h0`` before ``t0``, ``h1`` after ``t1``, cubic between.

    ``order`` 1 or 2 gives the first or second derivative with respect to ``t``.
    """
    return _step(_CUBIC, t, t0, h0, t1, h1, order)


def step5(
    t: np.ndarray | float, t0: float, h0: float, t1: float, h1: float, order: int = 0
) -> np.ndarray:
    """ADAMS ``STEP5``: as :func:`step` with the quintic law."""
    return _step(_QUINTIC, t, t0, h0, t1, h1, order)
