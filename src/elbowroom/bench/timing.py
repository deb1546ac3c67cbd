"""Timing helpers: per-call wall times with ``time.perf_counter`` and their summary."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

__all__ = ["Times", "summarize", "time_calls"]

#: ``{"median_us": ..., "p99_us": ..., "calls": ...}``
Times = dict[str, float | int]


def summarize(seconds: np.ndarray) -> Times:
    """Median and 99th percentile [µs] of per-call wall times given in seconds."""
    us = np.asarray(seconds, dtype=float) * 1e6
    if us.size == 0:
        return {"median_us": math.nan, "p99_us": math.nan, "calls": 0}
    return {
        "median_us": round(float(np.median(us)), 2),
        "p99_us": round(float(np.percentile(us, 99)), 2),
        "calls": int(us.size),
    }


def time_calls(fn: Callable[[int], object], calls: int, warmup: int) -> np.ndarray:
    """Wall time [s] of each of ``calls`` calls ``fn(k)``, after ``warmup`` untimed ones.

    ``fn`` gets the running index ``k`` (warm-up calls included), so that a
    caller can feed it a different state each call.
    """
    for k in range(warmup):
        fn(k)
    out = np.empty(calls)
    clock = time.perf_counter
    for i in range(calls):
        t0 = clock()
        fn(warmup + i)
        out[i] = clock() - t0
    return out
