"""Disturbance observer for the torque-level controllers: the generalized-momentum residual.

The controller's model is ``M(q) q'' + C(q, q') q' + G(q) + d(q') = tau_a + tau_dist``,
with ``d`` the friction the model knows (the robot's own ``viscous`` and ``coulomb``)
and ``tau_dist`` (n,) [N m] everything it does not: unmodelled friction, an unknown
payload, an error in the link parameters, a contact. With the generalized momentum
``p = M(q) q'`` and ``M' = C + C^T`` (the skew-symmetry of ``M' - 2 C``) the model gives

    p' = tau_a + C^T q' - G - d + tau_dist

without ``q''``. The residual (De Luca's momentum observer)

    r(t) = K_O (p(t) - p(0) - int_0^t (tau_a + C^T q' - G - d + r) ds)

obeys ``r' = K_O (tau_dist - r)``: each joint's ``r`` is ``tau_dist`` through a
first-order low-pass of bandwidth ``K_O`` [1/s] (time constant ``1/K_O``), whatever
the controller does, from the measured ``q``, ``q'`` and the applied torque alone.
The controller subtracts it, ``tau_a = tau_model - r_hat``, which rejects
``tau_dist`` below ``K_O``.

Why this and not integral action: an integral of the joint-space or Cartesian error
sees a disturbance only once it has moved the arm, has to be tuned against the loop it
sits in (the inner loop's gains, the mass-damping self-motion) and winds up whenever
the error cannot close (an emergency stop, a torque limit). The null space of a
redundant arm makes this worse: the self-motion has no position reference, so an
integral there would fight the repulsion it is meant to let through. The residual
needs no error: it is the torque the model fails to explain, its dynamics do not
depend on the controller's gains, and it lets the self-motion follow ``f_N`` as the
mass-damping law intends. It costs one CRBA, one Coriolis matrix and one gravity
vector per period.

Discrete form, period ``T``. Over the period ``[t_{k-1}, t_k]`` the applied torque
``tau_{k-1}`` is held (the one commanded at ``t_{k-1}``, after clipping to
``tau_max``: what the plant applied), ``beta = C^T q' - G - d`` is integrated by the
trapezoid rule and the residual in the integrand is held at ``r_{k-1}``. Subtracting
two consecutive residuals gives the update

    w_k = (p_k - p_{k-1}) / T - tau_{k-1} - (beta_k + beta_{k-1}) / 2
    r_k = r_{k-1} + alpha (w_k - r_{k-1}),       alpha = 1 - exp(-K_O T)

``w_k`` is the period's mean unexplained torque; ``alpha = K_O T`` would be the
integral above by the rectangle rule, ``1 - exp(-K_O T)`` is the exact first-order
filter, so that a constant ``tau_dist`` is estimated as
``tau_dist (1 - exp(-K_O t_k))`` to rounding. Each ``|r_k,i|`` is held to
``max_fraction * tau_max,i``: the state is the estimate itself, so holding it leaves no
hidden integral to wind up, and an estimate the model cannot account for (a contact
pushing the arm, a missed period) cannot take more than that share of the drive.

The estimate of period ``k`` compensates the command of period ``k`` and is the one the
plant sees during ``[t_k, t_{k+1}]``: a disturbance is rejected one period after it is
measured. The observer assumes that the command it records with :meth:`applied` is
the torque applied over the next period: an actuation delay (``sim.delay``) or a period
the controller does not finish (a safe hold on an invalid state) makes its next
``w_k`` wrong by the difference, which then decays with ``1/K_O`` within the bound.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from elbowroom.errors import InputError
from elbowroom.jit import jit, numba_enabled

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot

__all__ = ["MomentumObserver", "Observer"]


@dataclass(frozen=True)
class Observer:
    """Options of the disturbance observer (``[control.observer]``; module docstring).

    Attributes:
        enabled: compensate the estimate in the torque command (off by default).
        bandwidth: ``K_O`` [1/s], the observer's bandwidth; the time constant of the
            estimate is ``1/K_O``. At most ``1 / period``.
        max_fraction: bound on each joint's estimate, ``|r_i| <= max_fraction * tau_max,i``,
            in (0, 1] (no bound on a joint without a torque limit).
    """

    enabled: bool = False
    bandwidth: float = 200.0
    max_fraction: float = 0.3

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, (bool, np.bool_)):
            raise InputError("control.observer.enabled", self.enabled, "expected true or false")
        try:
            k = float(self.bandwidth)
        except (TypeError, ValueError):
            k = math.nan
        if not (math.isfinite(k) and k > 0):
            raise InputError(
                "control.observer.bandwidth",
                self.bandwidth,
                "must be a finite number > 0 [1/s] (e.g. 200)",
            )
        try:
            f = float(self.max_fraction)
        except (TypeError, ValueError):
            f = math.nan
        if not (math.isfinite(f) and 0 < f <= 1):
            raise InputError(
                "control.observer.max_fraction",
                self.max_fraction,
                "must be in (0, 1] (a fraction of each joint's tau_max, e.g. 0.3)",
            )

    def check_period(self, period: float) -> None:
        """Refuse a bandwidth the control period cannot resolve (enabled only):
        ``K_O * period <= 1``, i.e. a time constant of at least one period."""
        if self.enabled and self.bandwidth * period > 1.0:
            raise InputError(
                "control.observer.bandwidth",
                self.bandwidth,
                f"must be <= 1 / control.period = {1.0 / period:g} [1/s]: the estimate's "
                "time constant 1/K_O must span at least one control period",
            )


class MomentumObserver:
    """The generalized-momentum residual ``r`` (n,) [N m] of ``robot``'s model (module docstring).

    Per period: :meth:`update` with the measured state returns the estimate to subtract
    from this period's model torque; :meth:`applied` records the torque sent (as the
    plant will apply it over the coming period). The first update after :meth:`reset`
    only takes the initial momentum and returns zeros.

    The update after Pinocchio's ``M``, ``C`` and ``G`` is one compiled call where numba
    is on (:func:`~elbowroom.geometry.compiled.numba_enabled`), else numpy: the same
    operations, the same numbers to rounding (``tests/test_disturbance.py``).

    Args:
        robot: the controller's model (its Pinocchio model is read, never changed; the
            observer keeps its own ``pin.Data``).
        options: bandwidth and bound.
        period: control period ``T`` [s].
        compiled: use the compiled update (default: when numba is on).
    """

    def __init__(
        self, robot: Robot, options: Observer, period: float, compiled: bool | None = None
    ) -> None:
        options.check_period(period)
        self.options = options
        self.period = float(period)
        self.n = robot.n
        self._model = robot.model
        self._data = robot.model.createData()
        self._alpha = -math.expm1(-options.bandwidth * self.period)
        self._tau_max = np.where(np.isfinite(robot.tau_max), robot.tau_max, np.inf)
        self._bound = options.max_fraction * self._tau_max
        self._viscous = np.asarray(robot.viscous, dtype=float)
        self._coulomb = np.asarray(robot.coulomb, dtype=float)
        self._eps = float(robot.coulomb_eps)
        self._friction = bool(np.any(self._viscous) or np.any(self._coulomb))
        self._no_friction = np.zeros(self.n)
        use = numba_enabled() if compiled is None else compiled
        self._kernel: Any = _observer_kernel() if use else None
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next :meth:`update` starts the integral (estimate 0)."""
        n = self.n
        self.estimate: np.ndarray = np.zeros(n)  # r_{k-1}, then r_k (n,) [N m]
        self._u = np.zeros(n)  # p_{k-1} + (T/2) beta_{k-1} (n,) [N m s]
        self._tau = np.zeros(n)  # tau_{k-1} (n,) [N m], as sent
        self._started = False

    def update(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """The estimate ``r_k`` (n,) [N m] of the unmodelled torque from the measured
        ``q`` (n,) [rad] and ``q'`` (n,) [rad/s] and the torque recorded last period.

        With ``u_k = p_k + (T/2) beta_k`` and ``s_k = p_k - (T/2) beta_k`` the update is
        ``w_k = (s_k - u_{k-1}) / T - tau_{k-1}``, ``r_k = r_{k-1} + alpha (w_k - r_{k-1})``,
        each ``|r_k,i|`` held to ``max_fraction * tau_max,i`` (``tau_{k-1}`` clipped to
        ``tau_max``). The returned array is the observer's own (read it, do not change it).
        """
        model, data = self._model, self._data
        M = pin.crba(model, data, q)
        C = pin.computeCoriolisMatrix(model, data, q, dq)
        g = pin.computeGeneralizedGravity(model, data, q)
        d = self._no_friction
        if self._friction:  # the friction the model knows
            d = self._viscous * dq + self._coulomb * np.tanh(dq / self._eps)
        first = not self._started
        self._started = True
        if self._kernel is not None:
            self._kernel(
                M, C, g, d, dq, self.period, self._alpha, self._tau_max, self._bound,
                self._u, self._tau, self.estimate, first,
            )  # fmt: skip
            return self.estimate
        hb = (0.5 * self.period) * (C.T @ dq - g - d)
        p = M @ dq
        if not first:
            tau = np.clip(self._tau, -self._tau_max, self._tau_max)
            w = (p - hb - self._u) / self.period - tau
            r = self.estimate + self._alpha * (w - self.estimate)
            self.estimate = np.clip(r, -self._bound, self._bound)
        self._u = p + hb
        return self.estimate

    def applied(self, tau: np.ndarray) -> None:
        """Record the command ``tau`` (n,) [N m] sent this period; the plant applies it
        clipped to ``tau_max``, and so does the next :meth:`update`."""
        self._tau[:] = tau

    def __repr__(self) -> str:
        o = self.options
        return f"MomentumObserver(bandwidth={o.bandwidth:g}, max_fraction={o.max_fraction:g})"


@functools.cache
def _observer_kernel() -> Any:
    """The compiled update of :meth:`MomentumObserver.update` (in place on ``u``, ``r``)."""

    @jit(
        "void(float64[:, :], float64[:, :], float64[:], float64[:], float64[:], float64, "
        "float64, float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], "
        "boolean)"
    )
    def observe(M, C, g, d, dq, T, alpha, tau_max, bound, u, tau, r, first):  # type: ignore[no-untyped-def]
        n = dq.shape[0]
        half = 0.5 * T
        for i in range(n):
            p = 0.0
            c = 0.0
            for j in range(n):
                p += M[i, j] * dq[j]
                c += C[j, i] * dq[j]
            hb = half * (c - g[i] - d[i])
            if not first:
                t = min(max(tau[i], -tau_max[i]), tau_max[i])
                w = (p - hb - u[i]) / T - t
                ri = r[i] + alpha * (w - r[i])
                r[i] = min(max(ri, -bound[i]), bound[i])
            u[i] = p + hb

    return observe
