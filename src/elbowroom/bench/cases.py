"""The benchmark's scenes and the elbowroom-side measurements.

A case is a robot at a fixed start configuration tracking a short straight
line (:func:`~elbowroom.plan_line`, pose task) among obstacles placed around
its arm: ``count`` spheres (some inside ``d_safe``, so the repulsion acts) or
one point cloud of ``size`` points. The controller runs one period at a time
on a moving state, integrated between steps with the model's own forward
dynamics (torque controllers) or the commanded velocity (velocity
controllers); only ``controller.step(...)`` is timed.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from elbowroom.bench.timing import Times, summarize, time_calls
from elbowroom.control import ControlOptions, make_controller
from elbowroom.geometry import PointCloud, Sphere
from elbowroom.robot import Robot, load_robot
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, ObstacleSet, obstacle_set
from elbowroom.scene.proximity import arm_geometry
from elbowroom.trajectory import Trajectory, plan_line

__all__ = [
    "CLOUD_SIZES",
    "PERIOD",
    "ROBOTS",
    "SPHERE_COUNTS",
    "Case",
    "SphereSpec",
    "build_case",
    "cloud_points",
    "floor_case",
    "sphere_specs",
    "step_case",
]

#: Control period [s] of every case.
PERIOD = 1e-3
#: Start configurations [rad]: elbow bent, away from joint limits and singularities.
ROBOTS: dict[str, np.ndarray] = {
    "seed7": np.radians([10.0, 40.0, -20.0, 70.0, 15.0, 30.0, 0.0]),
    "panda": np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8]),
}
SPHERE_COUNTS = (1, 2, 10, 100)
CLOUD_SIZES = (1_000, 10_000, 50_000)
#: Radius [m] of every sphere obstacle.
SPHERE_RADIUS = 0.03
#: Duration [s] of the tracked line.
LINE_DURATION = 5.0
#: Periods per episode of :func:`step_case` (the first half of the line).
EPISODE = 2500
#: Distance [m] from the arm to the first sphere at the start.
FIRST_CLEARANCE = 0.03
#: Speed [m/s] of the first sphere (and of the cloud) toward the arm.
FIRST_SPEED = 0.01
#: Side [unit vector] of the middle capsule the first sphere is placed on, per robot: one
#: where the line's motion and the self-motion keep it outside ``d_lim`` (no emergency).
FIRST_SIDE: dict[str, tuple[float, float, float]] = {
    "seed7": (0.0, -1.0, 0.0),
    "panda": (0.0, 0.0, 1.0),
}
#: End-effector displacement [m] of the tracked line.
LINE = np.array([0.1, -0.08, 0.05])
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class SphereSpec:
    """A sphere obstacle: centre (3,) [m] at ``t = 0``, radius [m], constant velocity (3,) [m/s]."""

    center: np.ndarray
    radius: float
    velocity: np.ndarray


@dataclass
class Case:
    """A robot, its start, its reference and one obstacle scene."""

    robot: Robot
    q0: np.ndarray
    reference: Trajectory
    obstacles: ObstacleSet
    kind: str  # "spheres" or "cloud"
    size: int  # number of spheres, or points of the cloud
    spheres: list[SphereSpec]


def _middle(robot: Robot, q0: np.ndarray) -> np.ndarray:
    """Middle point [m] of the arm's middle capsule at ``q0``."""
    a, b, _ = arm_geometry(robot).capsules_world(q0)
    k = len(a) // 2
    mid: np.ndarray = 0.5 * (a[k] + b[k])
    return mid


def _clearance(robot: Robot, q0: np.ndarray, center: np.ndarray, radius: float) -> float:
    """Signed distance [m] from the arm at ``q0`` to a sphere."""
    return float(arm_geometry(robot).proximity(q0, [Sphere(center, radius)])[0].distance)


def _sphere_at_clearance(
    robot: Robot, q0: np.ndarray, origin: np.ndarray, direction: np.ndarray, clearance: float
) -> np.ndarray:
    """Centre [m] on the ray ``origin + s direction`` of a sphere ``clearance`` [m] from the arm."""
    s = 0.15
    for _ in range(20):
        err = clearance - _clearance(robot, q0, origin + s * direction, SPHERE_RADIUS)
        if abs(err) < 1e-5:
            break
        s += err
    out: np.ndarray = origin + s * direction
    return out


