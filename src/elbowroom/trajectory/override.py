"""Speed override: a time-scaling state through which a controller slows the reference.

The reference is the trajectory sampled at trajectory time ``tau``, which
advances at the speed factor ``sigma in [0, 1]`` (``dtau/dt = sigma``). The
reference then is ``x(tau)``, ``x'(tau) sigma``, ``x''(tau) sigma^2 + x'(tau) sigma'``:
it stays on the path whatever ``sigma`` does. A change of target speed is a cubic
ramp of ``sigma`` from its current value and rate to the target at rest over
``ramp_time``, so ``sigma`` and ``sigma'`` are continuous (no jump in reference
acceleration) and ``sigma''`` is bounded (bounded reference jerk). Ramps are
shortened when needed so that ``sigma`` never leaves ``[0, 1]``.
"""

from __future__ import annotations

import math

import numpy as np

from elbowroom.errors import InputError
from elbowroom.trajectory.base import Sample, Trajectory


class SpeedOverride:
    """Trajectory time ``tau`` driven by a smoothly ramped speed factor ``sigma``.

    Typical use, once per control period ``dt``::

        ref = override.advance(dt)      # x_d, x_d', x_d''
        if danger: override.stop()      # ramps sigma to 0; resume() ramps back to 1
    """

    def __init__(self, trajectory: Trajectory, ramp_time: float = 0.5) -> None:
        if not (math.isfinite(ramp_time) and ramp_time > 0):
            raise InputError("ramp_time", ramp_time, "must be > 0 [s]")
        self.trajectory = trajectory
        self.ramp_time = float(ramp_time)
        self.reset()

    def reset(self, tau: float = 0.0, sigma: float = 1.0) -> None:
        """Restart at trajectory time ``tau`` with speed factor ``sigma`` (held)."""
        self.tau = float(tau)
        self.sigma = float(sigma)
        self.sigma_dot = 0.0
        self.target = float(sigma)
        self._ramp: tuple[float, float, float, float, float] | None = None  # s0, v0, c2, c3, T
        self._t_ramp = 0.0

    # ----------------------------------------------------------------- commands
    def set_target(self, value: float) -> None:
        """Ramp ``sigma`` to ``value`` in ``[0, 1]`` (1 = the planned speed, 0 = stopped)."""
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise InputError("speed target", value, "must be in [0, 1]")
        if value == self.target and (self._ramp is not None or self.sigma == value):
            return
        self.target = float(value)
        s0, v0 = self.sigma, self.sigma_dot
        delta = value - s0
        T = self.ramp_time
        for _ in range(60):
            c2 = (3.0 * delta - 2.0 * v0 * T) / T**2
            c3 = (-2.0 * delta + v0 * T) / T**3
            lo, hi = _cubic_range(s0, v0, c2, c3, T)
            if lo >= -1e-12 and hi <= 1.0 + 1e-12:
                break
            T *= 0.8
        self._ramp = (s0, v0, c2, c3, T)
        self._t_ramp = 0.0

    def stop(self) -> None:
        """Ramp to a stop (``sigma -> 0``) without leaving the path."""
        self.set_target(0.0)

    def resume(self) -> None:
        """Ramp back to the planned speed (``sigma -> 1``)."""
        self.set_target(1.0)

    # -------------------------------------------------------------------- state
    @property
    def finished(self) -> bool:
        """True once ``tau`` has reached the trajectory's end."""
        return self.tau >= self.trajectory.duration

    @property
    def stopped(self) -> bool:
        """True when the reference is at rest (``sigma = 0``, no ramp running)."""
        return self.sigma == 0.0 and self._ramp is None

    def advance(self, dt: float) -> Sample:
        """Move time on by ``dt`` [s] (exact integration of ``tau``) and return the reference."""
        if not (math.isfinite(dt) and dt > 0):
            raise InputError("dt", dt, "must be > 0 [s]")
        remaining = dt
        while remaining > 0.0:
            if self._ramp is None:
                self.tau += self.sigma * remaining
                break
            s0, v0, c2, c3, T = self._ramp
            t0 = self._t_ramp
            t1 = min(T, t0 + remaining)
            self.tau += _cubic_integral(s0, v0, c2, c3, t1) - _cubic_integral(s0, v0, c2, c3, t0)
            # Within the ramp the whole step is used (no float residue left to loop on).
            remaining = remaining - (T - t0) if t1 >= T else 0.0
            self._t_ramp = t1
            if t1 >= T:
                self.sigma, self.sigma_dot, self._ramp = self.target, 0.0, None
            else:
                self.sigma = s0 + t1 * (v0 + t1 * (c2 + t1 * c3))
                self.sigma_dot = v0 + t1 * (2.0 * c2 + 3.0 * t1 * c3)
        self.tau = min(self.tau, self.trajectory.duration)
        return self.reference()

    def reference(self) -> Sample:
        """``x(tau)``, ``x'(tau) sigma``, ``x''(tau) sigma^2 + x'(tau) sigma'`` at the current state."""
        traj, tau = self.trajectory, self.tau
        T = traj.duration
        if 0.0 <= tau < T:  # inside the motion: the scalar sample, no range checks
            s = traj._at(tau)
        else:
            s = traj.at(tau)
            if tau >= T:
                return Sample(s.pos, np.zeros_like(s.vel), np.zeros_like(s.acc))
        if self.sigma == 1.0 and self.sigma_dot == 0.0:  # at the planned speed
            return s
        return Sample(s.pos, s.vel * self.sigma, s.acc * self.sigma**2 + s.vel * self.sigma_dot)


def _cubic_integral(s0: float, v0: float, c2: float, c3: float, t: float) -> float:
    return t * (s0 + t * (v0 / 2.0 + t * (c2 / 3.0 + t * c3 / 4.0)))


def _cubic_range(s0: float, v0: float, c2: float, c3: float, T: float) -> tuple[float, float]:
    """Smallest and largest value of ``s0 + v0 t + c2 t^2 + c3 t^3`` on ``[0, T]``."""
    cands = [0.0, T]
    a, b, c = 3.0 * c3, 2.0 * c2, v0
    if abs(a) > 1e-15:
        disc = b * b - 4.0 * a * c
        if disc >= 0.0:
            r = math.sqrt(disc)
            cands += [(-b + r) / (2.0 * a), (-b - r) / (2.0 * a)]
    elif abs(b) > 1e-15:
        cands.append(-c / b)
    vals = [s0 + t * (v0 + t * (c2 + t * c3)) for t in cands if 0.0 <= t <= T]
    return min(vals), max(vals)
