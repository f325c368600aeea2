"""Rotor-coupling calibration: the filtered-disk velocity correction (flow/disk_correction.py).

References, all independent of the LES:
* Shapiro, Gayme & Meneveau (2019): linear filtered-disk theory, disk-averaged excess velocity
  (1 - kappa) = 4 eps / (sqrt(2 pi) D) of the induction for a Gaussian of width eps;
* 1-D momentum theory, C_T = 4 a (1 - a), for a uniformly loaded disk;
* the BEM model's steady greedy operating point (turbine.steady) and the same blade-element
  force model as the coupled turbine on an ideal (unfiltered) momentum-theory disk.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.flow import FlowConfig, FlowModel
from helix_cosim.flow.actuator import polar_points
from helix_cosim.flow.disk_correction import FilteredDiskCorrection, momentum_disk_velocity
from helix_cosim.turbine.bem import BEMRotor
from helix_cosim.turbine.coupled import CoupledRotor, make_actuator_grid
from helix_cosim.turbine.properties import load_turbine
from helix_cosim.turbine.steady import steady_operating_point

RHO, WIND, ROOT, TIP = 1.225, 9.0, 2.8, 89.15
N_RADIAL, N_AZIMUTHAL = 16, 32


def correction(eps: float) -> tuple[FilteredDiskCorrection, np.ndarray, np.ndarray]:
    xyz, r, _ = polar_points((0.0, 0.0, 119.0), N_RADIAL, N_AZIMUTHAL, ROOT, TIP)
    area = 2.0 * np.pi * r * (TIP - ROOT) / N_RADIAL / N_AZIMUTHAL
    return FilteredDiskCorrection(xyz[:, 1], xyz[:, 2], area, eps, RHO), r, area


def filtered_disk_forward(corr: FilteredDiskCorrection, q: np.ndarray) -> np.ndarray:
    """What the kernel samples on a filtered disk in a uniform stream (streamtube theory)."""
    return corr.sample_from_aux(momentum_disk_velocity(corr.spread_to_aux(q),
                                                     np.full(corr.n_aux, WIND), RHO))


@pytest.mark.parametrize("eps", [25.0, 40.0])
def test_linear_limit_is_the_shapiro_correction(eps: float) -> None:
    corr, r, area = correction(eps)
    q = np.full(r.size, 0.5 * RHO * WIND**2 * 0.01)  # C_T = 0.01: linear regime
    u_ideal = momentum_disk_velocity(q, WIND, RHO)[0]
    excess = np.sum(area * (filtered_disk_forward(corr, q) - u_ideal)) / area.sum()
    shapiro = 4.0 * eps / (np.sqrt(2.0 * np.pi) * 2.0 * TIP)
    assert excess / (WIND - u_ideal) == pytest.approx(shapiro, rel=0.03)


@pytest.mark.parametrize("eps", [25.0, 40.0, 80.0])
@pytest.mark.parametrize("shape", ["uniform", "blade_like"])
def test_correction_recovers_the_ideal_disk_velocity(eps: float, shape: str) -> None:
    corr, r, area = correction(eps)
    ct = (
        np.full(r.size, 0.75)
        if shape == "uniform"
        else 0.9 * np.sqrt(np.sin(np.pi * (r - ROOT) / (TIP - ROOT)))
    )
    q = 0.5 * RHO * WIND**2 * ct
    u_ideal = momentum_disk_velocity(q, WIND, RHO)
    sampled = filtered_disk_forward(corr, q)
    assert np.sum(area * (sampled - u_ideal)) / area.sum() > 0.05 * WIND * eps / 40.0
    corrected = corr.correct(sampled, -q * area)
    assert np.abs(corrected - u_ideal).max() < 2e-3


def test_no_load_leaves_the_sample_and_bad_input_raises() -> None:
    corr, r, _ = correction(40.0)
    u = np.linspace(8.0, 10.0, r.size)
    assert np.array_equal(corr.correct(u, np.zeros(r.size)), u)
    with pytest.raises(ValueError, match="kernel_width"):
        FilteredDiskCorrection(np.zeros(3), np.zeros(3), np.ones(3), 0.0, RHO)
    with pytest.raises(ValueError, match="area"):
        FilteredDiskCorrection(np.zeros(3), np.zeros(3), np.zeros(3), 10.0, RHO)


@pytest.mark.slow
def test_les_uniform_disk_matches_momentum_theory_once_corrected() -> None:
    ct = 0.75
    cfg = FlowConfig.from_dict({
        "grid": {"nx": 96, "ny": 60, "nz": 48}, "inflow": "uniform", "wind_speed": WIND,
        "turbines": [{"x": 600.0, "y": 600.0, "z": 480.0}], "probes": [],
        "kernel_width": 40.0})  # fmt: skip
    model = FlowModel(cfg)
    model.initialize()
    disk = model._disks[0]
    thrust = 0.5 * RHO * np.pi * TIP**2 * ct * WIND**2
    n = model.n_points(0)
    model.set_point_forces(0, -thrust * disk.radius / disk.radius.sum(), np.zeros(n),
                           np.zeros(n))  # fmt: skip
    for _ in range(150):
        model.step(0.8)
    u_theory = WIND * (1.0 - 0.5 * (1.0 - np.sqrt(1.0 - ct)))
    sampled = disk.rotor_average(model.sampled_velocities(0)[0])
    corrected = model.rotor_averaged_wind_speed(0)
    assert sampled > 1.1 * u_theory  # the filtered disk sees too little induction ...
    # ... the corrected one agrees with momentum theory up to the domain's blockage
    # (rotor area / cross-section = 2.2 %, measured +1.6 %)
    assert u_theory < corrected < 1.03 * u_theory


def ideal_disk_coupled_operating_point(
    wind: float = WIND, n_radial: int = N_RADIAL, tip_loss: str = "momentum"
) -> tuple[float, float, float]:
    """Greedy steady state of the coupled turbine's blade-element force model on an ideal
    momentum-theory disk (annulus momentum, axial and swirl): (rotor speed [rad/s],
    aero power [W], thrust [N]). What a perfectly calibrated flow would give."""
    props = load_turbine()
    grid = make_actuator_grid(props.root_radius, props.tip_radius, n_radial, 1)
    rotor = CoupledRotor(props, grid)
    r, n_b = grid.radius, props.n_blades

    def loads(omega: float):  # noqa: ANN202
        u, swirl = np.full(r.size, 0.75 * wind), np.zeros(r.size)
        q = np.zeros((r.size, 1))  # the load that induced u (none at first)
        for _ in range(200):  # damped fixed point of annulus momentum
            ld = rotor.loads(u[:, None], swirl[:, None], np.zeros((r.size, 1)), omega,
                             np.zeros(1), props.air_density, tip_loss=tip_loss,
                             annulus_load=q)  # fmt: skip
            q_new = rotor.annulus_load(ld)
            qt = n_b * ld.ft[:, 0] / (2.0 * np.pi * r)
            u_new = momentum_disk_velocity(q_new[:, 0], wind, props.air_density)
            u = 0.5 * (u + u_new)
            swirl = 0.5 * (swirl + qt / (2.0 * props.air_density * u_new))
            q = 0.5 * (q + q_new)
        return ld

    omega = brentq(lambda w: loads(w).torque - props.k_opt * w * w, 0.5, 1.0, xtol=1e-6)
    ld = loads(omega)
    return omega, ld.torque * omega, ld.thrust


@pytest.mark.parametrize("n_radial, tolerance", [(N_RADIAL, 0.01), (32, 0.005)])
def test_coupled_force_model_on_an_ideal_disk_reproduces_bem(n_radial, tolerance) -> None:
    """The tip/root-loss form of the coupled rotor (blade-local velocity from BEM's momentum
    balance) on a momentum-theory disk: BEM's greedy power and thrust, up to the actuator
    grid's radial discretisation (16 annuli in the FMUs), converging with more annuli."""
    bem = steady_operating_point(BEMRotor(load_turbine()), WIND)
    omega, power, thrust = ideal_disk_coupled_operating_point(n_radial=n_radial)
    assert power == pytest.approx(bem.aero_power, rel=tolerance)
    assert thrust == pytest.approx(bem.thrust, rel=tolerance)
    assert omega == pytest.approx(bem.rotor_speed, rel=tolerance)
    # the older form (sampled u, forces x F) misses BEM's thrust by 4 %: what changed
    _, _, thrust_force_form = ideal_disk_coupled_operating_point(n_radial=n_radial,
                                                                 tip_loss="force")
    assert thrust_force_form < (1.0 - 0.03) * bem.thrust


