"""The run log: one row per control step, in preallocated numpy arrays.

Row ``k`` describes control period ``k``, ``t = k * period``: the true plant
state at its start, what the controller saw and decided, and what the plant
did over the period. Shapes (``T`` steps, ``n`` joints, ``k`` true obstacles,
``kc`` obstacles as the controller saw them, ``r`` redundancy):

=================  ===========  ==========================================================
field              shape        meaning
=================  ===========  ==========================================================
t                  (T,)         plant time [s]
q, dq              (T, n)       true joint position [rad] and velocity [rad/s]
ddq                (T, n)       mean acceleration over the period, ``(dq[k+1] - dq[k]) / period``
tau                (T, n)       torque applied by the plant (mean over substeps) [N m]
tau_cmd            (T, n)       torque commanded (torque mode; None otherwise) [N m]
q_cmd, dq_cmd      (T, n)       position/velocity command (velocity mode; None otherwise)
q_meas, dq_meas    (T, n)       measured state given to the controller (None without noise)
x, x_d             (T, 4, 4)    true and desired end-effector pose
ee_error           (T,)         ``|p_d - p|`` [m], true position
ee_rot_error       (T,)         rotation angle between desired and true orientation [rad]
d                  (T, k)       true signed distance arm-obstacle j [m] (the plant's obstacles)
d_seen             (T, kc)      the controller's ``d_j`` [m] (a camera's cloud counts as one; tracks: up to 8)
f_v                (T, kc)      repulsive magnitudes ``f_v(d_j)`` [N]
f_N                (T, r)       generalized force on the self-motion coordinates
dx_N               (T, r)       self-motion velocity ``x_N' = N q'``
psi                (T,)         true arm angle [rad] (NaN for arms without one)
emergency          (T,)         bool: emergency state
saturated          (T,)         bool: the controller clipped its command
finished           (T,)         bool: the reference had ended
speed              (T,)         trajectory speed factor in [0, 1]
traj_time          (T,)         trajectory time reached by the reference [s]
status             (T,)         int8 code of :class:`~elbowroom.control.base.Status` (see STATUS_CODES)
contacts           (T,)         arm-obstacle contacts the plant reported during the period
step_time          (T,)         wall time of ``controller.step`` [s]
at_joint_limit     (T,)         bool: the joint-limit guard bounded the command
stale_sensing      (T,)         bool: the controller saw obstacles older than ``max_age``
=================  ===========  ==========================================================

``x``, ``ee_error``, ``ee_rot_error``, ``psi`` and ``d`` are computed from the
logged true ``q`` after the run (:meth:`SimLog.finalize`), so the loop stays fast
and the figures are ground truth even when the controller sees noise or a camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scene.obstacles import Obstacle

__all__ = ["STATUS_CODES", "SimLog"]

#: ``status`` column codes: Status value -> int.
STATUS_CODES = {"tracking": 0, "emergency": 1, "finished": 2, "invalid_state": 3}

_PER_STEP_2D = ("q", "dq", "ddq", "tau")
_OPTIONAL = ("tau_cmd", "q_cmd", "dq_cmd", "q_meas", "dq_meas")


@dataclass
class SimLog:
    """Arrays of one run (see the module docstring), plus its metadata.

    Attributes:
        period: control period [s].
        steps: rows filled (the arrays are cut to it when the run ends).
        plant: plant name; controller: controller class name; mode: ``"torque"``/``"velocity"``.
        obstacle_names: names of the true obstacles (k,).
        q_end, dq_end: true state after the last step (n,).
        error: ``None``, or what stopped the run early (the rows before it are valid).
        wall_time: wall-clock duration of the loop [s].
        reference_duration: duration of the reference trajectory [s] (NaN if unknown).
        q_min, q_max: the robot's joint position limits (n,) [rad] (set by :meth:`finalize`).
    """

    period: float
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    ee_error: np.ndarray
    ee_rot_error: np.ndarray
    d: np.ndarray
    d_seen: np.ndarray
    f_v: np.ndarray
    f_N: np.ndarray
    dx_N: np.ndarray
    psi: np.ndarray
    emergency: np.ndarray
    saturated: np.ndarray
    finished: np.ndarray
    speed: np.ndarray
    traj_time: np.ndarray
    status: np.ndarray
    contacts: np.ndarray
    step_time: np.ndarray
    at_joint_limit: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    stale_sensing: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    tau_cmd: np.ndarray | None = None
    q_cmd: np.ndarray | None = None
    dq_cmd: np.ndarray | None = None
    q_meas: np.ndarray | None = None
    dq_meas: np.ndarray | None = None
    steps: int = 0
    plant: str = ""
    controller: str = ""
    mode: str = "torque"
    obstacle_names: tuple[str, ...] = ()
    q_end: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dq_end: np.ndarray = field(default_factory=lambda: np.zeros(0))
    error: str | None = None
    wall_time: float = 0.0
    reference_duration: float = math.nan
    q_min: tuple[float, ...] = ()
    q_max: tuple[float, ...] = ()

    @classmethod
    def allocate(
        cls,
        steps: int,
        n: int,
        period: float,
        *,
        k: int = 0,
        kc: int = 0,
        r: int = 0,
        mode: str = "torque",
        noise: bool = False,
    ) -> SimLog:
        """Empty arrays for ``steps`` rows (NaN/False/0 filled)."""
        T = int(steps)

        def nan(*shape: int) -> np.ndarray:
            return np.full((T, *shape), np.nan)

        log = cls(
            period=float(period),
            t=np.arange(T) * float(period),
            q=nan(n),
            dq=nan(n),
            ddq=nan(n),
            tau=nan(n),
            x=nan(4, 4),
            x_d=nan(4, 4),
            ee_error=nan(),
            ee_rot_error=nan(),
            d=np.full((T, k), np.inf),
            d_seen=np.full((T, kc), np.inf),
            f_v=np.zeros((T, kc)),
            f_N=np.zeros((T, r)),
            dx_N=np.zeros((T, r)),
            psi=nan(),
            emergency=np.zeros(T, dtype=bool),
            saturated=np.zeros(T, dtype=bool),
            finished=np.zeros(T, dtype=bool),
            speed=np.ones(T),
            traj_time=nan(),
            status=np.zeros(T, dtype=np.int8),
            contacts=np.zeros(T, dtype=np.int32),
            step_time=nan(),
            at_joint_limit=np.zeros(T, dtype=bool),
            stale_sensing=np.zeros(T, dtype=bool),
            mode=mode,
        )
        if mode == "torque":
            log.tau_cmd = nan(n)
        else:
            log.q_cmd = nan(n)
            log.dq_cmd = nan(n)
        if noise:
            log.q_meas = nan(n)
            log.dq_meas = nan(n)
        return log

    # ------------------------------------------------------------------ shape
    @property
    def n(self) -> int:
        """Joints."""
        return int(self.q.shape[1])

    @property
    def duration(self) -> float:
        """Simulated time covered by the rows [s]."""
        return self.steps * self.period

    def arrays(self) -> dict[str, np.ndarray]:
        """Every per-step array by field name (optional ones only when present)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray) and f.name not in ("q_end", "dq_end"):
                out[f.name] = v
        return out

    def truncate(self, steps: int) -> None:
        """Keep the first ``steps`` rows of every array."""
        for name, arr in self.arrays().items():
            setattr(self, name, arr[:steps])
        self.steps = int(steps)

    # --------------------------------------------------------------- finalize
    def finalize(self, robot: Robot, obstacles: tuple[Obstacle, ...] = ()) -> None:
        """Fill ``ddq`` and the ground-truth columns ``x``, ``ee_error``, ``ee_rot_error``, ``psi``, ``d``.

        Uses the logged true ``q`` (and ``dq_end`` for the last ``ddq`` row).
        """
        import pinocchio as pin

        self.q_min = tuple(float(v) for v in robot.q_min)
        self.q_max = tuple(float(v) for v in robot.q_max)
        T = self.steps
        if T == 0:
            return
        if self.dq_end.shape == (self.n,):
            nxt = np.vstack([self.dq[1:], self.dq_end[None]])
            self.ddq = (nxt - self.dq) / self.period
        model = robot.model
        data = model.createData()
        ee = robot.ee_frame_id
        srs = robot.srs_frame_ids
        from elbowroom.robot.armangle import arm_angle_from_points

        for i in range(T):
            q = self.q[i]
            pin.framesForwardKinematics(model, data, q)
            self.x[i] = data.oMf[ee].homogeneous
            if srs is not None:
                S, E, W = (data.oMf[f].translation for f in srs)
                self.psi[i] = arm_angle_from_points(S, E, W)
        p_err = self.x_d[:, :3, 3] - self.x[:, :3, 3]
        self.ee_error = np.sqrt((p_err * p_err).sum(axis=1))
        R_rel = np.einsum("tji,tjk->tik", self.x[:, :3, :3], self.x_d[:, :3, :3])
        cos = np.clip((np.trace(R_rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        self.ee_rot_error = np.arccos(cos)
        if obstacles:
            from elbowroom.scene.obstacles import ObstacleSet
            from elbowroom.scene.proximity import ArmGeometry

            geo = ArmGeometry(robot)
            oset = ObstacleSet(obstacles)
            for i in range(T):
                self.d[i] = geo.query(self.q[i], oset, float(self.t[i])).distance
