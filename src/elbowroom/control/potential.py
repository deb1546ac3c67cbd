"""The virtual repulsive force and its joint torque (SPEC §4, seed eq. 14-16).

Magnitude (``d_lim < d_safe``; SPEC §4 resolves the seed's discontinuous eq. 15)::

    f_v(d) = 0                       d >= d_safe
           = K (1/d - 1/d_safe)      d_lim < d < d_safe
           = f_max                   d <= d_lim,     f_max = K (1/d_lim - 1/d_safe)

``K`` [N m] or ``f_max`` [N] is given (exactly one), the other follows, so the law
is continuous everywhere. It is the negative slope of the potential
``U(d) = integral_d^d_safe f_v(s) ds`` [J]::

    U(d) = 0                                            d >= d_safe
         = K (ln(d_safe/d) - (d_safe - d)/d_safe)       d_lim < d < d_safe
         = U(d_lim) + f_max (d_lim - d)                 d <= d_lim

Per obstacle ``j`` the force ``F_j = f_v(d_j) n_j`` [N] acts at the arm's
closest point ``p_j`` along the normal from the obstacle toward the arm; the
joint torque is ``tau_v = sum_j J_p(p_j)^T F_j`` [N m] (eq. 16), which equals
``-dV/dq`` for ``V(q) = sum_j U(d_j(q))`` because ``d d_j/dq = n_j^T J_p(p_j)``.
The self-motion force is ``f_N = N tau_v`` (r,) for a null-space basis ``N`` (r, n).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, overload

import numpy as np

from elbowroom.control.formulas import repulsive_magnitude
from elbowroom.errors import InputError

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scene.proximity import ArmGeometry, ArmProximity, ObstacleProximity

__all__ = [
    "RelativeVelocity",
    "Repulsion",
    "RepulsiveLaw",
    "relative_velocity",
    "repulsion",
    "repulsive_force",
    "repulsive_potential",
    "self_motion_force",
]


def _positive(value: Any, name: str, unit: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(name, value, f"expected a number > 0 [{unit}]") from None
    if not math.isfinite(x) or x <= 0.0:
        raise InputError(name, value, f"must be a finite number > 0 [{unit}]")
    return x


@dataclass(frozen=True, init=False)
class RepulsiveLaw:
    """The repulsive law ``f_v(d)`` of SPEC §4 with validated, resolved parameters.

    Args:
        d_safe: distance [m] below which the force acts (> d_lim).
        d_lim: distance [m] at and below which the force saturates (> 0).
        K: gain [N m]; give ``K`` or ``f_max``, not both.
        f_max: saturation force [N].

    After construction both ``K`` and ``f_max`` are set, with
    ``f_max = K (1/d_lim - 1/d_safe)``.
    """

    d_safe: float
    d_lim: float
    K: float
    f_max: float

    def __init__(
        self, d_safe: float, d_lim: float, K: float | None = None, f_max: float | None = None
    ) -> None:
        ds = _positive(d_safe, "d_safe", "m")
        dl = _positive(d_lim, "d_lim", "m")
        if dl >= ds:
            raise InputError("d_lim", d_lim, f"must be < d_safe = {ds!r} [m]")
        if (K is None) == (f_max is None):
            raise InputError(
                "K, f_max",
                (K, f_max),
                "give exactly one of K [N m] and f_max [N]; the other follows from continuity",
            )
        span = 1.0 / dl - 1.0 / ds
        if K is not None:
            k = _positive(K, "K", "N m")
            fm = k * span
        else:
            fm = _positive(f_max, "f_max", "N")
            k = fm / span
        object.__setattr__(self, "d_safe", ds)
        object.__setattr__(self, "d_lim", dl)
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "f_max", fm)

    @overload
    def force(self, d: float) -> float: ...
    @overload
    def force(self, d: np.ndarray) -> np.ndarray: ...
    def force(self, d: Any) -> Any:
        """``f_v(d)`` [N] for a distance or an array of distances [m] (same shape; ``inf`` gives 0)."""
        K, f_max, d_safe, d_lim = self.K, self.f_max, self.d_safe, self.d_lim
        if type(d) is float or type(d) is int:
            x = float(d)
            if x != x:
                raise InputError("d", d, "distance must not be NaN [m]")
            return repulsive_magnitude(x, K, f_max, d_safe, d_lim)
        arr = _distances(d)
        with np.errstate(divide="ignore"):
            mid = K * (1.0 / arr - 1.0 / d_safe)
        out = np.where(arr >= d_safe, 0.0, np.where(arr <= d_lim, f_max, mid))
        return float(out) if out.ndim == 0 else out

    __call__ = force

    @overload
    def potential(self, d: float) -> float: ...
    @overload
    def potential(self, d: np.ndarray) -> np.ndarray: ...
    def potential(self, d: Any) -> Any:
        """``U(d)`` [J] with ``-dU/dd = f_v(d)``, ``U = 0`` for ``d >= d_safe``."""
        K, f_max, d_safe, d_lim = self.K, self.f_max, self.d_safe, self.d_lim
        arr = _distances(d)
        u_lim = K * (math.log(d_safe / d_lim) - (d_safe - d_lim) / d_safe)
        with np.errstate(divide="ignore", invalid="ignore"):
            mid = K * (np.log(d_safe / arr) - (d_safe - arr) / d_safe)
        out = np.where(
            arr >= d_safe, 0.0, np.where(arr <= d_lim, u_lim + f_max * (d_lim - arr), mid)
        )
        return float(out) if out.ndim == 0 else out

    def total(self, distances: Any) -> float:
        """``sum_j f_v(d_j)`` [N], the summed repulsive force magnitude (SPEC §8)."""
        return float(np.sum(self.force(_distances(distances).reshape(-1))))


def _distances(d: Any) -> np.ndarray:
    try:
        arr = np.asarray(d, dtype=float)
    except (TypeError, ValueError):
        raise InputError("d", d, "expected distances [m]") from None
    if np.isnan(arr).any():
        raise InputError("d", d, "distances must not be NaN [m]")
    return arr


def repulsive_force(
    d: Any, *, d_safe: float, d_lim: float, K: float | None = None, f_max: float | None = None
) -> Any:
    """``f_v(d)`` [N] of SPEC §4, vectorized over ``d`` [m] (a float for a scalar ``d``).

    Exactly one of ``K`` [N m] and ``f_max`` [N]; ``0 < d_lim < d_safe`` [m].
    """
    return RepulsiveLaw(d_safe, d_lim, K, f_max).force(d)


def repulsive_potential(
    d: Any, *, d_safe: float, d_lim: float, K: float | None = None, f_max: float | None = None
) -> Any:
    """The potential ``U(d)`` [J] whose negative slope is :func:`repulsive_force`."""
    return RepulsiveLaw(d_safe, d_lim, K, f_max).potential(d)


class Repulsion(NamedTuple):
    """Result of :func:`repulsion` for m obstacles.

    ``tau`` (n,) [N m] is ``tau_v = sum_j J_p(p_j)^T F_j``; ``forces`` (m, 3) [N]
    are ``F_j = f_v(d_j) n_j``; ``magnitudes`` (m,) [N] are ``f_v(d_j)``;
    ``total`` [N] is their sum.
    """

    tau: np.ndarray
    forces: np.ndarray
    magnitudes: np.ndarray
    total: float


def _arrays(
    geo: ArmGeometry, proximity: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(distance, point_arm, normal, joint, velocity_obstacle) arrays from either result form."""
    from elbowroom.scene.proximity import ArmProximity

    if isinstance(proximity, ArmProximity):
        return (
            proximity.distance,
            proximity.point_arm,
            proximity.normal,
            proximity.joint,
            proximity.velocity_obstacle,
        )
    items = list(proximity)
    if not items:
        z = np.zeros((0, 3))
        return np.zeros(0), z, z, np.zeros(0, dtype=np.intp), z
    return (
        np.array([p.distance for p in items], dtype=float),
        np.array([p.point_arm for p in items], dtype=float),
        np.array([p.normal_obstacle_to_arm for p in items], dtype=float),
        geo.link_joints([p.link for p in items]),
        np.array([p.velocity_obstacle for p in items], dtype=float),
    )


