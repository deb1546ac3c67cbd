"""The depth-camera model: ray casting, visibility, noise, timing, dropouts, reproducibility."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import elbowroom as er
from elbowroom.errors import InputError
from elbowroom.geometry import Box, Capsule, PointCloud, Sphere, distance
from elbowroom.geometry.raycast import ray_box, ray_capsule, ray_sphere
from elbowroom.scene.camera import Camera
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle
from elbowroom.scene.proximity import arm_geometry


def scene() -> list[Any]:
    return [
        Obstacle(Sphere([0.4, 0.0, 0.5], 0.1), ConstantVelocity([0.0, 0.3, 0.0])),
        Box([0.0, 0.0, 0.2], [0.2, 0.3, 0.2], [[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]]),
        Capsule([0.0, -0.3, 0.8], [0.0, 0.3, 0.9], 0.05),
    ]


def cam(**kw: Any) -> Camera:
    opts: dict[str, Any] = dict(width=64, height=48, rate_hz=30.0)
    opts.update(kw)
    return Camera.look_at([1.6, 0.3, 0.9], [0.0, 0.0, 0.5], **opts)


def sd(p: np.ndarray, s: Any) -> float:
    return distance(Sphere(p, 0.0), s).distance


def test_points_lie_on_the_visible_surfaces_at_capture_time() -> None:
    obs = scene()
    c = cam()
    f = c.frame(3, obs)
    assert len(f) > 300
    shapes = [o.shape_at(f.stamp) if isinstance(o, Obstacle) else o for o in obs]
    for p in f.points:
        assert min(abs(sd(p, s)) for s in shapes) < 1e-9
    # The moving sphere is seen where it was at the stamp, not where it is later.
    later = obs[0].shape_at(f.stamp + 0.5)
    on_sphere = [p for p in f.points if abs(sd(p, shapes[0])) < 1e-9]
    assert on_sphere and all(abs(sd(p, later)) > 1e-3 for p in on_sphere)
    # Only the side facing the camera is seen.
    to_cam = c.origin - shapes[0].center
    assert all((p - shapes[0].center) @ to_cam > 0 for p in on_sphere)


def test_occlusion_and_occluders() -> None:
    c = Camera.look_at([2.0, 0.0, 0.5], [0.0, 0.0, 0.5], width=40, height=30)
    front = Box([0.8, 0.0, 0.5], [0.05, 0.5, 0.5])
    hidden = Sphere([0.0, 0.0, 0.5], 0.1)
    f = c.frame(0, [front, hidden])
    assert len(f) > 0
    assert all(abs(sd(p, hidden)) > 1e-3 for p in f.points)  # fully behind the box
    f2 = c.frame(0, [hidden])
    assert len(f2) > 0
    # The arm as an occluder: it hides the sphere but gives no points of its own.
    arm = Capsule([1.0, 0.0, 0.0], [1.0, 0.0, 1.0], 0.2)
    f3 = c.frame(0, [hidden], occluders=[arm])
    assert len(f3) < len(f2)
    assert all(abs(sd(p, hidden)) < 1e-9 for p in f3.points)


def test_point_cloud_obstacles_are_projected_nearest_first() -> None:
    c = Camera.look_at([2.0, 0.0, 0.5], [0.0, 0.0, 0.5], width=32, height=24)
    rng = np.random.default_rng(0)
    near = PointCloud(rng.uniform([0.5, -0.2, 0.3], [0.55, 0.2, 0.7], (3000, 3)))
    far = PointCloud(rng.uniform([-0.5, -0.2, 0.3], [-0.45, 0.2, 0.7], (3000, 3)))
    f = c.frame(0, [near, far])
    assert len(f) > 20
    near_set = {tuple(p) for p in near.points}
    assert all(tuple(p) in near_set for p in f.points)  # the far cloud is hidden, points kept exact


def test_range_noise_has_the_stated_spread() -> None:
    obs = [Box([0.0, 0.0, 0.5], [0.05, 1.0, 1.0])]
    clean = cam(noise_std=0.0).frame(0, obs)
    noisy = cam(noise_std=0.004).frame(0, obs)
    assert len(clean) == len(noisy)
    o = clean.origin
    along = np.linalg.norm(noisy.points - o, axis=1) - np.linalg.norm(clean.points - o, axis=1)
    assert np.std(along) == pytest.approx(0.004, rel=0.1)
    assert abs(np.mean(along)) < 0.001
    # The noise moves points along their rays only.
    u = (clean.points - o) / np.linalg.norm(clean.points - o, axis=1, keepdims=True)
    off = noisy.points - clean.points
    np.testing.assert_allclose(np.linalg.norm(np.cross(off, u), axis=1), 0.0, atol=1e-12)


def test_seeded_and_reproducible() -> None:
    obs = scene()
    opts = dict(noise_std=0.003, dropout=0.3, latency=0.04, latency_jitter=0.02, seed=42)
    a = cam(**opts).frames(2.0, obs)
    b = cam(**opts).frames(2.0, obs)
    assert [f.index for f in a] == [f.index for f in b]
    assert [f.arrival for f in a] == [f.arrival for f in b]
    for fa, fb in zip(a, b, strict=True):
        np.testing.assert_array_equal(fa.points, fb.points)
    # A frame does not depend on which frames were asked for before.
    c = cam(**opts)
    k = a[5].index
    np.testing.assert_array_equal(c.frame(k, obs).points, a[5].points)
    other = cam(**{**opts, "seed": 43}).frames(2.0, obs)
    assert [f.index for f in other] != [f.index for f in a]


def test_latency_and_dropouts_show_in_timestamps() -> None:
    obs = scene()
    c = cam(rate_hz=30.0, latency=0.05, dropout=0.25, seed=7, width=16, height=12)
    frames = c.frames(10.0, obs)
    idx = np.array([f.index for f in frames])
    stamps = np.array([f.stamp for f in frames])
    arrivals = np.array([f.arrival for f in frames])
    np.testing.assert_allclose(stamps, idx / 30.0, atol=1e-12)
    np.testing.assert_allclose(arrivals - stamps, 0.05, atol=1e-12)
    gaps = np.diff(idx)
    assert gaps.min() == 1 and gaps.max() >= 2  # consecutive frames, and holes where frames dropped
    total = math.floor((10.0 - 0.05) * 30.0) + 1
    dropped = total - len(frames)
    assert dropped == sum(c.dropped(k) for k in range(total))
    assert 0.15 < dropped / total < 0.35
    # Jitter: arrival - stamp spreads over [latency, latency + jitter].
    j = cam(latency=0.02, latency_jitter=0.03, seed=1, width=8, height=6).frames(5.0, obs)
    lat = np.array([f.latency for f in j])
    assert lat.min() >= 0.02 and lat.max() <= 0.05 and lat.max() - lat.min() > 0.02


def test_frame_at_gives_the_newest_delivered_frame() -> None:
    obs = scene()
    c = cam(rate_hz=10.0, latency=0.03, dropout=0.3, seed=5, width=16, height=12)
    frames = c.frames(5.0, obs)
    assert c.frame_at(0.0, obs) is None
    first = frames[0]
    assert c.frame_at(first.arrival - 1e-6, obs) is None
    assert c.obstacle_at(first.arrival - 1e-6, obs).shape.points.shape == (0, 3)
    for t in np.linspace(first.arrival, 5.0, 300):
        got = c.frame_at(float(t), obs)
        arrived = [f for f in frames if f.arrival <= t]
        assert got is not None and got.index == max(f.index for f in arrived)
        assert got.age(float(t)) >= 0.03 - 1e-12
    # The obstacle handed to the controller is one object per frame (its k-d tree is reused).
    t = frames[3].arrival + 1e-4
    assert c.obstacle_at(t, obs) is c.obstacle_at(t + 1e-5, obs)


def test_controller_sees_only_the_delivered_cloud(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    obstacle = Obstacle(Sphere([0.3, 0.0, 0.6], 0.05), ConstantVelocity([-0.1, 0.0, 0.0]))
    q = np.zeros(7)
    # A camera behind the arm sees the obstacle's arm-facing side.
    c = Camera.look_at([-1.5, 0.0, 0.6], [0.3, 0.0, 0.6], width=160, height=120, latency=0.1)
    (before,) = arm_geometry(robot).proximity(q, [c.obstacle_at(0.05, [obstacle])])
    assert before.distance == math.inf  # nothing delivered yet: no force
    (seen,) = arm_geometry(robot).proximity(q, [c.obstacle_at(0.5, [obstacle])])
    (now,) = arm_geometry(robot).proximity(q, [obstacle], t=0.5)
    frame = c.frame_at(0.5, [obstacle])
    assert frame is not None and frame.stamp <= 0.4 + 1e-12
    (at_stamp,) = arm_geometry(robot).proximity(q, [obstacle], t=frame.stamp)
    # The camera's distance is the true one at capture time, up to the pixel spacing
    # (about 2 mm here), and larger than the true one now: the obstacle approaches.
    assert at_stamp.distance <= seen.distance <= at_stamp.distance + 0.003
    assert seen.distance > now.distance + 0.009
    # A camera on the far side sees only the back of the obstacle: the distance is overestimated.
    far = Camera.look_at([1.5, 0.0, 0.6], [0.3, 0.0, 0.6], width=160, height=120)
    (back,) = arm_geometry(robot).proximity(q, [far.obstacle_at(0.0, [obstacle])])
    assert back.distance > now.distance + 0.05


def test_ray_intersections() -> None:
    rng = np.random.default_rng(0)
    o = np.array([1.5, 0.2, 0.3])
    D = -o + rng.normal(scale=0.6, size=(4000, 3))  # aimed roughly at the shapes
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    shapes: list[Any] = [
        Sphere([0.0, 0.0, 0.0], 0.4),
        Capsule([0.0, -0.5, 0.0], [0.2, 0.5, 0.3], 0.25),
        Box([0.0, 0.0, 0.0], [0.3, 0.4, 0.5], [[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]]),
    ]
    funcs = [
        lambda s: ray_sphere(o, D, s.center, s.radius),
        lambda s: ray_capsule(o, D, s.a, s.b, s.radius),
        lambda s: ray_box(o, D, s.center, s.R, s.half_extents),
    ]
    for s, fn in zip(shapes, funcs, strict=True):
        t = fn(s)
        hit = np.isfinite(t)
        assert 100 < hit.sum() < len(t)
        for ti, d in zip(t[hit][:300], D[hit][:300], strict=True):
            assert abs(sd(o + ti * d, s)) < 1e-9  # on the surface
            assert sd(o + 0.999 * ti * d, s) > 0  # and the first one along the ray
        for d in D[~hit][:100]:  # misses stay outside all along
            samples = o + np.linspace(0.0, 4.0, 400)[:, None] * d
            assert min(sd(p, s) for p in samples[::10]) > 0


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"dropout": 1.0}, "camera.dropout"),
        ({"dropout": -0.1}, "camera.dropout"),
        ({"latency": -0.01}, "camera.latency"),
        ({"rate_hz": 0.0}, "camera.rate_hz"),
        ({"rate_hz": float("nan")}, "camera.rate_hz"),
        ({"width": 0}, "camera.width"),
        ({"height": 2.5}, "camera.height"),
        ({"fov_deg": 180.0}, "camera.fov_deg"),
        ({"noise_std": -1.0}, "camera.noise_std"),
        ({"min_range": 1.0, "max_range": 0.5}, "camera.max_range"),
        ({"seed": -1}, "camera.seed"),
    ],
)
def test_bad_camera_options(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(InputError) as err:
        cam(**kwargs)
    assert err.value.field == field


def test_bad_camera_poses() -> None:
    with pytest.raises(InputError, match=r"camera\.pose"):
        Camera(np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(InputError, match=r"camera\.pose"):
        Camera(bad)
    with pytest.raises(InputError, match=r"camera\.target"):
        Camera.look_at([0, 0, 0], [0, 0, 0])
    with pytest.raises(InputError, match=r"camera\.up"):
        Camera.look_at([0, 0, 0], [0, 0, 1])
    with pytest.raises(InputError, match="k"):
        cam().frame(-1, [])


def test_capsule_culling_changes_no_hit() -> None:
    """ray_capsule tests only the rays that meet the capsule's bounding ball: the same
    rays hit as when every ray is tested, at the same range to rounding (the matrix
    products run on fewer rows), the camera inside the ball or the capsule included."""
    from elbowroom.geometry.raycast import _ray_capsule_all, ray_capsule

    rng = np.random.default_rng(11)
    D = rng.normal(size=(4000, 3))
    D /= np.linalg.norm(D, axis=1)[:, None]
    hits = 0
    for i in range(300):
        a = rng.normal(size=3) * 0.5
        b = a + rng.normal(size=3) * 0.3 * (i % 10 != 0)  # some zero-length capsules
        r = float(rng.uniform(0.01, 0.1))
        o = rng.normal(size=3) * 0.3 if i % 3 else a + 0.5 * (b - a)  # some from inside
        culled, every = ray_capsule(o, D, a, b, r), _ray_capsule_all(o, D, a, b, r)
        hit = np.isfinite(every)
        np.testing.assert_array_equal(np.isfinite(culled), hit)
        np.testing.assert_allclose(culled[hit], every[hit], rtol=1e-12, atol=1e-14)
        hits += int(hit.sum())
    assert hits > 10_000
