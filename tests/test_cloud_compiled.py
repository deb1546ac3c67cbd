"""The compiled brute-force arm-vs-cloud query against the k-d tree path and brute force.

``capsules_to_cloud_min`` answers small clouds (capsules x points up to
``CLOUD_BRUTE_PAIRS``) with the compiled kernel when numba is on, larger ones
with the tree. Both are exact: the signed distance equals numpy brute force to
rounding, the witness point is on the reported capsule's segment and its
distance to the reported cloud point is that distance. Skipped without numba.
"""

from __future__ import annotations

import numpy as np
import pytest

from elbowroom.geometry import PointCloud
from elbowroom.geometry.cloud import capsules_to_cloud_min, segments_to_cloud_fallback
from elbowroom.geometry.compiled import (
    CLOUD_BRUTE_PAIRS,
    _build_cloud_kernel,
    _numba_imports,
    compiled_kernels,
)

pytestmark = pytest.mark.skipif(not _numba_imports(), reason="numba not installed")


def random_arm(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = int(rng.integers(1, 9))
    pts = np.cumsum(rng.normal(size=(k + 1, 3)) * 0.15, axis=0)
    A, B = pts[:-1].copy(), pts[1:].copy()
    if rng.random() < 0.2:
        B[rng.integers(k)] = A[rng.integers(k)]  # a zero-length capsule somewhere
    return A, B, rng.uniform(0.0, 0.06, k)


def random_cloud(rng: np.random.Generator, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    m = int(rng.integers(1, 3000))
    kind = rng.integers(3)
    if kind == 0:  # a blob near one capsule, some points inside it
        c = rng.integers(A.shape[0])
        center = A[c] + rng.random() * (B[c] - A[c]) + rng.normal(size=3) * 0.08
        return center + rng.normal(size=(m, 3)) * rng.uniform(0.01, 0.1)
    if kind == 1:  # a wide scene around the arm
        return rng.uniform(-1.0, 1.0, (m, 3))
    return np.round(rng.normal(size=(m, 3)) * 0.3, 2)  # on a 1 cm grid: many exact ties


def test_compiled_matches_the_tree_and_brute_force(rng: np.random.Generator) -> None:
    for _ in range(300):
        A, B, r = random_arm(rng)
        cloud = PointCloud(random_cloud(rng, A, B))
        assert A.shape[0] * len(cloud) <= CLOUD_BRUTE_PAIRS
        d, c, i, foot = capsules_to_cloud_min(A, B, r, cloud)
        with compiled_kernels(False):
            d_tree, *_ = capsules_to_cloud_min(A, B, r, cloud)
        d_brute, *_ = segments_to_cloud_fallback(A, B, r, cloud)
        assert d == pytest.approx(d_brute, abs=1e-12) and d == pytest.approx(d_tree, abs=1e-12)
        # The witnesses: foot on capsule c's segment, point i at distance d + r_c from it.
        seg = B[c] - A[c]
        s = 0.0 if not seg.any() else float((foot - A[c]) @ seg / (seg @ seg))
        assert -1e-12 <= s <= 1 + 1e-12
        np.testing.assert_allclose(foot, A[c] + s * seg, atol=1e-12)
        assert np.linalg.norm(cloud.points[i] - foot) - r[c] == pytest.approx(d, abs=1e-12)


def test_large_clouds_take_the_tree_and_agree(rng: np.random.Generator) -> None:
    A, B, r = random_arm(rng)
    m = CLOUD_BRUTE_PAIRS // A.shape[0] + 1000
    cloud = PointCloud(A[0] + rng.normal(size=(m, 3)) * 0.2)
    d, *_ = capsules_to_cloud_min(A, B, r, cloud)
    d_brute, *_ = segments_to_cloud_fallback(A, B, r, cloud)
    assert d == pytest.approx(d_brute, abs=1e-12)
    assert cloud._tree is not None  # the tree answered


def test_small_clouds_build_no_tree(rng: np.random.Generator) -> None:
    """The compiled kernel scans a small cloud directly (the numpy path uses the tree)."""
    A, B, r = random_arm(rng)
    cloud = PointCloud(rng.normal(size=(500, 3)))
    with compiled_kernels(True):
        capsules_to_cloud_min(A, B, r, cloud)
    assert cloud._tree is None


def test_kernel_edge_cases() -> None:
    kernel = _build_cloud_kernel()
    ci, foot = np.empty(2, dtype=np.intp), np.empty(3)
    A = np.zeros((1, 3))
    B = np.array([[0.0, 0.0, 1.0]])
    r = np.array([0.05])
    assert kernel(A, B, r, np.empty((0, 3)), ci, foot) == np.inf and ci[0] == -1
    # a point on the axis: penetration by the full radius
    d = kernel(A, B, r, np.array([[0.0, 0.0, 0.5], [1.0, 1.0, 1.0]]), ci, foot)
    assert d == pytest.approx(-0.05) and list(ci) == [0, 0]
    np.testing.assert_allclose(foot, [0.0, 0.0, 0.5])
