"""The seeded case generator of ``elbowroom sweep``: determinism, validity, the suites."""

from __future__ import annotations

import tomllib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from elbowroom.errors import InputError, UnknownNameError
from elbowroom.scenario import build_runs, load_scenario, parse_scenario, run_scenario
from elbowroom.scene.proximity import arm_geometry
from elbowroom.sweep.case import Case
from elbowroom.sweep.families import D_SAFE, FAMILIES
from elbowroom.sweep.motions import ROBOTS
from elbowroom.sweep.suites import STANDARD_MIX, SUITES, case_toml, cases, generate


@pytest.fixture(scope="module")
def smoke() -> list[Case]:
    return cases("smoke")


def test_same_seed_same_cases(smoke: list[Case]) -> None:
    again = cases("smoke", n=6)
    assert [c.table for c in again] == [c.table for c in smoke[:6]]
    assert [case_toml(c) for c in again] == [case_toml(c) for c in smoke[:6]]
    assert [c.digest for c in again] == [c.digest for c in smoke[:6]]


def test_case_does_not_depend_on_the_others(smoke: list[Case]) -> None:
    c = smoke[5]
    alone = generate(c.family, c.robot, 5, 0, suite="smoke", short=True)
    assert case_toml(alone) == case_toml(c)


def test_other_seed_other_cases(smoke: list[Case]) -> None:
    other = cases("smoke", n=4, seed=1)
    for a, b in zip(other, smoke[:4], strict=True):
        assert (a.family, a.robot) == (b.family, b.robot)
        assert a.digest != b.digest


def test_smoke_covers_every_family_and_robot(smoke: list[Case]) -> None:
    assert len(smoke) <= 30
    assert {c.family for c in smoke} == set(FAMILIES)
    assert {c.robot for c in smoke} == set(ROBOTS)
    assert len({c.id for c in smoke}) == len(smoke)
    for c in smoke:
        assert c.label == ("unavoidable" if c.family == "unavoidable" else "avoidable")
        assert c.table["name"] == c.id
        assert "variants" not in c.table
        assert c.params["suite"] == "smoke"


def test_smoke_cases_validate_and_round_trip(smoke: list[Case], tmp_path: Path) -> None:
    for c in smoke:
        scenario = parse_scenario(c.table)
        runs = build_runs(scenario)
        assert len(runs) == 1
        text = case_toml(c)
        assert text.startswith(f"# elbowroom sweep case {c.id}: suite smoke, seed 0")
        assert c.label in text.splitlines()[0]
        assert tomllib.loads(text) == c.table
        path = tmp_path / f"{c.id}.toml"
        path.write_text(text)
        loaded = load_scenario(path)
        assert loaded.model_dump() == scenario.model_dump()


def test_obstacles_start_clear(smoke: list[Case]) -> None:
    for c in smoke:
        ((_, setup),) = build_runs(parse_scenario(c.table))
        geo = arm_geometry(setup.robot)
        d = min(p.distance for p in geo.proximity(setup.q0, setup.obstacles, 0.0))
        assert d >= D_SAFE, c.id
        assert setup.robot.within_limits(setup.q0)


def test_sensed_cases_have_a_camera(smoke: list[Case]) -> None:
    for c in smoke:
        has = "sensor" in c.table
        assert has == (c.family == "sensed"), c.id
        if has:
            assert 0.0 <= c.table["sensor"]["latency"] <= 0.15


def test_unavoidable_ball_leaves_in_time(smoke: list[Case]) -> None:
    for c in smoke:
        if c.family != "unavoidable":
            continue
        (motion,) = [o["motion"] for o in c.table["obstacles"]]
        assert motion["kind"] == "waypoints"
        assert motion["times"][-1] < c.table["sim"]["duration"] - 1.0
        assert c.table["trajectory"][0]["duration"] < motion["times"][-1]


def test_short_runs_finish(smoke: list[Case], tmp_path: Path) -> None:
    picked = [c for c in smoke if c.robot in ("panda", "seed5")][::3][:3]
    for c in picked:
        path = tmp_path / f"{c.id}.toml"
        path.write_text(case_toml(c))
        scenario = load_scenario(path, ["sim.plant=ideal", "sim.duration=1.0"])
        result = run_scenario(scenario, tmp_path / c.id, figures=False)
        assert result.ok, (c.id, result.errors)
        assert result.metrics["outcome"] != "error"
        assert np.isfinite(result.metrics["min_distance_m"])


def test_standard_mix() -> None:
    slots = SUITES["standard"].slots
    assert len(slots) == 300 == sum(sum(v) for v in STANDARD_MIX.values())
    count = Counter(f for f, _ in slots)
    assert count == {f: sum(v) for f, v in STANDARD_MIX.items()}
    assert {f for f, _ in slots[:30]} == set(FAMILIES)
    assert {r for _, r in slots[:30]} == set(ROBOTS)


def test_bad_suite_family_and_n() -> None:
    with pytest.raises(UnknownNameError, match="suite"):
        cases("nope")
    with pytest.raises(UnknownNameError, match="family"):
        generate("nope", "seed7", 0)
    with pytest.raises(InputError, match="--n"):
        cases("smoke", n=0)
