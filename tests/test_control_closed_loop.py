"""Closed-loop checks of the torque law and pitch regulator on a one-degree-of-freedom rotor.

Stand-in plant, independent of the turbine package:
    J d(omega)/dt = Q_aero - G Q_gen,  Q_aero = 0.5 rho pi R^2 U^3 Cp(lambda, theta) / omega
with Cp from the ROSCO/CCBlade surface of the DTU 10 MW (package data
data/dtu10mw/cp_ct_cq_surface.csv, see PROVENANCE.md there), J the total drivetrain inertia
on the LSS (turbine.toml drivetrain_inertia) and the DTU pitch actuator as a linear
second-order servo (1 Hz, damping 0.7; turbine.toml [pitch_actuator]), discretised exactly
(zero-order hold).
Results are compared with the reference operating curve (operating_curve.csv, HAWCStab2
columns), which comes from a different aerodynamic model.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from importlib import resources

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator
from scipy.linalg import expm
from scipy.optimize import brentq

from helix_cosim.control import (
    ControllerConfig,
    Greedy,
    Measurements,
    WindTurbineController,
)


def reference_rows(name: str) -> list[dict[str, str]]:
    """Rows of a reference table shipped with the package (data/dtu10mw/PROVENANCE.md)."""
    text = resources.files("helix_cosim").joinpath("data", "dtu10mw", name).read_text("utf-8")
    return list(csv.DictReader(io.StringIO(text)))


RHO = 1.225  # kg/m^3, DTU's usual value (turbine.toml air_density: not stated in the sources)
RADIUS = 178.3 / 2.0  # m
INERTIA = 160099282.208  # kg m^2, turbine.toml drivetrain_inertia (total, on the LSS)
ACTUATOR_FREQUENCY = 1.0  # Hz
ACTUATOR_DAMPING = 0.7
DT = 0.05  # s, controller and plant step


def _read_csv(name: str) -> dict[str, np.ndarray]:
    rows = reference_rows(name)
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


@pytest.fixture(scope="module")
def cp_surface() -> RegularGridInterpolator:
    data = _read_csv("cp_ct_cq_surface.csv")
    tsr = np.unique(data["tsr"])
    pitch = np.unique(data["pitch_deg"])
    # Long format, tsr major: reshape and check the ordering instead of assuming it.
    cp = data["cp"].reshape(tsr.size, pitch.size)
    assert np.allclose(data["tsr"].reshape(tsr.size, pitch.size)[:, 0], tsr)
    return RegularGridInterpolator((tsr, pitch), cp)


@pytest.fixture(scope="module")
def operating_curve() -> dict[str, np.ndarray]:
    return _read_csv("operating_curve.csv")


def _aero_torque(cp: RegularGridInterpolator, omega: float, wind: float, pitch: float) -> float:
    tsr = np.clip(omega * RADIUS / wind, 3.0, 14.75)
    theta = np.clip(math.degrees(pitch), -1.0, 24.75)
    power = 0.5 * RHO * math.pi * RADIUS**2 * wind**3 * float(cp((tsr, theta)))
    return power / omega


def _actuator_matrices() -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation of x'' + 2 zeta w x' + w^2 x = w^2 u."""
    w = 2.0 * math.pi * ACTUATOR_FREQUENCY
    a = np.array([[0.0, 1.0], [-(w**2), -2.0 * ACTUATOR_DAMPING * w]])
    b = np.array([[0.0], [w**2]])
    m = expm(np.block([[a, b], [np.zeros((1, 3))]]) * DT)
    return m[:2, :2], m[:2, 2]


def simulate(
    cp: RegularGridInterpolator,
    wind: Callable[[float], float],
    duration: float,
    omega0: float,
    pitch0: float = 0.0,
    config: ControllerConfig | None = None,
) -> dict[str, np.ndarray]:
    """Run controller + rotor; returns time series of speed, pitch, torque, aero power."""
    cfg = config or ControllerConfig()
    g = cfg.gearbox_ratio
    ctrl = WindTurbineController(cfg, Greedy())
    phi, gamma = _actuator_matrices()
    actuator = np.array([pitch0, 0.0])  # pitch [rad], pitch rate [rad/s] (all blades equal)
    omega, azimuth = omega0, 0.0
    n = int(round(duration / DT))
    out = {k: np.empty(n) for k in ("t", "omega", "pitch", "torque", "aero_power")}
    for k in range(n):
        t = k * DT
        m = Measurements(
            azimuth=azimuth % (2.0 * math.pi),
            rotor_speed=omega,
            generator_speed=g * omega,
            blade_pitch=np.full(3, actuator[0]),
            root_moment_oop=np.zeros(3),
            wind_speed=wind(t),
        )
        if k == 0:
            ctrl.reset(t, m)
        ctrl.step(t, DT, m)
        o = ctrl.outputs()
        q_aero = _aero_torque(cp, omega, wind(t), actuator[0])
        out["t"][k], out["omega"][k], out["pitch"][k] = t, omega, actuator[0]
        out["torque"][k], out["aero_power"][k] = o["generator_torque_command"], q_aero * omega
        omega += DT * (q_aero - g * o["generator_torque_command"]) / INERTIA
        azimuth += DT * omega
        actuator = phi @ actuator + gamma * o["pitch_command_1"]
    return out


