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

#: flow parameters that unset the coupled scenario's uniform grid (the wake grid is used)
NO_UNIFORM = dict.fromkeys(("nx", "ny", "nz", "dx", "dy", "dz"), 0.0)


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
    msg = _refused(raw, "turbine 0", "upstream of the fringe")
    # the fix is named: the domain length that puts the rotor upstream of the fringe
    fringe = lx - float(msg.split("fringe that starts at ")[1].split(" m")[0])
    assert f"a domain_length above {lx - 100.0 + fringe:g} m fits it" in msg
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
        ({"wake_cell": 20.0, "stretch_ratio": 1.3, **NO_UNIFORM},
         "grid.stretch_ratio must be in"),
        ({"wake_cell": 20.0, "domain_width": 300.0, **NO_UNIFORM}, "outside the domain width"),
        ({"wake_cell": 20.0}, "wake_cell only apply to the stretched wake grid, but nx, ny"),
        ({"nx": 0.0, "dx": 0.0}, "uniform grid: ny, nz, dy, dz set but nx, dx not"),
        ({**NO_UNIFORM, "wake_cell": 0.0}, "wake_cell = 0.0: must be > 0 m"),
        ({"seed": 4.0, "inflow_kind": 1.0, "z0": 30.0}, "z0 must be below"),
    ],
)
def test_grid_and_model_refusals(fmu_dir: Path, params: dict, fragment: str) -> None:
    _refused(_with(fmu_dir, **params), fragment)


def test_the_flow_fmu_default_is_the_converged_wake_grid(fmu_dir: Path) -> None:
    """Without grid parameters the flow FMU builds the converged configuration of
    docs/convergence.md: the 12.5 m wake grid, an 18.75 m projection, 0.5 s LES steps."""
    from fmpy import read_model_description

    from helix_cosim.fmi.flow_base import flow_config_from_parameters

    md = read_model_description(str(fmu_dir / "HelixFlow1T.fmu"))
    defaults = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    config = flow_config_from_parameters(lambda k: float(defaults[k]), 1)
    grid = config.grid
    assert float(min(grid.dy_cells)) == pytest.approx(12.5)
    assert grid.dx == pytest.approx(12.5) and grid.lx == pytest.approx(3200.0)
    assert config.effective_kernel_width == pytest.approx(18.75)
    assert config.dt == pytest.approx(0.5)
    # the uniform grid, given whole, keeps its own defaults: 2 cells, 0.04 s/m x dx
    uniform = {**defaults, "nx": 160, "ny": 60, "nz": 40, "dx": 20.0, "dy": 20.0, "dz": 20.0}
    config = flow_config_from_parameters(lambda k: float(uniform[k]), 1)
    assert config.grid.n_cells == 160 * 60 * 40
    assert config.effective_kernel_width == pytest.approx(40.0) and config.dt == 0.8
