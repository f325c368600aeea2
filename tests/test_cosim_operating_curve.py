"""Closed loop through the FMUs against the reference operating curve (DTU 10 MW).

The greedy controller FMU and the turbine FMU in ``bem`` mode, uniform wind, 160 s; the last
40 s are averaged and compared with the reference curve (package data
data/dtu10mw/operating_curve.csv: DTU report and HAWCStab2, see PROVENANCE.md there). Nothing
is tuned to these numbers; the tolerances are what the model reaches (docs/turbine.md explains
the ~2 % low rotor speed: the DTU controller's K_opt with our Cp curve gives a tip-speed ratio
of 7.36 against 7.5).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import bem_scenario

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.turbine.properties import load_operating_curve

RPM = 2 * math.pi / 60

# wind speed [m/s]: (rotor speed, aero power, thrust) relative tolerances
TOLERANCES = {
    # region 1.5: 6 rpm held at fine pitch 0; the reference pitches to 0.8 deg (our rotor's best
    # pitch there is 2 deg, tip-speed ratio 9.3, Buhl's high-induction region): measured power
    # -7.2 % (report) and -8.1 % (HS2) with the DTU HAWC2 blade planform (docs/turbine.md)
    6.0: (0.005, 0.09, 0.06),
    8.0: (0.03, 0.03, 0.05),
    10.0: (0.03, 0.03, 0.05),
    11.0: (0.03, 0.03, 0.05),
}


def _steady(fmu_dir: Path, out: Path, wind: float) -> dict[str, float]:
    raw = bem_scenario(fmu_dir, "greedy", stop_time=160.0, base_step=0.1, record_interval=0.5,
                       wind_speed=wind, name=f"curve_{wind:g}")
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=out)
    ds = open_timeseries(result.folder)
    keep = ds["time"].values >= 120.0
    return {k: float(np.mean(ds[f"T1_turbine.{k}"].values[keep]))
            for k in ("rotor_speed", "aero_power", "thrust", "generator_power", "blade_pitch_1")}


@pytest.mark.parametrize("wind", sorted(TOLERANCES))
def test_greedy_loop_settles_on_the_reference_curve(fmu_dir: Path, tmp_path: Path,
                                                    wind: float) -> None:
    ref = load_operating_curve()
    i = int(np.flatnonzero(ref["wind_speed_mps"] == wind)[0])
    got = _steady(fmu_dir, tmp_path, wind)
    tol_speed, tol_power, tol_thrust = TOLERANCES[wind]
    assert got["rotor_speed"] == pytest.approx(ref["rotor_speed_rpm_hs2"][i] * RPM,
                                               rel=tol_speed)
    assert got["aero_power"] == pytest.approx(ref["power_kW_report"][i] * 1e3, rel=tol_power)
    assert got["aero_power"] == pytest.approx(ref["aero_power_kW_hs2"][i] * 1e3, rel=tol_power)
    assert got["thrust"] == pytest.approx(ref["thrust_kN_report"][i] * 1e3, rel=tol_thrust)
    assert got["thrust"] == pytest.approx(ref["aero_thrust_kN_hs2"][i] * 1e3, rel=tol_thrust)
    # momentum theory bound: power below Betz
    area = math.pi * 89.15**2
    assert got["aero_power"] < 16 / 27 * 0.5 * 1.225 * area * wind**3


def test_above_rated_the_pitch_regulator_holds_rated_speed_and_power(
        fmu_dir: Path, tmp_path: Path) -> None:
    got = _steady(fmu_dir, tmp_path, 14.0)
    assert got["rotor_speed"] == pytest.approx(9.6 * RPM, rel=0.01)
    assert got["generator_power"] == pytest.approx(10.0e6, rel=0.01)
    ref = load_operating_curve()
    i = int(np.flatnonzero(ref["wind_speed_mps"] == 14.0)[0])
    # pitch to feather near the reference's 9.0 deg (different blade model: within 1.5 deg)
    assert math.degrees(got["blade_pitch_1"]) == pytest.approx(ref["pitch_deg_hs2"][i], abs=1.5)
