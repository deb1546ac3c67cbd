"""The shape contract: what every obstacle shape answers, so that callers never ask which shape it is.

:class:`Shape` is the base of every shape (:mod:`elbowroom.geometry.shapes`). Each
query the library makes of a shape is a method here, implemented by the shape
itself; the camera, the proximity queries, the MuJoCo scene and the replay page
call these methods and never test a shape's type:

=========================  ==========================================================
method                     who asks, and what for
=========================  ==========================================================
``position``,              obstacle motions: the reference point the motion moves,
``translated(offset)``     and the shape moved rigidly (no rotation)
``bounds()``               the replay's framing: the axis-aligned box ``[lo, hi]``
``support(direction)``     the generic convex distance (:mod:`~elbowroom.geometry.convex`,
                           GJK): the shape's farthest point along a direction
``pack``, ``capsules_table``,  the arm's capsules against every obstacle of one shape class
``capsules_nearest``       at once (:mod:`elbowroom.scene.proximity.queries`): a table per
                           (capsule, obstacle) pair, and each obstacle's nearest capsule
``ray_cast(o, D)``         the depth camera: the first hit of each ray
``measured_points()``      the camera: a point cloud is projected into the image, not cast
``mujoco_geom()``          the MuJoCo scene: a neutral :class:`MjGeom` description
``replay_description()``   the replay page: what the page draws (JSON-ready values;
                           arrays are sent as float32 blobs)
=========================  ==========================================================

Defaults: a convex shape (``convex = True``) that gives only ``support`` gets its
capsule distances from GJK (:func:`~elbowroom.geometry.convex.capsules_vs_convex_table`)
and its nearest capsule from that table; shapes with closed forms (spheres, capsules,
boxes) override them. So a new convex shape is one class: its fields, ``position``,
``translated``, ``bounds``, ``support``, ``ray_cast``, ``mujoco_geom`` and
``replay_description``.

Also here: the validators every shape uses for its fields (:func:`vec3`,
:func:`nonnegative`, :func:`rotation_matrix`), raising
:class:`~elbowroom.errors.InputError` with the field, the value and the fix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np

from elbowroom.errors import InputError

__all__ = [
    "ArmCapsules",
    "MjGeom",
    "Nearest",
    "Shape",
    "Table",
    "nonnegative",
    "rotation_matrix",
    "vec3",
]

Table = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Per (capsule, obstacle) pair: ``distance`` (k, m) [m], the point on the capsule, the point
on the obstacle and the unit normal from the obstacle toward the capsule, each (k, m, 3)."""

Nearest = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""Per obstacle: ``distance`` (m,) [m], point on the arm, point on the obstacle, normal
(obstacle toward arm) (m, 3) each, and the index (m,) of the nearest capsule (-1: none)."""


class ArmCapsules(NamedTuple):
    """The arm's ``k`` capsules in the world frame, as the batched queries take them.

    ``a``, ``b`` (k, 3) [m] the segment ends, ``radius`` (k,) [m], ``inv_len2`` (k,)
    ``1 / |b - a|^2`` (0 for a point), ``cloud_spacing`` [m] the sample spacing of
    point-cloud queries (:mod:`elbowroom.geometry.cloud`).
    """

    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray
    inv_len2: np.ndarray
    cloud_spacing: float


class MjGeom(NamedTuple):
    """A MuJoCo geom, described without MuJoCo: placed on a body at the shape's
    :attr:`~Shape.position`.

    ``type``: the ``mjtGeom`` name without its prefix (``"sphere"``, ``"capsule"``,
    ``"box"``, ``"cylinder"``, ...); ``size``: MuJoCo's size triple; ``fromto`` (6,)
    [m] the ends relative to the body for a capsule, else None; ``rotation`` (3, 3)
    body to world for an oriented geom, else None.
    """

    type: str
    size: tuple[float, float, float]
    fromto: tuple[float, ...] | None = None
    rotation: np.ndarray | None = None


class Shape:
    """Base of every shape; see the module docstring for the contract.

    Subclasses are frozen dataclasses validated at construction; coordinates are
    in metres, world frame. ``kind`` names the shape in messages; ``convex`` says
    whether :meth:`support` describes it.
    """

    kind: ClassVar[str] = "shape"
    convex: ClassVar[bool] = False

    # ----------------------------------------------------------- pose
    @property
    def position(self) -> np.ndarray:
        """The reference point (3,) [m] an obstacle's motion moves."""
        raise NotImplementedError

    def translated(self, offset: Any) -> Shape:
        """The same shape moved by ``offset`` (3,) [m]."""
        raise NotImplementedError

    def bounds(self) -> np.ndarray:
        """The axis-aligned bounding box ``[lo, hi]`` (2, 3) [m]; (0, 3) when empty."""
        raise NotImplementedError

    def support(self, direction: np.ndarray) -> np.ndarray:
        """A point (3,) [m] of the shape farthest along ``direction`` (3,) (convex shapes)."""
        raise InputError(self.kind, self, "has no support function (it is not convex)")

    # ------------------------------------------------- the arm's capsules
    @classmethod
    def pack(cls, shapes: Sequence[Any]) -> Any:
        """The home geometry of a group of shapes of this class, as the batched
        queries take it (default: the shapes themselves)."""
        return tuple(shapes)

    @classmethod
    def capsules_table(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Table:
        """Every arm capsule (k) against every shape of the group (m) moved by
        ``offsets`` (m, 3) [m]: a :data:`Table` (k, m). Default: GJK on :meth:`support`."""
        from elbowroom.geometry.convex import capsules_vs_convex_table

        shapes = [s.translated(o) if np.any(o) else s for s, o in zip(packed, offsets, strict=True)]
        return capsules_vs_convex_table(arm.a, arm.b, arm.radius, shapes)

    @classmethod
    def capsules_nearest(cls, packed: Any, offsets: np.ndarray, arm: ArmCapsules) -> Nearest:
        """Each shape's nearest capsule: :data:`Nearest` (m,). Default: the least of
        :meth:`capsules_table` over the capsules (the first of equal minima)."""
        d2, pa2, po2, n2 = cls.capsules_table(packed, offsets, arm)
        i = d2.argmin(axis=0)
        cols = np.arange(d2.shape[1])
        return d2[i, cols], pa2[i, cols], po2[i, cols], n2[i, cols], i

    # ---------------------------------------------------------- sensing
    def ray_cast(self, o: np.ndarray, D: np.ndarray) -> np.ndarray:
        """First hit ``t`` (P,) [m] of the rays ``o + t D`` (``o`` (3,), unit ``D`` (P, 3)),
        ``+inf`` where a ray misses (:mod:`elbowroom.geometry.raycast`)."""
        raise NotImplementedError

    def measured_points(self) -> np.ndarray | None:
        """The points (N, 3) [m] of a shape that is a measurement (a point cloud: the
        camera projects them), None for a surface (the camera casts rays at it)."""
        return None

    # ------------------------------------------------------- describing
    def mujoco_geom(self) -> MjGeom | None:
        """The shape as a MuJoCo geom, or None when it is no body (a measurement)."""
        raise NotImplementedError

    def replay_description(self, max_points: int) -> dict[str, Any]:
        """What the replay page draws: ``kind`` (``sphere``, ``capsule``, ``box`` or
        ``cloud``) and its fields; numpy arrays are sent as float32 blobs, at most
        ``max_points`` points for a cloud."""
        raise NotImplementedError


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
