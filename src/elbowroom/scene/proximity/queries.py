"""The proximity queries: an arm's capsules against obstacles, per obstacle or per pair.

For obstacle ``j`` at time ``t``: ``d_j = min_c dist(capsule_c(q), obstacle_j(t))``
[m] with its witness points and the normal from the obstacle toward the arm
(:class:`~elbowroom.scene.proximity.results.ArmProximity`), or every (capsule,
obstacle) pair (:class:`~elbowroom.scene.proximity.results.PairTable`). One query is
one forward-kinematics pass (or none: :meth:`ProximityQueries.query_placements` reads
the caller's joint placements) and a few batched kernels per shape group of the
:class:`~elbowroom.scene.obstacles.ObstacleSet`. A few spheres take a plain-float or
compiled path (:data:`FEW_PAIRS`) with the batched kernel's numbers.

:class:`ProximityQueries` is the base of
:class:`~elbowroom.scene.proximity.arm.ArmGeometry`, which owns the capsule arrays
these methods read.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from elbowroom.errors import InputError
from elbowroom.geometry.batch import capsules_vs_spheres, capsules_vs_spheres_few
from elbowroom.geometry.compiled import SPHERE_ROW
from elbowroom.geometry.shape import ArmCapsules, Shape
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, ObstacleSet, obstacle_set
from elbowroom.scene.proximity.results import ArmProximity, ObstacleProximity, PairTable

__all__ = ["FEW_PAIRS", "Obstacles", "ProximityQueries"]

Obstacles = ObstacleSet | Sequence[Obstacle | Shape]


class ProximityQueries:
    """The obstacle queries of :class:`~elbowroom.scene.proximity.arm.ArmGeometry`.

    A base class: the geometry sets the capsule arrays declared here and calls
    :meth:`_init_queries` from its constructor.
    """

    model: pin.Model
    data: pin.Data
    n: int
    k: int
    radius: np.ndarray
    cloud_spacing: float
    _ends: np.ndarray
    _inv_len2: np.ndarray
    _H: np.ndarray
    _link_ext: np.ndarray
    _joint_ext: np.ndarray
    _joint_list: list[int]
    _ids: list[tuple[int, int, int]]
    _ids_array: np.ndarray
    _inv_len2_list: list[float]
    _radius_list: list[float]
    _support: np.ndarray

    if TYPE_CHECKING:

        def check_q(self, q: Any) -> np.ndarray: ...

        def _ends_world(
            self, q: np.ndarray, data: pin.Data | None = None
        ) -> tuple[np.ndarray, np.ndarray]: ...

        def _ends_placed(self, oMi: Any) -> np.ndarray: ...

        def _placements(self, oMi: Any) -> np.ndarray: ...

    def _init_queries(self, compiled: bool | None) -> None:
        """The query caches (per obstacle set) and the compiled few-spheres kernel
        (numba; ``compiled=None``: when available)."""
        self._rsum: weakref.WeakKeyDictionary[ObstacleSet, np.ndarray] = weakref.WeakKeyDictionary()
        self._plans: weakref.WeakKeyDictionary[ObstacleSet, _SpherePlan] = (
            weakref.WeakKeyDictionary()
        )
        self._kernel: Any = None
        if compiled is not False:
            from elbowroom.geometry.compiled import sphere_kernel

            self._kernel = sphere_kernel()
            if compiled and self._kernel is None:
                raise InputError(
                    "compiled", compiled, "needs numba (pip install numba), which is missing here"
                )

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
        plan = self._plan(obs)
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
        m = len(obs)
        F = np.empty((m, 13))
        I = np.empty((m, 3), dtype=np.intp)
        if not self._kernel(*self._kernel_args(oMi, obs, t, plan), F, I):
            return None
        return ArmProximity(
            t, F[:, 0], F[:, 1:4], F[:, 4:7], F[:, 7:10], I[:, 1], I[:, 0], I[:, 2], F[:, 10:13]
        )

    def _kernel_args(
        self, oMi: Any, obs: ObstacleSet, t: float, plan: _SpherePlan
    ) -> tuple[Any, ...]:
        """The first arguments of the compiled few-spheres kernels (the query's and the
        query-and-repulse one): placements, capsule arrays, the plan's sphere rows, ``t``."""
        return (
            self._placements(oMi),
            self._ends,
            self._inv_len2,
            self.radius,
            plan.radius_sum_array,
            plan.rows(obs, t),
            t,
            plan.radii_array,
            self._ids_array,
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
        return self._plan(obstacles)

    def _plan(self, obs: ObstacleSet) -> _SpherePlan:
        """The sphere plan of ``obs`` (built on first use, then kept while ``obs`` lives)."""
        plan = self._plans.get(obs)
        if plan is None:
            plan = self._plans[obs] = _SpherePlan(self, obs)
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
        plan = self._plan(obs)
        F = np.empty((m, 13))
        I = np.empty((m, 3), dtype=np.intp)
        tau = np.empty(self.n)
        forces = np.empty(m)
        if not kernel(
            *self._kernel_args(oMi, obs, t, plan),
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

    def _arm(self, A: np.ndarray, B: np.ndarray) -> ArmCapsules:
        return ArmCapsules(A, B, self.radius, self._inv_len2, self.cloud_spacing)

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
        """Each obstacle's nearest capsule, one shape group at a time (each shape class
        answers for its group: :meth:`~elbowroom.geometry.shape.Shape.capsules_nearest`)."""
        arm = self._arm(A, B)
        for g in obs.groups:
            i = g.members
            dist[i], pa[i], po[i], nrm[i], cap[i] = g.cls.capsules_nearest(g.packed, off[i], arm)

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
        arm = self._arm(A, B)
        for g in obs.groups:
            i = g.members
            dist[:, i], pa[:, i], po[:, i], nrm[:, i] = g.cls.capsules_table(g.packed, off[i], arm)
        return PairTable(dist, pa, po, nrm)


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

    def __init__(self, geo: ProximityQueries, obs: ObstacleSet) -> None:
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
