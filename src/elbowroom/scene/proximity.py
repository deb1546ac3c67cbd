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

:class:`ArmGeometry` holds the capsules as arrays and its own Pinocchio data,
so one query is one forward-kinematics pass and a few batched numpy kernels
per shape group (spheres, capsules, boxes; point clouds by k-d tree). It also
maps forces at arm points to joint torques, ``tau = sum_j J_p(p_j)^T F_j``,
and gives the velocity of arm points, both from one Jacobian pass, for points
given with the Pinocchio joint of the body that carries them.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin

from elbowroom.errors import InputError
from elbowroom.geometry.batch import (
    Table,
    capsules_vs_boxes_table,
    capsules_vs_capsules_table,
    capsules_vs_cloud_table,
    capsules_vs_spheres,
    capsules_vs_spheres_few,
    capsules_vs_spheres_table,
    inverse_lengths2,
)
from elbowroom.geometry.cloud import DEFAULT_SPACING, capsules_to_cloud_min
from elbowroom.geometry.compiled import SPHERE_ROW
from elbowroom.geometry.distance import core_normal
from elbowroom.geometry.shapes import PointCloud, Shape
from elbowroom.robot.parts import LinkCapsule
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, ObstacleSet, obstacle_set

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot

__all__ = [
    "ArmGeometry",
    "ArmProximity",
    "ObstacleProximity",
    "PairTable",
    "arm_geometry",
    "capsule_on_link",
]

Obstacles = ObstacleSet | Sequence[Obstacle | Shape]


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


def capsule_on_link(robot: Robot, link: int | str, a: Any, b: Any, radius: float) -> LinkCapsule:
    """A :class:`~elbowroom.LinkCapsule` from a segment given in the *link* frame.

    ``a``, ``b`` (3,) [m] in the frame of ``link`` (index or name), ``radius`` [m] >= 0.
    """
    from elbowroom.geometry.shapes import nonnegative, vec3

    li = robot.link_index(link)
    frame = robot.model.frames[robot._link_frames[li]]
    pa = frame.placement.act(vec3(a, "capsule.a"))
    pb = frame.placement.act(vec3(b, "capsule.b"))
    return LinkCapsule(li, int(frame.parentJoint), pa, pb, nonnegative(radius, "capsule.radius"))


