"""The cylinder, end to end: distances by GJK against brute-force sampling, ray casts against
ray marching, the camera, the MuJoCo scene, and a scenario that runs with one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import elbowroom as er
from elbowroom.errors import InputError
from elbowroom.geometry import Box, Capsule, Cylinder, PointCloud, Sphere, distance
from elbowroom.scene.camera import Camera
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, ObstacleSet
from elbowroom.scene.proximity import arm_geometry


def cylinder_sdf(p: np.ndarray, cyl: Cylinder) -> np.ndarray:
    """Exact signed distance (N,) from points (N, 3) to the solid cylinder."""
    rel = np.atleast_2d(p) - cyl.center
    z = rel @ cyl.axis
    radial = np.linalg.norm(rel - z[:, None] * cyl.axis, axis=1)
    dr = radial - cyl.radius
    dz = np.abs(z) - cyl.half_length
    outside = np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
    return np.where((dr <= 0.0) & (dz <= 0.0), np.maximum(dr, dz), outside)


def random_cylinder(rng: np.random.Generator) -> Cylinder:
    return Cylinder(
        rng.uniform(-0.2, 0.2, 3),
        rng.uniform(0.03, 0.15),
        rng.uniform(0.03, 0.2),
        rng.normal(size=3),
    )


def test_capsule_distance_matches_brute_force_sampling() -> None:
    rng = np.random.default_rng(3)
    done = 0
    while done < 40:
        cyl = random_cylinder(rng)
        a, b = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.5, 0.5, 3)
        r = rng.uniform(0.0, 0.05)
        s = np.linspace(0.0, 1.0, 4001)[:, None]
        ref = float(cylinder_sdf(a + s * (b - a), cyl).min()) - r
        if ref < 0.005:  # separated cases here (overlap: below)
            continue
        got = distance(Capsule(a, b, r), cyl)
        assert got.distance <= ref + 1e-9  # the sampled minimum bounds the true one from above
        assert got.distance >= ref - 2e-4  # sample spacing ~1e-4 m
        assert abs(float(cylinder_sdf(got.point_b, cyl)[0])) < 1e-7  # on the surface
        np.testing.assert_allclose(got.point_a - got.point_b, got.distance * got.normal, atol=1e-9)
        assert np.linalg.norm(got.normal) == pytest.approx(1.0)
        done += 1


def test_overlap_is_negative_and_the_depth_separates() -> None:
    cyl = Cylinder([0.0, 0.0, 0.0], 0.1, 0.2)
    cap = Capsule([-0.3, 0.05, 0.0], [0.3, 0.05, 0.0], 0.01)
    got = distance(cap, cyl)
    assert got.distance == pytest.approx(-(0.1 - 0.05) - 0.01, abs=1e-6)
    np.testing.assert_allclose(np.abs(got.normal), [0.0, 1.0, 0.0], atol=1e-6)
    moved = cap.translated((1e-6 - got.distance) * got.normal)
    assert distance(moved, cyl).distance == pytest.approx(1e-6, abs=1e-6)


def test_other_shapes_against_a_cylinder() -> None:
    cyl = Cylinder([0.0, 0.0, 0.0], 0.1, 0.2, [1.0, 0.0, 0.0])
    p = np.array([0.0, 0.3, 0.05])
    d = distance(Sphere(p, 0.02), cyl)
    assert d.distance == pytest.approx(float(cylinder_sdf(p, cyl)[0]) - 0.02, abs=1e-9)
    assert distance(cyl, Sphere(p, 0.02)).distance == pytest.approx(d.distance)
    box = Box([0.0, 0.0, 0.5], [0.1, 0.1, 0.1])
    assert distance(cyl, box).distance == pytest.approx(0.5 - 0.1 - 0.1, abs=1e-9)
    cloud = PointCloud([[0.0, 0.0, 0.4], [0.25, 0.0, 0.0], [0.0, 0.0, 0.15]])
    got = distance(cloud, cyl)
    assert got.distance == pytest.approx(0.05, abs=1e-9)
    np.testing.assert_allclose(got.point_a, [0.25, 0.0, 0.0])


def test_ray_cast_matches_ray_marching() -> None:
    rng = np.random.default_rng(5)
    for _ in range(10):
        cyl = random_cylinder(rng)
        o = rng.uniform(-0.6, 0.6, 3)
        D = rng.normal(size=(200, 3))
        D /= np.linalg.norm(D, axis=1)[:, None]
        t = cyl.ray_cast(o, D)
        ts = np.linspace(1e-6, 2.0, 20001)
        for i in range(len(D)):
            sdf = cylinder_sdf(o + ts[:, None] * D[i], cyl)
            start_inside = cylinder_sdf(o, cyl)[0] < 0.0
            if start_inside:
                exits = np.flatnonzero(sdf > 0.0)
                ref = ts[exits[0]] if exits.size else np.inf
            else:
                hits = np.flatnonzero(sdf <= 0.0)
                ref = ts[hits[0]] if hits.size else np.inf
            if np.isinf(ref):
                assert np.isinf(t[i]) or abs(float(cylinder_sdf(o + t[i] * D[i], cyl)[0])) < 1e-9
            else:
                assert t[i] == pytest.approx(ref, abs=2e-4)


def test_the_arm_query_and_the_pair_table_agree() -> None:
    robot = er.load_robot("seed7")
    geo = arm_geometry(robot)
    q = np.deg2rad([10, 40, -5, -60, 10, 60, 0])
    A, B, R = geo.capsules_world(q)
    mid = 0.5 * (A[3] + B[3])
    cyl = Cylinder(mid + np.array([0.0, 0.0, 0.15]), 0.04, 0.06, [0.0, 1.0, 0.0])
    obs = ObstacleSet([Obstacle(cyl, ConstantVelocity([0.0, 0.0, 0.1])), Sphere(mid + 0.3, 0.05)])
    prox = geo.query(q, obs, 0.2)
    table = geo.pairs(q, obs, 0.2)
    assert prox.distance[0] == pytest.approx(table.distance[:, 0].min())
    moved = cyl.translated([0.0, 0.0, 0.02])
    for c in range(len(R)):
        ref = distance(Capsule(A[c], B[c], R[c]), moved).distance
        assert table.distance[c, 0] == pytest.approx(ref, abs=1e-9)
    np.testing.assert_allclose(prox.velocity_obstacle[0], [0.0, 0.0, 0.1])
    assert prox.capsule[0] >= 0 and prox.link[0] >= 0


def test_the_camera_sees_its_surface() -> None:
    cyl = Cylinder([0.4, 0.0, 0.4], 0.05, 0.1)
    cam = Camera.look_at([1.2, -0.4, 0.6], [0.4, 0.0, 0.4], width=64, height=48)
    pts, _ = cam.render([cyl])
    assert len(pts) > 50
    assert np.abs(cylinder_sdf(pts, cyl)).max() < 1e-9
    np.testing.assert_allclose(cam.render([cyl], occluders=[cyl])[0], np.zeros((0, 3)))


def test_mujoco_scene_places_a_cylinder() -> None:
    mujoco = pytest.importorskip("mujoco")
    from elbowroom.sim.mjscene import add_obstacles

    robot = er.load_robot("seed7")
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    cyl = Cylinder([0.5, 0.2, 0.3], 0.04, 0.09, axis)
    spec = mujoco.MjSpec.from_string(robot.to_mjcf())
    (body,) = add_obstacles(spec, [Obstacle(cyl)])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    g = model.geom(body.geom)
    assert g.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_allclose(g.size[:2], [0.04, 0.09])
    np.testing.assert_allclose(data.geom(body.geom).xpos, cyl.center, atol=1e-12)
    np.testing.assert_allclose(data.geom(body.geom).xmat.reshape(3, 3)[:, 2], axis, atol=1e-9)


def test_bad_cylinders_say_what_to_fix() -> None:
    with pytest.raises(InputError, match=r"cylinder\.radius"):
        Cylinder([0, 0, 0], 0.0, 0.1)
    with pytest.raises(InputError, match=r"cylinder\.half_length"):
        Cylinder([0, 0, 0], 0.1, -1.0)
    with pytest.raises(InputError, match=r"cylinder\.axis"):
        Cylinder([0, 0, 0], 0.1, 0.1, [0, 0, 0])


SCENARIO = """
description = "The seed's experiment with a post in the way, seen by a depth camera"

