"""A depth-camera model: what the controller sees of the obstacles, and when.

The seed detects its obstacles with a camera. :class:`Camera` renders the
obstacle surfaces visible from its pose into a point cloud by casting one ray
per pixel (pinhole model, OpenCV axes: ``x`` right, ``y`` down, ``z`` along the
optical axis; ``pose`` maps camera to world). Nearer surfaces hide farther ones;
``occluders`` (e.g. the arm's own capsules) hide obstacles but yield no points,
as a real pipeline that filters the robot out of its clouds would.

Timing (all in seconds):

- frame ``k`` is captured at ``stamp_k = t0 + k / rate_hz`` with the obstacles
  where they are at that instant;
- it arrives at ``arrival_k = stamp_k + latency + jitter_k``,
  ``jitter_k ~ U(0, latency_jitter)``;
- it is dropped (never arrives) with probability ``dropout``;
- :meth:`Camera.frame_at` gives, at time ``t``, the arrived frame with the
  newest stamp (``None`` before the first one): the controller works with what
  the camera delivered, late and sometimes stale.

Range noise: each point moves along its ray by ``N(0, noise_std^2)`` [m]; rays
beyond ``[min_range, max_range]`` give no point.

Every random draw of frame ``k`` (drop, jitter, noise) comes from
``numpy.random.default_rng([seed, k])``, so a camera is reproducible and a
frame does not depend on which other frames were asked for, or in what order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from elbowroom.errors import InputError
from elbowroom.geometry.shape import Shape, rotation_matrix, vec3
from elbowroom.geometry.shapes import PointCloud
from elbowroom.scene.obstacles import Obstacle, as_obstacles

__all__ = ["Camera", "CameraFrame"]

_MAX_LOOKBACK = 10_000


@dataclass(frozen=True, eq=False)
class CameraFrame:
    """One delivered depth frame.

    Attributes:
        index: frame number ``k``.
        stamp: capture time [s] (the obstacles' time in this frame).
        arrival: time [s] the frame reaches the controller (``stamp`` + latency + jitter).
        points: visible surface points (N, 3) [m], world frame.
        origin: the camera's optical centre (3,) [m].
    """

    index: int
    stamp: float
    arrival: float
    points: np.ndarray
    origin: np.ndarray
    _cloud: Any = field(default=None, init=False, repr=False)
    _obstacle: Any = field(default=None, init=False, repr=False)

    @property
    def latency(self) -> float:
        """``arrival - stamp`` [s]."""
        return self.arrival - self.stamp

    def age(self, t: float) -> float:
        """How old the frame's content is at time ``t`` [s]: ``t - stamp``."""
        return t - self.stamp

    @property
    def cloud(self) -> PointCloud:
        """The points as a :class:`~elbowroom.geometry.PointCloud` (built once; its k-d tree too)."""
        if self._cloud is None:
            object.__setattr__(self, "_cloud", PointCloud(self.points))
        c: PointCloud = self._cloud
        return c

    def as_obstacle(self) -> Obstacle:
        """The frame as one static point-cloud obstacle (the same object every call)."""
        if self._obstacle is None:
            object.__setattr__(
                self, "_obstacle", Obstacle(self.cloud, name=f"camera frame {self.index}")
            )
        o: Obstacle = self._obstacle
        return o

    def __len__(self) -> int:
        return int(self.points.shape[0])


def _number(
    value: Any, name: str, unit: str, *, low: float, low_ok: bool, high: float = math.inf
) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(name, value, f"expected a number [{unit}]") from None
    ok = math.isfinite(x) and (x >= low if low_ok else x > low) and x < high
    if not ok:
        rel = ">=" if low_ok else ">"
        upper = f" and < {high}" if math.isfinite(high) else ""
        raise InputError(name, value, f"must be a finite number {rel} {low}{upper} [{unit}]")
    return x


@dataclass(frozen=True, eq=False, init=False)
class Camera:
    """A depth camera at a fixed pose; see the module docstring for the model.

    Args:
        pose: (4, 4) camera-to-world transform (``z`` = optical axis). See :meth:`look_at`.
        width, height: image size [pixels], one ray per pixel.
        fov_deg: horizontal field of view [deg] (square pixels).
        rate_hz: frame rate [Hz].
        latency: delay from capture to delivery [s].
        latency_jitter: extra uniform random delay in ``[0, latency_jitter]`` [s].
        dropout: probability in ``[0, 1)`` that a frame is lost.
        noise_std: standard deviation of the range noise [m].
        min_range, max_range: valid depth range along the ray [m].
        seed: seed of every random draw.
        t0: capture time of frame 0 [s].
    """

    pose: np.ndarray
    width: int = 160
    height: int = 120
    fov_deg: float = 60.0
    rate_hz: float = 30.0
    latency: float = 0.0
    latency_jitter: float = 0.0
    dropout: float = 0.0
    noise_std: float = 0.0
    min_range: float = 0.05
    max_range: float = 5.0
    seed: int = 0
    t0: float = 0.0
    _rays: np.ndarray = field(init=False, repr=False)
    _meta: dict[int, tuple[bool, float]] = field(default_factory=dict, init=False, repr=False)
    _frames: dict[tuple[Any, ...], CameraFrame] = field(
        default_factory=dict, init=False, repr=False
    )

    def __init__(
        self,
        pose: ArrayLike,
        width: int = 160,
        height: int = 120,
        fov_deg: float = 60.0,
        rate_hz: float = 30.0,
        latency: float = 0.0,
        latency_jitter: float = 0.0,
        dropout: float = 0.0,
        noise_std: float = 0.0,
        min_range: float = 0.05,
        max_range: float = 5.0,
        seed: int = 0,
        t0: float = 0.0,
    ) -> None:
        values: dict[str, Any] = dict(
            pose=pose,
            width=width,
            height=height,
            fov_deg=fov_deg,
            rate_hz=rate_hz,
            latency=latency,
            latency_jitter=latency_jitter,
            dropout=dropout,
            noise_std=noise_std,
            min_range=min_range,
            max_range=max_range,
            seed=seed,
            t0=t0,
            _meta={},
            _frames={},
        )
        for name, value in values.items():
            object.__setattr__(self, name, value)
        self.__post_init__()

    def __post_init__(self) -> None:
        try:
            T = np.array(self.pose, dtype=float)
        except (TypeError, ValueError):
            raise InputError("camera.pose", self.pose, "expected a (4, 4) transform") from None
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError("camera.pose", self.pose, "expected a finite (4, 4) transform")
        if np.abs(T[3] - np.array([0.0, 0.0, 0.0, 1.0])).max() > 1e-9:
            raise InputError("camera.pose", self.pose, "last row must be [0, 0, 0, 1]")
        R = rotation_matrix(T[:3, :3], "camera.pose[:3, :3]")
        pose = np.eye(4)
        pose[:3, :3] = R
        pose[:3, 3] = T[:3, 3]
        pose.flags.writeable = False
        object.__setattr__(self, "pose", pose)
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not (1 <= v <= 4096):
                raise InputError(f"camera.{name}", v, "expected an integer 1..4096 [pixels]")
            object.__setattr__(self, name, int(v))
        set_ = object.__setattr__
        set_(
            self,
            "fov_deg",
            _number(self.fov_deg, "camera.fov_deg", "deg", low=0.0, low_ok=False, high=180.0),
        )
        set_(self, "rate_hz", _number(self.rate_hz, "camera.rate_hz", "Hz", low=0.0, low_ok=False))
        set_(self, "latency", _number(self.latency, "camera.latency", "s", low=0.0, low_ok=True))
        set_(
            self,
            "latency_jitter",
            _number(self.latency_jitter, "camera.latency_jitter", "s", low=0.0, low_ok=True),
        )
        set_(
            self,
            "dropout",
            _number(self.dropout, "camera.dropout", "probability", low=0.0, low_ok=True, high=1.0),
        )
        set_(
            self,
            "noise_std",
            _number(self.noise_std, "camera.noise_std", "m", low=0.0, low_ok=True),
        )
        set_(
            self,
            "min_range",
            _number(self.min_range, "camera.min_range", "m", low=0.0, low_ok=True),
        )
        set_(
            self,
            "max_range",
            _number(self.max_range, "camera.max_range", "m", low=self.min_range, low_ok=False),
        )
        set_(self, "t0", _number(self.t0, "camera.t0", "s", low=-math.inf, low_ok=False))
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or self.seed < 0
        ):
            raise InputError("camera.seed", self.seed, "expected an integer >= 0")
        set_(self, "_rays", self._make_rays())

    @classmethod
    def look_at(cls, eye: Any, target: Any, up: Any = (0.0, 0.0, 1.0), **options: Any) -> Camera:
        """A camera at ``eye`` (3,) [m] looking at ``target`` (3,) [m], image ``y`` down w.r.t. ``up``."""
        e = vec3(eye, "camera.eye")
        z = vec3(target, "camera.target") - e
        nz = math.sqrt(float(z @ z))
        if nz < 1e-9:
            raise InputError("camera.target", target, "must differ from eye")
        z = z / nz
        u = vec3(up, "camera.up", "a direction (3,)")
        x = np.array(
            [z[1] * u[2] - z[2] * u[1], z[2] * u[0] - z[0] * u[2], z[0] * u[1] - z[1] * u[0]]
        )
        nx = math.sqrt(float(x @ x))
        if nx < 1e-9:
            raise InputError("camera.up", up, "must not be parallel to the viewing direction")
        x = x / nx
        y = np.array(
            [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]]
        )
        pose = np.eye(4)
        pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, e
        return cls(pose, **options)

    # ------------------------------------------------------------- geometry
    @property
    def origin(self) -> np.ndarray:
        """Optical centre (3,) [m]."""
        return self.pose[:3, 3]

    @property
    def focal_px(self) -> float:
        """Focal length [pixels] from the horizontal field of view."""
        return 0.5 * self.width / math.tan(math.radians(self.fov_deg) / 2.0)

    def _make_rays(self) -> np.ndarray:
        f = self.focal_px
        u = (np.arange(self.width) + 0.5 - 0.5 * self.width) / f
        v = (np.arange(self.height) + 0.5 - 0.5 * self.height) / f
        uu, vv = np.meshgrid(u, v)
        d = np.stack((uu.ravel(), vv.ravel(), np.ones(uu.size)), axis=1)
        d /= np.sqrt((d * d).sum(axis=1))[:, None]
        rays = d @ self.pose[:3, :3].T
        rays.flags.writeable = False
        return rays

    def render(
        self, shapes: Sequence[Shape], occluders: Sequence[Shape] = ()
    ) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free visible surface points (N, 3) [m] of ``shapes`` and their pixel indices (N,).

        Surfaces (spheres, capsules, boxes, ...) are ray-cast through every pixel
        centre (:meth:`~elbowroom.geometry.shape.Shape.ray_cast`); measured points
        (point clouds: :meth:`~elbowroom.geometry.shape.Shape.measured_points`) are
        projected into the image (the nearest point per pixel is kept as it is) and
        compete with the cast surfaces by range. Pixels whose nearest surface is an
        occluder, or out of range, give nothing.
        """
        o, D = self.origin, self._rays
        P = D.shape[0]
        best = np.full(P, np.inf)
        clouds = []
        for s in shapes:
            points = s.measured_points()
            if points is None:
                np.minimum(best, s.ray_cast(o, D), out=best)
            elif len(points):
                clouds.append(points)
        blocked = np.full(P, np.inf)
        for s in occluders:
            if s.measured_points() is not None:
                raise InputError("occluders", s, "occluders must be surfaces, not point clouds")
            np.minimum(blocked, s.ray_cast(o, D), out=blocked)
        pts = o + np.where(np.isfinite(best), best, 0.0)[:, None] * D
        for cloud in clouds:
            pix, rng, idx = self._project(cloud)
            order = np.lexsort((rng, pix))  # by pixel, nearest first
            pix, rng, idx = pix[order], rng[order], idx[order]
            first = np.ones(pix.size, dtype=bool)
            first[1:] = pix[1:] != pix[:-1]
            pix, rng, idx = pix[first], rng[first], idx[first]
            wins = rng < best[pix]
            pix, rng, idx = pix[wins], rng[wins], idx[wins]
            best[pix] = rng
            pts[pix] = cloud[idx]
        ok = (
            np.isfinite(best)
            & (best < blocked)
            & (best >= self.min_range)
            & (best <= self.max_range)
        )
        pix = np.flatnonzero(ok)
        return pts[pix], pix

    def _project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel index, range and point index of world points in front of the camera and in the image."""
        local = (pts - self.origin) @ self.pose[:3, :3]
        z = local[:, 2]
        idx = np.flatnonzero(z > 1e-9)
        local, z = local[idx], z[idx]
        f = self.focal_px
        col = np.floor(local[:, 0] / z * f + 0.5 * self.width).astype(np.intp)
        row = np.floor(local[:, 1] / z * f + 0.5 * self.height).astype(np.intp)
        inside = (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)
        rng = np.sqrt((local * local).sum(axis=1))
        return (row * self.width + col)[inside], rng[inside], idx[inside]

    # --------------------------------------------------------------- timing
    def stamp(self, k: int) -> float:
        """Capture time [s] of frame ``k``."""
        return self.t0 + k / self.rate_hz

    def _frame_meta(self, k: int) -> tuple[bool, float]:
        meta = self._meta.get(k)
        if meta is None:
            rng = np.random.default_rng([self.seed, k])
            dropped = bool(rng.random() < self.dropout)
            arrival = self.stamp(k) + self.latency + self.latency_jitter * float(rng.random())
            meta = (dropped, arrival)
            if len(self._meta) > 4096:
                self._meta.clear()
            self._meta[k] = meta
        return meta

    def dropped(self, k: int) -> bool:
        """True when frame ``k`` is lost."""
        return self._frame_meta(k)[0]

    def arrival(self, k: int) -> float:
        """Arrival time [s] of frame ``k`` (had it not been dropped)."""
        return self._frame_meta(k)[1]

    def frame(
        self, k: int, obstacles: Sequence[Obstacle | Shape], occluders: Sequence[Shape] = ()
    ) -> CameraFrame:
        """Frame ``k`` (captured at :meth:`stamp` ``(k)``), whether or not it was dropped."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise InputError("k", k, "expected a frame index >= 0")
        k = int(k)
        key = (k, tuple(id(o) for o in obstacles), tuple(id(s) for s in occluders))
        cached = self._frames.get(key)
        if cached is not None:
            return cached
        t = self.stamp(k)
        shapes = [o.shape_at(t) for o in as_obstacles(obstacles)]
        pts, _ = self.render(shapes, occluders)
        gen = np.random.default_rng([self.seed, k])
        gen.random(2)  # the drop and jitter draws (see _frame_meta)
        if self.noise_std > 0.0 and len(pts):
            ray = pts - self.origin
            ray /= np.sqrt((ray * ray).sum(axis=1))[:, None]
            pts = pts + gen.normal(0.0, self.noise_std, len(pts))[:, None] * ray
        pts.flags.writeable = False
        frame = CameraFrame(k, t, self.arrival(k), pts, self.origin.copy())
        if len(self._frames) >= 8:
            self._frames.pop(next(iter(self._frames)))
        self._frames[key] = frame
        return frame

    def latest_index(self, t: float) -> int | None:
        """Index of the newest frame delivered by time ``t`` [s], or ``None``."""
        k = math.floor((t - self.latency - self.t0) * self.rate_hz + 1e-9)
        stop = max(-1, k - _MAX_LOOKBACK)
        while k > stop:
            dropped, arrival = self._frame_meta(k)
            if not dropped and arrival <= t:
                return k
            k -= 1
        return None

    def frame_at(
        self, t: float, obstacles: Sequence[Obstacle | Shape], occluders: Sequence[Shape] = ()
    ) -> CameraFrame | None:
        """The newest frame delivered by time ``t`` [s] (``None`` before the first arrives).

        Pass the same obstacle objects on every call: rendered frames are
        cached by frame index and obstacle identity.
        """
        k = self.latest_index(float(t))
        return None if k is None else self.frame(k, obstacles, occluders)

    def obstacle_at(
        self, t: float, obstacles: Sequence[Obstacle | Shape], occluders: Sequence[Shape] = ()
    ) -> Obstacle:
        """What the controller sees at ``t``: the newest delivered cloud as one static obstacle.

        Before the first frame arrives the cloud is empty (distance ``+inf``, no force).
        """
        frame = self.frame_at(t, obstacles, occluders)
        if frame is None:
            return _EMPTY
        return frame.as_obstacle()

    def frames(
        self, t_end: float, obstacles: Sequence[Obstacle | Shape], occluders: Sequence[Shape] = ()
    ) -> list[CameraFrame]:
        """Every frame delivered by ``t_end`` [s], in order of arrival (dropped ones are absent)."""
        k_max = math.floor((t_end - self.latency - self.t0) * self.rate_hz + 1e-9)
        out = [
            self.frame(k, obstacles, occluders)
            for k in range(0, k_max + 1)
            if not self.dropped(k) and self.arrival(k) <= t_end
        ]
        out.sort(key=lambda f: (f.arrival, f.index))
        return out


_EMPTY = Obstacle(PointCloud(np.zeros((0, 3))), name="camera: nothing seen yet")
