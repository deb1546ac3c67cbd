"""The momentum disturbance observer: options, the residual's law, and the seed under model error.

- On the ideal plant (the controller's own model) the estimate stays below 1e-5 N m.
- A constant unmodelled joint torque is estimated as ``tau_d (1 - exp(-K_O t))``: within
  1e-5 of ``|tau_d|`` at one, two and three time constants ``1/K_O``.
- Viscous friction on the plant: the estimate is the true friction torque through the
  first-order filter of bandwidth ``K_O``, within 1e-4 of its largest value.
- The bound ``max_fraction * tau_max`` holds; the compiled and numpy updates agree to 1e-12.
- The seed's experiment on the MuJoCo plant with 1 N m s/rad + 1 N m of unmodelled
  friction, or an unmodelled 2 kg payload, and the observer on: every variant
  completes, no collision, at least 30 mm of clearance.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from elbowroom.control.disturbance import MomentumObserver, Observer
from elbowroom.control.osc import InverseDynamicsController
from elbowroom.errors import ElbowroomError, InputError
from elbowroom.scenario import load_scenario, run_scenario
from elbowroom.scenario.build import Setup, build_setup
from elbowroom.sim import IdealPlant
from elbowroom.sim.plant import Friction

K_O = 50.0  # [1/s]: time constant 20 ms, so that three of them fit in 60 periods


@pytest.fixture(scope="module")
def setup() -> Setup:
    """The seed's experiment, variant C (its reference, start and ball)."""
    return build_setup(load_scenario("seed", ["sim.plant=ideal"]).variant("C"))


class ConstantTorquePlant(IdealPlant):
    """The ideal plant with an unmodelled constant joint torque ``tau_d`` (n,) [N m]."""

    def __init__(self, *args: Any, tau_d: np.ndarray, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.tau_d = tau_d

    def acceleration(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return super().acceleration(q, dq, tau + self.tau_d)


def _run(setup: Setup, plant: IdealPlant, steps: int, **observer: Any) -> dict[str, np.ndarray]:
    """The inverse-dynamics controller with the observer on ``plant``: per period the
    estimate ``r`` (steps, n), the state at the period's start and the torque sent."""
    opts = replace(setup.control, observer=Observer(enabled=True, **observer))
    ctl = InverseDynamicsController(setup.robot, setup.reference, opts)
    plant.reset(setup.q0, setup.dq0)
    ctl.reset(setup.q0)
    dt = ctl.period
    out: dict[str, list[np.ndarray]] = {"r": [], "q": [], "dq": [], "tau": []}
    for k in range(steps):
        q, dq = plant.state()
        cmd = ctl.step(k * dt, q, dq, setup.obstacles)
        assert ctl.observer is not None and cmd.tau is not None
        out["r"].append(ctl.observer.estimate.copy())
        out["q"].append(q)
        out["dq"].append(dq)
        out["tau"].append(cmd.tau)
        plant.step(cmd.tau, dt)
    return {k: np.array(v) for k, v in out.items()}


# ------------------------------------------------------------------------- options
def test_off_by_default(setup: Setup) -> None:
    assert Observer().enabled is False
    ctl = InverseDynamicsController(setup.robot, setup.reference, setup.control)
    assert setup.control.observer == Observer() and ctl.observer is None


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"bandwidth": 0.0}, "control.observer.bandwidth"),
        ({"bandwidth": -5.0}, "control.observer.bandwidth"),
        ({"bandwidth": math.inf}, "control.observer.bandwidth"),
        ({"bandwidth": "fast"}, "control.observer.bandwidth"),
        ({"max_fraction": 0.0}, "control.observer.max_fraction"),
        ({"max_fraction": 1.5}, "control.observer.max_fraction"),
        ({"max_fraction": math.nan}, "control.observer.max_fraction"),
        ({"enabled": "yes"}, "control.observer.enabled"),
    ],
)
def test_bad_options_name_the_key(kwargs: dict[str, Any], key: str) -> None:
    with pytest.raises(InputError) as err:
        Observer(**kwargs)
    assert err.value.field == key and str(err.value).startswith(key)


def test_bandwidth_beyond_the_period_is_refused() -> None:
    from elbowroom.control.config import ControlOptions

    ControlOptions(period=0.01, observer=Observer(bandwidth=5000.0))  # disabled: not checked
    with pytest.raises(InputError, match=r"control.observer.bandwidth: must be <= 1 / control"):
        ControlOptions(period=0.01, observer=Observer(enabled=True, bandwidth=200.0))


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("control.observer.bandwidth=-1.0", "control.observer.bandwidth"),
        ("control.observer.max_fraction=2.0", "control.observer.max_fraction"),
        ("control.observer.enabled=3", "control.observer.enabled"),
        ("control.observer.gain=1.0", "control.observer.gain"),
    ],
)
def test_scenario_keys_are_validated(override: str, key: str) -> None:
    with pytest.raises(ElbowroomError, match=key.replace(".", r"\.")):
        load_scenario("seed", [override], check=False)


def test_scenario_keys_reach_the_options() -> None:
    s = load_scenario(
        "seed",
        [
            "control.observer.enabled=true",
            "control.observer.bandwidth=120.0",
            "control.observer.max_fraction=0.5",
        ],
    )
    opts = build_setup(s.variant("A")).control.observer
    assert opts == Observer(enabled=True, bandwidth=120.0, max_fraction=0.5)
    with pytest.raises(ElbowroomError, match=r"control\.observer\.bandwidth: must be <= 1 / "):
        load_scenario("seed", ["control.observer.enabled=true", "control.period=0.01"])