COARSE = {"nx": 64, "ny": 32, "nz": 24, "dx": 40.0, "dy": 40.0, "dz": 40.0}


@pytest.mark.slow
def test_closed_loop_coupled_rotor_matches_bem_at_coarse_resolution(fmu_dir, tmp_path) -> None:
    raw = {
        "scenario": {"name": "calibration_coarse"},
        "simulation": {
            "stop_time": 150.0,
            "base_step": 0.2,
            "record_interval": 1.0,
            "fmu_dir": str(fmu_dir),
            "progress": False,
        },
        "wind": {"speed": WIND},
        "flow": {"inflow": "uniform", "rate": 4, "parameters": dict(COARSE)},
        "turbines": [{"name": "T1", "strategy": "greedy", "position": [535.0, 640.0, 119.0]}],
    }
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    assert result.status == "completed"
    ds = open_timeseries(result.folder)
    t = ds["time"].values
    late = t >= 120.0
    speed = ds["T1_turbine.rotor_speed"].values
    assert np.ptp(speed[late]) < 2e-3 * speed[late].mean()  # settled, rotor speed free
    power = ds["T1_turbine.aero_power"].values[late].mean()
    thrust = ds["T1_turbine.thrust"].values[late].mean()
    bem = steady_operating_point(BEMRotor(load_turbine()), WIND)
    assert power == pytest.approx(bem.aero_power, rel=0.05)
    # thrust: the coupled force model itself (Prandtl factor on the forces, no Glauert/Buhl
    # branch) gives 5 % less than BEM on an ideal disk, so compare the flow side with that
    _, ideal_power, ideal_thrust = ideal_disk_coupled_operating_point()
    assert ideal_thrust == pytest.approx(bem.thrust, rel=0.06)
    assert thrust == pytest.approx(ideal_thrust, rel=0.03)
    assert power == pytest.approx(ideal_power, rel=0.04)
