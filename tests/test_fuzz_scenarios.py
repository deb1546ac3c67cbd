"""Hostile scenario files: every mutant of a shipped scenario validates (and a short run of
it ends with finite torques) or raises one ElbowroomError, one line, naming a key path.

Mutants replace a random leaf with a hostile value, delete a key or duplicate a list
entry; they are validated in-process. ``tools``-free: ``python tests/test_fuzz_scenarios.py
N`` counts accepted / rejected / other over N mutants.
"""

from __future__ import annotations

import copy
import random
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from elbowroom.errors import ElbowroomError
from elbowroom.scenario.build import build_runs
from elbowroom.scenario.load import load_scenario
from elbowroom.scenario.schema import parse_scenario
from elbowroom.scenarios import builtin_scenarios, scenario_path

hypothesis = pytest.importorskip("hypothesis")
import tomllib  # noqa: E402

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

NAMES = sorted(builtin_scenarios())
DOCS = {n: tomllib.loads(scenario_path(n).read_text()) | {"name": n} for n in NAMES}


def _deep(depth: int) -> Any:
    out: Any = 1.0
    for _ in range(depth):
        out = [out]
    return out


HOSTILE: list[Any] = [
    float("nan"),
    float("inf"),
    -float("inf"),
    -1,
    0,
    0.0,
    1e-320,
    1e308,
    -1e308,
    "7",
    True,
    False,
    [],
    {},
    _deep(40),
    "x" * 100_000,
    {"shape": "sphere"},
    [1e308, 0.0, 0.0],
    ["a", "b", "c"],
    2**70,
    1e-9,
    1e9,
]

#: A key path in an error message: ``sim.duration``, ``obstacles[0].center``, ``robot``...
KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])*)*")


def _leaves(node: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [path] if path else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _leaves(v, (*path, i))
    return out


def mutate(doc: dict[str, Any], rng: random.Random) -> dict[str, Any]:
    """``doc`` with one random key replaced by a hostile value, deleted or duplicated."""
    out = copy.deepcopy(doc)
    path = rng.choice(_leaves(out))
    parent: Any = out
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    action = rng.random()
    if action < 0.75:
        parent[last] = copy.deepcopy(rng.choice(HOSTILE))
    elif action < 0.9:
        if isinstance(parent, dict):
            del parent[last]
        else:
            parent.pop(last)
    elif isinstance(parent, list):
        parent.append(copy.deepcopy(parent[last]))
    else:
        parent[f"{last}_copy"] = copy.deepcopy(parent[last])
    return out


def short(raw: dict[str, Any]) -> dict[str, Any]:
    """``raw`` for a short run: 0.05 s on the ideal plant, no variants beyond the first."""
    out = copy.deepcopy(raw)
    sim = out.get("sim")
    if isinstance(sim, dict):
        sim["duration"] = 0.05
        sim["plant"] = "ideal"
        sim.pop("integrator", None)
    return out


def check(raw: dict[str, Any], run_dir: Path | None = None) -> str:
    """``"accepted"`` or ``"rejected"``; any other exception propagates."""
    t0 = time.perf_counter()
    try:
        scenario = parse_scenario(raw, source="fuzz")
        build_runs(scenario)
    except ElbowroomError as exc:
        text = str(exc)
        assert "\n" not in text, text
        assert KEY.search(text), text
        return "rejected"
    assert time.perf_counter() - t0 < 5.0
    if run_dir is not None:
        from elbowroom.scenario.run import run_scenario

        try:
            scenario = parse_scenario(short(raw), source="fuzz")
            result = run_scenario(scenario, run_dir, plant="ideal", figures=False)
        except ElbowroomError as exc:  # e.g. the short override itself is refused
            assert "\n" not in str(exc)
            return "rejected"
        for run in result.runs.values():
            tau = run.log.tau[np.all(np.isfinite(run.log.q), axis=1)]
            assert np.all(np.isfinite(tau)), run.name
    return "accepted"


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(NAMES), st.randoms(use_true_random=False))
def test_mutants_validate_or_fail_on_one_line(name: str, rng: random.Random) -> None:
    check(mutate(DOCS[name], rng))


@settings(max_examples=4, deadline=None)
@given(st.sampled_from(["seed", "crossing", "two_obstacles"]), st.randoms(use_true_random=False))
def test_accepted_mutants_run_with_finite_torques(
    tmp_path_factory: pytest.TempPathFactory, name: str, rng: random.Random
) -> None:
    check(mutate(DOCS[name], rng), tmp_path_factory.mktemp("fuzz"))


