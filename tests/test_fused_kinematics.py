"""The fused compiled step (control/fused.py): its kinematics equal Pinocchio's, its log map
and QR null-space update equal the references, and the whole step equals the unfused one."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

import elbowroom as er
from elbowroom.control.config import ControlOptions, Emergency
from elbowroom.control.kinematics_kernel import build_kinematics_kernels, chain_kinematics
from elbowroom.control.nullspace import NullSpace
from elbowroom.control.osc import InverseDynamicsController
from elbowroom.control.scalar import build_scalar_kernels
from elbowroom.geometry.shapes import Box, PointCloud, Sphere
from elbowroom.jit import compiled_kernels
from elbowroom.jit import numba_imports as _numba_imports
from elbowroom.scene.obstacles import ConstantVelocity, Obstacle, obstacle_set
from elbowroom.scene.proximity import arm_geometry

pytestmark = pytest.mark.skipif(not _numba_imports(), reason="numba not installed")

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def tree_model() -> tuple[pin.Model, int]:
    """Every joint kind the compiled chain knows, on a tree (joint 4 hangs off joint 2),
    with an end-effector frame on joint 5 (its id returned)."""
    rng = np.random.default_rng(3)
    model = pin.Model()

    def placement() -> pin.SE3:
        return pin.SE3(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.3, 0.3, 3))

    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    kinds = [
        (0, pin.JointModelRZ()),
        (1, pin.JointModelRevoluteUnaligned(axis)),
        (2, pin.JointModelPX()),
        (2, pin.JointModelRY()),
        (4, pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8]))),
        (5, pin.JointModelRX()),
    ]
    for i, (parent, jm) in enumerate(kinds):
        jid = model.addJoint(parent, jm, placement(), f"j{i}")
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    ee = model.addFrame(pin.Frame("ee", 6, 0, placement(), pin.FrameType.OP_FRAME))
    return model, ee


def kinematics_case(model: pin.Model, frame: int, q: np.ndarray, dq: np.ndarray, m: int = 6):
    placements, frame_fn = build_kinematics_kernels()
    M, axes, kp = chain_kinematics(model)
    n = model.nv
    H = np.zeros((n + 1, 4, 4))
    Jw = np.zeros((6, n))
    omega = np.zeros((n + 1, 3))
    pdot = np.zeros((n + 1, 3))
    placements(q, dq, M, axes, kp, H, Jw, omega, pdot)
    parent = model.frames[frame].parentJoint
    support = np.zeros(n)
    for s in model.supports[parent]:
        if s > 0:
            support[model.joints[s].idx_v] = 1.0
    T = np.zeros((4, 4))
    J = np.zeros((m, n))
    drift = np.zeros(6)
    F = model.frames[frame].placement.homogeneous.copy()
    frame_fn(H, Jw, omega, pdot, dq, kp, F, parent, support, m, T, J, drift)
    return H, Jw, T, J, drift


def pinocchio_case(model: pin.Model, frame: int, q: np.ndarray, dq: np.ndarray):
    data = model.createData()
    pin.forwardKinematics(model, data, q, dq, np.zeros(model.nv))
    pin.computeJointJacobians(model, data)
    T = pin.updateFramePlacement(model, data, frame).homogeneous
    J = pin.getFrameJacobian(model, data, frame, LWA)
    drift = pin.getFrameClassicalAcceleration(model, data, frame, LWA).vector
    H = np.array([data.oMi[i].homogeneous for i in range(model.njoints)])
    return H, data.J.copy(), T, J, drift


def _check_kinematics(model: pin.Model, frame: int, rng: np.random.Generator) -> float:
    worst = 0.0
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, model.nq)
        dq = rng.uniform(-2.0, 2.0, model.nv)
        got = kinematics_case(model, frame, q, dq)
        want = pinocchio_case(model, frame, q, dq)
        for name, a, b in zip(("H", "Jw", "T", "J", "drift"), got, want, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-13, err_msg=name)
            worst = max(worst, float(np.abs(a - b).max()))
    return worst


def test_chain_kinematics_match_pinocchio_on_every_robot(robot: er.Robot) -> None:
    """Placements, world Jacobian, end-effector pose, Jacobian and drift J' q' vs Pinocchio."""
    assert chain_kinematics(robot.model) is not None
    _check_kinematics(robot.model, robot.ee_frame_id, np.random.default_rng(0))


def test_chain_kinematics_every_joint_kind_on_a_tree() -> None:
    model, ee = tree_model()
    _check_kinematics(model, ee, np.random.default_rng(1))
    # The position rows alone are the first three.
    q, dq = np.full(model.nq, 0.3), np.full(model.nv, -0.7)
    _, _, _, J3, d3 = kinematics_case(model, ee, q, dq, m=3)
    _, _, _, J6, d6 = pinocchio_case(model, ee, q, dq)
    np.testing.assert_allclose(J3, J6[:3], atol=1e-13)
    np.testing.assert_allclose(d3[:3], d6[:3], atol=1e-13)


def test_chain_kinematics_declines_other_joints() -> None:
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert chain_kinematics(model) is None
    model = pin.Model()
    model.addJoint(0, pin.JointModelRUBZ(), pin.SE3.Identity(), "wheel")  # nq = 2, nv = 1
    assert chain_kinematics(model) is None


def test_log3_matches_pinocchio_and_stays_finite_near_pi() -> None:
    log3 = build_scalar_kernels()[0]
    rng = np.random.default_rng(2)
    out = np.zeros(6)
    angles = np.concatenate(
        [rng.uniform(0, math.pi, 300), [0.0, 1e-9, 1e-6, 5e-5, 2e-4, math.pi - 1e-3]]
    )
    for th in angles:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = pin.exp3(th * axis)
        log3(*R.reshape(-1).tolist(), out)
        np.testing.assert_allclose(out[3:], pin.log3(R), atol=1e-12)
    for th in (math.pi - 5e-5, math.pi - 1e-8, math.pi):
        for _ in range(20):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            R = pin.exp3(th * axis)
            log3(*R.reshape(-1).tolist(), out)
            assert np.all(np.isfinite(out[3:]))
            np.testing.assert_allclose(pin.exp3(out[3:]), R, atol=1e-7)
            assert np.linalg.norm(out[3:]) == pytest.approx(th, abs=1e-7)


def test_qr_update_matches_the_svd_update() -> None:
    """Where no damping is needed the QR update gives the SVD's J^+, N and N' to rounding,
    and declines (returns False) where s_min may be below the damping threshold."""
    qr_update = build_scalar_kernels()[2]
    rng = np.random.default_rng(4)
    m, n = 6, 7
    took = declined = 0
    for _ in range(300):
        J = rng.normal(size=(m, n)) * rng.uniform(0.05, 1.0, n)
        if rng.random() < 0.2:  # nearly singular: one row nearly a combination of others
            J[5] = J[4] + 1e-3 * rng.normal(size=n)
        ref = NullSpace(m, n, compiled=False)
        ref.update(J + 1e-3 * rng.normal(size=(m, n)), 1e-3)
        N_prev = ref.N.copy()
        ref.update(J, 1e-3)
        pinv, N, N_dot = np.zeros((n, m)), np.zeros((1, n)), np.zeros((1, n))
        ok = qr_update(J, 1e-3, ref.eps, N_prev, pinv, N, N_dot, np.zeros((n, m)), np.zeros((m, m)))
        if not ok:
            declined += 1
            assert ref.sigma_min < ref.eps * math.sqrt(m) + 1e-12
            continue
        took += 1
        assert ref.damping2 == 0.0
        np.testing.assert_allclose(pinv, ref.pinv, atol=1e-12 * np.abs(ref.pinv).max())
        np.testing.assert_allclose(N, ref.N, atol=1e-13)
        np.testing.assert_allclose(N_dot, ref.N_dot, atol=1e-9)
        assert np.abs(J @ N.T).max() < 1e-13
    assert took > 200 and declined > 10


def _case(name: str, obstacles: str, **opts: object):
    robot = er.load_robot(name)
    q0 = {
        "seed7": np.radians([10, 40, -20, 70, 15, 30, 0]),
        "panda": np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8]),
        "iiwa14": np.radians([0, 40, 0, -70, 0, 40, 0]),
    }[name]
    start = robot.fk(q0)
    end = start.copy()
    end[:3, 3] += [0.1, -0.08, 0.05]
    ref = er.plan_line(start, end, 0.8)
    a, b, _ = arm_geometry(robot).capsules_world(q0)
    mid = 0.5 * (a[len(a) // 2] + b[len(b) // 2])
    spheres = [
        Obstacle(
            Sphere(mid + np.array([0.0, 0.0, 0.08]), 0.03), ConstantVelocity([0.0, 0.0, -0.05])
        ),
        Obstacle(
            Sphere(mid + np.array([0.0, 0.2, 0.0]), 0.03), ConstantVelocity([0.003, 0.0, 0.0])
        ),
    ]
    if obstacles == "box":
        spheres.append(Obstacle(Box(mid + np.array([0.3, 0.0, 0.0]), [0.02, 0.02, 0.02])))
    if obstacles == "cloud":  # one moving cloud, driven into the repulsion's range
        rng = np.random.default_rng(5)
        pts = mid + np.array([0.0, 0.0, 0.1]) + 0.02 * rng.standard_normal((300, 3))
        spheres = [Obstacle(PointCloud(pts), ConstantVelocity([0.0, 0.0, -0.06]))]
    obs = () if obstacles == "none" else obstacle_set(spheres)
    options = ControlOptions(**opts)  # type: ignore[arg-type]
    return robot, ref, q0, obs, options


@pytest.mark.parametrize(
    "name,obstacles,opts",
    [
        ("seed7", "spheres", {}),
        ("panda", "spheres", {}),
        ("iiwa14", "none", {}),
        ("seed7", "box", {}),
        ("seed7", "spheres", {"emergency": Emergency(enabled=True)}),
        ("seed7", "cloud", {}),
        ("panda", "cloud", {}),
    ],
)
def test_fused_step_equals_the_unfused_step(name: str, obstacles: str, opts: dict) -> None:
    """Closed loop on the model: every command and step record of the fused step equals the
    unfused one's (to rounding of the different factorization), and it does run."""
    robot, ref, q0, obs, options = _case(name, obstacles, **opts)
    with compiled_kernels(True):
        fused = InverseDynamicsController(robot, ref, options, step_path="fused")
        plain = InverseDynamicsController(robot, ref, options, step_path="terms")
    assert fused.step_path == "fused" and plain.step_path == "terms"
    assert fused._fused is not None
    fused.reset(q0)
    plain.reset(q0)
    ran = 0
    run = fused._fused.run

    def counted(*args: object) -> object:
        nonlocal ran
        out = run(*args)  # type: ignore[arg-type]
        ran += out is not None
        return out

    fused._fused.run = counted  # type: ignore[method-assign]
    q, dq = q0.copy(), np.zeros(robot.n)
    emergency = forced = False
    for k in range(700):
        a = fused.step(k * 1e-3, q, dq, obs)
        b = plain.step(k * 1e-3, q, dq, obs)
        scale = max(1.0, float(np.abs(b.tau).max()))
        np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-11 * scale)
        for f in ("distances", "forces", "f_N", "dx_N", "x", "x_d"):
            np.testing.assert_allclose(getattr(a.info, f), getattr(b.info, f), atol=1e-11)
        assert a.info.psi == pytest.approx(b.info.psi, abs=1e-13, nan_ok=True)
        assert a.info.ee_error == pytest.approx(b.info.ee_error, abs=1e-15)
        assert (a.info.status, a.info.emergency, a.info.saturated) == (
            b.info.status,
            b.info.emergency,
            b.info.saturated,
        )
        emergency |= a.info.emergency
        forced = forced or bool(np.any(b.info.forces > 0))
        pa, pb = fused.last_proximity, plain.last_proximity
        assert (pa is None) == (pb is None)
        if pa is not None:
            np.testing.assert_allclose(pa.point_arm, pb.point_arm, atol=1e-13)
            # Two capsules that share an end can be equally near a cloud point (a tie the
            # numpy and compiled cloud queries may break apart); then the points agree.
            tie = (pa.capsule != pb.capsule) & (np.abs(pa.distance - pb.distance) < 1e-13)
            np.testing.assert_array_equal(pa.capsule[~tie], pb.capsule[~tie])
            np.testing.assert_allclose(pa.point_obstacle, pb.point_obstacle, atol=1e-13)
            np.testing.assert_allclose(pa.normal, pb.normal, atol=1e-12)
            np.testing.assert_allclose(pa.velocity_obstacle, pb.velocity_obstacle, atol=0)
            np.testing.assert_array_equal(pa.link, pb.link)
            np.testing.assert_array_equal(pa.joint, pb.joint)
        assert fused.nullspace.sigma_min == pytest.approx(plain.nullspace.sigma_min, rel=1e-12)
        ddq = robot.forward_dynamics(q, dq, b.tau, friction=False)
        dq = dq + ddq * 1e-3
        q = q + dq * 1e-3
    if obstacles == "box":
        assert ran == 0  # a box: the unfused query
    else:
        assert ran == 699  # every step but the first
    if "emergency" in opts:
        assert emergency
    if obstacles == "cloud":
        assert forced  # the repulsion acted


def test_fused_step_is_off_without_numba_or_for_changed_terms() -> None:
    robot, ref, _q0, _obs, options = _case("seed7", "spheres")
    with compiled_kernels(False):
        assert InverseDynamicsController(robot, ref, options).step_path == "terms"
        with pytest.raises(er.InputError, match="step_path"):
            InverseDynamicsController(robot, ref, options, step_path="fused")
    from elbowroom.control.baselines import GradientProjection

    with compiled_kernels(True):
        assert GradientProjection(robot, ref, options).step_path == "terms"
        assert GradientProjection.changed_terms() == ("null_acceleration",)
        assert InverseDynamicsController(robot, ref, options).step_path == "fused"

        class Hooked(InverseDynamicsController):
            def repulsion(self, t: float, q: np.ndarray, obstacles: object):  # type: ignore[no-untyped-def]
                return super().repulsion(t, q, obstacles)

        assert Hooked(robot, ref, options).step_path == "terms"  # an overridden hook: never lost
