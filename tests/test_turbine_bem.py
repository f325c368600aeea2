"""BEM: reference operating curve, momentum theory, solver consistency, shear moments."""

import math

import numpy as np
import pytest

from helix_cosim.turbine.bem import (
    BEMRotor,
    axial_induction,
    buhl_thrust_coefficient,
    prandtl_loss,
)
from helix_cosim.turbine.properties import load_operating_curve
from helix_cosim.turbine.steady import steady_operating_point

BETZ = 16.0 / 27.0





@pytest.fixture(scope="module")
def curve(rotor):
    """Steady points at 6-11 m/s with the reference's own pitch (0 deg from 7 m/s up,
    0.79 deg at 6 m/s where HS2 pitches at minimum rotor speed)."""
    oc = load_operating_curve()
    rows = [i for i, u in enumerate(oc["wind_speed_mps"]) if 6 <= u <= 11]
    points = [
        steady_operating_point(rotor, oc["wind_speed_mps"][i], math.radians(oc["pitch_deg_hs2"][i]))
        for i in rows
    ]
    return {k: v[rows] for k, v in oc.items()}, points


def rel(a, b):
    return np.asarray(a) / np.asarray(b) - 1.0


def test_regions_and_rotor_speed(curve):
    oc, pts = curve
    regions = [p.region for p in pts]
    assert regions == ["1.5", "1.5", "2", "2", "2", "2"]
    rpm = np.array([p.rotor_speed for p in pts]) * 30 / math.pi
    err = rel(rpm, oc["rotor_speed_rpm_hs2"])
    # Region 1.5: held at min speed (0.628 rad/s in the data = 5.997 rpm vs HS2's 6.000).
    assert np.all(np.abs(err[:2]) < 1e-3)
    # Region 2: k_opt w^2 balance. Measured -1.9 to -2.0 %: the DTU controller's k_opt implies
    # a tip-speed ratio of 7.36 with our Cp, HS2 ran at opt_lambda 7.5.
    assert np.all(np.abs(err[2:]) < 0.025)


def test_aero_power_against_both_references(curve):
    oc, pts = curve
    power_kw = np.array([p.aero_power for p in pts]) / 1e3
    err_report = rel(power_kw, oc["power_kW_report"])
    err_hs2 = rel(power_kw, oc["aero_power_kW_hs2"])
    # Measured: report -4.0 % (6 m/s), -1.5 % (7), +0.1 % (8-11); HS2 -5.0, -2.3, -0.7..-1.0 %.
    # 6-7 m/s is region 1.5 (tip-speed ratio 9.3 and 8.0) at HS2's pitch (0.79 deg at 6 m/s,
    # chosen for the flexible, coned, prebent rotor); our rigid rotor's best pitch there is
    # 2.0 deg (then -2.3 % vs HS2), so those two points get the wider tolerance.
    assert np.all(np.abs(err_report[2:]) < 0.005)
    assert np.all(np.abs(err_report[:2]) < 0.045)
    assert np.all(np.abs(err_hs2[2:]) < 0.015)
    assert np.all(np.abs(err_hs2[:2]) < 0.055)


def test_thrust_against_both_references(curve):
    oc, pts = curve
    thrust_kn = np.array([p.thrust for p in pts]) / 1e3
    # Measured: report -0.7..-1.5 %, HS2 -0.9..-2.0 % (rigid rotor without tilt/cone/prebend).
    assert np.all(np.abs(rel(thrust_kn, oc["thrust_kN_report"])) < 0.025)
    assert np.all(np.abs(rel(thrust_kn, oc["aero_thrust_kN_hs2"])) < 0.03)


def test_design_point_coefficients(rotor):
    # DTU report region 2: Cp 0.476, Ct 0.814 at the design tip-speed ratio 7.5, pitch 0.
    cp, ct = rotor.coefficients(7.5, 0.0)
    assert cp == pytest.approx(0.476, rel=0.005)  # measured +0.03 %
    assert ct == pytest.approx(0.814, rel=0.01)  # measured -0.1 %


