"""Random starts and end-effector motions of sweep cases, and the planned path they imply.

A case starts from a random configuration inside the joint limits (with a
margin), away from singularities, above the floor and not folded into itself,
and moves its end effector along a random line or arc (a ``[[trajectory]]``
entry of kind ``line`` or ``arc``, quintic profile). The duration comes from
the robot's velocity limits with margin: the path is followed with inverse
kinematics at normalised time, and the duration is the least that keeps every
joint under half its velocity limit and half a nominal acceleration
(``2 dq_max`` [rad/s^2]), the end effector under 0.3 m/s, and at least a drawn
floor (2.5-4.5 s; 2-3 s in short suites).

:class:`Plan` is that motion as the obstacle generators see it: the joint path
``q(t)`` without avoidance (followed by inverse kinematics from ``q0``, held at
the end), the arm's capsules along it, and the *rigid* part of the arm: the
points that no self-motion can move (mobility below
:data:`RIGID_MOBILITY` m/rad in the null space of the task Jacobian), such as
the base and, for a pose task, the link carrying the end effector. An obstacle
that comes within ``d_safe`` of the rigid part cannot be avoided.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from elbowroom.errors import ElbowroomError
from elbowroom.robot.parts import LinkCapsule
from elbowroom.scene.proximity import ArmGeometry, arm_geometry

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scene.obstacles import Obstacle

__all__ = [
    "RIGID_MOBILITY",
    "ROBOTS",
    "Plan",
    "Target",
    "builtin_robot",
    "draw_plan",
    "rnd",
    "unit",
]

#: The sweep's robots and their task spaces.
ROBOTS: dict[str, str] = {"seed7": "pose", "panda": "pose", "iiwa14": "pose", "seed5": "position"}

#: Joint-limit margin of the random start [rad].
START_MARGIN = 0.35
#: Joint-limit margin kept along the planned path [rad].
PATH_MARGIN = 0.1
#: Fraction of the velocity (and nominal acceleration) limits the planned path may use.
LIMIT_FRACTION = 0.5
#: Peak end-effector speed of a planned path [m/s].
EE_SPEED = 0.3
#: Points whose null-space mobility is below this are rigid [m/rad].
RIGID_MOBILITY = 0.05
#: Inverse-kinematics samples along a path.
SAMPLES = 31


def rnd(x: Any) -> Any:
    """``x`` (a number or nested sequence of numbers) as Python floats rounded to 1e-6."""
    if isinstance(x, (list, tuple, np.ndarray)):
        return [rnd(v) for v in x]
    v = round(float(x), 6)
    return 0.0 if v == 0.0 else v


def unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|``."""
    return np.asarray(v, dtype=float) / float(np.linalg.norm(v))


def _random_unit(rng: np.random.Generator) -> np.ndarray:
    return unit(rng.normal(size=3))


def perpendicular(rng: np.random.Generator, axis: np.ndarray) -> np.ndarray:
    """A random unit vector perpendicular to ``axis``."""
    a = unit(axis)
    while True:
        v = rng.normal(size=3)
        v -= (v @ a) * a
        if np.linalg.norm(v) > 1e-3:
            return unit(v)


@functools.cache
def builtin_robot(name: str) -> Robot:
    """The built-in robot ``name`` (built once)."""
    from elbowroom.robot.library import builtin

    return builtin(name)


def _null_basis(robot: Robot, q: np.ndarray) -> np.ndarray:
    """An orthonormal basis (n, r) of the null space of the task Jacobian at ``q``."""
    J = robot.jacobian(q, task=robot.task)
    _, _, vt = np.linalg.svd(J)
    return np.asarray(vt[J.shape[0] :].T)


def _segment_distance(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> float:
    """Distance between segments, sampled (enough for a folding check)."""
    s = np.linspace(0.0, 1.0, 12)[:, None]
    pa = a0 + s * (a1 - a0)
    pb = b0 + s * (b1 - b0)
    return float(np.min(np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)))


