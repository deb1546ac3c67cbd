"""The sweep's summary: per controller and family, success with its 95 % Wilson interval and the figures.

:func:`summarize` reads the stored rows and groups them by controller and family
(and by controller over every family, family ``"all"``). Per group: the runs,
the successes, the success rate with its Wilson score interval, the collision
rate (outcome ``collision``), clearance percentiles (p1, p5, p50 of
``min_distance_m``), end-effector error percentiles (p50, p95 of the error while
moving; p50 static), the mean emergency time and the median controller step.
Percentiles use numpy's linear interpolation over the runs that have the figure.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from elbowroom.sweep.controllers import SWEEP_CONTROLLERS

__all__ = ["WILSON_Z", "percentile", "summarize", "wilson_interval"]

#: The normal quantile of a two-sided 95 % interval.
WILSON_Z = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """The Wilson score interval of ``successes`` in ``n`` trials (``(0, 1)`` for ``n = 0``)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo = 0.0 if successes <= 0 else max(0.0, centre - half)
    hi = 1.0 if successes >= n else min(1.0, centre + half)
    return (lo, hi)


def percentile(values: Iterable[Any], q: float) -> float | None:
    """The ``q``-th percentile of the values that are numbers (``None`` if there are none)."""
    xs = [float(v) for v in values if isinstance(v, (int, float)) and math.isfinite(float(v))]
    return float(np.percentile(xs, q)) if xs else None


def _mean(values: Iterable[Any]) -> float | None:
    xs = [float(v) for v in values if isinstance(v, (int, float))]
    return float(np.mean(xs)) if xs else None


def _group(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    wins = sum(bool(r["success"]) for r in rows)
    lo, hi = wilson_interval(wins, n)

    def col(key: str) -> list[Any]:
        return [r.get(key) for r in rows]

    clearance = col("min_distance_m")
    moving = col("ee_error_dynamic_max_m")
    return {
        "runs": n,
        "successes": wins,
        "success_rate": wins / n if n else None,
        "success_ci95": [lo, hi],
        "collision_rate": sum(r["outcome"] == "collision" for r in rows) / n if n else None,
        "errors": sum(r["outcome"] == "error" for r in rows),
        "outcomes": {o: sum(r["outcome"] == o for r in rows) for o in sorted(set(col("outcome")))},
        "clearance_p1_m": percentile(clearance, 1),
        "clearance_p5_m": percentile(clearance, 5),
        "clearance_p50_m": percentile(clearance, 50),
        "ee_error_dynamic_p50_m": percentile(moving, 50),
        "ee_error_dynamic_p95_m": percentile(moving, 95),
        "ee_error_static_p50_m": percentile(col("ee_error_static_max_m"), 50),
        "emergency_time_mean_s": _mean(col("emergency_time_s")),
        "step_us_median": percentile(col("control_step_us_median"), 50),
    }


def summarize(
    rows: Sequence[Mapping[str, Any]],
    meta: Mapping[str, str] | None = None,
    missing: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """The summary document (``summary.json``) of a sweep's rows.

    ``groups[controller][family]`` holds :func:`_group`'s figures; family ``"all"``
    pools every family of the controller.
    """
    order = list(SWEEP_CONTROLLERS)
    controllers = sorted(
        {str(r["controller"]) for r in rows},
        key=lambda c: (order.index(c) if c in order else len(order), c),
    )
    families = sorted({str(r["family"]) for r in rows})
    groups: dict[str, dict[str, Any]] = {}
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        groups[c] = {"all": _group(mine)}
        for f in families:
            part = [r for r in mine if r["family"] == f]
            if part:
                groups[c][f] = _group(part)
    return {
        "meta": dict(meta or {}),
        "cases": len({r["case_id"] for r in rows}),
        "runs": len(rows),
        "controllers": controllers,
        "families": families,
        "missing_controllers": dict(missing or {}),
        "groups": groups,
    }
