"""Time laws: exact boundary conditions, derivatives against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import elbowroom.trajectory as tj
from elbowroom.errors import ElbowroomError, InputError

LAWS = [
    tj.Cubic(),
    tj.Quintic(),
    tj.Trapezoid(),
    tj.Trapezoid(0.5),
    tj.Trapezoid(0.1),
    tj.DoubleS(),
    tj.DoubleS(0.5, 0.5),
    tj.DoubleS(0.2, 0.1),
]
IDS = [f"{law.name}-{i}" for i, law in enumerate(LAWS)]


@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_boundary_conditions_exact(law: tj.TimeLaw) -> None:
    p, dp, ddp = law(np.array([0.0, 1.0]))
    assert p[0] == 0.0 and p[1] == 1.0
    assert dp[0] == 0.0 and dp[1] == 0.0
    # The law itself, just inside the ends: velocity starts from rest.
    _, dp_in, ddp_in = law(np.array([1e-300, 1.0 - 1e-16]))
    assert abs(dp_in[0]) < 1e-12 and abs(dp_in[1]) < 1e-12
    if law.name in ("quintic", "jerk"):
        assert abs(ddp_in[0]) < 1e-12 and abs(ddp_in[1]) < 1e-12
    # Held outside [0, 1].
    p, dp, ddp = law(np.array([-0.5, 1.5]))
    assert p.tolist() == [0.0, 1.0] and not dp.any() and not ddp.any()


@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_derivatives_match_finite_differences(law: tj.TimeLaw) -> None:
    rng = np.random.default_rng(0)
    h = 1e-6
    u = rng.uniform(0.01, 0.99, 2000)
    breaks = getattr(law, "_breaks", np.array([]))
    if len(breaks):
        u = u[np.min(np.abs(u[:, None] - breaks[None, :]), axis=1) > 10 * h]
    p_plus, dp_plus, ddp_plus = law(u + h)
    p_minus, dp_minus, ddp_minus = law(u - h)
    _, dp, ddp = law(u)
    assert np.abs((p_plus - p_minus) / (2 * h) - dp).max() < 1e-7
    assert np.abs((dp_plus - dp_minus) / (2 * h) - ddp).max() < 1e-7
    assert np.abs((ddp_plus - ddp_minus) / (2 * h) - law.jerk(u)).max() < 1e-7 * max(
        1.0, law.peaks.jerk if np.isfinite(law.peaks.jerk) else 1.0
    )


@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_peaks_are_the_true_maxima(law: tj.TimeLaw) -> None:
    u = np.linspace(0.0, 1.0, 200001)
    _, dp, ddp = law(u)
    assert np.abs(dp).max() == pytest.approx(law.peaks.velocity, rel=1e-9)
    # (the cubic peaks at the ends, where the samples stop 5e-6 short)
    assert np.abs(ddp[1:-1]).max() == pytest.approx(law.peaks.acceleration, rel=2e-5)
    assert np.all(np.diff(law(u)[0]) >= -1e-15), "monotone"


def test_closed_forms() -> None:
    s = np.linspace(0, 1, 11)
    np.testing.assert_allclose(tj.cubic(s)[0], 3 * s**2 - 2 * s**3, atol=1e-15)
    np.testing.assert_allclose(tj.quintic(s)[0], 10 * s**3 - 15 * s**4 + 6 * s**5, atol=1e-15)
    np.testing.assert_allclose(tj.quintic(s)[1], 30 * s**2 - 60 * s**3 + 30 * s**4, atol=1e-13)
    np.testing.assert_allclose(tj.quintic(s)[2], 60 * s - 180 * s**2 + 120 * s**3, atol=1e-12)


def test_adams_step_functions() -> None:
    t = np.array([-1.0, 0.5, 1.0, 2.0, 3.0, 4.0])
    v = tj.step(t, 1.0, 2.0, 3.0, 6.0)
    assert v[0] == 2.0 and v[1] == 2.0 and v[4] == 6.0 and v[5] == 6.0
    assert v[3] == pytest.approx(4.0)
    h = 1e-6
    for fn in (tj.step, tj.step5):
        x = np.linspace(1.1, 2.9, 50)
        d1 = fn(x, 1.0, 2.0, 3.0, 6.0, order=1)
        fd = (fn(x + h, 1.0, 2.0, 3.0, 6.0) - fn(x - h, 1.0, 2.0, 3.0, 6.0)) / (2 * h)
        assert np.abs(d1 - fd).max() < 1e-7
        d2 = fn(x, 1.0, 2.0, 3.0, 6.0, order=2)
        fd2 = (fn(x + h, 1.0, 2.0, 3.0, 6.0, order=1) - fn(x - h, 1.0, 2.0, 3.0, 6.0, order=1)) / (
            2 * h
        )
        assert np.abs(d2 - fd2).max() < 1e-7
    with pytest.raises(InputError, match="t1"):
        tj.step(0.0, 1.0, 0.0, 1.0, 1.0)


def test_time_optimal_profiles_touch_their_limits() -> None:
    law, T = tj.DoubleS.for_limits(1.0, velocity=2.0, acceleration=5.0, jerk=50.0)
    assert law.peaks.velocity / T == pytest.approx(
        2.0
    ) or law.peaks.acceleration / T**2 == pytest.approx(5.0)
    assert law.peaks.velocity / T <= 2.0 + 1e-12
    assert law.peaks.acceleration / T**2 <= 5.0 + 1e-12
    assert law.peaks.jerk / T**3 <= 50.0 + 1e-9
    law, T = tj.Trapezoid.for_limits(0.1, velocity=2.0, acceleration=5.0)  # triangular
    assert law.accel_fraction == 0.5
    assert pytest.approx(2 * np.sqrt(0.1 / 5.0)) == T


def test_bad_profile_and_fractions() -> None:
    with pytest.raises(ElbowroomError, match="unknown profile 'quintc'"):
        tj.time_law("quintc")
    with pytest.raises(InputError, match="accel_fraction"):
        tj.Trapezoid(0.7)
    with pytest.raises(InputError, match="jerk_fraction"):
        tj.DoubleS(0.2, 0.0)
