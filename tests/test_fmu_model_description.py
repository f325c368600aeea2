"""The modelDescription.xml of our FMUs says what the FMUs do (issue 12.1): types, initial
values computed at initialisation, output dependencies, display units, build constants."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from conftest import bem_scenario
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.cosim.wiring import build_system


def _variables(path: Path) -> dict:
    return {v.name: v for v in read_model_description(str(path)).modelVariables}


def test_integer_and_enumeration_parameters_have_their_types(fmu_dir: Path) -> None:
    turbine = _variables(fmu_dir / "HelixTurbine.fmu")
    mode = turbine["inflow_mode"]
    assert mode.type == "Enumeration" and int(mode.start) == 0  # fmpy keeps the start text
    assert [(i.name, int(i.value)) for i in mode.declaredType.items] == [("bem", 0),
                                                                        ("coupled", 1)]
    flow = _variables(fmu_dir / "HelixFlow1T.fmu")
    for name in ("nx", "ny", "nz", "seed"):
        assert flow[name].type == "Integer", name
    assert [i.name for i in flow["inflow_kind"].declaredType.items] == ["uniform", "turbulent"]
    assert [i.name for i in flow["precision"].declaredType.items] == ["float32", "float64"]
    # the actuator grid is a constant of the build, not a parameter a master may set
    for name, n in (("n_radial", 16), ("n_azimuthal", 32)):
        v = turbine[name]
        assert (v.type, v.causality, v.variability, int(v.start)) == ("Integer", "local",
                                                                      "constant", n)


@pytest.mark.parametrize("model", ["HelixTurbine", "HelixControllerGreedy", "HelixFlow2T"])
def test_outputs_are_calculated_initial_unknowns(fmu_dir: Path, model: str) -> None:
    """Outputs are computed at initialisation: initial="calculated" without a start value,
    each one an InitialUnknown; no output feeds an input through within a step
    (``dependencies=""``)."""
    path = fmu_dir / f"{model}.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert outputs and all(v.initial == "calculated" and v.start is None for v in outputs)
    assert [u.variable for u in md.outputs] == outputs
    assert all(u.dependencies == [] for u in md.outputs)
    assert [u.variable for u in md.initialUnknowns] == outputs


def test_initial_dependencies_name_what_feeds_the_outputs(fmu_dir: Path) -> None:
    """At t = 0 the turbine's generator power depends on the torque input, none of its
    scalar outputs on the pitch demands (the actuators start at rest); the flow's outputs
    depend on its parameters only (no loop with the turbine's forces at initialisation)."""
    md = read_model_description(str(fmu_dir / "HelixTurbine.fmu"))
    deps = {u.variable.name: {d.name for d in u.dependencies}
            for u in md.initialUnknowns if u.dependencies is not None}
    assert "generator_torque_command" in deps["generator_power"]
    assert "generator_torque_command" not in deps["rotor_speed"]
    assert {"wind_speed", "initial_rotor_speed", "point_u_0"} <= deps["aero_torque"]
    assert not any(d.startswith("pitch_command") for ds in deps.values() for d in ds)
    flow = read_model_description(str(fmu_dir / "HelixFlow1T.fmu"))
    for u in flow.initialUnknowns:
        assert u.dependencies and {d.causality for d in u.dependencies} == {"parameter"}


def test_angles_show_in_degrees_and_speeds_in_rpm(fmu_dir: Path) -> None:
    md = read_model_description(str(fmu_dir / "HelixTurbine.fmu"))
    units = {u.name: {d.name: d.factor for d in u.displayUnits} for u in md.unitDefinitions}
    assert units["rad"]["deg"] == pytest.approx(180.0 / math.pi)
    assert units["rad/s"]["rpm"] == pytest.approx(60.0 / (2.0 * math.pi))
    v = {x.name: x for x in md.modelVariables}
    assert v["blade_pitch_1"].displayUnit == "deg" and v["azimuth"].displayUnit == "deg"
    assert v["rotor_speed"].displayUnit == "rpm"
    assert v["blade_pitch_rate_1"].displayUnit == "deg/s"


def test_a_standalone_run_sets_the_enumeration_by_its_value(fmu_dir: Path) -> None:
    """fmpy sets an Enumeration start value through fmi2SetInteger; the calculated outputs
    at t = 0 are the initial state (0.3 rad/s)."""
    res = simulate_fmu(str(fmu_dir / "HelixTurbine.fmu"), stop_time=0.2,
                       start_values={"inflow_mode": 0, "initial_rotor_speed": 0.4},
                       output=["rotor_speed"])
    assert res["rotor_speed"][0] == pytest.approx(0.4)


@pytest.mark.parametrize(("value", "match"), [
    (0.5, "whole number"),
    (2, "allowed 0 .bem., 1 .coupled."),
])
def test_scenario_refuses_a_bad_enumeration_value_before_running(
        fmu_dir: Path, value: float, match: str) -> None:
    raw = bem_scenario(fmu_dir, stop_time=1.0)
    raw["units"] = [{"name": "extra", "fmu": str(fmu_dir / "HelixTurbine.fmu"),
                     "parameters": {"inflow_mode": value}}]
    with pytest.raises(ScenarioError, match=match):
        build_system(scenario_from_dict(raw, source="enum.toml"))


def test_bem_variant_is_the_same_turbine_without_the_point_interface(fmu_dir: Path) -> None:
    """HelixTurbineBem has no inflow_mode, grid constants or point variables, and its
    standalone run equals HelixTurbine's in bem mode sample for sample."""
    bem = _variables(fmu_dir / "HelixTurbineBem.fmu")
    full = _variables(fmu_dir / "HelixTurbine.fmu")
    assert not any(n.startswith("point_") for n in bem)
    assert "inflow_mode" not in bem and "n_radial" not in bem
    assert set(bem) == {n for n in full if not n.startswith("point_")} - {
        "inflow_mode", "n_radial", "n_azimuthal"}
    outputs = ["rotor_speed", "thrust", "root_moment_oop_1", "generator_power"]
    runs = [simulate_fmu(str(fmu_dir / f"{m}.fmu"), stop_time=5.0, output=outputs)
            for m in ("HelixTurbineBem", "HelixTurbine")]
    for name in outputs:
        assert (runs[0][name] == runs[1][name]).all(), name


def test_scenarios_without_a_flow_use_the_bem_variant(fmu_dir: Path) -> None:
    system = build_system(scenario_from_dict(bem_scenario(fmu_dir, stop_time=1.0)))
    assert system.unit("T1_turbine").info.path.name == "HelixTurbineBem.fmu"