class ArmGeometry:
    """A robot's collision capsules as arrays, with batched distance queries.

    Args:
        robot: the :class:`~elbowroom.Robot`.
        capsules: the capsules to use (default: ``robot.capsules``), e.g. from
            :func:`capsule_on_link`; each is checked (joint and link exist,
            finite ends, radius >= 0).
        cloud_spacing: sample spacing [m] along each capsule for point-cloud
            queries (accuracy does not depend on it; see :mod:`elbowroom.geometry.cloud`).
    """

    def __init__(
        self,
        robot: Robot,
        capsules: Sequence[LinkCapsule] | None = None,
        *,
        cloud_spacing: float = DEFAULT_SPACING,
        compiled: bool | None = None,
    ) -> None:
        self.robot = robot
        self.model: pin.Model = robot.model
        self.data: pin.Data = self.model.createData()
        self.n: int = robot.n
        caps = tuple(robot.capsules if capsules is None else capsules)
        for i, c in enumerate(caps):
            self._check_capsule(i, c)
        if not (math.isfinite(cloud_spacing) and cloud_spacing > 0.0):
            raise InputError("cloud_spacing", cloud_spacing, "must be a finite number > 0 [m]")
        self.cloud_spacing = float(cloud_spacing)
        self.capsules: tuple[LinkCapsule, ...] = caps
        self.k = len(caps)
        self.joint = np.array([c.joint for c in caps], dtype=np.intp)
        self.link = np.array([c.link for c in caps], dtype=np.intp)
        self.radius = np.array([c.radius for c in caps], dtype=float)
        # Homogeneous ends in the joint frames, (k, 4, 2): columns a and b.
        self._ends = np.ones((self.k, 4, 2))
        for i, c in enumerate(caps):
            self._ends[i, :3, 0] = c.a
            self._ends[i, :3, 1] = c.b
        self._inv_len2 = inverse_lengths2(self._ends[:, :3, 0], self._ends[:, :3, 1])
        # Index -1 (no capsule: an empty point cloud) maps to link/joint -1.
        self._link_ext = np.append(self.link, -1)
        self._joint_ext = np.append(self.joint, -1)
        self._H = np.zeros((self.k, 4, 4))
        self._rsum: weakref.WeakKeyDictionary[ObstacleSet, np.ndarray] = weakref.WeakKeyDictionary()
        self._plans: weakref.WeakKeyDictionary[ObstacleSet, _SpherePlan] = (
            weakref.WeakKeyDictionary()
        )
        self._joint_list = [int(j) for j in self.joint]
        self._ids = [(c, int(self.link[c]), int(self.joint[c])) for c in range(self.k)]
        self._inv_len2_list = self._inv_len2.tolist()
        self._radius_list = self.radius.tolist()
        self._ids_array = np.array(self._ids, dtype=np.intp).reshape(-1, 3)
        # The compiled few-spheres kernel (numba; compiled=None: when available).
        self._kernel: Any = None
        if compiled is not False:
            from elbowroom.geometry.compiled import sphere_kernel

            self._kernel = sphere_kernel()
            if compiled and self._kernel is None:
                raise InputError(
                    "compiled", compiled, "needs numba (pip install numba), which is missing here"
                )
        self._joint_of_link = np.array(
            [robot.model.frames[f].parentJoint for f in robot._link_frames], dtype=np.intp
        )
        # supports[j, v] = 1 when velocity index v moves joint j's frame.
        self._support = np.zeros((self.model.njoints, self.n))
        for j in range(self.model.njoints):
            for s in self.model.supports[j]:
                if s > 0:
                    jm = self.model.joints[s]
                    self._support[j, jm.idx_v : jm.idx_v + jm.nv] = 1.0

    def _check_capsule(self, i: int, c: Any) -> None:
        field = f"capsules[{i}]"
        if not isinstance(c, LinkCapsule):
            raise InputError(field, c, "expected a LinkCapsule")
        if not (0 <= int(c.joint) < self.model.njoints):
            raise InputError(
                f"{field}.joint", c.joint, f"expected a joint id 0..{self.model.njoints - 1}"
            )
        if not (0 <= int(c.link) < len(self.robot.link_names)):
            raise InputError(
                f"{field}.link",
                c.link,
                f"expected a link index 0..{len(self.robot.link_names) - 1}",
            )
        for name in ("a", "b"):
            v = np.asarray(getattr(c, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise InputError(
                    f"{field}.{name}", getattr(c, name), "expected 3 finite coordinates [m]"
                )
        if not (math.isfinite(c.radius) and c.radius >= 0.0):
            raise InputError(f"{field}.radius", c.radius, "must be a finite number >= 0 [m]")

    # ------------------------------------------------------------ kinematics
    def check_q(self, q: Any) -> np.ndarray:
        """``q`` as a finite float array (n,) (fast path for float arrays)."""
        if (
            type(q) is np.ndarray
            and q.dtype == np.float64
            and q.shape == (self.n,)
            and np.isfinite(q).all()
        ):
            return q
        return self.robot.check_q(q)

    def _ends_world(
        self, q: np.ndarray, data: pin.Data | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        if data is None:
            data = self.data
            pin.forwardKinematics(self.model, data, q)
        E = self._ends_placed(data.oMi)
        return E[:, :3, 0], E[:, :3, 1]

    def _ends_placed(self, oMi: Any) -> np.ndarray:
        """Homogeneous world ends (k, 4, 2) (columns a, b) from the joint placements ``oMi``."""
        H = self._H
        # One conversion of the whole vector is cheaper than indexing it per capsule.
        placements = oMi.tolist() if hasattr(oMi, "tolist") else oMi
        for i, j in enumerate(self._joint_list):
            H[i] = placements[j].np
        E: np.ndarray = H @ self._ends
        return E

    def capsules_world(self, q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World ends ``a`` (k, 3), ``b`` (k, 3) [m] and radii (k,) [m] of the capsules at ``q``."""
        A, B = self._ends_world(self.check_q(q))
        return A.copy(), B.copy(), self.radius.copy()

    def link_joints(self, links: Any) -> np.ndarray:
        """Pinocchio joint ids (m,) carrying the given link indices (m,) (-1 stays -1)."""
        li = np.asarray(links, dtype=np.intp).reshape(-1)
        return np.where(li >= 0, self._joint_of_link[li], -1)

    def joint_torque(self, q: Any, points: Any, joints: Any, forces: Any) -> np.ndarray:
        """``tau = sum_j J_p(p_j)^T F_j`` (n,) [N m] for forces ``F_j`` (m, 3) [N] at world points ``p_j`` (m, 3).

        ``joints`` (m,) are the Pinocchio joints whose bodies carry the points
        (``ArmProximity.joint``; :meth:`link_joints` from link indices); rows
        with -1 are skipped. ``J_p`` is the world-frame translational Jacobian
        of the point fixed to that body: ``J_p^T F = J^T [F; p x F]`` over the
        joints that move it.
        """
        q = self.check_q(q)
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        F = np.asarray(forces, dtype=float).reshape(-1, 3)
        jts = self._check_joints(joints, P.shape[0])
        keep = jts >= 0
        if not keep.all():
            P, F, jts = P[keep], F[keep], jts[keep]
        if jts.size == 0:
            return np.zeros(self.n)
        pin.computeJointJacobians(self.model, self.data, q)
        J = self.data.J  # (6, n): world-frame columns [v_origin; omega]
        W = np.empty((jts.size, 6))
        W[:, :3] = F
        # p x F, written out (the moment of F about the world origin).
        W[:, 3] = P[:, 1] * F[:, 2] - P[:, 2] * F[:, 1]
        W[:, 4] = P[:, 2] * F[:, 0] - P[:, 0] * F[:, 2]
        W[:, 5] = P[:, 0] * F[:, 1] - P[:, 1] * F[:, 0]
        T = W @ J  # (m, n)
        T *= self._support[jts]
        tau: np.ndarray = T.sum(axis=0)
        return tau

    def point_velocities(self, q: Any, dq: Any, points: Any, joints: Any) -> np.ndarray:
        """World velocities (m, 3) [m/s] of world points (m, 3) fixed to the bodies of ``joints`` (m,).

        ``v = J_p(p) dq``; rows with joint -1 are zero.
        """
        q = self.check_q(q)
        dq = self.robot.check_q(dq, "dq")
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        jts = self._check_joints(joints, P.shape[0])
        out = np.zeros((jts.size, 3))
        keep = jts >= 0
        if not keep.any():
            return out
        pin.computeJointJacobians(self.model, self.data, q)
        V = (self._support[jts[keep]] * dq) @ self.data.J.T  # (m, 6)
        v, w, p = V[:, :3], V[:, 3:], P[keep]
        out[keep, 0] = v[:, 0] + w[:, 1] * p[:, 2] - w[:, 2] * p[:, 1]
        out[keep, 1] = v[:, 1] + w[:, 2] * p[:, 0] - w[:, 0] * p[:, 2]
        out[keep, 2] = v[:, 2] + w[:, 0] * p[:, 1] - w[:, 1] * p[:, 0]
        return out

    def _check_joints(self, joints: Any, m: int) -> np.ndarray:
        jts = np.asarray(joints, dtype=np.intp).reshape(-1)
        if jts.shape != (m,) or np.any(jts >= self.model.njoints) or np.any(jts < -1):
            raise InputError(
                "joints", joints, f"expected {m} joint ids in -1..{self.model.njoints - 1}"
            )
        return jts

    # -------------------------------------------------------------- queries
    def query(
        self, q: Any, obstacles: Obstacles, t: float = 0.0, *, data: pin.Data | None = None
    ) -> ArmProximity:
        """Each obstacle's closest approach to the arm at ``q`` and time ``t`` [s].

        Pass an :class:`~elbowroom.scene.obstacles.ObstacleSet` built once for the
        fastest path; a list of obstacles or shapes is grouped on every call.

        Args:
            data: a ``pin.Data`` of ``robot.model`` on which forward kinematics
                (``forwardKinematics`` or ``computeJointJacobians``) has already
                run at this ``q``, e.g. the controller's: the query then reads
                its joint placements instead of computing them again.
        """
        q = self.check_q(q)
        if data is None:
            data = self.data
            pin.forwardKinematics(self.model, data, q)
        return self.query_placements(data.oMi, obstacles, t)

    def query_placements(self, oMi: Any, obstacles: Obstacles, t: float = 0.0) -> ArmProximity:
        """:meth:`query` from joint placements already computed: no kinematics, no check of ``q``.

        ``oMi`` is ``data.oMi`` of a ``pin.Data`` of ``robot.model`` after
        ``forwardKinematics`` (or ``computeJointJacobians``) at a finite
        configuration, e.g. the controller's own, once per period. Same result
        as :meth:`query` at that configuration.

        A few spheres (at most ``FEW_PAIRS`` capsule-sphere pairs) take a
        plain-float path (:func:`~elbowroom.geometry.batch.capsules_vs_spheres_few`)
        that gives the batched kernel's numbers to rounding.
        """
        t = _check_t(t)
        obs = obstacles if type(obstacles) is ObstacleSet else obstacle_set(obstacles)
        m = len(obs)
        if 0 < self.k * m <= FEW_PAIRS and obs.spheres.size == m:
            prox = self._query_few(oMi, obs, t)
            if prox is not None:
                return prox
        E = self._ends_placed(oMi)
        A, B = E[:, :3, 0], E[:, :3, 1]
        off, vel = obs.offsets(t)
        if self.k and m and obs.spheres.size == m:  # the common case: spheres only
            rsum = self._rsum.get(obs)
            if rsum is None:
                rsum = self.radius[:, None] + obs.sphere_radius
                self._rsum[obs] = rsum
            dist, pa, po, nrm, cap = capsules_vs_spheres(
                A, B, self.radius, obs.sphere_center + off, obs.sphere_radius, self._inv_len2, rsum
            )
        else:
            dist = np.full(m, np.inf)
            pa = np.full((m, 3), np.nan)
            po = np.full((m, 3), np.nan)
            nrm = np.full((m, 3), np.nan)
            cap = np.full(m, -1, dtype=np.intp)
            if self.k and m:
                self._query_groups(A, B, obs, off, dist, pa, po, nrm, cap)
        return ArmProximity(
            t, dist, pa, po, nrm, self._link_ext[cap], cap, self._joint_ext[cap], vel.copy()
        )

    def _query_few(self, oMi: Any, obs: ObstacleSet, t: float) -> ArmProximity | None:
        """A few spheres in plain floats; None in the rare cases the batched kernel handles."""
        plan = self._plans.get(obs)
        if plan is None:
            plan = self._plans[obs] = _SpherePlan(self, obs)
        if self._kernel is not None:
            return self._query_compiled(oMi, obs, t, plan)
        centers, velocities = plan.at(obs, t)
        E = self._ends_placed(oMi)[:, :3].tolist()
        few = capsules_vs_spheres_few(
            E, self._inv_len2_list, self._radius_list, plan.radius_sum, centers, plan.radii
        )
        if few is None:
            return None
        rows, nearest = few
        for row, v in zip(rows, velocities, strict=True):
            row += v
        # One array for the floats, one for the indices; the fields are views of them.
        F = np.array(rows)
        ids = self._ids
        I = np.array([ids[c] for c in nearest], dtype=np.intp)
        return ArmProximity(
            t, F[:, 0], F[:, 1:4], F[:, 4:7], F[:, 7:10], I[:, 1], I[:, 0], I[:, 2], F[:, 10:13]
        )

    def _query_compiled(
        self, oMi: Any, obs: ObstacleSet, t: float, plan: _SpherePlan
    ) -> ArmProximity | None:
        """:meth:`_query_few` by the compiled kernel (:mod:`elbowroom.geometry.compiled`)."""
        H = self._H
        placements = oMi.tolist() if hasattr(oMi, "tolist") else oMi
        for i, j in enumerate(self._joint_list):
            H[i] = placements[j].np
        m = len(obs)
        F = np.empty((m, 13))
        I = np.empty((m, 3), dtype=np.intp)
        if not self._kernel(
            H,
            self._ends,
            self._inv_len2,
            self.radius,
            plan.radius_sum_array,
            plan.rows(obs, t),
            t,
            plan.radii_array,
            self._ids_array,
            F,
            I,
        ):
            return None
        return ArmProximity(
            t, F[:, 0], F[:, 1:4], F[:, 4:7], F[:, 7:10], I[:, 1], I[:, 0], I[:, 2], F[:, 10:13]
        )

    def sphere_plan(self, obstacles: Any) -> _SpherePlan | None:
        """The compiled kernel's sphere rows of a spheres-only :class:`ObstacleSet` (built
        once per set); None without the compiled kernel, without capsules, or for any
        other obstacles."""
        if type(obstacles) is not ObstacleSet or self._kernel is None or not self.k:
            return None
        m = len(obstacles)
        if m == 0 or obstacles.spheres.size != m:
            return None
        plan = self._plans.get(obstacles)
        if plan is None:
            plan = self._plans[obstacles] = _SpherePlan(self, obstacles)
        return plan

    def query_repulse(
        self, oMi: Any, obstacles: Any, t: float, kernel: Any, J: Any, law: np.ndarray
    ) -> tuple[ArmProximity, np.ndarray, np.ndarray] | None:
        """``(prox, tau_v, forces)``: :meth:`query_placements` and the repulsion torque in one
        compiled call (``kernel``: :func:`~elbowroom.control.compiled.proximity_repulsion_kernel`,
        ``J`` the joint Jacobians ``data.J``, ``law = [K, f_max, d_safe, d_lim]``).

        None where the compiled few-spheres path does not apply (the caller then queries
        and repulses apart); the same numbers as the two apart otherwise.
        """
        obs = obstacles if type(obstacles) is ObstacleSet else None
        if obs is None or self._kernel is None:
            return None
        m = len(obs)
        if not (0 < self.k * m <= FEW_PAIRS and obs.spheres.size == m):
            return None
        t = _check_t(t)
        plan = self._plans.get(obs)
        if plan is None:
            plan = self._plans[obs] = _SpherePlan(self, obs)
        H = self._H
        placements = oMi.tolist() if hasattr(oMi, "tolist") else oMi
        for i, j in enumerate(self._joint_list):
            H[i] = placements[j].np
        F = np.empty((m, 13))
        I = np.empty((m, 3), dtype=np.intp)
        tau = np.empty(self.n)
        forces = np.empty(m)
        if not kernel(
            H,
            self._ends,
            self._inv_len2,
            self.radius,
            plan.radius_sum_array,
            plan.rows(obs, t),
            t,
            plan.radii_array,
            self._ids_array,
            F,
            I,
            J,
            self._support,
            law,
            tau,
            forces,
        ):
            return None
        # tuple.__new__: the NamedTuple without its keyword-handling constructor.
        prox = _tuple_new(
            ArmProximity,
            (t, F[:, 0], F[:, 1:4], F[:, 4:7], F[:, 7:10], I[:, 1], I[:, 0], I[:, 2], F[:, 10:13]),
        )
        return prox, tau, forces

    def _query_groups(
        self,
        A: np.ndarray,
        B: np.ndarray,
        obs: ObstacleSet,
        off: np.ndarray,
        dist: np.ndarray,
        pa: np.ndarray,
        po: np.ndarray,
        nrm: np.ndarray,
        cap: np.ndarray,
    ) -> None:
        g = obs.spheres
        if g.size:
            res = capsules_vs_spheres(
                A, B, self.radius, obs.sphere_center + off[g], obs.sphere_radius, self._inv_len2
            )
            dist[g], pa[g], po[g], nrm[g], cap[g] = res
        for group, table in ((obs.capsules, self._capsule_pairs), (obs.boxes, self._box_pairs)):
            if group.size:
                d2, pa2, po2, n2 = table(A, B, obs, off)
                i = d2.argmin(axis=0)
                cols = np.arange(group.size)
                dist[group] = d2[i, cols]
                pa[group] = pa2[i, cols]
                po[group] = po2[i, cols]
                nrm[group] = n2[i, cols]
                cap[group] = i
        for j in obs.clouds:
            self._cloud_min(A, B, obs, off, int(j), dist, pa, po, nrm, cap)

    def _cloud_min(
        self,
        A: np.ndarray,
        B: np.ndarray,
        obs: ObstacleSet,
        off: np.ndarray,
        j: int,
        dist: np.ndarray,
        pa: np.ndarray,
        po: np.ndarray,
        nrm: np.ndarray,
        cap: np.ndarray,
    ) -> None:
        cloud = obs.obstacles[j].shape
        assert isinstance(cloud, PointCloud)
        o = off[j]
        d, c, i, foot = capsules_to_cloud_min(A - o, B - o, self.radius, cloud, self.cloud_spacing)
        if c < 0:
            return
        p = cloud.points[i]
        n, _ = core_normal(foot, p, B[c] - A[c], np.zeros(3))
        dist[j], pa[j], po[j], nrm[j], cap[j] = d, foot - self.radius[c] * n + o, p + o, n, c

    def proximity(
        self, q: Any, obstacles: Obstacles, t: float = 0.0
    ) -> tuple[ObstacleProximity, ...]:
        """:meth:`query` as one :class:`ObstacleProximity` per obstacle."""
        return self.query(q, obstacles, t).per_obstacle()

    def pairs(self, q: Any, obstacles: Obstacles, t: float = 0.0) -> PairTable:
        """Signed distance, closest points and normal for every (capsule, obstacle) pair."""
        q = self.check_q(q)
        t = _check_t(t)
        obs = obstacle_set(obstacles)
        m = len(obs)
        A, B = self._ends_world(q)
        off, _ = obs.offsets(t)
        dist = np.full((self.k, m), np.inf)
        pa = np.full((self.k, m, 3), np.nan)
        po = np.full((self.k, m, 3), np.nan)
        nrm = np.full((self.k, m, 3), np.nan)
        if self.k == 0:
            return PairTable(dist, pa, po, nrm)
        for group, table in (
            (obs.spheres, self._sphere_pairs),
            (obs.capsules, self._capsule_pairs),
            (obs.boxes, self._box_pairs),
        ):
            if group.size:
                dist[:, group], pa[:, group], po[:, group], nrm[:, group] = table(A, B, obs, off)
        for j in obs.clouds:
            d, p1, p2, n = self._cloud_all(A, B, obs, off, int(j))
            dist[:, j], pa[:, j], po[:, j], nrm[:, j] = d, p1, p2, n
        return PairTable(dist, pa, po, nrm)

    # -------------------------------------------------------------- kernels
    def _sphere_pairs(
        self, A: np.ndarray, B: np.ndarray, obs: ObstacleSet, off: np.ndarray
    ) -> Table:
        C = obs.sphere_center + off[obs.spheres]
        return capsules_vs_spheres_table(A, B, self.radius, C, obs.sphere_radius)

    def _capsule_pairs(
        self, A: np.ndarray, B: np.ndarray, obs: ObstacleSet, off: np.ndarray
    ) -> Table:
        o = off[obs.capsules]
        return capsules_vs_capsules_table(
            A, B, self.radius, obs.capsule_a + o, obs.capsule_b + o, obs.capsule_radius
        )

    def _box_pairs(self, A: np.ndarray, B: np.ndarray, obs: ObstacleSet, off: np.ndarray) -> Table:
        C = obs.box_center + off[obs.boxes]
        return capsules_vs_boxes_table(A, B, self.radius, C, obs.box_rotation, obs.box_half)

    def _cloud_all(
        self, A: np.ndarray, B: np.ndarray, obs: ObstacleSet, off: np.ndarray, j: int
    ) -> Table:
        cloud = obs.obstacles[j].shape
        assert isinstance(cloud, PointCloud)
        return capsules_vs_cloud_table(A, B, self.radius, cloud, off[j], self.cloud_spacing)


#: Most capsule-sphere pairs (capsules x spheres) for the plain-float query path; above it
#: the batched numpy kernel is faster (benchmarks/bench_distance.py).
FEW_PAIRS = 32


class _SpherePlan:
    """Sphere centres and velocities of a spheres-only ObstacleSet at time ``t``, in floats.

    Built once per set (like the radius sums): static obstacles keep the
    centre and velocity the set gives them; a :class:`ConstantVelocity`
    obstacle's centre is ``c + ((start + v (t - t0)) - home)``, the set's own
    arithmetic written out per coordinate (the same numbers). Any other
    motion makes every call go through :meth:`ObstacleSet.offsets`.
    """

    def __init__(self, geo: ArmGeometry, obs: ObstacleSet) -> None:
        self.radius_sum_array = np.ascontiguousarray(geo.radius[:, None] + obs.sphere_radius)
        self.radius_sum: list[list[float]] = self.radius_sum_array.tolist()
        self.radii_array = np.ascontiguousarray(obs.sphere_radius, dtype=float)
        self.radii: list[float] = self.radii_array.tolist()
        self.generic = False
        self.moving: list[
            tuple[int, list[float], list[float], float, list[float], list[float]]
        ] = []
        off, vel = obs.offsets(0.0)
        self.centers: list[list[float]] = (obs.sphere_center + off).tolist()
        self.velocities: list[list[float]] = vel.tolist()
        for j, o in enumerate(obs.obstacles):
            if not o.moving:
                continue
            mo = o.motion
            if type(mo) is not ConstantVelocity or mo.start is None:
                self.generic = True
                break
            self.moving.append(
                (
                    j,
                    mo.start.tolist(),
                    mo.velocity.tolist(),
                    float(mo.t0),
                    obs.home[j].tolist(),
                    obs.sphere_center[j].tolist(),
                )
            )
            self.velocities[j] = mo.velocity.tolist()

    @functools.cached_property
    def _rows(self) -> np.ndarray:
        P = np.zeros((len(self.centers), SPHERE_ROW))
        P[:, :3] = self.centers  # static: the centre as start, no motion
        P[:, 13:16] = self.velocities
        for j, start, v, t0, home, center in self.moving:
            P[j, :13] = [*start, *v, t0, *home, *center]
        return P

    def rows(self, obs: ObstacleSet, t: float) -> np.ndarray:
        """The compiled kernel's sphere rows (m, 16) (see :data:`SPHERE_ROW`)."""
        if not self.generic:
            return self._rows
        centers, vel = self.at(obs, t)
        P = np.zeros((len(centers), SPHERE_ROW))
        P[:, :3] = centers
        P[:, 13:16] = vel
        return P

    def at(self, obs: ObstacleSet, t: float) -> tuple[list[list[float]], list[list[float]]]:
        """``(centres, velocities)``, each [x, y, z] per sphere, at time ``t`` [s]."""
        if self.generic:
            off, vel = obs.offsets(t)
            return (obs.sphere_center + off).tolist(), vel.tolist()
        centers = self.centers.copy()
        for j, (sx, sy, sz), (vx, vy, vz), t0, (hx, hy, hz), (cx, cy, cz) in self.moving:
            dt = t - t0
            centers[j] = [
                cx + ((sx + vx * dt) - hx),
                cy + ((sy + vy * dt) - hy),
                cz + ((sz + vz * dt) - hz),
            ]
        return centers, self.velocities


_tuple_new = tuple.__new__


def _check_t(t: Any) -> float:
    try:
        x = float(t)
    except (TypeError, ValueError):
        raise InputError("t", t, "expected a finite time [s]") from None
    if not math.isfinite(x):
        raise InputError("t", t, "expected a finite time [s]")
    return x


_CACHE: weakref.WeakKeyDictionary[Any, dict[bool, ArmGeometry]] = weakref.WeakKeyDictionary()


def arm_geometry(robot: Robot) -> ArmGeometry:
    """The :class:`ArmGeometry` of ``robot``'s own capsules (built once per robot, then cached;
    one with and one without the compiled kernels, as :func:`~elbowroom.geometry.compiled.numba_enabled` says)."""
    from elbowroom.geometry.compiled import numba_enabled

    built = _CACHE.get(robot)
    if built is None:
        built = _CACHE[robot] = {}
    on = numba_enabled()
    geo = built.get(on)
    if geo is None:
        geo = built[on] = ArmGeometry(robot, compiled=on)
    return geo
