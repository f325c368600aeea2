"""Pressure projection: FFT in x, FFT or eigen-decomposition in y, tridiagonal solve in z.

Solves L phi = div(u*) where L = D G is the exact composition of the staggered finite-volume
divergence (``operators.divergence``) and gradient (``operators.subtract_gradient``) with
dw = 0 on the ground and the lid (homogeneous Neumann for phi). L is a sum of three 1-D
operators, L = Lx + Ly + Lz, each acting along one direction:

* x (uniform, periodic): diagonalised by the FFT with the *modified* wavenumbers
  lambda_x(m) = -(2 - 2 cos(2 pi m / nx)) / dx^2;
* y (periodic): uniform spacing -> FFT likewise; stretched spacing -> Ly = W^-1 S with
  W = diag(dy_j) and S symmetric (fluxes 1/dyv across the faces), so the generalised
  symmetric eigenproblem S q = lambda W q (scipy.linalg.eigh) gives real eigenvalues and
  Ly = Q Lambda Q^T W: the forward transform is the matrix Q^T W, the inverse Q, applied to
  real data before the x FFT (dense ny x ny products, exact to round-off);
* z (walls): per pair of (x, y) modes a tridiagonal system with the stretched coefficients,
  solved by the Thomas algorithm with the factorisation computed once per grid.

After ``u = u* - G phi`` the divergence is zero to round-off (not just to truncation error).
The constant mode is singular (phi is defined up to a constant): it is fixed by
phi(k = 0) = 0, which the compatibility condition sum(div dV) = 0 makes consistent.
"""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.fft
import scipy.linalg

from . import jit
from .grid import Grid


@nb.njit(parallel=True, **jit.EXACT)
def _thomas_solve(rhs, lower, cprime, inv_den):
    """Solve factorised tridiagonal systems along z in place.

    Row k: lower[k] x[k-1] + b[m, n, k] x[k] + upper[k] x[k+1] = rhs; ``cprime`` and
    ``inv_den`` (per mode and level) hold the forward elimination of b and upper. The y
    modes form the innermost loop: their recurrences are independent, so the processor
    overlaps them instead of waiting on one chain (measured 1.8x faster than solving one
    mode after the other on 161 x 84 x 58 modes).
    """
    nkx, nky, nz = rhs.shape
    for m in nb.prange(nkx):
        for n in range(nky):
            rhs[m, n, 0] = rhs[m, n, 0] * inv_den[m, n, 0]
        for k in range(1, nz):
            lk = lower[k]
            for n in range(nky):
                rhs[m, n, k] = (rhs[m, n, k] - lk * rhs[m, n, k - 1]) * inv_den[m, n, k]
        for k in range(nz - 2, -1, -1):
            for n in range(nky):
                rhs[m, n, k] = rhs[m, n, k] - cprime[m, n, k] * rhs[m, n, k + 1]


