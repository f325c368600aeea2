"""Coupled mode: actuator grid, point forces versus BEM, force geometry, MBC pitch."""

import math

import numpy as np
import pytest

from helix_cosim.turbine.bem import BEMRotor
from helix_cosim.turbine.blade import interpolate_blade
from helix_cosim.turbine.coupled import (
    CoupledRotor,
    blade_axial_velocity,
    make_actuator_grid,
    mbc_pitch_at_azimuth,
)
from helix_cosim.turbine.model import TurbineConfig, TurbineModel
from helix_cosim.turbine.properties import load_turbine

N_R, N_AZ = 16, 32




@pytest.fixture(scope="module")
def grid(props):
    return make_actuator_grid(props.root_radius, props.tip_radius, N_R, N_AZ)


def test_grid_definition(grid, props):
    dr = (props.tip_radius - props.root_radius) / N_R
    assert grid.width == pytest.approx(dr)
    assert grid.radius[0] == pytest.approx(props.root_radius + dr / 2)
    assert grid.radius[-1] == pytest.approx(props.tip_radius - dr / 2)
    assert grid.azimuth[1] == pytest.approx(2 * math.pi / N_AZ)
    r, psi = grid.point_radius_azimuth()
    k = 3 * N_AZ + 5  # point k = i * n_az + j
    assert r[k] == grid.radius[3] and psi[k] == grid.azimuth[5]


def bem_induced_velocities(props, grid, u_inf, omega):
    """BEM at the grid radii, and the flow a converged disk would show at the blades."""
    elements = interpolate_blade(props.blade, grid.radius, np.full(grid.n_radial, grid.width))
    bem = BEMRotor(props, elements=elements)
    ld = bem.loads(u_inf, omega, 0.0)
    a, ap = ld.elements.a[0][:, None], ld.elements.a_tan[0][:, None]
    psi = grid.azimuth[None, :]
    u = np.broadcast_to(u_inf * (1 - a), (grid.n_radial, grid.n_azimuthal))
    swirl = omega * grid.radius[:, None] * ap  # Vy = Omega r (1 + a')
    v, w = swirl * np.cos(psi), swirl * np.sin(psi)
    return ld, u, v, w


def test_point_forces_match_bem_for_bem_induced_flow(props, grid):
    u_inf, omega = 9.0, 0.74
    ld, u, v, w = bem_induced_velocities(props, grid, u_inf, omega)
    rotor = CoupledRotor(props, grid)
    pitch = np.zeros(N_AZ)
    pl = rotor.loads(u, v, w, omega, pitch, props.air_density, tip_loss="none")
    # Same relative velocity and polars -> the same force per unit length.
    assert np.allclose(pl.fn, ld.elements.fn[0][:, None], rtol=1e-9)
    assert np.allclose(pl.ft, ld.elements.ft[0][:, None], rtol=1e-9)
    assert pl.thrust == pytest.approx(ld.thrust, rel=1e-9)
    assert pl.torque == pytest.approx(ld.torque, rel=1e-9)
    # The older force form scales the forces by F(phi) at the same inflow angle.
    pl_f = rotor.loads(u, v, w, omega, pitch, props.air_density, tip_loss="force")
    assert np.allclose(pl_f.fn, pl.fn * ld.elements.loss[0][:, None], rtol=1e-9)


@pytest.mark.parametrize("u_inf, omega", [(9.0, 0.74), (6.0, 0.55), (11.0, 0.9)])
def test_momentum_tip_loss_recovers_bem_from_the_annulus_average(props, grid, u_inf, omega):
    """The flow resolves the annulus: give the coupled rotor the annulus-average velocity a
    momentum disk carrying BEM's loads would have, u (U - u) = q / (2 rho), and BEM's load
    per area q; the blade-local velocity (Prandtl factor, Buhl branch) and the loads must be
    BEM's own, at every radius, in the momentum and the Buhl region."""
    ld, u_blade, v, w = bem_induced_velocities(props, grid, u_inf, omega)
    rho = props.air_density
    q = props.n_blades * ld.elements.fn[0] / (2 * np.pi * grid.radius)
    u_annulus = 0.5 * (u_inf + np.sqrt(np.maximum(u_inf**2 - 2 * q / rho, 0.0)))
    tip_root = ld.elements.loss[0] < 0.99
    assert np.all(u_annulus[tip_root] > u_blade[tip_root, 0])  # more induction at the blade
    shape = (N_R, N_AZ)
    rotor = CoupledRotor(props, grid)
    pl = rotor.loads(np.broadcast_to(u_annulus[:, None], shape), v, w, omega, np.zeros(N_AZ),
                     rho, annulus_load=np.broadcast_to(q[:, None], shape))  # fmt: skip
    assert np.allclose(pl.fn, ld.elements.fn[0][:, None], rtol=2e-4)
    assert pl.thrust == pytest.approx(ld.thrust, rel=1e-4)
    assert pl.torque == pytest.approx(ld.torque, rel=1e-4)
    assert np.any(ld.elements.a[0] > 0.4) or u_inf != 9.0  # the Buhl branch is exercised


