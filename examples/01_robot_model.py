"""A built-in arm: forward kinematics, Jacobians, dynamics, arm angle and IK.

Run: python examples/01_robot_model.py
"""

from __future__ import annotations

import numpy as np

import elbowroom as er


def main() -> None:
    robot = er.load_robot("seed7")
    print(robot, "capsules:", len(robot.capsules))

    q = np.radians([10, 40, -20, 70, 15, 30, 0])
    T = robot.fk(q)
    print("end effector at", np.round(T[:3, 3], 4), "m")

    J = robot.jacobian(q)  # (6, 7), world-aligned, [linear; angular]
    print("Jacobian rank", np.linalg.matrix_rank(J), "of", robot.n, "joints")

    M = robot.mass_matrix(q)
    G = robot.gravity(q)
    print("M condition number", round(float(np.linalg.cond(M)), 1))
    print("gravity torque [N m]", np.round(G, 2))

    # Swing the elbow by 30 degrees while the hand stays where it is.
    psi = robot.arm_angle(q)
    sol = robot.ik(T, arm_angle=psi + np.radians(30), q0=q)
    print(
        f"arm angle {np.degrees(psi):.1f} -> {np.degrees(sol.arm_angle):.1f} deg, "
        f"hand moved {sol.position_error:.2e} m"
    )
    print("all branches at that arm angle:", len(robot.ik_branches(T, psi + np.radians(30))))

    elbow = robot.srs_points(q)[1]
    print("elbow Jacobian (3, n):", robot.point_jacobian(q, "link3", elbow, world=True).shape)

    mj = robot.to_mujoco()
    print("MuJoCo model:", mj.nbody - 1, "bodies,", mj.ngeom, "capsule geoms")


if __name__ == "__main__":
    main()
