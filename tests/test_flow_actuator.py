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


def _field_moments(grid: Grid, fields: list[np.ndarray], hub: tuple[float, float, float]):
    """Total force and moments about the hub of force-density fields [N/m^3 / rho]: the
    integral over the cells, each component at its own staggered points."""
    dyc, dzc, dyv, dzw = grid.dy_cells, grid.dz_cells, grid.dy_v, grid.dz_w
    vol_u = grid.dx * dyc[:, None] * dzc[None, :]
    vol_v = grid.dx * dyv[:, None] * dzc[None, :]
    vol_w = grid.dx * dyc[:, None] * dzw[None, :]
    fu, fv, fw = (f.sum(axis=0) for f in fields)  # x integrates out (no x lever arm)
    yu = grid.y_centres[:, None] - hub[1]
    zu = grid.z_centres[None, :] - hub[2]
    yw = grid.y_centres[:, None] - hub[1]
    force = np.array([np.sum(vol_u * fu), np.sum(vol_v * fv), np.sum(vol_w * fw)])
    torque = np.sum(vol_w * fw * yw) - np.sum(vol_v * fv * zu)  # about x
    tilt = np.sum(vol_u * fu * zu)  # lever arm z of the axial force
    yaw = np.sum(vol_u * fu * yu)
    return force, torque, tilt, yaw


def test_projected_loads_equal_the_rotor_loads_on_a_stretched_grid() -> None:
    """Thrust, torque and the tilt/yaw moments (the helix *is* a rotating tilt/yaw moment)
    of the projected field equal those of the point forces, on a wake grid."""
    from helix_cosim.flow.grid import WakeGridSpec

    hub = (300.0, 400.0, 119.0)
    grid = WakeGridSpec(cell=10.0, lx=640.0, ly=800.0, lz=500.0).build([(hub[1], hub[2], 89.15)])
    assert not grid.uniform
    disk = _disk(grid, hub=hub, eps=15.0)
    rng = np.random.default_rng(3)
    r, psi = disk.radius, disk.azimuth
    # thrust with a rotating tilt/yaw part (1P-like), tangential forces giving a torque
    fx = -(2e3 + 1.5e3 * np.cos(psi - 0.7)) * r / r.max() + 10 * rng.standard_normal(r.size)
    ft = 400.0 * (r / r.max())
    fy, fz = -ft * np.cos(psi), -ft * np.sin(psi)
    fields = [np.zeros(grid.shape), np.zeros(grid.shape), np.zeros(grid.shape_w)]
    disk.add_forces(fx, fy, fz, RHO, *fields)
    force, torque, tilt, yaw = _field_moments(grid, fields, hub)
    dy, dz = disk.xyz[:, 1] - hub[1], disk.xyz[:, 2] - hub[2]
    scale = np.abs(fx).sum()
    assert RHO * force == pytest.approx([fx.sum(), fy.sum(), fz.sum()], abs=1e-12 * scale)
    # moments: exact up to the kernel's truncation at 3 eps (tail weight exp(-9) ~ 1e-4 of
    # the peak, slightly asymmetric off the lattice)
    assert RHO * torque == pytest.approx(np.sum(dy * fz - dz * fy), rel=2e-5)
    assert RHO * tilt == pytest.approx(np.sum(dz * fx), rel=2e-5)
    assert RHO * yaw == pytest.approx(np.sum(dy * fx), rel=2e-5)
    # and the kernel-weighted velocity of a linear field is exact there too
    u = 8.0 + 0.01 * (grid.z_centres[None, None, :] - hub[2]) + np.zeros(grid.shape)
    us, _, _ = disk.sample(u, np.zeros(grid.shape), np.zeros(grid.shape_w))
    clear = disk.xyz[:, 2] > 3 * 15.0  # kernels the ground does not cut
    assert np.allclose(us[clear], 8.0 + 0.01 * dz[clear], atol=2e-5)  # truncation only
