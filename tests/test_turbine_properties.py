"""Turbine data loader, blade resampling and polar blending."""

import math
from importlib import resources

import numpy as np
import pytest

from helix_cosim.turbine.actuator import ActuatorParameters
from helix_cosim.turbine.blade import BlendedPolars, element_edges, make_elements
from helix_cosim.turbine.properties import (
    available_turbines,
    load_operating_curve,
    load_turbine,
)


def test_scalars_in_si(props):
    assert props.n_blades == 3
    assert props.tip_radius == 89.2 and props.root_radius == 2.8
    assert props.hub_height == 119.0
    # Total drivetrain inertia = ElastoDyn rotor inertia + G^2 J_gen (both in the data).
    assert props.drivetrain_inertia == pytest.approx(
        props.rotor_inertia + props.gearbox_ratio**2 * props.generator_inertia, rel=1e-12
    )
    assert props.min_rotor_speed == pytest.approx(6.0 * 2 * math.pi / 60, rel=1e-3)
    assert props.rated_power == 10.0e6
    assert props.rated_aero_power * props.generator_efficiency == pytest.approx(
        props.rated_power, rel=1e-4
    )
    assert props.actuator_max_rate == pytest.approx(math.radians(10.0))
    assert props.pitch_gain_schedule_kk2 == pytest.approx(402.9 * (math.pi / 180) ** 2)


def test_k_opt_on_both_shafts(props):
    # Q_gen = K_HSS (G w)^2 and Q_LSS = G Q_gen  =>  Q_LSS = G^3 K_HSS w^2.
    w = 0.8
    q_lss = props.k_opt * w**2
    q_gen = props.k_opt_hss * (props.gearbox_ratio * w) ** 2
    assert props.gearbox_ratio * q_gen == pytest.approx(q_lss, rel=1e-12)
    assert props.k_opt_hss == pytest.approx(104.1048, rel=1e-6)


def test_k_opt_consistent_with_design_tip_speed_ratio(props):
    # Independent of our aerodynamics: k = 1/2 rho pi R^5 Cp / tsr^3 with the DTU report's
    # Cp = 0.476 gives the tsr the DTU controller's k_opt implies (HS2 used opt_lambda 7.5).
    tsr = (0.5 * props.air_density * math.pi * props.tip_radius**5 * 0.476 / props.k_opt) ** (1 / 3)
    assert 7.2 < tsr < 7.5


def test_actuator_defaults_from_turbine(props):
    assert ActuatorParameters.from_turbine(props) == ActuatorParameters()


def test_unknown_turbine_lists_available():
    assert "dtu10mw" in available_turbines()
    with pytest.raises(ValueError, match="unknown turbine name 'nrel5mw'.*dtu10mw"):
        load_turbine("nrel5mw")


def test_blade_and_polars(props):
    b = props.blade
    # DTU HAWC2 blade axis: 40 stations from the root (2.8 m) to the tip (89.166 m).
    assert b.radius.size == 40 and np.all(np.diff(b.radius) > 0)
    assert b.radius[0] == props.root_radius and 89.1 < b.radius[-1] <= props.tip_radius
    assert not b.chord.flags.writeable
    assert [p.name for p in props.polars][0] == "FFA_W3_241"
    cyl = props.polar("Cylinder")
    assert np.all(cyl.cl == 0.0) and np.all(cyl.cd == 0.6)
    assert cyl.alpha[0] == pytest.approx(-math.pi) and cyl.alpha[-1] == pytest.approx(math.pi)
    with pytest.raises(ValueError, match="unknown polar"):
        props.polar("NACA0012")


def test_package_files_present():
    root = resources.files("helix_cosim").joinpath("data", "dtu10mw")
    for name in ("turbine.toml", "blade.csv", "operating_curve.csv", "PROVENANCE.md"):
        assert root.joinpath(name).is_file(), name


def test_operating_curve_columns():
    oc = load_operating_curve()
    assert oc["wind_speed_mps"][0] == 4 and oc["wind_speed_mps"][-1] == 25
    assert oc["rotor_speed_rpm_hs2"][4] == pytest.approx(6.422705)


def test_element_resampling(props):
    edges = element_edges(props.root_radius, props.tip_radius, 40, "cosine")
    assert edges[0] == props.root_radius and edges[-1] == pytest.approx(props.tip_radius)
    el = make_elements(props, 40)
    assert el.width.sum() == pytest.approx(props.tip_radius - props.root_radius)
    el_uniform = make_elements(props, 7, "uniform")
    assert np.all(np.diff(el_uniform.width) == pytest.approx(0.0))
    with pytest.raises(ValueError, match="spacing"):
        make_elements(props, 10, "log")


def test_polar_blending_by_thickness(props):
    thick = np.array([0.241, 0.30, 0.93, 1.0, 0.20])
    bp = BlendedPolars(props.polars, thick)
    assert np.allclose(bp.weights.sum(axis=1), 1.0)
    names = [p.name for p in sorted(props.polars, key=lambda p: p.relative_thickness)]
    # 24.1 %: pure FFA_W3_241; 20 % clamps to it; 100 %: pure cylinder.
    assert bp.weights[0, names.index("FFA_W3_241")] == 1.0
    assert bp.weights[4, names.index("FFA_W3_241")] == 1.0
    assert bp.weights[3, names.index("Cylinder")] == 1.0
    # 93 %: (0.93 - 0.60) / (1.0 - 0.60) = 0.825 cylinder, rest FFA_W3_600.
    assert bp.weights[2, names.index("Cylinder")] == pytest.approx(0.825)
    assert bp.weights[2, names.index("FFA_W3_600")] == pytest.approx(0.175)
    # Lookup of the pure airfoil equals linear interpolation of its source polar.
    p241 = props.polar("FFA_W3_241")
    alpha = np.radians(np.array([-7.3, 0.0, 5.5, 13.1, 170.0]))
    cl, cd = bp.coefficients(np.tile(alpha[:, None], (1, thick.size)))
    assert np.allclose(cl[:, 0], np.interp(alpha, p241.alpha, p241.cl), atol=1e-14)
    assert np.allclose(cd[:, 0], np.interp(alpha, p241.alpha, p241.cd), atol=1e-14)
    # Angles outside [-pi, pi) wrap around.
    cl_wrapped, _ = bp.coefficients(np.tile(alpha[:, None] + 2 * np.pi, (1, thick.size)))
    assert np.allclose(cl_wrapped, cl, atol=1e-12)
