"""The ``elbowroom`` command line: a thin layer over the library.

Every :class:`~elbowroom.errors.ElbowroomError` is printed as one line on
stderr and the command exits with status 2.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import typer
from rich.console import Console

from elbowroom.errors import ElbowroomError
from elbowroom.live.command import live as live_command
from elbowroom.report.units import RUN_TABLE_ROWS, table_cell
from elbowroom.scenarios import builtin_scenarios
from elbowroom.sim.plants import PLANTS
from elbowroom.sweep.commands import sweep_app

if TYPE_CHECKING:
    from elbowroom.robot.model import Robot
    from elbowroom.scenario.run import RunResult

app = typer.Typer(
    name="elbowroom",
    help="Dynamic obstacle avoidance and trajectory planning for redundant robot arms.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # click's plain help: flags without a "<bool>" value
)
app.add_typer(sweep_app, name="sweep")
app.command("live")(live_command)


def _print_version(value: bool) -> None:
    if value:
        from elbowroom.version import __version__

        print(f"elbowroom {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Dynamic obstacle avoidance and trajectory planning for redundant robot arms."""


def reach(robot: Robot, samples: int = 2000, seed: int = 0) -> float:
    """Largest distance [m] from the shoulder to the end effector over random configurations.

    The shoulder is joint 2's origin (DH frame 1 in the standard convention, frame 2
    in the modified one).
    """
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    origin = robot.link_pose(q, 1)[:3, 3] if robot.convention == "standard" else None
    best = 0.0
    for _ in range(samples):
        q = robot.random_configuration(rng)
        o = origin if origin is not None else robot.link_pose(q, min(2, robot.n))[:3, 3]
        best = max(best, float(np.linalg.norm(robot.fk(q)[:3, 3] - o)))
    return best


@app.command()
def robots(
    robot: str = typer.Argument(
        None, help="Show one robot in detail: a built-in name, a .toml file or a .urdf file."
    ),
    ee_frame: str = typer.Option(None, "--ee-frame", help="End-effector frame of a URDF."),
) -> None:
    """List the built-in robots: joints, task space, reach and the source of their parameters."""
    from rich.table import Table

    from elbowroom.robot.library import BUILTINS

    # Piped output (no terminal to size against) gets room for the whole table.
    console = Console() if sys.stdout.isatty() else Console(width=140)
    if robot is not None:
        from elbowroom.robot.loader import load_robot

        options = {"ee_frame": ee_frame} if ee_frame else {}
        _show_robot(console, load_robot(robot, **options))
        return
    table = Table(title="built-in robots")
    for col in (
        "name",
        "joints",
        "task",
        "redundancy",
        "reach [m]",
        "arm angle",
        "description",
        "parameters from",
    ):
        table.add_column(col, overflow="fold")
    for entry in BUILTINS.values():
        r = entry.factory()
        table.add_row(
            entry.name,
            str(r.n),
            f"{r.task} ({r.m})",
            str(r.n - r.m),
            f"{reach(r):.3f}",
            "yes" if r.srs is not None else "no",
            entry.summary,
            entry.source,
        )
    console.print(table)


def _show_robot(console: Console, robot: Robot) -> None:
    """Joint table, masses, capsules and home pose of one robot."""
    from rich.table import Table

    def fmt(x: float, scale: float = 1.0) -> str:
        return "-" if not np.isfinite(x) else f"{x * scale:.4g}"

    table = Table(
        title=f"{robot.name}: {robot.n} joints, {robot.convention} model, "
        f"{robot.task} task (m = {robot.m})"
    )
    for col in ("joint", "range", "dq max", "tau max", "mass", "armature", "F_v / F_c"):
        table.add_column(col, no_wrap=True)
    for i, name in enumerate(robot.joint_names):
        j = robot.model.getJointId(name)
        revolute = robot.model.joints[j].shortname().startswith("JointModelR")
        unit, u = (180.0 / np.pi, "deg") if revolute else (1.0, "m")
        table.add_row(
            name,
            f"{fmt(robot.q_min[i], unit)} .. {fmt(robot.q_max[i], unit)} {u}",
            f"{fmt(robot.dq_max[i], unit)} {u}/s",
            f"{fmt(robot.tau_max[i])} N m",
            f"{robot.model.inertias[j].mass:.4g} kg",
            f"{robot.armature[i]:.3g}",
            f"{robot.viscous[i]:.3g} / {robot.coulomb[i]:.3g}",
        )
    console.print(table)
    q0 = np.clip(np.zeros(robot.n), robot.q_min, robot.q_max)
    p = robot.fk(q0)[:3, 3]
    console.print(
        f"end effector at q = {np.round(q0, 3).tolist()}: {np.round(p, 4).tolist()} m; "
        f"reach {reach(robot):.3f} m"
    )
    radii = sorted({round(c.radius, 4) for c in robot.capsules})
    console.print(
        f"{len(robot.capsules)} capsules, radii {radii} m; "
        f"arm angle: {'yes' if robot.srs is not None else 'no'}"
    )
    _capsule_table(console, robot)
    if robot.source:
        console.print(f"parameters from: {robot.source}")