def test_blade_axial_velocity_limits():
    """No load, no loss or no through-flow: the blade sees the annulus velocity; otherwise
    the map is BEM's induction relation, 4 a F (1 - a) up to a = 0.4 and Buhl's above."""
    rho, u = 1.225, 6.75
    q = np.array([0.0, 37.2, 10.0, 37.2, 37.2])
    f = np.array([0.5, 1.0, 0.5, 0.5, 0.5])
    uu = np.array([u, u, u, u, -1.0])
    ub = blade_axial_velocity(uu, q, f, rho)
    assert ub[0] == u and ub[4] == -1.0 and ub[1] == pytest.approx(u, rel=1e-12)
    free = u + q / (2 * rho * u)
    a = 1 - ub / free
    c = 4 * (1 - u / free) * (u / free)  # annulus thrust coefficient 4 ab (1 - ab)
    assert a[2] < 0.4 and 4 * a[2] * 0.5 * (1 - a[2]) == pytest.approx(c[2], rel=1e-12)
    buhl = 8 / 9 + (4 * 0.5 - 40 / 9) * a[3] + (50 / 9 - 4 * 0.5) * a[3] ** 2
    assert a[3] > 0.4 and buhl == pytest.approx(c[3], rel=1e-12)
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match=r"loss \(Prandtl's factor F\) must lie in"):
            blade_axial_velocity(uu, q, bad, rho)
    with pytest.raises(ValueError, match="tip_loss must be one of"):
        CoupledRotor(load_turbine(), make_actuator_grid(2.8, 89.15, 4, 4)).loads(
            np.ones((4, 4)), 0.0, 0.0, 0.7, np.zeros(4), 1.225, tip_loss="prandtl")


def test_point_force_geometry(props, grid):
    """Forces on the fluid: sum fx = -thrust; torque on the rotor = -(r x f)_x summed."""
    rotor = CoupledRotor(props, grid)
    rng = np.random.default_rng(3)
    shape = (N_R, N_AZ)
    u = 7.0 + rng.uniform(-0.5, 0.5, shape)
    v = rng.uniform(-0.5, 0.5, shape)
    w = rng.uniform(-0.5, 0.5, shape)
    pl = rotor.loads(u, v, w, 0.7, np.full(N_AZ, 0.01), props.air_density)
    r, psi = grid.point_radius_azimuth()
    y, z = -r * np.sin(psi), r * np.cos(psi)  # point at hub + r (0, -sin psi, cos psi)
    fx, fy, fz = pl.fx.ravel(), pl.fy.ravel(), pl.fz.ravel()
    assert -fx.sum() == pytest.approx(pl.thrust, rel=1e-12)
    torque_on_rotor = -np.sum(y * fz - z * fy)  # x-component of r x (-f_fluid)
    assert torque_on_rotor == pytest.approx(pl.torque, rel=1e-12)
    assert pl.torque > 0 and pl.thrust > 0
    # Tangential force on the fluid has no radial component.
    assert np.allclose(y * fy + z * fz, 0.0, atol=1e-6 * np.abs(fy).max())


def test_mbc_pitch_reconstruction():
    psi_b = 0.4 + 2 * math.pi * np.arange(3) / 3
    theta0, tc, ts = 0.02, 0.03, -0.01
    blade = theta0 + tc * np.cos(psi_b) + ts * np.sin(psi_b)
    az = np.linspace(0, 2 * math.pi, 50)
    expected = theta0 + tc * np.cos(az) + ts * np.sin(az)
    assert np.allclose(mbc_pitch_at_azimuth(blade, psi_b, az), expected, atol=1e-15)
    assert np.allclose(mbc_pitch_at_azimuth(blade, psi_b, psi_b), blade, atol=1e-15)


def test_blade_interpolation_on_grid(props, grid):
    rotor = CoupledRotor(props, grid)
    field = np.cos(grid.azimuth)[None, :] * grid.radius[:, None]
    psi_b = np.array([0.0, 2 * math.pi / N_AZ * 2.5, 2 * math.pi - 1e-3])
    vals = rotor.blade_values(field, psi_b)
    assert np.allclose(vals[0], grid.radius)  # on a column
    mid = 0.5 * (np.cos(grid.azimuth[2]) + np.cos(grid.azimuth[3]))
    assert np.allclose(vals[1], grid.radius * mid)  # halfway between columns
    assert np.allclose(vals[2], grid.radius, rtol=1e-3)  # wraps around 2 pi


