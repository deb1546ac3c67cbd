"""The peer's timing row: NEO (Haviland & Corke, IEEE RA-L 6(2), 2021) on the bench's cases.

The method is :class:`~elbowroom.control.neo.NeoController` (NEO's QP on Robotics
Toolbox for Python's kinematics of the same elbowroom robot, its dampers on
elbowroom's link capsules; see :mod:`elbowroom.control.neo` for what differs
from the paper). Here it is timed on a :class:`~elbowroom.bench.cases.Case` as
:func:`~elbowroom.bench.cases.step_case` times elbowroom's controllers: the
whole ``step`` (reference sample, the toolbox's forward kinematics, Jacobian
and Hessian, the distance pairs, the dampers and the QP solve), in episodes
from the case's start, the state integrated between steps. Only with the
``peers`` extra.
"""

from __future__ import annotations

import gc
import importlib.util
import time
from typing import Any

import numpy as np

from elbowroom.bench.cases import EPISODE, Case
from elbowroom.bench.timing import summarize

__all__ = ["INSTALL_HINT", "missing", "neo_case"]

#: How to get the peer.
INSTALL_HINT = "pip install 'elbowroom[peers]' (roboticstoolbox-python with qpsolvers)"


def missing() -> str | None:
    """None when the peer can run, else what is missing (a module name)."""
    for module in ("roboticstoolbox", "spatialmath", "quadprog"):
        try:
            if importlib.util.find_spec(module) is None:
                return module
        except (ImportError, ValueError):
            return module
    return None


def neo_case(case: Case, steps: int, warmup: int, **options: Any) -> dict[str, Any]:
    """Time :meth:`NeoController.step <elbowroom.control.neo.NeoController.step>` on ``case``.

    Runs like :func:`~elbowroom.bench.cases.step_case` (episodes of
    :data:`~elbowroom.bench.cases.EPISODE` periods from ``q0``, the controller reset
    at each; NEO is a velocity controller, so ``q`` advances by the commanded ``q'``).
    ``options``: NEO's own (``di``, ``ds``, ...). Returns the record: median and p99
    [µs] of the counted steps, infeasible QPs among them (NEO then commands zero
    velocity) and NEO's parameters.
    """
    from elbowroom.control.neo import NeoController

    neo = NeoController(case.robot, case.reference, **options)
    gc.collect()  # start each case without the previous ones' garbage
    n = case.robot.n
    q, dq = case.q0.copy(), np.zeros(n)
    total = warmup + steps
    times = np.empty(total)
    clock = time.perf_counter
    obs = case.obstacles
    period = neo.period
    failed_in_warmup = 0
    for k in range(total):
        if k == warmup:
            failed_in_warmup = neo.qp_failures
        e = k % EPISODE
        if e == 0:
            neo.reset(case.q0)
            q, dq = case.q0.copy(), np.zeros(n)
        t0 = clock()
        cmd = neo.step(e * period, q, dq, obs)
        times[k] = clock() - t0
        assert cmd.dq_cmd is not None
        dq = cmd.dq_cmd
        q = q + dq * period
    return {
        "robot": case.robot.name,
        "controller": "neo",
        "obstacles": case.kind,
        "count": case.size,
        **summarize(times[warmup:]),
        "qp_failures": neo.qp_failures - failed_in_warmup,
        "parameters": {"di": neo.di, "ds": neo.ds, "xi": neo.xi, "ps": neo.ps, "pi": neo.pi},
    }
