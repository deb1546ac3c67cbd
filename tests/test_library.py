"""Built-in robots against independent evaluations of their published tables."""

from __future__ import annotations

import numpy as np
import pytest

import elbowroom as er

PI = np.pi

# SPEC.md §8, typed in again: (d, a, alpha, mass, COM in frame i, principal inertia).
SPEC_SEED7 = [
    (0.09, 0, -PI / 2, 3.44, (0, 0.045, 0), (0.011, 0.010, 0.110)),
    (0.0, 0, PI / 2, 2.26, (0, 0, 0.09), (0.018, 0.023, 0.025)),
    (0.36, 0, PI / 2, 2.28, (0, -0.09, 0), (0.002, 0.006, 0.008)),
    (0.0, 0, -PI / 2, 1.82, (0, 0, 0.075), (0.002, 0.046, 0.046)),
    (0.30, 0, -PI / 2, 1.75, (0, 0.075, 0), (0.004, 0.003, 0.004)),
    (0.0, 0, PI / 2, 1.91, (0, 0, 0.075), (0.003, 0.006, 0.008)),
    (0.15, 0, 0, 0.20, (0, 0, -0.01), (1e-4, 1e-4, 1e-4)),
]


def std_dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1.0],
        ]
    )


def mod_dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0, 0, 0, 1.0],
        ]
    )


def chain(
    q: np.ndarray, rows: list[tuple[float, float, float]], kind: str, tool: np.ndarray | None = None
) -> list[np.ndarray]:
    """World frames 0..n of a DH chain (rows of (d, a, alpha))."""
    frames = [np.eye(4)]
    for qi, (d, a, alpha) in zip(q, rows, strict=True):
        step = std_dh(qi, d, a, alpha) if kind == "standard" else mod_dh(qi, d, a, alpha)
        frames.append(frames[-1] @ step)
    if tool is not None:
        frames.append(frames[-1] @ tool)
    return frames


