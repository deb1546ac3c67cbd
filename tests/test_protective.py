"""Protective behaviour (SPEC §9): joint limits in every controller, speed-and-separation
monitoring that waits instead of cycling, impossible states, and one outcome per run.

The shipped scenarios ``pincer`` and ``falling_ball`` each run with the protection on
(the default) and off (the control case, which must fail the same assertion)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import elbowroom as er
from elbowroom.control import make_controller
from elbowroom.control.config import ControlOptions, JointLimitOptions, TaskGains
from elbowroom.control.jointlimits import JointLimitTerm
from elbowroom.control.osc import InverseDynamicsController
from elbowroom.control.ssm import CLEAR, ENTER, rows_of, scan, scan_kernel, scan_views
from elbowroom.scenario import load_scenario
from elbowroom.scenario.run import run_scenario
from elbowroom.scene.proximity import arm_geometry
from elbowroom.sim.metrics import LIMIT_TOLERANCE
from elbowroom.trajectory import TaskFromJoint

_cache: dict[tuple[str, str, tuple[str, ...]], dict[str, Any]] = {}


def metrics(name: str, plant: str, tmp: Path, overrides: tuple[str, ...] = ()) -> dict[str, Any]:
    key = (name, plant, overrides)
    if key not in _cache:
        out = tmp / f"{name}-{plant}-{len(_cache)}"
        res = run_scenario(
            load_scenario(name, list(overrides)), out, plant=plant, progress=False, figures=False
        )
        _cache[key] = next(iter(res.runs.values())).metrics
    return _cache[key]


@pytest.fixture(scope="module")
def tmp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("protective")


# ---------------------------------------------------------------- joint limits
@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_pincer_keeps_every_joint_within_its_limits(plant: str, tmp: Path) -> None:
    m = metrics("pincer", plant, tmp)
    assert m["collisions"] == 0 and m["min_distance_m"] > 0.0
    assert m["joint_limit_margin_min_rad"] >= -LIMIT_TOLERANCE, m["joint_limit_margin_min_rad"]
    assert m["outcome"] == "success"
    off = metrics("pincer", plant, tmp, ("joint_limits.enabled=false",))
    assert off["joint_limit_margin_min_rad"] < -LIMIT_TOLERANCE  # the case does test the limits
    assert off["outcome"] == "limit_violation"


def _past_the_elbow_limit(robot: er.Robot) -> tuple[np.ndarray, Any]:
    """A reference whose end is reachable only with joint 4 at 135 degrees (limit 120)."""
    q0 = np.radians([0.0, 30.0, 0.0, 100.0, 0.0, 40.0, 0.0])
    q1 = q0.copy()
    q1[3] = math.radians(135.0)
    traj = TaskFromJoint(er.plan_joint([q0, q1], [0.0, 1.0]), robot)
    return q0, traj


@pytest.mark.parametrize(
    "name", ["inverse_dynamics", "velocity", "none", "gradient_projection", "qp_dampers"]
)
def test_every_controller_holds_a_position_limit(name: str) -> None:
    """The task asks for 15 degrees past the elbow's limit: the guard holds the joint
    within 1e-3 rad of it (flagged) at the cost of the task; with the limits off the
    same controller goes past."""
    from elbowroom.sim.ideal import IdealPlant
    from elbowroom.sim.loop import LoopOptions, simulate
    from elbowroom.sim.metrics import compute_metrics

    robot = er.load_robot("seed7")
    q0, ref = _past_the_elbow_limit(robot)
    figures = {}
    for enabled in (True, False):
        opts = ControlOptions(joint_limits=JointLimitOptions(enabled=enabled))
        if name in ("velocity", "qp_dampers"):
            opts = ControlOptions(
                gains=TaskGains(kp=20.0, kd=0.0), joint_limits=JointLimitOptions(enabled=enabled)
            )
        ctl = make_controller(name, robot, ref, opts)
        plant = IdealPlant(robot)
        log = simulate(ctl, plant, LoopOptions(duration=1.5, progress=False), q0)
        figures[enabled] = compute_metrics(log)
    on, off = figures[True], figures[False]
    assert on["joint_limit_margin_min_rad"] >= -LIMIT_TOLERANCE, (name, on)
    assert on["joint_limit_steps"] > 0
    assert off["joint_limit_margin_min_rad"] < -LIMIT_TOLERANCE, (name, off)


def test_joint_limit_potential_and_guard_laws() -> None:
    robot = er.load_robot("seed7")
    term = JointLimitTerm(robot, JointLimitOptions(margin=0.2, K=0.5, a_max=20.0), 1e-3)
    hi = float(robot.q_max[3])
    q = np.zeros(7)
    assert term.torque(q.tolist()) is None  # outside every band
    q[3] = hi - 0.2 + 1e-9  # continuous at the band's edge
    tau = term.torque(q.tolist())
    assert tau is not None and abs(tau[3]) < 1e-6
    q[3] = hi - 0.1
    tau = term.torque(q.tolist())
    assert tau is not None
    np.testing.assert_allclose(tau[3], -0.5 * (1 / 0.1 - 1 / 0.2))
    assert np.count_nonzero(tau) == 1
    # Braking from the guard's bound at a_max stops exactly within the distance left.
    for d in (0.3, 0.05, 0.002):
        v = term.bound(3, d)
        x, h = v * 1e-3, 1e-3
        while v > 0:
            v = max(0.0, v - 20.0 * h)
            x += v * h
        assert x <= d + 1e-12, (d, x)
    assert term.bound(3, -0.01) < 0.0  # past the limit: back inside


# ------------------------------------------------------------- emergency (SSM)
def test_unavoidable_stops_once_and_completes(tmp: Path) -> None:
    m = metrics("unavoidable", "mujoco", tmp)
    assert m["emergency_entries"] == 1, m["emergency_entries"]
    assert m["collisions"] == 0 and m["min_distance_m"] > 0.0
    assert m["completed"] and m["outcome"] == "success"


def test_falling_ball_ends_without_contact(tmp: Path) -> None:
    m = metrics("falling_ball", "mujoco", tmp)
    assert m["collisions"] == 0 and m["min_distance_m"] > 0.0, m["min_distance_m"]
    assert m["outcome"] in ("success", "protective_stop")
    assert m["emergency_entries"] == 1
    off = metrics("falling_ball", "mujoco", tmp, ("emergency.ssm=false",))
    assert off["outcome"] == "collision"  # the seed's rule stops too late for this ball


def test_a_far_obstacle_closing_slowly_does_not_hold_the_stop(tmp: Path) -> None:
    """The unavoidable case with a second ball 1.2 m away closing at 4 cm/s the whole run
    (it never comes within 0.8 m): the stop is still left once the first ball has gone,
    and the task completes. A rule that waited for every obstacle to stop closing would
    wait for ever here."""
    from elbowroom.scenarios import builtin_text

    far = (
        '\n[[obstacles]]\nname = "far walker"\nshape = "sphere"\n'
        "center = [1.65, -0.1, 0.25]\nradius = 0.1\n"
        'motion = { kind = "constant_velocity", velocity = [-0.04, 0.0, 0.0] }\n'
    )
    text = builtin_text("builtin:unavoidable")
    assert text is not None
    head, sep, rest = text.partition("[avoidance]")
    path = tmp / "unavoidable_far.toml"
    path.write_text(head + far + "\n" + sep + rest)
    res = run_scenario(load_scenario(str(path)), tmp / "far", progress=False, figures=False)
    m = next(iter(res.runs.values())).metrics
    assert m["emergency_entries"] == 1, m["emergency_entries"]
    assert m["collisions"] == 0 and m["completed"] and m["outcome"] == "success", m["outcome"]


def test_scan_compiled_equals_plain_and_closing_speed_is_the_distance_rate() -> None:
    """The compiled scan and the plain function agree; the closing speed they use is
    -d(d_j)/dt by finite differences for an arm moving toward a static ball: the
    verdict flips exactly where d_j = d_lim + v_c t_total (to 1e-4 relative)."""
    robot = er.load_robot("seed7")
    q = np.radians([10, 40, -20, 70, 15, 30, 0])
    dq = np.array([0.3, -0.2, 0.1, 0.4, -0.3, 0.2, 0.1])
    ball = er.Obstacle(er.Sphere([0.3, 0.1, 0.45], 0.05))
    obs = er.ObstacleSet([ball])
    ctl = InverseDynamicsController(robot, er.plan_line(robot.fk(q), robot.fk(q), 1.0))
    ctl.kinematics(q, None)
    p = ctl.geometry.query_placements(ctl._data.oMi, obs, 0.0)
    F = rows_of(p)
    h = 1e-6
    d0 = arm_geometry(robot).proximity(q, obs, 0.0)[0].distance
    d1 = arm_geometry(robot).proximity(q + dq * h, obs, 0.0)[0].distance
    if d1 > d0:  # move the arm toward the ball
        dq = -dq
        d1 = arm_geometry(robot).proximity(q + dq * h, obs, 0.0)[0].distance
    closing = -(d1 - d0) / h
    assert closing > 0.02
    # The verdict flips where d_0 = d_lim + v_c t_total: find v_c from the threshold.
    ul = np.zeros((1, 2))

    def verdict(fn: Any, t_total: float, tol: float = 1.0, t_resume: float = 0.0) -> int:
        prm = np.array([0.01, t_total, 0.0, 0.0, tol, t_resume])
        return int(fn(F, p.joint, ctl._data.J, ctl.geometry._support, dq, ul, prm))

    t_flip = (d0 - 0.01) / closing
    for fn in (scan, scan_kernel(), scan_views):
        assert verdict(fn, t_flip * (1 - 1e-4)) == CLEAR  # just outside d_stop: clear
        assert verdict(fn, t_flip * (1 + 1e-4)) & ENTER  # just inside: enter
        # Closing (tolerance 0): clear only while the ball cannot reach d_stop within
        # the resume horizon at its closing speed, d_0 > d_stop + v_c t_resume.
        assert verdict(fn, 0.0, tol=0.0, t_resume=t_flip * (1 - 1e-4)) == CLEAR
        assert verdict(fn, 0.0, tol=0.0, t_resume=t_flip * (1 + 1e-4)) == 0
        assert verdict(fn, 0.0, tol=0.0, t_resume=0.0) == CLEAR  # no horizon: distance only


def test_the_scan_on_memoryviews_equals_the_compiled_scan() -> None:
    """The path without numba runs the same loops on memoryviews: the same verdicts as
    the compiled kernel, on rows across the thresholds (random distances, normals, closing
    speeds, arm velocities; some rows invalid or on no joint)."""
    pytest.importorskip("numba")
    from elbowroom.control.ssm import _scan_compiled

    compiled = _scan_compiled()
    rng = np.random.default_rng(3)
    n, njoints = 7, 8
    support = np.tril(np.ones((njoints, n)), -1)[:, :n].copy()
    seen = set()
    for _ in range(3000):
        k = int(rng.integers(0, 6))
        F = rng.normal(size=(k, 13))
        F[:, 0] = rng.uniform(0.0, 0.12, k)
        F[rng.random(k) < 0.1, 0] = np.nan
        nrm = F[:, 7:10]
        F[:, 7:10] = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
        F[:, 10:13] *= 0.3
        joint = rng.integers(-1, njoints, k).astype(np.intp)
        Jw = rng.normal(size=(6, n)) * 0.3
        if rng.random() < 0.5:  # Pinocchio's data.J is column-major
            Jw = np.asfortranarray(Jw)
        dq = rng.normal(size=n) * 0.5
        ul = np.column_stack([rng.uniform(0, 0.01, k), rng.uniform(0, 0.05, k)])
        prm = np.array([0.01, 0.1, 0.005, 0.01, rng.uniform(0, 0.05), rng.uniform(0, 0.5)])
        args = (F, joint, Jw, support, dq, ul, prm)
        code = int(compiled(*args))
        assert scan_views(*args) == code == scan(*args)
        seen.add(code)
    assert seen == {0, ENTER, CLEAR, ENTER | CLEAR} - {ENTER | CLEAR} | (seen & {ENTER | CLEAR})
    assert {0, ENTER, CLEAR} <= seen


# -------------------------------------------------------- states and outcomes
def test_a_state_that_is_not_numbers_is_an_input_error() -> None:
    robot = er.load_robot("seed7")
    q = np.radians([10, 40, -20, 70, 15, 30, 0])
    for name in ("inverse_dynamics", "velocity"):
        ctl = make_controller(name, robot, er.plan_line(robot.fk(q), robot.fk(q), 1.0))
        ctl.reset(q)
        for bad_q, bad_dq in ((["a"] * 7, np.zeros(7)), ("abc", np.zeros(7)), (q, ["x"] * 7)):
            with pytest.raises(er.InputError, match="q, dq"):
                ctl.step(0.0, bad_q, bad_dq)
        with pytest.raises(er.InputError, match="expected shapes"):
            ctl.step(0.0, q[:6], np.zeros(7))


def test_an_impossible_joint_speed_gets_the_safe_command() -> None:
    robot = er.load_robot("seed7")
    q = np.radians([10, 40, -20, 70, 15, 30, 0])
    ctl = InverseDynamicsController(robot, er.plan_line(robot.fk(q), robot.fk(q), 1.0))
    ctl.reset(q)
    ctl.step(0.0, q, np.zeros(7))
    for speed in (1e154, 25.0):  # finite, far beyond dq_max = 2 rad/s
        dq = np.zeros(7)
        dq[1] = speed
        cmd = ctl.step(0.001, q, dq)
        assert cmd.info.invalid_state and cmd.info.status.value == "invalid_state"
        assert np.all(np.isfinite(cmd.tau))
        assert np.all(np.abs(cmd.tau) <= robot.tau_max)
    cmd = ctl.step(0.002, q, np.full(7, 0.5))  # a possible speed is tracked
    assert not cmd.info.invalid_state


def test_outcome_is_one_verdict_in_order_of_severity() -> None:
    from elbowroom.sim.log import SimLog
    from elbowroom.sim.metrics import OUTCOMES, compute_metrics

    robot = er.load_robot("seed7")
    assert OUTCOMES[0] == "error" and OUTCOMES[-1] == "success"

    def log(**flags: Any) -> SimLog:
        lg = SimLog.allocate(10, 7, 1e-3, k=1)
        lg.steps = 10
        lg.q[:] = 0.1
        lg.dq[:] = 0.0
        lg.x_d[:] = robot.fk(lg.q[0])
        lg.finished[5:] = True
        lg.finalize(robot, ())
        lg.d[:] = 0.05
        for key, value in flags.items():
            if key == "error":
                lg.error = value
            else:
                getattr(lg, key)[...] = value
        return lg

    assert compute_metrics(log())["outcome"] == "success"
    assert compute_metrics(log(contacts=np.r_[np.zeros(9), 1]))["outcome"] == "collision"
    assert compute_metrics(log(d=-0.001))["outcome"] == "collision"
    past = log()
    past.q[3, 3] = robot.q_max[3] + 0.01
    assert compute_metrics(past)["outcome"] == "limit_violation"
    assert compute_metrics(log(finished=False))["outcome"] == "timeout"
    stopped = log(finished=False, emergency=True)
    assert compute_metrics(stopped)["outcome"] == "protective_stop"
    both = log(error="boom", contacts=1)
    assert compute_metrics(both)["outcome"] == "error"


def test_stale_sensing_caps_the_speed_and_silence_stops() -> None:
    """Sensed obstacles older than max_age: stale_sensing and the speed capped at
    degraded_speed; no frame for stop_age: a protective stop, held while it lasts; fresh
    frames again: back to the planned speed."""
    robot = er.load_robot("seed7")
    q = np.radians([10, 40, -20, 70, 15, 30, 0])
    T = robot.fk(q)
    T2 = T.copy()
    T2[:3, 3] += [0.0, 0.1, 0.0]
    ctl = InverseDynamicsController(robot, er.plan_line(T, T2, 4.0))
    ctl.reset(q)
    far = er.Obstacle(er.Sphere([1.5, 1.5, 1.5], 0.05))

    def seen(t: float, stamp: float, arrival: float) -> Any:
        return er.ObstacleSet([far], stamp=stamp, arrival=arrival)

    h = ctl.period
    for k in range(400):  # fresh: 30 ms old data, arriving every period
        t = k * h
        cmd = ctl.step(t, q, np.zeros(7), seen(t, t - 0.03, t))
    assert not cmd.info.stale_sensing and cmd.info.speed == 1.0
    for k in range(400, 1000):  # 0.3 s old (> max_age 0.2), still arriving
        t = k * h
        cmd = ctl.step(t, q, np.zeros(7), seen(t, t - 0.3, t))
    assert cmd.info.stale_sensing and not cmd.info.emergency
    assert cmd.info.speed == pytest.approx(ctl.options.sensing.degraded_speed)
    for k in range(1000, 1900):  # silent since t = 1.0 s: stop after stop_age (0.5 s)
        t = k * h
        cmd = ctl.step(t, q, np.zeros(7), seen(t, 0.97, 1.0))
    assert cmd.info.emergency and cmd.info.stale_sensing and cmd.info.speed == 0.0
    for k in range(1900, 3700):  # fresh again: the stop is released and the speed restored
        t = k * h
        cmd = ctl.step(t, q, np.zeros(7), seen(t, t - 0.03, t))
    assert not cmd.info.emergency and not cmd.info.stale_sensing and cmd.info.speed == 1.0


def test_tracked_runs_log_room_for_every_track() -> None:
    """The number of tracks changes from frame to frame: the controller's per-obstacle
    columns keep room for TRACKED_COLUMNS of them (padded with inf / 0), exact sets their own."""
    from types import SimpleNamespace

    from elbowroom.sim.log import SimLog
    from elbowroom.sim.loop import TRACKED_COLUMNS, _put, _size_controller_columns

    info = SimpleNamespace(distances=np.array([0.2]), f_N=np.zeros(1))
    log = _size_controller_columns(SimLog.allocate(5, 7, 1e-3, k=1), info, tracked=True)
    assert log.d_seen.shape == (5, TRACKED_COLUMNS) and log.f_v.shape == (5, TRACKED_COLUMNS)
    _put(log.d_seen, 0, np.array([0.2, 0.3, 0.4]), np.inf)
    assert log.d_seen[0, :3].tolist() == [0.2, 0.3, 0.4] and np.isinf(log.d_seen[0, 3:]).all()
    exact = _size_controller_columns(SimLog.allocate(5, 7, 1e-3, k=1), info)
    assert exact.d_seen.shape == (5, 1)


@pytest.mark.parametrize("name", ["panda", "iiwa14"])
def test_the_guard_holds_on_other_arms(name: str) -> None:
    """The same demand on other arms: joint 4 asked 0.25 rad past its upper limit. With
    the guard it stays within 1e-3 rad (measured: 0.1 mrad on panda, 0 on iiwa14), flagged;
    without it the joint follows the reference 0.25 rad past."""
    from elbowroom.sim.ideal import IdealPlant
    from elbowroom.sim.loop import LoopOptions, simulate
    from elbowroom.sim.metrics import compute_metrics

    robot = er.load_robot(name)
    q0 = 0.5 * (robot.q_min + robot.q_max)
    q0[3] = robot.q_max[3] - 0.3
    q1 = q0.copy()
    q1[3] = robot.q_max[3] + 0.25
    ref = TaskFromJoint(er.plan_joint([q0, q1], [0.0, 1.0]), robot)
    figures = {}
    for enabled in (True, False):
        opts = ControlOptions(joint_limits=JointLimitOptions(enabled=enabled))
        ctl = make_controller("inverse_dynamics", robot, ref, opts)
        log = simulate(ctl, IdealPlant(robot), LoopOptions(duration=1.5, progress=False), q0)
        figures[enabled] = compute_metrics(log)
    on, off = figures[True], figures[False]
    assert on["joint_limit_margin_min_rad"] >= -LIMIT_TOLERANCE, on["joint_limit_margin_min_rad"]
    assert on["joint_limit_steps"] > 0 and on["joint_limit_margin_joint"] == 4
    assert off["joint_limit_margin_min_rad"] < -0.2


def _resume_verdict(ctl: Any, q: np.ndarray, ball: Any) -> bool:
    """The resume check's verdict over all its samples on a static ``ball``."""
    from elbowroom.scene.obstacles import obstacle_set

    obstacles = obstacle_set([ball])
    check = ctl._resume
    check.reset()
    threshold = ctl.options.avoidance.d_lim + ctl.options.emergency.hysteresis
    for _ in range(check.samples):
        verdict = check.step(0.0, q, obstacles, np.zeros(1), threshold)
        if verdict is not None:
            return bool(verdict)
    raise AssertionError("the check did not conclude within its samples")


