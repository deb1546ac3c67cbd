"""Online replanning: goals streamed to a reference that is being followed.

Continuity of position, velocity and acceleration across replans (exact at the replan,
and sample to sample to the limits times the period), the norm limits, goals reached,
replans during an emergency speed ramp, waypoints, refusals (bad input, out of reach),
the pieces against ruckig's own sampling and the angular rates against finite
differences, and one closed loop on MuJoCo with a ball beside the arm.
"""

from __future__ import annotations

import importlib.util
import itertools
import sys
import threading
import time
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import pinocchio as pin
import pytest

import elbowroom as er
from elbowroom.errors import InputError, MissingExtraError, UnreachableError
from elbowroom.trajectory.online import (
    LEAD,
    RETRY_DELAY,
    VIA_SPEED,
    CartesianLimits,
    OnlineReference,
    Replan,
)
from elbowroom.trajectory.online_piece import Piece, State
from elbowroom.trajectory.online_so3 import angular_rates, exp_batch
from elbowroom.trajectory.override import SpeedOverride

if TYPE_CHECKING:
    from elbowroom.control.base import Controller

needs_ruckig = pytest.mark.skipif(
    importlib.util.find_spec("ruckig") is None,
    reason="ruckig is not installed (the online extra: pip install 'elbowroom[online]')",
)

DT = 1e-3
Q0 = np.radians([10, 40, -20, 70, 15, 30, 0])
LIM = CartesianLimits()


@pytest.fixture(scope="module")
def seed7() -> er.Robot:
    return er.load_robot("seed7")


def random_goal(rng: np.random.Generator, T0: np.ndarray, reach: float = 0.15) -> np.ndarray:
    """A pose within ``reach`` of ``T0`` per axis (at most 5 cm higher: the seed arm's reach
    ends above), turned by up to 0.2 rad about each axis."""
    g = T0.copy()
    g[:3, 3] += rng.uniform([-reach, -reach, -reach], [reach, reach, min(reach, 0.05)])
    g[:3, :3] = pin.exp3(rng.uniform(-0.2, 0.2, 3)) @ T0[:3, :3]
    return g


def run(
    ref: OnlineReference,
    steps: int,
    goals: dict[int, Any],
    speed: dict[int, float] | None = None,
    ramp: float = 0.3,
) -> dict[str, Any]:
    """Follow ``ref`` through a speed override for ``steps`` periods; ``goals[k]`` is
    given (set_goal) before period ``k``, ``speed[k]`` is the override's new target.
    Returns the wall-time samples and, per replan, the gaps between the reference's
    trajectory-time state before and after it where the new plan starts."""
    ov = SpeedOverride(ref, ramp_time=ramp)
    speed = speed or {}
    P, R = np.empty((steps, 3)), np.empty((steps, 3, 3))
    V, A = np.empty((steps, 6)), np.empty((steps, 6))
    jumps, results = [], []
    for k in range(steps):
        if k in speed:
            ov.set_target(speed[k])
        if k in goals:
            old = ref._plan
            results.append(ref.set_goal(goals[k], ov))
            start = results[-1].start
            jumps.append(state_gap(ref._state(old, start), ref.state(start)))
        s = ov.reference() if k == 0 else ov.advance(DT)
        P[k], R[k], V[k], A[k] = s.pos[:3, 3], s.pos[:3, :3], s.vel, s.acc
    return {"P": P, "R": R, "V": V, "A": A, "jumps": np.array(jumps), "results": results}


def state_gap(a: State, b: State) -> np.ndarray:
    """Largest differences of position, orientation, velocity and acceleration."""
    return np.array(
        [
            np.abs(a.p - b.p).max(),
            np.abs(a.R - b.R).max(),
            max(np.abs(a.v - b.v).max(), np.abs(a.w - b.w).max()),
            max(np.abs(a.a - b.a).max(), np.abs(a.al - b.al).max()),
        ]
    )


