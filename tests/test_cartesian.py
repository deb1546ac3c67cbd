"""Cartesian lines and arcs, orientation slerp, joins, the task image of joint motion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import elbowroom as er
import elbowroom.trajectory as tj
from elbowroom.errors import InputError, UnreachableError


def pose(xyz: list[float], rotvec: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = xyz
    return T


T0 = pose([0.4, 0.1, 0.5], [0.3, -0.2, 0.1])
T1 = pose([0.2, -0.3, 0.7], [-1.0, 0.8, 2.0])


@pytest.mark.parametrize("profile", ["quintic", "cubic", "trapezoid", "jerk"])
def test_line_stays_on_segment_and_slerps(profile: str) -> None:
    traj = er.plan_line(T0, T1, 2.5, profile=profile)
    t = np.linspace(-0.1, 2.6, 4001)
    s = traj.sample(t)
    assert s.pos.shape == (4001, 4, 4) and s.vel.shape == (4001, 6)
    p0, p1 = T0[:3, 3], T1[:3, 3]
    d = p1 - p0
    lam = (s.pos[:, :3, 3] - p0) @ d / (d @ d)
    assert lam.min() >= -1e-12 and lam.max() <= 1 + 1e-12
    off = s.pos[:, :3, 3] - (p0 + lam[:, None] * d)
    assert np.abs(off).max() < 1e-12
    # Orientation equals scipy's slerp at the same fraction of the motion.
    ref = Slerp([0.0, 1.0], Rotation.from_matrix([T0[:3, :3], T1[:3, :3]]))(np.clip(lam, 0, 1))
    assert np.abs(s.pos[:, :3, :3] - ref.as_matrix()).max() < 1e-12
    np.testing.assert_allclose(traj.end, T1, atol=1e-14)


def test_velocity_and_acceleration_are_the_derivatives() -> None:
    arc = er.plan_arc(T0, [0.35, -0.05, 0.65], T1, 2.0)
    for traj in (er.plan_line(T0, T1, 2.0), arc):
        t = np.linspace(0.05, 1.95, 300)
        h = 1e-6
        sp, sm, s = traj.sample(t + h), traj.sample(t - h), traj.sample(t)
        v_fd = (sp.pos[:, :3, 3] - sm.pos[:, :3, 3]) / (2 * h)
        assert np.abs(v_fd - s.vel[:, :3]).max() < 1e-7
        # Angular velocity: R' R^T = [w]x.
        Rd = (sp.pos[:, :3, :3] - sm.pos[:, :3, :3]) / (2 * h)
        W = Rd @ np.transpose(s.pos[:, :3, :3], (0, 2, 1))
        w_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
        assert np.abs(w_fd - s.vel[:, 3:]).max() < 1e-7
        a_fd = (sp.vel - sm.vel) / (2 * h)
        assert np.abs(a_fd - s.acc).max() < 1e-6


def test_arc_through_three_points() -> None:
    via = np.array([0.35, -0.05, 0.65])
    traj = er.plan_arc(T0, via, T1, 3.0)
    seg = traj.segments[0]
    pts = traj.sample(np.linspace(0, 3, 2001)).pos[:, :3, 3]
    r = np.linalg.norm(pts - seg.center, axis=1)
    assert np.abs(r - seg.radius).max() < 1e-12
    assert np.abs((pts - seg.center) @ np.cross(seg.e1, seg.e2)).max() < 1e-12  # planar
    assert np.min(np.linalg.norm(pts - via, axis=1)) < 1e-3  # passes (near) the via point
    np.testing.assert_allclose(pts[-1], T1[:3, 3], atol=1e-12)
    with pytest.raises(InputError, match="on a line"):
        er.plan_arc(T0, (T0[:3, 3] + T1[:3, 3]) / 2, T1, 1.0)


def test_tangent_joins_are_passed_at_speed() -> None:
    """Line, tangent quarter circle, line: one run, velocity continuous and non-zero at joins."""
    start = pose([0.0, 0.0, 0.5], [0, 0, 0])
    r = 0.1
    path = er.plan_path(
        start,
        [
            {"kind": "line", "to": [0.2, 0.0, 0.5]},
            {
                "kind": "arc",
                "via": [0.2 + r * np.sin(np.pi / 4), r - r * np.cos(np.pi / 4), 0.5],
                "to": [0.2 + r, r, 0.5],
            },
            {"kind": "line", "to": [0.2 + r, 0.3, 0.5]},
        ],
        duration=3.0,
    )
    assert isinstance(path, tj.CartesianRun) and len(path.segments) == 3
    joins = np.cumsum([s.lam for s in path.segments])[:2] / path.total
    for j in joins:
        # Find the time at which the path parameter reaches the join.
        t = np.linspace(0, 3, 300001)
        p = path.law(t / 3.0)[0]
        tj_ = t[np.argmin(np.abs(p - j))]
        before, after = path.sample(tj_ - 1e-7).vel[0], path.sample(tj_ + 1e-7).vel[0]
        assert np.linalg.norm(before[:3]) > 0.05
        assert np.abs(before - after).max() < 1e-5
    # A corner is not passed at speed: the reference comes to rest there.
    corner = er.plan_path(
        start,
        [{"kind": "line", "to": [0.2, 0.0, 0.5]}, {"kind": "line", "to": [0.2, 0.2, 0.5]}],
        duration=2.0,
    )
    assert isinstance(corner, tj.Sequenced) and len(corner.parts) == 2
    t_join = corner.parts[0].duration
    np.testing.assert_allclose(corner.sample(t_join).vel, 0.0, atol=1e-12)


def test_pure_rotation_and_timing_by_limits() -> None:
    T2 = T0.copy()
    T2[:3, :3] = T1[:3, :3]
    traj = er.plan_line(T0, T2, 1.0)
    s = traj.sample(np.linspace(0, 1, 11))
    assert np.abs(s.pos[:, :3, 3] - T0[:3, 3]).max() < 1e-15
    assert np.abs(s.vel[:, :3]).max() == 0.0 and np.abs(s.vel[:, 3:]).max() > 0
    fast = er.plan_line(T0, T1, None, speed=0.5, acceleration=2.0, profile="trapezoid")
    v = np.linalg.norm(fast.sample(np.linspace(0, fast.duration, 2001)).vel[:, :3], axis=1)
    assert v.max() == pytest.approx(0.5, rel=1e-3) or v.max() < 0.5


def test_task_image_of_a_joint_trajectory() -> None:
    robot = er.load_robot("seed7")
    q0 = np.radians([10, 40, -20, 70, 15, 30, 0])
    q1 = q0 + np.radians([20, -10, 15, 10, -20, 15, 30])
    joint = er.plan_joint([q0, q1], [0, 2.0])
    task = tj.TaskFromJoint(joint, robot)
    t = np.linspace(0.1, 1.9, 50)
    s, h = task.sample(t), 1e-6
    sp, sm = task.sample(t + h), task.sample(t - h)
    assert np.abs((sp.pos[:, :3, 3] - sm.pos[:, :3, 3]) / (2 * h) - s.vel[:, :3]).max() < 1e-7
    assert np.abs((sp.vel - sm.vel) / (2 * h) - s.acc).max() < 1e-6


def test_reachability_check_names_the_trajectory() -> None:
    robot = er.load_robot("seed7")
    q0 = np.radians([10, 40, -20, 70, 15, 30, 0])
    start = robot.fk(q0)
    far = start.copy()
    far[:3, 3] = [1.5, 0.0, 0.5]
    with pytest.raises(UnreachableError, match=r"trajectory.*out of reach"):
        tj.check_reachable(er.plan_line(start, far, 2.0), robot, q0)
    near = start.copy()
    near[:3, 3] += [0.05, 0.0, -0.05]
    q_end = tj.check_reachable(er.plan_line(start, near, 2.0), robot, q0)
    np.testing.assert_allclose(robot.fk(q_end), near, atol=1e-9)
    with pytest.raises(InputError, match="duration"):
        er.plan_line(start, near, 0.0)
    with pytest.raises(InputError, match=r"^end_pose"):
        er.plan_line(start, np.full((4, 4), np.nan), 1.0)
