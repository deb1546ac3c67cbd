"""The benchmark document's summary keys and its targets: ratios from one run, absolutes beside.

Summary keys (top level of the document; ``None`` where not measured):

- ``controller_step_us_median``, ``controller_step_us_p99``: the controller step
  on ``seed7`` with 2 spheres; ``panda_step_us_median``: the same on the Panda.
- ``floor_us_median``: Pinocchio's ``computeAllTerms`` + frame Jacobian on
  ``seed7``; ``ratio_step_over_floor``: the seed7 step over it;
  ``ratio_step_p99_over_floor``: the step's p99 over it.
- ``neo_step_us_median``: NEO on the Panda with 2 spheres (null without the
  ``peers`` extra); ``ratio_neo_over_step``: it over ``panda_step_us_median``.
- ``qp_dampers_step_us_median``: elbowroom's QP baseline on the same scene.
- ``cloud_50k_step_us_median``: the seed7 step with a 50k-point cloud;
  ``ratio_cloud_50k_over_floor``: it over the floor.
- ``realtime_factor_seed``: the seed scenario on the MuJoCo plant (median
  over its variants).
- ``loop_wall_us``, ``loop_controller_step_us``, ``loop_plant_step_us``,
  ``loop_overhead_us``: per period of the seed scenario's loop on the MuJoCo plant
  (:mod:`elbowroom.bench.loop`; means over the periods of every variant);
  ``ratio_loop_overhead``: ``loop_overhead_us / (loop_controller_step_us +
  loop_plant_step_us)``; ``ratio_loop_overhead_ideal``: the same on the ideal plant.

``targets`` holds the performance targets, each with ``description``, the
``measured`` figure, the ``target``, ``met`` (a report, never an assertion; None when
not measured), ``kind`` (``"ratio"``: two figures of the same run, which carries across
machines; ``"absolute"``: µs or a real-time factor, which does not),
``carries_across_machines``, ``headline`` and ``same_run``: the absolute figures the
ratio is made of ``[{"what", "value", "unit"}]``, machine-dependent. An absolute
target names in ``ratio_target`` the ratio that stands for it; its limit holds on the
reference machine (:data:`REFERENCE_FLOOR_US`).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable
from typing import Any

__all__ = [
    "HEADLINE",
    "REFERENCE_FLOOR_US",
    "REFERENCE_MACHINE",
    "ratio",
    "summary",
    "targets",
]

#: The machine of ``benchmarks/latest.json``, where the absolute limits are meant to hold
#: (they were set on a run of 2026-12-14 on a machine with the same floor, 3.24 µs).
REFERENCE_MACHINE = "a shared 2-core Intel Xeon, benchmarks/latest.json (2026-12-17)"
#: Its Pinocchio floor on seed7 [µs].
REFERENCE_FLOOR_US = 3.21
#: The headline targets, in the order they are printed.
HEADLINE = ("floor", "faster_than_neo", "loop_overhead")


def _find(rows: Iterable[dict[str, Any]], **match: Any) -> dict[str, Any] | None:
    for row in rows:
        if all(row.get(k) == v for k, v in match.items()):
            return row
    return None


def _get(row: dict[str, Any] | None, key: str = "median_us") -> float | None:
    if row is None:
        return None
    value = row.get(key)
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def ratio(a: float | None, b: float | None, digits: int = 2) -> float | None:
    """``a / b`` rounded to ``digits``; None if either is missing or ``b <= 0``."""
    if a is None or b is None or b <= 0:
        return None
    return round(a / b, digits)


def _rtf(rows: list[dict[str, Any]], scenario: str, plant: str) -> float | None:
    values = [
        r["realtime_factor"]
        for r in rows
        if r["scenario"] == scenario
        and r["plant"] == plant
        and r.get("realtime_factor") is not None
    ]
    return round(statistics.median(values), 2) if values else None


def _pooled(rows: list[dict[str, Any]], plant: str) -> dict[str, float | None]:
    """The loop's per-period figures on ``plant``, over every variant (weighted by periods)."""
    keys = ("wall_us", "controller_step_us", "plant_step_us", "overhead_us")
    use = [
        r
        for r in rows
        if r.get("plant") == plant
        and r.get("periods")
        and all(_get(r, k) is not None for k in keys)
    ]
    total = sum(int(r["periods"]) for r in use)
    if not total:
        return dict.fromkeys(keys)
    return {k: round(sum(r[k] * r["periods"] for r in use) / total, 2) for k in keys}


