"""Damped pseudo-inverse and a null-space basis that stays continuous in time.

One SVD of the task Jacobian per step (LAPACK ``dgesvd`` called directly: half
the cost of ``np.linalg.svd``'s wrapper on this small matrix), ``J = U diag(s) V^T``, gives both:

- ``J^+ = V diag(s / (s^2 + lambda^2)) U^T`` with damped least squares near
  singularities: ``lambda^2 = (1 - (s_min / eps)^2) lambda_max^2`` when
  ``s_min < eps``, else 0 (smooth in ``s_min``; Chiaverini 1997);
- ``N = V[:, m:]^T`` (r, n), orthonormal rows, ``J N^T = 0``.

The SVD's null vectors flip sign and rotate among themselves from one step to
the next; :meth:`NullSpace.update` aligns them with the previous step's basis
(a sign for r = 1, the orthogonal Procrustes rotation for r > 1), so that
``N`` is continuous and its time derivative ``N'`` can be taken by differences.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg.lapack import dgesvd as _gesvd

from elbowroom.control.formulas import damping2
from elbowroom.control.nullspace_kernel import dgesvd_lwork, nullspace_kernel
from elbowroom.errors import InputError


class NullSpace:
    """Per-step pseudo-inverse and continuous null-space basis of an (m, n) Jacobian."""

    def __init__(
        self,
        m: int,
        n: int,
        eps: float = 1e-2,
        lambda_max: float = 5e-2,
        *,
        compiled: bool | None = None,
    ) -> None:
        if not m < n:
            raise InputError(
                "task",
                f"m = {m}, n = {n}",
                "has no redundancy: the task needs fewer rows than the robot has "
                "joints (use a position task, or a robot with more joints)",
            )
        self.m, self.n, self.r = m, n, n - m
        self.eps = float(eps)
        self.lambda_max2 = float(lambda_max) ** 2
        self.N = np.zeros((self.r, n))
        self.N_dot = np.zeros((self.r, n))
        self.pinv = np.zeros((n, m))
        self._sigma_min = 0.0
        self._J_factored: np.ndarray | None = None
        self.damping2 = 0.0
        self._has_prev = False
        self._lwork = dgesvd_lwork(m, n)
        # The compiled update (numba, r = 1 only; compiled=None: when available).
        self._kernel: Any = None
        if compiled is not False and self.r == 1:
            self._kernel = nullspace_kernel()
            if compiled and self._kernel is None:
                raise InputError(
                    "compiled", compiled, "needs numba (pip install numba), which is missing here"
                )
        if self._kernel is not None:
            self._out = np.zeros(2)
            self._ints = np.array([m, n, m, m, n, self._lwork, 0], dtype=np.intc)
            self._jobs = np.frombuffer(b"AA", dtype=np.int8).copy()
            self._scratch = (np.empty(m * n), np.empty(m), np.empty(m * m), np.empty(n * n))
            self._no_orient = np.zeros(n)

    @property
    def compiled(self) -> bool:
        """True when the update runs as the compiled kernel (numba, r = 1)."""
        return self._kernel is not None

    @property
    def svd_workspace(self) -> tuple[np.ndarray, ...]:
        """``(ints, jobs, a, s, u, vt)``: the compiled update's LAPACK arguments and scratch
        (see :func:`~elbowroom.control.nullspace_kernel.nullspace_kernel`), for a kernel that runs
        the update inside it (the fused step). Only when :attr:`compiled`."""
        a, s, u, vt = self._scratch
        return self._ints, self._jobs, a, s, u, vt

    @property
    def sigma_min(self) -> float:
        """The smallest singular value of the last factored ``J`` (computed on demand
        after an update that did not need it, see :meth:`record`)."""
        if self._J_factored is not None:
            s = _gesvd(self._J_factored, compute_uv=0, lwork=self._lwork)[1]
            self._sigma_min = float(s[-1])
            self._J_factored = None
        return self._sigma_min

    @sigma_min.setter
    def sigma_min(self, value: float) -> None:
        self._sigma_min = float(value)
        self._J_factored = None

    def record(
        self, pinv: np.ndarray, N: np.ndarray, sigma_min: float, damping2: float, J: np.ndarray
    ) -> None:
        """Record an update made elsewhere (the fused step; ``N_dot`` written in place):
        ``pinv`` (n, m), ``N`` (1, n), ``sigma_min`` NaN when it was not computed (no
        damping was needed), then :attr:`sigma_min` factors ``J`` (m, n) on demand."""
        self.pinv, self.N = pinv, N
        self.damping2 = damping2
        self._has_prev = True
        if sigma_min == sigma_min:  # not NaN
            self.sigma_min = sigma_min
        else:
            self._sigma_min = 0.0
            self._J_factored = J

    def reset(self) -> None:
        """Forget the previous basis (the next update starts a new continuous sequence)."""
        self._has_prev = False
        self.N_dot[:] = 0.0

    def update(self, J: np.ndarray, dt: float, orient: np.ndarray | None = None) -> None:
        """Factor ``J`` (m, n); update ``pinv``, ``N``, ``N_dot`` (by difference over ``dt``).

        ``orient`` (n,): at the first update after :meth:`reset` and for r = 1, the sign
        of ``N`` is chosen so that ``orient @ N^T > 0`` (SRS arms: ``J_psi``, so ``+x_N``
        raises the arm angle); afterwards continuity alone keeps the sign.
        """
        if self._kernel is not None and self._update_compiled(J, dt, orient):
            return
        U, s, Vt, info = _gesvd(J, compute_uv=1, full_matrices=1, lwork=self._lwork)
        if info != 0:  # LAPACK did not converge (never seen on finite input)
            U, s, Vt = np.linalg.svd(J)
        smin = float(s[-1])
        lam2 = damping2(smin, self.eps, self.lambda_max2)
        self.sigma_min, self.damping2 = smin, lam2
        inv = s / (s * s + lam2)
        self.pinv = (Vt[: self.m].T * inv) @ U.T
        N = Vt[self.m :]
        if self.r == 1:
            if self._has_prev:
                if float(N[0] @ self.N[0]) < 0.0:
                    N = -N
            elif orient is not None and float(orient @ N[0]) < 0.0:
                N = -N
        elif self._has_prev:
            # Orthogonal Procrustes: the rotation Q of the new basis closest to the old one.
            A = self.N @ N.T
            Ua, _, Vta = np.linalg.svd(A)
            N = (Ua @ Vta) @ N
        if self._has_prev:
            np.subtract(N, self.N, out=self.N_dot)
            self.N_dot /= dt
        else:
            self.N_dot[:] = 0.0
        self.N = np.ascontiguousarray(N)
        self._has_prev = True

    def update_then(
        self,
        kernel: Any,
        J: np.ndarray,
        dt: float,
        orient: np.ndarray | None,
        tail: tuple[Any, ...],
    ) -> bool:
        """:meth:`update` by the compiled kernel (r = 1), and in the same call what ``kernel``
        does after it with the arguments ``tail`` (e.g.
        :func:`~elbowroom.control.compiled.null_acceleration_kernel`). False (nothing done)
        without the compiled update or if LAPACK did not converge: then call :meth:`update`."""
        if self._kernel is None:
            return False
        return self._update_compiled(J, dt, orient, kernel, tail)

    def _update_compiled(
        self,
        J: np.ndarray,
        dt: float,
        orient: np.ndarray | None,
        kernel: Any = None,
        tail: tuple[Any, ...] = (),
    ) -> bool:
        """:meth:`update` by the compiled kernel (r = 1); False if LAPACK did not converge."""
        n, m = self.n, self.m
        pinv, N = np.empty((n, m)), np.empty((1, n))
        a, s, u, vt = self._scratch
        info = (kernel or self._kernel)(
            J,
            float(dt),
            self._no_orient if orient is None else np.ascontiguousarray(orient, dtype=float),
            orient is not None,
            self.eps,
            self.lambda_max2,
            self.N,
            self._has_prev,
            pinv,
            N,
            self.N_dot,
            self._out,
            self._ints,
            self._jobs,
            a,
            s,
            u,
            vt,
            *tail,
        )
        if info != 0:
            return False
        self.sigma_min, self.damping2 = self._out.tolist()
        self.pinv, self.N = pinv, N
        self._has_prev = True
        return True