def norms(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.linalg.norm(x[:, :3], axis=1), np.linalg.norm(x[:, 3:], axis=1)


def assert_smooth(out: dict[str, Any], ramp: float | None = None) -> dict[str, float]:
    """Sample-to-sample steps within what the limits allow in one period (with a speed
    ramp of ``ramp`` seconds: its rate terms too); returns the steps as fractions of it."""
    P, R, V, A = out["P"], out["R"], out["V"], out["A"]
    lim = LIM
    # with sigma in [0, 1], |sigma'| <= 1.5 / T, |sigma''| <= 6 / T^2 (the cubic ramp)
    s1, s2 = (0.0, 0.0) if ramp is None else (1.5 / ramp, 6.0 / ramp**2)
    bound = {
        "p": lim.velocity,
        "R": lim.angular_velocity,
        "v": lim.acceleration + lim.velocity * s1,
        "w": lim.angular_acceleration + lim.angular_velocity * s1,
        "a": lim.jerk + 3 * lim.acceleration * s1 + lim.velocity * s2,
        "al": lim.angular_jerk + 3 * lim.angular_acceleration * s1 + lim.angular_velocity * s2,
    }
    rot = np.array([np.linalg.norm(pin.log3(b @ a.T)) for a, b in itertools.pairwise(R)])
    dv, dw = norms(np.diff(V, axis=0))
    da, dal = norms(np.diff(A, axis=0))
    steps = {
        "p": np.linalg.norm(np.diff(P, axis=0), axis=1).max(),
        "R": rot.max(),
        "v": dv.max(),
        "w": dw.max(),
        "a": da.max(),
        "al": dal.max(),
    }
    ratio = {k: steps[k] / (bound[k] * DT) for k in steps}
    for k, r in ratio.items():
        assert r <= 1.0 + 1e-6, (k, r)
    return ratio


def assert_within_limits(ref: OnlineReference, out: dict[str, Any]) -> None:
    v, w = norms(out["V"])
    a, al = norms(out["A"])
    t = np.arange(0.0, ref.duration, 2e-4)
    jp, jw = norms(ref.jerk(t))
    tol = 1.0 + 1e-9
    assert v.max() <= LIM.velocity * tol and w.max() <= LIM.angular_velocity * tol
    assert a.max() <= LIM.acceleration * tol and al.max() <= LIM.angular_acceleration * tol
    assert jp.max() <= LIM.jerk * tol and jw.max() <= LIM.angular_jerk * tol
    # the plan used the room it had: each limit reached to 1 % somewhere
    dense = ref.sample(t)
    assert norms(dense.vel)[0].max() >= 0.99 * LIM.velocity


def assert_reached(ref: OnlineReference, res: Replan, goal: np.ndarray) -> None:
    s = ref.at(res.arrival)
    assert np.abs(s.pos[:3, 3] - goal[:3, 3]).max() <= 1e-7
    assert np.linalg.norm(pin.log3(s.pos[:3, :3] @ goal[:3, :3].T)) <= 1e-7
    assert np.abs(s.vel).max() <= 1e-9 and np.abs(s.acc).max() <= 1e-9


# ------------------------------------------------------------------ acceptance
@needs_ruckig
def test_goals_every_2_s_for_20_s(seed7: er.Robot) -> None:
    T0 = seed7.fk(Q0)
    ref = OnlineReference(T0, robot=seed7, q0=Q0)
    rng = np.random.default_rng(7)
    goals = {k: random_goal(rng, T0) for k in range(0, 20000, 2000)}
    out = run(ref, 20000, goals)
    assert out["jumps"].max() <= 1e-12, out["jumps"].max(axis=0)
    ratio = assert_smooth(out)
    assert_within_limits(ref, out)
    for (k, goal), res in zip(goals.items(), out["results"], strict=True):
        assert res.start <= k * DT + LEAD + 1e-12 and res.arrival <= res.start + 1.9
        assert_reached(ref, res, goal)
        assert np.allclose(res.pose, goal, atol=1e-12)
    # the reference actually moved fast enough for the bounds to matter
    assert ratio["p"] >= 0.9 and ratio["v"] >= 0.5, ratio


@needs_ruckig
def test_replans_at_random_times_mid_motion() -> None:
    T0 = er.load_robot("seed7").fk(Q0)
    ref = OnlineReference(T0)  # no robot: no reachability check
    rng = np.random.default_rng(11)
    times = np.cumsum(rng.uniform(0.05, 0.7, 30))
    ks = sorted({int(t / DT) for t in times if t < 14.0})
    goals: dict[int, Any] = {}
    for i, k in enumerate(ks):
        if i % 5 == 4:  # now and then a few waypoints
            goals[k] = [random_goal(rng, T0)[:3, 3], random_goal(rng, T0), random_goal(rng, T0)]
        else:
            goals[k] = random_goal(rng, T0)
    out = run(ref, 16000, goals)
    moving = [np.abs(ref.state(k * DT - 1e-9).v).max() > 1e-3 for k in ks]
    assert sum(moving) >= len(ks) // 2, "most replans happen mid-motion"
    assert out["jumps"].max() <= 1e-12, out["jumps"].max(axis=0)
    assert_smooth(out)
    assert_within_limits(ref, out)
    last = goals[ks[-1]]
    assert_reached(ref, out["results"][-1], last[-1] if isinstance(last, list) else last)


@needs_ruckig
def test_replans_during_an_emergency_ramp_do_not_jump(seed7: er.Robot) -> None:
    T0 = seed7.fk(Q0)
    ref = OnlineReference(T0, robot=seed7, q0=Q0)
    rng = np.random.default_rng(5)
    g = [random_goal(rng, T0) for _ in range(4)]
    # stop at 0.4 s (mid-motion), replan on the way down, while stopped and on the way up
    goals = {0: g[0], 550: g[1], 1200: g[2], 1650: g[3]}
    out = run(ref, 5000, goals, speed={400: 0.0, 1500: 1.0}, ramp=0.3)
    assert out["jumps"].max() <= 1e-12
    assert_smooth(out, ramp=0.3)
    # stopped from 0.7 s to 1.5 s: the reference held still, the replan at 1.2 s included
    held = out["P"][700:1500]
    assert np.abs(held - held[0]).max() <= 1e-12
    assert np.abs(out["V"][700:1500]).max() <= 1e-12
    assert np.abs(out["P"][1700] - held[0]).max() > 1e-3, "it moved on after the resume"
    assert_reached(ref, out["results"][-1], g[3])
    assert np.allclose(out["P"][-1], g[3][:3, 3], atol=1e-7)


@needs_ruckig
def test_waypoints_are_passed_at_speed_and_the_last_at_rest() -> None:
    T0 = er.load_robot("seed7").fk(Q0)
    ref = OnlineReference(T0)
    p0 = T0[:3, 3]
    pts = [p0 + np.array(d) for d in ([0.1, 0.0, 0.0], [0.2, 0.03, 0.0], [0.2, 0.12, 0.0])]
    res = ref.replan(pts, 0.0)
    t = np.arange(0.0, res.arrival + 0.1, DT)
    s = ref.sample(t)
    path = s.pos[:, :3, 3]
    starts = ref._plan.starts
    assert len(starts) == 3
    for i, p in enumerate(pts):
        end = starts[i + 1] if i + 1 < len(starts) else res.arrival
        e = ref.at(end)
        assert np.abs(e.pos[:3, 3] - p).max() <= 1e-7, i
        if i < 2:  # passed without stopping, at VIA_SPEED v_max cos(turn)
            d_in = p - (pts[i - 1] if i else p0)
            d_out = pts[i + 1] - p
            cos = d_in @ d_out / np.linalg.norm(d_in) / np.linalg.norm(d_out)
            speed = VIA_SPEED * LIM.velocity * cos
            assert np.linalg.norm(e.vel[:3]) == pytest.approx(speed, rel=0.02), i
    assert np.abs(ref.at(res.arrival).vel).max() <= 1e-9
    assert np.linalg.norm(path - path[0], axis=1).max() >= 0.2
    # orientation kept (position-only goals keep the one before them)
    assert np.abs(s.pos[:, :3, :3] - T0[:3, :3]).max() <= 1e-12


@needs_ruckig
def test_position_goal_keeps_the_last_goal_orientation() -> None:
    T0 = er.load_robot("seed7").fk(Q0)
    ref = OnlineReference(T0)
    g = random_goal(np.random.default_rng(2), T0)
    first = ref.replan(g, 0.0)
    second = ref.replan(T0[:3, 3], first.arrival + 0.5)
    assert np.allclose(second.pose[:3, :3], g[:3, :3], atol=1e-12)
    assert np.allclose(second.pose[:3, 3], T0[:3, 3])
    assert_reached(ref, second, second.pose)


@needs_ruckig
def test_a_replan_ahead_leaves_the_reference_untouched_until_then() -> None:
    T0 = er.load_robot("seed7").fk(Q0)
    ref = OnlineReference(T0)
    rng = np.random.default_rng(2)
    ref.replan(random_goal(rng, T0), 0.0)
    t = np.arange(0.0, 0.3, DT)
    before = ref.sample(t)
    res = ref.replan(random_goal(rng, T0), 0.3)
    after = ref.sample(t)
    assert res.start == 0.3
    for a, b in zip(before, after, strict=True):
        assert np.array_equal(a, b)


@needs_ruckig
def test_a_start_with_no_motion_within_the_limits_goes_on_along_the_old_plan() -> None:
    """At 0.3 s the reference speeds up at 0.98 of the acceleration limit, at 0.2 m/s:
    its speed must still rise to the limit along the old line, so no turn to the new
    goal within the speed limit leaves from there; the new plan starts later on."""
    T0 = er.load_robot("seed7").fk(Q0)
    ref = OnlineReference(T0)
    rng = np.random.default_rng(3)
    ref.replan(random_goal(rng, T0), 0.0)
    t = np.arange(0.0, 3.0, 2e-4)
    before, old = ref.sample(t), ref.at(0.3)
    assert np.linalg.norm(old.acc[:3]) >= 0.98 * LIM.acceleration
    old_plan = ref._plan
    res = ref.replan(random_goal(rng, T0), 0.3)
    assert 0.3 < res.start <= 1.0
    after = ref.sample(t)
    kept = t < res.start
    for a, b in zip(before, after, strict=True):
        assert np.array_equal(a[kept], b[kept])
    assert state_gap(ref._state(old_plan, res.start), ref.state(res.start)).max() <= 1e-12
    v, w = norms(after.vel)
    a, al = norms(after.acc)
    assert v.max() <= LIM.velocity and a.max() <= LIM.acceleration
    assert w.max() <= LIM.angular_velocity and al.max() <= LIM.angular_acceleration
    assert_reached(ref, res, res.pose)


@needs_ruckig
@pytest.mark.parametrize("lead", [LEAD, 0.0])
def test_goals_from_another_thread_never_land_on_sampled_times(lead: float) -> None:
    """A control loop at 1 kHz (wall clock) samples the reference while a worker thread
    replans: the plan is swapped in before the controller reaches its start (the final
    reference, at every time the controller sampled, is what it sampled there); with no
    lead the controller gets there first and the plan is made again from further on."""
    T0 = er.load_robot("seed7").fk(Q0)
    ref = OnlineReference(T0)
    ov = SpeedOverride(ref, ramp_time=0.3)
    rng = np.random.default_rng(12)
    goals = [random_goal(rng, T0) for _ in range(6)]
    done: list[Replan] = []

    asked: list[float] = []

    def worker() -> None:
        for g in goals:
            asked.append(ov.tau)
            done.append(ref.set_goal(g, ov, lead=lead))
            time.sleep(0.25)

    steps = 2500
    P, R = np.empty((steps, 3)), np.empty((steps, 3, 3))
    V, A = np.empty((steps, 6)), np.empty((steps, 6))
    taus = np.empty(steps)
    thread = threading.Thread(target=worker)
    thread.start()
    for k in range(steps):
        s = ov.reference() if k == 0 else ov.advance(DT)
        P[k], R[k], V[k], A[k] = s.pos[:3, 3], s.pos[:3, :3], s.vel, s.acc
        taus[k] = ov.tau
        time.sleep(DT)
    thread.join()
    assert len(done) == len(goals)
    assert_smooth({"P": P, "R": R, "V": V, "A": A})
    # No swap landed on a sampled time: the past the controller saw never changed. (A
    # replan may leave where the previous one did, or before it when that one started
    # late: each start is only bounded below by the time it was asked at.)
    final = ref.sample(taus)
    assert np.abs(final.pos[:, :3, 3] - P).max() < 1e-12
    assert np.abs(final.pos[:, :3, :3] - R).max() < 1e-12
    assert all(r.start >= tau + lead for r, tau in zip(done, asked, strict=True))
    if lead == 0.0:  # the controller got there first: made again from further on
        assert any(r.start > tau + RETRY_DELAY for r, tau in zip(done, asked, strict=True))


# -------------------------------------------------------------- drop-in sampling
@needs_ruckig
def test_sampling_paths_agree_and_the_jerk_is_the_derivative() -> None:
    T0 = er.load_robot("seed7").fk(Q0)
    ref = OnlineReference(T0)
    assert ref.space == "pose" and ref.dim == 6 and ref.duration == 0.0
    assert np.allclose(ref.at(1.0).pos, T0) and not ref.at(1.0).vel.any()
    rng = np.random.default_rng(4)
    ref.replan(random_goal(rng, T0), 0.2)
    ref.replan([random_goal(rng, T0), random_goal(rng, T0)], 0.7)
    t = np.linspace(-0.1, ref.duration + 0.1, 401)
    s = ref.sample(t)
    for i, ti in enumerate(t):
        one = ref.at(float(ti))
        assert np.allclose(one.pos, s.pos[i], atol=1e-13, rtol=0)
        assert np.allclose(one.vel, s.vel[i], atol=1e-12, rtol=0)
        assert np.allclose(one.acc, s.acc[i], atol=1e-11, rtol=0)
    assert np.allclose(ref.start, T0) and np.allclose(ref.end, ref.goal, atol=1e-7)
    ref_copy = OnlineReference(T0)
    ref_copy.replan(ref.goal, 0.0)
    ref_copy.reset()
    assert ref_copy.duration == 0.0 and np.allclose(ref_copy.goal, T0, atol=1e-15)
    h = 1e-6
    inner = np.linspace(0.25, ref.duration - 0.05, 97)
    fd = (ref.sample(inner + h).acc - ref.sample(inner - h).acc) / (2 * h)
    jerk = ref.jerk(inner)
    assert np.abs(fd - jerk).max() <= 1e-4 * LIM.angular_jerk
    # velocity is the derivative of the pose
    fdp = (ref.sample(inner + h).pos[:, :3, 3] - ref.sample(inner - h).pos[:, :3, 3]) / (2 * h)
    assert np.abs(fdp - ref.sample(inner).vel[:, :3]).max() <= 1e-8


@needs_ruckig
def test_old_pieces_are_dropped_beyond_the_history(monkeypatch: pytest.MonkeyPatch) -> None:
    import elbowroom.trajectory.online as online

    monkeypatch.setattr(online, "HISTORY", 2)
    T0 = er.load_robot("seed7").fk(Q0)
    ref = OnlineReference(T0)
    rng = np.random.default_rng(6)
    for i in range(5):
        ref.replan(random_goal(rng, T0), 1.0 * i)
    pieces = ref._plan.pieces
    assert len(pieces) == 3 and pieces[0].t0 == 2.0  # two kept, the new one
    early = ref.sample(np.array([0.5, 1.5]))  # before the history: where it starts, at rest
    assert np.allclose(early.pos, ref.at(2.0).pos) and not early.vel.any()


@needs_ruckig
def test_pieces_match_ruckig_sampling() -> None:
    import ruckig

    rng = np.random.default_rng(8)
    for _ in range(20):
        inp = ruckig.InputParameter(6)
        inp.current_position = rng.normal(size=6).tolist()
        inp.current_velocity = (rng.normal(size=6) * 0.2).tolist()
        inp.current_acceleration = (rng.normal(size=6) * 0.5).tolist()
        inp.target_position = rng.normal(size=6).tolist()
        inp.target_velocity = (rng.normal(size=6) * 0.1).tolist()
        inp.max_velocity = [0.5] * 6
        inp.max_acceleration = [1.0] * 6
        inp.max_jerk = [4.0] * 6
        traj = ruckig.Trajectory(6)
        assert ruckig.Ruckig(6).calculate(inp, traj) == ruckig.Result.Working
        # the coordinates' frames: random rotations (the piece samples in the world frame)
        Q, Qr = pin.exp3(rng.normal(size=3)), pin.exp3(rng.normal(size=3))
        piece = Piece(0.0, np.zeros(3), np.eye(3), (Q, Qr), traj)
        t = np.linspace(0.0, traj.duration, 300)
        got = np.hstack(piece.coordinates(t)[:3])
        M = np.zeros((6, 6))
        M[:3, :3], M[3:, 3:] = Q, Qr
        want = np.array(
            [np.concatenate([M @ np.array(x) for x in traj.at_time(float(ti))[:3]]) for ti in t]
        )
        assert np.abs(got - want).max() <= 1e-9


def test_angular_rates_are_the_derivatives_of_the_rotation() -> None:
    rng = np.random.default_rng(9)
    h = 1e-5
    for scale in (0.05, 0.5, 1.5):  # series range, both, closed forms
        C = rng.normal(size=(4, 3)) * scale

        def r(t: np.ndarray, k: int = 0, C: np.ndarray = C) -> np.ndarray:
            t = t[:, None]
            return [
                C[0] + C[1] * t + C[2] * t**2 + C[3] * t**3,
                C[1] + 2 * C[2] * t + 3 * C[3] * t**2,
                2 * C[2] + 6 * C[3] * t,
                6 * C[3] + 0 * t,
            ][k]

        t = np.linspace(0.0, 1.0, 11)
        R = exp_batch(r(t))
        assert all(np.allclose(R[i], pin.exp3(r(t)[i]), atol=1e-14) for i in range(len(t)))
        w, al, jw = angular_rates(r(t), r(t, 1), r(t, 2), r(t, 3))
        Rdot = (exp_batch(r(t + h)) - exp_batch(r(t - h))) / (2 * h)
        W = Rdot @ R.transpose(0, 2, 1)
        w_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
        assert np.abs(w_fd - w).max() <= 1e-7
        rates = [angular_rates(r(t + s), r(t + s, 1), r(t + s, 2))[:2] for s in (h, -h)]
        assert np.abs((rates[0][0] - rates[1][0]) / (2 * h) - al).max() <= 1e-6
        assert np.abs((rates[0][1] - rates[1][1]) / (2 * h) - jw).max() <= 1e-5


# -------------------------------------------------------------------- refusals
@needs_ruckig
@pytest.mark.parametrize(
    ("goal", "field"),
    [
        ("up", "goal"),
        ([], "goal"),
        ([1.0, 2.0], "goal"),
        ([0.1, float("nan"), 0.2], "goal"),
        (np.eye(4) * 2.0, "goal"),
        (np.zeros((4, 4)), "goal"),
        ([[0.1, 0.2, 0.3], [0.1, 0.2]], "goal[1]"),
        ([[0.1, 0.2, 0.3], "x"], "goal[1]"),
        (np.zeros((2, 4)), "goal"),
    ],
)
def test_bad_goals_are_one_line_errors(goal: Any, field: str) -> None:
    ref = OnlineReference(np.eye(4))
    with pytest.raises(InputError) as info:
        ref.replan(goal, 0.0)
    assert info.value.field == field and "\n" not in str(info.value)
    assert ref.duration == 0.0


@needs_ruckig
@pytest.mark.parametrize(
    ("limits", "field"),
    [
        ({"velocity": -0.1}, "limits.velocity"),
        ({"angular_jerk": 0.0}, "limits.angular_jerk"),
        ({"jerk": float("inf")}, "limits.jerk"),
        ({"acceleration": True}, "limits.acceleration"),
        ({"speed": 0.2}, "limits.speed"),
        ([0.3, 1.0], "limits"),
    ],
)
def test_bad_limits_are_one_line_errors(limits: Any, field: str) -> None:
    with pytest.raises(InputError) as info:
        OnlineReference(np.eye(4), limits=limits)
    assert info.value.field == field and "\n" not in str(info.value)


@needs_ruckig
def test_bad_times_starts_and_overrides_are_refused() -> None:
    ref = OnlineReference(np.eye(4), limits={"velocity": 0.2})
    assert ref.limits.velocity == 0.2 and ref.limits.jerk == 5.0
    ref.replan([0.1, 0.0, 0.0], 1.0)
    for t, msg in ((float("nan"), "finite"), ("1", "finite"), (0.5, "when the current plan")):
        with pytest.raises(InputError, match=msg):
            ref.replan([0.0, 0.0, 0.0], t)  # type: ignore[arg-type]
    end = np.eye(4)
    end[:3, 3] = [0.1, 0.0, 0.0]
    other = SpeedOverride(er.plan_line(np.eye(4), end, 1.0))
    with pytest.raises(InputError, match=r"controller\.override"):
        ref.set_goal([0.0, 0.0, 0.0], other)
    with pytest.raises(InputError, match="start"):
        OnlineReference(np.ones((4, 4)))
    with pytest.raises(InputError, match="task"):
        OnlineReference(np.eye(4), task="joint")


@needs_ruckig
def test_an_unreachable_goal_is_refused_before_the_reference_changes(seed7: er.Robot) -> None:
    T0 = seed7.fk(Q0)
    ref = OnlineReference(T0, robot=seed7, q0=Q0)
    ref.replan(random_goal(np.random.default_rng(1), T0), 0.0)
    t = np.linspace(0.0, ref.duration + 0.5, 200)
    before, duration = ref.sample(t), ref.duration
    far = T0.copy()
    far[:3, 3] = [1.5, 0.0, 0.4]  # beyond the arm's reach
    with pytest.raises(UnreachableError, match=r"^goal: .*out of reach of 'seed7'") as info:
        ref.replan(far, 0.3)
    assert "\n" not in str(info.value)
    with pytest.raises(UnreachableError, match=r"^goal\[1\]: "):
        ref.replan([T0[:3, 3] + [0.02, 0.0, 0.0], far[:3, 3]], 0.3)
    after = ref.sample(t)
    assert ref.duration == duration
    for a, b in zip(before, after, strict=True):
        assert np.array_equal(a, b)
    # a position task (seed5) checks the position only
    seed5 = er.load_robot("seed5")
    q5 = np.radians([10, 40, -20, 70, 15])
    ref5 = OnlineReference(seed5.fk(q5), robot=seed5, q0=q5)
    assert ref5.task == "position"
    ref5.replan(seed5.fk(q5)[:3, 3] + [0.05, 0.03, -0.02], 0.0)
    with pytest.raises(UnreachableError, match="'seed5'"):
        ref5.replan(far[:3, 3], 1.0)


def test_without_ruckig_the_error_names_the_online_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ruckig", None)  # import ruckig -> ImportError
    with pytest.raises(MissingExtraError, match=r"elbowroom\[online\]") as info:
        OnlineReference(np.eye(4))
    assert info.value.extra == "online" and "\n" not in str(info.value)


# ------------------------------------------------------------------ closed loop
class _GoalFeed:
    """A controller that gives its online reference the next goal every ``every`` s."""

    def __init__(self, ctl: Any, ref: OnlineReference, goals: list[np.ndarray], every: float):
        self.ctl, self.ref, self.goals, self.every = ctl, ref, goals, every
        self.results: list[Replan] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.ctl, name)

    def reset(self, q0: Any = None) -> None:
        self.ctl.reset(q0)

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, obstacles: Any) -> Any:
        i = len(self.results)
        if i < len(self.goals) and t >= i * self.every - 1e-9:
            self.results.append(self.ref.set_goal(self.goals[i], self.ctl.override))
        return self.ctl.step(t, q, dq, obstacles)


