"""Pressure projection: FFT in x, y (periodic) and a tridiagonal solve in z (walls).

Solves L phi = div(u*) where L = D G is the exact composition of the staggered divergence
(``operators.divergence``) and gradient (``operators.subtract_gradient``) with dw = 0 on the
ground and the lid (homogeneous Neumann for phi). In Fourier space L becomes, per wavenumber
pair (m, n), a tridiagonal matrix in z with the *modified* wavenumbers

    lambda_x(m) = -(2 - 2 cos(2 pi m / nx)) / dx^2 ,   lambda_y(n) likewise,

so after ``u = u* - G phi`` the divergence is zero to round-off (not just to truncation
error). The (0, 0) mode is singular (phi is defined up to a constant): it is fixed by
phi(k = 0) = 0, which the compatibility condition sum(div) = 0 makes consistent.
The Thomas-algorithm factorisation is computed once per grid.
"""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.fft

from . import jit
from .grid import Grid


@nb.njit(parallel=True, **jit.EXACT)
def _thomas_solve(rhs, cprime, inv_den):
    """Solve the factorised tridiagonal systems (sub/super diagonal = 1) in place along z."""
    nkx, nky, nz = rhs.shape
    for m in nb.prange(nkx):
        for n in range(nky):
            rhs[m, n, 0] = rhs[m, n, 0] * inv_den[m, n, 0]
            for k in range(1, nz):
                rhs[m, n, k] = (rhs[m, n, k] - rhs[m, n, k - 1]) * inv_den[m, n, k]
            for k in range(nz - 2, -1, -1):
                rhs[m, n, k] = rhs[m, n, k] - cprime[m, n, k] * rhs[m, n, k + 1]


class PoissonSolver:
    """Direct solver of the discrete pressure Poisson equation on a ``Grid``.

    Args:
        grid: the grid.
        dtype: float32 or float64; the spectral work arrays use the matching complex type.
        workers: threads for scipy.fft (2 helps 1.3-1.7x on 2 cores, DESIGN.md).
    """

    def __init__(self, grid: Grid, dtype: type = np.float64, workers: int = 1) -> None:
        self.grid = grid
        self.dtype = np.dtype(dtype)
        self.workers = int(workers)
        nx, ny, nz = grid.shape
        nyh = ny // 2 + 1
        lam_x = -(2.0 - 2.0 * np.cos(2.0 * np.pi * np.arange(nx) / nx)) / grid.dx**2
        lam_y = -(2.0 - 2.0 * np.cos(2.0 * np.pi * np.arange(nyh) / ny)) / grid.dy**2
        # Scaled by dz^2: off-diagonals 1, diagonal -2 + lambda dz^2 (-1 at the walls).
        diag = np.empty((nx, nyh, nz))
        diag[:] = -2.0 + (lam_x[:, None, None] + lam_y[None, :, None]) * grid.dz**2
        diag[:, :, 0] += 1.0
        diag[:, :, -1] += 1.0
        upper = np.ones((nx, nyh, nz))
        upper[:, :, -1] = 0.0
        # Singular mean mode: replace row 0 by phi_0 = 0.
        diag[0, 0, 0] = 1.0
        upper[0, 0, 0] = 0.0
        cprime = np.empty_like(diag)
        inv_den = np.empty_like(diag)
        inv_den[:, :, 0] = 1.0 / diag[:, :, 0]
        cprime[:, :, 0] = upper[:, :, 0] * inv_den[:, :, 0]
        for k in range(1, nz):
            inv_den[:, :, k] = 1.0 / (diag[:, :, k] - cprime[:, :, k - 1])
            cprime[:, :, k] = upper[:, :, k] * inv_den[:, :, k]
        self._cprime = cprime.astype(self.dtype)
        self._inv_den = inv_den.astype(self.dtype)
        self._scale = grid.dz**2

    def solve(self, div: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """phi with D G phi = div [div in 1/s gives phi in m^2/s]; ``div`` is not modified."""
        if div.shape != self.grid.shape:
            raise ValueError(f"div must have shape {self.grid.shape}, got {div.shape}")
        # Two 1-D transforms instead of rfftn(axes=(0, 1)): measured 2.5-3x faster here
        # (160 x 60 x 40 float32: 1.1 ms vs 2.6 ms forward, 1.3 ms vs 3.8 ms inverse).
        w = self.workers
        spec = scipy.fft.fft(scipy.fft.rfft(div, axis=1, workers=w), axis=0, overwrite_x=True,
                             workers=w)  # fmt: skip
        spec *= self._scale
        spec[0, 0, 0] = 0.0
        _thomas_solve(spec, self._cprime, self._inv_den)
        spec = scipy.fft.ifft(spec, axis=0, overwrite_x=True, workers=w)
        phi = scipy.fft.irfft(spec, n=self.grid.ny, axis=1, overwrite_x=True, workers=w)
        if out is None:
            return phi.astype(self.dtype, copy=False)
        out[...] = phi
        return out