def periodic_laplacian_eigen(widths: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigen-decomposition of the periodic 1-D finite-volume Laplacian on cells ``widths``.

    (Ly p)_j = [(p_{j+1} - p_j) / dv_{j+1} - (p_j - p_{j-1}) / dv_j] / w_j, dv_j the distance
    of the centres around face j. Returns (eigenvalues (n,) [1/m^2] with the constant mode's
    set to exactly 0 and placed first, forward matrix Q^T W, inverse matrix Q).
    """
    w = np.asarray(widths, dtype=np.float64)
    n = w.size
    dv = 0.5 * (w + np.roll(w, 1))  # face j between cells j-1 and j
    s = np.zeros((n, n))
    for j in range(n):
        jp = (j + 1) % n
        flux = 1.0 / dv[jp]
        s[j, j] -= flux
        s[jp, jp] -= flux
        s[j, jp] += flux
        s[jp, j] += flux
    lam, q = scipy.linalg.eigh(s, np.diag(w))
    order = np.argsort(-lam)  # the constant mode (lambda = 0) first
    lam, q = lam[order], q[:, order]
    lam[0] = 0.0
    return lam, q.T * w[None, :], q


class PoissonSolver:
    """Direct solver of the discrete pressure Poisson equation on a ``Grid``.

    Args:
        grid: the grid (uniform x; uniform or stretched y and z).
        dtype: float32 or float64; the spectral work arrays use the matching complex type.
        workers: threads for scipy.fft.
    """

    def __init__(self, grid: Grid, dtype: type = np.float64, workers: int = 1) -> None:
        self.grid = grid
        self.dtype = np.dtype(dtype)
        self.workers = int(workers)
        nx, ny, nz = grid.shape
        self.fft_y = grid.uniform_y
        if self.fft_y:
            # full FFT in x, real FFT in y (measured 2.5-3x faster than rfftn on 160 x 60 x 40)
            lam_x = -(2.0 - 2.0 * np.cos(2.0 * np.pi * np.arange(nx) / nx)) / grid.dx**2
            nyh = ny // 2 + 1
            lam_y = -(2.0 - 2.0 * np.cos(2.0 * np.pi * np.arange(nyh) / ny)) / grid.dy**2
            self._forward_y = self._inverse_y = None
        else:
            # real FFT in x after the real eigen-transform in y
            nxh = nx // 2 + 1
            lam_x = -(2.0 - 2.0 * np.cos(2.0 * np.pi * np.arange(nxh) / nx)) / grid.dx**2
            lam_y, fwd, inv = periodic_laplacian_eigen(grid.dy_cells)
            self._forward_y = fwd.astype(self.dtype)
            self._inverse_y = inv.astype(self.dtype)
        idzc = 1.0 / grid.dz_cells
        idzw = 1.0 / grid.dz_w
        lower = np.zeros(nz)
        upper = np.zeros(nz)
        lower[1:] = idzc[1:] * idzw[1:-1]
        upper[:-1] = idzc[:-1] * idzw[1:-1]
        diag = np.empty((lam_x.size, lam_y.size, nz))
        diag[:] = (lam_x[:, None, None] + lam_y[None, :, None]) - (lower + upper)[None, None, :]
        up = np.broadcast_to(upper, diag.shape).copy()
        # Singular constant mode: replace row 0 by phi_0 = 0.
        diag[0, 0, 0] = 1.0
        up[0, 0, 0] = 0.0
        cprime = np.empty_like(diag)
        inv_den = np.empty_like(diag)
        inv_den[:, :, 0] = 1.0 / diag[:, :, 0]
        cprime[:, :, 0] = up[:, :, 0] * inv_den[:, :, 0]
        for k in range(1, nz):
            inv_den[:, :, k] = 1.0 / (diag[:, :, k] - lower[k] * cprime[:, :, k - 1])
            cprime[:, :, k] = up[:, :, k] * inv_den[:, :, k]
        self._lower = lower.astype(self.dtype)
        self._cprime = cprime.astype(self.dtype)
        self._inv_den = inv_den.astype(self.dtype)

    def solve(self, div: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """phi with D G phi = div [div in 1/s gives phi in m^2/s]; ``div`` is not modified."""
        if div.shape != self.grid.shape:
            raise ValueError(f"div must have shape {self.grid.shape}, got {div.shape}")
        w = self.workers
        if self.fft_y:
            spec = scipy.fft.fft(scipy.fft.rfft(div, axis=1, workers=w), axis=0,
                                 overwrite_x=True, workers=w)  # fmt: skip
        else:
            spec = scipy.fft.rfft(np.matmul(self._forward_y, div), axis=0, overwrite_x=True,
                                  workers=w)  # fmt: skip
        spec[0, 0, 0] = 0.0
        _thomas_solve(spec, self._lower, self._cprime, self._inv_den)
        if self.fft_y:
            spec = scipy.fft.ifft(spec, axis=0, overwrite_x=True, workers=w)
            phi = scipy.fft.irfft(spec, n=self.grid.ny, axis=1, overwrite_x=True, workers=w)
        else:
            phi = np.matmul(
                self._inverse_y,
                scipy.fft.irfft(spec, n=self.grid.nx, axis=0, overwrite_x=True, workers=w),
            )
        if out is None:
            return phi.astype(self.dtype, copy=False)
        out[...] = phi
        return out
