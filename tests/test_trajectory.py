"""Joint trajectories and splines, limit checks and retiming (with hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import elbowroom as er
import elbowroom.trajectory as tj
from elbowroom.errors import ElbowroomError, InputError


def test_point_to_point_each_profile() -> None:
    q0, q1 = np.zeros(3), np.array([1.0, -0.5, 0.2])
    for profile in ("quintic", "cubic", "trapezoid", "jerk"):
        traj = er.plan_joint([q0, q1], [0.0, 2.0], profile=profile)
        assert traj.duration == 2.0
        np.testing.assert_array_equal(traj.start, q0)
        np.testing.assert_allclose(traj.end, q1, atol=1e-15)
        s = traj.sample(np.linspace(0, 2, 101))
        assert s.pos.shape == s.vel.shape == s.acc.shape == (101, 3)
        # Every joint on the same straight joint-space line.
        frac = (s.pos - q0) / (q1 - q0)
        np.testing.assert_allclose(frac, frac[:, :1].repeat(3, axis=1), atol=1e-12)


@pytest.mark.parametrize("order", [3, 5])
def test_spline_through_waypoints_and_smooth(order: int) -> None:
    rng = np.random.default_rng(3)
    W = rng.uniform(-1, 1, (6, 7))
    times = np.cumsum(rng.uniform(0.3, 1.0, 6)) - 0.3
    profile = "quintic" if order == 5 else "cubic"
    traj = er.plan_joint(W, times, profile=profile, start_velocity=0.1, end_velocity=-0.2)
    t_rel = times - times[0]
    np.testing.assert_allclose(traj.sample(t_rel).pos, W, atol=1e-12)
    # Given end conditions.
    np.testing.assert_allclose(traj.sample(1e-300).vel, 0.1, atol=1e-9)
    np.testing.assert_allclose(traj._eval(np.array([traj.duration])).vel, -0.2, atol=1e-9)
    # Continuity at the interior knots of position, velocity, acceleration (and jerk, quintic).
    eps = 1e-9
    for tk in t_rel[1:-1]:
        lo = traj.sample(tk - eps)
        hi = traj.sample(tk + eps)
        for a, b, scale in ((lo.pos, hi.pos, 10), (lo.vel, hi.vel, 100), (lo.acc, hi.acc, 1000)):
            assert np.abs(a - b).max() < scale * eps * 10
        if order == 5:
            assert np.abs(traj.jerk(tk - eps) - traj.jerk(tk + eps)).max() < 1e-4
    # Dense samples: no jump anywhere: each increment of acceleration (velocity) is bounded
    # by the largest jerk (acceleration) times the sample spacing.
    t = np.linspace(0, traj.duration, 20001)
    dt = t[1] - t[0]
    s = traj.sample(t)
    jerk_max = np.abs(traj.jerk(t)).max(axis=0)
    assert np.all(np.abs(np.diff(s.acc, axis=0)) <= jerk_max * dt * 1.01 + 1e-12)
    assert np.all(np.abs(np.diff(s.vel, axis=0)) <= np.abs(s.acc).max(axis=0) * dt * 1.01)


def test_spline_times_from_limits_fit_exactly() -> None:
    rng = np.random.default_rng(5)
    W = rng.uniform(-1.5, 1.5, (5, 7))
    lim = tj.JointLimits(velocity=np.full(7, 2.0), acceleration=np.full(7, 8.0))
    traj = er.plan_joint(W, limits=lim)
    report = er.check_limits(traj, lim)
    assert report.ok, str(report)
    # The shortest uniform timing: one of the two limits is touched.
    assert max(report.ratios["velocity"], report.ratios["acceleration"]) == pytest.approx(
        1.0, abs=1e-5
    )


def test_limit_report_says_where_and_by_how_much() -> None:
    traj = er.plan_joint([[0.0, 0.0], [2.0, 0.1]], [0.0, 1.0])
    report = er.check_limits(traj, {"velocity": 2.0, "acceleration": 100.0})
    assert not report.ok
    v = report.worst
    assert v is not None and v.quantity == "velocity" and v.joint == 0
    assert v.time == pytest.approx(0.5, abs=1e-3)
    assert v.value == pytest.approx(2.0 * 1.875) and v.ratio == pytest.approx(1.875)
    assert "exceeds 2 by 87.5%" in str(v)
    fixed = er.retime(traj, {"velocity": 2.0, "acceleration": 100.0})
    assert fixed.duration == pytest.approx(1.875, rel=1e-5)
    assert er.check_limits(fixed, {"velocity": 2.0, "acceleration": 100.0}).ok
    # Given times that break given limits are refused with the figure.
    with pytest.raises(InputError, match="breaks its limits"):
        er.plan_joint(
            [[0.0, 0.0], [2.0, 0.1]], [0.0, 1.0], limits={"velocity": 2.0, "acceleration": 100.0}
        )


def test_torque_limits_with_a_robot() -> None:
    robot = er.load_robot("seed7")
    q0 = np.zeros(7)
    q1 = np.radians([60, 50, 0, 60, 0, 40, 0])
    fast = er.plan_joint([q0, q1], [0.0, 0.15])
    # Only torque limits bind: velocity and acceleration are left free.
    lim = tj.JointLimits(np.full(7, np.inf), np.full(7, np.inf), torque=robot.tau_max)
    report = er.check_limits(fast, lim, robot=robot)
    assert report.violations and all(v.quantity == "torque" for v in report.violations)
    slow = er.retime(fast, lim, robot=robot)
    assert slow.duration > fast.duration
    after = er.check_limits(slow, lim, robot=robot)
    assert after.ok and after.ratios["torque"] == pytest.approx(1.0, abs=1e-4)
    # Gravity alone beyond the limit: no timing fixes it.
    weak = tj.JointLimits(robot.dq_max, np.full(7, 1e3), torque=np.full(7, 1.0))
    with pytest.raises(ElbowroomError, match="gravity"):
        er.retime(fast, weak, robot=robot)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    W=arrays(
        np.float64,
        st.tuples(st.integers(2, 6), st.integers(1, 7)),
        elements=st.floats(-3, 3, allow_nan=False),
    ),
    vmax=st.floats(0.1, 5.0),
    amax=st.floats(0.5, 50.0),
    jmax=st.floats(5.0, 500.0),
    profile=st.sampled_from(["quintic", "cubic", "trapezoid", "jerk"]),
)
def test_planned_trajectories_keep_random_limits(
    W: np.ndarray, vmax: float, amax: float, jmax: float, profile: str
) -> None:
    # Consecutive waypoints must differ for times from limits.
    W = W + np.arange(len(W))[:, None] * 1e-3
    lim = {"velocity": vmax, "acceleration": amax}
    if profile in ("jerk", "quintic"):
        lim["jerk"] = jmax
    traj = er.plan_joint(W, profile=profile, limits=lim)
    t = np.linspace(0, traj.duration, 3001)
    s = traj.sample(t)
    assert np.all(np.isfinite(s.pos)) and np.all(np.isfinite(s.vel)) and np.all(np.isfinite(s.acc))
    assert er.check_limits(traj, lim, rtol=1e-5).ok
    np.testing.assert_allclose(s.pos[0], W[0], atol=1e-12)
    np.testing.assert_allclose(s.pos[-1], W[-1], atol=1e-9)
    # Retiming a too-fast version of the same path brings it back within limits.
    fast = traj.scaled(0.5)
    assert er.check_limits(er.retime(fast, lim), lim, rtol=1e-5).ok


def test_bad_input_names_the_entry() -> None:
    with pytest.raises(InputError, match=r"times\[2\]"):
        er.plan_joint([[0.0], [1.0], [2.0]], [0.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r"waypoints\[1\].*finite"):
        er.plan_joint([[0.0], [np.nan]], [0.0, 1.0])
    with pytest.raises(InputError, match=r"times\[1\].*increase"):
        er.plan_joint([[0.0], [1.0]], [0.0, 0.0])
    with pytest.raises(InputError, match="duration"):
        tj.PointToPoint(np.zeros(1), np.ones(1), -1.0, tj.Quintic())
    with pytest.raises(ElbowroomError, match="unknown profile 'quintik'"):
        er.plan_joint([[0.0], [1.0]], [0.0, 1.0], profile="quintik")
    with pytest.raises(InputError, match="limits to compute"):
        er.plan_joint([[0.0], [1.0]])
    with pytest.raises(InputError, match=r"limits\.velocity"):
        er.plan_joint([[0.0], [1.0]], limits={"velocity": -1.0, "acceleration": 1.0})
    with pytest.raises(InputError, match="jerk limit"):
        er.plan_joint(
            [[0.0], [1.0]],
            profile="cubic",
            limits={"velocity": 1.0, "acceleration": 1.0, "jerk": 9.0},
        )
    with pytest.raises(InputError, match="t"):
        er.plan_joint([[0.0], [1.0]], [0.0, 1.0]).sample([0.0, np.nan])


def test_scalar_fast_path_equals_vectorized_sampling() -> None:
    rng = np.random.default_rng(8)
    W = rng.uniform(-1, 1, (6, 7))
    T0, T1 = np.eye(4), np.eye(4)
    T1[:3, 3] = [0.1, 0.2, 0.3]
    T1[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    trajs = [
        er.plan_joint(W, [0, 1, 2, 3, 4, 5]),
        er.plan_joint(W, [0, 1, 2, 3, 4, 5], profile="cubic"),
        er.plan_joint(W[:2], [0, 2], profile="jerk"),
        er.plan_joint(W[:3], [0, 1, 2], profile="trapezoid"),
        er.plan_line(T0, T1, 2.0),
        er.plan_arc(T0, [0.05, 0.15, 0.1], T1, 2.0, profile="jerk"),
        er.plan_path(
            T0, [{"kind": "line", "to": [0.1, 0, 0]}, {"kind": "line", "to": [0.1, 0.1, 0]}], 2.0
        ),
        er.plan_joint(W[:2], [0, 2]).scaled(1.7),
    ]
    for traj in trajs:
        for t in np.linspace(-0.1, traj.duration + 0.1, 41):
            a, b = traj.at(t), traj.sample(t)
            assert np.abs(a.pos - b.pos[0]).max() < 1e-13
            assert np.abs(a.vel - b.vel[0]).max() < 1e-12
            assert np.abs(a.acc - b.acc[0]).max() < 1e-10


@pytest.mark.parametrize("order", [3, 5])
def test_a_scaled_spline_is_the_same_path_slower(order: int) -> None:
    """Spline.scaled(k) rebuilds the spline (it stays a Spline, so retime keeps its jerk
    and knots) and is exactly q(t / k): position, q'/k and q''/k^2 to 1e-10."""
    from elbowroom.trajectory.joint import Spline

    W = np.array([[0.0, 0.2], [0.3, -0.1], [0.1, 0.4], [0.5, 0.0]])
    spline = Spline(np.array([0.0, 1.0, 2.5, 3.0]), W, order)
    for k in (0.4, 1.7):
        slow = spline.scaled(k)
        assert isinstance(slow, Spline) and slow.duration == pytest.approx(3.0 * k)
        t = np.linspace(0.0, spline.duration, 97)
        a, b = spline.sample(t), slow.sample(t * k)
        np.testing.assert_allclose(b.pos, a.pos, atol=1e-10)
        np.testing.assert_allclose(b.vel, a.vel / k, atol=1e-10)
        np.testing.assert_allclose(b.acc, a.acc / k**2, atol=1e-9)
    with pytest.raises(InputError, match="factor"):
        spline.scaled(0.0)
