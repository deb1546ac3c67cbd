"""Figures of one run, as SPEC §8 defines them, from a :class:`~elbowroom.sim.log.SimLog`.

- ``min_distance_m``: minimum over time and obstacles of the true ``d_j`` [m].
- ``ee_error_dynamic_max_m``: max end-effector position error while the
  reference moves (rows before the reference has ended) [m].
- ``ee_error_static_max_m``: max error after the reference has ended, from
  ``settle`` (0.5 s) after its end to the end of the run [m] (``None`` if the
  run stops before).
- ``arm_angle_change_deg``: ``psi(end) - psi(start)`` [deg], unwrapped.
- ``repulsive_force_final_N``: ``sum_j f_v(d_j)`` at the last step [N].
- ``collisions``: contact episodes the plant reported (a period with contacts
  after one without); ``contact_time_s`` their total duration [s].
- ``completed``: the reference reached its end.
- ``emergency_time_s``: time spent in the emergency state [s];
  ``emergency_entries``: how often it was entered.
- ``joint_limit_margin_min_rad``: least distance of any joint to its nearer position
  limit over the run [rad] (negative when a limit was exceeded; ``None`` without finite
  limits), ``joint_limit_margin_joint`` the joint (from 1); ``joint_limit_steps``: steps
  at which the joint-limit guard bounded the command.
- ``stale_sensing_steps``: steps at which the controller saw obstacles older than its
  sensor's ``max_age``.
- ``outcome`` (SPEC §9): one verdict per run, the worst that applies, in this order of
  severity: ``error`` (the run stopped on an exception), ``collision`` (any contact the
  plant reported, or a true ``d_j < 0``), ``limit_violation`` (a joint more than
  :data:`LIMIT_TOLERANCE` past a position limit), ``timeout`` (the reference did not
  complete and the run did not end in the emergency), ``protective_stop`` (ended
  waiting in the emergency or in a safe hold, no contact), ``success`` (completed, no
  contact, no limit exceeded).
- ``control_step_us_median``, ``control_step_us_p99``: controller step wall time [µs].
- ``sim_wall_s``: wall time of the loop [s]; ``realtime_factor`` = simulated / wall time.

Values that do not exist (no obstacle, no arm angle, run too short) are ``None``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from elbowroom.sim.log import SimLog

__all__ = ["LIMIT_TOLERANCE", "OUTCOMES", "SETTLE_TIME", "compute_metrics", "reference_end_index"]

#: Settling time after the reference ends before the static error is measured [s].
SETTLE_TIME = 0.5
#: A joint past its position limit by more than this is a limit violation [rad].
LIMIT_TOLERANCE = 1e-3
#: The outcomes, from the most severe.
OUTCOMES = ("error", "collision", "limit_violation", "timeout", "protective_stop", "success")


def _num(x: float) -> float | None:
    """A finite float, or None (JSON has no inf/NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def reference_end_index(log: SimLog) -> int | None:
    """First row at which the reference had ended (``finished``), or None."""
    idx = np.flatnonzero(log.finished)
    return int(idx[0]) if idx.size else None


def _rising_edges(flags: np.ndarray) -> int:
    f = np.asarray(flags, dtype=bool)
    if f.size == 0:
        return 0
    return int(f[0]) + int(np.count_nonzero(f[1:] & ~f[:-1]))


def compute_metrics(log: SimLog, settle: float = SETTLE_TIME) -> dict[str, Any]:
    """The run's figures (module docstring) as a JSON-ready dict."""
    T = log.steps
    out: dict[str, Any] = {
        "steps": T,
        "duration_s": T * log.period,
        "period_s": log.period,
        "plant": log.plant,
        "controller": log.controller,
        "error": log.error,
    }
    # distances
    d = log.d[:T]
    if d.size and np.isfinite(d).any():
        flat = int(np.argmin(np.where(np.isfinite(d), d, np.inf)))
        row, col = divmod(flat, d.shape[1])
        out["min_distance_m"] = _num(d[row, col])
        out["min_distance_time_s"] = float(log.t[row])
        out["min_distance_obstacle"] = (
            log.obstacle_names[col] if col < len(log.obstacle_names) else str(col)
        )
        out["final_distance_m"] = _num(np.min(d[-1]))
    else:
        out["min_distance_m"] = None
        out["min_distance_time_s"] = None
        out["min_distance_obstacle"] = None
        out["final_distance_m"] = None
    # end-effector error
    end = reference_end_index(log)
    err = log.ee_error[:T]
    dyn = err if end is None else err[:end]
    out["ee_error_dynamic_max_m"] = _num(np.nanmax(dyn)) if dyn.size else None
    out["ee_rot_error_dynamic_max_deg"] = (
        _num(math.degrees(float(np.nanmax(log.ee_rot_error[: dyn.size])))) if dyn.size else None
    )
    static = np.zeros(0)
    if end is not None:
        static = err[log.t[:T] >= log.t[end] + settle - 1e-12]
    out["ee_error_static_max_m"] = _num(np.nanmax(static)) if static.size else None
    out["reference_end_s"] = float(log.t[end]) if end is not None else None
    out["completed"] = end is not None
    # arm angle
    psi = log.psi[:T]
    if T and np.all(np.isfinite(psi)):
        un = np.unwrap(psi)
        out["arm_angle_change_deg"] = math.degrees(float(un[-1] - un[0]))
        out["arm_angle_peak_change_deg"] = math.degrees(float(np.max(np.abs(un - un[0]))))
    else:
        out["arm_angle_change_deg"] = None
        out["arm_angle_peak_change_deg"] = None
    # forces, contacts, emergency
    out["repulsive_force_final_N"] = float(np.sum(log.f_v[T - 1])) if T and log.f_v.size else 0.0
    out["repulsive_force_max_N"] = (
        float(np.max(log.f_v[:T].sum(axis=1))) if T and log.f_v.size else 0.0
    )
    contact = log.contacts[:T] > 0
    out["collisions"] = _rising_edges(contact)
    out["contact_time_s"] = float(np.count_nonzero(contact) * log.period)
    out["emergency_time_s"] = float(np.count_nonzero(log.emergency[:T]) * log.period)
    out["emergency_entries"] = _rising_edges(log.emergency[:T])
    out["saturated_steps"] = int(np.count_nonzero(log.saturated[:T]))
    out.update(_joint_limits(log))
    out["stale_sensing_steps"] = int(np.count_nonzero(log.stale_sensing[:T]))
    out["outcome"] = _outcome(log, out)
    # timing
    st = log.step_time[:T]
    st = st[np.isfinite(st)]
    out["control_step_us_median"] = float(np.median(st) * 1e6) if st.size else None
    out["control_step_us_p99"] = float(np.percentile(st, 99) * 1e6) if st.size else None
    out["sim_wall_s"] = float(log.wall_time)
    out["realtime_factor"] = (
        float(T * log.period / log.wall_time) if log.wall_time > 0 and T else None
    )
    return out


def _joint_limits(log: SimLog) -> dict[str, Any]:
    """``joint_limit_margin_min_rad`` (and its joint) from the true ``q`` and the robot's
    limits, ``joint_limit_steps`` from the guard's flag."""
    T = log.steps
    out: dict[str, Any] = {
        "joint_limit_margin_min_rad": None,
        "joint_limit_margin_joint": None,
        "joint_limit_steps": int(np.count_nonzero(log.at_joint_limit[:T])),
    }
    if not T or len(log.q_min) != log.n:
        return out
    q = log.q[:T]
    lo, hi = np.asarray(log.q_min), np.asarray(log.q_max)
    with np.errstate(invalid="ignore"):
        gap = np.minimum(
            np.where(np.isfinite(hi), hi - q, np.inf), np.where(np.isfinite(lo), q - lo, np.inf)
        )
    gap = np.where(np.isnan(gap), np.inf, gap)
    if not np.isfinite(gap).any():
        return out
    flat = int(np.argmin(gap))
    out["joint_limit_margin_min_rad"] = float(gap.flat[flat])
    out["joint_limit_margin_joint"] = flat % log.n + 1
    return out


def _outcome(log: SimLog, m: dict[str, Any]) -> str:
    """The run's verdict (module docstring), from its figures and last row."""
    T = log.steps
    if log.error is not None or T == 0:
        return "error"
    d_min = m.get("min_distance_m")
    if m["collisions"] > 0 or (d_min is not None and d_min < 0.0):
        return "collision"
    margin = m.get("joint_limit_margin_min_rad")
    if margin is not None and margin < -LIMIT_TOLERANCE:
        return "limit_violation"
    if not m["completed"]:
        from elbowroom.sim.log import STATUS_CODES

        held = int(log.status[T - 1]) == STATUS_CODES["invalid_state"]
        return "protective_stop" if bool(log.emergency[T - 1]) or held else "timeout"
    return "success"
