"""The arm's collision capsules in the world frame, and the maps from arm points to joints.

:class:`ArmGeometry` holds a robot's capsules as arrays (ends in their joint frames,
radii, the joints and links carrying them) and its own Pinocchio data: the capsules
at ``q`` are one forward-kinematics pass and one batched product
(:meth:`ArmGeometry.capsules_world`). It maps forces at arm points to joint torques,
``tau = sum_j J_p(p_j)^T F_j``, and gives the velocity of arm points, both from one
Jacobian pass, for points given with the Pinocchio joint of the body that carries
them. Its obstacle queries come from its base
:class:`~elbowroom.scene.proximity.queries.ProximityQueries`.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from elbowroom.errors import InputError
from elbowroom.geometry.batch import inverse_lengths2
from elbowroom.geometry.cloud import DEFAULT_SPACING
from elbowroom.robot.parts import LinkCapsule
from elbowroom.scene.proximity.queries import ProximityQueries

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot

__all__ = ["ArmGeometry", "arm_geometry", "capsule_on_link"]


def capsule_on_link(robot: Robot, link: int | str, a: Any, b: Any, radius: float) -> LinkCapsule:
    """A :class:`~elbowroom.LinkCapsule` from a segment given in the *link* frame.

    ``a``, ``b`` (3,) [m] in the frame of ``link`` (index or name), ``radius`` [m] >= 0.
    """
    from elbowroom.geometry.shape import nonnegative, vec3

    li = robot.link_index(link)
    frame = robot.model.frames[robot.link_frame_ids[li]]
    pa = frame.placement.act(vec3(a, "capsule.a"))
    pb = frame.placement.act(vec3(b, "capsule.b"))
    return LinkCapsule(li, int(frame.parentJoint), pa, pb, nonnegative(radius, "capsule.radius"))


class ArmGeometry(ProximityQueries):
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
        self._joint_list = [int(j) for j in self.joint]
        self._ids = [(c, int(self.link[c]), int(self.joint[c])) for c in range(self.k)]
        self._inv_len2_list = self._inv_len2.tolist()
        self._radius_list = self.radius.tolist()
        self._ids_array = np.array(self._ids, dtype=np.intp).reshape(-1, 3)
        self._init_queries(compiled)
        self._joint_of_link = np.array(
            [robot.model.frames[f].parentJoint for f in robot.link_frame_ids], dtype=np.intp
        )
        # supports[j, v] = 1 when velocity index v moves joint j's frame.
        self._support = np.zeros((self.model.njoints, self.n))
        for j in range(self.model.njoints):
            for s in self.model.supports[j]:
                if s > 0:
                    jm = self.model.joints[s]
                    self._support[j, jm.idx_v : jm.idx_v + jm.nv] = 1.0

    # ------------------------------------------------ arrays for compiled kernels
    @property
    def ends_local(self) -> np.ndarray:
        """Homogeneous capsule ends in their joint frames (k, 4, 2) [m]: column 0 is
        ``a``, column 1 ``b`` (the kernels' layout; read-only by contract)."""
        return self._ends

    @property
    def inv_len2(self) -> np.ndarray:
        """``1 / |b - a|^2`` per capsule (k,) [1/m^2], 0 for a zero-length one."""
        return self._inv_len2

    @property
    def joint_support(self) -> np.ndarray:
        """``(njoints, n)``: 1 where velocity index ``v`` moves joint ``j``'s frame, else 0."""
        return self._support

    @property
    def capsule_ids(self) -> np.ndarray:
        """``[capsule, link, joint]`` per capsule (k, 3) ints."""
        return self._ids_array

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

    def _placements(self, oMi: Any) -> np.ndarray:
        """The capsules' joint placements (k, 4, 4) from ``oMi``, into a buffer of the geometry."""
        H = self._H
        # One conversion of the whole vector is cheaper than indexing it per capsule.
        placements = oMi.tolist() if hasattr(oMi, "tolist") else oMi
        for i, j in enumerate(self._joint_list):
            H[i] = placements[j].np
        return H

    def _ends_placed(self, oMi: Any) -> np.ndarray:
        """Homogeneous world ends (k, 4, 2) (columns a, b) from the joint placements ``oMi``."""
        E: np.ndarray = self._placements(oMi) @ self._ends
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
