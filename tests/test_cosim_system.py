"""The generic master without the farm template: a System built by hand (vector connections by
value-reference ranges), its checks, and observers in the run loop (also a user's observer
through run_scenario)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import bem_scenario

from helix_cosim import contracts
from helix_cosim.cosim.errors import SimulationError, SystemDefinitionError
from helix_cosim.cosim.master import Master, simulate
from helix_cosim.cosim.observers import Observer, RunOutcome, SignalCollector
from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import TURBINE_BEM_FMU, scenario_from_dict
from helix_cosim.cosim.system import Connection, System, Unit, VectorConnection, check_system

WIND = 9.0  # m/s


def _vrs(unit: Unit, first: str, last: str) -> range:
    """The value references from ``first`` to ``last`` (inclusive), checked contiguous."""
    a = unit.info.variables[first].value_reference
    b = unit.info.variables[last].value_reference
    return range(a, b + 1)


def _hand_built(fmu_dir: Path, algorithm: str) -> System:
    """A turbine in bem mode and the greedy controller, wired by hand as the controller
    contract says (docs/interfaces.md): measurements and commands as two vector connections
    each way by value-reference ranges, the wind estimate as a scalar connection."""
    # the template's turbine without a flow, starting on its operating curve as it does
    turbine = Unit.from_fmu("wt", fmu_dir / TURBINE_BEM_FMU,
                            parameters={"shear_exponent": 0.0,
                                        **{flag: 1 for flag in
                                           contracts.INITIAL_STATE_FROM_CURVE.values()}},
                            constants={"wind_speed": WIND})
    controller = Unit.from_fmu("ctrl", fmu_dir / "HelixControllerGreedy.fmu")
    connections = [
        VectorConnection("wt", _vrs(turbine, "azimuth", "blade_pitch_3"),
                         "ctrl", _vrs(controller, "azimuth", "blade_pitch_3")),
        VectorConnection("wt", _vrs(turbine, "root_moment_oop_1", "root_moment_oop_3"),
                         "ctrl", _vrs(controller, "root_moment_oop_1", "root_moment_oop_3")),
        Connection("wt", "rotor_wind_speed", "ctrl", "wind_speed"),
        VectorConnection("ctrl", _vrs(controller, "pitch_command_1",
                                      "generator_torque_command"),
                         "wt", _vrs(turbine, "pitch_command_1", "generator_torque_command")),
    ]
    # the names the ranges cover must be the ones the contract pairs (same order)
    for c in connections:
        if isinstance(c, VectorConnection):
            src = {v.value_reference: v.name for v in
                   (turbine if c.src_unit == "wt" else controller).info.variables.values()
                   if v.causality == "output"}
            dst = {v.value_reference: v.name for v in
                   (turbine if c.dst_unit == "wt" else controller).info.variables.values()
                   if v.causality == "input"}
            assert [src[v] for v in c.src_vrs] == [dst[v] for v in c.dst_vrs]
    record = [("wt", n) for n in ("generator_power", "rotor_speed", "blade_pitch_1",
                                  "thrust")] + [("ctrl", "generator_torque_command")]
    return System(units=[controller, turbine], connections=connections, record=record,
                  base_step=0.05, algorithm=algorithm)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_hand_built_system_runs_as_the_farm_template_wires_it(
    fmu_dir: Path, tmp_path: Path, algorithm: str
) -> None:
    """The generic master, fed a System built by hand (no farm template, no scenario),
    gives bit for bit the series of the same turbine and controller expanded from a scenario
    (the vector connections carry the same values as the template's scalar ones)."""
    stop = 3.0
    collector = SignalCollector(["wt.generator_power", "wt.rotor_speed", "wt.blade_pitch_1",
                                 "ctrl.generator_torque_command"])
    simulate(_hand_built(fmu_dir, algorithm), stop, [collector])
    n_steps = round(stop / 0.05)
    assert len(collector.times) == n_steps + 1
    np.testing.assert_allclose(collector.times, 0.05 * np.arange(n_steps + 1), rtol=0,
                               atol=1e-12)

    raw = bem_scenario(fmu_dir, stop_time=stop, algorithm=algorithm, name="farm")
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    ds = open_timeseries(result.folder)
    for hand, farm in (("wt.generator_power", "T1_turbine.generator_power"),
                       ("wt.rotor_speed", "T1_turbine.rotor_speed"),
                       ("wt.blade_pitch_1", "T1_turbine.blade_pitch_1"),
                       ("ctrl.generator_torque_command", "T1_controller.generator_torque_command")):
        np.testing.assert_array_equal(np.asarray(collector.values[hand]), ds[farm].values,
                                      err_msg=hand)
    # a turbine that runs: rated-ish power at 9 m/s (DTU 10 MW: ~5 MW), not a frozen state
    power = np.asarray(collector.values["wt.generator_power"])
    assert 3e6 < power[-1] < 8e6


def test_a_malformed_system_is_refused_naming_unit_and_variable(fmu_dir: Path) -> None:
    good = _hand_built(fmu_dir, "gauss-seidel")
    check_system(good)

    def refused(system: System, *fragments: str) -> None:
        with pytest.raises(SystemDefinitionError) as err:
            Master(system)
        for f in fragments:
            assert f in str(err.value), str(err.value)

    units, conns = good.units, good.connections
    refused(System(units=units, connections=[*conns, Connection("wt", "thrustt", "ctrl",
                                                                "wind_speed")],
                   base_step=0.05), "wt", "thrustt", "did you mean thrust")
    refused(System(units=units, connections=[Connection("wtt", "thrust", "ctrl", "azimuth")],
                   base_step=0.05), "unknown unit 'wtt'", "did you mean wt")
    refused(System(units=units, connections=[Connection("ctrl", "azimuth", "wt",
                                                        "wind_speed")], base_step=0.05),
            "ctrl.azimuth is an input, not an output")
    refused(System(units=units, connections=[*conns, Connection("wt", "thrust", "ctrl",
                                                                "wind_speed")],
                   base_step=0.05), "input ctrl.wind_speed has two sources")
    short = VectorConnection("wt", range(5, 8), "ctrl", range(0, 2))
    refused(System(units=units, connections=[short], base_step=0.05),
            "hold 3 and 2 references")
    refused(System(units=units, connections=[VectorConnection("wt", range(0, 3), "ctrl",
                                                              range(0, 3))], base_step=0.05),
            "value reference 0 is not a Real output of wt")
    refused(System(units=units, connections=conns, record=[("wt", "pitch_command_1")],
                   base_step=0.05), "wt.pitch_command_1 is an input, not an output")
    refused(System(units=units, connections=conns, base_step=0.05, algorithm="newton"),
            "'newton' is not one of gauss-seidel, jacobi")
    refused(System(units=[*units, units[0]], connections=conns, base_step=0.05),
            "unit name 'ctrl' used twice")


class _Watcher(Observer):
    """A user's observer: the thrust after every macro step, and how the run ended."""

    def __init__(self) -> None:
        self.started = 0
        self.times: list[float] = []
        self.thrust: list[float] = []
        self.outcome: RunOutcome | None = None

    def on_start(self, master: Master) -> None:
        self.started += 1

    def on_step(self, t: float, master: Master) -> None:
        self.times.append(t)
        self.thrust.append(master.value("T1_turbine", "thrust"))

    def on_finish(self, outcome: RunOutcome, master: Master) -> None:
        self.outcome = outcome


def test_a_users_observer_sees_every_macro_step(fmu_dir: Path, tmp_path: Path) -> None:
    """record_interval = 4 base steps: the file holds every 4th step, the user's observer
    every step, and its values at the recorded times are the file's; it is told the run
    completed, after the built-in observers wrote the results."""
    raw = bem_scenario(fmu_dir, stop_time=2.0, record_interval=0.2, name="watched")
    watcher = _Watcher()
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path,
                          observers=[watcher])
    assert watcher.started == 1
    assert len(watcher.times) == 40
    np.testing.assert_allclose(watcher.times, 0.05 * np.arange(1, 41), atol=1e-12)
    ds = open_timeseries(result.folder)
    np.testing.assert_array_equal(np.asarray(watcher.thrust)[3::4],
                                  ds["T1_turbine.thrust"].values[1:])
    assert watcher.outcome is not None and watcher.outcome.status == "completed"
    assert json.loads((result.folder / "run.json").read_text())["status"] == "completed"


def test_an_observer_that_fails_stops_the_run_and_is_reported(
    fmu_dir: Path, tmp_path: Path
) -> None:
    """An exception in a user's on_step fails the run at that step: run.json says failed
    with the message, the file holds the samples up to there."""

    class Broken(Observer):
        def on_step(self, t: float, master: Master) -> None:
            if master.step_index == 10:
                raise RuntimeError("observer broke")

    raw = bem_scenario(fmu_dir, stop_time=2.0, record_interval=0.05, name="broken")
    with pytest.raises(SimulationError, match="RuntimeError: observer broke"):
        run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path,
                     observers=[Broken()])
    info = json.loads((tmp_path / "broken" / "run.json").read_text())
    assert info["status"] == "failed" and "observer broke" in info["error"]
    assert open_timeseries(tmp_path / "broken")["time"].values[-1] == pytest.approx(0.5)