def _loop_ratio(pooled: dict[str, float | None]) -> float | None:
    ctl, plant = pooled["controller_step_us"], pooled["plant_step_us"]
    if ctl is None or plant is None:
        return None
    return ratio(pooled["overhead_us"], ctl + plant, 3)


def summary(sections: dict[str, Any]) -> dict[str, Any]:
    """The summary keys (see the module docstring) from the measured sections."""
    ctl = sections["controller"]
    floor = sections["floor"]
    peers = sections["peers"]
    sims = sections["simulation"]
    loop = sections.get("loop", [])
    seed2 = _find(ctl, robot="seed7", obstacles="spheres", count=2)
    panda2 = _find(ctl, robot="panda", obstacles="spheres", count=2)
    neo = peers["neo"]
    neo2 = _find(neo["cases"], count=2)
    same = neo.get("same_distances")
    qp2 = _find(peers["qp_dampers"], count=2)
    step, panda = _get(seed2), _get(panda2)
    floor_seed = _get(floor.get("seed7"))
    neo_med, qp_med = _get(neo2), _get(qp2)
    cloud50 = _get(_find(ctl, robot="seed7", obstacles="cloud", points=50_000))
    mj = _pooled(loop, "mujoco")
    return {
        "controller_step_us_median": step,
        "controller_step_us_p99": _get(seed2, "p99_us"),
        "panda_step_us_median": panda,
        "floor_us_median": floor_seed,
        "panda_floor_us_median": _get(floor.get("panda")),
        "neo_step_us_median": neo_med,
        "neo_step_us_p99": _get(neo2, "p99_us"),
        "neo_same_distances_step_us_median": _get(same),
        "qp_dampers_step_us_median": qp_med,
        "cloud_50k_step_us_median": cloud50,
        "ratio_neo_over_step": ratio(neo_med, panda),
        "ratio_neo_same_distances_over_step": ratio(_get(same), panda),
        "ratio_neo_over_qp_dampers": ratio(neo_med, qp_med),
        "ratio_qp_dampers_over_step": ratio(qp_med, panda),
        "ratio_step_over_floor": ratio(step, floor_seed),
        "ratio_step_p99_over_floor": ratio(_get(seed2, "p99_us"), floor_seed),
        "ratio_cloud_50k_over_floor": ratio(cloud50, floor_seed),
        "realtime_factor_seed": _rtf(sims, "seed", "mujoco"),
        "realtime_factor_seed_ideal": _rtf(sims, "seed", "ideal"),
        "ratio_protection_on_over_off": _get(
            _find(sections.get("protection", []), robot="seed7"), "ratio_on_over_off"
        ),
        "loop_wall_us": mj["wall_us"],
        "loop_controller_step_us": mj["controller_step_us"],
        "loop_plant_step_us": mj["plant_step_us"],
        "loop_overhead_us": mj["overhead_us"],
        "ratio_loop_overhead": _loop_ratio(mj),
        "ratio_loop_overhead_ideal": _loop_ratio(_pooled(loop, "ideal")),
    }


def _abs(what: str, value: float | None, unit: str = "us") -> dict[str, Any]:
    return {"what": what, "value": value, "unit": unit}


def _target(
    description: str,
    measured: float | None,
    op: str,
    limit: float,
    unit: str = "",
    *,
    same_run: list[dict[str, Any]] | None = None,
    ratio_target: str | None = None,
) -> dict[str, Any]:
    met = None if measured is None else (measured <= limit if op == "<=" else measured >= limit)
    is_ratio = ratio_target is None
    out = {
        "description": description,
        "measured": measured,
        "target": f"{op} {limit:g}{(' ' + unit) if unit else ''}",
        "met": met,
        "kind": "ratio" if is_ratio else "absolute",
        "carries_across_machines": is_ratio,
        "headline": False,
        "same_run": same_run or [],
    }
    if not is_ratio:
        out["ratio_target"] = ratio_target
        out["reference_machine"] = REFERENCE_MACHINE
    return out


