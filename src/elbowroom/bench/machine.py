"""What the figures were measured on: CPU, cores, Python, numpy and its BLAS, thread settings."""

from __future__ import annotations

import contextlib
import io
import os
import platform
from importlib import metadata
from typing import Any

import numpy as np

__all__ = ["machine_info"]

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _blas() -> dict[str, Any]:
    """numpy's BLAS and LAPACK as ``numpy.show_config`` reports them (name, version, configuration)."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            config: Any = np.show_config(mode="dicts")
    except TypeError:  # numpy < 1.25 has no mode=
        return {}
    if not isinstance(config, dict):
        return {}
    deps: dict[str, Any] = config.get("Build Dependencies", {})
    out: dict[str, Any] = {}
    for key in ("blas", "lapack"):
        entry: dict[str, Any] = deps.get(key) or {}
        out[key] = {
            k: entry[k] for k in ("name", "version", "openblas configuration") if k in entry
        }
    return out


def _threadpools() -> list[dict[str, Any]] | None:
    """The loaded BLAS/OpenMP thread pools (``threadpoolctl``), or None without it."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return None
    keep = ("user_api", "internal_api", "version", "num_threads", "threading_layer", "architecture")
    return [{k: pool.get(k) for k in keep if k in pool} for pool in threadpool_info()]


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info() -> dict[str, Any]:
    """The machine and software the benchmark runs on, for the JSON document."""
    from elbowroom.geometry.compiled import numba_enabled
    from elbowroom.version import __version__

    usable: int | None
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count()
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "cores_usable": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "elbowroom": __version__,
        "numpy": np.__version__,
        "numpy_blas": _blas(),
        "threadpools": _threadpools(),
        "openblas_env": {k: v for k, v in sorted(os.environ.items()) if k.startswith("OPENBLAS_")},
        "thread_env": {k: os.environ[k] for k in _THREAD_VARIABLES if k in os.environ},
        "numba_kernels": bool(numba_enabled()),
        "versions": {
            name: _version(dist)
            for name, dist in (
                ("pinocchio", "pin"),
                ("mujoco", "mujoco"),
                ("scipy", "scipy"),
                ("numba", "numba"),
                ("quadprog", "quadprog"),
                ("roboticstoolbox", "roboticstoolbox-python"),
                ("qpsolvers", "qpsolvers"),
            )
        },
    }