# Secondary check (different blade model: the OpenFAST blade and polars through CCBlade):
# NREL/ROSCO Tune_Cases/Cp_Ct_Cq.DTU10MW.txt @ 9646dbda (package data cp_ct_cq_surface.csv).
# Its thrust is 5 % below the DTU report's at the design point (Ct 0.771 vs 0.814; ours 0.813)
# and its Cp 1.5 % lower (tilt 5 deg and cone 2.5 deg in CCBlade: -1.1 %), so levels are only
# checked loosely here; the pitch sensitivity, which does agree, is tested in
# test_turbine_pitch_sensitivity.py. Tolerances: measured +- about 1 point.
CCBLADE = [  # tsr, pitch_deg, cp, ct, cp tolerance, ct tolerance (measured Cp, Ct error)
    (6.0, 0.0, 0.425794, 0.628074, 0.07, 0.085),  # +6.0 %, +7.3 %
    (6.0, 2.0, 0.410179, 0.573146, 0.055, 0.075),  # +4.6 %, +6.2 %
    (7.5, 0.0, 0.469147, 0.771029, 0.025, 0.065),  # +1.5 %, +5.5 %
    (7.5, 2.0, 0.457140, 0.686699, 0.025, 0.055),  # +1.4 %, +4.6 %
    (9.0, 0.0, 0.452860, 0.878202, 0.035, 0.055),  # -2.5 %, +4.7 %
    (9.0, 2.0, 0.465603, 0.774059, 0.015, 0.05),  # -0.6 %, +4.2 %
]


@pytest.mark.parametrize(("tsr", "pitch_deg", "cp_ref", "ct_ref", "cp_tol", "ct_tol"), CCBLADE)
def test_against_ccblade_surface(rotor, tsr, pitch_deg, cp_ref, ct_ref, cp_tol, ct_tol):
    cp, ct = rotor.coefficients(tsr, math.radians(pitch_deg))
    assert cp == pytest.approx(cp_ref, rel=cp_tol)
    assert ct == pytest.approx(ct_ref, rel=ct_tol)


def test_power_coefficient_below_betz(rotor):
    cps = [
        rotor.coefficients(tsr, math.radians(p))[0]
        for tsr in np.linspace(3.0, 14.0, 12)
        for p in (-2.0, 0.0, 4.0, 10.0)
    ]
    assert max(cps) < BETZ
    assert 0.45 < max(cps) < 0.5


def test_annulus_momentum_balance(rotor, props):
    """Blade-element loads equal momentum theory per annulus: CT = 4 a F (1 - a) for a < 0.4,
    Buhl's relation above, and the torque balance 4 a' (1 - a) F lambda_r."""
    rho, u = props.air_density, 9.0
    seen_high = False
    for tsr in (5.0, 7.5, 11.0):
        omega = tsr * u / props.tip_radius
        ld = rotor.loads(u, omega, 0.0)
        e, el = ld.elements, rotor.elements
        r = el.radius
        area_q = 0.5 * rho * u**2 * 2 * math.pi * r  # per unit radius
        ct_blade = props.n_blades * e.fn[0] / area_q
        ct_momentum = buhl_thrust_coefficient(e.a[0], e.loss[0])
        assert np.allclose(ct_blade, ct_momentum, rtol=1e-7, atol=1e-9)
        # Torque: dQ = 4 pi r^3 rho U Omega a' (1 - a) F dr (momentum region only).
        mom = e.a[0] <= 0.4
        dq_blade = props.n_blades * e.ft[0] * r
        dq_momentum = 4 * math.pi * r**3 * rho * u * omega * e.a_tan[0] * (1 - e.a[0]) * e.loss[0]
        assert np.allclose(dq_blade[mom], dq_momentum[mom], rtol=1e-7, atol=1e-6)
        seen_high |= bool(np.any(e.a[0] > 0.4))
    assert seen_high  # the Buhl branch was exercised


def test_buhl_relation_and_induction():
    a = np.linspace(0.0, 1.0, 201)
    ct = buhl_thrust_coefficient(a)
    assert ct[-1] == pytest.approx(2.0)  # Buhl: CT(a = 1, F = 1) = 2
    assert np.all(np.abs(np.diff(ct)) < 0.02)  # continuous at a = 0.4
    i = np.searchsorted(a, 0.4)
    assert ct[i] == pytest.approx(4 * 0.4 * 0.6)
    # Inverse: a(k) from the induction function reproduces CT = 4 a F (1-a) / (F-weighted).
    k = np.array([0.1, 0.5, 0.66, 1.0, 2.0])
    loss = np.array([1.0, 1.0, 0.8, 1.0, 0.6])
    a_k = axial_induction(k, loss, np.full(5, 0.3))
    # Blade-element side: CT = 4 F k (1 - a)^2 (from k = sigma' cn / (4 F sin^2 phi)).
    assert np.allclose(4 * loss * k * (1 - a_k) ** 2, buhl_thrust_coefficient(a_k, loss))