def _capsule_table(console: Console, robot: Robot) -> None:
    """Each link's capsules: ends a, b in the link frame [m], radius, source and slack."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=f"{robot.name}: collision capsules (ends in the link frame)")
    for col in ("link", "a [m]", "b [m]", "radius [mm]", "source", "slack [mm]"):
        table.add_column(escape(col), overflow="fold")
    shown = set()
    for c in robot.capsules:
        frame = robot.model.frames[robot.link_frame_ids[c.link]].placement
        a, b = frame.actInv(np.asarray(c.a)), frame.actInv(np.asarray(c.b))
        shown.add(c.link)
        table.add_row(
            robot.link_names[c.link],
            str(np.round(a, 4).tolist()),
            str(np.round(b, 4).tolist()),
            f"{c.radius * 1e3:.1f}",
            escape(c.source or "-"),
            "-" if c.slack is None else f"{c.slack * 1e3:.1f}",
        )
    for k, name in enumerate(robot.link_names):
        if k not in shown:
            table.add_row(name, "-", "-", "-", "no capsule", "-")
    console.print(table)


@app.command()
def validate(
    scenario: str = typer.Argument(..., help="A built-in scenario name or a .toml file."),
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set", help="Override a key before validation: key.path=value (repeatable)."
        ),
    ] = None,
) -> None:
    """Check a scenario file: keys, values, and that every variant can be built and started."""
    from elbowroom.scenario import load_scenario
    from elbowroom.scenario.build import build_runs
    from elbowroom.scene.proximity import arm_geometry

    sc = load_scenario(scenario, set_ or [])
    console = Console() if sys.stdout.isatty() else Console(width=140)
    for name, setup in build_runs(sc):
        clearance = (
            min(
                p.distance
                for p in arm_geometry(setup.robot).proximity(setup.q0, setup.obstacles, 0.0)
            )
            if setup.obstacles
            else float("inf")
        )
        gap = f"{clearance * 1e3:.1f} mm" if np.isfinite(clearance) else "no obstacles"
        label = f"{sc.name} [{name}]" if sc.variants else sc.name
        console.print(
            f"{label}: ok: {setup.robot.name}, {len(setup.obstacles)} obstacle(s), "
            f"reference {setup.reference.duration:.3g} s, run {setup.loop.duration:.3g} s on "
            f"{setup.plant}, controller {setup.controller!r}, initial clearance {gap}",
            markup=False,
            highlight=False,
        )


@app.command()
def scenarios() -> None:
    """List the built-in scenarios, one line each."""
    from rich.table import Table

    from elbowroom.scenario import builtin_scenarios

    console = Console() if sys.stdout.isatty() else Console(width=140)
    table = Table(title="built-in scenarios")
    table.add_column("name", no_wrap=True)
    table.add_column("description", overflow="fold")
    for name, summary in builtin_scenarios().items():
        table.add_row(name, summary)
    console.print(table)


@app.command()
def run(
    scenario: str = typer.Argument(
        "seed", help=f"A built-in scenario ({', '.join(builtin_scenarios())}) or a .toml file."
    ),
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default: a new one under ./runs/).")
    ] = None,
    plant: Annotated[
        str | None,
        typer.Option("--plant", help=f"{', '.join(PLANTS)} (default: the scenario's)."),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a key: key.path=value (repeatable)."),
    ] = None,
    figures: Annotated[
        bool, typer.Option(help="Write the PNG figures, replay.html and report.html.")
    ] = True,
    csv: Annotated[
        bool, typer.Option("--csv", help="Also write timeseries.csv (the .npz is always written).")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace an earlier run in --out.")
    ] = False,
    bag: Annotated[
        Path | None, typer.Option("--bag", help="Also write a ROS 2 bag (MCAP) to this folder.")
    ] = None,
) -> None:
    """Simulate a scenario (default: the seed's experiment) and write its results.

    Metrics, time series, the seed's Fig. 5-8, a 3D replay and a report go to --out.
    Ctrl-C stops the run: every file left in --out is complete, and metrics.json says
    the run is partial.
    """
    from elbowroom.errors import Interrupted

    if plant is not None and plant not in PLANTS:
        from elbowroom.errors import InputError

        raise InputError("--plant", plant, "expected " + " or ".join(map(repr, PLANTS)))
    folder = out  # where the run writes, once known (for the interrupt's message)
    try:
        from elbowroom.scenario import load_scenario
        from elbowroom.scenario.run import new_run_dir, run_scenario, variant_conflicts

        sc = load_scenario(scenario, set_ or [])  # every variant built: errors come first
        if bag is not None:  # a bag that could not be written is refused before simulating
            from elbowroom.report.bag import check_bag, write_bag

            check_bag(bag, overwrite=overwrite)
        for line in variant_conflicts(sc):
            print(f"elbowroom: note: {line}", file=sys.stderr)
        folder = out if out is not None else new_run_dir("runs", sc.name or "run")
        try:
            result = run_scenario(
                sc, folder, plant=plant, figures=figures, csv=csv, overwrite=overwrite
            )
        except ElbowroomError:
            if out is None and not any(folder.iterdir()):
                folder.rmdir()  # the new folder, still empty: leave no trace of the attempt
            raise
        if bag is not None:
            print(f"bag: {write_bag(bag, result, overwrite=overwrite)}")
    except KeyboardInterrupt:
        raise Interrupted(_interrupted_line(folder)) from None
    _print_run_table(result, folder)


def _interrupted_line(folder: Path | None) -> str:
    """One line: what the interrupted run's folder keeps (every file there is complete)."""
    import json

    kept = (
        sorted(p.name for p in folder.iterdir() if p.is_file() and p.name[0] != ".")
        if folder is not None and folder.is_dir()
        else []
    )
    what = f"{folder} keeps {', '.join(kept)}" if kept else "nothing was written"
    partial = ""
    if folder is not None and "metrics.json" in kept:
        with contextlib.suppress(OSError, ValueError):
            doc = json.loads((folder / "metrics.json").read_text())
            partial = (
                " (metrics.json marks the run partial)"
                if isinstance(doc, dict) and "partial" in doc
                else " (the simulation is complete; figures may be missing)"
            )
    return f"elbowroom: interrupted; {what}{partial}"


def _print_run_table(result: RunResult, folder: Path) -> None:
    """The run table (one row per metric, one column per run: fits 80 columns for a few
    variants), the files written, and each run that stopped early (then exit 1)."""
    from rich.markup import escape
    from rich.table import Table

    console = Console() if sys.stdout.isatty() else Console(width=120)
    table = Table(title=f"{result.scenario.name}: {result.metrics.get('plant')} plant")
    table.add_column("", no_wrap=True)
    for name in result.runs:
        table.add_column(escape(name), justify="right", no_wrap=True)
    for label, key, how in RUN_TABLE_ROWS:
        table.add_row(label, *(table_cell(r.metrics.get(key), how) for r in result.runs.values()))
    console.print(table)
    console.print(f"wrote {len(result.written)} files to {folder}", markup=False, highlight=False)
    if result.errors:
        for name, err in result.errors.items():
            print(f"elbowroom: run {name!r} stopped early: {err}", file=sys.stderr)
        raise typer.Exit(1)


@app.command()
def report(
    run_dir: Annotated[Path, typer.Argument(help="A folder written by 'elbowroom run'.")],
    figures: Annotated[
        bool,
        typer.Option(
            "--figures",
            help="First draw the PNG figures and replay.html again from timeseries.npz and "
            "scenario.toml (a run made with --no-figures).",
        ),
    ] = False,
) -> None:
    """Regenerate report.html of a saved run (metrics, figures, replay, scenario)."""
    from elbowroom.report.html import write_report

    folder = _run_dir(run_dir)
    if not figures:
        print(write_report(folder))
        return
    from elbowroom.report.regenerate import regenerate_run
    from elbowroom.scenario import load_scenario
    from elbowroom.scenario.build import Setup, build_runs
    from elbowroom.scenario.schema import Scenario

    def saved(toml: Path) -> tuple[Scenario, list[tuple[str, Setup]]]:
        scenario = load_scenario(toml, check=False)
        return scenario, build_runs(scenario)

    for path in regenerate_run(folder, saved):
        print(path)


@app.command()
def view(
    run_dir: Annotated[Path, typer.Argument(help="A folder written by 'elbowroom run'.")],
    serve: Annotated[
        bool, typer.Option(help="Serve the folder on localhost instead (for a remote machine).")
    ] = False,
    port: Annotated[int, typer.Option(help="Port for --serve.")] = 8765,
) -> None:
    """Open the run's 3D replay in a browser, or serve it on 127.0.0.1."""
    folder = _run_dir(run_dir)
    page = folder / "replay.html"
    if not page.is_file():
        from elbowroom.errors import InputError

        raise InputError(
            "run_dir",
            str(folder),
            "has no replay.html (the run was made with --no-figures); write it from the "
            f"stored time series with: elbowroom report {folder} --figures",
        )
    if serve:
        from elbowroom.report.serve import make_server

        with make_server(folder, port) as httpd:
            print(
                f"serving http://127.0.0.1:{port}/replay.html (Ctrl-C to stop); from another "
                f"machine: ssh -L {port}:127.0.0.1:{port} this-host"
            )
            with contextlib.suppress(KeyboardInterrupt):
                httpd.serve_forever()
        return
    import webbrowser

    uri = page.resolve().as_uri()
    if not webbrowser.open(uri):
        print(f"no browser here; open {uri} (or use --serve)")


@app.command()
def bench(
    json_file: Annotated[
        Path | None, typer.Option("--json", help="Also write every figure to this JSON file.")
    ] = None,
    quick: Annotated[
        bool,
        typer.Option(
            "--quick", help="Fewer repetitions, peers on 2 spheres, 1 s simulations (< 1 min)."
        ),
    ] = False,
) -> None:
    """Time the controller step, the Pinocchio floor, the peers (NEO, QP baseline) and the simulations.

    Prints tables of medians and p99; --json writes every figure, the machine and
    the performance targets (measured, target, met).
    """
    from elbowroom.bench import check_json_path, print_report, run_bench, write_json

    if json_file is not None:
        check_json_path(json_file)  # fail before minutes of measuring
    err = Console(stderr=True)

    def progress(text: str) -> None:
        err.print(f"bench: {text}", markup=False, highlight=False)

    doc = run_bench(quick=quick, progress=progress if sys.stderr.isatty() else None)
    console = Console() if sys.stdout.isatty() else Console(width=140)
    print_report(doc, console)
    if json_file is not None:
        write_json(doc, json_file)
        console.print(f"wrote {json_file}", markup=False, highlight=False)


def _run_dir(path: Path) -> Path:
    from elbowroom.errors import InputError

    if not path.exists():
        raise InputError(
            "run_dir", str(path), "does not exist; give a folder written by 'elbowroom run'"
        )
    if not path.is_dir():
        raise InputError(
            "run_dir", str(path), "is a file; give a folder written by 'elbowroom run'"
        )
    if not (path / "metrics.json").is_file():
        raise InputError(
            "run_dir",
            str(path),
            "is not a run folder (no metrics.json); 'elbowroom run SCENARIO --out FOLDER' writes one",
        )
    return path


def main() -> None:
    """Entry point of the ``elbowroom`` script."""
    try:
        app()
    except ElbowroomError as exc:
        print(f"elbowroom: error: {exc}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
