"""The ``elbowroom`` command line: a thin layer over the library.

Every :class:`~elbowroom.errors.ElbowroomError` is printed as one line on
stderr and the command exits with status 2.
"""

from __future__ import annotations

import sys

import numpy as np
import typer

from elbowroom.errors import ElbowroomError
from elbowroom.robot.model import Robot

app = typer.Typer(
    name="elbowroom",
    help="Dynamic obstacle avoidance and trajectory planning for redundant robot arms.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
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
def robots() -> None:
    """List the built-in robots: joints, task space, reach and the source of their parameters."""
    from rich.console import Console
    from rich.table import Table

    from elbowroom.robot.library import BUILTINS

    table = Table(title="built-in robots", show_lines=False)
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
    Console().print(table)


def main() -> None:
    """Entry point of the ``elbowroom`` script."""
    try:
        app()
    except ElbowroomError as exc:
        print(f"elbowroom: error: {exc}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