def test_a_velocity_controller_refuses_the_observer() -> None:
    with pytest.raises(ElbowroomError, match=r"control\.observer\.enabled: the 'velocity'"):
        load_scenario("seed", ["control.observer.enabled=true", "control.controller=velocity"])


# ------------------------------------------------------------------------- the law
def test_no_model_error_gives_no_estimate(setup: Setup) -> None:
    """The seed's motion (1.5 s: the reference speeds up, the self-motion starts) on the
    controller's own model: the residual is the trapezoid rule's error only."""
    log = _run(setup, IdealPlant(setup.robot, setup.obstacles), 1500, bandwidth=K_O)
    assert np.abs(log["dq"]).max() > 0.1  # the arm moves
    assert np.abs(log["r"]).max() < 1e-5


def test_constant_torque_is_estimated_with_the_time_constant(setup: Setup) -> None:
    tau_d = np.array([3.0, -4.0, 2.0, -1.5, 0.8, -0.6, 0.2])
    plant = ConstantTorquePlant(setup.robot, setup.obstacles, tau_d=tau_d)
    log = _run(setup, plant, 500, bandwidth=K_O)
    r, dt = log["r"], setup.control.period
    for n_tau in (1, 2, 3):
        k = round(n_tau / (K_O * dt))  # period k starts at t = k dt = n_tau / K_O
        expected = tau_d * (1.0 - math.exp(-n_tau))
        np.testing.assert_allclose(r[k], expected, atol=1e-5 * np.abs(tau_d).max())
    np.testing.assert_allclose(r[-1], tau_d, atol=1e-5 * np.abs(tau_d).max())


def test_viscous_friction_is_estimated_through_the_filter(setup: Setup) -> None:
    """Unmodelled ``F_v q'`` on the proximal joints (the distal ones are too light for
    the ideal plant's RK4 with friction): the estimate is ``-F_v q'`` (its mean over each
    period) through ``r_k = r_{k-1} + alpha (w_k - r_{k-1})``, ``alpha = 1 - exp(-K_O T)``."""
    F_v = np.array([1.0, 1.0, 0.5, 0.5, 0.0, 0.0, 0.0])
    plant = IdealPlant(setup.robot, setup.obstacles, friction=Friction(viscous=F_v), substeps=4)
    log = _run(setup, plant, 2500, bandwidth=K_O)
    dq, r = log["dq"], log["r"]
    alpha = -math.expm1(-K_O * setup.control.period)
    expected = np.zeros_like(r)
    for k in range(2, len(r)):
        w = -F_v * 0.5 * (dq[k] + dq[k - 1])
        expected[k] = expected[k - 1] + alpha * (w - expected[k - 1])
    scale = np.abs(expected).max()
    assert scale > 0.1  # the friction matters
    np.testing.assert_allclose(r, expected, atol=1e-4 * scale)
    assert np.abs(r[:, 4:]).max() < 1e-4 * scale  # no friction there, no estimate


def test_the_bound_holds(setup: Setup) -> None:
    tau_d = np.array([3.0, -4.0, 2.0, -1.5, 0.8, -0.6, 0.2])
    plant = ConstantTorquePlant(setup.robot, setup.obstacles, tau_d=tau_d)
    log = _run(setup, plant, 300, bandwidth=K_O, max_fraction=0.02)
    bound = 0.02 * setup.robot.tau_max  # 2, 2, 1.2, 1.2, 0.4, 0.4, 0.4 N m
    np.testing.assert_allclose(log["r"][-1], np.clip(tau_d, -bound, bound), atol=1e-3)
    assert np.all(np.abs(log["r"]) <= bound + 1e-12)


def test_compiled_and_numpy_updates_agree(setup: Setup) -> None:
    from elbowroom.geometry.compiled import numba_enabled

    if not numba_enabled():
        pytest.skip("numba is off")
    rng = np.random.default_rng(7)
    opts = Observer(enabled=True, bandwidth=K_O, max_fraction=0.05)
    a = MomentumObserver(setup.robot, opts, 1e-3, compiled=True)
    b = MomentumObserver(setup.robot, opts, 1e-3, compiled=False)
    assert a._kernel is not None and b._kernel is None
    q = setup.q0.copy()
    for _ in range(50):
        dq = rng.uniform(-1.0, 1.0, 7)
        q = q + 1e-3 * dq
        np.testing.assert_allclose(a.update(q, dq), b.update(q, dq), rtol=0, atol=1e-12)
        tau = rng.uniform(-150.0, 150.0, 7)  # beyond tau_max too: clipped by both
        a.applied(tau)
        b.applied(tau)
    assert np.abs(a.estimate).max() > 0.1


# ------------------------------------------------------------------ the seed, MuJoCo
@pytest.mark.parametrize(
    "error",
    [
        ("sim.friction.viscous=1.0", "sim.friction.coulomb=1.0"),
        ("sim.payload.mass=2.0",),
    ],
    ids=["friction", "payload"],
)
def test_seed_with_model_error_completes_with_the_observer(
    error: tuple[str, ...], tmp_path: Path
) -> None:
    scenario = load_scenario("seed", [*error, "control.observer.enabled=true"])
    result = run_scenario(scenario, tmp_path, plant="mujoco", progress=False, figures=False)
    assert result.ok, result.errors
    for name, run in result.runs.items():
        m = run.metrics
        assert m["completed"] is True, (name, m)
        assert m["collisions"] == 0, (name, m["collisions"])
        assert m["min_distance_m"] >= 0.030, (name, m["min_distance_m"])
