"""Farm layouts: a scenario's ``[layout]`` table expanded into its ``[[turbines]]`` entries.

Instead of listing every turbine, a scenario may give a row or a (staggered) grid in rotor
diameters::

    [layout]
    kind = "grid"            # "row": one turbine per row; "grid": rows x columns
    rows = 2                 # rows along the wind, ``spacing`` apart
    columns = 2              # grid: turbines per row, ``lateral_spacing`` apart
    spacing = 5.0            # D between rows (x)
    lateral_spacing = 3.0    # D between the turbines of a row (y)
    stagger = 1.5            # D: every second row shifted by this much in y
    first_x = 3.0            # D from the inflow plane to the first row
    centre_y = 900.0         # m: the farm's centre across the wind (default 600)
    hub_height = 119.0       # m (default: the turbine data's hub height)
    strategy = "helix_ccw"   # the first row's strategy (the other rows are greedy)
    [layout.controller_parameters]
    amplitude_deg = 4.0

Turbines are named T1, T2, ... row by row (upstream first), each row from low to high y.
The farm is centred on ``centre_y``, stagger included. Distances in D use the DTU 10 MW
rotor diameter of the package's turbine data.
"""

from __future__ import annotations

from typing import Any

from helix_cosim import contracts
from helix_cosim.cosim.errors import ScenarioError, check_keys
from helix_cosim.turbine.data import turbine_scalar

LAYOUT_KINDS = ("row", "grid")
LAYOUT_KEYS = {"kind", "rows", "columns", "spacing", "lateral_spacing", "stagger", "first_x",
               "centre_y", "hub_height", "strategy", "controller_parameters"}  # fmt: skip
#: defaults: the study's layout (first rotor 3 D behind the inflow plane, rows 5 D apart)
DEFAULTS = {"columns": 1, "spacing": 5.0, "lateral_spacing": 3.0, "stagger": 0.0,
            "first_x": 3.0, "centre_y": 600.0,
            "hub_height": turbine_scalar("hub_height")}  # fmt: skip


def _rotor_diameter() -> float:
    return turbine_scalar("rotor_diameter")


def _count(source: str, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ScenarioError(source, key, f"must be a whole number >= 1, got {value!r}")
    return value


def _length(source: str, key: str, value: Any, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(source, key, f"must be a number, got {value!r}")
    if (positive and not value > 0.0) or (not positive and value < 0.0):
        raise ScenarioError(source, key, f"must be {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


def layout_turbines(source: str, raw: Any) -> list[dict[str, Any]]:
    """The ``[[turbines]]`` entries of a ``[layout]`` table (ScenarioError naming the key
    and the allowed values for a bad one)."""
    check_keys(source, "layout", raw, LAYOUT_KEYS)
    kind = raw.get("kind")
    if kind not in LAYOUT_KINDS:
        raise ScenarioError(source, "layout.kind",
                            f"{kind!r} is not one of {', '.join(LAYOUT_KINDS)}")
    if "rows" not in raw:
        raise ScenarioError(source, "layout.rows", "missing: the number of rows along the wind")
    rows = _count(source, "layout.rows", raw["rows"])
    if kind == "row" and "columns" in raw:
        raise ScenarioError(source, "layout.columns", "a row has one turbine per row: use "
                            'kind = "grid" for several')
    columns = _count(source, "layout.columns", raw.get("columns", DEFAULTS["columns"]))
    p = {k: _length(source, f"layout.{k}", raw.get(k, DEFAULTS[k]),
                    positive=k in ("spacing", "lateral_spacing", "hub_height"))
         for k in ("spacing", "lateral_spacing", "stagger", "first_x", "centre_y",
                   "hub_height")}  # fmt: skip
    d = _rotor_diameter()
    # centre the whole farm (stagger included) on centre_y
    width = (columns - 1) * p["lateral_spacing"] + (p["stagger"] if rows > 1 else 0.0)
    y0 = p["centre_y"] - 0.5 * width * d
    turbines = []
    for i in range(rows):
        x = (p["first_x"] + i * p["spacing"]) * d
        shift = p["stagger"] if i % 2 == 1 else 0.0
        for j in range(columns):
            entry: dict[str, Any] = {
                "name": contracts.turbine_label(len(turbines)),
                "position": [x, y0 + (shift + j * p["lateral_spacing"]) * d, p["hub_height"]],
                "strategy": raw.get("strategy", "greedy") if i == 0 else "greedy",
            }
            if i == 0 and "controller_parameters" in raw:
                entry["controller_parameters"] = dict(raw["controller_parameters"])
            turbines.append(entry)
    return turbines