NAMED = [
    ("seed", ["sim.duration=1e9"], "sim.duration"),
    ("seed", ["control.period=1e-9"], "control.period"),
    ("seed", ["sim.timestep=1e-12"], "sim.timestep"),
    ("camera_latency", ["sensor.rate_hz=1e308"], "sensor.rate_hz"),
    ("camera_latency", ["sensor.rate_hz=5000"], "sensor.rate_hz"),
    ("seed", ["avoidance.M_N=1e-320"], "avoidance.M_N"),
    ("seed", ["avoidance.M_N=1e-9"], "avoidance.M_N"),
    ("seed", ['sim.duration="7"'], "sim.duration"),
    ("seed", ['trajectory[0].duration="7"'], "trajectory[0].duration"),
    ("seed", ["trajectory[0].duration=true"], "trajectory[0].duration"),
    ("seed", ["trajectory[0].duration=1e-320"], "trajectory[0].duration"),
    ("seed", ["obstacles[0].center=[1e308, 0, 0]"], "obstacles[0].center"),
    ("seed", ['control.controller="nope"'], "control.controller"),
    ("seed", ['robot.builtin="pandaa"'], "robot.builtin"),
    ("seed", ["sim.payload={mass=1e308}"], "sim.payload.mass"),
    ("seed", ["sim.payload={mass=1.0, inertia=[1.0, 0.01, 0.01]}"], "sim.payload.inertia"),
    ("seed", ['control.controller="velocity"', "control.gains.kp=2000"], "control.gains.kp"),
    ("seed5", ["robot.joints[0].mass=1e308"], "robot.joints[0].mass"),
    ("seed5", ["robot.joints[0].com=[nan, 0, 0]"], "robot.joints[0].com"),
    ("seed5", ["robot.joints[0].viscous=inf"], "robot.joints[0].viscous"),
    ("seed5", ["robot.gravity=[0, 0, nan]"], "robot.gravity"),
    ("seed5", ['robot.joints[0].d="0.3"'], "robot.joints[0].d"),
    ("seed", ["initial.arm_angle=[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]"], "--set"),
]


@pytest.mark.parametrize(("name", "overrides", "key"), NAMED)
def test_named_examples_name_their_key(name: str, overrides: list[str], key: str) -> None:
    with pytest.raises(ElbowroomError) as info:
        load_scenario(name, overrides)
    text = str(info.value)
    assert "\n" not in text
    assert key in text, text


@pytest.mark.parametrize(
    "overrides", [['control.controller="velocity"'], ["avoidance.M_N=1e-6"], ["sim.timestep=1e-6"]]
)
def test_legitimate_values_validate(overrides: list[str]) -> None:
    load_scenario("seed", overrides)


def test_file_level_hostility(tmp_path: Path) -> None:
    text = scenario_path("seed").read_text()
    cases = {
        "latin1.toml": text.encode() + b"\n# caf\xe9\n",
        "deep.toml": text.encode() + b"\nx = " + b"[" * 5000 + b"]" * 5000 + b"\n",
        "deep_table.toml": text.encode() + b"\nx = " + b"{a = " * 3000 + b"1" + b"}" * 3000,
        "truncated.toml": text.encode() + b"\n[[obstacles",
    }
    for fname, data in cases.items():
        path = tmp_path / fname
        path.write_bytes(data)
        with pytest.raises(ElbowroomError) as info:
            load_scenario(path)
        assert "\n" not in str(info.value)
        assert fname in str(info.value)
    assert "byte offset" in _message(tmp_path / "latin1.toml")


def _message(path: Path) -> str:
    try:
        load_scenario(path)
    except ElbowroomError as exc:
        return str(exc)
    return ""


def test_plan_joint_refuses_close_knots() -> None:
    from elbowroom.errors import InputError
    from elbowroom.trajectory.joint import check_times

    with pytest.raises(InputError, match="times"):
        check_times([0.0, 1e-300, 1.0], 3)


def _count(n: int) -> None:  # offline: python tests/test_fuzz_scenarios.py 2000
    """Validate ``n`` mutants; run each accepted one short (0.05 s, ideal plant), as the
    tests do; print the counts, the slowest validate and the slowest run."""
    import tempfile

    counts = {"accepted": 0, "rejected": 0, "other": 0}
    rng = random.Random(16)
    worst = {"validate": 0.0, "run": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            raw = mutate(DOCS[NAMES[i % len(NAMES)]], rng)
            t0 = time.perf_counter()
            try:
                outcome = check(raw)
                worst["validate"] = max(worst["validate"], time.perf_counter() - t0)
                if outcome == "accepted":
                    t0 = time.perf_counter()
                    outcome = check(raw, Path(tmp) / f"m{i}")
                    worst["run"] = max(worst["run"], time.perf_counter() - t0)
                counts[outcome] += 1
            except Exception as exc:
                counts["other"] += 1
                spent = time.perf_counter() - t0
                print(
                    f"mutant {i} of {NAMES[i % len(NAMES)]} ({spent:.2f} s):",
                    type(exc).__name__,
                    str(exc)[:200],
                )
    print(
        counts,
        f"slowest validate {worst['validate']:.2f} s, slowest short run {worst['run']:.2f} s",
    )


if __name__ == "__main__":
    _count(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)


def _cli(args: list[str], monkeypatch: pytest.MonkeyPatch, capsys: Any) -> tuple[int, str, str]:
    from elbowroom import cli

    monkeypatch.setattr(sys, "argv", ["elbowroom", *args])
    with pytest.raises(SystemExit) as info:
        cli.main()
    out = capsys.readouterr()
    return int(info.value.code or 0), out.out, out.err


@pytest.mark.parametrize(("name", "overrides", "key"), NAMED)
def test_named_examples_from_the_command_line(
    name: str, overrides: list[str], key: str, monkeypatch: pytest.MonkeyPatch, capsys: Any
) -> None:
    """The same examples through ``elbowroom validate`` and ``elbowroom run``: exit 2, one
    line on stderr naming the key, nothing on stdout, no run folder written."""
    sets = [a for o in overrides for a in ("--set", o)]
    code, out, err = _cli(["validate", name, *sets], monkeypatch, capsys)
    assert code == 2 and out == "", (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("elbowroom: error: ") and key in lines[0], err
    monkeypatch.chdir(Path(str(pytest.importorskip("tempfile").mkdtemp())))
    code, out, err = _cli(["run", name, *sets, "--no-figures"], monkeypatch, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and key in err, (code, err)
    assert not Path("runs").exists() or not any(Path("runs").iterdir())