def sphere_specs(robot: Robot, q0: np.ndarray, count: int, seed: int = 7) -> list[SphereSpec]:
    """``count`` spheres around the arm at ``q0``, the same for the same arguments.

    The first lies on one side of the middle capsule's centre
    (:data:`FIRST_SIDE`), 3 cm from the arm (inside the default ``d_safe`` of
    5 cm, outside ``d_lim``) and approaches it at :data:`FIRST_SPEED`; the second 20 cm
    beside that centre (+y), drifting at 3 mm/s along +x. The others are
    scattered around random points of the capsules, 4 to 50 cm from their
    surface (at least 4 cm from the arm), and drift outward at 2 mm/s; the
    arm's own motion brings some of them inside ``d_safe``.
    """
    mid = _middle(robot, q0)
    side = np.array(FIRST_SIDE.get(robot.name, (0.0, 0.0, 1.0)))
    fixed = [
        SphereSpec(
            _sphere_at_clearance(robot, q0, mid, side, FIRST_CLEARANCE),
            SPHERE_RADIUS,
            -FIRST_SPEED * side,
        ),
        SphereSpec(mid + np.array([0.0, 0.2, 0.0]), SPHERE_RADIUS, np.array([0.003, 0.0, 0.0])),
    ]
    out = fixed[:count]
    a, b, radius = arm_geometry(robot).capsules_world(q0)
    rng = np.random.default_rng(seed)
    while len(out) < count:
        i = int(rng.integers(len(a)))
        p = a[i] + rng.random() * (b[i] - a[i])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        center = p + u * (radius[i] + SPHERE_RADIUS + rng.uniform(0.04, 0.5))
        if _clearance(robot, q0, center, SPHERE_RADIUS) < 0.04:
            continue
        out.append(SphereSpec(center, SPHERE_RADIUS, 0.002 * u))
    return out


def cloud_points(robot: Robot, q0: np.ndarray, size: int) -> np.ndarray:
    """``size`` points (size, 3) [m] spread evenly over a ball of radius 10 cm beside the arm.

    The ball contains the first sphere of :func:`sphere_specs` and touches it on
    the arm's side, so its closest approach is also about 3 cm, inside ``d_safe``.
    """
    R = 0.1
    first = sphere_specs(robot, q0, 1)[0]
    side = np.array(FIRST_SIDE.get(robot.name, (0.0, 0.0, 1.0)))
    center = first.center + side * (R - first.radius)
    k = np.arange(size) + 0.5
    z = 1.0 - 2.0 * k / size
    phi = k * math.pi * (3.0 - math.sqrt(5.0))  # golden-angle spiral
    r = np.sqrt(1.0 - z * z)
    unit = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    pts: np.ndarray = center + R * unit
    return pts


def _reference(robot: Robot, q0: np.ndarray, duration: float) -> Trajectory:
    start = robot.fk(q0)
    end = start.copy()
    end[:3, 3] += LINE
    return plan_line(start, end, duration)


def build_case(robot_name: str, kind: str, size: int) -> Case:
    """The case ``robot_name`` with ``size`` spheres (``kind="spheres"``) or a cloud of ``size`` points."""
    robot = load_robot(robot_name)
    q0 = ROBOTS[robot_name].copy()
    ref = _reference(robot, q0, LINE_DURATION)
    if kind == "spheres":
        specs = sphere_specs(robot, q0, size)
        obs = [Obstacle(Sphere(s.center, s.radius), ConstantVelocity(s.velocity)) for s in specs]
    else:
        specs = []
        cloud = PointCloud(cloud_points(robot, q0, size))
        cloud.tree  # build the k-d tree now, not in a timed step  # noqa: B018
        obs = [Obstacle(cloud, ConstantVelocity(sphere_specs(robot, q0, 1)[0].velocity))]
    return Case(robot, q0, ref, obstacle_set(obs), kind, size, specs)


