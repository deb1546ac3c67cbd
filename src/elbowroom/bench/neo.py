"""The peer: NEO (Haviland & Corke, IEEE RA-L 6(2), 2021) on Robotics Toolbox for Python.

NEO is a reactive velocity controller: each period it solves one quadratic
program over ``x = [q', delta]`` (joint velocities and a 6-D task slack)::

    min  ½ x^T Q x + c^T x,   Q = diag(λ_q I_n, (1/e) I_6),   c = [-J_m; 0]
    s.t. J q' + delta = v                      (task, with slack)
         joint-limit velocity dampers          (robot.joint_velocity_damper)
         one collision velocity damper per link collision shape near an obstacle
                                               (robot.link_collision_damper)
         -q'_max <= q' <= q'_max,  |delta| <= 10

with ``J_m`` the manipulability Jacobian (``robot.jacobm``: maximising
manipulability in the null space), ``e`` the summed absolute task error and
``v`` the task velocity. It is written here from the paper's method on the
toolbox's public building blocks (its Panda model with collision primitives,
dampers and manipulability Jacobian; ``qpsolvers.solve_qp``); the task
velocity follows the same reference as elbowroom's controllers
(``v = x_d' + K e``) instead of the paper's servo to a fixed goal, and the
slack weight ``1/e`` is capped at ``1/E_MIN`` because a tracked reference keeps
``e`` near zero.

Everything a period needs is inside the timed :meth:`Neo.step`: the
reference sample, the toolbox's link transforms and scene graph update
(which places the collision shapes), the obstacle poses, forward kinematics,
Jacobians, the dampers and the QP solve.
"""

from __future__ import annotations

import gc
import importlib.util
import math
import time
from typing import Any

import numpy as np

from elbowroom.bench.cases import EPISODE, PERIOD, Case
from elbowroom.bench.timing import summarize

__all__ = ["INSTALL_HINT", "Neo", "missing", "neo_case"]

#: How to get the peer.
INSTALL_HINT = "pip install 'elbowroom[peers]' (roboticstoolbox-python with qpsolvers)"
#: Floor of the error in the slack weight 1/e.
E_MIN = 1e-3


def missing() -> str | None:
    """None when the peer can run, else what is missing (a module name)."""
    for module in ("roboticstoolbox", "spatialgeometry", "qpsolvers"):
        try:
            if importlib.util.find_spec(module) is None:
                return module
        except (ImportError, ValueError):
            return module
    try:
        import qpsolvers
    except ImportError:
        return "qpsolvers"
    if "quadprog" not in qpsolvers.available_solvers:
        return "quadprog (a qpsolvers backend)"
    return None


