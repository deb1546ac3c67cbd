"""Jacobians against central finite differences of fk and psi (100 configurations per robot)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import elbowroom as er
from elbowroom.scene.proximity import arm_geometry

N_CONFIGS = 100
H = 1e-6


def fd_pose_jacobian(robot: er.Robot, q: np.ndarray) -> np.ndarray:
    """(6, n): central differences of position, and log(R+ R-^T)/2h for rotation."""
    J = np.zeros((6, robot.n))
    for i in range(robot.n):
        dq = np.zeros(robot.n)
        dq[i] = H
        Tp, Tm = robot.fk(q + dq), robot.fk(q - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * H)
        J[3:, i] = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * H)
    return J


def test_ee_jacobian_matches_finite_differences(robot: er.Robot, rng: np.random.Generator) -> None:
    worst = 0.0
    for _ in range(N_CONFIGS):
        q = robot.random_configuration(rng)
        J = robot.jacobian(q)
        assert J.shape == (6, robot.n)
        worst = max(worst, float(np.abs(J - fd_pose_jacobian(robot, q)).max()))
    assert worst < 1e-6, worst


def test_position_task_rows(robot: er.Robot, rng: np.random.Generator) -> None:
    q = robot.random_configuration(rng)
    assert robot.jacobian(q, "position").shape == (3, robot.n)
    np.testing.assert_array_equal(robot.jacobian(q, "position"), robot.jacobian(q)[:3])
    assert robot.jacobian_dot_times_v(q, np.ones(robot.n), "position").shape == (3,)


def test_point_jacobian_matches_finite_differences(
    robot: er.Robot, rng: np.random.Generator
) -> None:
    worst = 0.0
    for _ in range(N_CONFIGS):
        q = robot.random_configuration(rng)
        link = int(rng.integers(0, len(robot.link_names)))
        point = rng.uniform(-0.2, 0.2, 3)
        J = robot.point_jacobian(q, link, point)
        fd = np.zeros((3, robot.n))
        for i in range(robot.n):
            dq = np.zeros(robot.n)
            dq[i] = H
            pp = robot.link_pose(q + dq, link) @ np.append(point, 1.0)
            pm = robot.link_pose(q - dq, link) @ np.append(point, 1.0)
            fd[:, i] = (pp[:3] - pm[:3]) / (2 * H)
        worst = max(worst, float(np.abs(J - fd).max()))
        # The same point given in world coordinates gives the same Jacobian.
        p_world = (robot.link_pose(q, link) @ np.append(point, 1.0))[:3]
        np.testing.assert_allclose(
            robot.point_jacobian(q, robot.link_names[link], p_world, world=True), J, atol=1e-14
        )
    assert worst < 1e-6, worst


def test_point_jacobian_at_ee_equals_linear_rows(robot: er.Robot, rng: np.random.Generator) -> None:
    q = robot.random_configuration(rng)
    p = robot.fk(q)[:3, 3]
    np.testing.assert_allclose(
        robot.point_jacobian(q, robot.n, p, world=True), robot.jacobian(q)[:3], atol=1e-13
    )


def test_arm_angle_jacobian_matches_finite_differences(
    robots: dict[str, er.Robot], rng: np.random.Generator
) -> None:
    for name in ("seed7", "iiwa14"):
        robot = robots[name]
        worst = 0.0
        for _ in range(N_CONFIGS):
            q = robot.random_configuration(rng)
            J = robot.arm_angle_jacobian(q)
            fd = np.zeros(robot.n)
            for i in range(robot.n):
                dq = np.zeros(robot.n)
                dq[i] = H
                diff = robot.arm_angle(q + dq) - robot.arm_angle(q - dq)
                fd[i] = np.remainder(diff + np.pi, 2 * np.pi) - np.pi
            worst = max(worst, float(np.abs(J - fd / (2 * H)).max()))
        assert worst < 1e-6, (name, worst)


def test_drift_term_matches_finite_differences(robot: er.Robot, rng: np.random.Generator) -> None:
    """h = J' q' equals d/dt (J(q + t q') q') at t = 0 (q'' = 0), to 1e-5."""
    worst = 0.0
    h = 1e-5
    for _ in range(N_CONFIGS):
        q = robot.random_configuration(rng)
        dq = rng.uniform(-1.5, 1.5, robot.n)
        fd = (robot.jacobian(q + h * dq) - robot.jacobian(q - h * dq)) @ dq / (2 * h)
        worst = max(worst, float(np.abs(robot.jacobian_dot_times_v(q, dq) - fd).max()))
    assert worst < 1e-5, worst


def test_link_poses_and_capsules_follow_the_links(
    robot: er.Robot, rng: np.random.Generator
) -> None:
    q = robot.random_configuration(rng)
    poses = robot.link_poses(q)
    assert poses.shape == (len(robot.link_names), 4, 4)
    for k in (0, robot.n):
        np.testing.assert_allclose(poses[k], robot.link_pose(q, k), atol=1e-15)
    a, b, r = arm_geometry(robot).capsules_world(q)
    assert a.shape == b.shape == (len(robot.capsules), 3) and np.all(r > 0)
    # Capsule lengths are invariant under motion.
    q2 = robot.random_configuration(rng)
    a2, b2, _ = arm_geometry(robot).capsules_world(q2)
    np.testing.assert_allclose(
        np.linalg.norm(b - a, axis=1), np.linalg.norm(b2 - a2, axis=1), atol=1e-12
    )
    # The chain of capsules ends at the end effector.
    assert np.min(np.linalg.norm(b - robot.fk(q)[:3, 3], axis=1)) < 1e-12
