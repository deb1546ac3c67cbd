"""Inverse-dynamics controller with a Cartesian inner loop and null-space self-motion (SPEC §3–6).

Per period, from the measured ``q``, ``q'`` and the reference ``x_d, x_d', x_d''``
(through the trajectory's speed override):

    x''*  = x_d'' + K_D (x_d' - x') + K_P e,    e = [p_d - p; log(R_d R^T)]
    q''   = J^+ (x''* - h) + N^T lambda,          h = J' q'
    lambda = M_N^-1 (f_N - D_N x_N' - K_N x_N) - N' q',   f_N = N tau_v,  x_N' = N q'
    tau   = M q'' + C q' + G + d(q')  (+ tau_v in emergency)  - J^T f

with ``tau_v = sum_j J_p(p_j)^T f_v(d_j) n_j`` the virtual repulsive torque. The
self-motion term leaves the task acceleration untouched: ``J N^T = 0``, so
``J q'' + h = x''*`` exactly (away from singularities, where ``J^+`` is damped).
Torque is clipped to the robot's limits (flagged). A state with NaN or inf
gets a safe command — gravity of the last valid configuration minus damping —
and is flagged; NaN never reaches the command.

The controller is composed of small terms, each with one contract:
:class:`~elbowroom.control.nullspace.NullSpace`,
:class:`~elbowroom.control.selfmotion.SelfMotionFilter`,
:class:`~elbowroom.control.emergency.EmergencyState`, the repulsive law and
the arm geometry.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from elbowroom.control.base import Command, Controller, Status, StepInfo
from elbowroom.control.config import ControlOptions
from elbowroom.control.emergency import EmergencyState
from elbowroom.control.nullspace import NullSpace
from elbowroom.control.potential import RepulsiveLaw
from elbowroom.control.selfmotion import SelfMotionFilter
from elbowroom.errors import InputError
from elbowroom.robot.model import Robot
from elbowroom.trajectory.base import Trajectory
from elbowroom.trajectory.override import SpeedOverride

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_NO_OBSTACLES: tuple[()] = ()


def _psi_from_points(S: np.ndarray, E: np.ndarray, W: np.ndarray) -> float:
    from elbowroom.robot.armangle import arm_angle_from_points

    return arm_angle_from_points(S, E, W)


class InverseDynamicsController(Controller):
    """The seed's controller (torque level).

    Args:
        robot: the model (also the arm's collision capsules).
        reference: an end-effector trajectory (``space == "pose"``), e.g. from
            :func:`~elbowroom.plan_line` or :func:`~elbowroom.trajectory.plan_entries`.
        options: :class:`~elbowroom.control.config.ControlOptions` (period, task,
            gains, avoidance, emergency, damping of the pseudo-inverse).
    """

    mode = "torque"
    #: repulsion acts through the null space (False in the no-avoidance baseline)
    uses_repulsion = True

    def __init__(
        self, robot: Robot, reference: Trajectory, options: ControlOptions | None = None
    ) -> None:
        from elbowroom.proximity import arm_geometry

        opts = options or ControlOptions()
        if reference.space != "pose":
            raise InputError(
                "reference",
                reference.space,
                "must be an end-effector (pose) trajectory; map a joint "
                "trajectory with TaskFromJoint",
            )
        self.robot = robot
        self.reference = reference
        self.options = opts
        self.period = opts.period
        self.task = opts.task or robot.task
        self.rows = slice(0, 6) if self.task == "pose" else slice(0, 3)
        self.m = 6 if self.task == "pose" else 3
        self.n = robot.n
        self.nullspace = NullSpace(self.m, self.n, opts.damping_threshold, opts.damping_max)
        self.r = self.nullspace.r
        self.kp, self.kd = opts.gains.matrices(self.m)
        self.selfmotion = SelfMotionFilter(opts.avoidance, self.r)
        av = opts.avoidance
        self.law = RepulsiveLaw(d_safe=av.d_safe, d_lim=av.d_lim, K=av.K, f_max=av.f_max)
        self.override = SpeedOverride(reference, ramp_time=opts.emergency.stop_time)
        self.emergency = EmergencyState(opts.emergency, av.d_lim, self.override)
        self.geometry = arm_geometry(robot)
        self._model = robot.model
        self._data = robot.model.createData()
        self._ee = robot._ee
        self._srs = robot._srs_frames
        self._tau_max = np.where(np.isfinite(robot.tau_max), robot.tau_max, np.inf)
        self._lower = np.tril_indices(self.n, -1)
        self._zero = np.zeros(self.n)
        self.reset(None)

    # ---------------------------------------------------------------- lifecycle
    def reset(self, q0: Any = None) -> None:
        """Start a run: reference at its start, filters at rest, emergency cleared."""
        self.override.reset()
        self.emergency.reset()
        self.nullspace.reset()
        self.selfmotion.reset()
        self._k = 0
        self._q_valid = None if q0 is None else self.robot.check_q(q0, "q0").copy()

    @property
    def finished(self) -> bool:
        return self.override.finished and not self.emergency.active

    # --------------------------------------------------------------------- step
    def step(self, t: float, q: Any, dq: Any, obstacles: Any = _NO_OBSTACLES) -> Command:
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        if q.shape != (self.n,) or dq.shape != (self.n,):
            raise InputError("q, dq", (q.shape, dq.shape), f"expected shapes ({self.n},)")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            return self._safe_hold(q, dq)
        self._q_valid = q.copy()
        dt = self.period
        ref = self.override.reference() if self._k == 0 else self.override.advance(dt)
        self._k += 1
        model, data = self._model, self._data

        # Model terms in one pass: M (upper triangle), C q' + G, joint Jacobians, placements.
        pin.computeAllTerms(model, data, q, dq)
        T = pin.updateFramePlacement(model, data, self._ee)
        J6 = pin.getFrameJacobian(model, data, self._ee, _LWA)
        pin.forwardKinematics(model, data, q, dq, self._zero)
        drift = pin.getFrameClassicalAcceleration(model, data, self._ee, _LWA).vector
        M = data.M
        M[self._lower] = M.T[self._lower]
        eta = (
            data.nle
            + self.robot.viscous * dq
            + self.robot.coulomb * np.tanh(dq / self.robot.coulomb_eps)
        )

        # Cartesian inner loop.
        rows = self.rows
        p, R = T.translation, T.rotation
        pose_d, vel_d, acc_d = ref
        err = np.empty(6)
        err[:3] = pose_d[:3, 3] - p
        err[3:] = pin.log3(pose_d[:3, :3] @ R.T)
        J = J6[rows]
        xdot = J @ dq
        gain = self.emergency.gain
        a_star = acc_d[rows] + gain * (self.kd * (vel_d[rows] - xdot) + self.kp * err[rows])

        # Null space (sign fixed by the arm angle at the first step for SRS arms).
        orient = None
        psi = math.nan
        if self._srs is not None:
            S, E, W = (data.oMf[f].translation for f in self._update_srs(model, data))
            psi = _psi_from_points(S, E, W)
            if self._k == 1:
                orient = self.robot.arm_angle_jacobian(q)
        self.nullspace.update(J, dt, orient)
        N = self.nullspace.N
        dx_N = N @ dq
        h_N = self.nullspace.N_dot @ dq

        # Repulsion.
        tau_v, distances, forces = self._repulsion(t, q, obstacles)
        f_N = N @ tau_v if self.uses_repulsion else np.zeros(self.r)
        d_min = float(distances.min()) if distances.size else math.inf
        self.emergency.update(d_min, dt)

        lam = self.selfmotion.acceleration(f_N, dx_N, h_N, dt)
        ddq = self.nullspace.pinv @ (a_star - drift[rows]) + N.T @ lam
        tau = M @ ddq + eta
        if self.emergency.active and self.options.emergency.joint_space_repulsion:
            tau += tau_v
        saturated = False
        if self.options.saturate:
            clipped = np.clip(tau, -self._tau_max, self._tau_max)
            saturated = bool(np.any(clipped != tau))
            tau = clipped
        status = (
            Status.EMERGENCY
            if self.emergency.active
            else Status.FINISHED
            if self.override.finished
            else Status.TRACKING
        )
        info = StepInfo(
            status=status,
            distances=distances,
            forces=forces,
            f_N=f_N,
            dx_N=dx_N,
            psi=psi,
            emergency=self.emergency.active,
            saturated=saturated,
            invalid_state=False,
            speed=self.override.sigma,
            tau=self.override.tau,
            x_d=pose_d,
            x=T.homogeneous,
            ee_error=float(np.linalg.norm(err[:3])),
        )
        return Command(tau=tau, dq_cmd=None, q_cmd=None, info=info)

    # ------------------------------------------------------------------ helpers
    def _update_srs(self, model: pin.Model, data: pin.Data) -> tuple[int, int, int]:
        assert self._srs is not None
        for f in self._srs:
            pin.updateFramePlacement(model, data, f)
        return self._srs

    def _repulsion(
        self, t: float, q: np.ndarray, obstacles: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(tau_v (n,), d_j (k,), f_v(d_j) (k,))``."""
        if obstacles is None or (isinstance(obstacles, (tuple, list)) and not obstacles):
            return self._zero.copy(), np.zeros(0), np.zeros(0)
        prox = self.geometry.query(q, obstacles, t)
        d = prox.distance
        f = self.law.force(d) if d.size else np.zeros(0)
        if not self.options.avoidance.enabled or not np.any(f > 0.0):
            return self._zero.copy(), d, (f if self.options.avoidance.enabled else np.zeros_like(d))
        act = f > 0.0
        F = prox.normal[act] * f[act, None]
        tau_v = self.geometry.joint_torque(q, prox.point_arm[act], prox.capsule[act], F)
        return tau_v, d, f

    def _safe_hold(self, q: np.ndarray, dq: np.ndarray) -> Command:
        """Gravity at the last valid configuration minus damping on the finite velocities."""
        q_ok = self._q_valid if self._q_valid is not None else np.zeros(self.n)
        dq_ok = np.where(np.isfinite(dq), dq, 0.0) if dq.shape == (self.n,) else self._zero
        tau = self.robot.gravity(q_ok) - self.options.hold_damping * dq_ok
        tau = np.clip(tau, -self._tau_max, self._tau_max)
        eye = np.eye(4)
        info = StepInfo(
            status=Status.INVALID_STATE,
            distances=np.zeros(0),
            forces=np.zeros(0),
            f_N=np.zeros(self.r),
            dx_N=np.zeros(self.r),
            psi=math.nan,
            emergency=self.emergency.active,
            saturated=False,
            invalid_state=True,
            speed=self.override.sigma,
            tau=self.override.tau,
            x_d=eye,
            x=eye,
            ee_error=math.nan,
        )
        return Command(tau=tau, dq_cmd=None, q_cmd=None, info=info)