def _growth(ctl: list[dict[str, Any]]) -> float | None:
    """Worst step-time growth per 10x more spheres (seed7: 1 -> 10, 10 -> 100)."""
    t = _sphere_steps(ctl)
    ratios = [ratio(t[b], t[a]) for a, b in ((1, 10), (10, 100))]
    known = [r for r in ratios if r is not None]
    return max(known) if known else None


def _sphere_steps(ctl: list[dict[str, Any]]) -> dict[int, float | None]:
    return {c: _get(_find(ctl, robot="seed7", obstacles="spheres", count=c)) for c in (1, 10, 100)}


def targets(doc: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The performance targets (module docstring), the headline ones first."""
    ctl = doc["controller"]
    cloud = {
        p: _get(_find(ctl, robot="seed7", obstacles="cloud", points=p)) for p in (10_000, 50_000)
    }
    step, floor = doc["controller_step_us_median"], doc["floor_us_median"]
    prot = _find(doc.get("protection", []), robot="seed7")
    spheres = _sphere_steps(ctl)
    out = {
        "floor": _target(
            "elbowroom step / Pinocchio floor, seed7, 2 spheres (x)",
            doc["ratio_step_over_floor"],
            "<=",
            10,
            same_run=[_abs("step", step), _abs("floor", floor)],
        ),
        "faster_than_neo": _target(
            "NEO step / elbowroom step, Panda, 2 spheres (x)",
            doc["ratio_neo_over_step"],
            ">=",
            40,
            same_run=[
                _abs("NEO", doc["neo_step_us_median"]),
                _abs("step", doc["panda_step_us_median"]),
            ],
        ),
        "loop_overhead": _target(
            "loop overhead / (controller + plant step) per period, seed, MuJoCo (x)",
            doc.get("ratio_loop_overhead"),
            "<=",
            0.25,
            same_run=[
                _abs("overhead", doc.get("loop_overhead_us")),
                _abs("step", doc.get("loop_controller_step_us")),
                _abs("plant", doc.get("loop_plant_step_us")),
            ],
        ),
        "step_p99": _target(
            "step p99 / Pinocchio floor, seed7, 2 spheres (x)",
            doc.get("ratio_step_p99_over_floor"),
            "<=",
            30,
            same_run=[_abs("p99", doc["controller_step_us_p99"]), _abs("floor", floor)],
        ),
        "linear_in_obstacles": _target(
            "worst step growth per 10x more spheres (1->10->100), seed7 (x)",
            _growth(ctl),
            "<=",
            10,
            same_run=[_abs(f"{c} sph", spheres[c]) for c in (1, 10, 100)],
        ),
        "linear_in_cloud": _target(
            "step with 50k points / with 10k points, seed7 (x)",
            ratio(cloud[50_000], cloud[10_000]),
            "<=",
            5,
            same_run=[_abs("10k", cloud[10_000]), _abs("50k", cloud[50_000])],
        ),
        "cloud_50k": _target(
            "step with 50k points / Pinocchio floor, seed7 (x)",
            doc.get("ratio_cloud_50k_over_floor"),
            "<=",
            300,
            same_run=[_abs("50k", cloud[50_000]), _abs("floor", floor)],
        ),
        "protection_cost": _target(
            "step with joint limits and SSM / without, seed7 (x)",
            doc.get("ratio_protection_on_over_off"),
            "<=",
            1.15,
            same_run=[
                _abs("on", _get(prot, "on_median_us")),
                _abs("off", _get(prot, "off_median_us")),
            ],
        ),
        "step_median": _target(
            "controller step, seed7, 2 spheres, median",
            step,
            "<=",
            50,
            "us",
            ratio_target="floor",
        ),
        "realtime_factor_seed": _target(
            "real-time factor, seed scenario, MuJoCo plant (median of its variants)",
            doc["realtime_factor_seed"],
            ">=",
            20,
            ratio_target="loop_overhead",
        ),
    }
    for key in HEADLINE:
        out[key]["headline"] = True
    return out
