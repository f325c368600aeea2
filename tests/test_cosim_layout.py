"""``[layout]``: a row or a staggered grid in rotor diameters expands into the turbines a
list would give, and bad input names its key."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from conftest import bem_scenario

from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.layout import layout_turbines
from helix_cosim.cosim.scenario import scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[1] / "src" / "helix_cosim" / "scenarios"
D = 178.3  # m, DTU 10 MW (the package's turbine data)


def _positions(turbines: list[dict]) -> list[list[float]]:
    return [t["position"] for t in turbines]


def test_a_row_is_the_study_layout() -> None:
    row = layout_turbines("t", {"kind": "row", "rows": 3, "strategy": "helix_ccw",
                                "controller_parameters": {"amplitude_deg": 4.0}})
    assert [t["name"] for t in row] == ["T1", "T2", "T3"]
    assert [t["strategy"] for t in row] == ["helix_ccw", "greedy", "greedy"]
    assert row[0]["controller_parameters"] == {"amplitude_deg": 4.0}
    assert "controller_parameters" not in row[1]
    for (x, y, z), i in zip(_positions(row), range(3), strict=True):
        assert x == pytest.approx((3.0 + 5.0 * i) * D) and y == 600.0 and z == 119.0


def test_the_staggered_grid_is_the_shipped_2x2_farm() -> None:
    farm = tomllib.loads((SCENARIOS / "les_2x2_turbulent.toml").read_text())
    grid = layout_turbines("t", {"kind": "grid", "rows": 2, "columns": 2, "spacing": 5.0,
                                 "lateral_spacing": 3.0, "stagger": 1.5, "centre_y": 900.0,
                                 "strategy": "helix_ccw"})
    want = _positions(farm["turbines"])
    for got, exp in zip(_positions(grid), want, strict=True):  # the file rounds 3 D to 535 m
        assert got == pytest.approx(exp, abs=0.11)
    assert [t["strategy"] for t in grid] == [t["strategy"] for t in farm["turbines"]]


def test_a_layout_scenario_builds_its_turbines(fmu_dir: Path) -> None:
    raw = bem_scenario(fmu_dir, "greedy")
    del raw["turbines"]
    raw["layout"] = {"kind": "row", "rows": 2, "strategy": "helix_ccw",
                     "controller_parameters": {"amplitude_deg": 4.0}}
    scenario = scenario_from_dict(raw, source="test")
    assert [t.name for t in scenario.turbines] == ["T1", "T2"]
    assert scenario.unit("T1_controller").fmu.name == "HelixControllerHelixCcw.fmu"


@pytest.mark.parametrize(
    ("layout", "key", "fragment"),
    [
        ({"kind": "ring", "rows": 2}, "layout.kind", "not one of row, grid"),
        ({"kind": "row"}, "layout.rows", "missing"),
        ({"kind": "row", "rows": 0}, "layout.rows", "whole number >= 1"),
        ({"kind": "row", "rows": 2, "columns": 2}, "layout.columns", 'kind = "grid"'),
        ({"kind": "grid", "rows": 2, "columns": 2, "spacing": -5.0}, "layout.spacing", "> 0"),
        ({"kind": "row", "rows": 2, "spacng": 5.0}, "layout.spacng",
         "unknown key; allowed keys: centre_y, columns, controller_parameters, first_x"),
        ([2, 2], "layout", "must be a table, got list"),
    ],
)
def test_bad_layouts_name_the_key(layout: dict, key: str, fragment: str) -> None:
    with pytest.raises(ScenarioError, match=fragment) as info:
        layout_turbines("farm.toml", layout)
    assert str(info.value).startswith(f"farm.toml: {key}")


def test_layout_and_a_turbine_list_together_are_refused(fmu_dir: Path) -> None:
    raw = bem_scenario(fmu_dir, "greedy")
    raw["layout"] = {"kind": "row", "rows": 2}
    with pytest.raises(ScenarioError, match="either \\[layout\\] or \\[\\[turbines\\]\\]"):
        scenario_from_dict(raw, source="test")