def step_case(
    case: Case,
    controller: str,
    steps: int,
    warmup: int,
    options: ControlOptions | None = None,
) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
    """Time ``controller.step`` over ``warmup + steps`` periods of ``case``.

    The periods run in episodes of :data:`EPISODE` periods from the case's
    start (controller reset, arm at rest at ``q0``, obstacles at their ``t = 0``
    places), so that a long measurement repeats the same motion instead of
    driving the arm ever further along the line. The first ``warmup`` periods
    are not counted. ``options``: the controller's options (default: its own).

    Returns the record (median and p99 [µs] of the counted steps, the closest
    approach [m], the mean number of obstacles inside ``d_safe``, periods in
    the emergency state, QP failures of the baseline), and the states ``q``,
    ``dq`` (steps, n) the counted steps were given.
    """
    robot = case.robot
    ctl = make_controller(controller, robot, case.reference, options)
    gc.collect()  # start each case without the previous ones' garbage
    n = robot.n
    total = warmup + steps
    times = np.empty(total)
    Q, dQ = np.empty((total, n)), np.empty((total, n))
    closest, inside, emergency = math.inf, np.zeros(total, dtype=int), 0
    d_safe = ControlOptions().avoidance.d_safe
    clock = time.perf_counter
    obs = case.obstacles
    q, dq = case.q0.copy(), np.zeros(n)
    failed_in_warmup = 0
    for k in range(total):
        if k == warmup:
            failed_in_warmup = int(getattr(ctl, "qp_failures", 0))
        e = k % EPISODE
        if e == 0:
            ctl.reset(case.q0)
            q, dq = case.q0.copy(), np.zeros(n)
        Q[k], dQ[k] = q, dq
        t = e * PERIOD
        t0 = clock()
        cmd = ctl.step(t, q, dq, obs)
        times[k] = clock() - t0
        info = cmd.info
        d = info.distances
        if d.size:
            closest = min(closest, float(d.min()))
            inside[k] = int(np.count_nonzero(d < d_safe))
        emergency += bool(info.emergency) and k >= warmup
        if cmd.tau is not None:
            ddq = robot.forward_dynamics(q, dq, cmd.tau, friction=False)
            dq = dq + ddq * PERIOD
        elif cmd.dq_cmd is not None:
            dq = np.array(cmd.dq_cmd, dtype=float)
        q = q + dq * PERIOD
    record: dict[str, Any] = {
        "robot": robot.name,
        "controller": controller,
        "obstacles": case.kind,
        "count": case.size if case.kind == "spheres" else 1,
        "points": case.size if case.kind == "cloud" else None,
        "capsules": len(robot.capsules),
        **summarize(times[warmup:]),
        "min_distance_m": round(closest, 4) if math.isfinite(closest) else None,
        "inside_d_safe_mean": round(float(np.mean(inside[warmup:])), 3),
        "emergency_periods": int(emergency),
    }
    failures = getattr(ctl, "qp_failures", None)
    if failures is not None:  # the QP baseline: infeasible QPs among the counted steps
        record["qp_failures"] = int(failures) - failed_in_warmup
    return record, Q[warmup:], dQ[warmup:]


def floor_case(robot: Robot, q: np.ndarray, dq: np.ndarray, calls: int, warmup: int) -> Times:
    """Pinocchio's ``computeAllTerms`` plus one end-effector ``getFrameJacobian`` (world-aligned).

    Evaluated on the states ``q``, ``dq`` (k, n) in turn: what the rigid-body
    dynamics alone cost per period on this robot.
    """
    model = robot.model
    data = model.createData()
    ee = robot.ee_frame_id
    k = len(q)
    qs = [np.ascontiguousarray(x) for x in q]
    dqs = [np.ascontiguousarray(x) for x in dq]

    def call(i: int) -> None:
        j = i % k
        pin.computeAllTerms(model, data, qs[j], dqs[j])
        pin.getFrameJacobian(model, data, ee, _LWA)

    return summarize(time_calls(call, calls, warmup))
