"""Obstacle and link shapes: spheres, capsules, oriented boxes and point clouds.

Every shape is a frozen dataclass validated at construction (an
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

__all__ = ["Box", "Capsule", "PointCloud", "Shape", "Sphere"]


def vec3(value: Any, field_name: str, what: str = "3 finite coordinates [m]") -> np.ndarray:
    """``value`` as a read-only float array of shape ``(3,)``; InputError if it is not finite."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field_name, value, f"expected {what}") from None
    if arr.shape != (3,):
        raise InputError(field_name, value, f"expected {what}, shape (3,)")
    if not np.all(np.isfinite(arr)):
        raise InputError(field_name, value, f"expected {what} (no NaN or inf)")
    arr.flags.writeable = False
    return arr


def nonnegative(value: Any, field_name: str, unit: str = "m") -> float:
    """``value`` as a finite float >= 0; InputError otherwise."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(field_name, value, f"expected a number >= 0 [{unit}]") from None
    if not math.isfinite(x) or x < 0.0:
        raise InputError(field_name, value, f"must be a finite number >= 0 [{unit}]")
    return x


def rotation_matrix(value: Any, field_name: str) -> np.ndarray:
    """``value`` as a read-only proper rotation matrix (3, 3); InputError otherwise.

    Accepts orthonormal matrices within 1e-6 and re-orthonormalizes them (SVD)
    so downstream code can rely on ``R^T R = I`` to machine precision.
    """
    try:
        R = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field_name, value, "expected a (3, 3) rotation matrix") from None
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InputError(field_name, value, "expected a finite (3, 3) rotation matrix")
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    c0, c1, c2 = R[:, 0], R[:, 1], R[:, 2]
    det = float(
        c0
        @ np.array(
            [
                c1[1] * c2[2] - c1[2] * c2[1],
                c1[2] * c2[0] - c1[0] * c2[2],
                c1[0] * c2[1] - c1[1] * c2[0],
            ]
        )
    )
    if err > 1e-6 or det <= 0.0:
        raise InputError(
            field_name, value, "expected a proper rotation (R^T R = I within 1e-6, det R = +1)"
        )
    if err > 1e-13:  # nearest rotation, so that R^T R = I to machine precision
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
    R.flags.writeable = False
    return R


@dataclass(frozen=True, eq=False, init=False)
class Sphere:
    """A ball: ``center`` (3,) [m] and ``radius`` >= 0 [m] (0 is a point)."""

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

    def __repr__(self) -> str:
        return f"Sphere(center={self.center.tolist()}, radius={self.radius})"


@dataclass(frozen=True, eq=False, init=False)
class Capsule:
    """Points within ``radius`` [m] of the segment ``a -> b`` (each (3,) [m]).

    ``a == b`` is allowed (a sphere); ``radius = 0`` is a bare segment.
    """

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

    def __repr__(self) -> str:
        return f"Capsule(a={self.a.tolist()}, b={self.b.tolist()}, radius={self.radius})"


@dataclass(frozen=True, eq=False, init=False)
class Box:
    """An oriented box: ``center`` (3,) [m], ``half_extents`` (3,) > 0 [m], ``rotation`` (3, 3).

    ``rotation`` maps box-frame coordinates to the world (columns are the box's
    axes in the world); ``None`` means axis-aligned. A world point ``p`` is
    inside when ``|R^T (p - center)| <= half_extents`` component-wise.
    """

    center: np.ndarray
    half_extents: np.ndarray
    rotation: np.ndarray | None = None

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

    def __repr__(self) -> str:
        return (
            f"Box(center={self.center.tolist()}, half_extents={self.half_extents.tolist()}, "
            f"rotation={self.R.tolist()})"
        )


@dataclass(frozen=True, eq=False, init=False)
class PointCloud:
    """A set of surface points (N, 3) [m], e.g. what a depth camera saw.

    ``N = 0`` is valid: nothing seen, every distance to it is ``+inf``. A
    k-d tree (``scipy.spatial.cKDTree``) over the points is built on the first
    distance query and kept, so build one ``PointCloud`` per sensor frame and
    query it many times.
    """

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

    def __repr__(self) -> str:
        return f"PointCloud({len(self)} points)"


Shape = Sphere | Capsule | Box | PointCloud
"""Any shape :func:`elbowroom.distance` accepts."""
