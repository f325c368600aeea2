"""Generator torque law: K from the DTU data, regions, continuity, reference power."""

from __future__ import annotations

import csv
import io
import math
from importlib import resources

import numpy as np
import pytest

from helix_cosim.control import ControllerConfig, GeneratorTorqueLaw


def reference_rows(name: str) -> list[dict[str, str]]:
    """Rows of a reference table shipped with the package (data/dtu10mw/PROVENANCE.md)."""
    text = resources.files("helix_cosim").joinpath("data", "dtu10mw", name).read_text("utf-8")
    return list(csv.DictReader(io.StringIO(text)))


@pytest.fixture
def law() -> GeneratorTorqueLaw:
    return ControllerConfig().torque_law()


def test_hss_gain_is_lss_gain_over_g_cubed(law):
    assert law.k_opt_hss == pytest.approx(13013100.0 / 50.0**3)
    assert law.k_opt_hss == pytest.approx(104.1048)
    # Same law seen from the rotor: G Q_gen = K_LSS omega_rot^2 at omega_gen = G omega_rot.
    omega_rot = 0.8
    assert 50.0 * law.region2_torque(50.0 * omega_rot) == pytest.approx(13013100.0 * 0.64)


@pytest.mark.parametrize("omega_rot", [0.7, 0.8, 0.9])
def test_region2_steady_torque_is_k_omega_squared(law, omega_rot):
    omega_gen = 50.0 * omega_rot
    law.reset(omega_gen)
    for _ in range(100):
        torque = law.step(omega_gen, 0.05)
    assert torque == pytest.approx(law.k_opt_hss * omega_gen**2, rel=1e-12)


def test_region3_constant_electrical_power_matches_reference_curve(law):
    """Above rated: eta Q omega = 10 MW, so shaft power 10 MW / 0.94 = 10.638 MW, the mean
    aerodynamic power of the HAWCStab2 reference curve at 12-25 m/s."""
    rows = [r for r in reference_rows("operating_curve.csv") if float(r["wind_speed_mps"]) >= 12.0]
    reference_power = np.mean([float(r["aero_power_kW_hs2"]) * 1e3 for r in rows])
    for omega_gen in (48.0, 50.265, 53.0):
        law.reset(omega_gen)
        torque = law.step(omega_gen, 0.05)
        assert 0.94 * torque * omega_gen == pytest.approx(10.0e6, rel=1e-12)
        assert torque * omega_gen == pytest.approx(reference_power, rel=1e-3)


def test_rated_torque_value(law):
    """10 MW / (0.94 x 480 rpm): 211.6 kN m on the HSS (the 100 %-efficiency value in the
    sources is 198.9 kN m = 10 MW / 480 rpm)."""
    omega_rated = 480.0 * math.pi / 30.0
    assert law.upper_limit(omega_rated) == pytest.approx(10.0e6 / (0.94 * omega_rated))
    assert law.upper_limit(omega_rated) * 0.94 == pytest.approx(198945.588, rel=1e-4)


def test_continuity_at_region2_to_3_boundary(law):
    omega_x = law.region2_end_generator_speed
    # K omega^3 = P / eta there: omega_x = 46.75 rad/s HSS = 0.935 rad/s rotor (8.93 rpm).
    assert law.k_opt_hss * omega_x**3 == pytest.approx(10.0e6 / 0.94)
    assert omega_x / 50.0 == pytest.approx(0.935, abs=1e-3)
    eps = 1e-6
    below, above = law.upper_limit(omega_x - eps), law.upper_limit(omega_x + eps)
    # No jump: the change is bounded by the larger slope (region 2, 2 K omega) x 2 eps.
    assert abs(above - below) <= 2.0 * law.k_opt_hss * omega_x * 2.0 * eps
    assert below == pytest.approx(law.region2_torque(omega_x - eps))
    assert above == pytest.approx(law.constant_power_torque(omega_x + eps))


def test_continuity_and_hold_across_region15_boundary(law):
    """Speed ramped slowly down through the minimum: the torque follows K omega^2 above it
    and leaves the curve without a jump; below it the PI reduces the torque."""
    dt = 0.05
    omega_min = law.min_generator_speed
    speeds = np.linspace(omega_min + 2.0, omega_min - 1.0, 6001)
    law.reset(speeds[0])
    torques = np.array([law.step(w, dt) for w in speeds])
    above = speeds > omega_min + 0.1  # the falling-speed P action leaves a bit earlier
    np.testing.assert_allclose(torques[above], law.k_opt_hss * speeds[above] ** 2, rtol=1e-12)
    # Largest step change = region-2 slope x speed step + PI increment; no jump at the boundary.
    step = abs(speeds[1] - speeds[0])
    max_change = 2.0 * law.k_opt_hss * speeds[0] * step + law.kp * step + law.ki * 1.0 * dt
    assert np.max(np.abs(np.diff(torques))) <= max_change
    assert torques[-1] < 0.5 * law.k_opt_hss * speeds[-1] ** 2
    assert np.all(torques >= 0.0)


def test_torque_limit_and_zero_speed(law):
    assert law.max_torque == pytest.approx(15.6e6 / 50.0)
    assert law.constant_power_torque(0.0) == law.max_torque
    assert law.reset(0.0) == 0.0


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="generator_efficiency"):
        GeneratorTorqueLaw(50.0, 1e7, 1e7, 1.2, 0.6, 3e5, 1e7, 1e7)
    with pytest.raises(ValueError, match="k_opt_lss"):
        GeneratorTorqueLaw(50.0, -1.0, 1e7, 0.9, 0.6, 3e5, 1e7, 1e7)
    law = ControllerConfig().torque_law()
    with pytest.raises(ValueError, match="dt"):
        law.step(40.0, 0.0)