def _geometry(robot: Robot | ArmGeometry) -> ArmGeometry:
    from elbowroom.scene.proximity import ArmGeometry, arm_geometry

    return robot if isinstance(robot, ArmGeometry) else arm_geometry(robot)


def repulsion(
    robot: Robot | ArmGeometry,
    q: Any,
    proximity: ArmProximity | Sequence[ObstacleProximity],
    law: RepulsiveLaw,
) -> Repulsion:
    """Forces ``F_j = f_v(d_j) n_j`` and the joint torque ``tau_v = sum_j J_p(p_j)^T F_j``.

    Args:
        robot: the robot (or an :class:`~elbowroom.scene.proximity.ArmGeometry` of it).
        q: the configuration (n,) the proximity was computed at.
        proximity: from :meth:`Robot.proximity` or :meth:`ArmGeometry.query`.
        law: the :class:`RepulsiveLaw`.

    Obstacles at ``d >= d_safe`` (and empty clouds, ``d = inf``) contribute
    nothing and cost no Jacobian.
    """
    geo = _geometry(robot)
    d, p, n, joint, _ = _arrays(geo, proximity)
    mag = law.force(d) if d.size else np.zeros(0)
    forces = mag[:, None] * np.where(np.isfinite(n), n, 0.0)
    active = mag > 0.0
    if active.any():
        tau = geo.joint_torque(q, p[active], joint[active], forces[active])
    else:
        geo.check_q(q)
        tau = np.zeros(geo.n)
    return Repulsion(tau, forces, mag, float(mag.sum()))


