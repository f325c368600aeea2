"""Rotor sensitivity to collective pitch: our steady BEM against the reference Cp surface.

Reference: the DTU 10 MW Cp(lambda, theta) surface of the ROSCO toolbox (CCBlade on the OpenFAST
model; NREL/ROSCO Tune_Cases/Cp_Ct_Cq.DTU10MW.txt @ 9646dbda, package data
cp_ct_cq_surface.csv, see PROVENANCE.md). It is an independent rotor computation (other code,
other blade input, tilt and cone included), so levels differ by about 1 %; what must agree is
how Cp changes with pitch near the operating point, and with it the power change of the
study's static-induction cases sic1/sic2 (+1/+2 deg collective) under the K omega^2 law.

Closed loop in region 2: Q_aero = k_opt omega^2 with Q_aero = 1/2 rho pi R^3 U^2 Cp / lambda
gives Cp(lambda, theta) = c lambda^3, c = k_opt / (1/2 rho pi R^5), for any wind speed. The
same equation is solved on the surface and on our BEM (`steady_operating_point`), so the
comparison uses one torque law for both. P = k_opt omega^3 there, so the power change is
(lambda_1 / lambda_0)^3 - 1: pitching lowers Cp, the rotor slows to a lower lambda and loses
more than the surface read at fixed lambda says (asserted below for both models).
"""

import math
from importlib import resources

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator
from scipy.optimize import brentq

from helix_cosim.turbine.steady import steady_operating_point

WIND = 9.0  # m/s, the study's hub-height wind (region 2)
#: region-2 tip-speed ratios: the K omega^2 equilibrium is 7.36 at pitch 0 and falls to 7.05
#: at pitch 4 deg (both models), at every wind speed of region 2 (8-11 m/s)
TSRS = (7.0, 7.25, 7.5)
#: collective pitch [deg]: the surface's lowest value (-1) up to sic2 plus 2 deg of margin
PITCHES = (-1.0, 0.0, 1.0, 2.0, 3.0, 4.0)

# DTU HAWC2 model (ThanasisBarlas/HAWC2Wrapper @ 86a2dd94, src/hawc2_wrapper/examples/
# DTU_10MW_RWT): blade c2_def of hawc2s_master.htc (z from the blade root [m], HAWC2 twist =
# -ours [deg]) and data/DTU_10MW_RWT_ae.dat (r from the root [m], chord [m]). These files are
# not the one blade.csv was converted from (the blade axis table), so they check it.
HUB_RADIUS = 2.8  # m, hub c2_def length in the same htc
HTC_TWIST = ((46.800491, -3.070887), (58.881257, -0.593304), (71.479650, 1.453699),
             (81.304672, 2.824338))  # fmt: skip
AE_CHORD = ((24.677300, 6.192523), (42.433826, 5.121348), (62.443832, 3.461449),
            (78.079087, 2.233845), (84.763506, 1.496706))  # fmt: skip


def _surface_table():
    path = resources.files("helix_cosim").joinpath("data", "dtu10mw", "cp_ct_cq_surface.csv")
    data = np.genfromtxt(str(path), delimiter=",", names=True)
    tsr, pitch = np.unique(data["tsr"]), np.unique(data["pitch_deg"])
    cp = np.full((tsr.size, pitch.size), np.nan)
    cp[np.searchsorted(tsr, data["tsr"]), np.searchsorted(pitch, data["pitch_deg"])] = data["cp"]
    assert not np.isnan(cp).any()
    return tsr, pitch, cp





@pytest.fixture(scope="module")
def surface():
    """Cp(tsr, pitch_deg) of the reference, cubic between its 0.25 x 0.25 deg grid points."""
    tsr, pitch, cp = _surface_table()
    interp = RegularGridInterpolator((tsr, pitch), cp, method="cubic")
    return lambda lam, deg: float(interp([lam, deg])[0])


def _ours(rotor):
    return lambda lam, deg: rotor.coefficients(lam, math.radians(deg), WIND)[0]


def _k_omega2_tsr(cp_of, pitch_deg, c):
    """Tip-speed ratio where Cp(lambda, theta) = c lambda^3 (the K omega^2 equilibrium)."""
    return brentq(lambda lam: cp_of(lam, pitch_deg) - c * lam**3, 5.5, 9.5, xtol=1e-9)


def _optimum_pitch(cp_of, lam):
    """Pitch of maximum Cp at lam [deg]: vertex of a parabola through -1..1.5 deg."""
    deg = np.linspace(-1.0, 1.5, 11)
    a, b, _ = np.polyfit(deg, [cp_of(lam, d) for d in deg], 2)
    return -b / (2.0 * a)


def test_blade_planform_is_the_dtu_hawc2_blade(props):
    # The former SOWFA planform had chord and twist 2.8 m inboard of these (twist 0.4-0.5 deg
    # low, chord 5-9 % small over the outer blade): that made the rotor's optimum pitch at the
    # operating tip-speed ratio -0.4 deg and sic1 lose 1.3 % instead of 0.9 %.
    # Outer blade only for the twist: at 31.8 m the htc's 30 sections and the 40-station axis
    # table differ by 0.22 deg (the htc is coarse where the twist bends). The ae radius runs
    # along the prebent blade, a little longer than z near the tip: chord within 2.2 %.
    b = props.blade
    for z, htc_twist in HTC_TWIST:
        twist = math.degrees(np.interp(z + HUB_RADIUS, b.radius, b.twist))
        assert twist == pytest.approx(-htc_twist, abs=0.03)  # measured <= 0.012 deg
    for r_ae, chord in AE_CHORD:
        assert np.interp(r_ae + HUB_RADIUS, b.radius, b.chord) == pytest.approx(chord, rel=0.03)


