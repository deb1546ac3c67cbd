"""Joint position limits in every controller (SPEC §9): a potential in the null space and a
hard guard on the next period's joint velocity.

**Potential.** Inside a band of width ``m_q`` (``joint_limits.margin``) of a position
limit, a joint-space repulsion pushes the joint back:

    tau_q,i = -K_q (1/(q_max,i - q_i) - 1/m_q)     q_max,i - q_i < m_q
    tau_q,i = +K_q (1/(q_i - q_min,i) - 1/m_q)     q_i - q_min,i < m_q

zero outside the band and continuous at its edge (the distance is floored at
``m_q / 20``, where the torque is ``19 K_q / m_q``). It is added to the obstacles'
``tau_v`` before the null-space projection, ``f_N = N (tau_v + tau_q)``, so it moves the
self-motion through the same mass-damping filter and never the task.

**Guard.** Whatever the null space and the emergency do, each joint's velocity after
the next period, ``v' = q' + q'' h``, is held to what still lets the joint stop before
its limit at its deceleration capability ``a_max``: with ``d = q_max - q`` the distance
left, the position after the period ``q + v' h`` and braking from ``v'`` at ``a_max``
(``v'^2 / (2 a_max)`` further), ``v' h + v'^2/(2 a_max) <= d``, i.e.

    v' <= -a_max h + sqrt((a_max h)^2 + 2 a_max d)       (d >= 0)
    v' <= d / T_BACK                                    (d < 0: back inside)

(``sqrt(2 a_max d)`` of the velocity-damper literature, made exact for the period), and
the mirror at ``q_min``. A binding guard is flagged ``at_joint_limit``: it may cost task
accuracy, never a limit. The guard is inactive (costs one comparison) while a joint is
farther from its limits than it can travel at ``dq_max`` before stopping.
"""

from __future__ import annotations

import math
from operator import sub
from typing import TYPE_CHECKING

import numpy as np

from elbowroom.control.config import JointLimitOptions
from elbowroom.errors import InputError

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot

__all__ = ["T_BACK", "JointLimitTerm", "default_deceleration"]

#: Time constant [s] with which the guard brings a joint that is past its limit back.
T_BACK = 0.1
#: Ceiling of the default deceleration capability [rad/s^2].
A_MAX_CAP = 10.0


