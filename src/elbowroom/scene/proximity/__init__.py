"""The arm against its obstacles: distances, closest points and normals (SPEC §4).

The arm is covered by capsules fixed to its links
(:attr:`Robot.capsules <elbowroom.Robot.capsules>`, or any list of
:class:`~elbowroom.LinkCapsule` given explicitly). For obstacle ``j`` at time
``t``:

- ``d_j = min_c dist(capsule_c(q), obstacle_j(t))`` [m], signed (negative
  when they overlap);
- ``p_j`` the closest point on the arm's surface, ``n_j`` the unit normal from
  the obstacle toward the arm (so ``d d_j / d p_j = n_j``), with the capsule
  ``c`` and link that carry it.

Three modules, one concept each:

- :mod:`~elbowroom.scene.proximity.results`: the result records
  (:class:`ObstacleProximity`, :class:`ArmProximity`, :class:`PairTable`);
- :mod:`~elbowroom.scene.proximity.arm`: :class:`ArmGeometry`, the arm's capsules
  in the world frame at ``q`` and the maps from arm points to joints (torques of
  forces, velocities of points); :func:`arm_geometry` caches one per robot;
- :mod:`~elbowroom.scene.proximity.queries`: the queries of the capsules against
  the obstacles (:class:`ProximityQueries`, a base of :class:`ArmGeometry`).

Example::

    geo = arm_geometry(robot)
    for p in geo.proximity(q, obstacles, t):
        print(p.distance, p.link)
"""

from elbowroom.scene.proximity.arm import ArmGeometry, arm_geometry, capsule_on_link
from elbowroom.scene.proximity.queries import FEW_PAIRS, ProximityQueries
from elbowroom.scene.proximity.results import ArmProximity, ObstacleProximity, PairTable

__all__ = [
    "FEW_PAIRS",
    "ArmGeometry",
    "ArmProximity",
    "ObstacleProximity",
    "PairTable",
    "ProximityQueries",
    "arm_geometry",
    "capsule_on_link",
]
