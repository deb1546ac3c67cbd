"""Dynamics: M SPD, M' - 2C skew, agreement with MuJoCo, energy conservation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import elbowroom as er

N_CONFIGS = 50


def test_mass_matrix_symmetric_positive_definite(robot: er.Robot, rng: np.random.Generator) -> None:
    for _ in range(N_CONFIGS):
        M = robot.mass_matrix(robot.random_configuration(rng))
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M)[0] > 0


def test_mdot_minus_2c_is_skew_symmetric(robot: er.Robot, rng: np.random.Generator) -> None:
    """M'(q, q') - 2 C(q, q') is skew-symmetric to 1e-8; M' by a 4th-order central difference."""
    h = 1e-4
    worst = 0.0
    for _ in range(N_CONFIGS):
        q = robot.random_configuration(rng)
        dq = rng.uniform(-2, 2, robot.n)

        def M(s: float, q: np.ndarray = q, dq: np.ndarray = dq) -> np.ndarray:
            return robot.mass_matrix(q + s * h * dq)

        Mdot = (-M(2) + 8 * M(1) - 8 * M(-1) + M(-2)) / (12 * h)
        C = robot.coriolis_matrix(q, dq)
        S = Mdot - 2 * C
        worst = max(worst, float(np.abs(S + S.T).max()))
        np.testing.assert_allclose(C @ dq, robot.coriolis(q, dq), atol=1e-10)
    assert worst < 1e-8, worst


def test_bias_is_coriolis_plus_gravity(robot: er.Robot, rng: np.random.Generator) -> None:
    q = robot.random_configuration(rng)
    dq = rng.normal(size=robot.n)
    np.testing.assert_allclose(
        robot.bias(q, dq), robot.coriolis(q, dq) + robot.gravity(q), atol=1e-12
    )
    np.testing.assert_allclose(robot.bias(q, np.zeros(robot.n)), robot.gravity(q), atol=1e-12)


def test_forward_and_inverse_dynamics_are_inverse(
    robot: er.Robot, rng: np.random.Generator
) -> None:
    for _ in range(10):
        q = robot.random_configuration(rng)
        dq = rng.normal(size=robot.n)
        ddq = rng.normal(size=robot.n)
        tau = robot.inverse_dynamics(q, dq, ddq)
        np.testing.assert_allclose(robot.forward_dynamics(q, dq, tau), ddq, atol=1e-9)
        # M q'' + C q' + G = tau without friction
        np.testing.assert_allclose(
            robot.mass_matrix(q) @ ddq + robot.bias(q, dq),
            robot.inverse_dynamics(q, dq, ddq, friction=False),
            atol=1e-10,
        )


def test_matches_mujoco_on_exported_model(robot: er.Robot, rng: np.random.Generator) -> None:
    """M vs mj_fullM and C q' + G vs qfrc_bias, to 1e-8 relative; ee site vs fk."""
    model = robot.to_mujoco()
    data = mujoco.MjData(model)
    assert model.nv == robot.n and model.nu == robot.n
    worst_m = worst_b = 0.0
    for _ in range(N_CONFIGS):
        q = robot.random_configuration(rng, margin=1e-3)
        dq = rng.uniform(-2, 2, robot.n)
        data.qpos[:] = q
        data.qvel[:] = dq
        mujoco.mj_forward(model, data)
        M = np.zeros((robot.n, robot.n))
        mujoco.mj_fullM(model, data, M)
        Mp = robot.mass_matrix(q)
        b = robot.bias(q, dq)
        worst_m = max(worst_m, float(np.abs(M - Mp).max() / np.abs(Mp).max()))
        worst_b = max(worst_b, float(np.abs(data.qfrc_bias - b).max() / np.abs(b).max()))
        np.testing.assert_allclose(data.site("ee").xpos, robot.fk(q)[:3, 3], atol=1e-12)
    assert worst_m < 1e-8, worst_m
    assert worst_b < 1e-8, worst_b


def test_mujoco_export_carries_limits_armature_damping(robots: dict[str, er.Robot]) -> None:
    robot = er.Robot.from_dh(
        [
            dict(
                d=0.2,
                a=0.0,
                alpha=-np.pi / 2,
                q_min=-1.0,
                q_max=1.5,
                tau_max=30,
                mass=1.0,
                inertia=[0.01, 0.01, 0.01, 0, 0, 0],
                viscous=0.3,
                coulomb=0.2,
                armature=0.05,
            ),
            dict(
                d=0.0,
                a=0.3,
                alpha=0.0,
                tau_max=10,
                mass=0.5,
                com=[-0.15, 0, 0],
                inertia=[0.001, 0.004, 0.004, 0, 0, 0],
            ),
            dict(
                d=0.0,
                a=0.2,
                alpha=0.0,
                type="prismatic",
                q_min=0.0,
                q_max=0.1,
                mass=0.2,
                inertia=[1e-4, 1e-4, 1e-4, 0, 0, 0],
            ),
        ],
        name="three",
    )
    m = robot.to_mujoco(timestep=0.002, integrator="RK4")
    assert m.opt.timestep == 0.002
    np.testing.assert_allclose(m.jnt_range[0], [-1.0, 1.5])
    assert bool(m.jnt_limited[0]) and not bool(m.jnt_limited[1])
    assert m.jnt_type[2] == mujoco.mjtJoint.mjJNT_SLIDE
    np.testing.assert_allclose(m.dof_armature, [0.05, 0, 0])
    np.testing.assert_allclose(m.dof_damping, [0.3, 0, 0])
    np.testing.assert_allclose(m.dof_frictionloss, [0.2, 0, 0])
    np.testing.assert_allclose(m.actuator_ctrlrange[0], [-30, 30])
    assert m.ngeom == len(robot.capsules)
    # The arm's own capsules never collide with each other.
    assert set(m.geom_contype) == {2} and set(m.geom_conaffinity) == {1}
    assert "<mujoco" in robot.to_mjcf()


def test_friction_law(rng: np.random.Generator) -> None:
    robot = er.Robot.from_dh(
        [
            dict(
                d=0.1,
                a=0.0,
                alpha=0.0,
                mass=1.0,
                inertia=[0.01, 0.01, 0.01],
                viscous=0.5,
                coulomb=2.0,
            )
        ],
        coulomb_eps=0.05,
    )
    dq = np.array([0.3])
    np.testing.assert_allclose(robot.friction(dq), 0.5 * 0.3 + 2.0 * np.tanh(0.3 / 0.05))


@pytest.mark.parametrize("name", ["seed7", "seed5", "panda", "iiwa14"])
def test_torque_free_motion_conserves_energy(
    name: str, robots: dict[str, er.Robot], rng: np.random.Generator
) -> None:
    """RK4 at 0.1 ms for 1 s under gravity: |E(t) - E(0)| <= 1e-6 of the largest kinetic energy."""
    robot = robots[name]
    q = robot.random_configuration(rng, margin=0.3)
    dq = rng.uniform(-1.0, 1.0, robot.n)
    zero = np.zeros(robot.n)

    def f(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return robot.forward_dynamics(q, dq, zero, friction=False)

    dt = 1e-4
    e0 = sum(robot.energy(q, dq))
    drift = 0.0
    kmax = 0.0
    for _ in range(round(1.0 / dt)):
        k1q, k1v = dq, f(q, dq)
        k2q, k2v = dq + 0.5 * dt * k1v, f(q + 0.5 * dt * k1q, dq + 0.5 * dt * k1v)
        k3q, k3v = dq + 0.5 * dt * k2v, f(q + 0.5 * dt * k2q, dq + 0.5 * dt * k2v)
        k4q, k4v = dq + dt * k3v, f(q + dt * k3q, dq + dt * k3v)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq = dq + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        kin, pot = robot.energy(q, dq)
        kmax = max(kmax, kin)
        drift = max(drift, abs(kin + pot - e0))
    assert kmax > 0.1, "the arm must actually move"
    assert drift / kmax < 1e-6, drift / kmax
