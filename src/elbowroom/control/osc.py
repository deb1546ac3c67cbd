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

from elbowroom.control.base import Command, Controller, Status, StepInfo, step_info, torque_command
from elbowroom.control.compiled import (
    acceleration_kernel,
    null_acceleration_kernel,
    proximity_repulsion_kernel,
    repulsion_kernel,
)
from elbowroom.control.config import ControlOptions
from elbowroom.control.disturbance import MomentumObserver
from elbowroom.control.emergency import EmergencyState
from elbowroom.control.fused import FusedStep
from elbowroom.control.jointlimits import JointLimitTerm
from elbowroom.control.nullspace import NullSpace
from elbowroom.control.potential import RepulsiveLaw
from elbowroom.control.selfmotion import SelfMotionFilter
from elbowroom.control.ssm import CLEAR, ResumeCheck, rows_of, scan_kernel
from elbowroom.errors import InputError
from elbowroom.jit import numba_enabled as compiled_enabled
from elbowroom.robot.armangle import arm_angle_from_points
from elbowroom.robot.model import Robot
from elbowroom.scene.proximity import ArmProximity
from elbowroom.trajectory.base import Trajectory
from elbowroom.trajectory.override import SpeedOverride

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_NO_OBSTACLES: tuple[()] = ()
_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False
_NO_UL = np.zeros((0, 2))
_tuple_new = tuple.__new__
#: A measured joint speed beyond this many times its ``dq_max`` is not a state the arm
#: can be in (a sensor or driver fault): the step sends the safe command, flagged.
INVALID_SPEED_FACTOR = 10.0


def _least(distances: np.ndarray) -> float:
    """``min_j d_j`` [m] (``inf`` for none), as floats: cheaper than ``ndarray.min`` here.

    Distances are never NaN (an unseen obstacle is ``inf``).
    """
    return min(distances.tolist()) if distances.size else math.inf


