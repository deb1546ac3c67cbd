"""Scenarios: a TOML file -> validated :class:`Scenario` -> built runs -> a run folder.

- :mod:`~elbowroom.scenario.fields`, :mod:`~elbowroom.scenario.sections`,
  :mod:`~elbowroom.scenario.schema`: the tables as pydantic sections;
- :mod:`~elbowroom.scenario.keys`: key paths in errors, ``--set`` overrides;
- :mod:`~elbowroom.scenario.load`: :func:`load_scenario` (built-in name or file);
- :mod:`~elbowroom.scenario.build`: scenario -> :class:`Setup` (robot, trajectory,
  obstacles, controller options) per variant;
- :mod:`~elbowroom.scenario.run`: :func:`run_scenario`, which simulates every
  variant and writes the run folder ``elbowroom run`` writes.
"""

from elbowroom.scenario.build import Setup, build_runs, build_setup
from elbowroom.scenario.keys import apply_overrides, key_path
from elbowroom.scenario.load import builtin_scenarios, load_scenario, scenario_path
from elbowroom.scenario.run import RunResult, VariantRun, new_run_dir, run_scenario
from elbowroom.scenario.schema import DEFAULT_CONTROLLER, Scenario, parse_scenario
from elbowroom.scenario.sections import ObstacleSpec

__all__ = [
    "DEFAULT_CONTROLLER",
    "ObstacleSpec",
    "RunResult",
    "Scenario",
    "Setup",
    "VariantRun",
    "apply_overrides",
    "build_runs",
    "build_setup",
    "builtin_scenarios",
    "key_path",
    "load_scenario",
    "new_run_dir",
    "parse_scenario",
    "run_scenario",
    "scenario_path",
]
