"""The shapes: spheres, capsules, oriented boxes, cylinders (and point clouds), each answering the shape contract.

Every shape is a :class:`~elbowroom.geometry.shape.Shape` (the contract: what the
camera, the proximity queries, the MuJoCo scene and the replay ask of a shape)
and a frozen dataclass validated at construction (an
:class:`~elbowroom.errors.InputError` names the field, the value and the fix).
Coordinates are in metres in the world frame; arrays are copied and made
read-only, so a shape never changes after it is built.

Each shape has a reference point :attr:`position` (the centre of a sphere or
box, the midpoint of a capsule's segment, the centroid of a point cloud):
obstacle motions move that point, and :meth:`translated` moves the whole shape.

:class:`~elbowroom.geometry.cloud.PointCloud` lives with its k-d tree queries in
:mod:`elbowroom.geometry.cloud` and is re-exported here. A new shape is one class
here (see :mod:`elbowroom.geometry.shape` for what it must answer):
:class:`Cylinder` is the example of a convex shape that leaves its distances to
the generic GJK of :mod:`elbowroom.geometry.convex`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from elbowroom.errors import InputError
from elbowroom.geometry.batch import (
    capsules_vs_boxes_table,
    capsules_vs_capsules_table,
    capsules_vs_spheres,
    capsules_vs_spheres_table,
)
from elbowroom.geometry.closest import perpendicular
from elbowroom.geometry.cloud import PointCloud
from elbowroom.geometry.raycast import T_MIN, ray_box, ray_capsule, ray_sphere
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
    "Cylinder",
    "PointCloud",
    "Shape",
    "Sphere",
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
class Cylinder(Shape):
    """A solid circular cylinder: ``center`` (3,) [m], ``radius`` > 0 [m], ``half_length``
    > 0 [m] along the unit ``axis`` (3,) (normalized when built; default ``+z``).

    A world point ``p`` is inside when ``|(p - c).u| <= half_length`` and
    ``|(p - c) - ((p - c).u) u| <= radius``. Its distances to the arm's capsules
    come from its support function (:mod:`elbowroom.geometry.convex`, GJK); the
    camera casts rays at it in closed form.
    """

    center: np.ndarray
    radius: float
    half_length: float
    axis: np.ndarray

    kind = "cylinder"
    convex = True

    def __init__(
        self,
        center: ArrayLike,
        radius: float,
        half_length: float,
        axis: ArrayLike = (0.0, 0.0, 1.0),
    ) -> None:
        c = vec3(center, "cylinder.center")
        r = nonnegative(radius, "cylinder.radius")
        h = nonnegative(half_length, "cylinder.half_length")
        u = np.array(vec3(axis, "cylinder.axis", "a direction (3,)"))
        n = math.sqrt(float(u @ u))
        if r <= 0.0:
            raise InputError("cylinder.radius", radius, "must be > 0 [m]")
        if h <= 0.0:
            raise InputError("cylinder.half_length", half_length, "must be > 0 [m]")
        if n < 1e-9:
            raise InputError("cylinder.axis", axis, "must be a nonzero direction")
        u = u / n
        u.flags.writeable = False
        for name, value in (("center", c), ("radius", r), ("half_length", h), ("axis", u)):
            object.__setattr__(self, name, value)

    @property
    def position(self) -> np.ndarray:
        """Reference point: the centre (3,) [m]."""
        return self.center

    def translated(self, offset: Any) -> Cylinder:
        """The same cylinder moved by ``offset`` (3,) [m]."""
        c = self.center + np.asarray(offset, dtype=float)
        return Cylinder(c, self.radius, self.half_length, self.axis)

    def bounds(self) -> np.ndarray:
        """``center -+ (h |u_i| + r sqrt(1 - u_i^2))`` per axis (2, 3) [m]."""
        u = self.axis
        e = self.half_length * np.abs(u) + self.radius * np.sqrt(np.maximum(1.0 - u * u, 0.0))
        return np.array([self.center - e, self.center + e])

    def support(self, direction: np.ndarray) -> np.ndarray:
        """The end cap's rim point farthest along ``d``: ``c + h sign(d.u) u + r d_perp / |d_perp|``."""
        u = self.axis
        du = float(direction @ u)
        radial = direction - du * u
        return (
            self.center
            + (self.half_length if du >= 0.0 else -self.half_length) * u
            + (self.radius * _unit(radial))
        )

    def ray_cast(self, o: np.ndarray, D: np.ndarray) -> np.ndarray:
        """First hit: the ray's interval inside the end slabs ``|z| <= h`` met with its
        interval inside the side ``|x_perp| <= r`` (a quadratic in ``t``)."""
        u, h, r = self.axis, self.half_length, self.radius
        m = o - self.center
        mz = float(m @ u)
        dz = D @ u
        mp = m - mz * u
        Dp = D - dz[:, None] * u
        A = np.einsum("pi,pi->p", Dp, Dp)
        B = Dp @ mp
        C = float(mp @ mp) - r * r
        disc = B * B - A * C
        root = np.sqrt(np.maximum(disc, 0.0))
        axial = A <= 1e-18
        A_ = np.where(axial, 1.0, A)
        inside_side = C <= 0.0
        side_lo = np.where(axial, -np.inf if inside_side else np.inf, (-B - root) / A_)
        side_hi = np.where(axial, np.inf if inside_side else -np.inf, (-B + root) / A_)
        side_lo = np.where(axial | (disc >= 0.0), side_lo, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-h - mz) / dz
            t2 = (h - mz) / dz
        flat = dz == 0.0
        in_slab = abs(mz) <= h
        slab_lo = np.where(flat, -np.inf if in_slab else np.inf, np.minimum(t1, t2))
        slab_hi = np.where(flat, np.inf if in_slab else -np.inf, np.maximum(t1, t2))
        lo = np.maximum(side_lo, slab_lo)
        hi = np.minimum(side_hi, slab_hi)
        t = np.where(lo > T_MIN, lo, hi)
        return np.where((lo <= hi) & (t > T_MIN), t, np.inf)

    @property
    def R(self) -> np.ndarray:
        """A rotation (3, 3) whose third column is the axis (the cylinder's own frame)."""
        x = perpendicular(self.axis)
        y = np.cross(self.axis, x)
        return np.column_stack((x, y, self.axis))

    def mujoco_geom(self) -> MjGeom:
        """A MuJoCo cylinder (``size = (radius, half_length)``, along the geom's ``z``)."""
        return MjGeom("cylinder", (self.radius, self.half_length, 0.0), rotation=self.R)

    def replay_description(self, max_points: int) -> dict[str, Any]:
        """``mesh``: ``vertices`` (a 32-sided prism) and outward-wound ``faces``."""
        k = 32
        theta = np.linspace(0.0, 2.0 * math.pi, k, endpoint=False)
        ring = self.radius * np.column_stack((np.cos(theta), np.sin(theta)))
        h = self.half_length
        local = np.vstack(
            (np.column_stack((ring, np.full(k, -h))), np.column_stack((ring, np.full(k, h))))
        )
        vertices = self.center + local @ self.R.T
        sides = [[i, (i + 1) % k, k + (i + 1) % k, k + i] for i in range(k)]
        caps = [list(range(k - 1, -1, -1)), list(range(k, 2 * k))]
        return {"kind": "mesh", "vertices": vertices.tolist(), "faces": sides + caps}

    def __repr__(self) -> str:
        return (
            f"Cylinder(center={self.center.tolist()}, radius={self.radius}, "
            f"half_length={self.half_length}, axis={self.axis.tolist()})"
        )