def test_model_coupled_mode(props):
    cfg = TurbineConfig(inflow_mode="coupled", n_radial=N_R, n_azimuthal=N_AZ)
    m = TurbineModel(props, cfg)
    m.initialize(9.0, 0.74, 0.0)
    r, psi = m.actuator_points()
    assert r.shape == (N_R * N_AZ,)
    # Vertically sheared sampled flow: positive tilt moment, hub moments from blade moments.
    z = r * np.cos(psi)
    u = 6.5 * (1 + 0.002 * z)
    m.set_point_velocities(u, np.zeros_like(u), np.zeros_like(u))
    out = m.outputs()
    assert out["tilt_moment"] > 0
    fx, fy, fz = m.point_forces()
    assert -fx.sum() == pytest.approx(out["thrust"], rel=1e-12)
    weights = r / r.sum()
    assert out["rotor_wind_speed"] == pytest.approx(np.sum(weights * u), rel=1e-12)
    m.step(0.5, np.zeros(3), m.generator_torque, 9.0)
    assert m.time == 0.5 and np.all(np.isfinite(m.point_forces()[0]))
    with pytest.raises(ValueError, match="u must have 512 values"):
        m.set_point_velocities(np.zeros(10), np.zeros(512), np.zeros(512))


@pytest.mark.parametrize("u_disk, omega, pitch", [(6.75, 0.74, 0.0), (9.0, 0.74, 0.0),
                                                  (5.5, 0.8, -0.07), (3.0, 1.0, -0.07),
                                                  (6.0, 0.6, 0.07)])
def test_momentum_tip_loss_settles_with_held_velocities(props, grid, u_disk, omega, pitch):
    """In the co-simulation the blade velocity uses the previous aero sub-step's load: with
    the flow's velocities held, that iteration must settle (it ran away before the windmill
    branch was capped: the 4 deg DIC at -4 deg pitch in turbulence, ladder 2026-12-23), also
    for a heavily loaded rotor (negative pitch, low velocity, overspeed)."""
    rotor = CoupledRotor(props, grid)
    shape = (N_R, N_AZ)
    u = np.full(shape, u_disk)
    q = np.zeros(shape)
    thrust = []
    for _ in range(10):
        ld = rotor.loads(u, np.zeros(shape), np.zeros(shape), omega, np.full(N_AZ, pitch),
                         props.air_density, annulus_load=q)  # fmt: skip
        q = rotor.annulus_load(ld)
        thrust.append(ld.thrust)
    steps = np.abs(np.diff(thrust))
    assert steps[-1] <= 1e-6 * thrust[-1]
    assert np.all(steps[2:] <= 0.5 * steps[1:-1] + 1e-9 * thrust[-1])  # contracts
    vx = rotor._blade_velocity(u, q, omega * grid.radius[:, None] + 0 * u, props.air_density)
    assert np.all(vx <= 1.11 * u_disk) and np.all(vx >= 0.3 * u_disk)


def test_blade_velocity_kernel_matches_numpy_iteration(props, grid):
    """The compiled secant (_blade_velocity_kernel) is the numpy iteration of the model's
    definition to round-off, over the whole range it meets: light and heavy loads (momentum,
    Buhl and the capped windmill branch), slow and fast rotors, cross-flow, and the points
    where the map is the identity (no load, reversed flow)."""
    rotor = CoupledRotor(props, grid)
    rng = np.random.default_rng(7)
    shape = (N_R, N_AZ)
    rho = props.air_density
    for scale in (0.2, 1.0, 3.0):
        u = rng.uniform(2.0, 12.0, shape)
        q = scale * 2.0 * rho * u**2 * rng.uniform(0.0, 0.5, shape)  # ab up to 1/2 (x scale)
        q[0, :4] = 0.0  # unloaded
        q[1, :4] = -50.0  # propeller load
        u[2, :4] = -1.0  # reversed flow
        omega = rng.uniform(0.4, 1.1)
        vy = omega * grid.radius[:, None] + rng.normal(0.0, 1.0, shape)
        fast = rotor._blade_velocity(u, q, vy, rho)
        reference = rotor._blade_velocity_numpy(u, q, vy, rho)
        assert np.all(np.isfinite(fast))
        np.testing.assert_allclose(fast, reference, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(fast[:3, :4], u[:3, :4])


def test_blade_velocity_kernel_survives_a_zero_blade_velocity(props, grid):
    """Prandtl's exponents divide by |sin phi|: at a zero axial velocity the kernel gives F = 1
    (numpy's inf -> arccos(0)) instead of numba's ZeroDivisionError."""
    from helix_cosim.turbine.coupled import _blade_loss

    assert _blade_loss(0.0, 50.0, 40.0, 3.0, props.root_radius, props.tip_radius) == \
        pytest.approx(1.0)
    assert _blade_loss(0.0, 0.0, 40.0, 3.0, props.root_radius, props.tip_radius) == \
        pytest.approx(1.0)
