"""Coupled scenarios: the flow FMU wired to the turbine FMUs through the actuator points."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.cosim.wiring import build_system

N_POINTS = 16 * 32
COARSE = {"nx": 64, "ny": 32, "nz": 24, "dx": 40.0, "dy": 40.0, "dz": 40.0}


def coupled(fmu_dir: Path, n_turbines: int = 1, stop_time: float = 8.0,
            strategy: str = "greedy", **flow) -> dict:
    turbines = [{"name": f"T{i + 1}", "strategy": strategy if i == 0 else "greedy",
                 "position": [535.0 + 5 * 178.3 * i, 640.0, 119.0]} for i in range(n_turbines)]
    return {
        "scenario": {"name": f"coupled_{n_turbines}t"},
        "simulation": {"stop_time": stop_time, "base_step": 0.2, "record_interval": 0.4,
                       "fmu_dir": str(fmu_dir), "progress": False},
        "flow": {"inflow": "uniform", "rate": 4, "parameters": dict(COARSE), **flow},
        "turbines": turbines,
    }


def test_template_wires_points_both_ways(fmu_dir: Path) -> None:
    system = build_system(scenario_from_dict(coupled(fmu_dir, 2), source="test"))
    names = [u.spec.name for u in system.units]
    assert names[-1] == "flow"  # Gauss-Seidel: controllers and turbines, then the flow
    labels = {c.label for c in system.connections}
    for t in ("T1", "T2"):
        assert f"flow.{t}_point_u_0 -> {t}_turbine.point_u_0" in labels
        assert f"{t}_turbine.point_fz_{N_POINTS - 1} -> flow.{t}_point_fz_{N_POINTS - 1}" \
            in labels
    flow = system.unit("flow").spec
    assert flow.parameters["T2_x"] == pytest.approx(535.0 + 5 * 178.3)
    assert flow.parameters["inflow_kind"] == 0.0
    assert system.unit("T2_turbine").spec.parameters["inflow_mode"] == 1.0
    # the point vectors are exchanged but not recorded; the probes are
    recorded = {f"{u}.{v}" for u, v in system.record}
    assert not any("_point_" in r or ".point_" in r for r in recorded)
    assert "flow.T1_probe_5D_u3" in recorded and "T2_turbine.thrust" in recorded


def test_flow_section_errors(fmu_dir: Path) -> None:
    raw = coupled(fmu_dir)
    raw["flow"]["inflow"] = "laminar"
    with pytest.raises(ScenarioError, match="flow.inflow.*uniform, turbulent"):
        scenario_from_dict(raw, source="test")
    raw = coupled(fmu_dir)
    raw["flow"]["resolution"] = 20
    with pytest.raises(ScenarioError, match="flow.resolution.*allowed keys"):
        scenario_from_dict(raw, source="test")


def test_short_coupled_run_exchanges_forces_and_velocities(fmu_dir: Path,
                                                           tmp_path: Path) -> None:
    result = run_scenario(scenario_from_dict(coupled(fmu_dir, 1), source="test"),
                          output_dir=tmp_path)
    assert result.status == "completed"
    ds = open_timeseries(result.folder)
    u_rotor = ds["flow.T1_rotor_wind_speed"].values
    # the rotor's force slows the flow at the disk (induction), starting from 9 m/s
    assert u_rotor[0] == pytest.approx(9.0, abs=1e-3)
    assert u_rotor[-1] < 8.9
    thrust = ds["T1_turbine.thrust"].values
    assert np.all(thrust > 3e5)
    # the turbine's own rotor wind is the flow's sampled average
    assert ds["T1_turbine.rotor_wind_speed"].values[-1] == pytest.approx(u_rotor[-1], rel=0.02)
    info = json.loads((result.folder / "run.json").read_text())
    assert info["units"]["flow"]["rate"] == 4
    assert (result.folder / "flow" / "flow_means.nc").is_file()


def test_a_coupled_run_leaves_no_flow_output_folder_in_the_environment(fmu_dir, tmp_path):
    """The flow FMU's output folder is passed through the environment only while the flow
    initialises: a later process (a study's next run) must not inherit it."""
    import os

    from helix_cosim.cosim.runner import run_scenario
    from helix_cosim.fmi.flow_base import FLOW_OUTPUT_ENV

    os.environ.pop(FLOW_OUTPUT_ENV, None)
    raw = coupled(fmu_dir, stop_time=1.6)
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    assert FLOW_OUTPUT_ENV not in os.environ
    assert (result.folder / "flow").is_dir()  # the flow unit still got its folder


def test_the_flow_fmu_scripts_come_from_one_template() -> None:
    """The package's 1- and 2-turbine adapters are the generated text of every layout size."""
    from helix_cosim.fmi.build import FMI_DIR, flow_adapter_source

    for n in (1, 2):
        assert (FMI_DIR / f"helix_flow_{n}t.py").read_text() == flow_adapter_source(n)


def test_three_turbines_in_a_row_exchange_with_their_own_flow_fmu(
    fmu_dir: Path, tmp_path: Path
) -> None:
    """A layout of three turbines runs on HelixFlow3T (built by make fmus): every turbine's
    forces reach the flow and each sees its own disk velocity, the downstream ones less."""
    raw = coupled(fmu_dir, 3, stop_time=40.0)
    raw["flow"]["parameters"]["nx"] = 96  # 3.84 km: room for T3 at 2318 m and its wake
    system = build_system(scenario_from_dict(raw, source="test"))
    assert system.unit("flow").info.path.name == "HelixFlow3T.fmu"
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    ds = open_timeseries(result.folder)
    late = ds["time"].values > 30.0
    speeds = [float(ds[f"flow.T{i}_rotor_wind_speed"].values[late].mean()) for i in (1, 2, 3)]
    thrusts = [float(ds[f"T{i}_turbine.thrust"].values[late].mean()) for i in (1, 2, 3)]
    assert all(t > 1e5 for t in thrusts), thrusts
    assert speeds[0] > speeds[1] > 0.0 and speeds[0] > speeds[2] > 0.0, speeds


def test_a_layout_without_its_flow_fmu_names_the_build_command(fmu_dir: Path) -> None:
    raw = coupled(fmu_dir, 5)
    assert scenario_from_dict(raw, source="test").unit("flow").fmu.name == "HelixFlow5T.fmu"
    with pytest.raises(ScenarioError, match="HelixFlow5T.fmu' does not exist .*build-fmus "
                                            ".*--turbines 5"):
        build_system(scenario_from_dict(raw, source="test"))
