"""``elbowroom validate`` and ``elbowroom scenarios``: output and exit codes (0 ok, 2 bad input, one line)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from elbowroom import cli


def _run(
    args: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", ["elbowroom", *args])
    code = 0
    try:
        cli.main()
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_validate_a_builtin(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = _run(["validate", "seed"], monkeypatch, capsys)
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 3
    assert lines[0].startswith(
        "seed [A]: ok: seed7, 1 obstacle(s), reference 7 s, run 9 s on mujoco"
    )
    assert "initial clearance 71.1 mm" in lines[0]


def test_validate_with_overrides_and_a_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from elbowroom.scenario import scenario_path

    path = tmp_path / "mine.toml"
    path.write_text(scenario_path("crossing").read_text())
    code, out, err = _run(["validate", str(path), "--set", "sim.plant=ideal"], monkeypatch, capsys)
    assert code == 0, err
    assert out.startswith("mine: ok: seed7") and "on ideal" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["validate", "seed", "--set", "obstacles[0].radius=-0.1"],
            "obstacles[0].radius: must be > 0, got -0.1",
        ),
        (["validate", "seed", "--set", "sim.substep=2"], "sim.substep: unknown key; known:"),
        (["validate", "nosuch"], "unknown scenario 'nosuch'; known:"),
        (["validate", "missing.toml"], "scenario: file not found, got 'missing.toml'"),
        (
            ["validate", "seed", "--set", "initial.pose.xyz=[3,0,0]"],
            "variant 'A': initial.pose: unreachable",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    args: list[str],
    message: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, _, err = _run(args, monkeypatch, capsys)
    assert code == 2
    assert err.startswith(f"elbowroom: error: {message}"), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_scenarios_lists_the_builtins(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = _run(["scenarios"], monkeypatch, capsys)
    assert code == 0
    for name in (
        "seed",
        "crossing",
        "two_obstacles",
        "point_cloud",
        "unavoidable",
        "seed5",
        "iiwa14",
    ):
        assert f"│ {name} " in out, name
    assert "mass-damping variants A, B, C" in out