[robot]
builtin = "seed7"

[initial]
pose = { xyz = [0.45, -0.25, 0.25], rpy = [3.141592653589793, 0.0, 3.141592653589793] }
arm_angle = 0.0

[[trajectory]]
kind = "line"
to = [0.45, 0.25, 0.25]
duration = 7.0

[[obstacles]]
name = "post"
shape = "cylinder"
center = [0.1665, 0.0732, 0.3891]
radius = 0.04
half_length = 0.08
axis = [0.0, 0.0, 1.0]
motion = { kind = "constant_velocity", velocity = [0.0, -0.05, 0.0] }

[sensor]
kind = "camera"
eye = [0.8, -0.6, 0.9]
target = [0.1665, 0.0732, 0.3891]
track = false
"""


def test_a_scenario_with_a_cylinder_runs(tmp_path: Path) -> None:
    from elbowroom.scenario import load_scenario, run_scenario

    path = tmp_path / "cylinder.toml"
    path.write_text(SCENARIO)
    sc = load_scenario(path, ["sim.duration=0.2", "sim.plant=ideal"])
    (obstacle,) = sc.obstacles
    assert obstacle.shape == "cylinder"
    result = run_scenario(sc, tmp_path / "run")
    (run,) = result.runs.values()
    assert np.isfinite(np.asarray(run.log.q)).all()
    (setup_obstacle,) = run.setup.obstacles
    assert isinstance(setup_obstacle.shape, Cylinder)
    page = (tmp_path / "run" / "replay.html").read_text()
    assert '"name":"post"' in page
    with pytest.raises(InputError, match=r"obstacles\[0\]\.half_length"):
        load_scenario(path, ["obstacles[0].half_length=-0.1"])


def test_the_replay_draws_a_solid_cylinder_with_outward_faces() -> None:
    cyl = Cylinder([0.1, 0.2, 0.3], 0.04, 0.08, axis=[1.0, 1.0, 0.0])
    desc = cyl.replay_description(1000)
    assert desc["kind"] == "mesh"
    V = np.asarray(desc["vertices"])
    assert np.abs(cylinder_sdf(V, cyl)).max() < 1e-12  # every vertex on the surface
    for face in desc["faces"]:
        n = np.cross(V[face[1]] - V[face[0]], V[face[2]] - V[face[0]])
        assert n @ (V[face].mean(axis=0) - cyl.center) > 0  # wound outward
