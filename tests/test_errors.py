"""Bad input: every error is an ElbowroomError that names the field and the value."""

from __future__ import annotations

import copy
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from elbowroom import (
    ElbowroomError,
    InputError,
    ModelError,
    Robot,
    UnknownNameError,
    UnreachableError,
    load_robot,
)

DATA = Path(__file__).parent / "data"
ARM3 = DATA / "arm3.urdf"
BUILTIN_NAMES = ("seed7", "seed5", "panda", "iiwa14")

# The README's example table: two realistic rows, angles in degrees. Row 1 (the
# second) is the one the cases below break.
BASE_TABLE: dict[str, Any] = {
    "name": "my_arm",
    "convention": "standard",
    "angles": "deg",
    "tool": {"xyz": [0.0, 0.0, 0.05]},
    "joints": [
        {
            "d": 0.30,
            "a": 0.0,
            "alpha": -90.0,
            "q_min": -170.0,
            "q_max": 170.0,
            "tau_max": 80.0,
            "mass": 3.0,
            "com": [0.0, 0.02, 0.0],
            "inertia": [0.02, 0.02, 0.01, 0.0, 0.0, 0.0],
        },
        {
            "d": 0.0,
            "a": 0.25,
            "alpha": 0.0,
            "q_min": -120.0,
            "q_max": 120.0,
            "tau_max": 60.0,
            "mass": 2.0,
            "com": [0.1, 0.0, 0.0],
            "inertia": [0.01, 0.02, 0.02, 0.0, 0.0, 0.0],
        },
    ],
}


def _drop(key: str):
    def edit(row: dict[str, Any]) -> None:
        del row[key]

    return edit


def _set(**values: Any):
    def edit(row: dict[str, Any]) -> None:
        row.update(values)

    return edit


# (id, edit of row 1 or None, top-level overrides, field, texts the message must contain)
# The texts include the offending value as the user wrote it.
DH_CASES = [
    ("missing-d", _drop("d"), {}, "robot.joints[1].d", ["missing"]),
    ("negative-mass", _set(mass=-1.5), {}, "robot.joints[1].mass", ["-1.5", ">= 0"]),
    # Not positive definite: the off-diagonal 0.0317 gives a principal moment < 0.
    (
        "inertia-not-pd",
        _set(inertia=[0.02, 0.02, 0.01, 0.0317, 0.0, 0.0]),
        {},
        "robot.joints[1].inertia",
        ["0.0317", "positive definite"],
    ),
    # Principal moments (0.019, 0.021, 0.05): 0.019 + 0.021 < 0.05.
    (
        "inertia-triangle",
        _set(inertia=[0.02, 0.02, 0.05, 0.001, 0.0, 0.0]),
        {},
        "robot.joints[1].inertia",
        ["0.001", "triangle"],
    ),
    (
        "unknown-type",
        _set(type="spherical"),
        {},
        "robot.joints[1].type",
        ["'spherical'", "revolute", "prismatic"],
    ),
    ("unknown-key", _set(mas=1.25), {}, "robot.joints[1].mas", ["1.25", "unknown key"]),
    (
        "q-min-equals-q-max",
        _set(q_min=45.0, q_max=45.0),
        {},
        "robot.joints[1]",
        ["q_min", "q_max", "45.0"],
    ),
    (
        "q-min-above-q-max",
        _set(q_min=120.0, q_max=-120.0),
        {},
        "robot.joints[1]",
        ["q_min", "q_max", "120.0", "-120.0"],
    ),
    ("angles-grad", None, {"angles": "grad"}, "robot.angles", ["'grad'", "rad", "deg"]),
]


def _broken_table(edit, overrides: dict[str, Any]) -> dict[str, Any]:
    table = copy.deepcopy(BASE_TABLE)
    if edit is not None:
        edit(table["joints"][1])
    table.update(overrides)
    return table


def _assert_names(exc: BaseException, field: str, texts: list[str]) -> None:
    message = str(exc)
    assert message.startswith(field), f"message does not start with {field!r}: {message}"
    if isinstance(exc, ModelError):
        assert exc.field == field or exc.field.startswith(field)
    for text in texts:
        assert text in message, f"{text!r} not in message: {message}"


def test_base_table_is_valid(tmp_path):
    table = copy.deepcopy(BASE_TABLE)
    robot = Robot.from_dh(table.pop("joints"), **table)
    assert robot.n == 2
    path = tmp_path / "ok.toml"
    path.write_text(_toml(BASE_TABLE))
    assert load_robot(path).n == 2


