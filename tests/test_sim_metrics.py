"""Metrics (SPEC §8) on synthetic logs whose figures are known by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from elbowroom.sim.log import SimLog
from elbowroom.sim.metrics import compute_metrics, reference_end_index


def _log(T: int = 3000, period: float = 1e-3) -> SimLog:
    """3 s at 1 ms, 2 obstacles, 1 controller obstacle per true one, r = 1; the reference ends at 2 s."""
    log = SimLog.allocate(T, 7, period, k=2, kc=2, r=1)
    log.steps = T
    t = log.t
    log.obstacle_names = ("ball", "box")
    # distances: ball dips to 0.041 m at t = 1.2 s; box stays at 0.2 m
    log.d[:, 0] = 0.071 - 0.030 * np.exp(-(((t - 1.2) / 0.3) ** 2))
    log.d[:, 1] = 0.2
    # error: 5 mm peak at 1.0 s while moving; after the end it decays from 2 mm
    log.finished[:] = t >= 2.0
    err = 0.005 * np.exp(-(((t - 1.0) / 0.2) ** 2))
    after = t >= 2.0
    err[after] = 0.002 * np.exp(-(t[after] - 2.0) / 0.1)
    log.ee_error = err
    log.ee_rot_error = np.zeros(T)
    # arm angle from 170 deg through +-180 to -150 deg: +40 deg unwrapped
    psi = np.radians(170.0 + 40.0 * np.clip(t / 2.0, 0, 1))
    log.psi = np.arctan2(np.sin(psi), np.cos(psi))
    log.f_v[:] = 0.0
    log.f_v[-1] = [24.0, 1.5]
    # contacts in two episodes: rows 100-109 and 500-501; emergency 0.25 s in one episode
    log.contacts[100:110] = 1
    log.contacts[500:502] = 2
    log.emergency[1000:1250] = True
    log.step_time = np.full(T, 40e-6)
    log.step_time[:30] = 100e-6  # 1 % slow steps
    log.wall_time = 0.15
    log.plant = "ideal"
    log.controller = "Test"
    return log


def test_metrics_match_hand_values() -> None:
    m = compute_metrics(_log())
    assert m["min_distance_m"] == pytest.approx(0.041, abs=1e-9)
    assert m["min_distance_time_s"] == pytest.approx(1.2)
    assert m["min_distance_obstacle"] == "ball"
    assert m["final_distance_m"] == pytest.approx(0.071, abs=1e-6)
    assert m["ee_error_dynamic_max_m"] == pytest.approx(0.005, abs=1e-9)
    # static window from 2.5 s: 2 mm exp(-5)
    assert m["ee_error_static_max_m"] == pytest.approx(0.002 * math.exp(-5.0), rel=1e-9)
    assert m["reference_end_s"] == pytest.approx(2.0)
    assert m["completed"] is True
    assert m["arm_angle_change_deg"] == pytest.approx(40.0, abs=1e-9)
    assert m["arm_angle_peak_change_deg"] == pytest.approx(40.0, abs=1e-9)
    assert m["repulsive_force_final_N"] == pytest.approx(25.5)
    assert m["collisions"] == 2
    assert m["contact_time_s"] == pytest.approx(0.012)
    assert m["emergency_time_s"] == pytest.approx(0.25)
    assert m["emergency_entries"] == 1
    assert m["control_step_us_median"] == pytest.approx(40.0)
    assert m["control_step_us_p99"] == pytest.approx(40.0 + 0.01 * 60.0, abs=1.0)
    assert m["sim_wall_s"] == pytest.approx(0.15)
    assert m["realtime_factor"] == pytest.approx(20.0)
    assert m["steps"] == 3000 and m["duration_s"] == pytest.approx(3.0)
    assert m["error"] is None


def test_static_error_needs_the_settling_time() -> None:
    log = _log()
    log.truncate(2400)  # ends 0.4 s after the reference: no static window yet
    m = compute_metrics(log)
    assert m["ee_error_static_max_m"] is None
    assert m["completed"] is True
    m2 = compute_metrics(log, settle=0.2)
    assert m2["ee_error_static_max_m"] == pytest.approx(0.002 * math.exp(-2.0), rel=1e-9)


def test_unfinished_reference_counts_everything_as_dynamic() -> None:
    log = _log()
    log.finished[:] = False
    m = compute_metrics(log)
    assert reference_end_index(log) is None
    assert m["completed"] is False
    assert m["ee_error_static_max_m"] is None
    assert m["ee_error_dynamic_max_m"] == pytest.approx(0.005, abs=1e-9)


def test_missing_figures_are_none() -> None:
    log = SimLog.allocate(10, 5, 1e-3, k=0, kc=0, r=2)
    log.steps = 10
    log.ee_error = np.zeros(10)
    log.ee_rot_error = np.zeros(10)
    m = compute_metrics(log)
    assert m["min_distance_m"] is None and m["min_distance_obstacle"] is None
    assert m["arm_angle_change_deg"] is None  # psi is NaN: no arm angle
    assert m["repulsive_force_final_N"] == 0.0
    assert m["realtime_factor"] is None  # no wall time recorded
    empty = SimLog.allocate(0, 7, 1e-3)
    assert compute_metrics(empty)["control_step_us_median"] is None


def test_empty_point_cloud_distance_is_ignored() -> None:
    log = _log()
    log.d[:500, 0] = np.inf  # nothing seen yet
    m = compute_metrics(log)
    assert m["min_distance_m"] == pytest.approx(0.041, abs=1e-9)
