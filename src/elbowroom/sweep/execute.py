"""Running a sweep: every (case, controller) pair simulated, each row stored as it finishes.

:func:`run_sweep` builds the suite's cases, drops the pairs already stored (with
``resume``) and hands each remaining pair to :func:`run_one` as one task:

- ``backend="pool"`` (default): a local :class:`~concurrent.futures.ProcessPoolExecutor`
  of ``workers`` processes (one core each; ``workers=1`` runs in this process);
- ``backend="ray"``: each task a Ray remote function, on a local Ray instance
  (``ray.init()``) or, with ``ray_address``, on an existing cluster whose nodes
  have elbowroom installed.

The parent process alone writes the results file, one transaction per finished
run. A task is a pure function of its case and controller (the simulation is
seeded by the case's ``sim.seed``), so a seed gives the same stored metrics on
any backend and any number of workers, wall times excepted. An exception inside
a run becomes a stored row with outcome ``error`` and its message.
"""

from __future__ import annotations

import importlib
import json
import os
import socket
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from elbowroom.errors import InputError, MissingExtraError, UnknownNameError
from elbowroom.sweep.case import Case
from elbowroom.sweep.controllers import SweepController, available_controllers, succeeded
from elbowroom.sweep.store import METRIC_COLUMNS, ResultStore

__all__ = ["BACKENDS", "SweepResult", "load_cases", "run_one", "run_sweep"]

#: The ways of running the tasks.
BACKENDS = ("pool", "ray")
#: Seconds to wait for a Ray address to accept a connection.
PROBE_TIMEOUT = 5.0