def _rotation_error(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] of ``R_d R^T`` (world frame)."""
    E = R_d @ R.T
    w = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = 0.5 * float(np.linalg.norm(w))
    c = 0.5 * (float(np.trace(E)) - 1.0)
    if s < 1e-9:
        return 0.5 * w
    out: np.ndarray = w * (0.5 * math.atan2(s, c) / s)
    return out


class Neo:
    """NEO's step on the toolbox's Panda, among the spheres of a :class:`~elbowroom.bench.cases.Case`.

    Args:
        case: a Panda case with sphere obstacles (world coordinates; the toolbox's
            Panda and elbowroom's share the base frame and the flange kinematics).
        di: influence distance [m] of the collision dampers; ds: their stopping
            distance [m]; xi: their gain. The paper's values by default.
        ps, pi: stopping and influence angles [rad] of the joint-limit dampers.
        lambda_q: weight of the joint velocities; gain: task gain K [1/s].
    """

    def __init__(
        self,
        case: Case,
        *,
        di: float = 0.3,
        ds: float = 0.05,
        xi: float = 1.0,
        ps: float = 0.05,
        pi: float = 0.9,
        lambda_q: float = 0.01,
        gain: float = 20.0,
    ) -> None:
        import qpsolvers
        import roboticstoolbox as rtb
        import spatialgeometry as sg

        self._solve = qpsolvers.solve_qp
        self.robot: Any = rtb.models.Panda()
        r = self.robot
        self.n = 7
        self.reference = case.reference
        self.di, self.ds, self.xi, self.ps, self.pi = di, ds, xi, ps, pi
        self.lambda_q, self.gain = lambda_q, gain
        self._first = r.link_dict["panda_link1"]
        self._last = r.link_dict["panda_hand"]  # collision shapes up to the hand, as NEO
        self._ee = r.link_dict["panda_link8"]  # the flange: elbowroom's end-effector frame
        self._root = r.links[0]
        self.spheres = []
        for s in case.spheres:
            shape = sg.Sphere(radius=s.radius)
            shape.v = np.concatenate([s.velocity, np.zeros(3)])
            self.spheres.append((shape, s.center, s.velocity))
        n = self.n
        self._lim = np.concatenate([np.asarray(r.qdlim[:n], dtype=float), np.full(6, 10.0)])
        self._pose = np.eye(4)
        self.failures = 0

    def step(self, t: float, q: np.ndarray) -> np.ndarray:
        """Joint velocities (n,) [rad/s] for period ``t`` [s] at configuration ``q``."""
        r, n = self.robot, self.n
        # Place the link collision shapes at q (what the toolbox does before a distance query).
        r._update_link_tf(q)
        self._root.update()
        for shape, center, velocity in self.spheres:
            pose = self._pose.copy()
            pose[:3, 3] = center + velocity * t
            shape.T = pose
        ref = self.reference.at(t)
        T = r.fkine(q, end=self._ee).A
        err = np.concatenate(
            [ref.pos[:3, 3] - T[:3, 3], _rotation_error(ref.pos[:3, :3], T[:3, :3])]
        )
        v = ref.vel + self.gain * err
        e = max(float(np.sum(np.abs(err))), E_MIN)
        J = r.jacob0(q, end=self._ee)
        Q = np.diag(np.concatenate([np.full(n, self.lambda_q), np.full(6, 1.0 / e)]))
        c = np.concatenate([-r.jacobm(q, end=self._ee).reshape(n), np.zeros(6)])
        A_j, b_j = r.joint_velocity_damper(q, self.ps, self.pi, n)
        G = [np.concatenate([A_j, np.zeros((n, 6))], axis=1)]
        h = [b_j]
        for shape, _, _ in self.spheres:
            A_c, b_c = r.link_collision_damper(
                shape, q, self.di, self.ds, self.xi, start=self._first, end=self._last
            )
            if A_c is not None and b_c is not None:
                G.append(np.concatenate([A_c, np.zeros((A_c.shape[0], 6))], axis=1))
                h.append(np.atleast_1d(b_c))
        x = self._solve(
            Q,
            c,
            np.concatenate(G),
            np.concatenate(h),
            np.concatenate([J, np.eye(6)], axis=1),
            v,
            lb=-self._lim,
            ub=self._lim,
            solver="quadprog",
        )
        if x is None:  # infeasible: stop this period
            self.failures += 1
            return np.zeros(n)
        out: np.ndarray = x[:n]
        return out


def neo_case(case: Case, steps: int, warmup: int, **options: float) -> dict[str, Any]:
    """Time :meth:`Neo.step` on ``case`` (a Panda sphere case), the state integrated between steps.

    Runs like :func:`~elbowroom.bench.cases.step_case` (episodes of
    :data:`~elbowroom.bench.cases.EPISODE` periods from ``q0``; NEO is a velocity
    controller, so ``q`` advances by the commanded ``q'``). Returns the record:
    median and p99 [µs] of the counted steps, infeasible QPs among them (NEO then
    commands zero velocity) and NEO's parameters.
    """
    neo = Neo(case, **options)
    gc.collect()  # start each case without the previous ones' garbage
    q = case.q0.copy()
    total = warmup + steps
    times = np.empty(total)
    clock = time.perf_counter
    failed_in_warmup = 0
    for k in range(total):
        if k == warmup:
            failed_in_warmup = neo.failures
        e = k % EPISODE
        if e == 0:
            q = case.q0.copy()
        t0 = clock()
        dq = neo.step(e * PERIOD, q)
        times[k] = clock() - t0
        q = q + dq * PERIOD
    return {
        "robot": "panda",
        "controller": "neo",
        "obstacles": "spheres",
        "count": case.size,
        **summarize(times[warmup:]),
        "qp_failures": neo.failures - failed_in_warmup,
        "parameters": {"di": neo.di, "ds": neo.ds, "xi": neo.xi, "ps": neo.ps, "pi": neo.pi},
    }