@dataclass(frozen=True)
class Target:
    """A point on the arm's surface at time ``t`` of the plan.

    ``axis_point`` is on the capsule's axis, ``normal`` the unit direction from it
    out through the surface (perpendicular to the axis), ``radius`` the capsule's.
    """

    t: float
    capsule: int
    link: str
    axis_point: np.ndarray
    axis: np.ndarray
    normal: np.ndarray
    radius: float
    mobility: float

    def outside(self, distance: float) -> np.ndarray:
        """The point ``distance`` [m] beyond the surface along the normal."""
        return np.asarray(self.axis_point + self.normal * (self.radius + distance))


class Plan:
    """A case's start and end-effector motion, followed without avoidance."""

    def __init__(self, robot_name: str, q0: np.ndarray, entry: dict[str, Any], qs: np.ndarray):
        self.robot_name = robot_name
        self.robot = builtin_robot(robot_name)
        self.q0 = q0
        self.entry = entry
        self.duration = float(entry["duration"])
        self.times = np.linspace(0.0, self.duration, len(qs))
        self.qs = qs
        self.geo = arm_geometry(self.robot)
        self.rigid = self._rigid_geometry()

    # ------------------------------------------------------------- the path
    def q_at(self, t: float) -> np.ndarray:
        """Planned configuration at ``t`` [s] (linear between samples, held after the end)."""
        t = min(max(t, 0.0), self.duration)
        k = min(int(t / self.duration * (len(self.qs) - 1)), len(self.qs) - 2)
        w = t / self.duration * (len(self.qs) - 1) - k
        return np.asarray((1.0 - w) * self.qs[k] + w * self.qs[k + 1])

    def ee_at(self, t: float) -> np.ndarray:
        """Planned end-effector position at ``t`` [s]."""
        return np.asarray(self.robot.fk(self.q_at(t))[:3, 3])

    @staticmethod
    def check_times(t_end: float, dt: float = 0.05) -> np.ndarray:
        """Times [s] at which a case's obstacles are checked, 0 to ``t_end``."""
        return np.linspace(0.0, t_end, max(2, math.ceil(t_end / dt) + 1))

    # ------------------------------------------------------------ distances
    def distance(self, obstacles: Any, t: float, *, rigid: bool = False) -> float:
        """Least distance [m] of ``obstacles`` at ``t`` to the (rigid part of the) planned arm."""
        geo = self.rigid if rigid else self.geo
        if geo is None or not len(obstacles):
            return math.inf
        return float(geo.query(self.q_at(t), obstacles, t).min_distance)

    def least(
        self, obstacles: list[Obstacle], t_end: float, *, rigid: bool = False, t0: float = 0.0
    ) -> float:
        """Least :meth:`distance` over the check times in ``[t0, t_end]``."""
        from elbowroom.scene.obstacles import obstacle_set

        group = obstacle_set(obstacles)
        times = self.check_times(t_end)
        return min(self.distance(group, float(t), rigid=rigid) for t in times if t >= t0)

    # ------------------------------------------------------------- mobility
    def mobility(
        self, q: np.ndarray, link: int, point: np.ndarray, null: np.ndarray | None = None
    ) -> np.ndarray:
        """``J_p N`` (3, r): how the null space moves a world ``point`` on ``link`` at ``q``."""
        Jp = self.robot.point_jacobian(q, link, point, world=True)
        return np.asarray(Jp @ (_null_basis(self.robot, q) if null is None else null))

    def _rigid_geometry(self) -> ArmGeometry | None:
        caps: list[LinkCapsule] = []
        us = np.linspace(0.0, 1.0, 5)
        states = [
            (q, self.geo.capsules_world(q), _null_basis(self.robot, q))
            for q in (self.q0, self.qs[-1])
        ]
        for i, c in enumerate(self.geo.capsules):
            rigid = []
            for u in us:
                flags = []
                for q, (A, B, _), null in states:
                    p = A[i] + u * (B[i] - A[i])
                    M = self.mobility(q, c.link, p, null)
                    flags.append(np.linalg.norm(M, 2) < RIGID_MOBILITY)
                rigid.append(any(flags))
            for k, u in enumerate(us):
                if not rigid[k]:
                    continue
                nxt = k + 1 < len(us) and rigid[k + 1]
                prev = k > 0 and rigid[k - 1]
                if prev and not nxt:
                    continue
                u1 = us[k + 1] if nxt else u
                a = c.a + u * (c.b - c.a)
                b = c.a + u1 * (c.b - c.a)
                caps.append(LinkCapsule(link=c.link, joint=c.joint, a=a, b=b, radius=c.radius))
        return ArmGeometry(self.robot, caps) if caps else None

    def rigid_points(self, t: float) -> list[tuple[np.ndarray, float]]:
        """The rigid part's segment midpoints at ``t`` on the end effector's link, with radii."""
        if self.rigid is None:
            return []
        A, B, r = self.rigid.capsules_world(self.q_at(t))
        last = max(int(c.link) for c in self.rigid.capsules)
        return [
            (0.5 * (A[i] + B[i]), float(r[i]))
            for i, c in enumerate(self.rigid.capsules)
            if int(c.link) == last
        ]

    def _at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(q, A, B, r, null)``: the planned configuration at ``t``, its capsules and null basis."""
        q = self.q_at(t)
        A, B, r = self.geo.capsules_world(q)
        return q, A, B, r, _null_basis(self.robot, q)

    def _link_point(
        self, rng: np.random.Generator, A: np.ndarray, B: np.ndarray, lo: float, hi: float
    ) -> tuple[int, np.ndarray, np.ndarray, int] | None:
        """A random capsule at least 0.05 m long and a point ``lo..hi`` along its axis:
        ``(capsule, axis, point, link)``, or None for a shorter one."""
        i = int(rng.integers(len(A)))
        length = float(np.linalg.norm(B[i] - A[i]))
        if length < 0.05:
            return None
        axis = (B[i] - A[i]) / length
        p = A[i] + rng.uniform(lo, hi) * (B[i] - A[i])
        return i, axis, p, int(self.geo.capsules[i].link)

    def target(
        self, rng: np.random.Generator, t: float, min_mobility: float = 0.1, tries: int = 30
    ) -> Target | None:
        """A random surface point of a link at ``t`` that self-motion can move along its normal."""
        q, A, B, r, null = self._at(t)
        for _ in range(tries):
            picked = self._link_point(rng, A, B, 0.15, 0.85)
            if picked is None:
                continue
            i, axis, p, link = picked
            n = perpendicular(rng, axis)
            mob = float(np.linalg.norm(n @ self.mobility(q, link, p, null)))
            if mob >= min_mobility:
                return Target(t, i, self.robot.link_names[link], p, axis, n, float(r[i]), mob)
        return None

    def escape_target(
        self, rng: np.random.Generator, t: float, min_mobility: float = 0.08, tries: int = 30
    ) -> Target | None:
        """A random surface point of a link at ``t``, its normal along the point's main
        null-space direction (the way self-motion moves it most, at least ``min_mobility``)."""
        q, A, B, r, null = self._at(t)
        for _ in range(tries):
            picked = self._link_point(rng, A, B, 0.3, 0.9)
            if picked is None:
                continue
            i, axis, p, link = picked
            U, S, _ = np.linalg.svd(self.mobility(q, link, p, null))
            u = U[:, 0] - (U[:, 0] @ axis) * axis
            if S[0] < min_mobility or np.linalg.norm(u) < 0.5:
                continue
            n = unit(u) * (1.0 if rng.random() < 0.5 else -1.0)
            mob = float(np.linalg.norm(n @ self.mobility(q, link, p, null)))
            return Target(t, i, self.robot.link_names[link], p, axis, n, float(r[i]), mob)
        return None


# ------------------------------------------------------------------ drawing


@functools.cache
def _fold_pairs(robot_name: str) -> tuple[tuple[int, int], ...]:
    """Capsule pairs that are apart at mid-range: the ones a folded arm would bring together."""
    robot = builtin_robot(robot_name)
    A, B, r = arm_geometry(robot).capsules_world(0.5 * (robot.q_min + robot.q_max))
    return tuple(
        (i, j)
        for i in range(len(A))
        for j in range(i + 1, len(A))
        if _segment_distance(A[i], B[i], A[j], B[j]) > r[i] + r[j] + 0.02
    )


def _good_start(robot: Robot, q: np.ndarray) -> bool:
    geo = arm_geometry(robot)
    A, B, r = geo.capsules_world(q)
    ee = robot.fk(q)[:3, 3]
    if ee[2] < 0.1 or math.hypot(ee[0], ee[1]) < 0.25:
        return False
    if min(A[:, 2].min(), B[:, 2].min()) < -1e-6:
        return False
    for i, j in _fold_pairs(robot.name):
        if _segment_distance(A[i], B[i], A[j], B[j]) < r[i] + r[j]:
            return False
    s = np.linalg.svd(robot.jacobian(q, task=robot.task), compute_uv=False)
    return bool(s[-1] >= 0.05)


def _draw_start(robot: Robot, rng: np.random.Generator, tries: int = 200) -> np.ndarray | None:
    for _ in range(tries):
        q = np.array(rnd(robot.random_configuration(rng, START_MARGIN)))
        if _good_start(robot, q):
            return q
    return None


def _follow(robot: Robot, traj: Any, q0: np.ndarray) -> np.ndarray | None:
    """Joint samples (SAMPLES, n) following ``traj`` (duration 1) by inverse kinematics."""
    q = q0
    out = [q0]
    lo, hi = robot.q_min + PATH_MARGIN, robot.q_max - PATH_MARGIN
    for tau in np.linspace(0.0, 1.0, SAMPLES)[1:]:
        try:
            q = robot.ik(traj.at(float(tau)).pos, q0=q, restarts=0).q
        except ElbowroomError:
            return None
        if np.any(q < lo) or np.any(q > hi) or np.max(np.abs(q - out[-1])) > 0.3:
            return None
        out.append(q)
    return np.array(out)


def _duration(robot: Robot, qs: np.ndarray, length: float) -> float:
    """Least duration [s] keeping joints and end effector within the margins."""
    dtau = 1.0 / (len(qs) - 1)
    v = np.abs(np.diff(qs, axis=0)) / dtau
    a = np.abs(np.diff(qs, 2, axis=0)) / dtau**2
    t_vel = float(np.max(v / (LIMIT_FRACTION * robot.dq_max)))
    t_acc = math.sqrt(float(np.max(a / (LIMIT_FRACTION * 2.0 * robot.dq_max))))
    return max(t_vel, t_acc, 1.875 * length / EE_SPEED)


def draw_plan(
    robot_name: str,
    rng: np.random.Generator,
    *,
    short: bool = False,
    length: tuple[float, float] | None = None,
    tries: int = 20,
) -> Plan | None:
    """A random start and end-effector motion of ``robot_name`` (None when none was found)."""
    from elbowroom.trajectory.cartesian import plan_path

    robot = builtin_robot(robot_name)
    q0 = _draw_start(robot, rng)
    if q0 is None:
        return None
    start = robot.fk(q0)
    p0 = start[:3, 3]
    lo_len, hi_len = length or ((0.08, 0.2) if short else (0.1, 0.35))
    floor_lo, floor_hi, cap = (2.0, 3.0, 4.0) if short else (2.5, 4.5, 6.0)
    for _ in range(tries):
        L = float(rng.uniform(lo_len, hi_len))
        d = _random_unit(rng)
        to = np.array(rnd(p0 + L * d))
        entry: dict[str, Any] = {"kind": "line", "to": to.tolist()}
        seg: dict[str, Any] = {"kind": "line", "to": to}
        path_length = L
        if rng.random() < 0.4:
            h = float(rng.uniform(0.2, 0.5)) * L
            via = np.array(rnd(p0 + 0.5 * L * d + h * perpendicular(rng, d)))
            entry = {"kind": "arc", "to": to.tolist(), "via": via.tolist()}
            seg = {"kind": "arc", "to": to, "via": via}
            path_length = L * (1.0 + 2.0 * (h / L) ** 2)
            if via[2] < 0.05:
                continue
        if to[2] < 0.05:
            continue
        try:
            traj = plan_path(start, [seg], duration=1.0, profile="quintic")
        except ElbowroomError:
            continue
        qs = _follow(robot, traj, q0)
        if qs is None:
            continue
        T = max(_duration(robot, qs, path_length), float(rng.uniform(floor_lo, floor_hi)))
        T = math.ceil(T * 10.0) / 10.0
        if cap < T:
            continue
        entry["duration"] = T
        entry["profile"] = "quintic"
        return Plan(robot_name, q0, entry, qs)
    return None