def test_in_a_position_task_the_resume_check_holds_the_end_effector_point_only() -> None:
    """The task fixes the end-effector point, not its link, which turns about it in the
    null space: a ball 5 mm beside the link's far end does not keep the arm waiting (with the
    link placed rigidly at the reference pose it did, for ever, on seed5 cases of the
    standard sweep); one on the point's path still does."""
    from elbowroom.geometry.shapes import Sphere
    from elbowroom.scene.obstacles import Obstacle

    robot = er.load_robot("seed5")
    assert robot.task == "position"
    q0 = np.radians([10, 40, -20, 70, 15])
    T0 = robot.fk(q0)
    end = T0.copy()
    end[:3, 3] += [0.0, 0.1, 0.0]
    ctl = InverseDynamicsController(robot, er.plan_line(T0, end, 2.0))
    check = ctl._resume
    ((a, b, r),) = check._tool(q0)
    assert np.all(a == 0.0) and np.all(b == 0.0) and r == pytest.approx(0.045)
    A, B, rad = ctl.geometry.capsules_world(q0)
    far = max(check._caps, key=lambda c: np.linalg.norm(A[c] - T0[:3, 3]))
    tip = (
        A[far]
        if np.linalg.norm(A[far] - T0[:3, 3]) > np.linalg.norm(B[far] - T0[:3, 3])
        else B[far]
    )
    side = np.cross(tip - T0[:3, 3], [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    beside_link = Obstacle(Sphere(tip + (rad[far] + 0.03 + 0.005) * side, 0.03))  # 5 mm off
    assert _resume_verdict(ctl, q0, beside_link) is True
    on_path = Obstacle(Sphere(T0[:3, 3] + [0.0, 0.05, 0.08], 0.03))  # 8 cm over the path
    assert _resume_verdict(ctl, q0, on_path) is False
