"""DH tables of either convention, with prismatic joints, offsets, base and tool, full inertia."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import elbowroom as er
from test_library import mod_dh, std_dh


def random_inertia(rng: np.random.Generator) -> np.ndarray:
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    a, b = rng.uniform(0.01, 0.05, 2)
    c = rng.uniform(abs(a - b), a + b)  # a, b, c satisfy every triangle inequality
    return R @ np.diag([a, b, c]) @ R.T


def random_rows(rng: np.random.Generator, n: int) -> list[dict]:
    rows = []
    for i in range(n):
        I = random_inertia(rng)
        rows.append(
            dict(
                type="prismatic" if i == 2 else "revolute",
                d=float(rng.uniform(-0.3, 0.3)),
                a=float(rng.uniform(-0.3, 0.3)),
                alpha=float(rng.uniform(-np.pi, np.pi)),
                theta=float(rng.uniform(-1, 1)),
                offset=float(rng.uniform(-0.5, 0.5)),
                mass=float(rng.uniform(0.5, 3)),
                com=rng.uniform(-0.1, 0.1, 3).tolist(),
                inertia=I.tolist(),
            )
        )
    return rows


def independent(
    rows: list[dict], kind: str, q: np.ndarray, base: np.ndarray, tool: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ee pose, M, G) computed from the DH rows with plain numpy."""
    frames = [base]
    for qi, r in zip(q, rows, strict=True):
        rev = r["type"] == "revolute"
        theta = r["theta"] + (qi + r["offset"] if rev else 0.0)
        d = r["d"] + (0.0 if rev else qi + r["offset"])
        step = (std_dh if kind == "standard" else mod_dh)(theta, d, r["a"], r["alpha"])
        frames.append(frames[-1] @ step)
    n = len(rows)
    M = np.zeros((n, n))
    G = np.zeros(n)
    for i, r in enumerate(rows, start=1):
        Ti = frames[i]
        c = Ti[:3, :3] @ np.array(r["com"]) + Ti[:3, 3]
        Jv = np.zeros((3, n))
        Jw = np.zeros((3, n))
        for k in range(i):
            axis_frame = frames[k] if kind == "standard" else frames[k + 1]
            z, o = axis_frame[:3, 2], axis_frame[:3, 3]
            if rows[k]["type"] == "revolute":
                Jv[:, k] = np.cross(z, c - o)
                Jw[:, k] = z
            else:
                Jv[:, k] = z
        Iw = Ti[:3, :3] @ np.array(r["inertia"]) @ Ti[:3, :3].T
        M += r["mass"] * Jv.T @ Jv + Jw.T @ Iw @ Jw
        G += -r["mass"] * Jv.T @ np.array([0, 0, -9.81])
    return frames[-1] @ tool, M, G


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_random_dh_robot_matches_independent_evaluation(
    convention: str, rng: np.random.Generator
) -> None:
    from elbowroom.robot.description import TransformSpec

    base = TransformSpec(xyz=(0.1, -0.2, 0.3), rpy=(0.1, 0.2, 0.3))
    tool = TransformSpec(xyz=(0.0, 0.05, 0.1), rpy=(0.3, -0.2, 0.1))
    for _ in range(5):
        rows = random_rows(rng, 6)
        robot = er.Robot.from_dh(
            rows, convention=convention, base=base.model_dump(), tool=tool.model_dump()
        )
        for _ in range(10):
            q = rng.uniform(-2, 2, 6)
            T, M, G = independent(rows, convention, q, base.matrix(), tool.matrix())
            np.testing.assert_allclose(robot.fk(q), T, atol=1e-13)
            np.testing.assert_allclose(robot.mass_matrix(q), M, atol=1e-12)
            np.testing.assert_allclose(robot.gravity(q), G, atol=1e-11)


def test_base_and_tool_compose(robots: dict[str, er.Robot], rng: np.random.Generator) -> None:
    plain = robots["seed7"]
    base = {"xyz": (0.5, 0.0, 0.2), "rpy": (0.0, 0.0, np.pi / 2)}
    tool = {"xyz": (0.0, 0.0, 0.1)}
    moved = er.load_robot("seed7", base=base, tool=tool)
    from elbowroom.robot.description import TransformSpec

    B, Tt = TransformSpec(**base).matrix(), TransformSpec(**tool).matrix()
    for _ in range(10):
        q = plain.random_configuration(rng)
        np.testing.assert_allclose(moved.fk(q), B @ plain.fk(q) @ Tt, atol=1e-14)
        sol = moved.ik(moved.fk(q), arm_angle=moved.arm_angle(q), q0=q)
        assert np.abs(sol.q - q).max() < 1e-8


def test_toml_robot_in_degrees_equals_python_in_radians(tmp_path: Path) -> None:
    text = """
[robot]
name = "two"
convention = "standard"
angles = "deg"
tool = { xyz = [0, 0, 0.05] }

[[robot.joints]]
d = 0.3
a = 0.0
alpha = -90
offset = 10
q_min = -170
q_max = 170
dq_max = 90
mass = 2.0
inertia = [0.02, 0.02, 0.01, 0, 0, 0]
viscous = 0.1

[[robot.joints]]
d = 0.0
a = 0.4
alpha = 0
mass = 1.0
com = [-0.2, 0, 0]
inertia = [[0.001, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]
"""
    path = tmp_path / "two.toml"
    path.write_text(text)
    r_toml = er.load_robot(path)
    r_py = er.Robot.from_dh(
        [
            dict(
                d=0.3,
                a=0.0,
                alpha=-np.pi / 2,
                offset=np.radians(10),
                q_min=-np.radians(170),
                q_max=np.radians(170),
                dq_max=np.radians(90),
                mass=2.0,
                inertia=[0.02, 0.02, 0.01, 0, 0, 0],
                viscous=0.1,
            ),
            dict(d=0.0, a=0.4, alpha=0.0, mass=1.0, com=[-0.2, 0, 0], inertia=[0.001, 0.01, 0.01]),
        ],
        tool={"xyz": (0, 0, 0.05)},
    )
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(r_toml.fk(q), r_py.fk(q), atol=1e-15)
    np.testing.assert_allclose(r_toml.mass_matrix(q), r_py.mass_matrix(q), atol=1e-15)
    np.testing.assert_allclose(r_toml.q_max, r_py.q_max)
    np.testing.assert_allclose(r_toml.dq_max, [np.radians(90), np.inf])
    np.testing.assert_allclose(r_toml.viscous, [0.1, 0.0])
    assert r_toml.name == "two"


def test_toml_builtin_form(tmp_path: Path) -> None:
    path = tmp_path / "b.toml"
    path.write_text('[robot]\nbuiltin = "seed5"\n')
    assert er.load_robot(path).n == 5


def test_row_without_inertial_parameters_is_a_massless_link() -> None:
    robot = er.Robot.from_dh([{"d": 0.1, "a": 0.0, "alpha": 0.0}])
    np.testing.assert_array_equal(robot.mass_matrix([0.3]), [[0.0]])


def test_builtin_table_with_a_dh_key_is_refused() -> None:
    from elbowroom.robot.loader import robot_from_table

    with pytest.raises(er.ModelError, match=r"robot\.joints"):
        robot_from_table({"builtin": "seed7", "joints": 3})
