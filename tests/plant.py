"""A small ideal plant for controller tests: RK4 on the model's own forward dynamics."""

from __future__ import annotations

from typing import Any

import numpy as np

import elbowroom as er


def simulate(
    robot: er.Robot,
    controller: Any,
    q0: np.ndarray,
    steps: int,
    obstacles: Any = (),
    substeps: int = 4,
    on_step: Any = None,
) -> dict[str, np.ndarray]:
    """Run ``controller`` on the ideal plant; returns logged arrays (one row per period)."""
    dt = controller.period
    h = dt / substeps
    q, dq = q0.astype(float).copy(), np.zeros(robot.n)
    controller.reset(q)
    log: dict[str, list[Any]] = {
        k: []
        for k in ("t", "q", "dq", "tau", "err", "d", "psi", "emergency", "speed", "dx_N", "f_N")
    }

    def f(q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return robot.forward_dynamics(q, dq, tau, friction=False)

    for k in range(steps):
        t = k * dt
        obs = obstacles(t) if callable(obstacles) else obstacles
        cmd = controller.step(t, q, dq, obs)
        tau = cmd.tau
        info = cmd.info
        for key, val in (
            ("t", t),
            ("q", q),
            ("dq", dq),
            ("tau", tau),
            ("err", info.ee_error),
            ("d", info.distances.min() if info.distances.size else np.inf),
            ("psi", info.psi),
            ("emergency", info.emergency),
            ("speed", info.speed),
            ("dx_N", info.dx_N),
            ("f_N", info.f_N),
        ):
            log[key].append(np.copy(val))
        if on_step is not None:
            on_step(k, cmd)
        for _ in range(substeps):
            k1q, k1v = dq, f(q, dq, tau)
            k2q, k2v = dq + 0.5 * h * k1v, f(q + 0.5 * h * k1q, dq + 0.5 * h * k1v, tau)
            k3q, k3v = dq + 0.5 * h * k2v, f(q + 0.5 * h * k2q, dq + 0.5 * h * k2v, tau)
            k4q, k4v = dq + h * k3v, f(q + h * k3q, dq + h * k3v, tau)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            dq = dq + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return {k: np.array(v) for k, v in log.items()}
