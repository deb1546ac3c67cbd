"""From scenario to runnable setup: initial configuration, camera, plant and loop options, impossible scenarios."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from elbowroom.errors import InputError
from elbowroom.scenario import apply_overrides, parse_scenario
from elbowroom.scenario.build import DURATION_MARGIN, build_setup
from elbowroom.sim import IdealPlant, MujocoPlant

BASE: dict[str, Any] = {
    "name": "t",
    "robot": {"builtin": "seed7"},
    "initial": {"q": [-29.1, 36.8, 0.0, -49.1, 0.0, 94.1, -29.1], "angles": "deg"},
    "trajectory": [{"kind": "line", "to": [0.0, 0.1, 0.0], "relative": True, "duration": 2.0}],
    "obstacles": [{"shape": "sphere", "center": [0.3, 0.3, 0.6], "radius": 0.05, "name": "b"}],
}


def _setup(*overrides: str) -> Any:
    return build_setup(parse_scenario(apply_overrides(BASE, overrides)))


def test_defaults() -> None:
    s = _setup()
    np.testing.assert_allclose(np.degrees(s.q0), BASE["initial"]["q"])
    np.testing.assert_array_equal(s.dq0, np.zeros(7))
    assert s.reference.duration == pytest.approx(2.0)
    assert s.loop.duration == pytest.approx(2.0 + DURATION_MARGIN)
    assert s.plant == "mujoco" and s.plant_options["integrator"] == "implicitfast"
    assert s.plant_options["substeps"] == 1 and s.plant_options["friction"] is None
    assert s.controller == "inverse_dynamics" and s.control.period == 0.001
    assert s.control.avoidance.K == 6.0 and s.control.task is None
    assert s.camera is None and s.loop.camera is None
    assert s.obstacles[0].name == "b"
    assert isinstance(s.make_plant(), MujocoPlant)
    ideal = s.make_plant("ideal")
    assert isinstance(ideal, IdealPlant) and ideal.integrator == "RK4"


def test_initial_pose_and_arm_angle_through_ik() -> None:
    s = _setup(
        "initial={pose = {xyz = [0.45, -0.25, 0.25], rpy = [180.0, 0.0, 180.0]}, arm_angle = 20.0, angles = 'deg'}"
    )
    T = s.robot.fk(s.q0)
    np.testing.assert_allclose(T[:3, 3], [0.45, -0.25, 0.25], atol=1e-9)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)
    assert np.degrees(s.robot.arm_angle(s.q0)) == pytest.approx(20.0, abs=1e-6)


def test_plant_and_loop_options() -> None:
    s = _setup(
        "sim.plant=ideal",
        "sim.integrator=Euler",
        "sim.timestep=0.00025",
        "sim.friction={viscous = 0.1, coulomb = [0, 0, 0, 0, 0, 0, 0.2]}",
        "sim.payload={mass = 0.5, com = [0, 0, 0.05]}",
        "sim.noise={q = 1e-4, dq = 1e-3}",
        "sim.delay=1",
        "sim.seed=5",
        "sim.duration=4",
        "sim.servo_hz=30",
    )
    opts = s.plant_options
    assert opts["integrator"] == "Euler" and opts["substeps"] == 4 and opts["servo_hz"] == 30.0
    assert opts["payload"].mass == 0.5
    plant = s.make_plant()
    assert isinstance(plant, IdealPlant) and plant.substeps == 4
    np.testing.assert_allclose(plant.coulomb, [0, 0, 0, 0, 0, 0, 0.2])
    assert (s.loop.noise_q, s.loop.noise_dq, s.loop.delay, s.loop.seed) == (1e-4, 1e-3, 1, 5)
    assert s.loop.duration == 4.0
    # a plant override keeps every option but an integrator the other plant lacks
    assert s.make_plant("mujoco").integrator == "Euler"


def test_camera_gets_the_sim_seed_unless_given() -> None:
    s = _setup(
        "sensor={eye = [1.0, 0.0, 1.0], target = [0.3, 0.0, 0.4], rate_hz = 15, width = 32, height = 24}",
        "sim.seed=9",
    )
    assert s.camera is not None and s.camera.seed == 9 and s.camera.rate_hz == 15
    assert s.loop.camera is s.camera and s.loop.self_filter
    s2 = _setup(
        "sensor={eye = [1.0, 0.0, 1.0], target = [0.3, 0.0, 0.4], seed = 3, self_filter = false}"
    )
    assert s2.camera is not None and s2.camera.seed == 3 and not s2.loop.self_filter
    with pytest.raises(InputError, match=r"^sensor\.target: must differ from eye"):
        _setup("sensor={eye = [1.0, 0.0, 1.0], target = [1.0, 0.0, 1.0]}")


def test_shapes_and_motions_are_built() -> None:
    s = _setup(
        "obstacles=[{shape = 'capsule', a = [1, 0, 0], b = [1, 0, 0.5], radius = 0.02}, "
        "{shape = 'box', center = [0, 1, 0.5], half_extents = [0.1, 0.1, 0.1], rpy = [0, 0, 0.3], "
        "motion = {kind = 'waypoints', times = [0, 1, 2], positions = [[0, 1, 0.5], [0, 1.1, 0.5], [0, 1.2, 0.5]]}}, "
        "{shape = 'point_cloud', points = [[2, 0, 0], [2, 0, 0.1]], motion = {kind = 'constant_velocity', velocity = [0, 0, 0.1]}}]"
    )
    cap, box, cloud = s.obstacles
    assert cap.name == "capsule0" and not cap.moving
    np.testing.assert_allclose(box.position(2.0), [0, 1.2, 0.5])
    np.testing.assert_allclose(box.shape.R[:2, 0], [np.cos(0.3), np.sin(0.3)])  # type: ignore[union-attr]
    np.testing.assert_allclose(cloud.position(1.0), [2, 0, 0.15])


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["initial.q=[0, 0, 0]"], "initial.q: expected 7 joint values"),
        (["initial.q=[0, 0, 0, 0, 0, 0, 200]"], "initial.q: is outside the joint limits"),
        (["initial.dq=[0, 0]"], "initial.dq: expected 7 joint velocities"),
        (
            ["obstacles[0].center=[0.188, -0.105, 0.378]"],
            "initial: the arm starts in collision with obstacles[0] ('b')",
        ),
        (
            ["task.space='pose'", "robot.task='position'"],
            "task.space: conflicts with robot.task = 'position'",
        ),
        (
            ["avoidance.M_N=[0.2, 0.3]"],
            "avoidance.M_N: expected a scalar, 1 values or a (1, 1) matrix",
        ),
        (["control.gains.kd=[1, 2, 3]"], "control.gains.kd: expected 1 or 6 values"),
        (["sim.friction.viscous=[1, 2]"], "sim.friction.viscous: expected a number or 7 numbers"),
    ],
)
def test_build_errors_name_their_key(overrides: list[str], message: str) -> None:
    with pytest.raises(InputError) as info:
        _setup(*overrides)
    assert str(info.value).startswith(message), str(info.value)


def test_a_task_without_redundancy_is_refused() -> None:
    raw = apply_overrides(
        BASE, ["robot.builtin='seed5'", "initial.q=[0, 30, 0, -60, 0]", "task.space='pose'"]
    )
    raw["trajectory"] = [{"kind": "joint", "to": [0, 0.6, 0, -1, 0], "duration": 1.0}]
    with pytest.raises(
        InputError,
        match=r"^task\.space: seed5 has 5 joints: no redundancy for a 6-dimensional task",
    ):
        build_setup(parse_scenario(raw))
