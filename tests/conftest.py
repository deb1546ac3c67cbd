"""Shared fixtures: the built-in robots, built once per session."""

from __future__ import annotations

import numpy as np
import pytest

import elbowroom as er

BUILTIN_NAMES = ("seed7", "seed5", "panda", "iiwa14")


@pytest.fixture(scope="session")
def robots() -> dict[str, er.Robot]:
    return {name: er.load_robot(name) for name in BUILTIN_NAMES}


@pytest.fixture(params=BUILTIN_NAMES)
def robot(request: pytest.FixtureRequest, robots: dict[str, er.Robot]) -> er.Robot:
    return robots[request.param]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


#: Test files that run whole scenarios, sweeps, subprocesses or a browser: ``slow``, so that
#: ``pytest -m "not slow"`` is a quick check of everything else (README, Development).
SLOW_FILES = frozenset(
    {
        "test_bag.py",
        "test_bench.py",
        "test_cli_run.py",
        "test_controller.py",
        "test_controller_variants.py",
        "test_disturbance.py",
        "test_examples.py",
        "test_fuzz_scenarios.py",
        "test_interrupts.py",
        "test_kernel_cache.py",
        "test_live_emulator.py",
        "test_neo.py",
        "test_online_reference.py",
        "test_protective.py",
        "test_replay.py",
        "test_report_figures_cli.py",
        "test_report_html.py",
        "test_run_folder_safety.py",
        "test_scenario_run.py",
        "test_scenarios_closed_loop.py",
        "test_seed_fig8.py",
        "test_sweep_generate.py",
        "test_sweep_run.py",
    }
)
#: Single slow tests in otherwise quick files (node id prefixes).
SLOW_TESTS = (
    "tests/test_geometry.py::test_distance_matches_brute_force",
    "tests/test_urdf_validation.py::test_cli_subprocess",
    "tests/test_ik.py::test_closed_form_recovers_pose_and_arm_angle",
    "tests/test_errors.py::test_cli",
    "tests/test_geometry_cylinder.py::test_a_scenario_with_a_cylinder_runs",
    "tests/test_geometry_cylinder.py::test_ray_cast_matches_ray_marching",
    "tests/test_dynamics.py::test_torque_free_motion_conserves_energy",
    "tests/test_live_streams.py::test_goals_every_2_s_for_20_s_with_a_streamed_ball",
)


#: The files that take longest (about 6-30 s each of a 2-core run's test time on the
#: Xeon of benchmarks/README.md, measured with ``--durations=0``), longest first. They
#: are collected first, so that the parallel workers (``--dist loadfile``: a file runs on
#: one worker) start them early and end on short files, not with one worker busy on a
#: long file while the other waits.
LONGEST_FIRST = (
    "test_scenarios_closed_loop.py",
    "test_sweep_run.py",
    "test_geometry.py",
    "test_live_emulator.py",
    "test_protective.py",
    "test_run_folder_safety.py",
    "test_bench.py",
    "test_scenario_run.py",
    "test_report_figures_cli.py",
    "test_online_reference.py",
    "test_cli_run.py",
    "test_disturbance.py",
    "test_live_streams.py",
    "test_examples.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    slow = pytest.mark.slow
    for item in items:
        if item.path.name in SLOW_FILES or item.nodeid.startswith(SLOW_TESTS):
            item.add_marker(slow)
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: order kept within