class RedundancyController(Controller):
    """What every controller here shares: the reference through its speed override,
    the null space, the self-motion filter, the repulsion and the emergency state.

    Subclasses write :meth:`step`. Args:
        robot: the model (also the arm's collision capsules).
        reference: an end-effector trajectory (``space == "pose"``), e.g. from
            :func:`~elbowroom.plan_line` or :func:`~elbowroom.trajectory.plan_entries`.
        options: :class:`~elbowroom.control.config.ControlOptions` (period, task,
            gains, avoidance, emergency, damping of the pseudo-inverse).
    """

    mode = "torque"
    #: the repulsive law acts (False in the no-avoidance baseline)
    uses_repulsion = True

    def __init__(
        self, robot: Robot, reference: Trajectory, options: ControlOptions | None = None
    ) -> None:
        from elbowroom.scene.proximity import arm_geometry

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
        self.repulsion_on = bool(av.enabled and self.uses_repulsion)
        self.override = SpeedOverride(reference, ramp_time=opts.emergency.stop_time)
        self.emergency = EmergencyState(opts.emergency, av.d_lim, self.override)
        self.geometry = arm_geometry(robot)
        self._repulse = repulsion_kernel() if compiled_enabled() else None
        self._query_repulse = proximity_repulsion_kernel() if compiled_enabled() else None
        self._law = np.array([self.law.K, self.law.f_max, self.law.d_safe, self.law.d_lim])
        self._model = robot.model
        self._data = robot.model.createData()
        self._ee = robot._ee
        self._srs = robot._srs_frames
        self._tau_max = np.where(np.isfinite(robot.tau_max), robot.tau_max, np.inf)
        self._tau_max_list: list[float] = self._tau_max.tolist()
        finite = np.isfinite(robot.dq_max)
        self._dq_max_list: list[float] | None = (
            np.where(finite, robot.dq_max, np.inf).tolist() if finite.any() else None
        )
        # Beyond these joint speeds the measured state is not physical (INVALID_SPEED_FACTOR).
        self._dq_absurd: list[float] | None = (
            (INVALID_SPEED_FACTOR * np.where(finite, robot.dq_max, np.inf)).tolist()
            if finite.any()
            else None
        )
        em = opts.emergency
        self._ssm = bool(em.ssm and em.enabled)
        self._scan: Any = scan_kernel()
        # [d_lim, t_react + t_stop, margin, hysteresis, closing_tolerance] (t_react per step)
        self._ssm_prm = np.array(
            [av.d_lim, self.period + em.stop_time, em.margin, em.hysteresis, em.closing_tolerance]
        )
        self._ssm_t_total = self.period + em.stop_time
        self._support = self.geometry._support
        self._unc: tuple[Any, np.ndarray, np.ndarray] = (None, np.zeros(0), np.zeros(0))
        self._resume = ResumeCheck(self, em.resume_horizon)
        self._resume_args: tuple[Any, ...] = ()
        self._stale = False
        # The safe hold damps at most this speed (an impossible reading is not acted on).
        self._dq_hold = np.where(finite, INVALID_SPEED_FACTOR * robot.dq_max, 1e3)
        self._ql: list[float] = []  # this step's q as floats (set by _check_state)
        self._dq_absurd_min = min(self._dq_absurd) if self._dq_absurd is not None else math.inf
        self.joint_limits = JointLimitTerm(robot, opts.joint_limits, self.period)
        self._jl: JointLimitTerm | None = self.joint_limits if self.joint_limits.active else None
        self._zero = np.zeros(self.n)
        self._err = np.empty(6)
        self._friction = bool(np.any(robot.viscous) or np.any(robot.coulomb))
        self._last_proximity: Any = None
        self._last_rows: Any = None  # (t, F, I) of a fused step, made an ArmProximity on demand
        # The momentum disturbance observer (control/disturbance.py): torque level, when enabled.
        self.observer: MomentumObserver | None = (
            MomentumObserver(robot, opts.observer, self.period)
            if opts.observer.enabled and self.mode == "torque"
            else None
        )
        self.reset(None)

    # ---------------------------------------------------------------- lifecycle
    def reset(self, q0: Any = None) -> None:
        """Start a run: reference at its start, filters at rest, emergency cleared."""
        self.override.reset()
        self.emergency.reset()
        self.nullspace.reset()
        self.selfmotion.reset()
        if self.observer is not None:
            self.observer.reset()
        self._resume.reset()
        self._stale = False
        self._rejoin: tuple[int, np.ndarray] | None = None
        self._err_last: np.ndarray | None = None
        self._k = 0
        self._q_valid = None if q0 is None else self.robot.check_q(q0, "q0").copy()

    @property
    def last_proximity(self) -> Any:
        """The last step's obstacle query (an :class:`~elbowroom.scene.proximity.ArmProximity`),
        None without obstacles."""
        rows = self._last_rows
        if rows is not None:
            t, F, I = rows
            self._last_proximity = _tuple_new(
                ArmProximity,
                (
                    t,
                    F[:, 0],
                    F[:, 1:4],
                    F[:, 4:7],
                    F[:, 7:10],
                    I[:, 1],
                    I[:, 0],
                    I[:, 2],
                    F[:, 10:13],
                ),
            )
            self._last_rows = None
        return self._last_proximity

    @last_proximity.setter
    def last_proximity(self, value: Any) -> None:
        self._last_proximity = value
        self._last_rows = None

    @property
    def finished(self) -> bool:
        return self.override.finished and not self.emergency.active

    # ------------------------------------------------------------------ shared
    def _check_state(self, q: Any, dq: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(q, dq, valid)``: arrays of the right shape; valid False on NaN or inf."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        if q.shape != (self.n,) or dq.shape != (self.n,):
            raise InputError("q, dq", (q.shape, dq.shape), f"expected shapes ({self.n},)")
        # NaN or inf anywhere makes the sum non-finite (summed as floats: cheaper than
        # numpy's reductions on 7 numbers).
        dql = dq.tolist()
        ql = self._ql = q.tolist()  # the joint-limit terms read it again
        if not math.isfinite(sum(ql) + sum(dql)):
            return q, dq, False
        absurd = self._dq_absurd
        lim = self._dq_absurd_min
        if absurd is None or (max(dql) <= lim and min(dql) >= -lim):
            return q, dq, True
        return q, dq, not self._exceeds(dql, absurd)

    def _next_reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference for this period (its start at the first step), blended back onto
        the path after an emergency (:meth:`_rejoined`)."""
        ref = self.override.reference() if self._k == 0 else self.override.advance(self.period)
        self._k += 1
        return ref if self._rejoin is None else self._rejoined(ref)

    def _rejoined(
        self, ref: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``ref`` offset by ``o(t) = (1 - b(s)) e_0``, ``s = (t - t_0) / T_rejoin``, ``b`` the
        quintic ``10 s^3 - 15 s^4 + 6 s^5``: at the emergency's end (``t_0``, task error
        ``e_0 = [p_d - p; log(R_d R^T)]``) the offset reference is the arm's own pose,
        ``T_rejoin`` later it is the path again, with the offset's velocity and
        acceleration subtracted so the reference stays smooth."""
        assert self._rejoin is not None
        k0, e0 = self._rejoin
        T = self.options.emergency.rejoin_time
        s = (self._k - k0) * self.period / T
        if s >= 1.0:
            self._rejoin = None
            return ref
        pose_d, vel_d, acc_d = ref
        s2 = s * s
        b = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
        db = 30.0 * s2 * (1.0 - 2.0 * s + s2) / T
        ddb = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (T * T)
        o = (1.0 - b) * e0
        pose = pose_d.copy()
        pose[:3, 3] -= o[:3]
        pose[:3, :3] = pin.exp3(-o[3:]) @ pose_d[:3, :3]
        return pose, vel_d + db * e0, acc_d + ddb * e0

    def _kinematics(
        self, q: np.ndarray, dq: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(T_ee (4, 4), J (m, n), h (m,) or None)``: one kinematics pass for the step.

        Joint placements stay in ``data.oMi`` (the obstacle query reads them) and joint
        Jacobians in ``data.J`` (the repulsion maps forces with them).
        """
        model, data = self._model, self._data
        drift = None
        if dq is not None:
            pin.forwardKinematics(model, data, q, dq, self._zero)
            pin.computeJointJacobians(model, data)  # from the placements just computed
            drift = pin.getFrameClassicalAcceleration(model, data, self._ee, _LWA).vector
            if self.m != 6:
                drift = drift[self.rows]
        else:
            pin.computeJointJacobians(model, data, q)
        T = pin.updateFramePlacement(model, data, self._ee).homogeneous
        J = pin.getFrameJacobian(model, data, self._ee, _LWA)
        return T, (J if self.m == 6 else J[self.rows]), drift

    def _task_error(self, pose_d: np.ndarray, T: np.ndarray) -> np.ndarray:
        """``[p_d - p; log(R_d R^T)]`` (6,), world frame (a view reused every step)."""
        err = self._err
        err[:3] = pose_d[:3, 3] - T[:3, 3]
        err[3:] = pin.log3(pose_d[:3, :3] @ T[:3, :3].T)
        return err

    def _arm_angle(self, q: np.ndarray) -> tuple[float, np.ndarray | None]:
        """``(psi, orient)``: the arm angle, and ``J_psi`` at the first step (null-space sign)."""
        if self._srs is None:
            return math.nan, None
        model, data = self._model, self._data
        fs, fe, fw = self._srs
        psi = arm_angle_from_points(
            pin.updateFramePlacement(model, data, fs).translation,
            pin.updateFramePlacement(model, data, fe).translation,
            pin.updateFramePlacement(model, data, fw).translation,
        )
        return psi, (self.robot.arm_angle_jacobian(q) if self._k == 1 else None)

    def _status(self) -> Status:
        if self.emergency.active:
            return Status.EMERGENCY
        return Status.FINISHED if self.override.finished else Status.TRACKING

    def _info(
        self,
        ref_pose: np.ndarray,
        T: np.ndarray,
        err: np.ndarray,
        distances: np.ndarray,
        forces: np.ndarray,
        f_N: np.ndarray,
        dx_N: np.ndarray,
        psi: float,
        saturated: bool,
        ee_error: float | None = None,
        at_joint_limit: bool = False,
    ) -> StepInfo:
        return step_info(
            status=self._status(),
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
            x_d=ref_pose,
            x=T,
            ee_error=math.sqrt(float(err[:3] @ err[:3])) if ee_error is None else ee_error,
            at_joint_limit=at_joint_limit,
            stale_sensing=self._stale,
        )

    # ------------------------------------------------------------------ helpers
    def _repulsion(
        self, t: float, q: np.ndarray, obstacles: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(tau_v (n,), d_j (k,), f_v(d_j) (k,))``, ``tau_v = sum_j J_p(p_j)^T f_v(d_j) n_j``.

        Reads this step's kinematics (call :meth:`_kinematics` at ``q`` first): the
        joint placements for the obstacle query and the joint Jacobians (``data.J``,
        world frame): a force ``F`` at world point ``p`` is the wrench ``[F; p x F]``,
        which maps to ``J^T [F; p x F]`` over the joints that move the point's link.
        """
        if obstacles is None or (isinstance(obstacles, (tuple, list)) and not obstacles):
            self.last_proximity = None
            return self._zero.copy(), _EMPTY, _EMPTY
        if self._query_repulse is not None and self.repulsion_on:
            fused = self.geometry.query_repulse(
                self._data.oMi, obstacles, t, self._query_repulse, self._data.J, self._law
            )
            if fused is not None:  # the compiled query and loop below, in one call
                self.last_proximity = fused[0]
                return fused[1], fused[0].distance, fused[2]
        prox = self.geometry.query_placements(self._data.oMi, obstacles, t)
        self.last_proximity = prox
        d = prox.distance
        dl = d.tolist()
        if not self.repulsion_on:
            return self._zero.copy(), d, np.zeros(len(dl))
        law = self.law
        if self._repulse is not None:  # the compiled loop below (control/compiled.py)
            tau_c, forces_c = np.empty(self.n), np.empty(len(dl))
            self._repulse(
                d,
                prox.normal,
                prox.point_arm,
                prox.joint,
                self._data.J,
                self.geometry._support,
                law.K,
                law.f_max,
                law.d_safe,
                law.d_lim,
                tau_c,
                forces_c,
            )
            return tau_c, d, forces_c
        forces = [0.0] * len(dl)
        tau_v = None
        for j, dj in enumerate(dl):
            f = law.force(dj) if math.isfinite(dj) else 0.0
            if f <= 0.0:
                continue
            forces[j] = f
            nx, ny, nz = prox.normal[j].tolist()
            px, py, pz = prox.point_arm[j].tolist()
            Fx, Fy, Fz = f * nx, f * ny, f * nz
            wrench = np.array((Fx, Fy, Fz, py * Fz - pz * Fy, pz * Fx - px * Fz, px * Fy - py * Fx))
            tau_j = (wrench @ self._data.J) * self.geometry._support[int(prox.joint[j])]
            tau_v = tau_j if tau_v is None else tau_v + tau_j
        return (self._zero.copy() if tau_v is None else tau_v), d, np.array(forces)

    def _monitor(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        distances: np.ndarray,
        obstacles: Any,
        rows: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Advance the emergency state by one period (SPEC §6, §9).

        With ``emergency.ssm``, speed-and-separation monitoring
        (:mod:`~elbowroom.control.ssm`): the closing speeds from the obstacles' velocities
        and the arm's ``J_p q'`` (``rows``: the fused step's query rows, its index rows and
        its world joint Jacobian; else :attr:`last_proximity` and ``data.J``), the stop
        distances, and the resume check. Sensed obstacles (a set with a ``stamp``) that are
        not predicted to the control time (a raw cloud, no ``uncertainty``) add their age
        to the reaction time; data older than ``sensing.max_age`` caps the speed
        (``stale_sensing``), no frame for ``sensing.stop_age`` holds the emergency.
        Without ``ssm``, the seed's rule on ``min_j d_j``. When the state is left, the
        reference blends back onto the path from where the arm is (:meth:`_rejoined`).
        """
        em, dt = self.emergency, self.period
        stamp = getattr(obstacles, "stamp", None)
        age = 0.0
        if stamp is not None:
            sense = self.options.sensing
            age = t - stamp if math.isfinite(stamp) else math.inf
            arrival = getattr(obstacles, "arrival", None)
            arrival = stamp if arrival is None else arrival
            silent = t - arrival if math.isfinite(arrival) else math.inf
            self._stale = age > sense.max_age or silent > sense.stop_age
            em.limit_speed(sense.degraded_speed if self._stale else 1.0)
            em.force(silent > sense.stop_age)
        if not self._ssm:
            em.update(_least(distances), dt)
        elif not distances.size:
            self._resume_args = (t, q, obstacles, _NO_UL)
            em.update_ssm(CLEAR, dt, self._path_clear)
        else:
            self._scan_obstacles(t, q, dq, distances, obstacles, rows, stamp, age)
        if em.just_left:  # the reference blends back onto the path from where the arm is
            em.just_left = False
            if self.options.emergency.rejoin_time > 0.0 and self._err_last is not None:
                self._rejoin = (self._k, self._err_last.copy())

    def _scan_obstacles(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        distances: np.ndarray,
        obstacles: Any,
        rows: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
        stamp: float | None,
        age: float,
    ) -> None:
        """The speed-and-separation pass of :meth:`_monitor` over ``k >= 1`` obstacles."""
        k = distances.size
        cached, ul, raw = self._unc
        if cached is not obstacles or ul.shape[0] != k:
            ul, raw = self._uncertainty(obstacles, k)
        if stamp is not None and raw.any():  # raw sensed data: its age is reaction time
            ul = ul.copy()
            ul[:, 1] = raw * (age if math.isfinite(age) else 0.0)
        if rows is not None:
            F, I, Jw = rows
            joint = I[:, 2]
        else:
            p = self.last_proximity
            F, joint, Jw = rows_of(p), p.joint, self._data.J
        code = self._scan(F, joint, Jw, self._support, dq, ul, self._ssm_prm)
        self._resume_args = (t, q, obstacles, ul)
        self.emergency.update_ssm(code, self.period, self._path_clear)

    def _path_clear(self) -> bool | None:
        """One sample of the resume check (:class:`~elbowroom.control.ssm.ResumeCheck`)."""
        t, q, obstacles, ul = self._resume_args
        if not len(ul):
            return True
        unc = ul[:, 0]
        em = self.options.emergency
        threshold = self.law.d_lim + em.margin + em.hysteresis
        return self._resume.step(t, q, obstacles, unc, threshold)

    def _uncertainty(self, obstacles: Any, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(ul (k, 2), raw (k,))`` per obstacle set (gathered once per set): ``ul[:, 0]``
        each obstacle's ``uncertainty`` [m] (0 when known exactly), ``ul[:, 1] = 0`` (the
        extra reaction time, set per step for raw data); ``raw`` 1 for sensed obstacles
        used as seen (no prediction: their age adds to the reaction time), else 0."""
        cached, ul, raw = self._unc
        if cached is obstacles and ul.shape[0] == k:
            return ul, raw
        arr = getattr(obstacles, "uncertainty", None)
        ul = np.zeros((k, 2))
        if arr is not None and len(arr) == k:
            ul[:, 0] = arr
        sensed = getattr(obstacles, "stamp", None) is not None
        raw = (ul[:, 0] == 0.0).astype(float) if sensed else np.zeros(k)
        self._unc = (obstacles, ul, raw)
        return ul, raw

    @staticmethod
    def _exceeds(values: list[float], limits: list[float]) -> bool:
        """True when some ``|values[i]| > limits[i]`` (plain floats; NaN never exceeds)."""
        for v, lim in zip(values, limits, strict=True):  # noqa: SIM110 (a loop beats any(...))
            if v > lim or -v > lim:
                return True
        return False

    def _invalid_info(self) -> StepInfo:
        eye = np.eye(4)
        return StepInfo(
            status=Status.INVALID_STATE,
            distances=_EMPTY,
            forces=_EMPTY,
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

    def _safe_hold(self, q: np.ndarray, dq: np.ndarray) -> Command:
        """Torque level: gravity at the last valid configuration minus damping on the
        finite velocities (NaN never reaches the command).

        The damping is ``hold_damping`` [N m s/rad] per joint, bounded by ``M_ii / (2 h)``:
        under a zero-order hold of period ``h`` a larger gain on a light joint (a wrist
        of 1e-4 kg m^2) would make the hold itself unstable."""
        q_ok = self._q_valid if self._q_valid is not None else np.zeros(self.n)
        dq_ok = np.where(np.isfinite(dq), dq, 0.0)
        dq_ok = np.clip(dq_ok, -self._dq_hold, self._dq_hold)
        damping = np.minimum(
            self.options.hold_damping, np.diag(self.robot.mass_matrix(q_ok)) / (2.0 * self.period)
        )
        tau = self.robot.gravity(q_ok) - damping * dq_ok
        tau = np.clip(tau, -self._tau_max, self._tau_max)
        return Command(tau=tau, dq_cmd=None, q_cmd=None, info=self._invalid_info())


class InverseDynamicsController(RedundancyController):
    """The seed's controller (torque level); see the module docstring for the law."""

    def __init__(
        self, robot: Robot, reference: Trajectory, options: ControlOptions | None = None
    ) -> None:
        super().__init__(robot, reference, options)
        self._accelerate = acceleration_kernel() if compiled_enabled() else None
        # The compiled step keeps to the mass-damping law: not for subclasses that change it.
        self._plain_null_acceleration = (
            type(self)._null_acceleration is InverseDynamicsController._null_acceleration
        )
        self._no_M = np.zeros((self.r, self.r))
        # The null-space update and the acceleration in one compiled call (r = 1).
        self._null_accelerate = (
            null_acceleration_kernel()
            if self._accelerate is not None
            and self._plain_null_acceleration
            and self.nullspace._kernel is not None
            else None
        )
        # The whole step to q'' as one compiled call (control/fused.py), from the second
        # period on (the first orients the null space): None where it does not apply.
        self._fused = (
            FusedStep.build(self)
            if self._null_accelerate is not None and type(self).keeps_fused_terms()
            else None
        )

    #: The terms the fused kernel computes itself; a subclass that overrides any of them
    #: changes the law and keeps the term-by-term step (:meth:`keeps_fused_terms`).
    FUSED_TERMS = ("_kinematics", "_task_error", "_arm_angle", "_repulsion", "_null_acceleration")

    @classmethod
    def keeps_fused_terms(cls) -> bool:
        """True when this class computes every one of :attr:`FUSED_TERMS` as the seed's
        controller does, so that the fused compiled step (``control/fused.py``) gives its
        numbers; a subclass overriding one runs the term-by-term step instead."""
        return all(
            getattr(cls, term) is getattr(InverseDynamicsController, term)
            for term in cls.FUSED_TERMS
        )

    def step(self, t: float, q: Any, dq: Any, obstacles: Any = _NO_OBSTACLES) -> Command:
        q, dq, valid = self._check_state(q, dq)
        if not valid:
            return self._safe_hold(q, dq)
        self._q_valid = q
        dt = self.period
        pose_d, vel_d, acc_d = self._next_reference()
        gain = self.emergency.gain  # this period's, before the emergency state moves on
        if self._fused is not None and self._k > 1:
            done = self._fused_step(t, q, dq, pose_d, vel_d, acc_d, obstacles, gain)
            if done is not None:
                return done
        T, J, drift = self._kinematics(q, dq)
        assert drift is not None
        err = self._task_error(pose_d, T)
        self._err_last = err  # this step's task error (the rejoin starts from it)

        psi, orient = self._arm_angle(q)
        ns = self.nullspace
        if self._null_accelerate is not None:
            # The same steps in another order (the repulsion and the emergency state do
            # not read the null space; the gain is this period's): update and
            # acceleration then run as one compiled call.
            tau_v, distances, forces = self._repulsion(t, q, obstacles)
            self._monitor(t, q, dq, distances, obstacles)
            sm = self.selfmotion
            ddq, dx_N, f_N = np.empty(self.n), np.empty(self.r), np.empty(self.r)
            if ns.update_then(
                self._null_accelerate,
                J,
                dt,
                orient,
                (
                    dq,
                    vel_d,
                    acc_d,
                    err,
                    self.kp,
                    self.kd,
                    gain,
                    drift,
                    tau_v,
                    self._no_M if sm.M_inv is None else sm.M_inv,
                    sm.D_inv if sm.first_order else sm.D,
                    sm.K,
                    sm.x_N,
                    sm.k_v,
                    sm.first_order,
                    sm.has_spring,
                    ddq,
                    dx_N,
                    f_N,
                ),
            ):
                return self._finish(
                    q, dq, ddq, tau_v, pose_d, T, err, distances, forces, f_N, dx_N, psi
                )
            ns.update(J, dt, orient)  # LAPACK did not converge: the separate path
        else:
            ns.update(J, dt, orient)
            tau_v, distances, forces = self._repulsion(t, q, obstacles)
            self._monitor(t, q, dq, distances, obstacles)
        N = ns.N

        if self._accelerate is not None and self._plain_null_acceleration:
            # The lines below, compiled as one loop (control/compiled.py).
            sm = self.selfmotion
            ddq, dx_N, f_N = np.empty(self.n), np.empty(self.r), np.empty(self.r)
            self._accelerate(
                J,
                dq,
                vel_d,
                acc_d,
                err,
                self.kp,
                self.kd,
                gain,
                drift,
                ns.pinv,
                N,
                ns.N_dot,
                tau_v,
                self._no_M if sm.M_inv is None else sm.M_inv,
                sm.D_inv if sm.first_order else sm.D,
                sm.K,
                sm.x_N,
                sm.k_v,
                sm.first_order,
                sm.has_spring,
                dt,
                ddq,
                dx_N,
                f_N,
            )
        else:
            if self.m == 6:
                a_star = self.kd * (vel_d - J @ dq) + self.kp * err
            else:
                rows = self.rows
                vel_d, acc_d = vel_d[rows], acc_d[rows]
                a_star = self.kd * (vel_d - J @ dq) + self.kp * err[rows]
            a_star = acc_d + (a_star if gain == 1.0 else gain * a_star)
            dx_N = N @ dq
            f_N = N @ tau_v
            ddq = ns.pinv @ (a_star - drift) + N.T @ self._null_acceleration(
                q, dq, f_N, dx_N, tau_v, distances
            )
        return self._finish(q, dq, ddq, tau_v, pose_d, T, err, distances, forces, f_N, dx_N, psi)

    def _fused_step(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        pose_d: np.ndarray,
        vel_d: np.ndarray,
        acc_d: np.ndarray,
        obstacles: Any,
        gain: float,
    ) -> Command | None:
        """The step by :class:`~elbowroom.control.fused.FusedStep` (None: not handled, run
        the steps above; nothing has changed)."""
        assert self._fused is not None
        res = self._fused.run(t, q, dq, pose_d, vel_d, acc_d, obstacles, gain)
        if res is None:
            return None
        R, I, k = res
        n = self.n
        b = 2 * n + 28
        F = R[b + k : b + 14 * k].reshape(k, 13)
        distances = F[:, 0]
        self._err_last = R[2 * n + 18 : 2 * n + 24]
        if k:
            self._last_rows = (t, F, I)
            self._monitor(t, q, dq, distances, obstacles, (F, I, self._fused.Jw))
        else:
            self.last_proximity = None
            self._monitor(t, q, dq, distances, obstacles)
        return self._finish(
            q,
            dq,
            R[:n],
            R[n : 2 * n],
            pose_d,
            R[2 * n + 2 : 2 * n + 18].reshape(4, 4),
            R[2 * n + 18 : 2 * n + 24],
            distances,
            R[b : b + k],
            R[2 * n + 1 : 2 * n + 2],
            R[2 * n : 2 * n + 1],
            float(R[2 * n + 24]),
            float(R[2 * n + 27]),
        )

    def _finish(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        ddq: np.ndarray,
        tau_v: np.ndarray,
        pose_d: np.ndarray,
        T: np.ndarray,
        err: np.ndarray,
        distances: np.ndarray,
        forces: np.ndarray,
        f_N: np.ndarray,
        dx_N: np.ndarray,
        psi: float,
        ee_error: float | None = None,
    ) -> Command:
        """The step from ``q''``: joint limits, torque, the command and its StepInfo
        (``ee_error``: ``|e_p|`` when known, else computed from ``err``).

        Near a position limit the joint-limit potential joins the self-motion
        (:meth:`_joint_limit_potential`). With ``saturate`` the joint acceleration is then
        held to what keeps next period's velocity within ``dq_max`` and the joint-limit
        guard's window (:meth:`_limit_velocity`), and the torque clipped to ``tau_max``;
        the velocity and torque limits flag the step ``saturated``, the guard
        ``at_joint_limit``. A non-finite torque (a state the model cannot take) gets the
        safe command instead. With the disturbance observer (``options.observer``) the
        model torque is compensated, ``tau - r_hat``, before the clip, and the command as
        sent is recorded: the observer's next period integrates it."""
        jl = self._jl
        near = jl is not None and jl.near(self._ql)  # False: no joint-limit term can act
        if near and jl is not None and jl.K > 0.0:
            ddq, f_N = self._joint_limit_potential(q, ddq, f_N)
        w = self.emergency.yield_w
        a = self._joint_acceleration(q, ddq, tau_v if w == 1.0 else w * tau_v) if w > 0.0 else ddq
        saturated = at_limit = False
        limits = self.options.saturate
        if limits:
            a, saturated, at_limit = self._limit_velocity(dq, a, q if near else None)
        tau = self._torque(q, dq, a)
        observer = self.observer  # the disturbance observer: tau - r_hat (control/disturbance.py)
        if observer is not None:
            tau = tau - observer.update(q, dq)
        taul = tau.tolist()
        if not math.isfinite(sum(taul)):
            return self._safe_hold(q, dq)
        if limits and self._exceeds(taul, self._tau_max_list):
            tau = np.clip(tau, -self._tau_max, self._tau_max)
            saturated = True
        if observer is not None:
            observer.applied(tau)  # what the plant applies next period, as the observer sees it
        info = self._info(
            pose_d, T, err, distances, forces, f_N, dx_N, psi, saturated, ee_error, at_limit
        )
        return torque_command(tau, info)

    def _joint_limit_potential(
        self, q: np.ndarray, ddq: np.ndarray, f_N: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(q'', f_N)`` with the joint-limit potential ``tau_q`` added to the self-motion
        (SPEC §9), or both unchanged while no joint is inside its band.

        ``lambda`` is affine in ``f_N`` (:attr:`SelfMotionFilter.force_gain`), so adding
        ``tau_q`` to ``tau_v`` before the projection adds ``N^T G N tau_q`` to ``q''``,
        ``G = d lambda / d f_N``: the step's kernels need not know the term."""
        assert self._jl is not None
        tau_q = self._jl.torque(q.tolist())
        if tau_q is None:
            return ddq, f_N
        N = self.nullspace.N
        f_q = N @ tau_q
        return ddq + N.T @ (self.selfmotion.force_gain @ f_q), f_N + f_q

    def _limit_velocity(
        self, dq: np.ndarray, ddq: np.ndarray, q: np.ndarray | None = None
    ) -> tuple[np.ndarray, bool, bool]:
        """``(q'', velocity_limited, at_joint_limit)``: each joint's acceleration held to
        ``(v_lim - q') / period`` where ``q' + q'' period`` would leave its window: within
        ``+-dq_max`` and, given ``q``, the joint-limit guard's bounds
        (:class:`~elbowroom.control.jointlimits.JointLimitTerm`).

        A joint at its velocity limit then keeps it (and one beyond it is brought back
        within a period, as far as the torque limits allow); the others, and every
        joint inside its window, keep the step's ``q''`` (the same array when none binds).
        The task and the null space are only disturbed while a joint is at a bound.
        """
        lim = self._dq_max_list
        jl = self._jl
        if q is not None and jl is not None:
            a = ddq.tolist()
            vel_hit, pos_hit = jl.limit_acceleration(q.tolist(), dq.tolist(), a, lim)
            return (np.array(a), vel_hit, pos_hit) if vel_hit or pos_hit else (ddq, False, False)
        if lim is None:
            return ddq, False, False
        h = self.period
        a = ddq.tolist()  # as floats: cheaper than numpy on 7 numbers
        hit = False
        for i, (v, li) in enumerate(zip(dq.tolist(), lim, strict=True)):
            x = v + a[i] * h
            if x > li:
                a[i] = (li - v) / h
                hit = True
            elif x < -li:
                a[i] = (-li - v) / h
                hit = True
        return (np.array(a), True, False) if hit else (ddq, False, False)

    def _null_acceleration(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        f_N: np.ndarray,
        dx_N: np.ndarray,
        tau_v: np.ndarray,
        distances: np.ndarray,
    ) -> np.ndarray:
        """``lambda`` (r,): the mass-damping self-motion law."""
        return self.selfmotion.acceleration(f_N, dx_N, self.nullspace.N_dot @ dq, self.period)

    def _torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """``M q'' + C q' + G`` by RNEA, plus known friction."""
        tau = pin.rnea(self._model, self._data, q, dq, ddq).copy()
        if self._friction:
            tau += self.robot.viscous * dq + self.robot.coulomb * np.tanh(
                dq / self.robot.coulomb_eps
            )
        return tau

    def _joint_acceleration(self, q: np.ndarray, ddq: np.ndarray, tau_v: np.ndarray) -> np.ndarray:
        """In emergency, and while its yield fades out after it (:meth:`_finish` calls it
        then only, with ``tau_v`` weighted by
        :attr:`~elbowroom.control.emergency.EmergencyState.yield_weight`): the step's
        ``q''`` plus the yield (:meth:`_yield_acceleration`) with ``joint_space_repulsion``."""
        if self.options.emergency.joint_space_repulsion:
            return ddq + self._yield_acceleration(q, tau_v)
        return ddq

    def _yield_acceleration(self, q: np.ndarray, tau_v: np.ndarray) -> np.ndarray:
        """The emergency's joint-space repulsion as an acceleration: ``(I - N^T N) M^-1 tau_v``
        (the torque ``M (I - N^T N) M^-1 tau_v``).

        ``tau_v`` itself would add the acceleration ``M^-1 tau_v``, whose null-space
        part ``N^T N M^-1 tau_v`` no term of the step accounts for (``N`` is
        orthogonal to ``J`` in the Euclidean metric, not in the metric of ``M``): it
        would spin the elbow up unchecked (several rad/s within a second). With it
        removed the arm yields in the task directions only, and the self-motion stays
        the mass-damping filter's, which already receives ``f_N = N tau_v``.
        """
        if not np.any(tau_v):
            return np.zeros(self.n)
        model, data = self._model, self._data
        pin.crba(model, data, q)
        pin.cholesky.decompose(model, data)  # the tree's sparse Cholesky of M: ~1 us
        y: np.ndarray = pin.cholesky.solve(model, data, np.asarray(tau_v, dtype=float))
        N = self.nullspace.N
        y -= N.T @ (N @ y)
        return y
