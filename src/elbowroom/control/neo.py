"""The peer NEO (Haviland & Corke, IEEE RA-L 6(2), 2021) as a closed-loop controller.

NEO is a reactive velocity controller: each period it solves one quadratic
program over ``x = [q', delta]`` (joint velocities and a task slack, m = 6 for
a pose task, 3 for a position task)::

    min  ½ x^T Q x + c^T x,   Q = diag(λ_q I_n, (1/e) I_m),   c = [-λ_m J_m; 0]
    s.t. J q' + delta = v                                   (task, with slack)
         ±q'_i <= (|q_lim,i - q_i| - ρ_s) / (ρ_i - ρ_s)      (joint-limit dampers, a joint
                                                            within ρ_i of a limit)
         -n^T J_p(p) q' <= ξ (d - d_s)/(d_i - d_s) - n^T v_o  (collision dampers, one per
                                                            link shape and obstacle within d_i)
         -q'_max <= q' <= q'_max,  |delta| <= slack_max

``J_m`` is the manipulability Jacobian (the gradient of Yoshikawa's
``sqrt(det(J J^T))``; minimising ``-J_m^T q'`` raises manipulability), ``e`` the
summed absolute task error. The kinematics are Robotics Toolbox for Python's:
:func:`rtb_chain` builds the toolbox's model of the *same* elbowroom robot (from
its DH table, or from its URDF) and checks its forward kinematics against
``robot.fk``; each step reads the end-effector pose, the Jacobian ``J`` and the
Hessian (for ``J_m``) from it. The QP is solved by quadprog (Goldfarb–Idnani),
the solver the toolbox's NEO example names through ``qpsolvers``, called directly:
``qpsolvers``' conversion of the problem costs more than the solve.

What differs from the paper (so that NEO runs on elbowroom's cases, comparable
with the other controllers):

- the task velocity tracks elbowroom's reference, ``v = x_d' + K e``, ``K`` =
  ``options.gains.kp`` (the paper servos to a fixed goal, ``v = k e``);
- the slack weight ``1/e`` is capped at ``1/e_min``: a tracked reference keeps
  ``e`` near zero;
- the collision shapes are elbowroom's link capsules against the obstacles'
  own shapes, and the damper rows (distance, normal, point, its Jacobian) come
  from elbowroom's proximity (:meth:`~elbowroom.scene.proximity.ArmGeometry.pairs`,
  one row per capsule and obstacle) and Pinocchio's joint Jacobians: the
  toolbox's distance query needs its own collision meshes (and pybullet),
  which an elbowroom robot does not have;
- the joint-limit dampers are the toolbox's ``joint_velocity_damper`` formula,
  written vectorised over the joints (the toolbox's loop re-reads every link's
  limits per joint, a few milliseconds per call); the tests check it equal;
- the manipulability Jacobian is formed from the toolbox's ``J`` and Hessian
  (its ``jacobm`` recomputes both, and refuses a Hessian passed to it);
- an infeasible QP commands zero velocity for that period (counted in
  :attr:`NeoController.qp_failures`).

The distances default to the paper's (``di = 0.3 m``, ``ds = 0.05 m``, ``ξ = 1``,
``ρ_i = 0.9 rad``, ``ρ_s = 0.05 rad``, ``λ_q = 0.01``); ``elbowroom_distances=True``
takes ``di, ds`` from ``options.avoidance`` (``d_safe``, ``d_lim``) instead. There
is no emergency state: NEO has none. A capsule no joint moves (the base's) gets
no damper. Obstacles inside ``ds`` on opposite sides of a link make the dampers
contradict each other: the QP has no solution and the arm stops (NEO's own
behaviour there).

Rate: the step costs about twice :class:`~elbowroom.control.baselines.VelocityDamperQP`'s
(the toolbox's Python-level kinematics, forward kinematics, Jacobian and
Hessian, are about half of it): a median of 0.7-0.9 ms against 0.4 ms on a
loaded two-core machine, 7 joints and one to two spheres. That holds 1 kHz in
the median but not at the 99th percentile; a sweep that must keep the rate
sets ``control.period`` (``options.period``, e.g. 0.002 s), which NEO reads like
any controller.
"""

from __future__ import annotations

