"""The contracts module (helix_cosim.contracts): light to import, and what both sides of each
contract use agrees with it (controller FMUs, strategy builders, actuator grid, tuned-parameter
files, turbine data)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from helix_cosim import contracts
from helix_cosim.control import strategies as control_strategies
from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.scenario import load_parameter_file, scenario_from_dict
from helix_cosim.fmi.build import (
    FMI_DIR,
    RECIPES,
    FmuBuildError,
    adapter_class,
    controller_adapter_source,
)
from helix_cosim.fmi.controller_base import CONTRACT_INPUTS, CONTRACT_OUTPUTS
from helix_cosim.turbine.data import SCALARS, operating_curve_columns, turbine_scalar
from helix_cosim.turbine.model import TurbineConfig
from helix_cosim.turbine.properties import load_turbine, operating_point

HEAVY = ("numpy", "pythonfmu", "numba")


def _modules_after_import(module: str, watch: tuple[str, ...]) -> list[str]:
    """Which of ``watch`` a fresh interpreter has in sys.modules after ``import module``."""
    code = (f"import sys, json; import {module}; "
            f"print(json.dumps([m for m in {list(watch)!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_contracts_import_only_the_standard_library() -> None:
    assert _modules_after_import("helix_cosim.contracts", HEAVY) == []
    assert _modules_after_import("helix_cosim.turbine.data", HEAVY) == []


def test_the_master_imports_no_fmu_runtime_and_no_les() -> None:
    """The master (runner, scenario loader) reads FMUs through fmpy: it must not load
    pythonfmu, numba, the LES or the turbine physics to know a name or a default."""
    loaded = _modules_after_import(
        "helix_cosim.cosim.runner",
        ("numba", "pythonfmu", "helix_cosim.flow", "helix_cosim.turbine.properties",
         "helix_cosim.fmi.base"))
    assert loaded == []


def test_the_fmu_builder_does_not_import_the_scenario_loader() -> None:
    assert _modules_after_import("helix_cosim.fmi.build", ("helix_cosim.cosim.scenario",)) == []


# ------------------------------------------------------------------ controller contract
def test_controller_fmus_declare_the_contract_names() -> None:
    assert tuple(s.name for s in CONTRACT_INPUTS) == contracts.CONTROLLER_INPUTS
    assert tuple(s.name for s in CONTRACT_OUTPUTS) == contracts.CONTROLLER_OUTPUTS
    for alias, source in contracts.CONTROLLER_INPUT_ALIASES.items():
        assert alias in contracts.CONTROLLER_INPUTS
        turbine = adapter_class(RECIPES[0])
        assert source in {s.name for s in turbine.variable_specs() if s.causality == "output"}


def test_strategy_registry_and_builders_agree() -> None:
    assert list(control_strategies.STRATEGIES) == list(contracts.CONTROL_STRATEGIES)
    for name in contracts.CONTROL_STRATEGIES:
        entry = contracts.STRATEGIES[name]
        assert control_strategies.STRATEGIES[name].allowed == entry.parameters, name
    # the one strategy without a builder there brings its own adapter (ROSCO)
    assert [n for n, e in contracts.STRATEGIES.items() if not e.generated] == ["rosco"]


@pytest.mark.parametrize("name", list(contracts.STRATEGIES))
def test_each_registry_entry_gives_a_controller_fmu(name: str) -> None:
    """The generated adapter of each strategy: class = model, the entry's description, the
    contract, the strategy's parameters and extra outputs; a recipe for it is built by
    default."""
    entry = contracts.STRATEGIES[name]
    recipe = next(r for r in RECIPES if r.model == entry.model)
    assert recipe.role == "controller" and recipe.script == entry.script
    cls = adapter_class(recipe)
    assert cls.__name__ == entry.model and cls.strategy == name
    assert cls.fmu_description == entry.description
    specs = {s.name: s for s in cls.variable_specs()}
    assert {*contracts.CONTROLLER_INPUTS, *contracts.CONTROLLER_OUTPUTS} <= set(specs)
    for p in entry.parameters:
        assert specs[p].causality == "parameter"
    for o in entry.extra_outputs:
        assert specs[o].causality == "output"
    if entry.generated:
        assert f"class {entry.model}(StrategyControllerFmu)" in controller_adapter_source(name)
    else:
        assert (FMI_DIR / entry.script).is_file()
        with pytest.raises(FmuBuildError, match="hand-written adapter"):
            controller_adapter_source(name)


def test_an_unknown_strategy_is_named_with_the_known_ones() -> None:
    with pytest.raises(ValueError, match="unknown strategy 'helixx'; allowed: greedy, sic"):
        contracts.strategy_entry("helixx")


# ------------------------------------------------------------------ actuator points
def test_the_actuator_grid_is_the_turbine_models() -> None:
    config = TurbineConfig()
    assert (config.n_radial, config.n_azimuthal) == (contracts.N_RADIAL, contracts.N_AZIMUTHAL)
    u, v, w = contracts.velocity_names(contracts.flow_prefix(1))
    assert len(u) == contracts.N_POINTS == 512
    assert (u[0], w[-1]) == ("T2_point_u_0", "T2_point_w_511")
    assert contracts.force_names()[2][3] == "point_fz_3"
    assert contracts.split_flow_signal("T12_point_fx_4") == (11, "point_fx_4")
    assert contracts.split_flow_signal(contracts.flow_signal(0, "x")) == (0, "x")
    assert contracts.split_flow_signal("rotor_speed") is None
    assert contracts.split_flow_signal("T0_x") is None  # the scenario counts from T1
    for name, expected in (("point_u_0", True), ("T3_point_fy_1", True), ("T3_x", False),
                           ("thrust", False)):
        assert contracts.is_point_signal(name) is expected


def test_flow_names_count_turbines_as_the_scenario_does() -> None:
    """The flow FMU names the n-th turbine of its layout ``T<n>``, as scenarios and the farm
    template do (``T1_turbine``), and its probes carry their turbine."""
    assert [contracts.flow_prefix(i) for i in range(3)] == ["T1_", "T2_", "T3_"]
    assert contracts.flow_prefix(0) == contracts.turbine_label(0) + "_"
    assert contracts.probe_output(5.0, "u3") == "T1_probe_5D_u3"
    assert contracts.probe_output(2.5, "wake_y", turbine_index=1) == "T2_probe_2.5D_wake_y"
    with pytest.raises(ValueError, match="probe quantity 'u2'; allowed: u, u3, wake_y"):
        contracts.probe_output(3.0, "u2")
    with pytest.raises(ValueError, match="turbine index must be >= 0"):
        contracts.flow_prefix(-1)


@pytest.mark.parametrize(("old", "new"), [
    ("t0_x", "T1_x"),
    ("flow.t1_point_w_300", "flow.T2_point_w_300"),
    ("series/flow.t0_rotor_wind_speed", "series/flow.T1_rotor_wind_speed"),
    ("flow.t11_point_fx_4", "flow.T12_point_fx_4"),
    ("flow.probe_3D_u3", "flow.T1_probe_3D_u3"),
    ("probe_7D_wake_z", "T1_probe_7D_wake_z"),
    ("cross_probe_3D_u", "cross_T1_probe_3D_u"),
    ("snap_cross_probe_3D_u", "snap_cross_T1_probe_3D_u"),
    ("t0_3D_u_disk", "T1_probe_3D_u_disk"),  # the flow model's former default probe
    ("t1_2.5D_wake_y", "T2_probe_2.5D_wake_y"),
])
def test_former_flow_names_map_to_todays(old: str, new: str) -> None:
    assert contracts.current_signal_name(old) == new
    assert contracts.current_signal_name(new) == new  # today's names stay as they are


@pytest.mark.parametrize("name", [
    "T1_turbine.generator_power", "T2_controller.pitch_tilt", "flow.hub_height", "power_T1",
    "u3_5D", "mean_u_x3D", "near_wake_u", "time", "two_u_disk", "flow.T1_probe_3D_u",
    "inflow_u", "T1_turbine.point_u_0",
])
def test_names_that_never_changed_stay(name: str) -> None:
    assert contracts.current_signal_name(name) == name


def test_current_names_refuses_an_old_and_a_new_name_of_one_signal() -> None:
    assert contracts.current_names({"flow.t0_x": 1, "flow.T2_x": 2}) == {"flow.T1_x": 1,
                                                                         "flow.T2_x": 2}
    with pytest.raises(ValueError, match="'flow.t0_x' and another key both name 'flow.T1_x'"):
        contracts.current_names({"flow.T1_x": 1, "flow.t0_x": 1})


# ------------------------------------------------------------------ tuned-parameter files
def test_parameter_file_round_trip(tmp_path: Path) -> None:
    """What the writer writes, the reader maps to FMU parameters: prefixes per section,
    metadata sub-tables and text entries skipped, float values exact."""
    path = contracts.write_parameter_file(tmp_path / "t.toml", {
        contracts.PITCH_ACTUATOR: {"natural_frequency": 0.8, "dead_time": 0.05,
                                   contracts.FIT_TABLE: {"rms_residual_deg": 0.01,
                                                         "source": "x.csv"}},
        contracts.MOMENT_FILTER: {"frequency": 1.0 / 3.0, "damping": 0.7},
        contracts.HELIX_COMPENSATION: {"azimuth_offset": 0.1, "unit": "rad"},
    }, header="a header", units={"pitch_actuator.natural_frequency": "Hz"})
    text = path.read_text()
    assert text.startswith("# a header") and "# Hz" in text
    values = contracts.parameter_file_values(path)
    assert values == {
        "turbine": {"actuator_natural_frequency": 0.8, "actuator_dead_time": 0.05},
        "controller": {"moment_filter_frequency": 1.0 / 3.0, "moment_filter_damping": 0.7,
                       "azimuth_offset": 0.1},
    }
    assert load_parameter_file(path, "s.toml", "turbines[0].parameter_files[0]") == values


def test_parameter_file_errors_name_file_and_key(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown section"):
        contracts.write_parameter_file(tmp_path / "w.toml", {"pitch_actuatr": {"x": 1.0}})
    bad = tmp_path / "bad.toml"
    bad.write_text('[speed_filter]\nfrequency = [1, 2]\n')
    with pytest.raises(contracts.ParameterFileError,
                       match="bad.toml: speed_filter.frequency: must be a finite number"):
        contracts.parameter_file_values(bad)
    with pytest.raises(ScenarioError, match="s.toml: turbines\\[0\\].parameter_files\\[0\\]: "
                       "parameter file .*does not exist"):
        load_parameter_file(tmp_path / "none.toml", "s.toml", "turbines[0].parameter_files[0]")


# ------------------------------------------------------------------ turbine data
def test_the_light_accessor_gives_the_turbine_properties_values() -> None:
    props = load_turbine()
    for key in SCALARS:
        assert turbine_scalar(key) == getattr(props, key), key
    assert turbine_scalar("tip_radius") == 89.2 and turbine_scalar("rotor_diameter") == 178.3
    with pytest.raises(KeyError, match="tip_radiu"):
        turbine_scalar("tip_radiu")


def test_the_controller_defaults_are_the_turbine_data() -> None:
    """The controller's DTU 10 MW numbers come from turbine.toml; compared with the numbers
    of the sources as the module held them before (Bak et al. 2013, DTU controller v9)."""
    from helix_cosim.control import controller as c

    assert c.DTU_GEARBOX_RATIO == 50.0 and c.DTU_K_OPT_LSS == 13013100.0
    assert c.DTU_RATED_POWER == 10.0e6 and c.DTU_GENERATOR_EFFICIENCY == 0.94
    assert c.DTU_MAX_TORQUE_LSS == 15.6e6 and c.DTU_MIN_ROTOR_SPEED == 0.628
    assert c.DTU_KK1 == math.radians(11.4) and c.DTU_KK2 == 402.9 * math.radians(1.0) ** 2
    assert (c.DTU_MIN_PITCH, c.DTU_MAX_PITCH) == (math.radians(-5.0), math.radians(90.0))
    assert control_strategies.DEFAULT_ROTOR_DIAMETER == 178.3


# ------------------------------------------------------------------ initial state
def test_the_scenario_leaves_the_initial_state_to_the_turbine_fmu(tmp_path: Path) -> None:
    """No given state: both flags set; a given rotor speed keeps its value and only the pitch
    comes from the curve."""
    raw = {"simulation": {"fmu_dir": str(tmp_path)}, "turbines": [
        {"name": "A"}, {"name": "B", "turbine_parameters": {"initial_rotor_speed": 0.9}}]}
    scenario = scenario_from_dict(raw, source="t")
    a, b = scenario.unit("A_turbine").parameters, scenario.unit("B_turbine").parameters
    assert a["initial_rotor_speed_from_curve"] == a["initial_pitch_from_curve"] == 1.0
    assert "initial_rotor_speed" not in a and "initial_pitch" not in a
    assert b["initial_rotor_speed"] == 0.9 and "initial_rotor_speed_from_curve" not in b
    assert b["initial_pitch_from_curve"] == 1.0


@pytest.mark.parametrize("wind", [9.0, 6.5, 14.0])
def test_the_turbine_fmu_starts_on_its_operating_curve(wind: float) -> None:
    """The turbine adapter with both flags starts at the curve's rotor speed and pitch at its
    wind_speed input; the 9 m/s node is checked against the CSV's numbers directly."""
    turbine = adapter_class(RECIPES[0])(instance_name="init", resources=None)
    turbine._assign_values({"wind_speed": wind, "initial_rotor_speed_from_curve": 1.0,
                            "initial_pitch_from_curve": 1.0, "initial_rotor_speed": 0.3})
    state = turbine._initial_state()
    omega, pitch = operating_point(wind)
    assert state == {"initial_rotor_speed": omega, "initial_pitch": pitch}
    if wind == 9.0:
        curve = operating_curve_columns()
        k = curve["wind_speed_mps"].index(9.0)
        assert omega == curve["rotor_speed_rpm_hs2"][k] * 2.0 * math.pi / 60.0
        assert pitch == math.radians(curve["pitch_deg_hs2"][k])
    turbine._assign_values({"initial_rotor_speed_from_curve": 0.0})
    assert turbine._initial_state()["initial_rotor_speed"] == 0.3
