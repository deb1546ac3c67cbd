"""The layout of the fused step's result buffer: one description for both of its sides.

The fused kernel (:mod:`~elbowroom.control.fused_kernel`) writes one float64
vector ``R`` per step; :class:`~elbowroom.control.fused.FusedStep` and the
controller read it. :class:`ResultLayout` names its fields, in order, with their
sizes for ``n`` joints, ``m`` task rows and ``rows`` obstacle rows: the kernel
receives the bounds as integers (:attr:`ResultLayout.bounds`, indexed by the
field constants below), the callers slice by name.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RESULT_FIELDS", "ROW_WIDTH", "ResultLayout"]

#: Columns of a query row: ``[d, p_arm (3), p_obstacle (3), normal (3), velocity (3)]``.
ROW_WIDTH = 13

#: The fields of ``R``, in order.
RESULT_FIELDS = (
    "ddq",  # q'' (n)
    "tau_v",  # the repulsive torque (n)
    "dx_N",  # x_N' (1)
    "f_N",  # f_N (1)
    "T",  # the end-effector pose (16, row major)
    "err",  # the task error [p_d - p; log(R_d R^T)] (6)
    "psi",  # the arm angle (1)
    "sigma_min",  # s_min(J), NaN when not computed (1)
    "damping2",  # lambda^2 of the damped pseudo-inverse (1)
    "ee_error",  # |e_p| (1)
    "forces",  # f_v(d_j) (rows)
    "query",  # the query rows (rows, ROW_WIDTH)
    "pinv",  # J^+ (n, m)
    "N",  # the null-space basis (1, n)
    "J",  # the task Jacobian (m, n)
)
(
    DDQ,
    TAU_V,
    DX_N,
    F_N,
    POSE,
    ERR,
    PSI,
    SIGMA_MIN,
    DAMPING2,
    EE_ERROR,
    FORCES,
    QUERY,
    PINV,
    NULL,
    JAC,
) = range(len(RESULT_FIELDS))


class ResultLayout:
    """Where each of :data:`RESULT_FIELDS` sits in ``R`` for ``n`` joints, ``m`` task rows
    and ``rows`` obstacle rows: ``slice`` attributes by field name (``layout.ddq``, ...),
    the scalar fields as indices (``layout.psi_at``, ...), :attr:`size`, and
    :attr:`bounds` ``(fields, 2)`` ``[start, stop]`` for the kernel."""

    __slots__ = (
        "J",
        "N",
        "T",
        "bounds",
        "damping2_at",
        "ddq",
        "dx_N",
        "ee_error_at",
        "err",
        "f_N",
        "forces",
        "m",
        "n",
        "pinv",
        "psi_at",
        "query",
        "rows",
        "sigma_min_at",
        "size",
        "tau_v",
    )

    def __init__(self, n: int, m: int, rows: int) -> None:
        self.n, self.m, self.rows = n, m, rows
        sizes = (n, n, 1, 1, 16, 6, 1, 1, 1, 1, rows, ROW_WIDTH * rows, n * m, n, m * n)
        bounds = np.empty((len(RESULT_FIELDS), 2), dtype=np.intp)
        start = 0
        for i, size in enumerate(sizes):
            bounds[i] = (start, start + size)
            start += size
        self.size = start
        self.bounds = bounds
        b = bounds.tolist()
        self.ddq, self.tau_v, self.dx_N, self.f_N, self.T, self.err = (
            slice(*b[i]) for i in (DDQ, TAU_V, DX_N, F_N, POSE, ERR)
        )
        self.forces, self.query, self.pinv, self.N, self.J = (
            slice(*b[i]) for i in (FORCES, QUERY, PINV, NULL, JAC)
        )
        self.psi_at = b[PSI][0]
        self.sigma_min_at = b[SIGMA_MIN][0]
        self.damping2_at = b[DAMPING2][0]
        self.ee_error_at = b[EE_ERROR][0]
