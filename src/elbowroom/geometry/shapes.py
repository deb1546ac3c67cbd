"""The shapes: spheres, capsules, oriented boxes and point clouds, each answering the shape contract.

Every shape is a :class:`~elbowroom.geometry.shape.Shape` (the contract: what the
camera, the proximity queries, the MuJoCo scene and the replay ask of a shape)
and a frozen dataclass validated at construction (an
:class:`~elbowroom.errors.InputError` names the field, the value and the fix).
Coordinates are in metres in the world frame; arrays are copied and made
read-only, so a shape never changes after it is built.

Each shape has a reference point :attr:`position` (the centre of a sphere or
box, the midpoint of a capsule's segment, the centroid of a point cloud):
obstacle motions move that point, and :meth:`translated` moves the whole shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from elbowroom.errors import InputError
from elbowroom.geometry.batch import (
    capsules_vs_boxes_table,
    capsules_vs_capsules_table,
    capsules_vs_cloud_table,
    capsules_vs_spheres,
    capsules_vs_spheres_table,
)
from elbowroom.geometry.closest import core_normal
from elbowroom.geometry.cloud import capsules_to_cloud_min
from elbowroom.geometry.raycast import ray_box, ray_capsule, ray_sphere
from elbowroom.geometry.shape import (
    ArmCapsules,
    MjGeom,
    Nearest,
    Shape,
    Table,
    nonnegative,
    rotation_matrix,
    vec3,
)

__all__ = [
    "Box",
    "Capsule",
    "PointCloud",
    "Shape",
    "Sphere",
    "nonnegative",
    "rotation_matrix",
    "vec3",
]


def _unit(u: np.ndarray) -> np.ndarray:
    """``u / |u|``, or zeros for a zero ``u``."""
    n = math.sqrt(float(u @ u))
    return u / n if n > 0.0 else np.zeros(3)


@dataclass(frozen=True, eq=False, init=False)
class Sphere(Shape):
    """A ball: ``center`` (3,) [m] and ``radius`` >= 0 [m] (0 is a point)."""

    kind = "sphere"
    convex = True

    center: np.ndarray
    radius: float

    def __init__(self, center: ArrayLike, radius: float) -> None:
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "radius", radius)
        self.__post_init__()

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vec3(self.center, "sphere.center"))
        object.__setattr__(self, "radius", nonnegative(self.radius, "sphere.radius"))

    @property
    def position(self) -> np.ndarray:
        """Reference point: the centre (3,) [m]."""
        return self.center

    def translated(self, offset: Any) -> Sphere:
        """The same sphere moved by ``offset`` (3,) [m]."""
        return Sphere(self.center + np.asarray(offset, dtype=float), self.radius)

    @property
    def core(self) -> tuple[np.ndarray, np.ndarray]:
        """The point the ball is grown from, as a zero-length segment ``(center, center)``."""
        return self.center, self.center

    def bounds(self) -> np.ndarray:
        """``[center - r, center + r]`` (2, 3) [m]."""
        return np.array([self.center - self.radius, self.center + self.radius])

    def support(self, direction: np.ndarray) -> np.ndarray:
        """``center + r u / |u|``."""
        return self.center + self.radius * _unit(direction)

    @classmethod
    def pack(cls, shapes: Any) -> tuple[np.ndarray, np.ndarray]:
        """Centres (m, 3) [m] and radii (m,) [m]."""
        centers = np.array([s.center for s in shapes]).reshape(-1, 3)
        return centers, np.array([s.radius for s in shapes], dtype=float)

    @classmethod
    def capsules_table(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Table:
        """Closed form (:func:`~elbowroom.geometry.batch.capsules_vs_spheres_table`)."""
        centers, radii = packed
        return capsules_vs_spheres_table(arm.a, arm.b, arm.radius, centers + offsets, radii)

    @classmethod
    def capsules_nearest(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Nearest:
        """The batched kernel (:func:`~elbowroom.geometry.batch.capsules_vs_spheres`)."""
        centers, radii = packed
        return capsules_vs_spheres(arm.a, arm.b, arm.radius, centers + offsets, radii, arm.inv_len2)

    def ray_cast(self, o: np.ndarray, D: np.ndarray) -> np.ndarray:
        """:func:`~elbowroom.geometry.raycast.ray_sphere`."""
        return ray_sphere(o, D, self.center, self.radius)

    def mujoco_geom(self) -> MjGeom:
        """A MuJoCo sphere."""
        return MjGeom("sphere", (self.radius, 0.0, 0.0))

    def replay_description(self, max_points: int) -> dict[str, Any]:
        """``sphere``: ``center``, ``radius``."""
        return {"kind": "sphere", "center": self.center.tolist(), "radius": float(self.radius)}

    def __repr__(self) -> str:
        return f"Sphere(center={self.center.tolist()}, radius={self.radius})"


@dataclass(frozen=True, eq=False, init=False)
class Capsule(Shape):
    """Points within ``radius`` [m] of the segment ``a -> b`` (each (3,) [m]).

    ``a == b`` is allowed (a sphere); ``radius = 0`` is a bare segment.
    """

    kind = "capsule"
    convex = True

    a: np.ndarray
    b: np.ndarray
    radius: float

    def __init__(self, a: ArrayLike, b: ArrayLike, radius: float) -> None:
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "radius", radius)
        self.__post_init__()

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", vec3(self.a, "capsule.a"))
        object.__setattr__(self, "b", vec3(self.b, "capsule.b"))
        object.__setattr__(self, "radius", nonnegative(self.radius, "capsule.radius"))

    @property
    def position(self) -> np.ndarray:
        """Reference point: the midpoint of the segment (3,) [m]."""
        mid = 0.5 * (self.a + self.b)
        mid.flags.writeable = False
        return mid

    @property
    def length(self) -> float:
        """Length of the segment [m]."""
        d = self.b - self.a
        return math.sqrt(float(d @ d))

    def translated(self, offset: Any) -> Capsule:
        """The same capsule moved by ``offset`` (3,) [m]."""
        off = np.asarray(offset, dtype=float)
        return Capsule(self.a + off, self.b + off, self.radius)

    @property
    def core(self) -> tuple[np.ndarray, np.ndarray]:
        """The segment ``(a, b)`` the capsule is grown from."""
        return self.a, self.b

    def bounds(self) -> np.ndarray:
        """``[min(a, b) - r, max(a, b) + r]`` (2, 3) [m]."""
        r = self.radius
        return np.array([np.minimum(self.a, self.b) - r, np.maximum(self.a, self.b) + r])

    def support(self, direction: np.ndarray) -> np.ndarray:
        """The end farther along ``u`` plus ``r u / |u|``."""
        end = self.a if float(direction @ self.a) >= float(direction @ self.b) else self.b
        return end + self.radius * _unit(direction)

    @classmethod
    def pack(cls, shapes: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ends ``a``, ``b`` (m, 3) [m] and radii (m,) [m]."""
        a = np.array([s.a for s in shapes]).reshape(-1, 3)
        b = np.array([s.b for s in shapes]).reshape(-1, 3)
        return a, b, np.array([s.radius for s in shapes], dtype=float)

    @classmethod
    def capsules_table(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Table:
        """Closed form (:func:`~elbowroom.geometry.batch.capsules_vs_capsules_table`)."""
        a, b, r = packed
        return capsules_vs_capsules_table(arm.a, arm.b, arm.radius, a + offsets, b + offsets, r)

    def ray_cast(self, o: np.ndarray, D: np.ndarray) -> np.ndarray:
        """:func:`~elbowroom.geometry.raycast.ray_capsule`."""
        return ray_capsule(o, D, self.a, self.b, self.radius)

    def mujoco_geom(self) -> MjGeom:
        """A MuJoCo capsule from ``a`` to ``b`` (a sphere when they coincide)."""
        if self.length < 1e-12:
            return MjGeom("sphere", (self.radius, 0.0, 0.0))
        mid = self.position
        ends = np.concatenate([self.a - mid, self.b - mid])
        return MjGeom("capsule", (max(self.radius, 1e-6), 0.0, 0.0), tuple(float(x) for x in ends))

    def replay_description(self, max_points: int) -> dict[str, Any]:
        """``capsule``: ``a``, ``b``, ``radius``."""
        return {
            "kind": "capsule",
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "radius": float(self.radius),
        }

    def __repr__(self) -> str:
        return f"Capsule(a={self.a.tolist()}, b={self.b.tolist()}, radius={self.radius})"


@dataclass(frozen=True, eq=False, init=False)
class Box(Shape):
    """An oriented box: ``center`` (3,) [m], ``half_extents`` (3,) > 0 [m], ``rotation`` (3, 3).

    ``rotation`` maps box-frame coordinates to the world (columns are the box's
    axes in the world); ``None`` means axis-aligned. A world point ``p`` is
    inside when ``|R^T (p - center)| <= half_extents`` component-wise.
    """

    center: np.ndarray
    half_extents: np.ndarray
    rotation: np.ndarray | None = None

    kind = "box"
    convex = True

    def __init__(
        self, center: ArrayLike, half_extents: ArrayLike, rotation: ArrayLike | None = None
    ) -> None:
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "half_extents", half_extents)
        object.__setattr__(self, "rotation", rotation)
        self.__post_init__()

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vec3(self.center, "box.center"))
        h = vec3(self.half_extents, "box.half_extents", "3 finite half extents [m]")
        if not np.all(h > 0.0):
            raise InputError(
                "box.half_extents", self.half_extents, "every half extent must be > 0 [m]"
            )
        object.__setattr__(self, "half_extents", h)
        if self.rotation is None:
            R = np.eye(3)
            R.flags.writeable = False
        else:
            R = rotation_matrix(self.rotation, "box.rotation")
        object.__setattr__(self, "rotation", R)

    @property
    def R(self) -> np.ndarray:
        """The rotation (3, 3), never ``None`` after construction."""
        assert self.rotation is not None  # set in __post_init__
        return self.rotation

    @property
    def position(self) -> np.ndarray:
        """Reference point: the centre (3,) [m]."""
        return self.center

    def translated(self, offset: Any) -> Box:
        """The same box moved by ``offset`` (3,) [m] (orientation unchanged)."""
        return Box(self.center + np.asarray(offset, dtype=float), self.half_extents, self.R)

    def corners(self) -> np.ndarray:
        """The eight corners in the world, (8, 3) [m]."""
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        return self.center + (signs * self.half_extents) @ self.R.T

    def bounds(self) -> np.ndarray:
        """The least and greatest corner coordinates (2, 3) [m]."""
        c = self.corners()
        return np.array([c.min(axis=0), c.max(axis=0)])

    def support(self, direction: np.ndarray) -> np.ndarray:
        """The corner farthest along ``u``."""
        local = direction @ self.R
        return self.center + self.R @ np.where(local >= 0.0, self.half_extents, -self.half_extents)

    @classmethod
    def pack(cls, shapes: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centres (m, 3) [m], rotations (m, 3, 3) and half extents (m, 3) [m]."""
        centers = np.array([s.center for s in shapes]).reshape(-1, 3)
        rotations = np.array([s.R for s in shapes]).reshape(-1, 3, 3)
        return centers, rotations, np.array([s.half_extents for s in shapes]).reshape(-1, 3)

    @classmethod
    def capsules_table(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Table:
        """Exact (:func:`~elbowroom.geometry.batch.capsules_vs_boxes_table`)."""
        centers, rotations, half = packed
        return capsules_vs_boxes_table(arm.a, arm.b, arm.radius, centers + offsets, rotations, half)

    def ray_cast(self, o: np.ndarray, D: np.ndarray) -> np.ndarray:
        """:func:`~elbowroom.geometry.raycast.ray_box`."""
        return ray_box(o, D, self.center, self.R, self.half_extents)

    def mujoco_geom(self) -> MjGeom:
        """A MuJoCo box, oriented."""
        return MjGeom("box", tuple(float(x) for x in self.half_extents), rotation=self.R)  # type: ignore[arg-type]

    def replay_description(self, max_points: int) -> dict[str, Any]:
        """``box``: ``center``, ``half`` (extents), ``R``."""
        return {
            "kind": "box",
            "center": self.center.tolist(),
            "half": self.half_extents.tolist(),
            "R": self.R.tolist(),
        }

    def __repr__(self) -> str:
        return (
            f"Box(center={self.center.tolist()}, half_extents={self.half_extents.tolist()}, "
            f"rotation={self.R.tolist()})"
        )


@dataclass(frozen=True, eq=False, init=False)
class PointCloud(Shape):
    """A set of surface points (N, 3) [m], e.g. what a depth camera saw.

    ``N = 0`` is valid: nothing seen, every distance to it is ``+inf``. A
    k-d tree (``scipy.spatial.cKDTree``) over the points is built on the first
    distance query and kept, so build one ``PointCloud`` per sensor frame and
    query it many times.
    """

    kind = "cloud"

    points: np.ndarray
    _tree: Any = field(default=None, init=False, repr=False, compare=False)
    _centroid: Any = field(default=None, init=False, repr=False, compare=False)

    def __init__(self, points: ArrayLike) -> None:
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "_tree", None)
        self.__post_init__()

    def __post_init__(self) -> None:
        try:
            pts = np.array(self.points, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                "point_cloud.points", self.points, "expected an (N, 3) array [m]"
            ) from None
        if pts.size == 0:
            pts = pts.reshape(0, 3)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError("point_cloud.points", self.points, "expected an (N, 3) array [m]")
        if not np.all(np.isfinite(pts)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
            raise InputError(
                f"point_cloud.points[{bad}]", pts[bad], "points must be finite (no NaN or inf)"
            )
        pts = np.ascontiguousarray(pts)
        pts.flags.writeable = False
        object.__setattr__(self, "points", pts)
        centroid = pts.mean(axis=0) if len(pts) else np.zeros(3)
        centroid.flags.writeable = False
        object.__setattr__(self, "_centroid", centroid)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def position(self) -> np.ndarray:
        """Reference point: the centroid (3,) [m] (the origin for an empty cloud)."""
        c: np.ndarray = self._centroid
        return c

    @property
    def tree(self) -> Any:
        """The ``scipy.spatial.cKDTree`` of the points (built once, on first use)."""
        if self._tree is None:
            from scipy.spatial import cKDTree

            object.__setattr__(self, "_tree", cKDTree(self.points))
        return self._tree

    def translated(self, offset: Any) -> PointCloud:
        """The same cloud moved by ``offset`` (3,) [m] (a new cloud, a new tree)."""
        return PointCloud(self.points + np.asarray(offset, dtype=float))

    def bounds(self) -> np.ndarray:
        """The least and greatest point coordinates (2, 3) [m]; (0, 3) when empty."""
        if not len(self):
            return np.zeros((0, 3))
        return np.array([self.points.min(axis=0), self.points.max(axis=0)])

    @classmethod
    def capsules_table(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Table:
        """Exact, by k-d tree (:func:`~elbowroom.geometry.batch.capsules_vs_cloud_table`),
        one cloud at a time; the clouds are not moved (the capsules are)."""
        k, m = arm.a.shape[0], len(packed)
        dist = np.full((k, m), np.inf)
        pa, po, nrm = (np.full((k, m, 3), np.nan) for _ in range(3))
        for j, cloud in enumerate(packed):
            dist[:, j], pa[:, j], po[:, j], nrm[:, j] = capsules_vs_cloud_table(
                arm.a, arm.b, arm.radius, cloud, offsets[j], arm.cloud_spacing
            )
        return dist, pa, po, nrm

    @classmethod
    def capsules_nearest(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Nearest:
        """The nearest capsule only (:func:`~elbowroom.geometry.cloud.capsules_to_cloud_min`,
        which drops the capsules that cannot win); an empty cloud is at ``+inf``, capsule -1."""
        m = len(packed)
        dist = np.full(m, np.inf)
        pa, po, nrm = (np.full((m, 3), np.nan) for _ in range(3))
        cap = np.full(m, -1, dtype=np.intp)
        A, B, radius = arm.a, arm.b, arm.radius
        for j, cloud in enumerate(packed):
            o = offsets[j]
            d, c, i, foot = capsules_to_cloud_min(A - o, B - o, radius, cloud, arm.cloud_spacing)
            if c < 0:
                continue
            p = cloud.points[i]
            n, _ = core_normal(foot, p, B[c] - A[c], np.zeros(3))
            dist[j], pa[j], po[j], nrm[j], cap[j] = d, foot - radius[c] * n + o, p + o, n, c
        return dist, pa, po, nrm, cap

    def ray_cast(self, o: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Points have no area: no ray hits them (the camera projects them instead)."""
        return np.full(D.shape[0], np.inf)

    def measured_points(self) -> np.ndarray:
        """The points (N, 3) [m]."""
        return self.points

    def mujoco_geom(self) -> None:
        """None: a cloud is a measurement, not a body."""
        return None

    def replay_description(self, max_points: int) -> dict[str, Any]:
        """``cloud``: ``count`` and ``points`` (at most ``max_points``, evenly subsampled)."""
        pts = np.asarray(self.points, dtype=float).reshape(-1, 3)
        if len(pts) > max_points:
            pts = pts[np.linspace(0, len(pts) - 1, max_points).astype(int)]
        return {"kind": "cloud", "count": len(pts), "points": pts}

    def __repr__(self) -> str:
        return f"PointCloud({len(self)} points)"