@needs_ruckig
def test_closed_loop_goals_every_2_s_beside_a_ball(seed7: er.Robot) -> None:
    from elbowroom.control.osc import InverseDynamicsController
    from elbowroom.geometry.shapes import Sphere
    from elbowroom.scene.obstacles import Obstacle
    from elbowroom.sim.loop import LoopOptions, simulate
    from elbowroom.sim.plants import make_plant

    T0 = seed7.fk(Q0)
    ref = OnlineReference(T0, robot=seed7, q0=Q0)
    ctl = InverseDynamicsController(seed7, ref)
    goals = []
    for i, off in enumerate(([0.08, 0.0, -0.04], [0.0, 0.08, 0.04], [-0.06, -0.04, 0.0])):
        g = T0.copy()
        g[:3, 3] += off
        g[:3, :3] = pin.exp3(np.array([0.2, -0.1, 0.15]) * (i + 1) / 2) @ T0[:3, :3]
        goals.append(g)
    _, E, _ = seed7.srs_points(Q0)
    # 21 cm over the elbow: 3.2 cm from the upper arm at the start, within the repulsion
    ball = Obstacle(Sphere(E + np.array([0.0, 0.0, 0.21]), 0.04), name="ball")
    feed = _GoalFeed(ctl, ref, goals, 2.0)
    plant = make_plant("mujoco", seed7, [ball])
    log = simulate(cast("Controller", feed), plant, LoopOptions(duration=6.0), Q0)
    assert log.error is None and len(feed.results) == 3
    assert log.d[0, 0] <= 0.035 and log.f_v.max() > 0.0, "the ball is near: the arm yields"
    assert log.contacts.sum() == 0 and log.d.min() >= 0.015, log.d.min()
    assert log.ee_error.max() <= 1e-4, log.ee_error.max()
    for i, g in enumerate(goals):
        k = round(2.0 * (i + 1) / DT) - 1  # the last period before the next goal
        assert np.linalg.norm(log.x[k][:3, 3] - g[:3, 3]) <= 1e-5
        assert np.linalg.norm(pin.log3(log.x[k][:3, :3] @ g[:3, :3].T)) <= 1e-4
    # the logged reference is continuous: steps within the speed limit times the period
    step = np.linalg.norm(np.diff(log.x_d[:, :3, 3], axis=0), axis=1).max()
    assert step <= LIM.velocity * DT * (1 + 1e-6)
