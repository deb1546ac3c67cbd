"""A MuJoCo scene: the robot's MJCF plus obstacles as mocap bodies (and a payload), via ``MjSpec``.

Each sphere, capsule or box obstacle ``j`` becomes a mocap body ``obstacle<j>``
placed at the shape's reference point (sphere or box centre, capsule
midpoint), carrying one geom ``obstacle<j>_geom`` of the same shape and
orientation. Obstacle geoms use ``contype = OBSTACLE_CONTYPE`` and
``conaffinity = OBSTACLE_CONAFFINITY``, so they collide with the arm's capsules
and never with each other (see :mod:`elbowroom.robot.mujoco_export`). Moving
an obstacle is writing its reference point into ``data.mocap_pos``.

Point clouds have no body: they are measurements, not objects, and the plant
does not collide with them.

Contacts between obstacles and arm geoms attached to the world body (a base
capsule) are filtered out by MuJoCo (both bodies are static); the base does not move.

Example::

    spec = mujoco.MjSpec.from_string(robot.to_mjcf())
    bodies = add_obstacles(spec, obstacles)
    model = spec.compile()
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin

from elbowroom.geometry.shapes import Box, Capsule, PointCloud, Sphere
from elbowroom.robot.mujoco_export import OBSTACLE_CONAFFINITY, OBSTACLE_CONTYPE

if TYPE_CHECKING:
    from elbowroom.scene.obstacles import Obstacle
    from elbowroom.sim.plant import Payload

__all__ = ["ObstacleBody", "add_obstacles", "add_payload", "obstacle_body_name"]

_RGBA = (0.2, 0.45, 0.85, 0.6)


class ObstacleBody(NamedTuple):
    """Where obstacle ``obstacle`` lives in the compiled model: body and geom names."""

    obstacle: int
    body: str
    geom: str


def obstacle_body_name(j: int) -> str:
    """Name of the mocap body of obstacle ``j``."""
    return f"obstacle{j}"


def _quat_wxyz(R: np.ndarray) -> list[float]:
    x, y, z, w = pin.Quaternion(np.ascontiguousarray(R)).coeffs()
    return [float(w), float(x), float(y), float(z)]


def add_obstacles(spec: Any, obstacles: Sequence[Obstacle]) -> tuple[ObstacleBody, ...]:
    """Add a mocap body with one collision geom per sphere, capsule or box obstacle to ``spec``.

    Args:
        spec: a ``mujoco.MjSpec`` (changed in place).
        obstacles: the obstacles, at their home pose (the mocap position is set later).

    Returns:
        One :class:`ObstacleBody` per obstacle that got a body (point clouds get none).
    """
    import mujoco

    out = []
    for j, obstacle in enumerate(obstacles):
        shape = obstacle.shape
        if isinstance(shape, PointCloud):
            continue
        name = obstacle_body_name(j)
        body = spec.worldbody.add_body(
            name=name, mocap=True, pos=[float(x) for x in shape.position]
        )
        common: dict[str, Any] = dict(
            name=f"{name}_geom",
            contype=OBSTACLE_CONTYPE,
            conaffinity=OBSTACLE_CONAFFINITY,
            rgba=list(_RGBA),
        )
        if isinstance(shape, Sphere):
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[shape.radius, 0.0, 0.0], **common
            )
        elif isinstance(shape, Capsule):
            mid = shape.position
            if shape.length < 1e-12:
                body.add_geom(
                    type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[shape.radius, 0.0, 0.0], **common
                )
            else:
                ends = np.concatenate([shape.a - mid, shape.b - mid])
                body.add_geom(
                    type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                    fromto=[float(x) for x in ends],
                    size=[max(shape.radius, 1e-6), 0.0, 0.0],
                    **common,
                )
        elif isinstance(shape, Box):
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[float(x) for x in shape.half_extents],
                quat=_quat_wxyz(shape.R),
                **common,
            )
        else:  # pragma: no cover - Obstacle validates its shape
            continue
        out.append(ObstacleBody(j, name, f"{name}_geom"))
    return tuple(out)


def add_payload(spec: Any, payload: Payload, ee_site: str = "ee") -> None:
    """Attach ``payload`` as a massive body (no geom) at the end-effector site of ``spec``."""
    site = spec.site(ee_site)
    body = site.parent.add_body(name="payload", pos=list(site.pos), quat=list(site.quat))
    body.explicitinertial = True
    body.mass = float(payload.mass)
    body.ipos = [float(x) for x in payload.com]
    body.inertia = [float(x) for x in payload.principal]
