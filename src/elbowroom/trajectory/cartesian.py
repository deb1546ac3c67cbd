"""Cartesian trajectories: straight lines and circular arcs in position, slerp in orientation.

A path is a list of segments, each parametrized by ``sigma in [0, 1]``:

- :class:`Line`: ``p(sigma) = p0 + sigma (p1 - p0)``;
- :class:`Arc` through three points: ``p(sigma) = c + r (cos(theta sigma) e1 + sin(theta sigma) e2)``;

and in orientation ``R(sigma) = R0 Exp(sigma phi)``, ``phi = log(R0^T R1)`` (slerp),
whose world angular velocity is ``R0 phi sigma'``. Each segment has a path
length ``lambda`` (its length [m]; for a pure rotation ``ROTATION_SCALE |phi|``).
One time law moves the path parameter ``s in [0, sum lambda]``; a join where
both the tangent and the orientation rate per metre agree is passed at speed
(velocity continuous), any other join splits the path into runs that come to
rest there (velocity continuous, through zero).
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from elbowroom.errors import InputError, UnreachableError
from elbowroom.trajectory.base import Sample, Sequenced, Trajectory
from elbowroom.trajectory.joint import check_duration
from elbowroom.trajectory.timelaw import TimeLaw, time_law

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot

#: Path length [m] given to one radian of pure rotation.
ROTATION_SCALE = 0.1
_tuple_new = tuple.__new__
_JOIN_TOL = 1e-9
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


Floats3 = tuple[float, float, float]


def _floats3(v: np.ndarray) -> Floats3:
    x, y, z = np.asarray(v, dtype=float).tolist()
    return x, y, z


def _vec3(value: Any, field: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, value, "expected 3 coordinates [m]") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(field, value, "expected 3 finite coordinates [m]")
    return v


def _pose(value: Any, field: str) -> np.ndarray:
    from elbowroom.robot.pose import check_pose

    return check_pose(value, field)


def _exp_batch(phi: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """``Exp(sigma_k phi)`` for every ``sigma_k``: (k, 3, 3) by Rodrigues' formula."""
    angle = float(np.linalg.norm(phi))
    out = np.broadcast_to(np.eye(3), (len(sigma), 3, 3)).copy()
    if angle < 1e-15:
        return out
    a = phi / angle
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    th = sigma * angle
    out += np.sin(th)[:, None, None] * K + (1.0 - np.cos(th))[:, None, None] * (K @ K)
    return out


