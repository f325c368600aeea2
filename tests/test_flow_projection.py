"""Pressure projection: divergence to round-off, and L = D G inverted exactly."""

import numpy as np
import pytest

from helix_cosim.flow.grid import Grid
from helix_cosim.flow.solver import LesSolver, SolverSettings


def _random_solver(precision: str, seed: int = 0) -> LesSolver:
    grid = Grid(24, 20, 10, dx=7.0, dy=5.0, dz=3.0)
    solver = LesSolver(grid, SolverSettings(precision=precision, ground="free_slip"))
    rng = np.random.default_rng(seed)
    solver.u[:] = 10.0 + rng.standard_normal(grid.shape)
    solver.v[:] = rng.standard_normal(grid.shape)
    solver.w[:, :, 1:-1] = rng.standard_normal((grid.nx, grid.ny, grid.nz - 1))
    return solver


@pytest.mark.parametrize(("precision", "eps"), [("float64", 2.2e-16), ("float32", 1.2e-7)])
def test_projection_leaves_divergence_at_round_off(precision: str, eps: float) -> None:
    solver = _random_solver(precision)
    g = solver.grid
    div_before = np.abs(solver.divergence()).max()
    solver.project()
    div_after = np.abs(solver.divergence()).max()
    # Scale of the individual difference terms |u|/dx: round-off is eps times that, times a
    # modest factor for the accumulated FFT/Thomas error.
    scale = 11.0 / min(g.dx, g.dy, g.dz)
    assert div_before > 0.1
    assert div_after < 200 * eps * scale
    # Walls untouched.
    assert np.all(solver.w[:, :, 0] == 0.0) and np.all(solver.w[:, :, -1] == 0.0)


def test_projection_is_idempotent_and_keeps_mean_flow() -> None:
    solver = _random_solver("float64", seed=3)
    solver.project()
    u1, v1, w1 = solver.u.copy(), solver.v.copy(), solver.w.copy()
    solver.project()
    assert np.allclose(solver.u, u1, atol=1e-12)
    assert np.allclose(solver.v, v1, atol=1e-12)
    assert np.allclose(solver.w, w1, atol=1e-12)
    # The gradient of a periodic potential has zero mean: bulk velocity is preserved.
    before = _random_solver("float64", seed=3)
    assert np.isclose(before.u.mean(), solver.u.mean(), rtol=0, atol=1e-12)


def test_poisson_solver_inverts_discrete_laplacian() -> None:
    """Independent check: apply the 7-point Neumann/periodic Laplacian to the solution."""
    grid = Grid(12, 10, 8, dx=2.0, dy=3.0, dz=1.5)
    solver = LesSolver(grid, SolverSettings(precision="float64", ground="free_slip"))
    rng = np.random.default_rng(1)
    rhs = rng.standard_normal(grid.shape)
    rhs -= rhs.mean()  # compatibility with the Neumann walls
    phi = solver.poisson.solve(rhs)
    lap = (np.roll(phi, -1, 0) - 2 * phi + np.roll(phi, 1, 0)) / grid.dx**2
    lap += (np.roll(phi, -1, 1) - 2 * phi + np.roll(phi, 1, 1)) / grid.dy**2
    padded = np.concatenate([phi[:, :, :1], phi, phi[:, :, -1:]], axis=2)  # Neumann ghosts
    lap += (padded[:, :, 2:] - 2 * phi + padded[:, :, :-2]) / grid.dz**2
    assert np.abs(lap - rhs).max() < 1e-11


def test_poisson_rejects_wrong_shape() -> None:
    solver = LesSolver(Grid(8, 8, 4, 1.0, 1.0, 1.0), SolverSettings(ground="free_slip"))
    with pytest.raises(ValueError, match="div must have shape"):
        solver.poisson.solve(np.zeros((8, 8, 5)))


def _stretched(nx: int = 12, ny: int = 14, nz: int = 9) -> Grid:
    wy = 1.07 ** np.concatenate([np.arange(ny // 2), np.arange(ny // 2)[::-1]]) * 3.0
    wz = 1.09 ** np.arange(nz) * 1.5
    return Grid(nx, ny, nz, dx=2.0, dy=float(wy.min()), dz=float(wz.min()),
                y_edges=tuple(np.concatenate([[0.0], np.cumsum(wy)])),
                z_edges=tuple(np.concatenate([[0.0], np.cumsum(wz)])))  # fmt: skip


def _fv_laplacian(grid: Grid, phi: np.ndarray) -> np.ndarray:
    """Independent finite-volume Laplacian of a stretched grid (numpy, no solver code):
    net flux (phi difference over the centre distance) through each face over the width."""
    yc = grid.y_centres
    zc = grid.z_centres
    dyc, dzc = np.diff(grid.y_edge_array), np.diff(grid.z_edge_array)
    lap = (np.roll(phi, -1, 0) - 2 * phi + np.roll(phi, 1, 0)) / grid.dx**2
    dist_y = np.diff(np.concatenate([yc, [yc[0] + grid.ly]]))  # centre j to j+1 (periodic)
    flux_y = (np.roll(phi, -1, 1) - phi) / dist_y[None, :, None]  # through the face above j
    lap += (flux_y - np.roll(flux_y, 1, 1)) / dyc[None, :, None]
    flux_z = np.zeros(phi.shape[:2] + (grid.nz + 1,))
    flux_z[:, :, 1:-1] = np.diff(phi, axis=2) / np.diff(zc)[None, None, :]
    lap += np.diff(flux_z, axis=2) / dzc[None, None, :]
    return lap


def test_poisson_solver_inverts_the_stretched_laplacian() -> None:
    grid = _stretched()
    solver = LesSolver(grid, SolverSettings(precision="float64", ground="free_slip"))
    assert not solver.poisson.fft_y  # the eigen-decomposition path
    rng = np.random.default_rng(4)
    rhs = rng.standard_normal(grid.shape)
    rhs -= np.sum(rhs * grid.cell_volumes[None]) / np.sum(grid.cell_volumes) / grid.nx
    phi = solver.poisson.solve(rhs)
    assert np.abs(_fv_laplacian(grid, phi) - rhs).max() < 1e-10


@pytest.mark.parametrize(("precision", "eps"), [("float64", 2.2e-16), ("float32", 1.2e-7)])
def test_projection_on_a_stretched_grid_leaves_divergence_at_round_off(
    precision: str, eps: float
) -> None:
    grid = _stretched()
    solver = LesSolver(grid, SolverSettings(precision=precision, ground="free_slip"))
    rng = np.random.default_rng(5)
    solver.u[:] = 10.0 + rng.standard_normal(grid.shape)
    solver.v[:] = rng.standard_normal(grid.shape)
    solver.w[:, :, 1:-1] = rng.standard_normal((grid.nx, grid.ny, grid.nz - 1))
    assert np.abs(solver.divergence()).max() > 0.1
    solver.project()
    scale = 11.0 / min(grid.dx, grid.dy, grid.dz)
    assert np.abs(solver.divergence()).max() < 200 * eps * scale