# ---------------------------------------------------------- DH from Python
@pytest.mark.parametrize(
    ("edit", "overrides", "field", "texts"), [c[1:] for c in DH_CASES], ids=[c[0] for c in DH_CASES]
)
def test_dh_python(edit, overrides, field, texts):
    table = _broken_table(edit, overrides)
    joints = table.pop("joints")
    with pytest.raises(ModelError) as info:
        Robot.from_dh(joints, **table)
    _assert_names(info.value, field, texts)


def test_dh_python_message_value_not_truncated_away():
    # A longer row than the README's (name, limits, friction): the value must still show.
    table = _broken_table(
        _set(
            name="elbow_pitch_joint",
            dq_max=90.0,
            viscous=0.5,
            coulomb=0.3,
            armature=0.01,
            radius=0.06,
            inertia=[0.02, 0.02, 0.01, 0.0317, 0.0, 0.0],
        ),
        {},
    )
    joints = table.pop("joints")
    with pytest.raises(ModelError) as info:
        Robot.from_dh(joints, **table)
    assert "0.0317" in str(info.value), str(info.value)


# ------------------------------------------------------------ DH from TOML
def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(value)


def _toml(table: dict[str, Any]) -> str:
    lines = ["[robot]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in table.items() if k != "joints"]
    for row in table["joints"]:
        lines += ["", "[[robot.joints]]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in row.items()]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("edit", "overrides", "field", "texts"), [c[1:] for c in DH_CASES], ids=[c[0] for c in DH_CASES]
)
def test_dh_toml(tmp_path, edit, overrides, field, texts):
    path = tmp_path / "arm.toml"
    path.write_text(_toml(_broken_table(edit, overrides)))
    with pytest.raises(ModelError) as info:
        load_robot(str(path))
    if field.startswith("robot.joints"):
        assert info.value.field.startswith("robot.joints[1]")
    _assert_names(info.value, field, texts)


# -------------------------------------------------------------------- URDF
def test_urdf_unknown_ee_frame():
    with pytest.raises(UnknownNameError) as info:
        Robot.from_urdf(ARM3, ee_frame="gripper")
    message = str(info.value)
    assert "ee_frame" in message and "'gripper'" in message
    for frame in ("base_link", "link1", "link4", "tool", "finger_left_link"):
        assert frame in message


@pytest.mark.parametrize(
    "text",
    [
        "<robot name='broken'><link name='a'>",  # truncated XML
        "this is not XML at all",
        # well-formed XML, but not a URDF: the revolute joint has no limits, link b is missing
        "<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
        "<parent link='a'/><child link='b'/></joint></robot>",
    ],
    ids=["truncated", "not-xml", "invalid-urdf"],
)
def test_urdf_does_not_parse(tmp_path, text):
    path = tmp_path / "broken.urdf"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        Robot.from_urdf(path, ee_frame="ee")
    assert info.value.field == "urdf"
    assert str(info.value).startswith("urdf:")
    assert str(path) in str(info.value)
    assert "parse" in str(info.value)


@pytest.mark.parametrize("how", ["Robot.from_urdf", "load_robot"])
def test_urdf_missing_file(tmp_path, how):
    path = tmp_path / "nowhere.urdf"
    with pytest.raises(ModelError) as info:
        if how == "load_robot":
            load_robot(str(path), ee_frame="ee")
        else:
            Robot.from_urdf(path, ee_frame="ee")
    assert info.value.field == "urdf"
    assert str(path) in str(info.value)
    assert "not found" in str(info.value)


@pytest.mark.parametrize(
    "locked", [["finger_left", "finger_middle"], {"finger_middle": 0.01}], ids=["names", "dict"]
)
def test_urdf_unknown_locked_joint(locked):
    with pytest.raises(UnknownNameError) as info:
        Robot.from_urdf(ARM3, ee_frame="tool", locked_joints=locked)
    message = str(info.value)
    assert "'finger_middle'" in message
    for joint in ("joint1", "joint4", "finger_left", "finger_right"):
        assert joint in message
    assert "locked_joints" in message, f"the message does not name the field: {message}"


# ------------------------------------------------------------ call arguments
@pytest.fixture(scope="module")
def panda() -> Robot:
    return load_robot("panda")


METHODS = ["fk", "jacobian", "mass_matrix"]
BAD_Q = [
    ("short", [0.1] * 6, ["expected 7", "[0.1, 0.1, 0.1, 0.1, 0.1, 0.1]"]),
    ("long", [0.2] * 8, ["expected 7", "[0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]"]),
    ("matrix", np.zeros((7, 1)), ["expected 7", "(7,)"]),
    ("nan", [0.0, 0.0, math.nan, 0.0, -1.0, 0.0, 0.0], ["nan", "finite"]),
    ("inf", [0.0, 0.0, 0.0, math.inf, -1.0, 0.0, 0.0], ["inf", "finite"]),
    ("minus-inf", [0.0, -math.inf, 0.0, 0.0, -1.0, 0.0, 0.0], ["-inf", "finite"]),
]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(("q", "texts"), [c[1:] for c in BAD_Q], ids=[c[0] for c in BAD_Q])
def test_bad_q(panda, method, q, texts):
    with pytest.raises(InputError) as info:
        getattr(panda, method)(q)
    assert info.value.field == "q"
    _assert_names(info.value, "q", texts)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("q", [["a"] * 7, "abcdefg", [None] * 7], ids=["strings", "str", "none"])
def test_non_numeric_q(panda, method, q):
    with pytest.raises(InputError) as info:
        getattr(panda, method)(q)
    assert str(info.value).startswith("q:")


def test_point_jacobian_unknown_link(panda):
    with pytest.raises(UnknownNameError) as info:
        panda.point_jacobian(np.zeros(7), "link9", [0.0, 0.0, 0.1])
    message = str(info.value)
    assert "link" in message and "'link9'" in message
    for name in panda.link_names:
        assert name in message


def test_point_jacobian_bad_link_index(panda):
    with pytest.raises(InputError) as info:
        panda.point_jacobian(np.zeros(7), 42, [0.0, 0.0, 0.1])
    _assert_names(info.value, "link", ["42"])


@pytest.mark.parametrize(
    ("point", "texts"),
    [
        ([0.0, 0.1], ["[0.0, 0.1]"]),
        ([0.0, 0.1, 0.2, 0.3], ["[0.0, 0.1, 0.2, 0.3]"]),
        ([0.0, math.nan, 0.1], ["nan"]),
        ([0.0, 0.1, math.inf], ["inf"]),
    ],
    ids=["short", "long", "nan", "inf"],
)
def test_point_jacobian_bad_point(panda, point, texts):
    with pytest.raises(InputError) as info:
        panda.point_jacobian(np.zeros(7), "link3", point)
    _assert_names(info.value, "point", ["3 finite", *texts])


@pytest.mark.parametrize("point", ["abc", ["x", "y", "z"]], ids=["str", "strings"])
def test_point_jacobian_non_numeric_point(panda, point):
    with pytest.raises(InputError) as info:
        panda.point_jacobian(np.zeros(7), "link3", point)
    assert str(info.value).startswith("point:")


def test_arm_angle_not_srs(panda):
    with pytest.raises(ElbowroomError) as info:
        panda.arm_angle(np.zeros(7))
    assert "'panda'" in str(info.value)
    assert "arm angle" in str(info.value)


def test_load_robot_unknown_name():
    with pytest.raises(UnknownNameError) as info:
        load_robot("pandaa")
    message = str(info.value)
    assert "'pandaa'" in message
    for name in BUILTIN_NAMES:
        assert name in message


def test_ik_unreachable_closed_form():
    robot = load_robot("seed7")
    T = robot.fk(np.zeros(7))
    T[:3, 3] = [3.0, 0.0, 0.0]  # reach is about 0.8 m
    with pytest.raises(UnreachableError):
        robot.ik(T, arm_angle=0.0)


def test_ik_unreachable_numerical(panda):
    T = panda.fk(np.zeros(7))
    T[:3, 3] = [3.0, 0.0, 0.0]
    with pytest.raises(UnreachableError) as info:
        panda.ik(T)
    assert "'panda'" in str(info.value)


# --------------------------------------------------------------------- CLI
def test_cli_robots():
    result = subprocess.run(
        [sys.executable, "-m", "elbowroom.cli", "robots"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    for name in BUILTIN_NAMES:
        assert name in result.stdout


def test_cli_error_subprocess():
    """A CLI call with bad input prints one `elbowroom: error:` line and exits 2."""
    result = subprocess.run(
        [sys.executable, "-m", "elbowroom.cli", "robots", "pandaa"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("elbowroom: error: "), result.stderr
    assert "'pandaa'" in lines[0] and "panda" in lines[0]
    assert "Traceback" not in result.stderr + result.stdout


def test_cli_shows_one_robot():
    result = subprocess.run(
        [sys.executable, "-m", "elbowroom.cli", "robots", "panda"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "joint7" in result.stdout and "Gaz" in result.stdout


def test_cli_main_reports_elbowroom_error(monkeypatch, capsys):
    # In-process stand-in until a command exists: a temporary command on the real app.
    from elbowroom import cli

    monkeypatch.setattr(cli.app, "registered_commands", list(cli.app.registered_commands))

    @cli.app.command("fail-for-test")
    def _fail() -> None:
        load_robot("pandaa")

    monkeypatch.setattr(sys, "argv", ["elbowroom", "fail-for-test"])
    with pytest.raises(SystemExit) as info:
        cli.main()
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("elbowroom: error: ")
    assert "'pandaa'" in err[0]
