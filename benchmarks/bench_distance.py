"""Cost of the distance queries against simple baselines run in the same process.

Prints JSON. Each figure is the median [us] over repeated batches; ``ratio`` is
baseline / elbowroom (how many times faster). Figures:

- ``capsules_vs_spheres_7x10``: the batched kernel, 7 link capsules (the
  Panda's) against 10 spheres, closest points and normals included; baseline:
  a loop over the 70 pairs with a plain numpy point-segment formula.
  ``elbowroom_us`` is the default path (``path``: ``compiled`` with numba, else
  ``numpy``); ``compiled_us`` and ``numpy_us`` are the two paths, each with its
  ratio (``compiled_us`` null without numba).
- ``arm_query_10_spheres``: the whole arm query (forward kinematics, 2 of the
  10 spheres moving) through a prebuilt ObstacleSet, and ``Robot.proximity``
  (a list in, one result object per obstacle out).
- ``capsules_vs_cloud_50k``: 7 capsules against a 50,000-point cloud whose
  k-d tree is built once per cloud (its build time is reported apart);
  ``surface``: points on obstacle surfaces 5-40 cm from the arm (what a depth
  camera returns); ``volume``: points filling the workspace, the arm inside
  them; baseline: brute force over all points, vectorized numpy.
  ``elbowroom_us`` is the arm query (nearest capsule only);
  ``every_capsule_exact_us`` the pair-table kernel (every capsule's distance).
- ``capsules_vs_cloud_2k``: the arm query against a 2,000-point surface cloud
  (a camera frame's size): the compiled brute force with numba
  (``tree_path_us``: the same query by the k-d tree path); baseline: numpy
  brute force.
- ``capsules_vs_boxes_7xM``: the whole arm query against M oriented boxes with
  the batched closed-form segment-box kernel; baseline: coal (GJK) per pair
  in a Python loop (``agrees_with_coal_m``: difference of the minima).
- ``repulsion_tau_v``: ``tau_v = sum_j J_p(p_j)^T F_j`` for 2 active obstacles.
- ``camera_frame``: one 160 x 120 depth frame of 3 obstacles (ray casting).
- ``distance_pair``: one ``elbowroom.distance`` call per shape combination.

Run: ``python benchmarks/bench_distance.py``.
"""

from __future__ import annotations

import json
import platform
import statistics
import sys
import time
from collections.abc import Callable

import coal
import numpy as np

import elbowroom as er
from elbowroom.control.potential import RepulsiveLaw, repulsion
from elbowroom.geometry import Box, Capsule, PointCloud, Sphere, distance
from elbowroom.geometry.batch import capsules_vs_spheres
from elbowroom.geometry.cloud import segments_to_cloud
from elbowroom.geometry.compiled import compiled_kernels, numba_enabled
from elbowroom.scene.camera import Camera
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, ObstacleSet
from elbowroom.scene.proximity import arm_geometry


def median_us(fn: Callable[[], object], batches: int = 25, per_batch: int = 200) -> float:
    fn()
    samples = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(per_batch):
            fn()
        samples.append((time.perf_counter() - t0) / per_batch * 1e6)
    return statistics.median(samples)


def entry(mine: float, base: float | None = None, **extra: object) -> dict[str, object]:
    out: dict[str, object] = {"elbowroom_us": round(mine, 2)}
    if base is not None:
        out["baseline_us"] = round(base, 2)
        out["ratio"] = round(base / mine, 1)
    out.update(extra)
    return out


def naive_capsules_spheres(
    A: np.ndarray, B: np.ndarray, r: np.ndarray, C: np.ndarray, R: np.ndarray
) -> list[tuple[float, int]]:
    out = []
    for j in range(len(C)):
        best = (np.inf, -1)
        for i in range(len(A)):
            ab = B[i] - A[i]
            s = np.clip(np.dot(C[j] - A[i], ab) / np.dot(ab, ab), 0.0, 1.0)
            d = np.linalg.norm(C[j] - (A[i] + s * ab)) - r[i] - R[j]
            if d < best[0]:
                best = (float(d), i)
        out.append(best)
    return out


def brute_cloud(A: np.ndarray, B: np.ndarray, pts: np.ndarray) -> np.ndarray:
    out = np.empty(len(A))
    for i in range(len(A)):
        ab = B[i] - A[i]
        s = np.clip((pts - A[i]) @ ab / (ab @ ab), 0.0, 1.0)
        D = pts - A[i] - s[:, None] * ab
        out[i] = np.sqrt(np.einsum("ij,ij->i", D, D).min())
    return out


