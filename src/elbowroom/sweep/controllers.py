"""The sweep's controllers: each a name plus the scenario overrides that make it, and its verdict.

Every case of a sweep is run once per controller of :data:`SWEEP_CONTROLLERS`. A
controller here is a name (``A``, ``velocity``, ...) and the ``key.path=value``
overrides (what ``elbowroom run --set`` takes) applied to the case's table: the
registry controller (``control.controller``) and its parameters. Nothing else of
the case changes: velocity-commanding controllers run on the case's own plant,
which follows their joint-velocity command through its joint servo
(``sim.servo_hz``, ``sim.servo_damping``), as a position/velocity-controlled arm
would.

:func:`succeeded` is the sweep's success definition: an avoidable case succeeds
when its outcome is ``success``; an unavoidable one when it is ``success`` after
at least one protective stop (``emergency_entries >= 1``) and no contact.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from elbowroom.control.registry import CONTROLLER_KINDS
from elbowroom.errors import InputError, UnknownNameError

__all__ = [
    "SWEEP_CONTROLLERS",
    "SweepController",
    "available_controllers",
    "select_controllers",
    "succeeded",
]

#: The task gains of velocity-level controllers: the default torque-loop gains
#: (``kd`` > 0 on a velocity command) are unstable for a velocity loop.
VELOCITY_GAINS = ("control.gains.kp=20.0", "control.gains.kd=0.0")


@dataclass(frozen=True)
class SweepController:
    """One controller of a sweep.

    Attributes:
        name: the sweep's name for it (a column of the results).
        kind: its row of :data:`~elbowroom.control.registry.CONTROLLER_KINDS`.
        overrides: the ``key.path=value`` overrides applied to every case's table.
        summary: one line for the report.
        requires: a module that must import for it to run (``None``: none).
    """

    name: str
    kind: str
    overrides: tuple[str, ...]
    summary: str
    requires: str | None = None

    def missing(self) -> str | None:
        """Why this controller cannot run here, or ``None`` when it can."""
        if self.kind not in CONTROLLER_KINDS:
            return f"no controller {self.kind!r} in the registry"
        if self.requires is not None and importlib.util.find_spec(self.requires) is None:
            return f"its dependency {self.requires!r} is not installed"
        return None


def _seed_variant(name: str, m_n: float, d_n: float) -> SweepController:
    return SweepController(
        name,
        "inverse_dynamics",
        (
            "control.controller=inverse_dynamics",
            f"avoidance.M_N={m_n}",
            f"avoidance.D_N={d_n}",
        ),
        f"the seed's method, variant {name}: M_N = {m_n}, D_N = {d_n}",
    )


#: Every controller a sweep knows, in the order of the results.
SWEEP_CONTROLLERS: dict[str, SweepController] = {
    c.name: c
    for c in (
        _seed_variant("A", 0.2, 1.0),
        _seed_variant("B", 0.2, 2.0),
        _seed_variant("C", 0.0, 1.0),
        SweepController(
            "velocity",
            "velocity",
            ("control.controller=velocity", *VELOCITY_GAINS),
            "the seed's method at velocity level (kp = 20, kd = 0), through the plant's servo",
        ),
        SweepController(
            "none",
            "none",
            ("control.controller=none",),
            "no avoidance: task tracking only",
        ),
        SweepController(
            "gradient_projection",
            "gradient_projection",
            ("control.controller=gradient_projection",),
            "Maciejewski-Klein escape velocity in the null space",
        ),
        SweepController(
            "qp_dampers",
            "qp_dampers",
            ("control.controller=qp_dampers", *VELOCITY_GAINS),
            "QP with velocity dampers (kp = 20, kd = 0), through the plant's servo",
        ),
        SweepController(
            "neo",
            "neo",
            ("control.controller=neo", *VELOCITY_GAINS),
            "NEO (Haviland & Corke 2021) on Robotics Toolbox for Python",
            requires="roboticstoolbox",
        ),
    )
}


def available_controllers(
    names: Iterable[str] | None = None,
) -> tuple[list[SweepController], dict[str, str]]:
    """The controllers to run and those that cannot run here (name -> why).

    ``names`` (default: every one of :data:`SWEEP_CONTROLLERS`) are checked first.
    """
    chosen = select_controllers(names)
    runnable: list[SweepController] = []
    missing: dict[str, str] = {}
    for c in chosen:
        why = c.missing()
        if why is None:
            runnable.append(c)
        else:
            missing[c.name] = why
    return runnable, missing


def select_controllers(names: Iterable[str] | None = None) -> list[SweepController]:
    """The controllers named (in the table's order), every one when ``names`` is ``None``.

    Raises:
        UnknownNameError: a name that is not in :data:`SWEEP_CONTROLLERS`.
        InputError: an empty selection.
    """
    if names is None:
        return list(SWEEP_CONTROLLERS.values())
    wanted = [n.strip() for n in names if n.strip()]
    if not wanted:
        raise InputError("--controllers", ",".join(names), "name at least one controller")
    for n in wanted:
        if n not in SWEEP_CONTROLLERS:
            raise UnknownNameError("sweep controller", n, SWEEP_CONTROLLERS)
    return [c for name, c in SWEEP_CONTROLLERS.items() if name in wanted]


def succeeded(label: str, metrics: Mapping[str, Any]) -> bool:
    """The sweep's verdict on one run (module docstring)."""
    if metrics.get("outcome") != "success":
        return False
    if label == "unavoidable":
        return int(metrics.get("emergency_entries") or 0) >= 1 and not metrics.get("collisions")
    return True