import io
import math
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from elbowroom.control.base import Command
from elbowroom.control.config import Avoidance, ControlOptions, Emergency
from elbowroom.control.kinematic import VelocityController, velocity_defaults
from elbowroom.control.redundancy import NO_OBSTACLES
from elbowroom.errors import InputError, MissingExtraError
from elbowroom.robot.model import Robot
from elbowroom.scene.obstacles import ObstacleSet, obstacle_set
from elbowroom.trajectory.base import Trajectory

__all__ = ["FK_TOLERANCE", "NeoController", "manipulability_jacobian", "rtb_chain"]

#: Largest difference [m, or rotation-matrix entry] between the toolbox's forward
#: kinematics and ``robot.fk`` accepted when the toolbox's model is built.
FK_TOLERANCE = 1e-9
_EMPTY = np.zeros(0)


def _import_peer() -> Any:
    """The ``roboticstoolbox`` module, or MissingExtraError (the ``peers`` extra)."""
    try:
        import roboticstoolbox as rtb
    except ImportError:
        raise MissingExtraError("roboticstoolbox-python", "peers") from None
    return rtb


def _dh_ets(rtb: Any, robot: Robot) -> Any:
    """The toolbox's DH robot of ``robot``'s DH table (base and tool included), as an ETS."""
    from spatialmath import SE3

    links = []
    for i, row in enumerate(robot.dh_rows):
        lo, hi = float(robot.q_min[i]), float(robot.q_max[i])
        qlim = [lo, hi] if math.isfinite(lo) and math.isfinite(hi) else None
        modified = robot.convention == "modified"
        if row.kind == "revolute":
            cls = rtb.RevoluteMDH if modified else rtb.RevoluteDH
            links.append(
                cls(d=row.d, a=row.a, alpha=row.alpha, offset=row.theta + row.offset, qlim=qlim)
            )
        else:
            cls = rtb.PrismaticMDH if modified else rtb.PrismaticDH
            links.append(
                cls(theta=row.theta, a=row.a, alpha=row.alpha, offset=row.d + row.offset, qlim=qlim)
            )
    dh = rtb.DHRobot(
        links,
        base=SE3(robot.base, check=False),
        tool=SE3(robot.tool, check=False),
        name=robot.name,
    )
    return dh.ets()


def _urdf_ets(rtb: Any, robot: Robot) -> Any:
    """The toolbox's model of ``robot.to_urdf()``: the chain to the end effector's link,
    then the fixed transform from that link to elbowroom's end-effector frame."""
    from roboticstoolbox.models.URDF.URDFRobot import URDF_file
    from spatialmath import SE3

    elinks, name, _ = URDF_file(io.StringIO(robot.to_urdf()))
    model = rtb.Robot(elinks, name=name)
    ee = robot.model.frames[robot.ee_frame_id]
    joint = ee.parentJoint
    body = [
        f
        for f in robot.model.frames
        if f.parentJoint == joint and f.type == pin.FrameType.BODY and f.name in model.link_dict
    ]
    if not body:
        raise InputError("robot", robot.name, "no URDF link carries the end-effector frame")
    link = body[0]
    tool = (link.placement.inverse() * ee.placement).homogeneous
    chain = model.ets(end=model.link_dict[link.name])
    return chain * rtb.ET.SE3(SE3(tool, check=False))


def rtb_chain(robot: Robot) -> Any:
    """Robotics Toolbox for Python's kinematic chain of ``robot`` (an ``ETS``).

    ``ets.eval(q)`` is the end-effector pose (4, 4) (base and tool included),
    ``ets.jacob0(q)`` its world-frame Jacobian (6, n). Built from the DH table when ``robot`` came from one, else
    from its URDF (``robot.to_urdf()``). Checked against ``robot.fk`` at the zero and
    three random configurations (:data:`FK_TOLERANCE`).

    Raises:
        MissingExtraError: roboticstoolbox-python is not installed (the ``peers`` extra).
        InputError: the toolbox's model does not reproduce ``robot.fk`` (its URDF import
            turns an unaligned joint axis into a rotated link frame, for one) or does
            not have ``robot.n`` joints.
    """
    rtb = _import_peer()
    if robot.convention in ("standard", "modified") and robot.dh_rows:
        ets = _dh_ets(rtb, robot)
    else:
        ets = _urdf_ets(rtb, robot)
    if ets.n != robot.n:
        raise InputError(
            "robot", robot.name, f"the toolbox's chain has {ets.n} joints, the robot {robot.n}"
        )
    rng = np.random.default_rng(0)
    for q in [np.zeros(robot.n), *(robot.random_configuration(rng) for _ in range(3))]:
        gap = float(np.max(np.abs(ets.eval(q) - robot.fk(q))))
        if not gap <= FK_TOLERANCE:
            raise InputError(
                "robot",
                robot.name,
                f"Robotics Toolbox's model differs from robot.fk by {gap:.3g} at q = {q.tolist()}",
            )
    return ets


