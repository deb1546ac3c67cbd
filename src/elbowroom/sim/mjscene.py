"""A MuJoCo scene: the robot's MJCF plus obstacles as mocap bodies (and a payload), via ``MjSpec``.

Each obstacle ``j`` whose shape is a body (every shape but a point cloud)
becomes a mocap body ``obstacle<j>`` placed at the shape's reference point
(sphere or box centre, capsule midpoint), carrying one geom ``obstacle<j>_geom``
of the same shape and orientation, as the shape describes itself
(:meth:`~elbowroom.geometry.shape.Shape.mujoco_geom`). Obstacle geoms use ``contype = OBSTACLE_CONTYPE`` and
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
    """Add a mocap body with one collision geom per obstacle that is a body to ``spec``.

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
        geom = shape.mujoco_geom()
        if geom is None:  # a measurement (point cloud): no body
            continue
        name = obstacle_body_name(j)
        body = spec.worldbody.add_body(
            name=name, mocap=True, pos=[float(x) for x in shape.position]
        )
        placement: dict[str, Any] = {}
        if geom.fromto is not None:
            placement["fromto"] = list(geom.fromto)
        if geom.rotation is not None:
            placement["quat"] = _quat_wxyz(geom.rotation)
        body.add_geom(
            type=getattr(mujoco.mjtGeom, f"mjGEOM_{geom.type.upper()}"),
            size=list(geom.size),
            name=f"{name}_geom",
            contype=OBSTACLE_CONTYPE,
            conaffinity=OBSTACLE_CONAFFINITY,
            rgba=list(_RGBA),
            **placement,
        )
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