def default_deceleration(robot: Robot, samples: int = 32, seed: int = 0) -> np.ndarray:
    """Per joint ``min(A_MAX_CAP, tau_max,i / (4 max_q M_ii(q)))`` [rad/s^2]: a quarter of the
    torque for braking (the rest for gravity, the task, the emergency's yield and the
    coupling through ``M``: when other joints saturate, clipping their torque changes this
    joint's acceleration too), at the largest inertia seen over ``samples``
    configurations within the limits (and the zero configuration)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -math.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, math.pi)
    m_ii = np.zeros(robot.n)
    for k in range(samples + 1):
        q = np.clip(np.zeros(robot.n), lo, hi) if k == 0 else rng.uniform(lo, hi)
        m_ii = np.maximum(m_ii, np.diag(robot.mass_matrix(q)))
    tau = np.where(np.isfinite(robot.tau_max), robot.tau_max, np.inf)
    with np.errstate(divide="ignore"):
        a = np.where(m_ii > 0, tau / (4.0 * np.maximum(m_ii, 1e-12)), np.inf)
    return np.minimum(a, A_MAX_CAP)


class JointLimitTerm:
    """The potential and the guard for one robot (module docstring).

    Args:
        robot: the model (``q_min``, ``q_max``, ``dq_max``, the mass matrix for the
            default ``a_max``).
        options: :class:`~elbowroom.control.config.JointLimitOptions`.
        period: control period ``h`` [s].

    Attributes:
        active: False when disabled or when no joint has a finite limit (then the
            controller skips the term entirely).
    """

    def __init__(self, robot: Robot, options: JointLimitOptions, period: float) -> None:
        n = robot.n
        self.n = n
        self.h = float(period)
        lo = np.asarray(robot.q_min, dtype=float)
        hi = np.asarray(robot.q_max, dtype=float)
        self.active = bool(options.enabled and (np.isfinite(lo).any() or np.isfinite(hi).any()))
        self.K = float(options.K)
        span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
        margin = np.minimum(float(options.margin), 0.25 * span)
        if options.a_max is None:
            a_max = default_deceleration(robot)
        else:
            a_max = np.asarray(options.a_max, dtype=float).ravel()
            if a_max.size == 1:
                a_max = np.full(n, float(a_max[0]))
            elif a_max.size != n:
                raise InputError(
                    "joint_limits.a_max", options.a_max, f"expected 1 or {n} values [rad/s^2]"
                )
        dq_max = np.where(np.isfinite(robot.dq_max), robot.dq_max, np.inf)
        # Farther than this from a limit, the guard allows at least dq_max.
        free = dq_max * self.h + dq_max * dq_max / (2.0 * a_max)
        self._lo: list[float] = lo.tolist()
        self._hi: list[float] = hi.tolist()
        self._margin: list[float] = margin.tolist()
        self._a: list[float] = a_max.tolist()
        self._free: list[float] = free.tolist()
        self.a_max = a_max
        # Inside [lo_in, hi_in] a joint is outside its band and its guard cannot bind.
        reach = np.maximum(margin, free)
        self._lo_in: list[float] = (lo + reach).tolist()
        self._hi_in: list[float] = (hi - reach).tolist()

    # ------------------------------------------------------------------ queries
    def near(self, q: list[float]) -> bool:
        """True when some joint is inside its band or within reach of its guard (the
        potential or the guard may act); False: neither can, the step may skip both."""
        # Two C-level passes: cheaper than a Python loop over the joints.
        return max(map(sub, self._lo_in, q)) > 0.0 or max(map(sub, q, self._hi_in)) > 0.0

    def torque(self, q: list[float]) -> np.ndarray | None:
        """``tau_q`` (n,) [N m], or None when no joint is inside its band (the common case)."""
        K = self.K
        if K <= 0.0:
            return None
        out: list[float] | None = None
        for i, (x, lo, hi, m) in enumerate(zip(q, self._lo, self._hi, self._margin, strict=True)):
            dh, dl = hi - x, x - lo
            if dh < m:
                v = -K * (1.0 / max(dh, 0.05 * m) - 1.0 / m)
            elif dl < m:
                v = K * (1.0 / max(dl, 0.05 * m) - 1.0 / m)
            else:
                continue
            if out is None:
                out = [0.0] * self.n
            out[i] = v
        return None if out is None else np.array(out)

    def bound(self, i: int, d: float) -> float:
        """The guard's largest next velocity toward a limit ``d`` away [rad/s] (module docstring)."""
        if d < 0.0:
            return d / T_BACK
        ah = self._a[i] * self.h
        return -ah + math.sqrt(ah * ah + 2.0 * self._a[i] * d)

    def _window(self, i: int, x: float, lim: float) -> tuple[float, float, bool, bool]:
        """``(low, up, guard_low, guard_up)``: joint ``i``'s next-velocity window at position
        ``x`` within ``+-lim``, and whether the guard set each side."""
        up, low = lim, -lim
        g_up = g_low = False
        free = self._free[i]
        dh = self._hi[i] - x
        if dh < free:
            b = self.bound(i, dh)
            if b < up:
                up, g_up = b, True
        dl = x - self._lo[i]
        if dl < free:
            b = -self.bound(i, dl)
            if b > low:
                low, g_low = b, True
        if low > up:  # both limits within reach (a tiny range): stop between them
            low = up = 0.5 * (low + up)
        return low, up, g_low, g_up

    def velocity_window(
        self, q: list[float], dq_max: list[float] | None
    ) -> tuple[list[float], list[float], bool]:
        """``(lower, upper, binding)``: per joint the velocity window of the next period
        [rad/s], the guard's bounds within ``+-dq_max``; ``binding`` when the guard narrowed
        some joint's window below its velocity limit (velocity-level controllers, the QP)."""
        lower: list[float] = []
        upper: list[float] = []
        binding = False
        for i, x in enumerate(q):
            low, up, g_low, g_up = self._window(i, x, math.inf if dq_max is None else dq_max[i])
            binding = binding or g_low or g_up
            lower.append(low)
            upper.append(up)
        return lower, upper, binding

    def limit_acceleration(
        self, q: list[float], dq: list[float], ddq: list[float], dq_max: list[float] | None
    ) -> tuple[bool, bool]:
        """Hold ``ddq`` (in place) so that ``q' + q'' h`` stays in each joint's window;
        ``(velocity_limited, position_limited)``: which bound was binding."""
        h = self.h
        vel_hit = pos_hit = False
        lo_l, hi_l, free_l = self._lo, self._hi, self._free
        for i, v in enumerate(dq):
            lim = math.inf if dq_max is None else dq_max[i]
            x = q[i]
            if hi_l[i] - x < free_l[i] or x - lo_l[i] < free_l[i]:
                low, up, g_low, g_up = self._window(i, x, lim)
            else:
                low, up, g_low, g_up = -lim, lim, False, False
            nxt = v + ddq[i] * h
            if nxt > up:
                ddq[i] = (up - v) / h
                pos_hit = pos_hit or g_up
                vel_hit = vel_hit or not g_up
            elif nxt < low:
                ddq[i] = (low - v) / h
                pos_hit = pos_hit or g_low
                vel_hit = vel_hit or not g_low
        return vel_hit, pos_hit
