"""Run a scenario: every variant simulated, its figures computed, the files written.

:func:`run_scenario` is everything ``elbowroom run`` does except the figures::

    result = run_scenario("seed", "runs/seed", plant="ideal")
    result.metrics["variants"]["A"]["min_distance_m"]
    result.runs["A"].log.q            # (T, n)

Order of work: every variant's setup, controller and plant is built first (so a
bad controller name or an impossible scenario stops the run before anything
is simulated), then the variants run one after the other; ``metrics.json``,
``timeseries.csv`` and ``timeseries.npz`` are rewritten after each, so a run
that fails (or is interrupted) midway keeps what it did. A variant whose loop
raised has its ``error`` set in its metrics; Ctrl-C is re-raised once the files
are written.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from elbowroom.errors import ElbowroomError
from elbowroom.scenario.build import Setup, build_runs
from elbowroom.sim.log import SimLog
from elbowroom.sim.loop import simulate
from elbowroom.sim.metrics import compute_metrics
from elbowroom.sim.output import write_csv, write_metrics, write_npz

if TYPE_CHECKING:
    from elbowroom.control.base import Controller
    from elbowroom.control.config import ControlOptions
    from elbowroom.robot.model import Robot
    from elbowroom.scenario.schema import Scenario
    from elbowroom.trajectory.base import Trajectory

__all__ = [
    "ControllerFactory",
    "RunResult",
    "VariantRun",
    "default_controller_factory",
    "new_run_dir",
    "run_scenario",
]

#: ``factory(name, robot, reference, options) -> Controller``.
ControllerFactory = Callable[[str, "Robot", "Trajectory", "ControlOptions"], "Controller"]


def default_controller_factory(
    name: str, robot: Robot, reference: Trajectory, options: ControlOptions
) -> Controller:
    """The controller registry: ``elbowroom.control.registry.make_controller``."""
    try:
        from elbowroom.control.registry import make_controller
    except ImportError:
        raise ElbowroomError(
            "no controller registry (elbowroom.control.registry) is installed; "
            "pass controller_factory= to run_scenario"
        ) from None
    controller: Controller = make_controller(name, robot, reference, options)
    return controller


@dataclass
class VariantRun:
    """One simulated run: its setup, log and figures."""

    name: str
    setup: Setup
    log: SimLog
    metrics: dict[str, Any]


@dataclass
class RunResult:
    """What :func:`run_scenario` did.

    Attributes:
        scenario: the scenario (with overrides).
        out_dir: the output folder.
        runs: one :class:`VariantRun` per variant (or one named after the scenario), in order.
        metrics: the content of ``metrics.json``.
        files: ``{"metrics": path, "csv": path, "npz": path}``.
    """

    scenario: Scenario
    out_dir: Path
    runs: dict[str, VariantRun] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def errors(self) -> dict[str, str]:
        """Runs that stopped early, and why."""
        return {k: r.log.error for k, r in self.runs.items() if r.log.error}

    @property
    def ok(self) -> bool:
        """Every run reached the scenario's duration."""
        return not self.errors


def new_run_dir(root: str | Path = "runs", name: str = "run") -> Path:
    """A new folder ``root/<name>-YYYYmmdd-HHMMSS[-k]`` (created)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{name}-{stamp}"
    path, k = base, 1
    while path.exists():
        path = Path(f"{base}-{k}")
        k += 1
    path.mkdir(parents=True)
    return path


def _document(scenario: Scenario, plant: str | None, runs: dict[str, VariantRun]) -> dict[str, Any]:
    from elbowroom import __version__

    head: dict[str, Any] = {
        "scenario": scenario.name,
        "source": scenario.source,
        "plant": plant or scenario.sim.plant,
        "elbowroom_version": __version__,
    }
    if not scenario.variants:
        only = next(iter(runs.values()), None)
        return {**head, **(only.metrics if only is not None else {})}
    return {**head, "variants": {k: r.metrics for k, r in runs.items()}}


def run_scenario(
    scenario: Scenario | str | Path,
    out_dir: str | Path,
    plant: str | None = None,
    controller_factory: ControllerFactory = default_controller_factory,
    *,
    overrides: Iterable[str] = (),
    progress: bool | None = None,
) -> RunResult:
    """Simulate every variant of ``scenario`` and write ``out_dir/metrics.json``, ``timeseries.csv``, ``.npz``.

    Args:
        scenario: a :class:`~elbowroom.scenario.Scenario`, or a built-in name or path
            (loaded with ``overrides``).
        out_dir: output folder (created).
        plant: ``"mujoco"`` or ``"ideal"`` instead of the scenario's ``sim.plant``.
        controller_factory: builds the controller of each run (default: the registry).
        progress: progress bar (``None``: on a terminal, for runs of 3 s or more).

    Raises:
        ElbowroomError: an impossible scenario or a bad controller name (before simulating).
    """
    from dataclasses import replace

    from elbowroom.scenario.load import load_scenario
    from elbowroom.scenario.schema import Scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(str(scenario), list(overrides), check=False)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    prepared = []
    for name, setup in build_runs(scenario):
        if progress is not None:
            setup = replace(setup, loop=replace(setup.loop, progress=progress))
        controller = controller_factory(
            setup.controller, setup.robot, setup.reference, setup.control
        )
        prepared.append((name, setup, controller, setup.make_plant(plant)))
    result = RunResult(scenario=scenario, out_dir=out)
    files = {
        "metrics": out / "metrics.json",
        "csv": out / "timeseries.csv",
        "npz": out / "timeseries.npz",
    }
    interrupted = False
    for name, setup, controller, the_plant in prepared:
        log = simulate(
            controller,
            the_plant,
            setup.loop,
            setup.q0,
            setup.dq0,
            reference_duration=setup.reference.duration,
        )
        result.runs[name] = VariantRun(name, setup, log, compute_metrics(log))
        result.metrics = _document(scenario, plant, result.runs)
        logs: Any = log if not scenario.variants else {k: r.log for k, r in result.runs.items()}
        write_metrics(files["metrics"], result.metrics)
        write_csv(files["csv"], logs)
        write_npz(files["npz"], logs)
        if log.error and log.error.startswith("interrupted"):
            interrupted = True
            break
    result.files = files
    if interrupted:
        raise KeyboardInterrupt
    return result
