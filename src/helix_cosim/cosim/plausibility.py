"""Documented valid ranges of the physical scenario inputs, checked before anything runs.

``helix-cosim validate`` and ``run`` load a scenario through the same code
(:func:`helix_cosim.cosim.scenario.load_scenario`, then
:func:`helix_cosim.cosim.farm.build_system`), so both refuse the same inputs. Every refusal is
a :class:`~helix_cosim.cosim.errors.ScenarioError` that names the file, the key, the value and
the allowed range, and says what to change. The ranges (README.md, "Scenario files"):

* wind speed [m/s]: the operating envelope of the DTU 10 MW, cut-in..cut-out of its operating
  curve (``data/dtu10mw/operating_curve.csv``, 4..25 m/s). The models have no idling or
  storm shut-down, so outside it the numbers mean nothing (80 m/s gave 209 MW).
* power-law shear exponent [-]: 0..0.6. 0 is uniform inflow, about 0.1 offshore and 1/7 over
  flat land in neutral air, up to about 0.5 in very stable nights; a negative exponent (wind
  dropping with height) is no boundary layer.
* initial rotor speed [rad/s]: 0 < omega_0 <= 1.5 x rated (1.5 x 1.005 rad/s = 14.4 rpm). The
  torque law and the pitch loop recover an over-speed of half the rated speed; 100 rad/s gave
  -996 GW of generator power.
* helix / DIC excitation amplitude [rad]: 0 < A <= 10 deg. Studies use 1..4 deg; at rated the
  blades pitch at f_r + f_e = 0.17 Hz, so A = 10 deg already asks 2 pi 0.17 Hz 10 deg = 11 deg/s,
  beyond the DTU 10 MW pitch-rate limit of 10 deg/s: a larger amplitude is not realised.
* Strouhal number St = f_e D / U [-]: 0 < St <= 1. The helix optimum lies near 0.25; St = 1
  keeps f_e = St U / D below the rated rotor frequency 0.16 Hz over the whole envelope
  (25 m/s / 178.3 m = 0.14 Hz), which the MBC separation of excitation and 1P needs.
* closed-loop helix moment amplitude [N m]: 0..2e7 (4.6 x the 4.33e6 N m of ccw4; the pitch
  room of 5 deg at fine pitch saturates at about 1.25 x ccw4's anyway, docs/control.md).
* static derating pitch offset [rad]: 0..10 deg (the study's SIC uses 1 and 2 deg; beyond
  10 deg the rotor sheds most of its power below rated, which is shut-down, not derating).
* initial pitch [rad]: -5..90 deg, the stops of the pitch actuator (turbine/actuator.py).
* air density [kg/m^3]: 0.9..1.5 (dry air from -30 to +45 degC, sea level to 3 km).
* turbulence intensity of the flow's inflow [-]: 0 <= ti < 0.5 (the atmospheric range; the
  flow model refuses 0.5 and above at t = 0).
* rotor diameter and reference wind speed of the excitation frequency: > 0 and within the
  envelope.
* whole-number parameters (grid cells ``nx, ny, nz``, ``seed``, mode flags) must be integers:
  a fraction is refused, never rounded.
* ``stop_time`` <= :data:`MAX_STOP_TIME`; the record buffer at most :data:`MAX_RECORD_BYTES`.

Geometry of the flow domain (grid, fringe, CFL, ``les_dt``, turbines inside the domain) is
checked by the flow package, not here.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

from helix_cosim.cosim.errors import ScenarioError

#: longest simulated time [s] a scenario may ask for: 11.6 days, far beyond any study run
#: (a 1-turbine bem run at 20x real time would take 14 h) and small enough that the step count
#: and the record stay countable
MAX_STOP_TIME = 1.0e6
#: largest in-memory record (samples x signals x 8 bytes) [bytes]: 1 GiB
MAX_RECORD_BYTES = 2**30
#: initial rotor speed limit relative to the rated rotor speed [-]
MAX_ROTOR_SPEED_FACTOR = 1.5
#: names shown in a summarised list of variable names before "... and N more"
SHOWN_NAMES = 5


@dataclass(frozen=True)
class ValidRange:
    """Closed or half-open interval of an input in SI units, with the reason for its bounds.

    Attributes:
        low, high: bounds [``unit``] (``math.inf`` for none).
        unit: SI unit of the bounds ("rad" for angles, shown in degrees for ``*_deg`` keys).
        reason: one line on where the bounds come from.
        low_open: the low bound itself is invalid (``low < x``).
        high_open: the high bound itself is invalid (``x < high``).
    """

    low: float
    high: float
    unit: str
    reason: str
    low_open: bool = False
    high_open: bool = False

    def contains(self, x: float) -> bool:
        """Whether ``x`` [``unit``] lies in the range."""
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below

    def describe(self, degrees: bool = False) -> str:
        """The range as text, e.g. ``0 < value <= 10 deg``; ``degrees`` shows rad as deg."""
        scale, unit = (math.degrees(1.0), self.unit.replace("rad", "deg")) if degrees \
            else (1.0, self.unit)
        parts = []
        if math.isfinite(self.low):
            parts.append(f"{_fmt(self.low * scale)} {'<' if self.low_open else '<='}")
        parts.append("value")
        if math.isfinite(self.high):
            parts.append(f"{'<' if self.high_open else '<='} {_fmt(self.high * scale)}")
        text = " ".join(parts) + (f" {unit}" if unit and unit != "1" else "")
        if self.unit == "rad" and not degrees:
            text += f" ({ValidRange.describe(self, degrees=True)})"
        return text


def _fmt(x: float) -> str:
    return f"{x:.4g}"


@cache
def _dtu10mw() -> tuple[float, float, float, float]:
    """(cut-in wind speed [m/s], cut-out wind speed [m/s], rated rotor speed [rad/s], rotor
    diameter [m]) of the DTU 10 MW: the envelope is the span of its operating curve."""
    from helix_cosim.turbine.data import operating_curve_columns, turbine_scalar

    u = operating_curve_columns()["wind_speed_mps"]
    return (min(u), max(u), turbine_scalar("rated_rotor_speed"),
            turbine_scalar("rotor_diameter"))


def rotor_diameter() -> float:
    """Rotor diameter D [m] of the DTU 10 MW (the turbine FMU's rotor)."""
    return _dtu10mw()[3]


def wind_speed_range() -> ValidRange:
    """Operating envelope [m/s]: cut-in..cut-out of the DTU 10 MW operating curve."""
    cut_in, cut_out, _, _ = _dtu10mw()
    return ValidRange(cut_in, cut_out, "m/s",
                      "the DTU 10 MW operating envelope, cut-in..cut-out of its operating curve "
                      "(the models have no idling or storm shut-down)")


SHEAR_EXPONENT = ValidRange(0.0, 0.6, "1", "0 uniform, ~0.1 offshore, 1/7 neutral over land, "
                            "~0.5 in very stable nights")


def _turbine_ranges() -> dict[str, ValidRange]:
    rated = _dtu10mw()[2]
    return {
        "initial_rotor_speed": ValidRange(
            0.0, MAX_ROTOR_SPEED_FACTOR * rated, "rad/s",
            f"spinning, at most {MAX_ROTOR_SPEED_FACTOR:g} x the rated {rated:g} rad/s "
            f"({rated * 30.0 / math.pi:.3g} rpm)",
            low_open=True),
        "shear_exponent": SHEAR_EXPONENT,
        "initial_pitch": ValidRange(math.radians(-5.0), math.radians(90.0), "rad",
                                    "the stops of the pitch actuator"),
        "air_density": ValidRange(0.9, 1.5, "kg/m3", "dry air, -30..45 degC, 0..3 km altitude"),
    }


def _controller_ranges() -> dict[str, ValidRange]:
    envelope = wind_speed_range()
    return {
        "amplitude": ValidRange(
            0.0, math.radians(10.0), "rad", "studies use 1..4 deg; at 10 deg the blade pitch "
            "at rated needs 11 deg/s, beyond the 10 deg/s pitch-rate limit", low_open=True),
        "strouhal": ValidRange(
            0.0, 1.0, "1", "the helix optimum is near 0.25; St <= 1 keeps f_e = St U / D below "
            "the rated rotor frequency over the whole envelope", low_open=True),
        "pitch_offset": ValidRange(0.0, math.radians(10.0), "rad",
                                   "static derating; the study uses 1 and 2 deg"),
        "moment_amplitude": ValidRange(
            0.0, 2.0e7, "N.m", "closed-loop helix: ccw4's moment is 4.33e6 N m; the pitch range "
            "at fine pitch saturates at about 1.25 x that"),
        "reference_wind_speed": envelope,
        "rotor_diameter": ValidRange(0.0, math.inf, "m", "f_e = St U / D", low_open=True),
    }


def parameter_ranges(role: str) -> dict[str, ValidRange]:
    """Valid ranges of the FMU parameters of a unit role ("turbine", "controller", "flow"), or
    of the constant turbine inputs ("turbine_input")."""
    if role == "turbine":
        return _turbine_ranges()
    if role == "controller":
        return _controller_ranges()
    if role == "flow":
        return {"wind_speed": wind_speed_range(),
                "ti": ValidRange(0.0, 0.5, "1", "atmospheric turbulence intensities",
                                 high_open=True)}
    if role == "turbine_input":  # the constant wind of bem mode
        return {"wind_speed": wind_speed_range()}
    return {}


#: whole-number parameters by role: name -> (smallest value, largest value or None)
INTEGER_PARAMETERS: dict[str, dict[str, tuple[int, int | None]]] = {
    # nx, ny, nz = 0: not the uniform grid (the flow FMU's default stretched wake grid)
    "flow": {"nx": (0, None), "ny": (0, None), "nz": (0, None), "seed": (0, 2**32 - 1),
             "precision": (0, 1), "inflow_kind": (0, 1)},
    # (the turbine FMU's n_radial and n_azimuthal are constants of the build, not parameters)
    "turbine": {"inflow_mode": (0, 1), "initial_rotor_speed_from_curve": (0, 1),
                "initial_pitch_from_curve": (0, 1)},
}


def check_range(source: str, key: str, value: float, valid: ValidRange,
                degrees: bool = False) -> None:
    """Refuse ``value`` (in degrees if ``degrees``, else in ``valid.unit``) outside ``valid``."""
    si = math.radians(value) if degrees else value
    if valid.contains(si):
        return
    unit = valid.unit.replace("rad", "deg") if degrees else valid.unit
    shown = f"{value:g}" + (f" {unit}" if unit and unit != "1" else "")
    leaf = key.rsplit(".", 1)[-1]
    raise ScenarioError(source, key, f"{shown} is outside the valid range "
                        f"{valid.describe(degrees)} ({valid.reason}); set {leaf} within it")


def check_integer(source: str, key: str, value: Any, low: int, high: int | None) -> None:
    """Refuse a whole-number input that is a fraction (it is never rounded) or out of range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return  # not a number: the number check names it
    if isinstance(value, float) and not value.is_integer():
        raise ScenarioError(source, key, f"must be a whole number, got {value!r}; give e.g. "
                            f"{math.floor(value)} or {math.ceil(value)} (it is not rounded)")
    if value < low or (high is not None and value > high):
        allowed = f"{low}..{high}" if high is not None else f">= {low}"
        raise ScenarioError(source, key, f"{value!r} is outside the allowed integers {allowed}")


def check_parameters(source: str, key: str, role: str, table: Mapping[str, Any]) -> None:
    """Check a raw parameter table (``name = value``, ``name_deg`` in degrees) of ``role``
    against :func:`parameter_ranges` and :data:`INTEGER_PARAMETERS`; non-numbers are left to
    the number check."""
    ranges = parameter_ranges(role)
    integers = INTEGER_PARAMETERS.get(role, {})
    for name, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            continue
        degrees = name.endswith("_deg")
        base = name[: -len("_deg")] if degrees else name
        if base in integers:
            check_integer(source, f"{key}.{name}", value, *integers[base])
        if base in ranges:
            check_range(source, f"{key}.{name}", float(value), ranges[base], degrees)


def check_spacing(source: str, hubs: list[tuple[str, str, tuple[float, float, float]]]) -> None:
    """Refuse two rotors closer than one rotor diameter D (same point or overlapping disks).

    ``hubs``: (turbine name, scenario key, hub position [m]) per turbine. Two disks of diameter
    D whose hubs are less than D apart intersect when they share a rotor plane; in any other
    arrangement they stand far closer than wind farms do (3..10 D).
    """
    d = rotor_diameter()
    for j, (name_j, key_j, p_j) in enumerate(hubs):
        for name_i, _, p_i in hubs[:j]:
            gap = math.dist(p_i, p_j)
            if gap < d:
                raise ScenarioError(
                    source, f"{key_j}.position",
                    f"hub of {name_j} at {_point(p_j)} m is {gap:.4g} m from the hub of "
                    f"{name_i} at {_point(p_i)} m: their rotors (D = {d:g} m) overlap; place "
                    f"the hubs at least one rotor diameter apart (wind farms use 3..10 D)")


def _point(p: Iterable[float]) -> str:
    return "(" + ", ".join(f"{c:g}" for c in p) + ")"


def summarise_names(names: list[str], shown: int = SHOWN_NAMES) -> str:
    """A long list of variable names as count, first few and their patterns: ``1536:
    point_u_0, ... (point_u_<n> x 512, ...)``; short lists are given in full."""
    if len(names) <= 2 * shown:
        return ", ".join(names)
    patterns = Counter(re.sub(r"\d+$", "<n>", n) for n in names)
    groups = ", ".join(f"{p} x {c}" for p, c in patterns.most_common(shown))
    more = len(patterns) - shown
    if more > 0:
        groups += f" and {more} more patterns"
    return (f"{len(names)} names: {', '.join(names[:shown])}, ... and {len(names) - shown} "
            f"more ({groups})")
