"""The packaged turbine data as plain numbers: one light accessor (standard library only).

``data/<name>/turbine.toml`` is the one source of the turbine's scalars (every entry with its
unit and source, see ``data/dtu10mw/PROVENANCE.md``); ``operating_curve.csv`` is its reference
steady operating curve. This module reads both without numpy, so the co-simulation master, the
scenario checks and the controller defaults take the DTU 10 MW numbers from the data instead
of copies: :func:`turbine_scalar` ("rotor_diameter", "hub_height", ...) in SI units with
angles in radians, :func:`operating_curve_columns` as lists of floats.
:func:`helix_cosim.turbine.properties.load_turbine` builds on the same reader (and adds the
blade and polars, with numpy).
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
from functools import cache
from importlib import resources
from importlib.resources.abc import Traversable
from typing import Any

#: the turbine of every helix-cosim FMU
DEFAULT_TURBINE = "dtu10mw"

#: units accepted in turbine.toml -> (factor to SI, SI unit)
UNIT_TO_SI: dict[str, tuple[float, str]] = {
    "deg": (math.pi / 180.0, "rad"),
    "deg^2": ((math.pi / 180.0) ** 2, "rad^2"),
    "deg/s": (math.pi / 180.0, "rad/s"),
    "deg/s^2": (math.pi / 180.0, "rad/s^2"),
    "rpm": (2.0 * math.pi / 60.0, "rad/s"),
    "kW": (1.0e3, "W"),
}

#: scalar name -> (toml section, toml key, SI unit after conversion)
SCALARS: dict[str, tuple[str, str, str]] = {
    "n_blades": ("geometry", "n_blades", "-"),
    "tip_radius": ("geometry", "tip_radius", "m"),
    "root_radius": ("geometry", "root_radius", "m"),
    "rotor_diameter": ("geometry", "rotor_diameter", "m"),
    "hub_height": ("geometry", "hub_height", "m"),
    "shaft_tilt": ("geometry", "shaft_tilt", "rad"),
    "precone": ("geometry", "precone", "rad"),
    "overhang": ("geometry", "overhang", "m"),
    "drivetrain_inertia": ("mass_inertia", "drivetrain_inertia", "kg m^2"),
    "rotor_inertia": ("mass_inertia", "rotor_inertia", "kg m^2"),
    "generator_inertia": ("mass_inertia", "generator_inertia", "kg m^2"),
    "gearbox_ratio": ("drivetrain", "gearbox_ratio", "-"),
    "gearbox_efficiency": ("drivetrain", "gearbox_efficiency", "-"),
    "generator_efficiency": ("drivetrain", "generator_efficiency", "-"),
    "rated_power": ("operation", "rated_power", "W"),
    "rated_aero_power": ("operation", "rated_aero_power", "W"),
    "rated_rotor_speed": ("operation", "rated_rotor_speed", "rad/s"),
    "min_rotor_speed": ("operation", "min_rotor_speed", "rad/s"),
    "rated_wind_speed": ("operation", "rated_wind_speed", "m/s"),
    "cut_in_wind_speed": ("operation", "cut_in_wind_speed", "m/s"),
    "cut_out_wind_speed": ("operation", "cut_out_wind_speed", "m/s"),
    "rated_generator_torque": ("operation", "rated_generator_torque", "N m"),
    "max_generator_torque": ("operation", "max_generator_torque", "N m"),
    "optimal_tsr": ("operation", "optimal_tsr", "-"),
    "air_density": ("air", "air_density", "kg/m^3"),
    "k_opt": ("controller", "k_opt", "N m/(rad/s)^2"),
    "min_pitch": ("controller", "min_pitch", "rad"),
    "max_pitch": ("controller", "max_pitch", "rad"),
    "max_pitch_rate": ("controller", "max_pitch_rate", "rad/s"),
    "pitch_kp": ("controller", "pitch_kp", "rad/(rad/s)"),
    "pitch_ki": ("controller", "pitch_ki", "rad/rad"),
    "pitch_gain_schedule_kk1": ("controller", "pitch_gain_schedule_kk1", "rad"),
    "pitch_gain_schedule_kk2": ("controller", "pitch_gain_schedule_kk2", "rad^2"),
    "power_error_kp": ("controller", "power_error_kp", "rad/W"),
    "power_error_ki": ("controller", "power_error_ki", "rad/(W s)"),
    "torque_kp": ("controller", "torque_kp", "N m/(rad/s)"),
    "torque_ki": ("controller", "torque_ki", "N m/rad"),
    "generator_speed_filter_frequency": ("controller", "generator_speed_filter_frequency", "Hz"),
    "generator_speed_filter_damping": ("controller", "generator_speed_filter_damping", "-"),
    "drivetrain_torsion_frequency": ("controller", "drivetrain_torsion_frequency", "Hz"),
    "actuator_natural_frequency": ("pitch_actuator", "natural_frequency", "Hz"),
    "actuator_damping_ratio": ("pitch_actuator", "damping_ratio", "-"),
    "actuator_max_rate": ("pitch_actuator", "max_rate", "rad/s"),
    "actuator_max_acceleration": ("pitch_actuator", "max_acceleration", "rad/s^2"),
    "actuator_min_position": ("pitch_actuator", "min_position", "rad"),
    "actuator_max_position": ("pitch_actuator", "max_position", "rad"),
}


def available_turbines() -> list[str]:
    """Names of the turbines shipped with the package (folders of data/ with a turbine.toml)."""
    root = resources.files("helix_cosim").joinpath("data")
    return sorted(
        d.name for d in root.iterdir() if d.is_dir() and d.joinpath("turbine.toml").is_file()
    )


def turbine_dir(name: str) -> Traversable:
    """The data folder of turbine ``name`` (ValueError listing the available ones)."""
    names = available_turbines()
    if name not in names:
        raise ValueError(f"unknown turbine name {name!r}; available: {names}")
    return resources.files("helix_cosim").joinpath("data", name)


def read_csv(path: Traversable) -> dict[str, list[str]]:
    """A CSV file with a header line as column name -> text values."""
    reader = csv.DictReader(io.StringIO(path.read_text(encoding="utf-8")))
    cols: dict[str, list[str]] = {k: [] for k in reader.fieldnames or []}
    for row in reader:
        for k in cols:
            cols[k].append(row[k])
    return cols


def si_value(entry: dict[str, Any], where: str, expected_unit: str) -> float:
    """Value of a ``{value, unit, source}`` entry converted to ``expected_unit``."""
    for key in ("value", "unit", "source"):
        if key not in entry:
            raise ValueError(f"turbine.toml entry {where} lacks the key {key!r}")
    unit = entry["unit"]
    factor, si_unit = UNIT_TO_SI.get(unit, (1.0, unit))
    if si_unit != expected_unit:
        convertible = [u for u, v in UNIT_TO_SI.items() if v[1] == expected_unit]
        raise ValueError(
            f"turbine.toml entry {where} has unit {unit!r}; expected {expected_unit!r}"
            f" or one convertible to it {convertible}"
        )
    return float(entry["value"]) * factor


def read_turbine_toml(name: str = DEFAULT_TURBINE) -> dict[str, Any]:
    """The parsed ``turbine.toml`` of turbine ``name``."""
    return tomllib.loads(turbine_dir(name).joinpath("turbine.toml").read_text(encoding="utf-8"))


@cache
def turbine_scalars(name: str = DEFAULT_TURBINE) -> dict[str, float]:
    """Every scalar of :data:`SCALARS` of turbine ``name`` in SI units (angles in rad);
    ValueError for a missing entry, an unknown source key or an unconvertible unit. The dict
    is cached: do not change it."""
    data = read_turbine_toml(name)
    sources = data.get("sources", {})
    values: dict[str, float] = {}
    for field, (section, key, unit) in SCALARS.items():
        try:
            entry = data[section][key]
        except KeyError as exc:
            raise ValueError(f"turbine.toml of {name!r} lacks [{section}] {key}") from exc
        if entry["source"] not in sources:
            raise ValueError(f"[{section}] {key}: source {entry['source']!r} not in [sources]")
        values[field] = si_value(entry, f"[{section}] {key}", unit)
    return values


def turbine_scalar(key: str, name: str = DEFAULT_TURBINE) -> float:
    """One scalar of turbine ``name`` (a key of :data:`SCALARS`), SI units, angles in rad."""
    if key not in SCALARS:
        raise KeyError(f"{key!r} is no turbine scalar; known: {', '.join(SCALARS)}")
    return turbine_scalars(name)[key]


@cache
def operating_curve_columns(name: str = DEFAULT_TURBINE) -> dict[str, tuple[float, ...]]:
    """The reference operating curve (``operating_curve.csv``): column -> values, in the
    units the column names (wind_speed_mps, pitch_deg_hs2, rotor_speed_rpm_hs2, ...)."""
    cols = read_csv(turbine_dir(name).joinpath("operating_curve.csv"))
    return {k: tuple(float(x) for x in v) for k, v in cols.items()}
