"""Speed override: stop anywhere, resume, same path, continuous acceleration, bounded jerk."""

from __future__ import annotations

import numpy as np
import pytest

import elbowroom as er
from elbowroom.errors import InputError

DT = 1e-3


def run(
    traj: er.Trajectory, events: dict[int, float], ramp: float = 0.3, steps: int = 20000
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    ov = er.SpeedOverride(traj, ramp_time=ramp)
    taus, pos, vel, acc = [], [], [], []
    for k in range(steps):
        if k in events:
            ov.set_target(events[k])
        ref = ov.advance(DT)
        taus.append(ov.tau)
        pos.append(ref.pos)
        vel.append(ref.vel)
        acc.append(ref.acc)
        if ov.finished and k > max(events, default=0):
            break
    return np.array(taus), np.array(pos), np.array(vel), np.array(acc)


def point_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each point to the polyline through ``line`` (m, 3)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.empty(len(points))
    for i, p in enumerate(points):
        u = np.clip(np.einsum("ij,ij->i", p - a, ab) / L2, 0, 1)
        out[i] = np.min(np.linalg.norm(a + u[:, None] * ab - p, axis=1))
    return out


def test_stopped_and_resumed_line_traces_the_same_path() -> None:
    start = np.eye(4)
    start[:3, 3] = [0.4, 0.0, 0.5]
    end = start.copy()
    end[:3, 3] = [0.2, 0.3, 0.6]
    traj = er.plan_line(start, end, 3.0)
    taus, pos, vel, acc = run(traj, {1234: 0.0, 2500: 1.0})
    assert taus[-1] == traj.duration
    assert np.all(np.diff(taus) >= 0), "trajectory time never runs backwards"
    stopped = np.where(np.diff(taus) == 0)[0]
    assert len(stopped) > 100, "the reference actually stood still"
    np.testing.assert_allclose(vel[stopped[0] + 1], 0.0, atol=1e-15)
    p = pos[:, :3, 3]
    nominal = traj.sample(np.linspace(0, traj.duration, 3001)).pos[:, :3, 3]
    hausdorff = max(
        point_to_polyline(p, nominal).max(), point_to_polyline(nominal[::10], p[::5]).max()
    )
    assert hausdorff <= 1e-9, hausdorff
    # Reference acceleration continuous (no jump beyond jerk * dt) and jerk bounded.
    jerk = np.diff(acc, axis=0) / DT
    assert np.abs(jerk).max() < 50.0
    free = traj.sample(np.linspace(0, traj.duration, 3001))
    free_jerk = np.abs(np.diff(free.acc, axis=0) / (traj.duration / 3000)).max()
    assert np.abs(jerk).max() < 20 * max(free_jerk, 1.0)


def test_every_sample_lies_on_a_curved_joint_path() -> None:
    rng = np.random.default_rng(2)
    W = rng.uniform(-1, 1, (4, 7))
    traj = er.plan_joint(W, [0.0, 1.0, 2.0, 3.0])
    taus, pos, vel, acc = run(traj, {700: 0.0, 900: 0.4, 1400: 0.0, 2600: 1.0}, ramp=0.25)
    np.testing.assert_allclose(pos, traj.sample(taus).pos, atol=1e-12)
    assert taus[-1] == traj.duration
    # vel = x'(tau) sigma, acc = x''(tau) sigma^2 + x'(tau) sigma' agree with the samples.
    fd = np.diff(pos, axis=0) / DT
    assert np.abs(fd - 0.5 * (vel[1:] + vel[:-1])).max() < 1e-4
    assert np.abs(np.diff(acc, axis=0)).max() < 0.5


def test_stop_mid_ramp_and_state() -> None:
    traj = er.plan_joint([[0.0], [1.0]], [0.0, 2.0])
    ov = er.SpeedOverride(traj, ramp_time=0.5)
    for _ in range(300):
        ov.advance(DT)
    ov.stop()
    for _ in range(100):
        ov.advance(DT)
    ov.resume()  # reverses mid-ramp: sigma stays within [0, 1], sigma' continuous
    sig = []
    for _ in range(800):
        ov.advance(DT)
        sig.append(ov.sigma)
    assert min(sig) >= 0.0 and max(sig) <= 1.0
    assert ov.sigma == 1.0
    ov.stop()
    for _ in range(600):
        ov.advance(DT)
    assert ov.stopped and not ov.finished
    with pytest.raises(InputError, match="speed target"):
        ov.set_target(1.5)
    with pytest.raises(InputError, match="dt"):
        ov.advance(0.0)
