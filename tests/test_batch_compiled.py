"""The compiled capsules-vs-spheres kernel gives the numpy path's numbers.

``elbowroom.geometry.batch.capsules_vs_spheres`` with ``compiled=True`` (the
numba kernel of geometry/compiled.py) against ``compiled=False`` (numpy) over
seeded random cases, degenerate ones included: to 1e-12 with the same capsule
indices, and bit for bit when ``numpy_dot_is_fused`` recognises numpy's dot
product. The cases the kernel leaves to numpy (a centre on an axis, NaN, odd
shapes or dtypes) give numpy's answer, or its exception, on both paths.
Skipped without numba.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from elbowroom.geometry.batch import capsules_vs_spheres, inverse_lengths2
from elbowroom.geometry.compiled import (
    _build_batch_sphere_kernel,
    _numba_imports,
    batch_sphere_kernel,
    compiled_kernels,
    numpy_dot_is_fused,
)

pytestmark = pytest.mark.skipif(not _numba_imports(), reason="numba not installed")
TOL = {"rtol": 1e-12, "atol": 1e-12}
Arrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def random_case(rng: np.random.Generator) -> Arrays:
    """k capsules, m spheres: an arm-like chain (shared ends, equal radii: exact ties at
    the joints) or loose capsules, with zero-length capsules and overlapping spheres."""
    k, m = int(rng.integers(1, 12)), int(rng.integers(1, 30))
    if rng.random() < 0.5:
        pts = np.cumsum(rng.normal(size=(k + 1, 3)) * 0.2, axis=0)
        A, B = pts[:-1].copy(), pts[1:].copy()
        r = np.full(k, float(rng.choice([0.0, 0.05])))
    else:
        A = rng.normal(size=(k, 3)) * 0.3
        B = A + rng.normal(size=(k, 3)) * 0.2
        r = rng.uniform(0.0, 0.06, k)
    for c in rng.choice(k, size=int(rng.integers(0, 3)), replace=True):
        B[c] = A[c]  # a zero-length capsule (a sphere)
    C = rng.normal(size=(m, 3)) * 0.4
    R = rng.uniform(0.0, 0.05, m)
    for j in rng.choice(m, size=min(m, 3), replace=False):  # overlapping: negative distances
        c = rng.integers(k)
        C[j] = A[c] + rng.uniform(0, 1) * (B[c] - A[c]) + 0.02 * rng.normal(size=3)
    return A, B, r, C, R


def degenerate(rng: np.random.Generator, case: Arrays) -> Arrays:
    """The same case with one sphere centre on an axis, on an end point, or NaN."""
    A, B, r, C, R = (x.copy() for x in case)
    j, c = rng.integers(C.shape[0]), rng.integers(A.shape[0])
    kind = rng.integers(3)
    if kind == 0:
        C[j] = A[c] + 0.5 * (B[c] - A[c])
    elif kind == 1:
        C[j] = B[c]
    else:
        C[j, rng.integers(3)] = np.nan
    return A, B, r, C, R


def both_paths(*args: np.ndarray | None) -> tuple[Arrays, Arrays]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # NaN cases: numpy's own warnings
        got = capsules_vs_spheres(*args, compiled=True)
        want = capsules_vs_spheres(*args, compiled=False)
    return got, want


def assert_same(got: Arrays, want: Arrays) -> None:
    exact = numpy_dot_is_fused() is not None
    for name, x, y in zip(("distance", "p_capsule", "p_sphere", "normal", "index"), got, want, strict=True):  # fmt: skip
        assert x.shape == y.shape and x.dtype == y.dtype, name
        if exact or x.dtype.kind != "f":
            np.testing.assert_array_equal(x, y, err_msg=name)  # NaN where NaN
        else:
            np.testing.assert_allclose(x, y, **TOL, err_msg=name)


def kernel_decides(A: np.ndarray, B: np.ndarray, r: np.ndarray, C: np.ndarray, R: np.ndarray) -> bool:  # fmt: skip
    m = C.shape[0]
    out = (np.empty(m), np.empty((3, m, 3)), np.empty(m, dtype=np.intp))
    return bool(_build_batch_sphere_kernel()(A, B, r, C, R, inverse_lengths2(A, B), r[:, None] + R, True, *out))  # fmt: skip


def test_compiled_matches_numpy_on_random_cases(rng: np.random.Generator) -> None:
    decided = 0
    n = 1500
    for _ in range(n):
        case = random_case(rng)
        if rng.random() < 0.2:
            case = degenerate(rng, case)
        A, B, r, C, R = case
        if rng.random() < 0.3:  # strided views, as ArmGeometry passes its placed ends
            E = np.stack([A, B], axis=-1)
            A, B = E[..., 0], E[..., 1]
        if rng.random() < 0.3:
            for x in (A, B, r, C, R):
                x.flags.writeable = False
        inv = inverse_lengths2(A, B) if rng.random() < 0.7 else None
        rsum = r[:, None] + R if rng.random() < 0.5 else None
        got, want = both_paths(A, B, r, C, R, inv, rsum)
        assert_same(got, want)
        decided += kernel_decides(A, B, r, C, R)
    assert decided > 0.75 * n  # the kernel answered most cases itself


def test_ties_at_a_shared_joint_pick_numpys_capsule(rng: np.random.Generator) -> None:
    """Spheres beyond the joint of two links of equal radius: both links' nearest point
    is the joint, so the two distances tie in exact arithmetic and rounding decides."""
    if numpy_dot_is_fused() is None:
        pytest.skip("numpy's dot product is neither known sum: paths agree to rounding only")
    tied = []
    for _ in range(300):
        joint = rng.normal(size=3) * 0.3
        u, w = rng.normal(size=3), rng.normal(size=3)
        A = np.array([joint - 0.3 * u, joint])
        B = np.array([joint, joint + 0.3 * w])
        r = np.full(2, 0.06)
        out = u / np.linalg.norm(u) - w / np.linalg.norm(w)  # away from both links
        out /= np.linalg.norm(out)
        C = joint + rng.uniform(0.05, 0.3, (20, 1)) * (out + 0.5 * rng.normal(size=(20, 3)))
        R = np.full(20, 0.04)
        got, want = both_paths(A, B, r, C, R, inverse_lengths2(A, B), r[:, None] + R)
        assert_same(got, want)
        assert kernel_decides(A, B, r, C, R)
        tie = ((C - joint) @ u >= 0.0) & ((C - joint) @ w <= 0.0)  # both feet at the joint
        tied.extend(got[4][tie].tolist())
    assert len(tied) > 1000
    assert 0.05 < np.mean(tied) < 0.95  # rounding picked either link: the test can tell


def test_kernel_leaves_degenerate_cases_to_numpy() -> None:
    A = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.5, 0.5, 0.5]])
    B = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.5, 0.5, 0.5]])  # the last: a point
    r = np.array([0.05, 0.04, 0.03])
    C = np.array([[0.2, 0.1, 0.4], [0.0, 0.0, 0.5], [0.6, 0.6, 0.6]])
    R = np.array([0.02, 0.03, 0.01])
    assert not kernel_decides(A, B, r, C, R)  # centre 1 on capsule 0's axis
    got, want = both_paths(A, B, r, C, R, None, None)
    assert_same(got, want)
    assert got[4][1] == 0 and abs(got[3][1] @ (B[0] - A[0])) < 1e-12  # normal orthogonal to it
    assert np.linalg.norm(got[3][1]) == pytest.approx(1.0)
    assert kernel_decides(A, B, r, C[[0, 2]], R[[0, 2]])  # the zero-length capsule is fine
    nan = C.copy()
    nan[0, 2] = np.nan
    assert not kernel_decides(A, B, r, nan, R)
    assert_same(*both_paths(A, B, r, nan, R, None, None))
    # Not float64 ndarrays, or broadcasting shapes: numpy's rules on both paths.
    for args in (
        (A.astype(np.float32), B, r, C, R),
        (A, B, r, C.astype(int), R),
        (A, B, r, np.ma.masked_array(C), R),
        (A, B[:1], r, C, R),  # one shared end, broadcast
        (A, B, r, C, R, inverse_lengths2(A, B)[:1]),
        (A, B, r, C, R, None, r[:, None] + R[:1]),  # one column, broadcast
    ):
        assert_same(*both_paths(*args))


@pytest.mark.parametrize(
    "args",
    [
        (np.zeros((2, 3)), np.ones((2, 3)), np.ones(2), np.empty((0, 3)), np.empty(0)),  # m = 0
        (np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.zeros((1, 3)), np.ones(1)),  # k = 0
        (np.zeros((2, 3)), np.ones((2, 3)), np.ones(2), np.zeros((1, 2)), np.ones(1)),  # (m, 2)
    ],
)
def test_both_paths_raise_alike(args: tuple[np.ndarray, ...]) -> None:
    errors = []
    for compiled in (True, False):
        with pytest.raises(ValueError) as info:
            capsules_vs_spheres(*args, compiled=compiled)
        errors.append(str(info.value))
    assert errors[0] == errors[1]


def test_the_switch_selects_the_path() -> None:
    with compiled_kernels(False):
        assert batch_sphere_kernel() is None
    with compiled_kernels(True):
        assert batch_sphere_kernel() is _build_batch_sphere_kernel()
