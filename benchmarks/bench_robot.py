"""Per-call cost of the Robot's kinematics and dynamics against raw Pinocchio calls.

Prints JSON: for each call the median time [us] over repeated batches, the
median of the raw Pinocchio call that does the same work, and their ratio (the
cost of elbowroom's validation and copying). Run: ``python benchmarks/bench_robot.py``.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

import elbowroom as er

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def median_us(fn: Callable[[], object], batches: int = 30, per_batch: int = 200) -> float:
    fn()
    samples = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(per_batch):
            fn()
        samples.append((time.perf_counter() - t0) / per_batch * 1e6)
    return statistics.median(samples)


def bench(name: str) -> dict[str, object]:
    robot = er.load_robot(name)
    model, data = robot.model, robot.model.createData()
    ee = robot.ee_frame_id
    rng = np.random.default_rng(0)
    q = robot.random_configuration(rng)
    dq = rng.normal(size=robot.n)
    zero = np.zeros(robot.n)

    def raw_fk() -> object:
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, ee).homogeneous

    pairs = {
        "fk": (lambda: robot.fk(q), raw_fk),
        "jacobian": (
            lambda: robot.jacobian(q),
            lambda: pin.computeFrameJacobian(model, data, q, ee, LWA),
        ),
        "jacobian_dot_times_v": (
            lambda: robot.jacobian_dot_times_v(q, dq),
            lambda: (
                pin.forwardKinematics(model, data, q, dq, zero),
                pin.getFrameClassicalAcceleration(model, data, ee, LWA),
            ),
        ),
        "mass_matrix": (lambda: robot.mass_matrix(q), lambda: pin.crba(model, data, q)),
        "bias": (lambda: robot.bias(q, dq), lambda: pin.nonLinearEffects(model, data, q, dq)),
        "forward_dynamics": (
            lambda: robot.forward_dynamics(q, dq, zero),
            lambda: pin.aba(model, data, q, dq, zero),
        ),
    }
    if robot.srs is not None:
        pairs["arm_angle_jacobian"] = (lambda: robot.arm_angle_jacobian(q), None)
        T = robot.fk(q)
        psi = robot.arm_angle(q)
        pairs["ik_branches"] = (lambda: robot.ik_branches(T, psi), None)
    out: dict[str, object] = {}
    total = 0.0
    for key, (mine, raw) in pairs.items():
        t_mine = median_us(mine, per_batch=20 if key == "ik_branches" else 200)
        entry = {"elbowroom_us": round(t_mine, 2)}
        if raw is not None:
            t_raw = median_us(raw)
            entry.update(pinocchio_us=round(t_raw, 2), ratio=round(t_mine / t_raw, 2))
        if key in ("fk", "jacobian", "jacobian_dot_times_v", "mass_matrix", "bias"):
            total += t_mine
        out[key] = entry
    out["per_step_model_terms_us"] = round(total, 1)
    out["share_of_1ms_period"] = round(total / 1000.0, 3)
    return out


def main() -> None:
    names = sys.argv[1:] or ["seed7", "panda"]
    print(json.dumps({name: bench(name) for name in names}, indent=2))


if __name__ == "__main__":
    main()