def manipulability_jacobian(J: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Gradient (n,) of ``m = sqrt(det(J J^T))`` from ``J`` (m, n) and the toolbox's
    Hessian ``H`` (n, m, n) (``H[i]`` = dJ/dq_i): ``dm/dq_i = m tr((J J^T)^-1 J H_i^T)``.
    Zero at a singularity."""
    JJ = J @ J.T
    det = float(np.linalg.det(JJ))
    if not det > 1e-300:
        return np.zeros(J.shape[1])
    K = np.linalg.solve(JJ, J)  # (J J^T)^-1 J, (m, n)
    out: np.ndarray = math.sqrt(det) * (H.reshape(H.shape[0], -1) @ K.ravel())
    return out


class NeoController(VelocityController):
    """NEO's QP each period on the toolbox's kinematics of ``robot`` (see the module docstring).

    Args:
        robot, reference, options: as :class:`~elbowroom.control.kinematic.VelocityController`;
            ``options.gains.kp`` is the task gain ``K`` [1/s]; the emergency state is off.
        lambda_q: weight of the joint velocities in the cost.
        lambda_m: weight of the manipulability term (0 drops it; the paper: 1).
        di, ds: influence and stopping distances [m] of the collision dampers.
        xi: gain of the collision dampers [1/s per unit of margin].
        pi, ps: influence and stopping angles [rad] (or [m], prismatic) of the joint-limit
            dampers; ``joint_gain``: their gain.
        e_min: floor of the task error in the slack weight ``1/e``.
        slack_max: bound of each slack component.
        elbowroom_distances: take ``di, ds`` from ``options.avoidance`` (``d_safe``,
            ``d_lim``) instead of the two arguments.

    Raises:
        MissingExtraError: roboticstoolbox-python is not installed (the ``peers`` extra).
    """

    mode = "velocity"

    def __init__(
        self,
        robot: Robot,
        reference: Trajectory,
        options: ControlOptions | None = None,
        *,
        lambda_q: float = 0.01,
        lambda_m: float = 1.0,
        di: float = 0.3,
        ds: float = 0.05,
        xi: float = 1.0,
        pi: float = 0.9,
        ps: float = 0.05,
        joint_gain: float = 1.0,
        e_min: float = 1e-3,
        slack_max: float = 10.0,
        elbowroom_distances: bool = False,
    ) -> None:
        import quadprog

        _import_peer()
        opts = options or velocity_defaults()
        opts = replace(
            opts,
            emergency=Emergency(enabled=False),
            avoidance=replace(opts.avoidance, enabled=True)
            if isinstance(opts.avoidance, Avoidance)
            else opts.avoidance,
        )
        super().__init__(robot, reference, opts)
        if elbowroom_distances:
            di, ds = opts.avoidance.d_safe, opts.avoidance.d_lim
        for name, val in (
            ("xi", xi),
            ("lambda_q", lambda_q),
            ("di", di),
            ("pi", pi),
            ("joint_gain", joint_gain),
            ("e_min", e_min),
            ("slack_max", slack_max),
        ):
            if not (math.isfinite(val) and val > 0):
                raise InputError(name, val, "must be > 0")
        for name, val in (("lambda_m", lambda_m), ("ds", ds), ("ps", ps)):
            if not (math.isfinite(val) and val >= 0):
                raise InputError(name, val, "must be >= 0")
        if not ds < di:
            raise InputError("ds", ds, f"must be < di = {di} [m]")
        if not ps < pi:
            raise InputError("ps", ps, f"must be < pi = {pi}")
        self.lambda_q, self.lambda_m = float(lambda_q), float(lambda_m)
        self.di, self.ds, self.xi = float(di), float(ds), float(xi)
        self.pi, self.ps, self.joint_gain = float(pi), float(ps), float(joint_gain)
        self.e_min, self.slack_max = float(e_min), float(slack_max)
        #: Robotics Toolbox's kinematic chain of ``robot`` (:func:`rtb_chain`).
        self.ets = rtb_chain(robot)
        self._solve = quadprog.solve_qp
        n, m = self.n, self.m
        lim = np.where(np.isfinite(robot.dq_max), robot.dq_max, 1e6)
        self._ub = np.concatenate([lim, np.full(m, self.slack_max)])
        self._lb = -self._ub
        eye = np.eye(n + m)
        self._box = np.concatenate([eye, -eye])  # x >= lb, -x >= -ub
        self._box_b = np.concatenate([self._lb, -self._ub])
        self._q_lo = np.where(np.isfinite(robot.q_min), robot.q_min, -1e300)
        self._q_hi = np.where(np.isfinite(robot.q_max), robot.q_max, 1e300)
        self._A = np.zeros((m, n + m))
        self._A[:, n:] = np.eye(m)
        self._cost = np.zeros(n + m)
        self._Q = np.zeros((n + m, n + m))
        self._Q[:n, :n] = self.lambda_q * np.eye(n)
        #: QPs without a solution since construction (each commanded zero velocity).
        self.qp_failures = 0

    # --------------------------------------------------------------- the terms
    def _pose_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(T_ee, J (6, n), H (n, 6, n))`` from the toolbox's chain at ``q``."""
        ets = self.ets
        J = ets.jacob0(q)
        return ets.eval(q), J, ets.hessian0(q, J0=J)

    def joint_dampers(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A (k, n), b (k,))``: ``A q' <= b`` for the joints within ``pi`` of a limit
        (the toolbox's ``joint_velocity_damper``; a joint near both keeps the upper one)."""
        n, span = self.n, self.pi - self.ps
        low = q - self._q_lo
        high = self._q_hi - q
        if min(low.min(), high.min()) > self.pi:
            return np.zeros((0, n)), _EMPTY
        sign = np.where(high <= self.pi, 1.0, np.where(low <= self.pi, -1.0, 0.0))
        rows = np.flatnonzero(sign)
        if rows.size == 0:
            return np.zeros((0, n)), _EMPTY
        margin = np.where(sign > 0, high, low)[rows]
        A = np.zeros((rows.size, n))
        A[np.arange(rows.size), rows] = sign[rows]
        return A, self.joint_gain * (margin - self.ps) / span

    def pair_table(
        self, t: float, q: np.ndarray, obs: ObstacleSet
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(d, p, n)`` of every (capsule, obstacle) pair at ``q`` and ``t``: signed distance
        (k, m) [m], closest arm point (k, m, 3) and normal from the obstacle toward the arm
        (k, m, 3), world frame. Spheres in closed form (point to segment); any other shape
        through :meth:`~elbowroom.scene.proximity.ProximityQueries.pairs`."""
        geo = self.geometry
        if len(obs) and obs.spheres.size == len(obs):
            A, B, R = geo.capsules_world(q)
            off, _ = obs.offsets(t)
            C = obs.sphere_center + off[obs.spheres]
            AB = B - A
            AC = C[None, :, :] - A[:, None, :]
            s = np.clip((AC * AB[:, None, :]).sum(axis=2) * geo.inv_len2[:, None], 0.0, 1.0)
            D = AC - s[:, :, None] * AB[:, None, :]  # arm axis point -> sphere centre
            L = np.sqrt((D * D).sum(axis=2))
            U = D / np.where(L > 0.0, L, 1.0)[:, :, None]
            d = L - R[:, None] - obs.sphere_radius[None, :]
            P = C[None] - D + R[:, None, None] * U
            order = obs.spheres
            if order.size and np.any(order != np.arange(order.size)):  # back to obstacle order
                inv = np.argsort(order)
                d, P, U = d[:, inv], P[:, inv], U[:, inv]
            return d, P, -U
        table = geo.pairs(q, obs, t)
        return table.distance, table.point_arm, table.normal

    def collision_dampers(
        self, t: float, q: np.ndarray, obstacles: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A (k, n), b (k,), d_j)``: one damper per (capsule, obstacle) pair within ``di``,
        and each obstacle's distance to the arm (for the log). Reads ``data.J`` at ``q``."""
        obs = obstacle_set(obstacles)
        geo = self.geometry
        dist, points, normals = self.pair_table(t, q, obs)
        closest = dist.min(axis=0) if dist.shape[0] else np.full(len(obs), np.inf)
        near = np.argwhere(np.isfinite(dist) & (dist < self.di))
        if near.size == 0:
            return np.zeros((0, self.n)), _EMPTY, closest
        _, vel = obs.offsets(t)
        c, j = near[:, 0], near[:, 1]
        P, N = points[c, j], normals[c, j]
        J = self._data.J
        # n^T J_p(p) = n^T J_v + (p x n)^T J_w over the joints that move the capsule.
        PxN = np.empty_like(P)
        PxN[:, 0] = P[:, 1] * N[:, 2] - P[:, 2] * N[:, 1]
        PxN[:, 1] = P[:, 2] * N[:, 0] - P[:, 0] * N[:, 2]
        PxN[:, 2] = P[:, 0] * N[:, 1] - P[:, 1] * N[:, 0]
        J_o = (N @ J[:3] + PxN @ J[3:]) * geo.joint_support[geo.joint[c]]
        b = self.xi * (dist[c, j] - self.ds) / (self.di - self.ds) - np.sum(vel[j] * N, axis=1)
        # A capsule no joint moves (the base's) has no damper: the arm cannot act on it
        # (the toolbox's NEO starts its dampers at the first moving link).
        movable = np.abs(J_o).sum(axis=1) > 1e-12
        if not movable.all():
            J_o, b = J_o[movable], b[movable]
        return -J_o, b, closest

    # --------------------------------------------------------------- the step
    def step(self, t: float, q: Any, dq: Any, obstacles: Any = NO_OBSTACLES) -> Command:
        q, dq, valid = self._check_state(t, q, dq)
        if not valid:
            return self._hold(q)
        self._q_valid = q
        if self._q_cmd is None:
            self._q_cmd = q.copy()
        pose_d, vel_d, _ = self._next_reference(q)
        T, J6, H6 = self._pose_jacobian(q)
        rows, n, m = self.rows, self.n, self.m
        err = self.task_error(pose_d, T)
        J, H = J6[rows], H6[:, rows]
        v = vel_d[rows] + self.kp * err[rows]
        e = max(float(np.sum(np.abs(err[rows]))), self.e_min)
        Q = self._Q
        Q[n:, n:] = np.eye(m) / e
        cost = self._cost
        cost[:n] = -self.lambda_m * manipulability_jacobian(J, H) if self.lambda_m else 0.0
        A_eq = self._A
        A_eq[:, :n] = J
        pin.computeJointJacobians(self._model, self._data, q)  # dampers' Jacobians, psi
        A_j, b_j = self.joint_dampers(q)
        G, h = [A_j], [b_j]
        distances = _EMPTY
        if obstacles is not None and not (isinstance(obstacles, (tuple, list)) and not obstacles):
            A_c, b_c, distances = self.collision_dampers(t, q, obstacles)
            G.append(A_c)
            h.append(b_c)
        # quadprog's form: min ½ x^T Q x - a^T x  s.t.  C^T x >= b, the first m equalities:
        # [J I] x = v;  -A q' >= -b per damper;  lb <= x <= ub.
        Gq = np.concatenate(G)
        k = Gq.shape[0]
        C = np.zeros((m + k + 2 * (n + m), n + m))
        C[:m] = A_eq
        C[m : m + k, :n] = -Gq
        C[m + k :] = self._box
        b = np.concatenate([v, -np.concatenate(h), self._box_b])
        try:
            x: np.ndarray | None = self._solve(Q, -cost, C.T, b, m)[0]
        except ValueError:  # quadprog: "constraints are inconsistent, no solution"
            x = None
        if x is None:  # infeasible: stop this period
            self.qp_failures += 1
            dq_cmd = np.zeros(n)
        else:
            dq_cmd = np.clip(x[:n], self._lb[:n], self._ub[:n])
        at_limit = bool(A_j.shape[0] and np.any(A_j @ dq_cmd >= b_j - 1e-9))
        psi, _ = self.arm_angle(q) if self._srs is not None else (math.nan, None)
        zero = np.zeros(self.r)
        info = self._info(
            pose_d,
            T,
            err,
            distances,
            np.zeros(distances.shape),
            zero,
            zero,
            psi,
            False,
            None,
            at_limit,
        )
        return self._command(dq_cmd, info)
