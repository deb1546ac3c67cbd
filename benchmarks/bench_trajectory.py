"""Sampling cost of trajectories: vectorized and per control period.

Prints JSON medians [us]: 10,000 samples of a 7-joint quintic spline in one
vectorized call against 10,000 scalar calls (the baseline a loop would make),
and one ``at()`` / ``SpeedOverride.advance()`` per kind, the per-period cost in
a 1 kHz loop. Run: ``python benchmarks/bench_trajectory.py``.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable

import numpy as np

import elbowroom as er


def median_us(fn: Callable[[], object], repeat: int = 15, number: int = 1) -> float:
    fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - t0) / number * 1e6)
    return statistics.median(out)


def main() -> None:
    rng = np.random.default_rng(0)
    W = rng.uniform(-1, 1, (8, 7))
    spline = er.plan_joint(W, np.arange(8.0))
    t = np.linspace(0, spline.duration, 10_000)
    vec = median_us(lambda: spline.sample(t))
    loop = median_us(lambda: [spline.at(x) for x in t], repeat=3)
    T0, T1 = np.eye(4), np.eye(4)
    T1[:3, 3] = [0.1, 0.2, 0.3]
    kinds = {
        "quintic_spline_7j": spline,
        "point_to_point_7j": er.plan_joint(W[:2], [0, 2.0]),
        "cartesian_line": er.plan_line(T0, T1, 2.0),
        "cartesian_arc": er.plan_arc(T0, [0.05, 0.15, 0.1], T1, 2.0),
    }
    per_period = {}
    for name, traj in kinds.items():
        ov = er.SpeedOverride(traj)
        per_period[name] = {
            "at_us": round(median_us(lambda tr=traj: tr.at(0.7 * tr.duration), number=2000), 2),
            "override_advance_us": round(median_us(lambda o=ov: o.advance(1e-7), number=2000), 2),
        }
    print(
        json.dumps(
            {
                "spline_10000_samples_vectorized_ms": round(vec / 1000, 3),
                "spline_10000_scalar_calls_ms": round(loop / 1000, 2),
                "vectorized_speedup": round(loop / vec, 1),
                "per_period": per_period,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