def self_motion_force(N: Any, tau_v: Any) -> np.ndarray:
    """``f_N = N tau_v`` (r,) [N m]: the repulsion on the self-motion coordinates.

    ``N`` (r, n) is the null-space basis (orthonormal rows, ``J N^T = 0``),
    ``tau_v`` (n,) the repulsive joint torque.
    """
    try:
        Na = np.asarray(N, dtype=float)
        t = np.asarray(tau_v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            "N, tau_v", (N, tau_v), "expected an (r, n) matrix and an (n,) vector"
        ) from None
    if Na.ndim != 2 or t.shape != (Na.shape[1],):
        raise InputError(
            "N", N, f"expected shape (r, n) with n = len(tau_v) = {t.size}, got {Na.shape}"
        )
    if not (np.all(np.isfinite(Na)) and np.all(np.isfinite(t))):
        raise InputError("N, tau_v", (N, tau_v), "must be finite")
    out: np.ndarray = Na @ t
    return out


class RelativeVelocity(NamedTuple):
    """Velocities at each obstacle's closest arm point (m obstacles).

    ``v_arm`` (m, 3) [m/s]: velocity of the arm point ``p_j`` (``J_p(p_j) dq``);
    ``v_obstacle`` (m, 3): the obstacle's velocity; ``v_rel = v_arm - v_obstacle``;
    ``distance_rate`` (m,) [m/s]: ``n_j . v_rel``, the rate of change of ``d_j``
    (negative when closing in). Rows of empty clouds (``d = inf``) are zero.
    """

    v_arm: np.ndarray
    v_obstacle: np.ndarray
    v_rel: np.ndarray
    distance_rate: np.ndarray


def relative_velocity(
    robot: Robot | ArmGeometry,
    q: Any,
    dq: Any,
    proximity: ArmProximity | Sequence[ObstacleProximity],
) -> RelativeVelocity:
    """Relative velocity of each closest arm point and its obstacle, and ``d d_j / dt``.

    ``d_j' = n_j . (J_p(p_j) dq - v_obstacle_j)``: the distance's gradient is
    ``n_j`` for the arm point and ``-n_j`` for the obstacle's translation.
    """
    geo = _geometry(robot)
    d, p, n, joint, v_obs = _arrays(geo, proximity)
    seen = np.isfinite(d)
    joint = np.where(seen, joint, -1)
    v_arm = geo.point_velocities(q, dq, np.where(seen[:, None], p, 0.0), joint)
    v_o = np.where(seen[:, None], v_obs, 0.0)
    v_rel = v_arm - v_o
    nn = np.where(seen[:, None], n, 0.0)
    rate = (nn * v_rel).sum(axis=1)
    return RelativeVelocity(v_arm, v_o, v_rel, rate)
