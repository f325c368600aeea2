"""The flow unit's configuration is checked before a run, in ``validate`` and ``run`` alike:
what the flow FMU would refuse at t = 0 (grid, time step, fringe, rotors, kernel) is refused
while the scenario is validated, with a message naming ``flow.parameters`` and the key."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
from test_cosim_coupled import coupled

from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.cosim.wiring import build_system


def _refused(raw: dict, *fragments: str) -> str:
    with pytest.raises(ScenarioError) as info:
        build_system(scenario_from_dict(raw, source="test.toml"))
    msg = str(info.value)
    assert msg.startswith("test.toml: flow.parameters"), msg  # the file and the table
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"
    return msg


def _with(fmu_dir: Path, n_turbines: int = 1, **params: float) -> dict:
    raw = coupled(fmu_dir, n_turbines)
    raw["flow"]["parameters"].update(params)
    return raw


def test_the_coarse_coupled_scenario_passes(fmu_dir: Path) -> None:
    build_system(scenario_from_dict(coupled(fmu_dir, 2), source="test.toml"))


@pytest.mark.parametrize("les_dt", [4.0, 100.0])
def test_a_time_step_that_breaks_the_cfl_limit_names_les_dt(fmu_dir: Path, les_dt: float):
    msg = _refused(_with(fmu_dir, les_dt=les_dt), "les_dt", "CFL")
    assert "fringe" not in msg  # the cause is the time step, not the fringe it also breaks


def test_rotor_in_the_fringe_outside_or_below_ground(fmu_dir: Path) -> None:
    grid = coupled(fmu_dir)["flow"]["parameters"]
    lx = grid["nx"] * grid["dx"]
    raw = _with(fmu_dir)
    raw["turbines"][0]["position"][0] = lx - 100.0
    _refused(raw, "turbine 0", "upstream of the fringe")
    raw = _with(fmu_dir)
    raw["turbines"][0]["position"][1] = -50.0
    _refused(raw, "turbine 0: y = -50")
    raw = copy.deepcopy(_with(fmu_dir))
    for t in raw["turbines"]:
        t["position"][2] = 60.0
    _refused(raw, "between the ground and the lid")


@pytest.mark.parametrize(
    ("params", "fragment"),
    [
        ({"nx": 22}, "grid.nx = 22 must be >= 2 with prime factors 2, 3, 5, 7"),
        ({"ny": 8, "dy": 20.0}, "smaller than the rotor diameter"),
        ({"dx": -5.0}, "grid.dx must be a positive"),
        ({"kernel_width": 10.0}, "kernel_width = 10 m is narrower than 1 cell"),
        ({"wake_cell": 20.0, "stretch_ratio": 1.3}, "grid.stretch_ratio must be in"),
        ({"wake_cell": 20.0, "domain_width": 300.0}, "outside the domain width"),
        ({"seed": 4.0, "inflow_kind": 1.0, "z0": 30.0}, "z0 must be below"),
    ],
)
def test_grid_and_model_refusals(fmu_dir: Path, params: dict, fragment: str) -> None:
    _refused(_with(fmu_dir, **params), fragment)