def test_cp_surface_level(rotor, surface):
    # Levels: ours is higher by 1.0-2.8 % over the range. The surface's rotor is tilted 5 deg
    # and coned 2.5 deg (cos^3 of the axial wind: -1.1 %); the rest is its own blade input.
    ours = _ours(rotor)
    ratio = np.array([[ours(lam, d) / surface(lam, d) for d in PITCHES] for lam in TSRS])
    assert np.all(ratio > 1.0) and np.all(ratio < 1.035)


def test_cp_pitch_sensitivity_against_surface(rotor, surface):
    # Change of Cp with pitch at fixed lambda, relative to pitch 0, in percent. Measured
    # differences: <= 0.21 points at +1 deg, 0.39 at -1 and +2, 0.59 at +3, 0.87 at +4 deg
    # (lambda 7.0, where the surface loses 11.0 %). Tolerance 0.3 + 0.2 |theta| points: the
    # curvature d2Cp/dtheta2 of two independent rotor computations differs by about 10 %,
    # so the gap grows with the step (1.1 points of an 11 % loss at 4 deg).
    ours = _ours(rotor)
    for lam in TSRS:
        for d in PITCHES:
            ours_pct = 100.0 * (ours(lam, d) / ours(lam, 0.0) - 1.0)
            surf_pct = 100.0 * (surface(lam, d) / surface(lam, 0.0) - 1.0)
            assert ours_pct == pytest.approx(surf_pct, abs=0.3 + 0.2 * abs(d)), (lam, d)


@pytest.mark.parametrize(("lam", "tol_deg"), [(7.0, 0.25), (7.35, 0.1), (7.5, 0.15), (8.0, 0.25)])
def test_optimum_pitch_against_surface(rotor, surface, lam, tol_deg):
    # The optimum pitch sets the first-order loss of a pitch step: near it
    # Cp = Cp_max - k (theta - theta_opt)^2 / 2, so a step of 1 deg loses k (1 - 2 theta_opt) / 2.
    # Measured: ours -0.76, -0.08, +0.17, +0.85 deg; surface -0.57, -0.12, +0.07, +0.68 deg.
    # At the operating lambda 7.35 within 0.1 deg (the SOWFA planform: -0.43 vs -0.17 deg);
    # away from it ours rises faster with lambda (1.6 vs 1.25 deg per unit lambda).
    assert _optimum_pitch(_ours(rotor), lam) == pytest.approx(
        _optimum_pitch(surface, lam), abs=tol_deg
    )


@pytest.mark.parametrize(("offset_deg", "tol_points"), [(1.0, 0.15), (2.0, 0.3)])
def test_sic_power_change_along_the_torque_law(rotor, surface, props, offset_deg, tol_points):
    """sic1/sic2 at 9 m/s: our closed-loop steady power change against the surface's, both on
    the same K omega^2 law (k_opt of the turbine data)."""
    c = props.k_opt / (0.5 * props.air_density * math.pi * props.tip_radius**5)
    base = steady_operating_point(rotor, WIND, 0.0)
    sic = steady_operating_point(rotor, WIND, math.radians(offset_deg))
    assert base.region == sic.region == "2"
    ours_pct = 100.0 * (sic.aero_power / base.aero_power - 1.0)

    lam0 = _k_omega2_tsr(surface, 0.0, c)
    lam1 = _k_omega2_tsr(surface, offset_deg, c)
    surf_pct = 100.0 * ((lam1 / lam0) ** 3 - 1.0)
    # Measured: sic1 -0.91 % vs surface -0.95 %, sic2 -3.32 % vs -3.37 %. Tolerance: 0.15 and
    # 0.3 points, about a tenth of the loss, wider than the surface's grid and interpolation
    # (< 0.02 points) and than the tilt/cone of its rotor (0.02 points in our BEM), narrower
    # than the former SOWFA planform's error (0.36 and 0.60 points).
    assert ours_pct == pytest.approx(surf_pct, abs=tol_points)

    # Closed loop loses more than the surface read at the fixed greedy tip-speed ratio: the
    # rotor slows (lambda_1 < lambda_0), in both models.
    fixed_pct = 100.0 * (surface(lam0, offset_deg) / surface(lam0, 0.0) - 1.0)
    assert lam1 < lam0 and surf_pct < fixed_pct
    lam_ours0 = base.rotor_speed * props.tip_radius / WIND
    lam_ours1 = sic.rotor_speed * props.tip_radius / WIND
    ours_fixed = 100.0 * (_ours(rotor)(lam_ours0, offset_deg) / base.cp - 1.0)
    assert lam_ours1 < lam_ours0 and ours_pct < ours_fixed
    # And the closed-loop figure is exactly the K omega^2 identity P ~ omega^3.
    assert ours_pct == pytest.approx(100.0 * ((lam_ours1 / lam_ours0) ** 3 - 1.0), abs=1e-6)
