"""Inviscid kinetic-energy conservation of the advection scheme and its RK3 dissipation.

Semi-discretely the divergence-form central scheme conserves kinetic energy exactly for a
discretely divergence-free field (Morinishi et al. 1998): sum(u . N(u)) dV = 0 to round-off;
on a stretched grid its finite-volume form (Verstappen & Veldman 2003) conserves
sum(Omega u . N(u)) with the control volumes Omega of each velocity component, also checked.
Fully discrete, RK3 damps a mode of frequency omega by |R(i omega dt)|^2 - 1 ~ -(omega dt)^4 / 12
per step, so the energy lost over a fixed time falls as dt^3: that is the documented
dissipation, and the test measures its order.
"""

import numpy as np
import pytest

from helix_cosim.flow.grid import Grid
from helix_cosim.flow.solver import LesSolver, SolverSettings


def stretched_grid(nx: int = 16, ny: int = 16, nz: int = 8, ratio: float = 1.08) -> Grid:
    """A grid stretched in y (cells grow then shrink, periodic) and z (growing upwards),
    neighbouring cells differing by up to ``ratio``."""
    half = ratio ** np.arange(ny // 2)
    wy = np.concatenate([half, half[::-1]])
    wz = ratio ** np.arange(nz)
    return Grid(
        nx, ny, nz, dx=1.0, dy=float(wy.min()), dz=float(wz.min()),
        y_edges=tuple(np.concatenate([[0.0], np.cumsum(wy)])),
        z_edges=tuple(np.concatenate([[0.0], np.cumsum(wz)])),
    )  # fmt: skip


GRIDS = {"uniform": lambda: Grid(16, 16, 8, dx=1.0, dy=1.0, dz=1.0), "stretched": stretched_grid}


def _weighted(solver: LesSolver, a: tuple, b: tuple) -> float:
    """sum over the three components of Omega a_i b_i (control-volume weighted product)."""
    return float(
        np.sum(solver._vol_u[None] * a[0] * b[0])
        + np.sum(solver._vol_v[None] * a[1] * b[1])
        + np.sum(solver._vol_w[None, :, 1:-1] * a[2][:, :, 1:-1] * b[2][:, :, 1:-1])
    )


def _inviscid_random_field(seed: int = 0, grid: Grid | None = None) -> LesSolver:
    grid = grid or Grid(16, 16, 8, dx=1.0, dy=1.0, dz=1.0)
    settings = SolverSettings(
        smagorinsky_constant=0.0,
        nu_molecular=0.0,
        ground="free_slip",
        precision="float64",
        cfl_limit=1.7,
    )
    solver = LesSolver(grid, settings)
    rng = np.random.default_rng(seed)
    # Smooth random field: a few low modes, so the scheme is well resolved.
    for arr in (solver.u, solver.v, solver.w):
        noise = rng.standard_normal(arr.shape)
        spec = np.fft.rfftn(noise)
        kx = np.fft.fftfreq(arr.shape[0])[:, None, None]
        ky = np.fft.fftfreq(arr.shape[1])[None, :, None]
        kz = np.fft.rfftfreq(arr.shape[2])[None, None, :]
        spec *= np.exp(-((kx**2 + ky**2 + kz**2) / 0.02))
        arr[:] = np.fft.irfftn(spec, s=arr.shape, axes=(0, 1, 2))
    solver.w[:, :, 0] = 0.0
    solver.w[:, :, -1] = 0.0
    solver.project()
    scale = 1.0 / np.sqrt(2 * solver.kinetic_energy() / (3 * grid.n_cells))
    for arr in (solver.u, solver.v, solver.w):
        arr *= scale  # rms velocity ~ 1 m/s
    return solver


@pytest.mark.parametrize("kind", GRIDS)
def test_advection_conserves_energy_semi_discretely(kind: str) -> None:
    solver = _inviscid_random_field(grid=GRIDS[kind]())
    vel = (solver.u, solver.v, solver.w)
    rhs = solver.compute_rhs()
    work = _weighted(solver, vel, rhs)
    scale = np.sqrt(_weighted(solver, rhs, rhs) * _weighted(solver, vel, vel))
    assert scale > 1e-3
    assert abs(work) / scale < 1e-13


def test_stretched_scheme_is_not_conservative_without_the_face_averaged_fluxes() -> None:
    """The check above can fail: distance-weighted transport velocities (the 'natural'
    interpolation on a stretched grid) break the skew symmetry, visibly above round-off."""
    solver = _inviscid_random_field(grid=stretched_grid())
    m = solver.metrics
    solver._m = (m.idx, m.idyc, m.idzc, m.idyv, m.idzw, m.wyp, m.wym, m.wzp, m.wzm)  # swapped
    vel = (solver.u, solver.v, solver.w)
    rhs = solver.compute_rhs()
    work = _weighted(solver, vel, rhs)
    scale = np.sqrt(_weighted(solver, rhs, rhs) * _weighted(solver, vel, vel))
    assert abs(work) / scale > 1e-6


@pytest.mark.parametrize("kind", GRIDS)
def test_advection_conserves_momentum_semi_discretely(kind: str) -> None:
    solver = _inviscid_random_field(seed=2, grid=GRIDS[kind]())
    ru, rv, _ = solver.compute_rhs()
    mom_u = np.sum(solver._vol_u[None] * ru)
    mom_v = np.sum(solver._vol_v[None] * rv)
    assert abs(mom_u) < 1e-12 * np.sum(solver._vol_u[None] * np.abs(ru))
    assert abs(mom_v) < 1e-12 * np.sum(solver._vol_v[None] * np.abs(rv))


def _energy_loss(dt: float, t_end: float = 2.0, grid: Grid | None = None) -> float:
    solver = _inviscid_random_field(grid=grid)
    e0 = solver.kinetic_energy()
    for _ in range(round(t_end / dt)):
        solver.advance(dt)
    return (e0 - solver.kinetic_energy()) / e0


@pytest.mark.parametrize("kind", GRIDS)
def test_rk3_energy_dissipation_is_small_and_third_order(kind: str) -> None:
    losses = np.array([_energy_loss(dt, grid=GRIDS[kind]()) for dt in (0.2, 0.1, 0.05)])
    assert np.all(losses > 0)  # RK3 dissipates, never amplifies, in this range
    assert losses[0] < 2e-3  # peak CFL ~ 1.3 over 2 time units (~4 eddy turnovers)
    orders = np.log2(losses[:-1] / losses[1:])
    assert np.all(orders > 2.6) and np.all(orders < 3.6), orders