Task = tuple[Case, SweepController]


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        path: the results file.
        total: (case, controller) pairs of the sweep.
        ran: pairs run by this call; ``skipped``: already stored (``resume``).
        missing: controllers that could not run here, and why.
        wall_s: wall time of this call [s].
    """

    path: Path
    total: int
    ran: int
    skipped: int
    backend: str
    workers: int
    missing: dict[str, str] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def rate(self) -> float:
        """Runs per second of wall time."""
        return self.ran / self.wall_s if self.wall_s > 0 else 0.0


def load_cases(suite: str, n: int | None, seed: int) -> list[Case]:
    """The generator's cases of ``suite`` (:func:`elbowroom.sweep.suites.cases`).

    Raises:
        InputError: ``n`` below 1.
        UnknownNameError: an unknown suite.
    """
    if n is not None and n < 1:
        raise InputError("--n", n, "must be >= 1")
    try:
        suites = importlib.import_module("elbowroom.sweep.suites")
    except ModuleNotFoundError as exc:
        if exc.name != "elbowroom.sweep.suites":
            raise
        raise InputError(
            "suite", suite, "needs the case generator (elbowroom.sweep.suites)"
        ) from None
    if suite not in suites.SUITES:
        raise UnknownNameError("suite", suite, suites.SUITES)
    return list(suites.cases(suite, n=n, seed=seed))


def case_table(case: Case, controller: SweepController) -> dict[str, Any]:
    """The scenario table ``controller`` runs: the case's with the controller's overrides."""
    from elbowroom.scenario.keys import apply_overrides

    return apply_overrides(case.table, controller.overrides)


def run_one(case: Case, controller: SweepController) -> dict[str, Any]:
    """Simulate one (case, controller) pair in a temporary folder: its results row."""
    row = _head(case, controller)
    try:
        from elbowroom.scenario.run import run_scenario
        from elbowroom.scenario.schema import parse_scenario

        scenario = parse_scenario(case_table(case, controller), source=f"sweep:{case.id}")
        with tempfile.TemporaryDirectory(prefix="elbowroom-sweep-") as tmp:
            result = run_scenario(scenario, tmp, figures=False, progress=False)
        if len(result.runs) != 1:
            raise InputError("variants", len(result.runs), "a sweep case has no variants")
        metrics = dict(next(iter(result.runs.values())).metrics)
    except Exception as exc:  # a failed run is a result, not a crash of the sweep
        message = f"{type(exc).__name__}: {exc}"
        metrics = {"outcome": "error", "error": message}
    row.update({k: metrics.get(k) for k in METRIC_COLUMNS})
    row["outcome"] = str(metrics.get("outcome") or "error")
    row["error"] = metrics.get("error")
    row["success"] = succeeded(case.label, metrics)
    row["metrics_json"] = json.dumps(metrics, sort_keys=True)
    return row


def _error_row(task: Task, exc: BaseException) -> dict[str, Any]:
    case, controller = task
    message = f"{type(exc).__name__}: {exc}"
    metrics = {"outcome": "error", "error": message}
    return {
        **_head(case, controller),
        "outcome": "error",
        "success": False,
        "error": message,
        "metrics_json": json.dumps(metrics, sort_keys=True),
    }


def _head(case: Case, controller: SweepController) -> dict[str, Any]:
    """The columns that name a row: the case, its family, robot and label, the controller."""
    return {
        "case_id": case.id,
        "controller": controller.name,
        "family": case.family,
        "robot": case.robot,
        "label": case.label,
        "digest": case.digest,
    }


def _pool(tasks: Sequence[Task], workers: int) -> Iterator[dict[str, Any]]:
    if workers == 1:
        for case, controller in tasks:
            yield run_one(case, controller)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = multiprocessing.get_context("spawn")  # no inherited threads, locks or caches
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        futures = {pool.submit(run_one, *task): task for task in tasks}
        for future in as_completed(futures):
            try:
                yield future.result()
            except Exception as exc:  # the worker process itself failed
                yield _error_row(futures[future], exc)
    finally:  # on Ctrl-C: the runs not started are dropped, those running finish
        pool.shutdown(wait=True, cancel_futures=True)


def _probe(address: str) -> None:
    """Refuse a Ray address that does not accept a connection (before ``ray.init`` waits)."""
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise InputError("--ray-address", address, "expected host:port or ray://host:port")
    try:
        with socket.create_connection((host, int(port)), timeout=PROBE_TIMEOUT):
            pass
    except OSError as exc:
        raise InputError(
            "--ray-address", address, f"does not answer ({exc.strerror or exc})"
        ) from None


def _ray_module() -> Any:
    try:
        import ray
    except ImportError:
        raise MissingExtraError("ray", "cluster") from None
    return ray


def _ray(
    tasks: Sequence[Task], workers: int | None, address: str | None
) -> Iterator[dict[str, Any]]:
    ray = _ray_module()
    started = not ray.is_initialized()
    if started:
        if address is not None:
            _probe(address)
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is None and workers is not None:
            options["num_cpus"] = workers
        try:
            ray.init(address=address, **options)
        except Exception as exc:
            raise InputError(
                "--ray-address", address or "local", f"Ray did not start ({exc})"
            ) from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_one)
        pending = {remote.remote(*task): task for task in tasks}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                task = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:
                    yield _error_row(task, exc)
    finally:
        if started:
            ray.shutdown()


def _progress_bar(total: int, cases: int, controllers: int) -> Any:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class RateColumn(ProgressColumn):
        def render(self, task: Any) -> Text:  # runs of this call over its wall time
            done, elapsed = task.completed - task.fields["first"], task.elapsed
            return Text(f"{done / elapsed:.2f} runs/s" if done and elapsed else "- runs/s")

    bar = Progress(
        TextColumn("[bold]sweep[/]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("runs, {task.fields[cases]}/" + f"{cases} cases"),
        RateColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=False,
    )
    return bar


def run_sweep(
    suite: str,
    n: int | None,
    seed: int,
    out: str | Path,
    workers: int | None = None,
    backend: str = "pool",
    ray_address: str | None = None,
    resume: bool = False,
    controllers: Sequence[str] | None = None,
    progress: bool = True,
    *,
    case_list: Sequence[Case] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> SweepResult:
    """Run every controller on every case of ``suite`` and store the rows in ``out``.

    Args:
        suite, n, seed: the generator's suite, its size (``None``: the suite's) and seed.
        out: the sweep folder (``out/results.sqlite``).
        workers: processes (pool) or CPUs (local Ray); default: every core.
        backend: ``"pool"`` or ``"ray"`` (``ray_address`` implies Ray).
        resume: continue the results in ``out``, skipping pairs already stored.
        controllers: names of :data:`~elbowroom.sweep.controllers.SWEEP_CONTROLLERS`
            (default: all); those that cannot run here are recorded as missing.
        progress: a progress bar on stderr.
        case_list: these cases instead of the generator's (named ``suite``).
        on_row: called with each stored row (after it is written).

    Raises:
        InputError: bad arguments, an ``out`` holding other results, Ray unreachable.
        UnknownNameError: an unknown suite or controller.
        MissingExtraError: the Ray backend without ray installed.
    """
    if ray_address is not None:
        backend = "ray"
    if backend not in BACKENDS:
        raise UnknownNameError("backend", backend, BACKENDS)
    if workers is not None and workers < 1:
        raise InputError("--workers", workers, "must be >= 1")
    if n is not None and n < 1:
        raise InputError("--n", n, "must be >= 1")
    runnable, missing = available_controllers(controllers)
    if backend == "ray":
        _ray_module()  # before anything is written
        if ray_address is not None:
            _probe(ray_address)
    ResultStore.check(out, resume=resume, suite=suite, n=n, seed=seed)
    cases = list(case_list) if case_list is not None else load_cases(suite, n, seed)
    opener = ResultStore.resume if resume else ResultStore.create
    store = opener(out, suite=suite, n=n, seed=seed, missing=missing)
    start = time.perf_counter()
    try:
        done = store.done()
        stored = store.digests()
        for c in cases:
            if stored.get(c.id, c.digest) != c.digest:
                raise InputError(
                    "results",
                    str(store.path),
                    f"stores case {c.id} with digest {stored[c.id]}, but it is generated as "
                    f"{c.digest} now (another generator version); choose another --out",
                )
        tasks = [(c, k) for c in cases for k in runnable if (c.id, k.name) not in done]
        total = len(cases) * len(runnable)
        count = workers or len(os.sched_getaffinity(0)) or 1
        remaining = {c.id: sum((c.id, k.name) not in done for k in runnable) for c in cases}
        finished_cases = sum(v == 0 for v in remaining.values())
        results = (
            _pool(tasks, min(count, len(tasks)) or 1)
            if backend == "pool"
            else _ray(tasks, workers, ray_address)
        )
        bar = _progress_bar(total, len(cases), len(runnable)) if progress else None
        if bar is not None:
            bar.start()
            job = bar.add_task(
                "sweep",
                total=total,
                completed=total - len(tasks),
                cases=finished_cases,
                first=total - len(tasks),
            )
        try:
            for row in results:
                store.write(row)
                remaining[row["case_id"]] -= 1
                finished_cases += remaining[row["case_id"]] == 0
                if bar is not None:
                    bar.update(job, advance=1, cases=finished_cases)
                if on_row is not None:
                    on_row(row)
        finally:
            if bar is not None:
                bar.stop()
    finally:
        store.close()
    return SweepResult(
        path=store.path,
        total=total,
        ran=len(tasks),
        skipped=total - len(tasks),
        backend=backend,
        workers=count,
        missing=missing,
        wall_s=time.perf_counter() - start,
    )