def _k_omega2_equilibrium(cp: RegularGridInterpolator, wind: float) -> float:
    """Rotor speed [rad/s] where the aero torque at fine pitch equals K_LSS omega^2."""
    k_lss = ControllerConfig().k_opt_lss
    return brentq(
        lambda w: _aero_torque(cp, w, wind, 0.0) - k_lss * w**2,
        3.1 * wind / RADIUS,
        14.5 * wind / RADIUS,
    )


def test_region2_settles_on_the_k_omega2_curve(cp_surface, operating_curve):
    """9 m/s: steady speed at the K omega^2 equilibrium, close to the reference curve."""
    wind = 9.0
    expected = _k_omega2_equilibrium(cp_surface, wind)
    run = simulate(cp_surface, lambda t: wind, 300.0, omega0=0.9 * expected)
    final = run["omega"][-200:]
    assert np.ptp(final) < 1e-4 * expected
    assert final.mean() == pytest.approx(expected, rel=2e-3)
    assert np.all(run["pitch"] == 0.0)  # below rated the regulator sits at fine pitch
    # Against the HAWCStab2 reference (different blade model): within 4 %.
    ref_rpm = np.interp(
        wind, operating_curve["wind_speed_mps"], operating_curve["rotor_speed_rpm_hs2"]
    )
    assert final.mean() * 30.0 / math.pi == pytest.approx(ref_rpm, rel=0.04)


def test_region15_holds_minimum_rotor_speed(cp_surface, operating_curve):
    """5 m/s: the K omega^2 curve alone would settle near 3.9 rpm; the PI holds 6 rpm."""
    wind = 5.0
    cfg = ControllerConfig()
    assert _k_omega2_equilibrium(cp_surface, wind) < 0.8 * cfg.min_rotor_speed
    run = simulate(cp_surface, lambda t: wind, 300.0, omega0=0.75)
    final = run["omega"][-200:]
    assert final.mean() == pytest.approx(cfg.min_rotor_speed, rel=2e-3)
    ref_rpm = np.interp(
        wind, operating_curve["wind_speed_mps"], operating_curve["rotor_speed_rpm_hs2"]
    )
    assert final.mean() * 30.0 / math.pi == pytest.approx(ref_rpm, rel=5e-3)
    # The torque there is below the region-2 curve and positive.
    q = run["torque"][-1]
    assert 0.0 < q < cfg.torque_law().region2_torque(cfg.gearbox_ratio * final[-1])


def test_wind_step_above_rated_settles_at_rated_speed(cp_surface, operating_curve):
    """Step 10 -> 14 m/s: rated speed, rated power and the reference pitch are reached."""
    cfg = ControllerConfig()
    omega_rated = cfg.rated_generator_speed / cfg.gearbox_ratio

    def wind(t: float) -> float:
        return 10.0 if t < 20.0 else 14.0

    run = simulate(cp_surface, wind, 200.0, omega0=_k_omega2_equilibrium(cp_surface, 10.0))
    before = run["t"] < 20.0
    assert np.all(run["pitch"][before] == 0.0)
    # Settled within 0.2 % of rated speed 100 s after the step (measured: about 60 s).
    tail = run["t"] > 120.0
    assert np.max(np.abs(run["omega"][tail] / omega_rated - 1.0)) < 2e-3
    # Overspeed of this instantaneous 4 m/s step with the DTU gains and inertia: 16.5 %
    # measured; 20 % would mean a much slower or weaker regulator.
    assert run["omega"].max() < 1.2 * omega_rated
    # Shaft power = rated electrical power / efficiency = 10.638 MW, the reference curve's
    # aerodynamic power above rated (HAWCStab2 maxpow 10638.3 kW).
    power = run["aero_power"][tail].mean()
    assert power == pytest.approx(cfg.rated_power / cfg.generator_efficiency, rel=2e-3)
    ref_power = np.interp(
        14.0, operating_curve["wind_speed_mps"], operating_curve["aero_power_kW_hs2"]
    )
    assert power == pytest.approx(ref_power * 1e3, rel=5e-3)
    # Pitch vs the reference curve (8.99 deg from HAWCStab2, different blade model): 1 deg.
    ref_pitch = np.interp(14.0, operating_curve["wind_speed_mps"], operating_curve["pitch_deg_hs2"])
    assert math.degrees(run["pitch"][tail].mean()) == pytest.approx(ref_pitch, abs=1.0)


def test_started_at_rated_pitch_stays_put(cp_surface):
    """Reset at the steady above-rated state (18 m/s): no transient, no drift."""
    cfg = ControllerConfig()
    omega_rated = cfg.rated_generator_speed / cfg.gearbox_ratio
    power = cfg.rated_power / cfg.generator_efficiency
    pitch = math.radians(
        brentq(
            lambda th: (
                _aero_torque(cp_surface, omega_rated, 18.0, math.radians(th)) * omega_rated - power
            ),
            5.0,
            24.0,
        )
    )
    run = simulate(cp_surface, lambda t: 18.0, 60.0, omega0=omega_rated, pitch0=pitch)
    assert np.max(np.abs(run["omega"] / omega_rated - 1.0)) < 1e-3
    assert np.max(np.abs(run["pitch"] - pitch)) < math.radians(0.1)
