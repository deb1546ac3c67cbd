"""Shapes and vectorized closest points: spheres, capsules, oriented boxes, point clouds.

- :mod:`~elbowroom.geometry.shapes`: the validated, frozen shape types;
- :mod:`~elbowroom.geometry.closest`: closed-form closest points (batched numpy);
- :mod:`~elbowroom.geometry.cloud`: exact segment-to-point-cloud queries (k-d tree);
- :mod:`~elbowroom.geometry.distance`: :func:`distance` between any two shapes;
- :mod:`~elbowroom.geometry.raycast`: ray-shape intersections (for the camera model).
"""

from elbowroom.geometry.distance import Proximity, distance
from elbowroom.geometry.shapes import Box, Capsule, PointCloud, Shape, Sphere

__all__ = ["Box", "Capsule", "PointCloud", "Proximity", "Shape", "Sphere", "distance"]
