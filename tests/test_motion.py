"""Obstacle motions: positions, velocities and accelerations against finite differences and definitions."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from elbowroom.errors import ElbowroomError, InputError
from elbowroom.scene.motion import Circle, ConstantVelocity, Static, Waypoints

H = 1e-6


def fd_velocity(motion: Any, t: float) -> np.ndarray:
    return (motion.state(t + H)[0] - motion.state(t - H)[0]) / (2 * H)


def fd_acceleration(motion: Any, t: float) -> np.ndarray:
    return (motion.state(t + H)[1] - motion.state(t - H)[1]) / (2 * H)


MOTIONS = [
    Static([0.1, 0.2, 0.3]),
    ConstantVelocity([0.1, -0.2, 0.05], start=[0.0, 0.5, 0.5], t0=1.0),
    Waypoints([0.0, 1.0, 2.5, 4.0], [[0, 0, 0], [0.3, 0.1, 0.2], [0.3, 0.4, 0.0], [0, 0, 0.5]]),
    Circle([0.4, 0.0, 0.6], 0.2, period=2.0, axis=[0.0, 1.0, 1.0], phase=0.3),
]


@pytest.mark.parametrize("motion", MOTIONS, ids=lambda m: type(m).__name__)
def test_velocity_and_acceleration_match_finite_differences(motion: Any) -> None:
    for t in np.linspace(-0.7, 4.7, 41):
        if isinstance(motion, Waypoints) and np.min(np.abs(t - motion.times)) < 1e-3:
            continue  # acceleration jumps at knots (C2 only inside a segment is not promised)
        _, v = motion.state(t)
        np.testing.assert_allclose(v, fd_velocity(motion, t), atol=1e-6)
        np.testing.assert_allclose(motion.acceleration(t), fd_acceleration(motion, t), atol=1e-5)


def test_waypoints_pass_through_their_points_and_rest_at_the_ends() -> None:
    w = MOTIONS[2]
    assert isinstance(w, Waypoints)
    for t, p in zip(w.times, w.positions, strict=True):
        np.testing.assert_allclose(w.state(float(t))[0], p, atol=1e-12)
    for t in (w.times[0], w.times[-1], -3.0, 10.0):
        np.testing.assert_allclose(w.state(float(t))[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(w.state(-3.0)[0], w.positions[0])
    np.testing.assert_allclose(w.state(10.0)[0], w.positions[-1])
    # Position and velocity are continuous at every knot.
    for t in w.times[1:-1]:
        lo, hi = w.state(float(t) - 1e-9), w.state(float(t) + 1e-9)
        np.testing.assert_allclose(lo[0], hi[0], atol=1e-8)
        np.testing.assert_allclose(lo[1], hi[1], atol=1e-6)


def test_circle_geometry() -> None:
    c = MOTIONS[3]
    assert isinstance(c, Circle)
    n = np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0)
    for t in np.linspace(0.0, 2.0, 17):
        p, v = c.state(float(t))
        r = p - c.center
        assert np.linalg.norm(r) == pytest.approx(0.2, abs=1e-12)
        assert abs(r @ n) < 1e-12  # in the plane normal to the axis
        assert np.linalg.norm(v) == pytest.approx(0.2 * 2 * math.pi / 2.0, abs=1e-12)
        assert np.cross(r, v) @ n > 0  # counter-clockwise about the axis
    np.testing.assert_allclose(c.state(0.1)[0], c.state(2.1)[0], atol=1e-12)  # periodic


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: Waypoints([0.0, 1.0, 1.0], np.zeros((3, 3))), "waypoints.times[2]"),
        (lambda: Waypoints([0.0, 2.0, 1.0], np.zeros((3, 3))), "waypoints.times[2]"),
        (lambda: Waypoints([0.0], np.zeros((1, 3))), "waypoints.times"),
        (lambda: Waypoints([0.0, 1.0], np.zeros((3, 3))), "waypoints.positions"),
        (lambda: Waypoints([0.0, 1.0], [[0, 0, 0], [np.nan, 0, 0]]), "waypoints.positions"),
        (lambda: Waypoints([0.0, np.inf], np.zeros((2, 3))), "waypoints.times"),
        (lambda: ConstantVelocity([np.nan, 0, 0]), "constant_velocity.velocity"),
        (lambda: ConstantVelocity([0, 0, 0], start=[0, 0]), "constant_velocity.start"),
        (lambda: Static([0, np.inf, 0]), "static.position"),
        (lambda: Circle([0, 0, 0], -1.0, 1.0), "circle.radius"),
        (lambda: Circle([0, 0, 0], 1.0, 0.0), "circle.period"),
        (lambda: Circle([0, 0, 0], 1.0, 1.0, axis=[0, 0, 0]), "circle.axis"),
        (lambda: Circle([0, np.nan, 0], 1.0, 1.0), "circle.center"),
        (lambda: Static().state(0.0), "static.position"),
    ],
)
def test_bad_motions_raise_input_errors(build: Any, field: str) -> None:
    with pytest.raises(InputError) as err:
        build()
    assert err.value.field == field
    assert isinstance(err.value, ElbowroomError)