def spec_dynamics(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(q) and G(q) of SPEC's seed7 from its tables: sum of m Jv^T Jv + Jw^T I Jw."""
    frames = chain(q, [(r[0], r[1], r[2]) for r in SPEC_SEED7], "standard")
    n = 7
    M = np.zeros((n, n))
    G = np.zeros(n)
    for i, (_, _, _, m, com, principal) in enumerate(SPEC_SEED7, start=1):
        Ti = frames[i]
        c = Ti[:3, :3] @ np.array(com) + Ti[:3, 3]
        Jv = np.zeros((3, n))
        Jw = np.zeros((3, n))
        for k in range(i):  # joint k+1 turns about z of frame k
            z, o = frames[k][:3, 2], frames[k][:3, 3]
            Jv[:, k] = np.cross(z, c - o)
            Jw[:, k] = z
        I_world = Ti[:3, :3] @ np.diag(principal) @ Ti[:3, :3].T
        M += m * Jv.T @ Jv + Jw.T @ I_world @ Jw
        G += -m * Jv.T @ np.array([0, 0, -9.81])
    return M, G


def test_seed7_matches_spec_kinematics(
    robots: dict[str, er.Robot], rng: np.random.Generator
) -> None:
    robot = robots["seed7"]
    for _ in range(100):
        q = robot.random_configuration(rng)
        frames = chain(q, [(r[0], r[1], r[2]) for r in SPEC_SEED7], "standard")
        poses = robot.link_poses(q)
        for i in range(8):
            np.testing.assert_allclose(poses[i], frames[i], atol=1e-14)
        np.testing.assert_allclose(robot.fk(q), frames[7], atol=1e-14)
        S, E, W = robot.srs_points(q)
        np.testing.assert_allclose(S, frames[1][:3, 3], atol=1e-14)
        np.testing.assert_allclose(E, frames[3][:3, 3], atol=1e-14)
        np.testing.assert_allclose(W, frames[5][:3, 3], atol=1e-14)


def test_seed7_matches_spec_dynamics(robots: dict[str, er.Robot], rng: np.random.Generator) -> None:
    """M and G from SPEC's literal table (link 1 Izz = 0.110 included) equal the model's."""
    robot = robots["seed7"]
    for _ in range(50):
        q = robot.random_configuration(rng)
        M, G = spec_dynamics(q, np.zeros(7))
        np.testing.assert_allclose(robot.mass_matrix(q), M, atol=1e-12)
        np.testing.assert_allclose(robot.gravity(q), G, atol=1e-11)


def test_seed7_limits_and_masses(robots: dict[str, er.Robot]) -> None:
    robot = robots["seed7"]
    deg = PI / 180
    np.testing.assert_allclose(robot.q_max, np.array([170, 120, 170, 120, 170, 120, 170]) * deg)
    np.testing.assert_allclose(robot.q_min, -robot.q_max)
    np.testing.assert_allclose(robot.dq_max, 2.0)
    np.testing.assert_allclose(robot.tau_max, [100, 100, 60, 60, 20, 20, 20])
    np.testing.assert_allclose(
        [robot.model.inertias[j].mass for j in range(1, 8)], [r[3] for r in SPEC_SEED7]
    )
    np.testing.assert_allclose(robot.model.gravity.linear, [0, 0, -9.81])
    assert robot.task == "pose" and robot.n - robot.m == 1
    radii = [c.radius for c in robot.capsules]
    assert min(radii) >= 0.04 and max(radii) <= 0.05


def test_seed5_is_the_first_five_joints_with_a_position_task(
    robots: dict[str, er.Robot], rng: np.random.Generator
) -> None:
    s5, s7 = robots["seed5"], robots["seed7"]
    assert s5.n == 5 and s5.task == "position" and s5.m == 3
    tool = np.eye(4)
    tool[2, 3] = 0.15
    for _ in range(20):
        q7 = s7.random_configuration(rng)
        np.testing.assert_allclose(s5.fk(q7[:5]), s7.link_pose(q7, 5) @ tool, atol=1e-14)


def test_panda_matches_franka_modified_dh(
    robots: dict[str, er.Robot], rng: np.random.Generator
) -> None:
    robot = robots["panda"]
    rows = [
        (0.333, 0, 0),
        (0, 0, -PI / 2),
        (0.316, 0, PI / 2),
        (0, 0.0825, PI / 2),
        (0.384, -0.0825, -PI / 2),
        (0, 0, PI / 2),
        (0, 0.088, PI / 2),
    ]
    flange = mod_dh(0.0, 0.107, 0.0, 0.0)
    for _ in range(100):
        q = robot.random_configuration(rng)
        frames = chain(q, rows, "modified", flange)
        np.testing.assert_allclose(robot.fk(q), frames[-1], atol=1e-14)
        np.testing.assert_allclose(robot.link_poses(q), np.array(frames[:8]), atol=1e-14)
    # Home pose of the Panda: flange 0.088 m forward, 0.926 m up, pointing down.
    home = np.array([0, -PI / 4, 0, -3 * PI / 4, 0, PI / 2, PI / 4])
    T = robot.fk(home)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
    assert robot.tau_max[0] == 87 and robot.tau_max[6] == 12
    # Gaz et al.'s identified link masses add up to 16.06 kg (links 1..7).
    assert sum(robot.model.inertias[j].mass for j in range(1, 8)) == pytest.approx(16.062132)


def test_iiwa14_matches_standard_dh(robots: dict[str, er.Robot], rng: np.random.Generator) -> None:
    robot = robots["iiwa14"]
    rows = [
        (0.36, 0, -PI / 2),
        (0, 0, PI / 2),
        (0.42, 0, PI / 2),
        (0, 0, -PI / 2),
        (0.40, 0, -PI / 2),
        (0, 0, PI / 2),
        (0.126, 0, 0),
    ]
    for _ in range(100):
        q = robot.random_configuration(rng)
        np.testing.assert_allclose(robot.fk(q), chain(q, rows, "standard")[-1], atol=1e-14)
    np.testing.assert_allclose(robot.fk(np.zeros(7))[:3, 3], [0, 0, 1.306], atol=1e-14)
    # Drake's masses, 29.91 kg in all; COM of link 1 at 0.1575 + 0.12 m above the base.
    masses = [robot.model.inertias[j].mass for j in range(1, 8)]
    np.testing.assert_allclose(masses, [5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2])
    # Joint 1's frame is the world frame at q = 0.
    np.testing.assert_allclose(robot.model.inertias[1].lever, [0, -0.03, 0.2775], atol=1e-12)


def test_every_builtin_names_its_source() -> None:
    from elbowroom.robot.library import BUILTINS

    for entry in BUILTINS.values():
        assert entry.source and entry.factory().source == entry.source
