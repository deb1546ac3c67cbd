"""The fused path of the inverse-dynamics step: :class:`FusedStep`, and when it applies.

:class:`~elbowroom.control.osc.InverseDynamicsController` runs its step as a
chain of small terms: Pinocchio's kinematics, the task error, the arm angle,
the obstacle query and repulsion, the null-space update and the acceleration.
Each term is cheap; the Python between them is not. When numba is installed
(a dependency, where it has a wheel) and the case is the common one — a chain of
1-DoF revolute or prismatic joints, the r = 1 null space, the plain
mass-damping law, obstacles absent, spheres only or one point cloud small
enough for the brute-force cloud kernel — :class:`FusedStep` runs the whole
chain as one kernel (:mod:`~elbowroom.control.fused_kernel`):

1. forward kinematics of the joint placements (``oMi = oMi[parent] (M_i X(q_i))``,
   Pinocchio's own composition order), the world joint Jacobian (``data.J``),
   the end-effector pose, its world-aligned Jacobian and drift ``J' q'``
   (Pinocchio's classical acceleration at ``q'' = 0``);
2. the task error ``[p_d - p; log(R_d R^T)]`` and the arm angle (SRS arms);
3. the few-spheres query, or the cloud query, and the repulsion torque
   (:func:`~elbowroom.geometry.compiled.sphere_kernel`,
   :func:`~elbowroom.geometry.compiled.cloud_kernel`,
   :func:`~elbowroom.control.compiled.repulsion_kernel`);
4. the null-space update and the acceleration
   (:func:`~elbowroom.control.compiled.nullspace_kernel`, or the QR of
   :mod:`~elbowroom.control.scalar` where no damping is needed;
   :func:`~elbowroom.control.compiled.acceleration_kernel`), the very kernels.

Its results come back in one buffer laid out by
:class:`~elbowroom.control.fused_layout.ResultLayout`.

Pinocchio keeps the dynamics: the torque is its RNEA. The kinematics here are
held to Pinocchio's by ``tests/test_step_fused.py`` (1e-14 on placements,
Jacobians and drift, every built-in robot) and the step to the unfused one.
Anything else (the first step, which orients the null space; other obstacle
shapes, mixed sets, large clouds; a degenerate sphere or cloud point on a
capsule axis; LAPACK not converging) takes the unfused path, which gives the
same numbers.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from elbowroom.control.compiled import acceleration_law
from elbowroom.control.fused_kernel import fused_kernel
from elbowroom.control.fused_layout import ResultLayout
from elbowroom.control.kinematics_kernel import chain_kinematics
from elbowroom.geometry.compiled import CLOUD_BRUTE_PAIRS
from elbowroom.geometry.shapes import PointCloud
from elbowroom.scene.obstacles import ObstacleSet

__all__ = ["FusedStep"]


class FusedStep:
    """The compiled step of one :class:`~elbowroom.control.osc.InverseDynamicsController`.

    Built by :meth:`build` (None where the case is not the common one, see the
    module docstring). :meth:`run` takes the state and this period's reference
    and returns the step's results, or None where the unfused path must run.
    It reads and updates the controller's null space (``pinv``, ``N``,
    ``N_dot``) and self-motion state (``x_N``) exactly as the unfused step does.
    """

    def __init__(
        self, ctl: Any, kernel: Any, chain: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> None:
        from elbowroom.robot.armangle import VERTICAL_TOL

        self.ctl = ctl
        self.kernel = kernel
        robot, geo, ns, sm = ctl.robot, ctl.geometry, ctl.nullspace, ctl.selfmotion
        model = robot.model
        n, m, k = ctl.n, ctl.m, geo.k
        self.n, self.m = n, m
        placements, axes, kinds = chain
        frames = [robot.ee_frame_id, *(robot.srs_frame_ids or ())]
        Fp = np.zeros((4, 4, 4))
        fparent = np.zeros(4, dtype=np.intp)
        for i, f in enumerate(frames):
            Fp[i] = model.frames[f].placement.homogeneous
            fparent[i] = model.frames[f].parentJoint
        ee_support = np.zeros(n)
        for s in model.supports[int(fparent[0])]:
            if s > 0:
                ee_support[model.joints[s].idx_v] = 1.0
        law = ctl.law
        consts = np.zeros(16)
        consts[:9] = (
            law.K,
            law.f_max,
            law.d_safe,
            law.d_lim,
            ctl.period,
            VERTICAL_TOL,
            ns.eps,
            ns.lambda_max2,
            sm.k_v,
        )
        # The acceleration kernel's constants: their head in consts[12:16], the rest are
        # entries 16-20 below, so that the kernel reads them as one block.
        accel = acceleration_law(ctl.kp, ctl.kd, sm, ctl.period)
        consts[12:16] = accel[:4]
        Mi = np.zeros((1, 1)) if sm.M_inv is None else sm.M_inv
        D = sm.D_inv if sm.first_order else sm.D
        floats = [
            placements,  # 0
            axes,  # 1
            Fp,  # 2
            np.zeros((n + 1, 4, 4)),  # 3 H
            np.zeros((6, n)),  # 4 Jw
            np.zeros((m, n)),  # 5 J
            np.zeros(6),  # 6 drift
            np.zeros((n + 1, 3)),  # 7 omega
            np.zeros((n + 1, 3)),  # 8 pdot
            ee_support,  # 9
            np.zeros((k, 4, 4)),  # 10 capsule placements
            geo.ends_local,  # 11
            geo.inv_len2,  # 12
            geo.radius,  # 13
            geo.joint_support,  # 14
            consts,  # 15
            ctl.kp,  # 16
            ctl.kd,  # 17
            Mi,  # 18
            D,  # 19
            sm.K,  # 20
            np.zeros(n),  # 21 orient (unused: the first step runs unfused)
            *ns.svd_workspace[2:],  # 22-25 a, s, u, vt
            np.zeros(2),  # 26 out
            np.zeros((n, m)),  # 27 QR scratch (J^T and its reflectors)
            np.zeros((m, m)),  # 28 R^-1
        ]
        offsets, size = [], 0
        for a in floats:
            offsets.append(size)
            size += np.asarray(a).size
        W = np.empty(size)
        for off, a in zip(offsets, floats, strict=True):
            a = np.asarray(a, dtype=float)
            W[off : off + a.size] = a.reshape(-1)
        head = 16 + 33
        ints_tail = [kinds, geo.joint, geo.capsule_ids, fparent]
        int_offsets, isize = [], head
        for a in ints_tail:
            int_offsets.append(isize)
            isize += np.asarray(a).size
        IW = np.zeros(isize, dtype=np.intp)
        IW[:8] = (
            n,
            m,
            k,
            int(ctl.repulsion_on),
            int(robot.srs_frame_ids is not None),
            geo.joint_support.shape[0],
            int(sm.first_order),
            int(sm.has_spring),
        )
        IW[16 : 16 + 29] = offsets
        IW[16 + 29 : 16 + 33] = int_offsets
        for off, a in zip(int_offsets, ints_tail, strict=True):
            a = np.asarray(a, dtype=np.intp)
            IW[off : off + a.size] = a.reshape(-1)
        self.W, self.IW = W, IW
        assert np.array_equal(W[offsets[15] + 12 : offsets[21]], accel)
        #: The world joint Jacobian (6, n) of the last run (Pinocchio's ``data.J``), a view
        #: of the kernel's buffer: the emergency's monitoring reads the arm's velocities.
        self.Jw = W[offsets[4] : offsets[4] + 6 * n].reshape(6, n)
        self._ints, self._jobs = ns.svd_workspace[:2]
        self._layouts: dict[int, ResultLayout] = {}
        self._no_rows = np.zeros((0, 16))
        self._no_rsum = np.zeros((k, 0))
        self._no_radii = np.zeros(0)
        self._no_I = np.zeros((0, 3), dtype=np.intp)
        self._no_cloud = np.zeros((0, 3))
        self._no_cloud.flags.writeable = False
        self._no_cl = np.zeros(7)
        self._cl = np.zeros(7)
        self._cloud_pairs = CLOUD_BRUTE_PAIRS // max(1, k)

    def _cloud_args(self, obstacles: Any, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """``(points, [offset, velocity, 1])`` when ``obstacles`` is an ObstacleSet of one
        point cloud small enough for the brute-force kernel (and not empty); else None."""
        if type(obstacles) is not ObstacleSet or len(obstacles) != 1:
            return None
        shape = obstacles.obstacles[0].shape
        if type(shape) is not PointCloud or not 0 < len(shape) <= self._cloud_pairs:
            return None
        pts = shape.points
        if not (pts.flags.c_contiguous and pts.dtype == np.float64):
            return None
        off, vel = obstacles.offsets(t)
        cl = self._cl
        cl[0:3] = off[0]
        cl[3:6] = vel[0]
        cl[6] = 1.0
        return pts, cl

    @classmethod
    def build(cls, ctl: Any) -> FusedStep | None:
        """The fused step for ``ctl``, or None (no numba, r != 1, a joint the compiled
        chain does not know). Whether ``ctl``'s law is the one the kernel holds is the
        controller's to say (``InverseDynamicsController.keeps_fused_terms``): it builds
        this only then."""
        kernel = fused_kernel()
        if kernel is None or ctl.r != 1 or not ctl.nullspace.compiled:
            return None
        if ctl.selfmotion.r != 1:
            return None
        chain = chain_kinematics(ctl.robot.model)
        if chain is None:
            return None
        return cls(ctl, kernel, chain)

    def run(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        ref: tuple[np.ndarray, np.ndarray, np.ndarray],
        obstacles: Any,
        gain: float,
    ) -> tuple[np.ndarray, np.ndarray, ResultLayout] | None:
        """``(R, I, layout)``: the step's results (``R`` floats, its fields where ``layout``
        says, :data:`~elbowroom.control.fused_layout.RESULT_FIELDS`; ``I`` the query's
        ``[capsule, link, joint]`` rows), or None: run the unfused step. The null space
        records the update (:meth:`~elbowroom.control.nullspace.NullSpace.record`)."""
        ctl = self.ctl
        pose_d, vel_d, acc_d = ref
        if not math.isfinite(t):  # the unfused path says what is wrong with it
            return None
        C, cl = self._no_cloud, self._no_cl
        if obstacles is None or (isinstance(obstacles, (tuple, list)) and not obstacles):
            P, rsum, radii = self._no_rows, self._no_rsum, self._no_radii
        else:
            plan = ctl.geometry.sphere_plan(obstacles)
            if plan is not None:
                P, rsum, radii = plan.rows(obstacles, t), plan.radius_sum_array, plan.radii_array
            else:
                cloud = self._cloud_args(obstacles, t)
                if cloud is None:
                    return None
                C, cl = cloud
                P, rsum, radii = self._no_rows, self._no_rsum, self._no_radii
        mo = P.shape[0] + int(cl[6] > 0.0)
        lay = self._layouts.get(mo)
        if lay is None:
            lay = self._layouts[mo] = ResultLayout(self.n, self.m, mo)
        R = np.empty(lay.size)
        I = np.empty((mo, 3), dtype=np.intp) if mo else self._no_I
        ns, sm = ctl.nullspace, ctl.selfmotion
        try:
            code = self.kernel(
                t,
                q,
                dq,
                pose_d,
                vel_d,
                acc_d,
                P,
                rsum,
                radii,
                gain,
                ns.N,
                ns.N_dot,
                sm.x_N,
                self.W,
                self.IW,
                self._ints,
                self._jobs,
                R,
                lay.bounds,
                I,
                C,
                cl,
            )
        except TypeError:  # an argument of another layout (e.g. a strided q): unfused
            return None
        if code != 0:
            return None
        n, m = self.n, self.m
        ns.record(
            R[lay.pinv].reshape(n, m),
            R[lay.N].reshape(1, n),
            float(R[lay.sigma_min_at]),
            float(R[lay.damping2_at]),
            R[lay.J].reshape(m, n),
        )
        return R, I, lay