def surface_cloud(rng: np.random.Generator, n: int) -> np.ndarray:
    """Points on a wall behind the Panda, a ball and a box beside it (5-40 cm from the arm)."""
    k = n // 3
    wall = np.column_stack((np.full(k, -0.45), rng.uniform(-0.8, 0.8, k), rng.uniform(0.0, 1.4, k)))
    d = rng.normal(size=(k, 3))
    ball = np.array([0.55, 0.35, 0.55]) + 0.1 * d / np.linalg.norm(d, axis=1, keepdims=True)
    m = n - 2 * k
    face = rng.integers(0, 3, m)
    box = rng.uniform(-1.0, 1.0, (m, 3))
    box[np.arange(m), face] = np.sign(box[np.arange(m), face])
    box = np.array([0.1, -0.45, 0.5]) + box * np.array([0.1, 0.15, 0.2])
    return np.vstack((wall, ball, box))


def rotation(rng: np.random.Generator) -> np.ndarray:
    """A random proper rotation (3, 3)."""
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q if np.linalg.det(Q) > 0 else -Q


def main() -> None:
    rng = np.random.default_rng(0)
    robot = er.load_robot("panda")
    geo = arm_geometry(robot)
    q = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.6])
    A, B, r = geo.capsules_world(q)
    out: dict[str, object] = {
        "machine": {"python": sys.version.split()[0], "platform": platform.platform()},
        "robot": robot.name,
        "capsules": geo.k,
    }

    # ---- capsules vs spheres
    C = rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 1.1], (10, 3))
    R = rng.uniform(0.03, 0.1, 10)
    inv = geo.inv_len2  # constant per arm
    rsum = r[:, None] + R  # constant per arm and obstacle set (ArmGeometry caches it)

    def spheres_7x10() -> object:
        return capsules_vs_spheres(A, B, r, C, R, inv, rsum)

    base = median_us(lambda: naive_capsules_spheres(A, B, r, C, R), batches=9, per_batch=20)
    with compiled_kernels(False):
        numpy_us = median_us(spheres_7x10, per_batch=500)
    compiled_us = None
    if numba_enabled():
        compiled_us = median_us(spheres_7x10, per_batch=2000)
    mine = numpy_us if compiled_us is None else compiled_us
    out["capsules_vs_spheres_7x10"] = entry(
        mine,
        base,
        path="numpy" if compiled_us is None else "compiled",
        compiled_us=None if compiled_us is None else round(compiled_us, 2),
        compiled_ratio=None if compiled_us is None else round(base / compiled_us, 1),
        numpy_us=round(numpy_us, 2),
        numpy_ratio=round(base / numpy_us, 1),
    )
    spheres = [
        Obstacle(Sphere(c, rr), ConstantVelocity([0.1, 0.0, 0.0]) if i < 2 else None)
        for i, (c, rr) in enumerate(zip(C, R, strict=True))
    ]
    oset = ObstacleSet(spheres)
    out["arm_query_10_spheres"] = {
        "ArmGeometry.query_us": round(
            median_us(lambda: geo.query(q, oset, 0.25), per_batch=500), 2
        ),
        "Robot.proximity_list_us": round(
            median_us(lambda: arm_geometry(robot).proximity(q, spheres, 0.25), per_batch=200), 2
        ),
        "forward_kinematics_us": round(median_us(lambda: geo.capsules_world(q), per_batch=500), 2),
    }

    # ---- capsules vs a 50,000-point cloud
    clouds = {
        "surface": surface_cloud(rng, 50_000),
        "volume": rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 1.2], (50_000, 3)),
    }
    cloud_out: dict[str, object] = {}
    for name, pts in clouds.items():
        t0 = time.perf_counter()
        cloud = PointCloud(pts)
        _ = cloud.tree
        build_ms = (time.perf_counter() - t0) * 1e3
        cset = ObstacleSet([cloud])
        mine = median_us(lambda c=cset: geo.query(q, c, 0.0), batches=15, per_batch=20)
        every = median_us(lambda c=cloud: segments_to_cloud(A, B, c), batches=15, per_batch=20)
        base = median_us(lambda p=pts: brute_cloud(A, B, p), batches=5, per_batch=2)
        d_mine, _, _ = segments_to_cloud(A, B, cloud)
        err = float(np.abs(d_mine - brute_cloud(A, B, pts)).max())
        cloud_out[name] = entry(
            mine,
            base,
            every_capsule_exact_us=round(every, 2),
            tree_build_ms=round(build_ms, 2),
            min_distance_m=round(float((d_mine - r).min()), 4),
            max_abs_error_vs_brute_m=err,
        )
    out["capsules_vs_cloud_50k"] = cloud_out

    # ---- capsules vs a camera-sized cloud (2,000 surface points): with numba the
    # compiled brute force answers it (no tree), else the tree path
    pts = surface_cloud(rng, 2_000)
    cloud = PointCloud(pts)
    _ = cloud.tree
    cset = ObstacleSet([cloud])
    small = median_us(lambda: geo.query(q, cset, 0.0), batches=15, per_batch=200)
    with compiled_kernels(False):
        small_tree = median_us(lambda: geo.query(q, cset, 0.0), batches=15, per_batch=100)
    out["capsules_vs_cloud_2k"] = entry(
        small,
        median_us(lambda: brute_cloud(A, B, pts), batches=9, per_batch=20),
        path="compiled" if numba_enabled() else "tree",
        tree_path_us=round(small_tree, 2),
    )

    # ---- capsules vs boxes
    def coal_loop(boxes: list[Box]) -> float:
        req = coal.DistanceRequest()
        cboxes = [
            (coal.Box(*(2 * b.half_extents)), coal.Transform3s(b.R.copy(), b.center.copy()))
            for b in boxes
        ]
        best = np.inf
        for a, b, rr in zip(A, B, r, strict=True):
            d = b - a
            L = float(np.sqrt(d @ d))
            z = d / L
            x = np.array([z[1], -z[0], 0.0]) if abs(z[2]) < 0.9 else np.array([0.0, z[2], -z[1]])
            x /= np.sqrt(x @ x)
            y = np.array(
                [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]]
            )
            tf = coal.Transform3s(np.column_stack((x, y, z)), 0.5 * (a + b))
            cap = coal.Capsule(float(rr), L)
            for g, tb in cboxes:
                best = min(best, coal.distance(cap, tf, g, tb, req, coal.DistanceResult()))
        return best

    for m_boxes in (2, 10):
        boxes = [
            Box(
                rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 1.1]),
                rng.uniform(0.03, 0.15, 3),
                rotation(rng) if i % 2 else None,
            )
            for i in range(m_boxes)
        ]
        bset = ObstacleSet(boxes)
        mine_min = float(geo.query(q, bset).distance.min())
        out[f"capsules_vs_boxes_7x{m_boxes}"] = entry(
            median_us(lambda s=bset: geo.query(q, s, 0.0), per_batch=100),
            median_us(lambda b=boxes: coal_loop(b), batches=9, per_batch=20),
            agrees_with_coal_m=abs(mine_min - coal_loop(boxes)),
        )

    # ---- repulsion
    law = RepulsiveLaw(d_safe=0.05, d_lim=0.01, K=6.0)
    near = [
        Sphere(A[2] + np.array([0.0, 0.0, 0.0]) + [0.1, 0.0, 0.0], 0.05),
        Sphere(B[4] + [0.0, 0.09, 0.0], 0.03),
    ]
    prox = geo.query(q, near)
    out["repulsion_tau_v"] = {
        "active_obstacles": int((law.force(prox.distance) > 0).sum()),
        "elbowroom_us": round(median_us(lambda: repulsion(geo, q, prox, law), per_batch=500), 2),
    }

    # ---- camera
    cam = Camera.look_at([1.6, 0.4, 1.0], [0.0, 0.0, 0.5], noise_std=0.002, seed=1)
    scene = [
        Sphere([0.35, 0.25, 0.7], 0.12),
        Box([-0.3, -0.35, 0.5], [0.1, 0.15, 0.2]),
        Capsule([0.2, -0.4, 0.3], [0.2, 0.4, 0.3], 0.04),
    ]
    ks = iter(range(10**6))
    frame = cam.frame(0, scene)
    out["camera_frame"] = {
        "pixels": cam.width * cam.height,
        "points": len(frame),
        "elbowroom_ms": round(
            median_us(lambda: cam.frame(next(ks) + 1, scene), batches=9, per_batch=3) / 1e3, 2
        ),
    }

    # ---- single pairs through the public API (two distinct shapes of each kind)
    def shapes(shift: float) -> dict[str, object]:
        o = np.array([shift, 0.0, 0.0])
        return {
            "sphere": Sphere(o + np.array([0.3, 0.0, 0.5]), 0.05),
            "capsule": Capsule(o + np.array([0.0, 0.0, 0.2]), o + np.array([0.1, 0.3, 0.4]), 0.04),
            "box": Box(o + np.array([-0.2, 0.1, 0.3]), [0.1, 0.05, 0.2]),
            "cloud": PointCloud(o + rng.normal([0.0, -0.3, 0.4], 0.05, (500, 3))),
        }

    first, second = shapes(0.0), shapes(0.35)
    for group in (first, second):
        _ = group["cloud"].tree  # type: ignore[attr-defined]
    pairs = {}
    names = list(first)
    for i, a in enumerate(names):
        for b in names[i:]:
            pairs[f"{a}-{b}"] = round(
                median_us(
                    lambda x=first[a], y=second[b]: distance(x, y),  # type: ignore[arg-type]
                    batches=9,
                    per_batch=100,
                ),
                2,
            )
    out["distance_pair_us"] = pairs
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
