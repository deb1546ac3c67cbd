"""Self-motion as a mass-damping system in the null space (SPEC §5).

    M_N x_N'' + D_N x_N' + K_N (x_N - x_N0) = f_N

with ``x_N' = N q'`` the self-motion velocity and ``f_N = N tau_v`` the
repulsive generalized force. The null-space acceleration command is

    lambda = M_N^-1 (f_N - D_N x_N' - K_N (x_N - x_N0)) - h_N,    h_N = N' q'.

For ``M_N = 0`` (the seed's case C) the system is first order: the desired
velocity ``x_N'* = D_N^-1 (f_N - K_N (x_N - x_N0))`` is tracked with the velocity
gain ``k_v``: ``lambda = k_v (x_N'* - x_N') - h_N``, so ``x_N'`` answers a step
in ``f_N`` with time constant ``1 / k_v``. With ``M_N > 0`` the time constant is
``M_N / D_N`` (scalars). ``x_N`` is integrated from ``x_N'`` (it starts at 0).
"""

from __future__ import annotations

import numpy as np

from elbowroom.control.config import Avoidance


class SelfMotionFilter:
    """The mass-damping law on the r self-motion coordinates."""

    def __init__(self, params: Avoidance, r: int) -> None:
        self.M, self.D, self.K = params.matrices(r)
        self.first_order = not np.any(self.M)
        self.k_v = float(params.k_v)
        self.M_inv = None if self.first_order else np.linalg.inv(self.M)
        self.D_inv = np.linalg.inv(self.D)
        self.has_spring = bool(np.any(self.K))
        self.r = r
        self.x_N = np.zeros(r)

    def reset(self) -> None:
        """Set ``x_N = x_N0 = 0``."""
        self.x_N[:] = 0.0

    @property
    def force_gain(self) -> np.ndarray:
        """``d lambda / d f_N`` (r, r): ``M_N^-1``, or ``k_v D_N^-1`` when ``M_N = 0``. ``lambda``
        is affine in ``f_N``, so a further source ``f`` adds ``force_gain @ f`` to it."""
        if self.first_order:
            return self.k_v * self.D_inv
        assert self.M_inv is not None
        return self.M_inv

    @property
    def time_constant(self) -> float:
        """Time constant [s] of ``x_N'`` for scalar gains: ``M_N/D_N``, or ``1/k_v`` when ``M_N = 0``."""
        if self.first_order:
            return 1.0 / self.k_v
        return float(self.M[0, 0] / self.D[0, 0])

    def acceleration(
        self, f_N: np.ndarray, dx_N: np.ndarray, h_N: np.ndarray, dt: float
    ) -> np.ndarray:
        """``lambda`` (r,) for this period; integrates ``x_N`` by ``x_N' dt``."""
        force = f_N - self.K @ self.x_N if self.has_spring else f_N
        if self.first_order:
            lam = self.k_v * (self.D_inv @ force - dx_N) - h_N
        else:
            assert self.M_inv is not None
            lam = self.M_inv @ (force - self.D @ dx_N) - h_N
        self.x_N += dx_N * dt
        return lam
