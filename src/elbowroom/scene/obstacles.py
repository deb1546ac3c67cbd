"""Obstacles: a shape and a motion of its reference point.

An :class:`Obstacle` is a :mod:`shape <elbowroom.geometry.shapes>` whose
reference point (:attr:`~elbowroom.geometry.Sphere.position`: centre, segment
midpoint or centroid) follows a motion; the shape translates rigidly and keeps
its orientation. The motions (:mod:`elbowroom.scene.motion`, re-exported here) give
position [m], velocity [m/s] and acceleration [m/s^2] of that point at time
``t`` [s]: :class:`Static`, :class:`ConstantVelocity`, :class:`Waypoints`
(cubic spline, at rest at both ends), :class:`Circle` (periodic).

Motions that leave a point unspecified (``Static()``, ``ConstantVelocity(v)``)
start from the shape's own position.

:class:`ObstacleSet` groups many obstacles by shape for the batched arm
queries in :mod:`elbowroom.scene.proximity`; build it once and reuse it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from elbowroom.errors import InputError
from elbowroom.geometry.shapes import Box, Capsule, PointCloud, Shape, Sphere
from elbowroom.scene.motion import Circle, ConstantVelocity, Motion, Static, Waypoints

__all__ = [
    "Circle",
    "ConstantVelocity",
    "Motion",
    "Obstacle",
    "ObstacleSet",
    "Static",
    "Waypoints",
    "as_obstacles",
]

_MOTIONS = (Static, ConstantVelocity, Waypoints, Circle)
_SHAPES = (Sphere, Capsule, Box, PointCloud)


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A shape that moves rigidly (translation only) along ``motion``.

    Args:
        shape: a :class:`~elbowroom.geometry.Sphere`, ``Capsule``, ``Box`` or
            ``PointCloud`` at its home pose.
        motion: :class:`Static` (default), :class:`ConstantVelocity`,
            :class:`Waypoints`, :class:`Circle` or any :class:`Motion`: the
            world position of the shape's reference point over time.
        name: a label for logs and reports.
        uncertainty: how far [m] the true surface may lie beyond ``shape``
            (a margin to take off the measured distance); 0 for an obstacle
            known exactly, a tracked obstacle's position uncertainty
            (:mod:`elbowroom.scene.tracker`) otherwise.
    """

    shape: Shape
    motion: Any = None
    name: str = ""
    uncertainty: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.shape, _SHAPES):
            raise InputError(
                "obstacle.shape", self.shape, "expected a Sphere, Capsule, Box or PointCloud"
            )
        try:
            unc = float(self.uncertainty)
        except (TypeError, ValueError):
            unc = math.nan
        if not (math.isfinite(unc) and unc >= 0.0):
            raise InputError(
                "obstacle.uncertainty", self.uncertainty, "must be a finite number >= 0 [m]"
            )
        object.__setattr__(self, "uncertainty", unc)
        motion = Static() if self.motion is None else self.motion
        if isinstance(motion, Static) and motion.position is None:
            motion = Static(self.shape.position)
        elif isinstance(motion, ConstantVelocity) and motion.start is None:
            motion = ConstantVelocity(motion.velocity, self.shape.position, motion.t0)
        elif not isinstance(motion, _MOTIONS) and not (
            callable(getattr(motion, "state", None))
            and callable(getattr(motion, "acceleration", None))
        ):
            raise InputError(
                "obstacle.motion",
                motion,
                "expected Static, ConstantVelocity, Waypoints, Circle or an object with state(t) and acceleration(t)",
            )
        object.__setattr__(self, "motion", motion)

    @property
    def moving(self) -> bool:
        """False for an obstacle that never moves."""
        return bool(getattr(self.motion, "moving", True))

    def state(self, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Reference-point position (3,) [m] and velocity (3,) [m/s] at ``t`` [s]."""
        p, v = self.motion.state(t)
        return p, v

    def position(self, t: float = 0.0) -> np.ndarray:
        """Reference-point position (3,) [m] at ``t`` [s]."""
        return self.state(t)[0]

    def velocity(self, t: float = 0.0) -> np.ndarray:
        """Velocity (3,) [m/s] of every point of the obstacle at ``t`` [s]."""
        return self.state(t)[1]

    def acceleration(self, t: float = 0.0) -> np.ndarray:
        """Acceleration (3,) [m/s^2] at ``t`` [s]."""
        a: np.ndarray = self.motion.acceleration(t)
        return a

    def offset(self, t: float = 0.0) -> np.ndarray:
        """Translation (3,) [m] from the home shape to the shape at ``t``."""
        out: np.ndarray = self.state(t)[0] - self.shape.position
        return out

    def shape_at(self, t: float = 0.0) -> Shape:
        """The shape where it is at ``t`` [s] (a new shape unless the obstacle is static at home)."""
        off = self.offset(t)
        if not np.any(off):
            return self.shape
        return self.shape.translated(off)


def as_obstacles(items: Iterable[Obstacle | Shape]) -> tuple[Obstacle, ...]:
    """Obstacles from obstacles or bare shapes (a bare shape is a static obstacle)."""
    out = []
    for i, item in enumerate(items):
        if isinstance(item, Obstacle):
            out.append(item)
        elif isinstance(item, _SHAPES):
            out.append(Obstacle(item))
        else:
            raise InputError(f"obstacles[{i}]", item, "expected an Obstacle or a shape")
    return tuple(out)


class ObstacleSet:
    """Obstacles grouped by shape for batched distance queries; build once, query often.

    Holds, per group, the home geometry as arrays (sphere centres and radii,
    capsule ends and radii, box centres, rotations and half extents) and the
    indices into :attr:`obstacles`; :meth:`offsets` evaluates every motion at
    ``t`` into one (m, 3) array of translations.

    A set built from a sensor (the camera feed of :mod:`elbowroom.sim.loop`)
    also says how old its content is: ``stamp``, the capture time [s] of the
    newest frame it was built from (``-inf`` before the first frame), and
    ``arrival``, the time [s] that frame reached the controller. Both are
    ``None`` for obstacles known exactly. :attr:`uncertainty` (m,) [m] holds
    the obstacles' :attr:`Obstacle.uncertainty`.
    """

    def __init__(
        self,
        obstacles: Iterable[Obstacle | Shape],
        *,
        stamp: float | None = None,
        arrival: float | None = None,
    ) -> None:
        self.stamp: float | None = _time_or_none(stamp, "obstacles.stamp")
        self.arrival: float | None = _time_or_none(arrival, "obstacles.arrival")
        self.obstacles: tuple[Obstacle, ...] = as_obstacles(obstacles)
        obs = self.obstacles
        self.spheres = np.array(
            [i for i, o in enumerate(obs) if isinstance(o.shape, Sphere)], dtype=np.intp
        )
        self.capsules = np.array(
            [i for i, o in enumerate(obs) if isinstance(o.shape, Capsule)], dtype=np.intp
        )
        self.boxes = np.array(
            [i for i, o in enumerate(obs) if isinstance(o.shape, Box)], dtype=np.intp
        )
        self.clouds = np.array(
            [i for i, o in enumerate(obs) if isinstance(o.shape, PointCloud)], dtype=np.intp
        )
        sh: list[Any] = [o.shape for o in obs]
        self.sphere_center = np.array([sh[i].center for i in self.spheres]).reshape(-1, 3)
        self.sphere_radius = np.array([sh[i].radius for i in self.spheres], dtype=float)
        self.capsule_a = np.array([sh[i].a for i in self.capsules]).reshape(-1, 3)
        self.capsule_b = np.array([sh[i].b for i in self.capsules]).reshape(-1, 3)
        self.capsule_radius = np.array([sh[i].radius for i in self.capsules], dtype=float)
        self.box_center = np.array([sh[i].center for i in self.boxes]).reshape(-1, 3)
        self.box_rotation = np.array([sh[i].R for i in self.boxes]).reshape(-1, 3, 3)
        self.box_half = np.array([sh[i].half_extents for i in self.boxes]).reshape(-1, 3)
        self.home = np.array([o.shape.position for o in obs]).reshape(-1, 3)
        self.uncertainty = np.array([o.uncertainty for o in obs], dtype=float)
        self._moving = [i for i, o in enumerate(obs) if o.moving]
        self._offsets = np.zeros((len(obs), 3))
        self._velocities = np.zeros((len(obs), 3))
        for i, o in enumerate(obs):  # static obstacles may sit away from their shape's home
            p, v = o.state(0.0)
            self._offsets[i] = p - self.home[i]
            self._velocities[i] = v

    def __len__(self) -> int:
        return len(self.obstacles)

    def offsets(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Translations (m, 3) [m] of every obstacle from its home shape, and velocities (m, 3) [m/s], at ``t``.

        The returned arrays are the set's own buffers: copy them to keep them
        past the next call.
        """
        obs = self.obstacles
        for i in self._moving:
            p, v = obs[i].motion.state(t)
            self._offsets[i] = p - self.home[i]
            self._velocities[i] = v
        return self._offsets, self._velocities


def _time_or_none(value: Any, name: str) -> float | None:
    """``value`` as a time [s] that may be ``-inf`` (nothing seen yet), or None."""
    if value is None:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if math.isnan(x) or x == math.inf:
        raise InputError(name, value, "expected a time [s] (-inf before the first frame) or None")
    return x


def obstacle_set(obstacles: ObstacleSet | Sequence[Obstacle | Shape]) -> ObstacleSet:
    """``obstacles`` as an :class:`ObstacleSet` (returned as is when it already is one)."""
    return obstacles if isinstance(obstacles, ObstacleSet) else ObstacleSet(obstacles)
