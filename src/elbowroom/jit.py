"""The numba switch: whether the compiled kernels are used, and how they are compiled.

numba is a dependency (where it has wheels: Python < 3.15), imported lazily by
:func:`numba_enabled` the first time a kernel is asked for. Without numba, or
with the environment variable ``ELBOWROOM_COMPILED=0``, the plain-float and
numpy paths run instead (:func:`compiled_kernels` switches within a block).

A bottom module: it imports nothing from elbowroom, so that every package
(geometry, control, robot) can read the one switch.
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["compiled_kernels", "jit", "numba_enabled", "numba_imports"]

_switch = {"on": os.environ.get("ELBOWROOM_COMPILED", "1") != "0"}


def numba_enabled() -> bool:
    """True when numba imports and the kernels are switched on (``ELBOWROOM_COMPILED``
    not ``0``; :func:`compiled_kernels`). Read when a controller or geometry is built,
    and by :func:`~elbowroom.geometry.batch.capsules_vs_spheres` at every call."""
    return _switch["on"] and numba_imports()


@functools.cache
def numba_imports() -> bool:
    """True when numba is installed (whatever the switch says)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


@contextlib.contextmanager
def compiled_kernels(on: bool) -> Iterator[None]:
    """Switch the compiled kernels on or off for what is built inside the block, and
    for the :func:`~elbowroom.geometry.batch.capsules_vs_spheres` calls made in it
    (tests and benchmarks run both paths this way)."""
    before = _switch["on"]
    _switch["on"] = on
    try:
        yield
    finally:
        _switch["on"] = before


def jit(signature: str, cache: bool = True) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit`` with an explicit signature: compiled when defined (cached on disk
    unless ``cache=False``), so the first control period does not wait for a compiler."""
    import numba

    return numba.njit(signature, cache=cache, nogil=True, error_model="numpy")
