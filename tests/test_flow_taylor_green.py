"""Decaying 2-D Taylor-Green vortex in the x-y plane against the analytic solution.

u = U sin(x) cos(y), v = -U cos(x) sin(y), w = 0 on a (2 pi)^2 periodic plane, constant in
z between free-slip walls: an exact Navier-Stokes solution that decays as exp(-2 nu t).
The measured orders are asserted: 2 in space (central differences), 3 in time (RK3 with a
projection per stage).
"""

import numpy as np

from helix_cosim.flow.grid import Grid
from helix_cosim.flow.solver import LesSolver, SolverSettings

NU = 0.05
U0 = 1.0
T_END = 2.0


def _run(n: int, dt: float) -> tuple[LesSolver, float]:
    h = 2 * np.pi / n
    grid = Grid(n, n, 3, dx=h, dy=h, dz=h)
    solver = LesSolver(
        grid,
        SolverSettings(
            smagorinsky_constant=0.0, nu_molecular=NU, ground="free_slip", precision="float64"
        ),
    )
    xf, yc = grid.x_faces[:, None, None], grid.y_centres[None, :, None]
    xc, yf = grid.x_centres[:, None, None], grid.y_faces[None, :, None]
    solver.u[:] = U0 * np.sin(xf) * np.cos(yc)
    solver.v[:] = -U0 * np.cos(xc) * np.sin(yf)
    steps = round(T_END / dt)
    for _ in range(steps):
        solver.advance(dt)
    decay = np.exp(-2 * NU * solver.time)
    exact_u = U0 * np.sin(xf) * np.cos(yc) * decay
    exact_v = -U0 * np.cos(xc) * np.sin(yf) * decay
    err = np.sqrt(np.mean((solver.u - exact_u) ** 2 + (solver.v - exact_v) ** 2))
    return solver, float(err)


def test_taylor_green_space_order_two() -> None:
    errors = [_run(n, dt=0.02)[1] for n in (8, 16, 32)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 2e-3  # close to the analytic decay on 32^2
    assert np.all(orders > 1.85) and np.all(orders < 2.3), orders


def test_taylor_green_time_order_three() -> None:
    n = 16
    reference, _ = _run(n, dt=0.025)
    diffs = []
    for dt in (0.4, 0.2, 0.1):
        solver, _ = _run(n, dt=dt)
        diffs.append(np.sqrt(np.mean((solver.u - reference.u) ** 2)))
    orders = np.log2(np.array(diffs[:-1]) / np.array(diffs[1:]))
    assert np.all(orders > 2.7), orders


def test_taylor_green_stays_divergence_free_and_planar() -> None:
    solver, _ = _run(16, dt=0.1)
    assert np.abs(solver.divergence()).max() < 1e-12
    assert np.abs(solver.w).max() < 1e-12


def _stretched_y_run(n: int, dt: float = 0.02) -> float:
    """Taylor-Green on x uniform, y on the smooth periodic map y = s + a sin(s) (cells vary
    by +-20 %); the rms error against the exact solution at T_END."""
    h = 2 * np.pi / n
    s = np.arange(n + 1) * h
    edges = s + 0.2 * np.sin(s)
    widths = np.diff(edges)
    grid = Grid(n, n, 3, dx=h, dy=float(widths.min()), dz=h, y_edges=tuple(edges))
    solver = LesSolver(grid, SolverSettings(smagorinsky_constant=0.0, nu_molecular=NU,
                                            ground="free_slip", precision="float64"))  # fmt: skip
    xf, yc = grid.x_faces[:, None, None], grid.y_centres[None, :, None]
    xc, yf = grid.x_centres[:, None, None], grid.y_faces[None, :, None]
    solver.u[:] = U0 * np.sin(xf) * np.cos(yc)
    solver.v[:] = -U0 * np.cos(xc) * np.sin(yf)
    solver.project()
    for _ in range(round(T_END / dt)):
        solver.advance(dt)
    decay = np.exp(-2 * NU * solver.time)
    err_u = solver.u - U0 * np.sin(xf) * np.cos(yc) * decay
    err_v = solver.v + U0 * np.cos(xc) * np.sin(yf) * decay
    return float(np.sqrt(np.mean(err_u**2 + err_v**2)))


def test_taylor_green_on_a_stretched_grid_converges_at_second_order() -> None:
    errors = np.array([_stretched_y_run(n) for n in (16, 32, 64)])
    orders = np.log2(errors[:-1] / errors[1:])
    assert errors[-1] < 2e-3
    assert np.all(orders > 1.8) and np.all(orders < 2.4), orders
