"""What the controller sees: obstacles and their motions, the camera, the tracker, proximity.

- :mod:`~elbowroom.scene.motion`: how an obstacle moves (static, constant velocity,
  waypoints, circle) with its velocity and acceleration;
- :mod:`~elbowroom.scene.obstacles`: :class:`Obstacle` (a shape on a motion),
  :class:`ObstacleSet`;
- :mod:`~elbowroom.scene.camera`: the depth camera model (rays, latency, dropout);
- :mod:`~elbowroom.scene.segment`, :mod:`~elbowroom.scene.tracker`: a cloud's clusters
  as tracked balls with velocities;
- :mod:`~elbowroom.scene.proximity`: the arm's capsules against the obstacles, a
  package of three modules: ``results`` (the result records), ``arm`` (the capsules
  in the world frame, torques and velocities at arm points) and ``queries``.
"""
