"""Trajectory objects: sampled by time, vectorized, with uniform time scaling and sequencing.

``traj.sample(t)`` takes a scalar or an array of times [s] and always returns
arrays with a leading axis of ``len(t)``: joint trajectories ``(len(t), n)`` for
position, velocity and acceleration; Cartesian ones ``(len(t), 4, 4)`` poses
and ``(len(t), 6)`` world-frame twists ``[linear; angular]``. ``traj.at(t)``
returns one sample without the leading axis. Before ``t = 0`` and after
``t = duration`` the reference is held at its start or end with zero velocity
and acceleration.
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from elbowroom.errors import InputError


class Sample(NamedTuple):
    """Position, velocity and acceleration; shapes ``(k, dim)`` (or ``(k, 4, 4)`` poses)."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


def as_times(t: np.ndarray | float | Sequence[float]) -> np.ndarray:
    """``t`` as a finite 1-D float array; InputError otherwise."""
    arr = np.atleast_1d(np.asarray(t, dtype=float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise InputError("t", t, "expected finite times [s], a scalar or a 1-D array")
    return arr


class Trajectory(ABC):
    """A reference motion over ``[0, duration]``."""

    #: ``"joint"`` (positions in R^n) or ``"pose"`` (poses in SE(3), twists in R^6).
    space: str = "joint"

    @property
    @abstractmethod
    def duration(self) -> float:
        """Length in time [s]."""

    @property
    @abstractmethod
    def dim(self) -> int:
        """Velocity dimension (n joints, or 6 for a pose)."""

    @abstractmethod
    def _eval(self, t: np.ndarray) -> Sample:
        """Samples at times already clipped to ``[0, duration]`` (moving part only)."""

    def sample(self, t: np.ndarray | float | Sequence[float]) -> Sample:
        """Position, velocity, acceleration at each time in ``t`` (leading axis ``len(t)``)."""
        times = as_times(t)
        T = self.duration
        s = self._eval(np.clip(times, 0.0, T))
        outside = (times < 0.0) | (times > T)
        if np.any(outside):
            vel, acc = s.vel.copy(), s.acc.copy()
            vel[outside] = 0.0
            acc[outside] = 0.0
            return Sample(s.pos, vel, acc)
        return s

    def jerk(self, t: np.ndarray | float | Sequence[float]) -> np.ndarray:
        """Third time derivative, leading axis ``len(t)``; zero outside ``(0, duration)``.

        Default: central differences of the acceleration; subclasses give it exactly.
        """
        times = np.clip(as_times(t), 0.0, self.duration)
        h = max(self.duration * 1e-6, 1e-9)
        ap = self._eval(np.clip(times + h, 0.0, self.duration)).acc
        am = self._eval(np.clip(times - h, 0.0, self.duration)).acc
        return (ap - am) / (2 * h)

    def at(self, t: float) -> Sample:
        """One sample: ``(dim,)`` arrays (a ``(4, 4)`` pose for Cartesian trajectories)."""
        t = float(t)
        if not math.isfinite(t):
            raise InputError("t", t, "expected a finite time [s]")
        T = self.duration
        if 0.0 <= t <= T:
            return self._at(t)
        s = self._at(min(max(t, 0.0), T))
        return Sample(s.pos, np.zeros_like(s.vel), np.zeros_like(s.acc))

    def _at(self, t: float) -> Sample:
        """One sample at ``t`` in ``[0, duration]``; subclasses give a scalar fast path."""
        s = self._eval(np.array([t]))
        return Sample(s.pos[0], s.vel[0], s.acc[0])

    @property
    def start(self) -> np.ndarray:
        """Position (or pose) at ``t = 0``."""
        return self.at(0.0).pos

    @property
    def end(self) -> np.ndarray:
        """Position (or pose) at ``t = duration``."""
        return self.at(self.duration).pos

    def scaled(self, factor: float) -> Trajectory:
        """The same path ``factor`` times slower: ``x_k(t) = x(t / factor)``."""
        return TimeScaled(self, factor)


class TimeScaled(Trajectory):
    """``x(t / k)``: duration ``k T``, velocity ``/ k``, acceleration ``/ k^2``."""

    def __init__(self, inner: Trajectory, factor: float) -> None:
        if not (np.isfinite(factor) and factor > 0):
            raise InputError("factor", factor, "must be a finite time-scaling factor > 0")
        self.inner = inner
        self.factor = float(factor)
        self.space = inner.space

    @property
    def duration(self) -> float:
        return self.inner.duration * self.factor

    @property
    def dim(self) -> int:
        return self.inner.dim

    def _eval(self, t: np.ndarray) -> Sample:
        s = self.inner._eval(t / self.factor)
        return Sample(s.pos, s.vel / self.factor, s.acc / self.factor**2)

    def _at(self, t: float) -> Sample:
        s = self.inner._at(t / self.factor)
        return Sample(s.pos, s.vel / self.factor, s.acc / self.factor**2)

    def jerk(self, t: np.ndarray | float | Sequence[float]) -> np.ndarray:
        return self.inner.jerk(as_times(t) / self.factor) / self.factor**3


class Sequenced(Trajectory):
    """Trajectories played one after the other; each must start where the previous ended."""

    def __init__(self, parts: Sequence[Trajectory], tol: float = 1e-9) -> None:
        if not parts:
            raise InputError("parts", parts, "need at least one trajectory")
        self.parts = list(parts)
        self.space = parts[0].space
        for i in range(1, len(parts)):
            a, b = parts[i - 1], parts[i]
            if b.space != a.space or b.dim != a.dim:
                raise InputError(
                    f"parts[{i}]", b.space, f"must be a {a.space} trajectory like parts[0]"
                )
            gap = float(np.max(np.abs(np.asarray(b.start) - np.asarray(a.end))))
            if gap > tol:
                raise InputError(f"parts[{i}]", gap, "must start where the previous part ends")
        self._starts = np.concatenate([[0.0], np.cumsum([p.duration for p in self.parts])])
        self._start_list = self._starts.tolist()

    @property
    def duration(self) -> float:
        return float(self._starts[-1])

    @property
    def dim(self) -> int:
        return self.parts[0].dim

    def _eval(self, t: np.ndarray) -> Sample:
        idx = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self.parts) - 1)
        first = self.parts[0]._eval(np.zeros(1))
        pos = np.empty((len(t), *first.pos.shape[1:]))
        vel = np.empty((len(t), *first.vel.shape[1:]))
        acc = np.empty_like(vel)
        for i in np.unique(idx):
            sel = idx == i
            s = self.parts[i]._eval(np.clip(t[sel] - self._starts[i], 0.0, self.parts[i].duration))
            pos[sel], vel[sel], acc[sel] = s.pos, s.vel, s.acc
        return Sample(pos, vel, acc)

    def _at(self, t: float) -> Sample:
        i = min(max(bisect.bisect_right(self._start_list, t) - 1, 0), len(self.parts) - 1)
        part = self.parts[i]
        return part._at(min(max(t - self._start_list[i], 0.0), part.duration))

    def jerk(self, t: np.ndarray | float | Sequence[float]) -> np.ndarray:
        times = np.clip(as_times(t), 0.0, self.duration)
        idx = np.clip(
            np.searchsorted(self._starts, times, side="right") - 1, 0, len(self.parts) - 1
        )
        out = np.zeros((len(times), self.dim))
        for i in np.unique(idx):
            sel = idx == i
            out[sel] = self.parts[i].jerk(times[sel] - self._starts[i])
        return out
