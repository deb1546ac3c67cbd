"""The compiled kernels load from numba's disk cache in a new process instead of compiling.

Every kernel is built with ``cache=True``; those that call other kernels or
LAPACK reach them through module globals and a registered symbol, since
numba keys its cache on the pickled closure. A second process therefore finds
every kernel it builds in the cache (the first may have to compile, or may
find them already cached by an earlier run). Counted by numba's own dispatcher
statistics, not timed. Skipped without numba.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from elbowroom.jit import numba_imports as _numba_imports

pytestmark = pytest.mark.skipif(not _numba_imports(), reason="numba not installed")

_CHILD = """
import json
from elbowroom.control import compiled as cc, fused_kernel, nullspace_kernel as nk
from elbowroom.geometry import compiled as gc

kernels = {
    "fused_step": fused_kernel.build_fused_kernel(),
    "null_accelerate": cc.build_null_acceleration_kernel(),
    "query_repulse": cc.build_proximity_repulsion_kernel(),
    "nullspace": nk.build_nullspace_kernel(),
    "spheres_batch": gc._build_batch_sphere_kernel(),
    "capsules_cloud": gc._build_cloud_kernel(),
}
out = {}
for name, k in kernels.items():
    hits = sum(k.stats.cache_hits.values())
    misses = sum(k.stats.cache_misses.values())
    out[name] = [hits, misses]
print(json.dumps(out))
"""


def _child() -> dict[str, list[int]]:
    r = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    result: dict[str, list[int]] = json.loads(r.stdout.strip().splitlines()[-1])
    return result


def test_second_process_loads_every_kernel_from_the_cache() -> None:
    _child()  # compiles what is not cached yet
    second = _child()
    for name, (hits, misses) in second.items():
        assert misses == 0 and hits >= 1, (name, hits, misses)
