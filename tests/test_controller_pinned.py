"""Pinned controller outputs: every controller's step, on fixed states, against values
recorded from the code as it was before the hot-path optimizations (tests/data/controller_pinned.npz),
re-recorded only for the deliberate changes of behaviour the CHANGELOG lists (the
emergency's yield without its null-space part; joint velocity limits; the task error a
safe hold added blending out after it; the resume check of a position task holding the
end-effector point only).

Each case is a closed loop whose states are rebuilt from the *recorded* commands
(the plant integrates the pinned torque, or follows the pinned position command),
so the controller sees exactly the states it saw when the values were recorded,
whatever it computes now. Every output of every step is compared to 1e-12:
the command, every StepInfo field, and the obstacle query behind it. A nearest capsule
may be the other one of an exact tie (two capsules meeting at the joint nearest the
obstacle: rounding on another CPU or library build picks either), checked as a tie.

Regenerate only on purpose (a deliberate change of behaviour), from the repository root::

    python tests/test_controller_pinned.py --record
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import elbowroom as er
from elbowroom.control.base import Status
from elbowroom.control.baselines import GradientProjection, NoAvoidance, VelocityDamperQP
from elbowroom.control.config import Avoidance, ControlOptions, Emergency
from elbowroom.control.kinematic import VelocityController
from elbowroom.control.osc import InverseDynamicsController
from elbowroom.geometry.shapes import Box, Capsule, PointCloud, Sphere
from elbowroom.jit import compiled_kernels
from elbowroom.jit import numba_imports as _numba_imports
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, Waypoints, obstacle_set
from elbowroom.scene.proximity import arm_geometry

DATA = Path(__file__).parent / "data" / "controller_pinned.npz"
DT = 1e-3
SPARSE = 7  # poses and witness points are pinned on every 7th step (and the NaN step)
STATUS = {s: i for i, s in enumerate(Status)}
Q7 = np.radians([10, 40, -20, 70, 15, 30, 0])
Q_ELBOW = np.radians([0, 50, 0, 25, 0, 40, 0])

_ROBOTS: dict[str, er.Robot] = {}


def robot(name: str) -> er.Robot:
    if name not in _ROBOTS:
        _ROBOTS[name] = er.load_robot(name)
    return _ROBOTS[name]


def line(r: er.Robot, q: np.ndarray, delta: list[float], T: float, offset: Any = None) -> Any:
    start = r.fk(q)
    if offset is not None:
        start = start.copy()
        start[:3, 3] += offset
    end = start.copy()
    end[:3, 3] += delta
    return er.plan_line(start, end, T)


def beside_elbow(r: er.Robot, q: np.ndarray, gap: float, radius: float = 0.03) -> np.ndarray:
    S, E, W = r.srs_points(q)
    u = (W - S) / np.linalg.norm(W - S)
    e = (E - S) - ((E - S) @ u) * u
    tangent = np.cross(u, e / np.linalg.norm(e))
    return np.asarray(E + (0.05 + radius + gap) * tangent)


def mid_capsule(r: er.Robot, q: np.ndarray) -> np.ndarray:
    a, b, _ = arm_geometry(r).capsules_world(q)
    return np.asarray(0.5 * (a[len(a) // 2] + b[len(b) // 2]))


# Each case: (controller, q0, steps, obstacles, NaN step or -1, kind "torque" | "velocity").
Case = tuple[Any, np.ndarray, int, Any, int]


def case_bench() -> Case:
    """benchmarks/bench_controller.py: seed7, pose task, two drifting spheres."""
    r = robot("seed7")
    ctl = InverseDynamicsController(r, line(r, Q7, [0.1, -0.08, 0.05], 6.0))
    mid = mid_capsule(r, Q7)
    obs = obstacle_set(
        [
            Obstacle(
                Sphere(mid + np.array([0.0, 0.0, 0.11]), 0.03), ConstantVelocity([0.0, 0.004, 0.0])
            ),
            Obstacle(
                Sphere(mid + np.array([0.0, 0.2, 0.0]), 0.03), ConstantVelocity([0.003, 0.0, 0.0])
            ),
        ]
    )
    return ctl, Q7, 600, obs, -1


def case_emergency() -> Case:
    """A ball dives onto the forearm: enter emergency, stop, leave, resume."""
    r = robot("seed7")
    ctl = InverseDynamicsController(
        r,
        line(r, Q7, [0.06, 0.0, 0.0], 1.0),
        ControlOptions(emergency=Emergency(stop_time=0.1, hold_time=0.1)),
    )
    _, E, W = r.srs_points(Q7)
    mid = 0.5 * (E + W)
    away = mid + np.array([0.0, 0.0, 0.35])
    close = mid + np.array([0.0, 0.0, 0.05 + 0.03 + 0.004])
    ball = Obstacle(
        Sphere(away, 0.03), Waypoints([0.0, 0.15, 0.45, 0.6, 0.8], [away, close, close, away, away])
    )
    return ctl, Q7, 1100, obstacle_set([ball]), -1


def case_panda_mixed() -> Case:
    """panda (r = 1, no arm angle): sphere, capsule, box and point cloud, given as a list."""
    r = robot("panda")
    q0 = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8])
    ctl = InverseDynamicsController(r, line(r, q0, [0.05, 0.03, -0.04], 0.5))
    mid = mid_capsule(r, q0)
    rng = np.random.default_rng(7)
    cloud = mid + np.array([0.0, -0.12, 0.0]) + 0.02 * rng.standard_normal((40, 3))
    obs = [
        Obstacle(
            Sphere(mid + np.array([0.0, 0.0, 0.1]), 0.03), ConstantVelocity([0.0, 0.01, -0.02])
        ),
        Obstacle(
            Capsule(mid + np.array([0.1, 0.1, -0.05]), mid + np.array([0.1, 0.1, 0.05]), 0.02)
        ),
        Obstacle(
            Box(mid + np.array([-0.12, 0.0, 0.0]), [0.03, 0.04, 0.05]),
            ConstantVelocity([0.02, 0, 0]),
        ),
        Obstacle(PointCloud(cloud)),
        Sphere(mid + np.array([0.4, 0.4, 0.4]), 0.05),
    ]
    return ctl, q0, 400, obs, -1


def case_seed5_first_order() -> Case:
    """seed5, position task (r = 2: Procrustes alignment), M_N = 0, a spring K_N."""
    r = robot("seed5")
    q0 = np.radians([10, 40, -20, 70, 15])
    ctl = InverseDynamicsController(
        r,
        line(r, q0, [0.03, 0.02, 0.0], 0.4),
        ControlOptions(avoidance=Avoidance(M_N=0.0, D_N=2.0, K_N=3.0)),
    )
    mid = mid_capsule(r, q0)
    obs = obstacle_set([Obstacle(Sphere(mid + np.array([0.0, 0.07, 0.0]), 0.02))])
    return ctl, q0, 400, obs, -1


def case_saturation_nan() -> Case:
    """A reference 5 cm off: the torque saturates; a NaN state at step 100 (safe hold)."""
    r = robot("seed7")
    ctl = InverseDynamicsController(r, line(r, Q7, [0.0, 0.02, 0.0], 0.3, offset=[0.05, 0, 0]))
    return (
        ctl,
        Q7,
        300,
        obstacle_set([Obstacle(Sphere(mid_capsule(r, Q7) + np.array([0, 0, 0.1]), 0.03))]),
        100,
    )


def case_velocity() -> Case:
    r = robot("seed7")
    ctl = VelocityController(r, line(r, Q_ELBOW, [0.0, 0.0, 0.01], 1.0))
    obs = obstacle_set([Obstacle(Sphere(beside_elbow(r, Q_ELBOW, 0.015), 0.03))])
    return ctl, Q_ELBOW, 500, obs, 200


def case_gradient() -> Case:
    r = robot("seed7")
    ctl = GradientProjection(r, line(r, Q_ELBOW, [0.0, 0.0, 0.01], 1.0))
    obs = obstacle_set([Obstacle(Sphere(beside_elbow(r, Q_ELBOW, 0.015), 0.03))])
    return ctl, Q_ELBOW, 400, obs, -1


def case_no_avoidance() -> Case:
    r = robot("seed7")
    ctl = NoAvoidance(r, line(r, Q_ELBOW, [0.0, 0.0, 0.01], 1.0))
    obs = obstacle_set([Obstacle(Sphere(beside_elbow(r, Q_ELBOW, 0.015), 0.03))])
    return ctl, Q_ELBOW, 300, obs, -1


def case_qp() -> Case:
    r = robot("seed7")
    start = beside_elbow(r, Q_ELBOW, 0.06)
    _, E, _ = r.srs_points(Q_ELBOW)
    target = E + (start - E) * 0.55
    ball = Obstacle(Sphere(start, 0.03), Waypoints([0.0, 0.3, 0.5], [start, target, target]))
    ctl = VelocityDamperQP(r, line(r, Q_ELBOW, [0.0, 0.0, 0.01], 1.0))
    return ctl, Q_ELBOW, 400, obstacle_set([ball]), -1


def case_iiwa_free() -> Case:
    """iiwa14, no obstacles at all."""
    r = robot("iiwa14")
    q0 = np.radians([0, 40, 0, -60, 0, 50, 0])
    ctl = InverseDynamicsController(r, line(r, q0, [0.05, 0.0, 0.05], 0.3))
    return ctl, q0, 300, (), -1


CASES: dict[str, Callable[[], Case]] = {
    "bench": case_bench,
    "emergency": case_emergency,
    "panda_mixed": case_panda_mixed,
    "seed5_first_order": case_seed5_first_order,
    "saturation_nan": case_saturation_nan,
    "velocity": case_velocity,
    "gradient": case_gradient,
    "no_avoidance": case_no_avoidance,
    "qp": case_qp,
    "iiwa_free": case_iiwa_free,
}

FLOAT_FIELDS = ("distances", "forces", "f_N", "dx_N", "psi", "speed", "tau", "ee_error")
FLAG_FIELDS = ("emergency", "saturated", "invalid_state")
#: Fields pinned under an earlier name (StepInfo.tau is now traj_time).
ATTRIBUTE = {"tau": "traj_time"}
PROX_FIELDS = ("distance", "point_arm", "point_obstacle", "normal", "velocity_obstacle")
PROX_INTS = ("link", "capsule", "joint")


def run(
    name: str, pinned: dict[str, np.ndarray] | None = None, states: list[Any] | None = None
) -> dict[str, np.ndarray]:
    """Run case ``name``; with ``pinned``, the plant follows the pinned commands. With
    ``states``, it receives ``(controller, obstacles, [(q, t) of each step's query])``."""
    ctl, q0, steps, obs, nan_step = CASES[name]()
    r = ctl.robot
    velocity = ctl.mode == "velocity"
    ctl.reset(q0)
    q, dq = q0.copy(), np.zeros(r.n)
    log: dict[str, list[Any]] = {}

    def put(key: str, value: Any) -> None:
        log.setdefault(key, []).append(np.array(value, copy=True))

    queried: list[tuple[np.ndarray, float] | None] = []  # per step: the query's state
    if states is not None:
        states.extend((ctl, obs, queried))
    last_prox, last_state = None, None

    for k in range(steps):
        q_in = q.copy()
        if k == nan_step:
            q_in[2] = np.nan
        cmd = ctl.step(k * DT, q_in, dq, obs)
        info = cmd.info
        if velocity:
            put("dq_cmd", cmd.dq_cmd)
            put("q_cmd", cmd.q_cmd)
        else:
            put("cmd_tau", cmd.tau)
        for f in (*FLOAT_FIELDS, *FLAG_FIELDS):
            put(f, getattr(info, ATTRIBUTE.get(f, f)))
        put("status", STATUS[info.status])
        prox = ctl.last_proximity  # (after a NaN state: the previous step's, unchanged)
        if prox is not None and prox is not last_prox:
            last_prox, last_state = prox, (q_in.copy(), float(prox.t))
        queried.append(last_state)
        for f in PROX_INTS:
            put("prox_" + f, np.zeros(0, dtype=np.intp) if prox is None else getattr(prox, f))
        if k % SPARSE == 0 or k == nan_step:  # the bulky fields, on every SPARSE-th step
            put("x_d", info.x_d)
            put("x", info.x)
            for f in PROX_FIELDS:
                put("prox_" + f, np.zeros(0) if prox is None else getattr(prox, f))
        # The plant: from the pinned command when replaying, else from this one.
        if velocity:
            dq = (pinned["dq_cmd"][k] if pinned else cmd.dq_cmd).copy()
            q = (pinned["q_cmd"][k] if pinned else cmd.q_cmd).copy()
        else:
            tau = pinned["cmd_tau"][k] if pinned else cmd.tau
            ddq = r.forward_dynamics(q, dq, tau, friction=False)
            dq = dq + ddq * DT
            q = q + dq * DT
    out = {}
    for key, values in log.items():
        if len({v.shape for v in values}) == 1:
            out[key] = np.array(values)
        else:  # ragged (an invalid state reports no distances): flat values and sizes
            out[key] = np.concatenate([v.ravel() for v in values])
            out[key + "@size"] = np.array([v.size for v in values])
    return out


def _load() -> dict[str, dict[str, np.ndarray]]:
    raw = np.load(DATA)
    out: dict[str, dict[str, np.ndarray]] = {}
    for key in raw.files:
        case, field = key.split("/", 1)
        out.setdefault(case, {})[field] = raw[key]
    return out


@pytest.fixture(scope="module")
def pinned() -> dict[str, dict[str, np.ndarray]]:
    return _load()


PATHS = [
    pytest.param(False, id="numpy"),
    pytest.param(
        True,
        id="compiled",
        marks=pytest.mark.skipif(not _numba_imports(), reason="numba not installed"),
    ),
]


@pytest.mark.parametrize("compiled", PATHS)
@pytest.mark.parametrize("name", list(CASES))
def test_step_outputs_are_pinned(
    name: str, compiled: bool, pinned: dict[str, dict[str, np.ndarray]]
) -> None:
    """Both paths, the numpy one and the optional compiled one, give the pinned numbers."""
    ref = pinned[name]
    states: list[Any] = []
    with compiled_kernels(compiled):
        got = run(name, ref, states)
    assert set(got) == set(ref)
    ties = _tied_capsules(got, ref, *states)
    for key, expected in ref.items():
        actual = got[key]
        assert actual.shape == expected.shape, key
        if expected.dtype == bool or np.issubdtype(expected.dtype, np.integer):
            if key in ("prox_capsule", "prox_link", "prox_joint") and ties:
                expected = expected.copy()
                for (k, j), capsule in ties.items():  # the other capsule of an exact tie
                    expected[k, j] = capsule if key == "prox_capsule" else actual[k, j]
            np.testing.assert_array_equal(actual, expected, err_msg=f"{name}: {key}")
        else:
            # 1e-12 of the field's own scale: the compiled step factors J by QR where the
            # numpy one uses the SVD (both backward stable), so a small entry of a large
            # vector differs by rounding relative to the vector, not to itself.
            finite = expected[np.isfinite(expected)]
            scale = max(1.0, float(np.abs(finite).max())) if finite.size else 1.0
            np.testing.assert_allclose(
                actual, expected, rtol=1e-12, atol=1e-12 * scale, err_msg=f"{name}: {key}"
            )


def _tied_capsules(
    got: dict[str, np.ndarray], ref: dict[str, np.ndarray], ctl: Any, obs: Any, queried: list[Any]
) -> dict[tuple[int, int], int]:
    """Steps and obstacles whose nearest capsule differs from the pinned one only because
    two capsules are exactly as near (the obstacle's nearest arm point is the joint they
    share, so rounding picks one): ``{(step, obstacle): the capsule found}``. Anything else
    is not a tie, and fails here."""
    actual, expected = got["prox_capsule"], ref["prox_capsule"]
    if actual.shape != expected.shape or actual.ndim != 2:
        return {}
    ties: dict[tuple[int, int], int] = {}
    for k, j in zip(*np.nonzero(actual != expected), strict=True):
        geo = ctl.geometry
        ids = geo.capsule_ids
        q, t = queried[k]
        d = geo.pairs(q, obs, t).distance[:, j]
        a, e = int(actual[k, j]), int(expected[k, j])
        assert abs(d[a] - d[e]) <= 1e-12 and d[a] - d.min() <= 1e-12, (k, j, d, a, e)
        assert got["prox_link"][k, j] == ids[a, 1] and got["prox_joint"][k, j] == ids[a, 2]
        ties[(int(k), int(j))] = a
    return ties


# A few values written out, so that the pins do not rest on the data file alone.
LITERAL = {
    ("bench", 300): {
        "cmd_tau": [
            1.61332728197521,
            -14.166452137776258,
            2.074513965614176,
            -5.496731467550349,
            -0.2631340058395043,
            -0.3748082926785943,
            -1.6082195757683998e-05,
        ],
        "f_N": [2.0381739676073716],
        "distances": [0.02780490121387455, 0.0929275563476842],
        "forces": [95.78929390355181, 0.0],
        "dx_N": [1.587653370026683],
    },
    ("emergency", 125): {  # in emergency, saturated, repulsion in joint space
        "cmd_tau": [
            40.31973207827159,
            -19.737272236188765,
            -14.19122139263006,
            7.302231136741229,
            2.2525534608683992,
            -1.7991387591512402,
            0.02468455040945841,
        ],
        "f_N": [2.244390967453016],
        "distances": [0.012845725084030812],
        "forces": [347.0814578975313],
        "dx_N": [-0.5454854383882537],
    },
}


@pytest.mark.parametrize(("name", "step"), list(LITERAL))
def test_literal_values(name: str, step: int, pinned: dict[str, dict[str, np.ndarray]]) -> None:
    got = run(name, pinned[name])
    for key, expected in LITERAL[name, step].items():
        np.testing.assert_allclose(got[key][step], expected, rtol=1e-12, atol=1e-12, err_msg=key)
        np.testing.assert_array_equal(pinned[name][key][step], expected, err_msg=key)


def test_cases_cover_what_they_claim(pinned: dict[str, dict[str, np.ndarray]]) -> None:
    em = pinned["emergency"]
    assert em["emergency"].any() and not em["emergency"][-1]
    assert em["speed"].min() == 0.0
    assert pinned["saturation_nan"]["saturated"].any()
    assert pinned["saturation_nan"]["invalid_state"].sum() == 1
    assert pinned["velocity"]["invalid_state"].sum() == 1
    assert (pinned["bench"]["forces"] > 0).any()
    assert (pinned["panda_mixed"]["forces"] > 0).any()
    assert np.isnan(pinned["panda_mixed"]["psi"]).all()


def record() -> None:
    arrays = {}
    for name in CASES:
        for key, value in run(name).items():
            arrays[f"{name}/{key}"] = value
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {DATA} ({DATA.stat().st_size / 1024:.0f} KiB, {len(arrays)} arrays)")


if __name__ == "__main__":
    if "--record" in sys.argv:
        record()
    else:
        print(__doc__)
