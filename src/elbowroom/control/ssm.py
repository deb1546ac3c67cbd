# mypy: disable-error-code="no-untyped-def"
"""Speed-and-separation monitoring for the emergency state (SPEC §9, in the manner of
ISO/TS 15066).

For obstacle ``j`` with closest points ``p_j`` (arm) and normal ``n_j`` (obstacle toward
arm), the closing speed is the relative speed of the closest points along the normal,

    v_c,j = max(0, (v_obs,j - v_arm(p_j)) . n_j),     v_arm(p_j) = J_p(p_j) q'

and the stop threshold grows with it:

    d_stop,j = d_lim + v_c,j (t_react,j + t_stop) + c_unc,j + margin

(``t_react,j`` one control period, plus the age of obstacle ``j``'s data when it is
sensed and not predicted to the control time (a raw cloud; a track's prediction
cancels its latency); ``t_stop`` the emergency's ramp; ``c_unc,j`` the obstacle's
position uncertainty, 0 when known exactly). The
emergency is entered when any ``d_j <= d_stop,j``; it may be left only when every
obstacle is clear, ``d_j > d_stop,j + hysteresis``, and either not closing
(``v_c,j <= closing_tolerance``) or far enough that it cannot reach its stop distance
within the resume horizon at its closing speed (``d_j > d_stop,j + hysteresis + v_c,j
t_resume``), and :class:`ResumeCheck` finds the reference's next ``resume_horizon``
seconds clear of the obstacles' predicted motion. (An obstacle closing from far away
does not hold the arm still: it is met by the stop when it arrives, if it arrives.)

:func:`scan` is written once as plain loops and compiled with numba where it is present
(:func:`scan_kernel`), else run on memoryviews of the arrays (:func:`scan_views`); both
give the same numbers.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from elbowroom.jit import jit, numba_enabled

__all__ = ["CLEAR", "ENTER", "ResumeCheck", "scan", "scan_kernel", "scan_views"]

#: :func:`scan` result bits: some obstacle within its stop distance / every obstacle clear.
ENTER, CLEAR = 1, 2


def scan(F, joint, Jw, support, dq, ul, prm):
    """The per-period check (module docstring): ``ENTER | CLEAR`` bits.

    Args:
        F: the query's rows (k, 13): ``[d_j, arm point (3), obstacle point (3), normal
            obstacle toward arm (3), obstacle velocity (3)]`` [m, m/s] (the fused step's
            layout); joint: the Pinocchio joint carrying each arm point (k,) (-1: none);
            Jw: world joint Jacobian (6, n) (Pinocchio's ``data.J``); support: (njoints, n)
            0/1 rows of the joints moving each joint; dq: ``q'`` (n,); ul: per obstacle
            ``[c_unc,j [m], extra reaction time [s]]`` (k, 2) (the age of raw sensed data);
            prm: ``[d_lim, period + t_stop, margin, hysteresis, closing_tolerance,
            t_resume]``.
    """
    d_lim, t_total, margin, hyst, tol, t_res = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
    n = dq.shape[0]
    enter = False
    clear = True
    for j in range(F.shape[0]):
        dj = F[j, 0]
        if not math.isfinite(dj):
            continue
        px, py, pz = F[j, 1], F[j, 2], F[j, 3]
        vx = vy = vz = 0.0
        jt = joint[j]
        if jt >= 0:
            for i in range(n):
                s = support[jt, i] * dq[i]
                if s != 0.0:
                    wx, wy, wz = Jw[3, i], Jw[4, i], Jw[5, i]
                    vx += s * (Jw[0, i] + wy * pz - wz * py)
                    vy += s * (Jw[1, i] + wz * px - wx * pz)
                    vz += s * (Jw[2, i] + wx * py - wy * px)
        c = (F[j, 10] - vx) * F[j, 7] + (F[j, 11] - vy) * F[j, 8] + (F[j, 12] - vz) * F[j, 9]
        c = c if c > 0.0 else 0.0
        d_stop = d_lim + c * (t_total + ul[j, 1]) + ul[j, 0] + margin
        if dj <= d_stop:
            enter = True
        if not (dj > d_stop + hyst and (c <= tol or dj > d_stop + hyst + c * t_res)):
            clear = False
    return (ENTER if enter else 0) | (CLEAR if clear else 0)


def rows_of(prox: Any) -> np.ndarray:
    """An :class:`~elbowroom.scene.proximity.ArmProximity` as :func:`scan`'s rows (k, 13)."""
    F = np.empty((len(prox.distance), 13))
    F[:, 0] = prox.distance
    F[:, 1:4] = prox.point_arm
    F[:, 4:7] = prox.point_obstacle
    F[:, 7:10] = prox.normal
    F[:, 10:13] = prox.velocity_obstacle
    return F


def scan_views(F, joint, Jw, support, dq, ul, prm):
    """:func:`scan` on memoryviews of the arrays (the path without numba): the same loops,
    each element read as a Python float, two to three times faster interpreted than on
    numpy scalars."""
    return scan(
        memoryview(F), memoryview(joint), memoryview(Jw), memoryview(support),
        memoryview(dq), memoryview(ul), memoryview(prm),
    )  # fmt: skip


def scan_kernel() -> Any:
    """:func:`scan` compiled (numba), or :func:`scan_views` without numba."""
    return _scan_compiled() if numba_enabled() else scan_views


@functools.cache
def _scan_compiled() -> Any:
    return jit(
        "intp(float64[:, :], intp[:], float64[:, :], float64[:, ::1], float64[::1], "
        "float64[:, :], float64[::1])"
    )(scan)


class ResumeCheck:
    """Whether the reference's next ``horizon`` seconds are clear of the obstacles' predicted
    motion, checked one sample per period so that no period pays for the whole horizon.

    What is checked is the part of the arm the task fixes: in a pose task the capsules
    carried by the end effector's own link, placed rigidly at each sample's reference pose
    (exact, no inverse kinematics); in a position task only the end-effector point (with
    the radius of the link's capsule around it), since the link itself can turn about it
    in the null space; and the obstacles moved by their motion (or their track's
    constant-velocity prediction) to the sample's time. The rest of the arm is free to
    yield in the null space, which the repulsion does; checking it along a
    minimum-norm prediction would wait for ever behind an obstacle the self-motion
    avoids. A sample is clear when every
    ``d_j > d_lim + margin + hysteresis + c_unc,j + |v_obs,j| (t_react + t_stop)``
    (the obstacle's own speed bounds the closing speed of a tool on its path from above).
    """

    def __init__(self, ctl: Any, horizon: float, samples: int = 10) -> None:
        from elbowroom.geometry.shapes import Capsule

        self.ctl = ctl
        self.horizon = float(horizon)
        self.samples = max(1, int(samples)) if horizon > 0 else 0
        geo = ctl.geometry
        ee_joint = ctl.robot.model.frames[ctl.ee_frame].parentJoint
        self._caps = [c for c in range(len(geo.radius)) if int(geo.joint[c]) == ee_joint]
        self._Capsule = Capsule
        self.reset()

    def reset(self) -> None:
        """Forget the check in progress."""
        self._i = 0
        self._rel: list[tuple[np.ndarray, np.ndarray, float]] | None = None

    def _tool(self, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """The end effector's capsules (ends in the end-effector frame, radius); its origin
        as a point when its link has none, or in a position task (with the radius of
        the link's capsules that hold it)."""
        from elbowroom.geometry.closest import point_segment

        ctl = self.ctl
        T = ctl.robot.fk(q)
        R, p = T[:3, :3], T[:3, 3]
        origin = np.zeros(3)
        if not self._caps:
            return [(origin, origin, 0.0)]
        A, B, rad = ctl.geometry.capsules_world(q)
        caps = [((A[c] - p) @ R, (B[c] - p) @ R, float(rad[c])) for c in self._caps]
        if ctl.task != "position":
            return caps
        around = [r for a, b, r in caps if np.linalg.norm(point_segment(origin, a, b)[1]) <= r]
        return [(origin, origin, max(around, default=0.0))]

    def step(
        self, t: float, q: np.ndarray, obstacles: Any, unc: np.ndarray, threshold: float
    ) -> bool | None:
        """Advance the check by one sample: True (every sample clear), False (one is not:
        the check restarts), None (in progress). ``threshold``: ``d_lim + margin +
        hysteresis`` [m]."""
        from elbowroom.geometry.distance import distance

        ctl = self.ctl
        obs = getattr(obstacles, "obstacles", None)
        if self.samples == 0 or not obs:
            return True
        if self._rel is None:
            self._rel = self._tool(q)
            self._i = 0
        self._i += 1
        s = self.horizon * self._i / self.samples
        ov = ctl.override
        pose = ov.trajectory.at(min(ov.tau + s, ov.trajectory.duration)).pos
        R, p = pose[:3, :3], pose[:3, 3]
        t_total = ctl.stop_horizon
        for a, b, r in self._rel:
            cap = self._Capsule(R @ a + p, R @ b + p, max(r, 1e-9))
            for j, o in enumerate(obs):
                speed = float(np.linalg.norm(o.velocity(t + s)))
                need = threshold + (float(unc[j]) if j < len(unc) else 0.0) + speed * t_total
                if distance(cap, o.shape_at(t + s)).distance <= need:
                    self.reset()
                    return False
        if self._i >= self.samples:
            self.reset()
            return True
        return None
