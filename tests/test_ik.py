"""Inverse kinematics: closed-form SRS branches and damped least squares."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import elbowroom as er


@pytest.mark.parametrize("name", ["seed7", "iiwa14"])
def test_closed_form_recovers_pose_and_arm_angle(
    name: str, robots: dict[str, er.Robot], rng: np.random.Generator
) -> None:
    """1000 random reachable (pose, psi) pairs within limits: every branch returned is exact
    to 1e-9 in pose and psi, and the configuration that made the pose is among them."""
    robot = robots[name]
    worst_p = worst_o = worst_psi = worst_q = 0.0
    counts = []
    for _ in range(1000):
        q = robot.random_configuration(rng)
        T = robot.fk(q)
        psi = robot.arm_angle(q)
        branches = robot.ik_branches(T, psi)
        assert branches, "the generating configuration is a solution"
        counts.append(len(branches))
        for sol in branches:
            Ts = robot.fk(sol.q)
            worst_p = max(worst_p, float(np.linalg.norm(Ts[:3, 3] - T[:3, 3])))
            worst_o = max(worst_o, float(np.linalg.norm(pin.log3(Ts[:3, :3] @ T[:3, :3].T))))
            d = robot.arm_angle(sol.q) - psi
            worst_psi = max(worst_psi, abs(float(np.remainder(d + np.pi, 2 * np.pi) - np.pi)))
            assert robot.within_limits(sol.q, tol=1e-12)
        worst_q = max(worst_q, min(float(np.abs(s.q - q).max()) for s in branches))
        best = robot.ik(T, arm_angle=psi, q0=q)
        assert best.method == "closed-form" and np.abs(best.q - q).max() < 1e-6
    assert worst_p < 1e-9 and worst_o < 1e-9 and worst_psi < 1e-9, (worst_p, worst_o, worst_psi)
    assert worst_q < 1e-6, worst_q
    assert max(counts) <= 8


def test_closed_form_gives_eight_branches_without_limits(rng: np.random.Generator) -> None:
    robot = er.load_robot("seed7")
    free = er.Robot.from_dh(
        [
            dict(d=r.d, a=r.a, alpha=r.alpha, mass=1.0, inertia=[0.01, 0.01, 0.01])
            for r in robot.dh_rows
        ]
    )
    q = np.array([0.3, 0.7, -0.4, 1.1, 0.5, -0.8, 0.2])
    T = free.fk(q)
    sols = free.ik_branches(T, free.arm_angle(q))
    assert len(sols) == 8
    assert len({s.branch for s in sols}) == 8


def test_arm_angle_sweeps_the_elbow_with_the_hand_fixed(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    q0 = np.array([0.2, 0.6, 0.1, 1.2, -0.3, 0.7, 0.1])
    T = robot.fk(q0)
    psi0 = robot.arm_angle(q0)
    prev = q0
    for dpsi in np.linspace(0, 0.6, 13):
        sol = robot.ik(T, arm_angle=psi0 + dpsi, q0=prev)
        assert abs(sol.arm_angle - (psi0 + dpsi)) < 1e-9
        assert sol.position_error < 1e-9 and sol.orientation_error < 1e-9
        assert np.abs(sol.q - prev).max() < 0.3, "the nearest branch is continuous"
        prev = sol.q


def test_unreachable_pose_raises(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.5]
    with pytest.raises(er.UnreachableError):
        robot.ik(T, arm_angle=0.0)
    with pytest.raises(er.UnreachableError):
        robot.ik(T, restarts=2)
    assert robot.ik_branches(T, 0.0) == []


@pytest.mark.parametrize("name", ["seed7", "panda", "iiwa14", "seed5"])
def test_numerical_ik_reaches_random_targets(
    name: str, robots: dict[str, er.Robot], rng: np.random.Generator
) -> None:
    robot = robots[name]
    for _ in range(10):
        q = robot.random_configuration(rng)
        T = robot.fk(q)
        sol = robot.ik(T)
        assert sol.method == "numerical"
        assert robot.within_limits(sol.q)
        assert sol.position_error < 1e-9
        if robot.task == "pose":
            assert sol.orientation_error < 1e-9


def test_numerical_ik_with_arm_angle_on_modified_task(
    robots: dict[str, er.Robot], rng: np.random.Generator
) -> None:
    """The arm-angle row in the numerical solver (used for SRS arms from URDF)."""
    robot = robots["iiwa14"]
    from elbowroom.robot.ik import solve_ik

    q = robot.random_configuration(rng)
    T = robot.fk(q)
    psi = robot.arm_angle(q) + 0.2
    closed = robot.ik(T, arm_angle=psi, q0=q)
    # Force the numerical path by asking for the position task only, plus the arm angle.
    sol = solve_ik(robot, T, arm_angle=psi, q0=closed.q + 0.01, task="position")
    assert sol.position_error < 1e-9
    assert abs(robot.arm_angle(sol.q) - psi) < 1e-9