class Segment:
    """Common part of a path segment: end rotations, slerp and path length."""

    p0: np.ndarray
    p1: np.ndarray

    def __init__(self, R0: np.ndarray, R1: np.ndarray, length: float) -> None:
        self.R0 = R0
        self.phi = np.asarray(pin.log3(R0.T @ R1))
        self.omega_dir = R0 @ self.phi  # world angular velocity per unit sigma'
        self._omega = _floats3(self.omega_dir)
        self._turns = bool(np.any(self.phi))  # False: R(sigma) = R0 (Exp(0) = I exactly)
        self._pose0 = np.eye(4)  # R0 and the last row, copied and completed per sample
        self._pose0[:3, :3] = R0
        # R(sigma) = R0 + sin(th) R0 K + (1 - cos(th)) R0 K^2, th = sigma |phi|, K = [phi/|phi|]x
        # (Rodrigues' formula multiplied out): nine floats per sample, no numpy call.
        angle = float(np.linalg.norm(self.phi))
        K = np.zeros((3, 3))
        if angle > 0.0:
            a = self.phi / angle
            K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        self._angle = angle
        self._R0_floats: tuple[float, ...] = tuple(R0.reshape(-1).tolist())
        self._R0K: list[float] = (R0 @ K).reshape(-1).tolist()
        self._R0K2: list[float] = (R0 @ (K @ K)).reshape(-1).tolist()
        self.length = length
        turn = float(np.linalg.norm(self.phi))
        self.lam = length if length > 1e-12 else ROTATION_SCALE * turn
        if self.lam <= 0.0:
            raise InputError("segment", self.p0.tolist(), "has neither length nor rotation")

    def position(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``p``, ``dp/dsigma``, ``d2p/dsigma2``, each (k, 3)."""
        raise NotImplementedError

    def position_one(self, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``p``, ``dp/dsigma``, ``d2p/dsigma2`` at one ``sigma``, each (3,)."""
        p, d1, d2 = self.position_floats(sigma)
        return np.array(p), np.array(d1), np.array(d2)

    def position_floats(self, sigma: float) -> tuple[Floats3, Floats3, Floats3]:
        """:meth:`position_one` as plain floats (the per-period path: no numpy call)."""
        raise NotImplementedError

    def rotation(self, sigma: np.ndarray) -> np.ndarray:
        """``R0 Exp(sigma phi)``, (k, 3, 3)."""
        return self.R0 @ _exp_batch(self.phi, sigma)

    def start_rates(self) -> np.ndarray:
        """``[dp/dlambda; omega/lambda']`` at the start (6,): for testing joins."""
        return np.concatenate([self.position(np.zeros(1))[1][0], self.omega_dir]) / self.lam

    def end_rates(self) -> np.ndarray:
        """``[dp/dlambda; omega/lambda']`` at the end (6,)."""
        return np.concatenate([self.position(np.ones(1))[1][0], self.omega_dir]) / self.lam


class Line(Segment):
    """Straight line ``p0 -> p1`` with orientation slerp ``R0 -> R1``."""

    def __init__(self, p0: np.ndarray, p1: np.ndarray, R0: np.ndarray, R1: np.ndarray) -> None:
        self.p0, self.p1 = p0, p1
        self.d = p1 - p0
        self._p0, self._d = _floats3(p0), _floats3(self.d)
        super().__init__(R0, R1, float(np.linalg.norm(self.d)))

    def position(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = len(sigma)
        return (
            self.p0 + sigma[:, None] * self.d,
            np.broadcast_to(self.d, (k, 3)).copy(),
            np.zeros((k, 3)),
        )

    def position_one(self, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.p0 + sigma * self.d, self.d, _ZERO3

    def position_floats(self, sigma: float) -> tuple[Floats3, Floats3, Floats3]:
        (x, y, z), (dx, dy, dz) = self._p0, self._d
        return (x + sigma * dx, y + sigma * dy, z + sigma * dz), self._d, (0.0, 0.0, 0.0)


class Arc(Segment):
    """Circular arc from ``p0`` through ``via`` to ``p1``, orientation slerp ``R0 -> R1``."""

    def __init__(
        self, p0: np.ndarray, via: np.ndarray, p1: np.ndarray, R0: np.ndarray, R1: np.ndarray
    ) -> None:
        self.p0, self.via, self.p1 = p0, via, p1
        a, b = p0 - p1, via - p1
        axb = np.cross(a, b)
        nn = float(axb @ axb)
        if nn < 1e-18 * max(float(a @ a) * float(b @ b), 1e-30):
            raise InputError("via", via.tolist(), "start, via and end lie on a line; use a line")
        self.center = p1 + np.cross(float(a @ a) * b - float(b @ b) * a, axb) / (2.0 * nn)
        self.radius = float(np.linalg.norm(p0 - self.center))
        normal = np.cross(via - p0, p1 - via)
        normal /= np.linalg.norm(normal)
        self.e1 = (p0 - self.center) / self.radius
        self.e2 = np.cross(normal, self.e1)
        rel = p1 - self.center
        self.theta = float(np.arctan2(rel @ self.e2, rel @ self.e1)) % (2 * np.pi)
        self._c, self._e1, self._e2 = _floats3(self.center), _floats3(self.e1), _floats3(self.e2)
        super().__init__(R0, R1, self.radius * self.theta)

    def position(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th = self.theta * sigma
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        r, w = self.radius, self.theta
        return (
            self.center + r * (c * self.e1 + s * self.e2),
            r * w * (-s * self.e1 + c * self.e2),
            -r * w * w * (c * self.e1 + s * self.e2),
        )

    def position_one(self, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th = self.theta * sigma
        c, s = math.cos(th), math.sin(th)
        r, w = self.radius, self.theta
        radial = c * self.e1 + s * self.e2
        return (
            self.center + r * radial,
            (r * w) * (c * self.e2 - s * self.e1),
            (-r * w * w) * radial,
        )

    def position_floats(self, sigma: float) -> tuple[Floats3, Floats3, Floats3]:
        # position_one written out per coordinate (the same operations).
        th = self.theta * sigma
        c, s = math.cos(th), math.sin(th)
        r, w = self.radius, self.theta
        rw, rww = r * w, -r * w * w
        (cx, cy, cz), (ax, ay, az), (bx, by, bz) = self._c, self._e1, self._e2
        ux, uy, uz = c * ax + s * bx, c * ay + s * by, c * az + s * bz
        return (
            (cx + r * ux, cy + r * uy, cz + r * uz),
            (rw * (c * bx - s * ax), rw * (c * by - s * ay), rw * (c * bz - s * az)),
            (rww * ux, rww * uy, rww * uz),
        )


class CartesianRun(Trajectory):
    """Segments traversed by one time law over their summed path length."""

    space = "pose"

    def __init__(self, segments: Sequence[Segment], duration: float, law: TimeLaw) -> None:
        self.segments = list(segments)
        self.law = law
        self._T = check_duration(duration)
        lams = np.array([s.lam for s in self.segments])
        self._cum = np.concatenate([[0.0], np.cumsum(lams)])
        self._cum_list = self._cum.tolist()
        self.total = float(self._cum[-1])

    @property
    def duration(self) -> float:
        return self._T

    @property
    def dim(self) -> int:
        return 6

    def _at(self, t: float) -> Sample:
        # The per-period path in plain floats: _eval's numbers to rounding, one array.
        T, L = self._T, self.total
        p, dp, ddp = self.law.scalar(t / T)
        s = L * p
        segs = self.segments
        i = 0
        if len(segs) > 1:
            i = min(max(bisect.bisect_right(self._cum_list, s) - 1, 0), len(segs) - 1)
        seg = segs[i]
        sigma = min(max((s - self._cum_list[i]) / seg.lam, 0.0), 1.0)
        sd, sdd = L * dp / (T * seg.lam), L * ddp / (T * T * seg.lam)
        (px, py, pz), (ax, ay, az), (bx, by, bz) = seg.position_floats(sigma)
        wx, wy, wz = seg._omega
        sd2 = sd * sd
        rot: tuple[float, ...]
        if seg._turns:
            th = sigma * seg._angle
            sn, vc = math.sin(th), 1.0 - math.cos(th)
            R, A, B = seg._R0_floats, seg._R0K, seg._R0K2
            rot = (
                R[0] + sn * A[0] + vc * B[0],
                R[1] + sn * A[1] + vc * B[1],
                R[2] + sn * A[2] + vc * B[2],
                R[3] + sn * A[3] + vc * B[3],
                R[4] + sn * A[4] + vc * B[4],
                R[5] + sn * A[5] + vc * B[5],
                R[6] + sn * A[6] + vc * B[6],
                R[7] + sn * A[7] + vc * B[7],
                R[8] + sn * A[8] + vc * B[8],
            )
        else:
            rot = seg._R0_floats
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
        # One buffer: pose (16), velocity (6), acceleration (6); the sample's arrays view it.
        buf = np.array(
            (
                r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz, 0.0, 0.0, 0.0, 1.0,
                ax * sd, ay * sd, az * sd, wx * sd, wy * sd, wz * sd,
                bx * sd2 + ax * sdd, by * sd2 + ay * sdd, bz * sd2 + az * sdd,
                wx * sdd, wy * sdd, wz * sdd,
            )
        )  # fmt: skip
        pose, vel, acc = buf[:16].reshape(4, 4), buf[16:22], buf[22:]
        return _tuple_new(Sample, (pose, vel, acc))

    def _eval(self, t: np.ndarray) -> Sample:
        T, L = self._T, self.total
        p, dp, ddp = self.law(t / T)
        s, ds, dds = L * p, L * dp / T, L * ddp / T**2
        idx = np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self.segments) - 1)
        k = len(t)
        pose = np.broadcast_to(np.eye(4), (k, 4, 4)).copy()
        vel = np.empty((k, 6))
        acc = np.empty((k, 6))
        for i in np.unique(idx):
            seg = self.segments[i]
            sel = idx == i
            sigma = np.clip((s[sel] - self._cum[i]) / seg.lam, 0.0, 1.0)
            sd, sdd = ds[sel] / seg.lam, dds[sel] / seg.lam
            pos, d1, d2 = seg.position(sigma)
            pose[sel, :3, 3] = pos
            pose[sel, :3, :3] = seg.rotation(sigma)
            vel[sel, :3] = d1 * sd[:, None]
            vel[sel, 3:] = seg.omega_dir * sd[:, None]
            acc[sel, :3] = d2 * (sd * sd)[:, None] + d1 * sdd[:, None]
            acc[sel, 3:] = seg.omega_dir * sdd[:, None]
        return Sample(pose, vel, acc)


def _runs(segments: Sequence[Segment]) -> list[list[Segment]]:
    runs = [[segments[0]]]
    for prev, seg in itertools.pairwise(segments):
        if np.max(np.abs(prev.end_rates() - seg.start_rates())) < _JOIN_TOL:
            runs[-1].append(seg)
        else:
            runs.append([seg])
    return runs


def plan_path(
    start_pose: Any,
    segments: Sequence[dict[str, Any]],
    duration: float | None = None,
    profile: str = "quintic",
    *,
    speed: float | None = None,
    acceleration: float | None = None,
) -> Trajectory:
    """A Cartesian path from ``start_pose`` (4, 4) through ``segments``.

    Each segment is ``{"kind": "line", "to": pose_or_xyz}`` or
    ``{"kind": "arc", "via": xyz, "to": pose_or_xyz}``; a bare ``xyz`` keeps the
    current orientation. Timing: ``duration`` [s] in all (shared among runs in
    proportion to their path length), or the shortest within a path ``speed``
    [m/s] and tangential ``acceleration`` [m/s^2].
    """
    pose = _pose(start_pose, "start_pose")
    p, R = pose[:3, 3].copy(), pose[:3, :3].copy()
    segs: list[Segment] = []
    for i, spec in enumerate(segments):
        kind = spec.get("kind", "line")
        target = spec.get("to")
        if target is None:
            raise InputError(f"segments[{i}].to", None, "required")
        arr = np.asarray(target, dtype=float) if not isinstance(target, dict) else None
        if arr is not None and arr.shape == (3,):
            p1, R1 = _vec3(arr, f"segments[{i}].to"), R
        else:
            T1 = _pose(target, f"segments[{i}].to")
            p1, R1 = T1[:3, 3].copy(), T1[:3, :3].copy()
        if kind == "line":
            segs.append(Line(p, p1, R, R1))
        elif kind == "arc":
            segs.append(Arc(p, _vec3(spec.get("via"), f"segments[{i}].via"), p1, R, R1))
        else:
            raise InputError(f"segments[{i}].kind", kind, "expected 'line' or 'arc'")
        p, R = p1, R1
    if not segs:
        raise InputError("segments", segments, "need at least one segment")
    runs = _runs(segs)
    lengths = [sum(s.lam for s in run) for run in runs]
    parts: list[Trajectory] = []
    for run, L in zip(runs, lengths, strict=True):
        law = time_law(profile)
        if duration is not None:
            T = check_duration(duration) * L / sum(lengths)
        elif speed is not None and acceleration is not None:
            T = law.min_duration(
                np.array([L]),
                np.array([check_duration(speed, "speed")]),
                np.array([check_duration(acceleration, "acceleration")]),
            )
        else:
            raise InputError("duration", None, "give a duration, or speed and acceleration")
        parts.append(CartesianRun(run, T, law))
    return parts[0] if len(parts) == 1 else Sequenced(parts)


def plan_line(
    start_pose: Any, end_pose: Any, duration: float, profile: str = "quintic", **options: Any
) -> Trajectory:
    """Straight line in position, slerp in orientation, over ``duration`` [s] with ``profile``."""
    end_pose = _pose(end_pose, "end_pose")
    return plan_path(start_pose, [{"kind": "line", "to": end_pose}], duration, profile, **options)


def plan_arc(
    start_pose: Any,
    via: Any,
    end_pose: Any,
    duration: float,
    profile: str = "quintic",
    **options: Any,
) -> Trajectory:
    """Circular arc from ``start_pose`` through the point ``via`` to ``end_pose``."""
    end_pose = _pose(end_pose, "end_pose")
    return plan_path(
        start_pose, [{"kind": "arc", "via": via, "to": end_pose}], duration, profile, **options
    )


class TaskFromJoint(Trajectory):
    """The end-effector motion of a joint trajectory: ``fk(q)``, ``J q'``, ``J q'' + J' q'``."""

    space = "pose"

    def __init__(self, joint: Trajectory, robot: Robot) -> None:
        if joint.dim != robot.n:
            raise InputError("joint trajectory", joint.dim, f"must have {robot.n} joints")
        self.joint = joint
        self.robot = robot

    @property
    def duration(self) -> float:
        return self.joint.duration

    @property
    def dim(self) -> int:
        return 6

    def _at(self, t: float) -> Sample:
        q, v, a = self.joint._at(t)
        r = self.robot
        J = r.jacobian(q)
        return Sample(r.fk(q), J @ v, J @ a + r.jacobian_dot_times_v(q, v))

    def _eval(self, t: np.ndarray) -> Sample:
        s = self.joint._eval(t)
        r = self.robot
        pose = np.array([r.fk(q) for q in s.pos])
        vel = np.array([r.jacobian(q) @ v for q, v in zip(s.pos, s.vel, strict=True)])
        acc = np.array(
            [
                r.jacobian(q) @ a + r.jacobian_dot_times_v(q, v)
                for q, v, a in zip(s.pos, s.vel, s.acc, strict=True)
            ]
        )
        return Sample(pose, vel, acc)


def check_reachable(
    traj: Trajectory, robot: Robot, q0: Any, samples: int = 25, name: str = "trajectory"
) -> np.ndarray:
    """Follow ``traj`` with inverse kinematics from ``q0``; the joint values at the end.

    Raises UnreachableError naming ``name`` and the time of the first pose out of reach.
    """
    q = robot.check_q(q0, "q0")
    for t in np.linspace(0.0, traj.duration, samples):
        pose = traj.at(float(t)).pos
        try:
            q = robot.ik(pose, q0=q, restarts=5).q
        except UnreachableError:
            raise UnreachableError(
                f"{name}: the pose at t = {t:.3f} s (position {np.round(pose[:3, 3], 4).tolist()} m) "
                f"is out of reach of {robot.name!r}; move the target closer"
            ) from None
    return q
