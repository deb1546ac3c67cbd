"""Shapes and their distances, closest points and ray hits: spheres, capsules, boxes, cylinders, point clouds.

- :mod:`~elbowroom.geometry.shape`: the shape contract (:class:`Shape`: what every query asks of a shape);
- :mod:`~elbowroom.geometry.shapes`: the validated, frozen shapes (every name is re-exported here);
- :mod:`~elbowroom.geometry.closest`: closed-form closest points (batched numpy);
- :mod:`~elbowroom.geometry.batch`: the arm's capsules against many spheres, capsules or boxes;
- :mod:`~elbowroom.geometry.cloud`: point clouds and their exact segment queries (k-d tree);
- :mod:`~elbowroom.geometry.convex`: GJK on support functions, for convex shapes without a closed form;
- :mod:`~elbowroom.geometry.distance`: :func:`distance` between any two shapes;
- :mod:`~elbowroom.geometry.raycast`: ray-shape intersections (for the camera model);
- :mod:`~elbowroom.geometry.compiled`: the numba kernels of the hot path.
"""

from elbowroom.geometry import shapes as _shapes
from elbowroom.geometry.distance import Proximity, distance
from elbowroom.geometry.shapes import *  # noqa: F403 (every shape, so that a new one needs no edit here)

__all__ = ["Proximity", "distance", *_shapes.__all__]
