"""One controller step, timed, with its split: Pinocchio, distances, linear algebra, glue.

Prints JSON. For each case: the step's median and p99 [us] over many periods
on a moving state, and the medians of its parts measured alone on the same
inputs in the same process (Pinocchio: the kinematics and RNEA calls;
distances: the obstacle query as the step runs it, on the placements of the
step's own kinematics pass; linear algebra: the null-space update, i.e. the
SVD of the task Jacobian and what follows from it, or with numba the
Householder QR of the fused step; reference: the trajectory sample; glue: the
rest, mostly Python: argument checks, the command and its info). With numba
the step is one compiled call, so its kinematics, query and QR are timed
through their own kernels, and RNEA (the one Pinocchio call left) alone.
``compiled`` says whether the optional numba kernels ran (numba is a dependency; ``ELBOWROOM_COMPILED=0`` for the numpy
path). Run: ``python benchmarks/bench_controller.py [seed7|panda ...]``.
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
from elbowroom.bench.cases import sphere_specs
from elbowroom.control.osc import InverseDynamicsController
from elbowroom.geometry.compiled import numba_enabled
from elbowroom.geometry.shapes import Sphere
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, obstacle_set

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def med(fn: Callable[[], object], number: int = 2000, repeat: int = 7) -> float:
    fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - t0) / number * 1e6)
    return statistics.median(out)


def case(name: str, q0: np.ndarray, steps: int = 6000) -> dict[str, object]:
    robot = er.load_robot(name)
    start = robot.fk(q0)
    end = start.copy()
    end[:3, 3] += [0.1, -0.08, 0.05]
    ref = er.plan_line(start, end, steps * 1e-3)
    ctl = InverseDynamicsController(robot, ref)
    ctl.reset(q0)
    # The two moving spheres of `elbowroom bench` (elbowroom.bench.cases): the first
    # 3 cm from the middle link (inside d_safe) and closing in, the second 20 cm away.
    obs = obstacle_set(
        [
            Obstacle(Sphere(s.center, s.radius), ConstantVelocity(s.velocity))
            for s in sphere_specs(robot, q0, 2)
        ]
    )
    q, dq = q0.copy(), np.zeros(robot.n)
    times = np.empty(steps)
    closest = float("inf")
    for k in range(steps):
        t0 = time.perf_counter()
        cmd = ctl.step(k * 1e-3, q, dq, obs)
        times[k] = time.perf_counter() - t0
        closest = min(closest, float(cmd.info.distances.min()))
        # A plausible moving state: integrate the commanded acceleration (model = plant).
        ddq = robot.forward_dynamics(q, dq, cmd.tau, friction=False)
        dq = dq + ddq * 1e-3
        q = q + dq * 1e-3
    times = times[200:] * 1e6
    model, data = robot.model, robot.model.createData()
    zero = np.zeros(robot.n)
    ee = robot.ee_frame_id
    t = steps * 1e-3
    fused = ctl._fused
    if fused is None:
        # The unfused step: Pinocchio's kinematics and RNEA, the query and repulsion,
        # the SVD null-space update.
        def pinocchio_calls() -> None:
            pin.forwardKinematics(model, data, q, dq, zero)
            pin.computeJointJacobians(model, data)
            pin.updateFramePlacement(model, data, ee)
            pin.getFrameJacobian(model, data, ee, LWA)
            pin.getFrameClassicalAcceleration(model, data, ee, LWA)
            pin.rnea(model, data, q, dq, zero)

        J = robot.jacobian(q)
        ctl.kinematics(q, dq)  # the step's own pass: the query reads its placements
        parts = {
            "pinocchio_us": med(pinocchio_calls),
            "distances_us": med(lambda: ctl.repulsion(t, q, obs)),
            "linear_algebra_us": med(lambda: ctl.nullspace.update(J, 1e-3)),
        }
    else:
        # The fused step: Pinocchio's RNEA; inside the one compiled call, the kinematics,
        # the query and repulsion and the QR null-space update, each timed alone here
        # through its own kernel (so each figure carries one call's dispatch).
        from elbowroom.control.compiled import proximity_repulsion_kernel
        from elbowroom.control.kinematics_kernel import build_kinematics_kernels, chain_kinematics
        from elbowroom.control.scalar import build_scalar_kernels

        placements, _frame = build_kinematics_kernels()
        qr_update = build_scalar_kernels()[2]
        chain = chain_kinematics(model)
        assert chain is not None
        M, axes, kp = chain
        n, m = robot.n, ctl.m
        H, Jw = np.zeros((n + 1, 4, 4)), np.zeros((6, n))
        om, pd = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
        J = robot.jacobian(q)
        N_prev = ctl.nullspace.N.copy()
        outs = (np.zeros((n, m)), np.zeros((1, n)), np.zeros((1, n)))
        scratch = (np.zeros((n, m)), np.zeros((m, m)))
        placements(q, dq, M, axes, kp, H, Jw, om, pd)
        geo = ctl.geometry
        plan = geo.sphere_plan(obs)
        Hc = np.ascontiguousarray(H[geo.joint])
        rows, k = plan.rows(obs, t), len(obs)
        F, I = np.empty((k, 13)), np.empty((k, 3), dtype=np.intp)
        tau_v, forces = np.empty(n), np.empty(k)
        kernel = proximity_repulsion_kernel()
        query = (
            Hc, geo.ends_local, geo.inv_len2, geo.radius, plan.radius_sum_array, rows, t,
            plan.radii_array, geo.capsule_ids, F, I, Jw, geo.joint_support, ctl._law, tau_v, forces,
        )  # fmt: skip
        parts = {
            "pinocchio_us": med(lambda: pin.rnea(model, data, q, dq, zero)),
            "kinematics_us": med(lambda: placements(q, dq, M, axes, kp, H, Jw, om, pd)),
            "distances_us": med(lambda: kernel(*query)),
            "linear_algebra_us": med(
                lambda: qr_update(J, 1e-3, ctl.nullspace.eps, N_prev, *outs, *scratch)
            ),
        }
    ctl.override.tau = 0.5 * ref.duration  # a sample inside the motion, as the steps had
    parts["reference_us"] = med(lambda: ctl.override.reference())
    total = float(np.median(times))
    parts["glue_us"] = total - sum(parts.values())
    return {
        "robot": name,
        "capsules": len(robot.capsules),
        "obstacles": "2 moving spheres",
        "compiled": numba_enabled(),
        "step_median_us": round(total, 1),
        "step_p99_us": round(float(np.percentile(times, 99)), 1),
        "share_of_1ms": round(total / 1000, 3),
        **{k: round(v, 1) for k, v in parts.items()},
        "min_distance_m": round(closest, 4),  # over the run
    }


def main() -> None:
    cases = {
        "seed7": np.radians([10, 40, -20, 70, 15, 30, 0]),
        "panda": np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8]),
    }
    names = sys.argv[1:] or list(cases)
    print(json.dumps([case(n, cases[n]) for n in names], indent=2))


if __name__ == "__main__":
    main()
