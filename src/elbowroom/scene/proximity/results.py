"""The results of a proximity query: one obstacle's closest approach, every obstacle's
at once (:class:`ArmProximity`, one row per obstacle), every (capsule, obstacle) pair.

Distances are signed [m] (negative when the arm and the obstacle overlap); normals
point from the obstacle toward the arm; points are in the world frame [m].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["ArmProximity", "ObstacleProximity", "PairTable"]


class ObstacleProximity(NamedTuple):
    """The arm's closest approach to one obstacle.

    Attributes:
        obstacle: index of the obstacle in the query's list.
        distance: signed distance ``d_j`` [m] (``+inf`` for an empty point cloud).
        point_arm: closest point ``p_j`` on the arm's surface (3,) [m], world.
        point_obstacle: closest point on the obstacle's surface (3,) [m], world.
        normal_obstacle_to_arm: unit normal ``n_j`` (3,) from the obstacle toward the arm.
        link: index into ``Robot.link_names`` of the link carrying ``p_j`` (-1 if none).
        capsule: index of the arm capsule carrying ``p_j`` (-1 if none).
        velocity_obstacle: the obstacle's velocity (3,) [m/s] at the query time.
    """

    obstacle: int
    distance: float
    point_arm: np.ndarray
    point_obstacle: np.ndarray
    normal_obstacle_to_arm: np.ndarray
    link: int
    capsule: int
    velocity_obstacle: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """Alias of :attr:`normal_obstacle_to_arm`."""
        return self.normal_obstacle_to_arm


class ArmProximity(NamedTuple):
    """Every obstacle's closest approach at once, one row per obstacle (m obstacles).

    ``distance`` (m,) [m], ``point_arm``, ``point_obstacle``, ``normal`` (obstacle
    toward arm) and ``velocity_obstacle`` (m, 3), ``link``, ``capsule`` and
    ``joint`` (the Pinocchio joint carrying the capsule) (m,) ints (-1 for an
    empty cloud), ``t`` the query time [s]. Indexing gives an :class:`ObstacleProximity`.
    """

    t: float
    distance: np.ndarray
    point_arm: np.ndarray
    point_obstacle: np.ndarray
    normal: np.ndarray
    link: np.ndarray
    capsule: np.ndarray
    joint: np.ndarray
    velocity_obstacle: np.ndarray

    def obstacle(self, j: int) -> ObstacleProximity:
        """The result for obstacle ``j``."""
        return ObstacleProximity(
            j,
            float(self.distance[j]),
            self.point_arm[j],
            self.point_obstacle[j],
            self.normal[j],
            int(self.link[j]),
            int(self.capsule[j]),
            self.velocity_obstacle[j],
        )

    def per_obstacle(self) -> tuple[ObstacleProximity, ...]:
        """One :class:`ObstacleProximity` per obstacle, in query order."""
        return tuple(self.obstacle(j) for j in range(len(self.distance)))

    @property
    def min_distance(self) -> float:
        """Least distance over the obstacles [m] (``+inf`` when there are none)."""
        return float(self.distance.min()) if self.distance.size else math.inf


class PairTable(NamedTuple):
    """Every (arm capsule, obstacle) pair: ``distance`` (k, m) [m]; points and normal (k, m, 3).

    ``normal`` points from the obstacle toward the arm; ``point_arm`` is on the
    capsule's surface, ``point_obstacle`` on the obstacle's.
    """

    distance: np.ndarray
    point_arm: np.ndarray
    point_obstacle: np.ndarray
    normal: np.ndarray
