"""Actuator points: geometry per docs/interfaces.md, force conservation, sampling."""

import numpy as np
import pytest

from helix_cosim.flow.actuator import ActuatorDisk, polar_points
from helix_cosim.flow.grid import Grid
from helix_cosim.turbine.coupled import make_actuator_grid

RHO = 1.225


def test_point_order_and_azimuth_convention() -> None:
    hub = (100.0, 300.0, 119.0)
    xyz, r, psi = polar_points(hub, 4, 8, 2.8, 89.15)
    dr = (89.15 - 2.8) / 4
    assert np.allclose(np.unique(r), 2.8 + dr * (np.arange(4) + 0.5))  # equal-width annuli
    # k = i * n_az + j
    k = 2 * 8 + 0  # i = 2, psi = 0: straight up
    assert xyz[k] == pytest.approx((100.0, 300.0, 119.0 + r[k]))
    k = 2 * 8 + 2  # psi = pi/2: clockwise seen from upstream -> towards -y
    assert psi[k] == pytest.approx(np.pi / 2)
    assert xyz[k] == pytest.approx((100.0, 300.0 - r[k], 119.0))
    assert np.all(xyz[:, 0] == 100.0)


def test_grid_matches_turbine_side_definition() -> None:
    grid = make_actuator_grid(2.8, 89.15, 16, 32)
    _, r, psi = polar_points((0.0, 0.0, 0.0), 16, 32, 2.8, 89.15)
    r_t, psi_t = grid.point_radius_azimuth()
    assert np.allclose(r, r_t) and np.allclose(psi, psi_t)


def _disk(grid: Grid, hub=(200.0, 240.0, 119.0), eps=40.0) -> ActuatorDisk:
    return ActuatorDisk(grid, hub, 16, 32, 2.8, 89.15, kernel_width=eps)


def test_spreading_conserves_force_also_where_the_kernel_meets_the_ground() -> None:
    grid = Grid(32, 24, 16, 20.0, 20.0, 20.0)
    disk = _disk(grid, hub=(630.0, 20.0, 95.0))  # crosses the periodic y edge, near ground
    rng = np.random.default_rng(0)
    f = [rng.standard_normal(disk.n_points) * 1e4 for _ in range(3)]
    fields = [np.zeros(grid.shape), np.zeros(grid.shape), np.zeros(grid.shape_w)]
    disk.add_forces(*f, RHO, *fields)
    dv = grid.cell_volume
    for fi, field in zip(f, fields, strict=True):
        assert RHO * dv * field.sum() == pytest.approx(fi.sum(), rel=1e-12)
    assert np.all(fields[2][:, :, 0] == 0) and np.all(fields[2][:, :, -1] == 0)


def test_sampling_reproduces_linear_field_and_rotor_average() -> None:
    grid = Grid(32, 32, 24, 20.0, 20.0, 20.0)
    disk = _disk(grid, hub=(300.0, 320.0, 240.0))
    u = np.zeros(grid.shape)
    z_u = grid.z_centres[None, None, :]
    y_u = grid.y_centres[None, :, None]
    u[:] = 8.0 + 0.01 * (z_u - 240.0) + 0.002 * (y_u - 320.0)
    v = np.full(grid.shape, 0.5)
    w = np.zeros(grid.shape_w)
    us, vs, ws = disk.sample(u, v, w)
    expected = 8.0 + 0.01 * (disk.xyz[:, 2] - 240.0) + 0.002 * (disk.xyz[:, 1] - 320.0)
    # Exact up to the kernel truncation at 3 eps (tail weight exp(-9) ~ 1e-4, asymmetric
    # when a point is off the lattice): error < 1e-4 * gradient * eps.
    assert np.allclose(us, expected, rtol=0, atol=2e-5)
    assert np.allclose(vs, 0.5) and np.allclose(ws, 0.0)
    # Area-weighted average of a linear field over the disk = value at the centre.
    assert disk.rotor_average(expected) == pytest.approx(8.0, abs=1e-12)
    assert disk.rotor_average(us) == pytest.approx(8.0, abs=2e-5)


def test_bad_rotor_placement_raises() -> None:
    grid = Grid(32, 24, 8, 20.0, 20.0, 20.0)  # 160 m high: rotor does not fit
    with pytest.raises(ValueError, match="does not fit"):
        _disk(grid)
    with pytest.raises(ValueError, match="kernel_width"):
        _disk(Grid(32, 24, 16, 20.0, 20.0, 20.0), eps=0.0)
    with pytest.raises(ValueError, match="n_radial"):
        polar_points((0, 0, 0), 0, 4, 2.8, 89.15)
