"""The kinematic plant: a plant added as one module and one row of the plants' table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import elbowroom as er
from elbowroom.errors import InputError
from elbowroom.scenario import load_scenario, run_scenario
from elbowroom.sim import PLANTS, VelocityCommand, make_plant
from elbowroom.sim.plant import SimulationError

VELOCITY = ["control.controller=velocity", "control.gains.kp=20", "control.gains.kd=0"]


def test_it_integrates_the_held_velocity_exactly() -> None:
    robot = er.load_robot("seed7")
    plant = make_plant("kinematic", robot, substeps=3)
    q0 = np.linspace(-0.5, 0.5, robot.n)
    plant.reset(q0)
    dq = np.linspace(0.2, -0.1, robot.n)
    tau = plant.step(VelocityCommand(q0 + dq * 0.002, dq), 0.002)
    q, v = plant.state()
    np.testing.assert_array_equal(v, dq)
    np.testing.assert_allclose(q, q0 + dq * 0.002, rtol=0, atol=1e-15)
    assert plant.time == pytest.approx(0.002) and not tau.any()
    with pytest.raises(SimulationError, match="takes joint velocity commands"):
        plant.step(np.zeros(robot.n), 0.001)
    with pytest.raises(SimulationError, match="not finite"):
        plant.step(VelocityCommand(q0, np.full(robot.n, np.nan)), 0.001)


def test_it_is_a_plant_by_name_in_scenarios_and_reports_contacts(tmp_path: Path) -> None:
    assert PLANTS["kinematic"].modes == ("velocity",)
    result = run_scenario(
        "crossing",
        tmp_path,
        overrides=["sim.plant=kinematic", *VELOCITY, "sim.duration=0.5"],
        figures=False,
        progress=False,
    )
    m = result.runs["crossing"].metrics
    assert result.ok and m["plant"] == "kinematic" and m["collisions"] == 0
    assert m["ee_error_dynamic_max_m"] < 1e-5  # velocity control on exact joints
    # contacts come from the true obstacles: a ball placed on the arm is one
    robot = er.load_robot("seed7")
    q0 = np.zeros(robot.n)
    elbow = robot.link_pose(q0, 3)[:3, 3]
    plant = make_plant("kinematic", robot, [er.Obstacle(er.Sphere(elbow, 0.05))])
    plant.reset(q0)
    plant.step(VelocityCommand(q0, np.zeros(robot.n)), 0.001)
    assert len(plant.contacts()) >= 1


def test_a_torque_controller_is_refused_before_simulating(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"^sim\.plant: the kinematic plant takes velocity"):
        run_scenario("crossing", tmp_path, overrides=["sim.plant=kinematic"], figures=False)
    with pytest.raises(InputError, match="integrates with one of exact"):
        load_scenario("crossing", ["sim.plant=kinematic", "sim.integrator=RK4"], check=False)