def test_prandtl_loss_limits():
    r = np.array([2.81, 10.0, 45.0, 80.0, 89.19])
    f = prandtl_loss(r, np.full(5, 0.2), 3, 2.8, 89.2)
    assert np.all((f > 0) & (f <= 1))
    assert f[2] == pytest.approx(1.0, abs=1e-3)  # mid-span: almost no loss
    assert f[0] < 0.2 and f[-1] < 0.2
    # Where B (R - r) / (2 r sin phi) = ln 2: F_tip = 2/pi acos(1/2) = 2/3 exactly.
    r_third = 1.5 * 89.2 / (1.5 + math.log(2.0))
    f_third = prandtl_loss(np.array([r_third]), np.array([math.pi / 2]), 3, 2.8, 89.2)
    assert f_third[0] == pytest.approx(2.0 / 3.0, rel=1e-12)


def test_element_count_convergence(props):
    cps = [BEMRotor(props, n).coefficients(7.5, 0.0) for n in (40, 160)]
    assert cps[0][0] == pytest.approx(cps[1][0], rel=2e-3)
    assert cps[0][1] == pytest.approx(cps[1][1], rel=2e-3)


def test_shear_tilt_moment_sign_and_zero_mean_yaw(rotor):
    psi = np.linspace(0.0, 2 * math.pi / 3, 24, endpoint=False)  # one 3P period
    kw = dict(wind_speed=9.0, rotor_speed=0.74, pitch=0.0)
    sheared = [rotor.loads(azimuth=p, shear_exponent=0.2, **kw) for p in psi]
    tilt = np.array([s.tilt_moment for s in sheared])
    yaw = np.array([s.yaw_moment for s in sheared])
    m_blade = sheared[0].root_moment[0]
    # Faster wind at the top: upper blades push harder -> positive moment about +y.
    assert np.all(tilt > 0.0)
    assert tilt.mean() > 0.02 * m_blade
    # yaw(-psi) = -yaw(psi) by symmetry: zero mean over the revolution (but not identically).
    assert abs(yaw.mean()) < 1e-9 * m_blade
    assert np.max(np.abs(yaw)) > 1e-4 * m_blade
    # A blade's moment is largest pointing up and smallest pointing down.
    up = rotor.loads(azimuth=0.0, shear_exponent=0.2, **kw).root_moment[0]
    down = rotor.loads(azimuth=math.pi, shear_exponent=0.2, **kw).root_moment[0]
    side = rotor.loads(azimuth=math.pi / 2, shear_exponent=0.2, **kw).root_moment[0]
    assert up > side > down
    # Small-shear linearity: halving alpha about halves the tilt moment.
    half = rotor.loads(azimuth=0.0, shear_exponent=0.1, **kw).tilt_moment
    assert half / tilt[0] == pytest.approx(0.5, rel=0.1)


def test_no_shear_no_tilt_or_yaw(rotor):
    for p in (0.0, 0.4, 1.9):
        ld = rotor.loads(9.0, 0.74, 0.0, azimuth=p)
        scale = ld.root_moment[0]
        assert abs(ld.tilt_moment) < 1e-9 * scale
        assert abs(ld.yaw_moment) < 1e-9 * scale
        assert np.allclose(ld.root_moment, scale, rtol=1e-12)


def test_individual_pitch_changes_blade_moments(rotor):
    ld = rotor.loads(9.0, 0.74, np.radians([0.0, 2.0, 4.0]))
    m = ld.root_moment
    assert m[0] > m[1] > m[2]  # more pitch (towards feather) -> less thrust


def test_parked_and_zero_wind_rotor(rotor):
    parked = rotor.loads(10.0, 0.0, math.radians(90.0))
    assert np.all(parked.elements.a == 0.0)
    assert abs(parked.torque) < 1e6 and parked.thrust > 0
    still_air = rotor.loads(0.0, 0.8, 0.0)
    assert still_air.torque < 0.0  # profile drag brakes a rotor spinning in still air
    with pytest.raises(ValueError, match="wind_speed"):
        rotor.loads(-1.0, 0.8, 0.0)
