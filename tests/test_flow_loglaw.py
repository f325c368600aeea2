"""Neutral boundary layer (pressure-driven half channel) reproduces the log law near the ground.

Set-up (units H = 1, u_* = 1): periodic 2H x 2H x H box, 32 x 32 x 16 cells, rough wall
z0 = 1e-4 H with the log-law wall model, free-slip lid, body force u_*^2 / H (which fixes
the wall stress of the equilibrium state to u_*^2), Smagorinsky C_s = 0.16 with
Mason-Thomson damping. Started from the log profile plus 10 % noise, run 8 H/u_*
(~8000 steps, coarse and short on purpose) and averaged over the second half.

Tolerances, stated: mean U(z) within 10 % of (u_*/kappa) ln(z/z0) over z <= 0.35 H (the
surface layer), mean wall stress within 15 % of u_*^2, resolved turbulence present
(sigma_u / u_* in [1.5, 3.5], atmospheric surface layers give ~2.4). The non-dimensional
shear phi = kappa z / u_* dU/dz is known to overshoot 1 near the wall with Smagorinsky
(log-layer mismatch, ~1.5 here, see docs/flow.md); it is bounded, not asserted to be 1.
The same holds on a grid stretched in z above the surface layer (uniform to 0.44 H, then
growing by 8 % per cell to the lid), as the wake grids are.
"""

import numpy as np
import pytest

from helix_cosim.flow.grid import Grid, stretched_widths
from helix_cosim.flow.sgs import KAPPA
from helix_cosim.flow.solver import LesSolver, SolverSettings

H, U_STAR, Z0 = 1.0, 1.0, 1.0e-4


def _grid(kind: str) -> Grid:
    n = 32
    if kind == "uniform":
        return Grid(n, n, 16, 2 * H / n, 2 * H / n, H / 16)
    widths, _ = stretched_widths(0.44 * H, 0.56 * H, H / 16, 1.08, 1.0)
    edges = np.concatenate([[0.0], np.cumsum(widths)])
    return Grid(n, n, widths.size, 2 * H / n, 2 * H / n, float(widths.min()),
                z_edges=tuple(edges * H / edges[-1]))  # fmt: skip


@pytest.mark.parametrize("kind", ["uniform", "stretched"])
def test_neutral_boundary_layer_follows_log_law(kind: str) -> None:
    grid = _grid(kind)
    n, nz = grid.nx, grid.nz
    settings = SolverSettings(ground="wall", z0=Z0, body_force=(U_STAR**2 / H, 0.0, 0.0))
    solver = LesSolver(grid, settings)
    rng = np.random.default_rng(0)
    zc = grid.z_centres
    log_law = U_STAR / KAPPA * np.log(zc / Z0)
    solver.u[:] = log_law[None, None, :] * (1 + 0.1 * rng.standard_normal(grid.shape))
    solver.v[:] = 0.5 * rng.standard_normal(grid.shape)
    solver.w[:, :, 1:-1] = 0.5 * rng.standard_normal((n, n, nz - 1))
    solver.project()
    t_end = 8.0 * H / U_STAR
    dt = 0.35 * grid.dz / (U_STAR / KAPPA * np.log(H / Z0))  # CFL ~ 0.35 at the lid speed
    profiles, stresses, sigma_u = [], [], []
    while solver.time < t_end:
        solver.advance(dt)
        if solver.time > 0.5 * t_end:
            profiles.append(solver.u.mean(axis=(0, 1)))
            stresses.append(solver.tau_x.mean())
            sigma_u.append(solver.u[:, :, 2].std())
    mean_u = np.mean(profiles, axis=0)
    surface = zc <= 0.35 * H
    ratio = mean_u[surface] / log_law[surface]
    assert np.all(np.abs(ratio - 1.0) < 0.10), ratio
    assert abs(np.mean(stresses) / U_STAR**2 - 1.0) < 0.15
    assert 1.5 < np.mean(sigma_u) / U_STAR < 3.5
    zf = grid.z_faces[1:-1]
    phi = KAPPA * zf / U_STAR * np.diff(mean_u) / np.diff(zc)
    assert np.all((phi[:5] > 0.7) & (phi[:5] < 1.8)), phi[:5]
