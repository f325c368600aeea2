"""Physically implausible scenario inputs are refused before anything runs (issue 11, part 4).

Every refusal names the file (or the command-line option), the key, the value and the allowed
range. Scenario validation only: nothing is simulated.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from conftest import bem_scenario
from test_cosim_coupled import coupled

from helix_cosim.cli import main as cli_main
from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.scenario import load_scenario, scenario_from_dict
from helix_cosim.cosim.wiring import build_system


def _system(raw: dict, overrides: dict | None = None):
    return build_system(scenario_from_dict(raw, source="test.toml", overrides=overrides))


def _raises(raw: dict, *fragments: str, overrides: dict | None = None,
            source: str = "test.toml") -> str:
    with pytest.raises(ScenarioError) as info:
        _system(raw, overrides)
    msg = str(info.value)
    assert msg.startswith(f"{source}: "), msg
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"
    return msg


# ------------------------------------------------------------------ physical ranges
@pytest.mark.parametrize("speed", [80.0, 3.0, 0.5, 25.5])
def test_wind_outside_the_operating_envelope(fmu_dir: Path, speed: float) -> None:
    _raises(bem_scenario(fmu_dir, wind_speed=speed), "wind.speed", f"{speed:g} m/s",
            "4 <= value <= 25 m/s", "cut-in..cut-out", "set speed within it")


@pytest.mark.parametrize("speed", [4.0, 25.0])
def test_wind_at_cut_in_and_cut_out_is_accepted(fmu_dir: Path, speed: float) -> None:
    assert _system(bem_scenario(fmu_dir, wind_speed=speed)).unit("T1_turbine").constants == {
        "wind_speed": speed}


@pytest.mark.parametrize("exponent", [-3.0, -0.01, 0.61, 2.0])
def test_shear_exponent_range(fmu_dir: Path, exponent: float) -> None:
    raw = bem_scenario(fmu_dir)
    raw["wind"]["shear_exponent"] = exponent
    _raises(raw, "wind.shear_exponent", "0 <= value <= 0.6")


@pytest.mark.parametrize("omega", [100.0, -1.0, 0.0, 1.6])
def test_initial_rotor_speed_range(fmu_dir: Path, omega: float) -> None:
    raw = bem_scenario(fmu_dir, turbine_parameters={"initial_rotor_speed": omega})
    _raises(raw, "turbines[0].turbine_parameters.initial_rotor_speed", f"{omega:g} rad/s",
            "0 < value <= 1.507 rad/s", "rated")
    raw = bem_scenario(fmu_dir)
    raw["template"]["turbine"]["parameters"] = {"initial_rotor_speed": omega}
    _raises(raw, "template.turbine.parameters.initial_rotor_speed")


@pytest.mark.parametrize("strategy", ["helix_ccw", "dic"])
@pytest.mark.parametrize("amplitude_deg", [45.0, 1000.0, 0.0, -2.0, 10.5])
def test_excitation_amplitude_range(fmu_dir: Path, strategy: str, amplitude_deg: float) -> None:
    raw = bem_scenario(fmu_dir, strategy, controller_parameters={"amplitude_deg": amplitude_deg})
    _raises(raw, "turbines[0].controller_parameters.amplitude_deg", f"{amplitude_deg:g} deg",
            "0 < value <= 10 deg", "pitch-rate limit")


def test_amplitude_in_radians_shows_both_units(fmu_dir: Path) -> None:
    raw = bem_scenario(fmu_dir, "helix_ccw", controller_parameters={"amplitude": 0.8})
    _raises(raw, "controller_parameters.amplitude:", "0.8 rad", "0.1745 rad (0 < value <= 10 deg)")


@pytest.mark.parametrize("strouhal", [100.0, 1.01, 0.0, -0.25])
def test_strouhal_range(fmu_dir: Path, strouhal: float) -> None:
    raw = bem_scenario(fmu_dir, "helix_cw", controller_parameters={"strouhal": strouhal})
    _raises(raw, "turbines[0].controller_parameters.strouhal", "0 < value <= 1")


@pytest.mark.parametrize("params", [{"amplitude_deg": 10.0, "strouhal": 1.0},
                                    {"amplitude_deg": 0.1, "strouhal": 0.01}])
def test_range_ends_are_accepted(fmu_dir: Path, params: dict) -> None:
    raw = bem_scenario(fmu_dir, "helix_ccw", controller_parameters=params)
    raw["wind"]["shear_exponent"] = 0.6
    assert _system(raw).unit("T1_controller").spec.parameters["strouhal"] == params["strouhal"]


@pytest.mark.parametrize("where,name,value", [
    ("controller_parameters", "rotor_diameter", 0.0),
    ("controller_parameters", "reference_wind_speed", 40.0),
    ("controller_parameters", "pitch_offset_deg", 30.0),
    ("turbine_parameters", "air_density", 12.25),
    ("turbine_parameters", "initial_pitch_deg", 120.0),
    ("turbine_inputs", "wind_speed", 80.0),
])
def test_other_physical_parameters(fmu_dir: Path, where: str, name: str, value: float) -> None:
    strategy = "sic" if name == "pitch_offset_deg" else "dic"
    raw = bem_scenario(fmu_dir, strategy, **{where: {name: value}})
    _raises(raw, f"turbines[0].{where}.{name}", "outside the valid range")


# ------------------------------------------------------------------ simulation settings
def test_record_interval_longer_than_the_stop_time(fmu_dir: Path) -> None:
    raw = bem_scenario(fmu_dir, stop_time=20.0, record_interval=40.0)
    _raises(raw, "simulation.record_interval", "40 s is longer than stop_time 20 s")


@pytest.mark.parametrize("value", ["no", "false", 1, 0])
def test_progress_must_be_a_toml_boolean(fmu_dir: Path, value: Any) -> None:
    raw = bem_scenario(fmu_dir)
    raw["simulation"]["progress"] = value
    _raises(raw, "simulation.progress", "true or false", repr(value))


def test_stop_time_limit(fmu_dir: Path) -> None:
    _raises(bem_scenario(fmu_dir, stop_time=1e12), "simulation.stop_time", "above the limit")


def test_record_that_does_not_fit_in_memory(fmu_dir: Path) -> None:
    # 1e6 s at 0.05 s: 2e7 samples of about 30 signals = 4.5 GiB
    raw = bem_scenario(fmu_dir, stop_time=1e6, record_interval=0.05)
    _raises(raw, "simulation.record_interval", "GiB", "raise record_interval")


@pytest.mark.parametrize("key,value", [("output_dir", 5), ("output_dir", ""),
                                       ("fmu_dir", 5), ("fmu_dir", ["fmus"])])
def test_paths_must_be_strings(fmu_dir: Path, key: str, value: Any) -> None:
    raw = bem_scenario(fmu_dir)
    raw["simulation"][key] = value
    _raises(raw, f"simulation.{key}", "must be a path")


@pytest.mark.parametrize("option,key,value,fragment", [
    ("--stop-time", "stop_time", -5.0, "must be > 0"),
    ("--stop-time", "stop_time", 1e12, "above the limit"),
    ("--stop-time", "stop_time", 20.03, "not an integer multiple of base_step"),
    ("--base-step", "base_step", 0.0, "must be > 0"),
    ("--fmu-dir", "fmu_dir", 7, "must be a path"),
])
def test_override_errors_name_the_option(fmu_dir: Path, option: str, key: str, value: Any,
                                         fragment: str) -> None:
    msg = _raises(bem_scenario(fmu_dir), f"{option}: ", fragment, overrides={key: value},
                  source="command line")
    assert "test.toml" not in msg and "simulation." not in msg


def test_file_key_checked_against_an_override_names_the_option(fmu_dir: Path) -> None:
    _raises(bem_scenario(fmu_dir, record_interval=0.05), "simulation.record_interval",
            "not an integer multiple of --base-step 0.07 s", overrides={"base_step": 0.07})


# ------------------------------------------------------------------ records and types
def test_template_record_typo(fmu_dir: Path) -> None:
    raw = bem_scenario(fmu_dir)
    raw["template"]["turbine"]["record"].append("thrustt")
    msg = _raises(raw, "template.turbine.record 'thrustt'", "did you mean thrust", "allowed:",
                  "rotor_speed")
    assert "point_u_0" not in msg  # field signals are not recorded as time series
    raw = bem_scenario(fmu_dir)
    raw["template"]["controller"]["record"] = ["pitch_yawn"]
    _raises(raw, "template.controller.record 'pitch_yawn'", "pitch_yaw")


@pytest.mark.parametrize("table,key", [("template", "template.turbine.record"),
                                       ("turbine", "turbines[0].record")])
def test_record_must_be_a_list_of_names(fmu_dir: Path, table: str, key: str) -> None:
    raw = bem_scenario(fmu_dir)
    target = raw["template"]["turbine"] if table == "template" else raw["turbines"][0]
    target["record"] = "thrust"  # a string would be read as its characters
    _raises(raw, key, "must be a list of strings")


@pytest.mark.parametrize("key,value", [("controller_fmu", 5), ("parameter_files", [1])])
def test_turbine_paths_must_be_strings(fmu_dir: Path, key: str, value: Any) -> None:
    _raises(bem_scenario(fmu_dir, **{key: value}), f"turbines[0].{key}")


def test_scenario_name_must_be_a_string(fmu_dir: Path) -> None:
    raw = bem_scenario(fmu_dir)
    raw["scenario"]["name"] = 5
    _raises(raw, "scenario.name", "must be a string")


def test_units_and_connections_must_be_arrays_of_tables(fmu_dir: Path) -> None:
    for key in ("units", "connections"):
        raw = bem_scenario(fmu_dir)
        raw[key] = 5
        _raises(raw, f"{key}: ", "array of tables")


# ------------------------------------------------------------------ whole numbers
@pytest.mark.parametrize("name,value,fragment", [
    ("nx", 160.5, "must be a whole number"),
    ("nz", 40.2, "must be a whole number"),
    ("seed", 1.4, "must be a whole number"),
    ("seed", -3, "allowed integers 0.."),
    ("precision", 2, "allowed integers 0..1"),
    ("ti", 0.5, "0 <= value < 0.5"),
    ("ti", -0.1, "0 <= value < 0.5"),
    ("wind_speed", 30.0, "4 <= value <= 25 m/s"),
])
def test_flow_parameters(fmu_dir: Path, name: str, value: float,
                                            fragment: str) -> None:
    raw = coupled(fmu_dir, 1)
    raw["flow"]["parameters"][name] = value
    _raises(raw, f"flow.parameters.{name}", fragment)


def test_turbine_mode_flag_is_a_whole_number(fmu_dir: Path) -> None:
    raw = bem_scenario(fmu_dir, turbine_parameters={"inflow_mode": 0.5})
    _raises(raw, "turbines[0].turbine_parameters.inflow_mode", "whole number")


# ------------------------------------------------------------------ layout
@pytest.mark.parametrize("t2_position", [[535.0, 640.0, 119.0],     # the same point
                                         [535.0, 740.0, 119.0],     # side by side, 100 m
                                         [635.0, 640.0, 119.0]])    # 100 m behind
def test_rotors_closer_than_one_diameter(fmu_dir: Path, t2_position: list[float]) -> None:
    raw = coupled(fmu_dir, 2)
    raw["turbines"][1]["position"] = t2_position
    _raises(raw, "turbines[1].position", "overlap", "D = 178.3 m", "T1")


def test_rotor_spacing_of_one_diameter_is_accepted(fmu_dir: Path) -> None:
    raw = coupled(fmu_dir, 2)
    raw["turbines"][1]["position"] = [535.0, 640.0 + 180.0, 119.0]
    assert len(_system(raw).units) == 5


def test_different_hub_heights_are_refused(fmu_dir: Path) -> None:
    raw = coupled(fmu_dir, 2)
    raw["turbines"][1]["position"][2] = 150.0
    _raises(raw, "turbines[1].position", "hub height z = 150 m differs from T1's 119 m",
            "one hub_height")


def test_each_turbines_hub_height_reaches_the_flow(fmu_dir: Path) -> None:
    raw = coupled(fmu_dir, 2)
    raw["turbines"][0]["position"][2] = 0.0  # z = 0: the flow's hub height
    raw["turbines"][1]["position"][2] = 125.0
    assert _system(raw).unit("flow").spec.parameters["hub_height"] == 125.0


@pytest.mark.parametrize("name,value", [("hub_height", 100.0), ("T2_x", 900.0)])
def test_flow_parameters_that_contradict_the_positions(fmu_dir: Path, name: str,
                                                       value: float) -> None:
    raw = coupled(fmu_dir, 2)
    raw["flow"]["parameters"][name] = value
    _raises(raw, f"flow.parameters.{name}", "disagrees with turbines[")


# ------------------------------------------------------------------ files and messages
def test_parameter_file_section_that_is_not_a_table(fmu_dir: Path, tmp_path: Path) -> None:
    pfile = tmp_path / "tuned.toml"
    pfile.write_text("pitch_actuator = 5\n")
    with pytest.raises(ScenarioError, match="tuned.toml: pitch_actuator: must be a table"):
        _system(bem_scenario(fmu_dir, parameter_files=[str(pfile)]))


def test_binary_files_are_named(fmu_dir: Path, tmp_path: Path) -> None:
    binary = tmp_path / "blob.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(ScenarioError, match="blob.toml: file: is not a UTF-8 text"):
        load_scenario(binary)
    with pytest.raises(ScenarioError, match="blob.toml: file: is not a UTF-8 text"):
        _system(bem_scenario(fmu_dir, parameter_files=[str(binary)]))


def test_unconnected_inputs_are_summarised(fmu_dir: Path) -> None:
    # coupled mode without a flow unit: 1536 actuator-point inputs have no source (the turbine
    # FMU with the point interface named: without a flow the default is HelixTurbineBem)
    raw = bem_scenario(fmu_dir, turbine_parameters={"inflow_mode": 1},
                       turbine_fmu=str(fmu_dir / "HelixTurbine.fmu"))
    msg = _raises(raw, "unconnected required input", "1536 names", "point_u_<n> x 512",
                  "add a [flow] table", "inflow_mode = 0")
    assert msg.count("point_") < 20 and len(msg) < 800


# ------------------------------------------------------------------ validate and run alike
@pytest.mark.parametrize("command", ["validate", "run"])
def test_cli_refuses_before_running(fmu_dir: Path, tmp_path: Path, command: str,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    src = Path(__file__).resolve().parents[1] / "orchestrator" / "scenarios" / "bem_greedy.toml"
    text = src.read_text()
    assert "speed = 9.0" in text
    bad = tmp_path / "windy.toml"
    bad.write_text(text.replace("speed = 9.0", "speed = 80.0"))
    out = tmp_path / "results"
    extra = ["-o", str(out), "--no-plot"] if command == "run" else []
    assert cli_main([command, str(bad), "--fmu-dir", str(fmu_dir), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {bad}: wind.speed: 80 m/s"), err
    assert not out.exists()


def test_cli_override_error_names_the_option(fmu_dir: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    src = Path(__file__).resolve().parents[1] / "orchestrator" / "scenarios" / "bem_greedy.toml"
    code = cli_main(["run", str(src), "--stop-time", "1e12", "-o", str(tmp_path), "--no-plot",
                     "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: command line: --stop-time: 1e+12 s is above"), err
    assert not any(tmp_path.iterdir())


def test_shipped_coupled_scenarios_stay_valid(fmu_dir: Path) -> None:
    folder = Path(__file__).resolve().parents[1] / "orchestrator" / "scenarios"
    for f in sorted(folder.glob("les_*.toml")):
        scenario = load_scenario(f, overrides={"fmu_dir": str(fmu_dir)})
        # a turbine and a controller per turbine, one flow unit (1, 2, 3 or 4 turbines)
        assert len(build_system(scenario).units) == 2 * len(scenario.turbines) + 1, f.name
