"""Scenario files (TOML): schema, loading and validation of everything that needs no FMU.

A scenario says what to simulate: the simulation settings, the wind for ``bem`` mode, the
turbines (each a turbine FMU plus a controller FMU, wired by the per-turbine template in
:mod:`helix_cosim.cosim.farm`), optional extra units and connections. The reference of every
key is in README.md ("Scenario files"). Every error names the file and the key, and lists the
allowed keys or values; values outside the documented physical ranges
(:mod:`helix_cosim.cosim.plausibility`) are refused with the range. Errors in a command-line
override (``--stop-time`` ...) name the option instead of the file.

One parser per table: ``[scenario]`` (:func:`_parse_meta`), ``[simulation]``
(:func:`_simulation_settings`), ``[wind]`` (:func:`_parse_wind`), ``[template]``
(:func:`_parse_template`), ``[[turbines]]`` or ``[layout]`` (:func:`_turbine_tables`, then
:func:`_parse_turbine` per entry), ``[flow]`` (:func:`_flow_unit`), ``[[units]]``
(:func:`_parse_units`) and ``[[connections]]`` (:func:`_parse_connections`);
:func:`scenario_from_dict` calls them in the order of their dependencies.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from helix_cosim import contracts
from helix_cosim.cosim.errors import ScenarioError, check_keys
from helix_cosim.cosim.farm import (
    DEFAULT_RECORD,
    FLOW_HUB_HEIGHT,
    FLOW_UNIT,
    INFLOW_MODE,
    INFLOW_MODE_COUPLED,
    WIND_SPEED_INPUT,
    controller_unit,
    flow_position_parameter,
    turbine_unit,
)
from helix_cosim.cosim.layout import layout_turbines
from helix_cosim.cosim.plausibility import (
    MAX_STOP_TIME,
    SHEAR_EXPONENT,
    check_parameters,
    check_range,
    wind_speed_range,
)
from helix_cosim.cosim.system import ALGORITHMS, Connection

#: controller strategy name -> controller FMU file (built by ``make fmus``; the registry is
#: :data:`helix_cosim.contracts.STRATEGIES`)
STRATEGY_FMUS = {name: entry.fmu for name, entry in contracts.STRATEGIES.items()}
TURBINE_FMU = f"{contracts.TURBINE_MODEL}.fmu"
#: the turbine of a scenario without a [flow] table: no actuator-point variables
TURBINE_BEM_FMU = f"{contracts.TURBINE_BEM_MODEL}.fmu"


def flow_fmu_name(n_turbines: int) -> str:
    """The flow FMU of a layout of ``n_turbines`` (``helix-cosim build-fmus --turbines N``
    builds any size; ``make fmus`` builds 1 to 4)."""
    return f"{contracts.flow_model(n_turbines)}.fmu"

#: sections of a tuned-parameter file -> (unit role, FMU parameter-name prefix); the format
#: is :data:`helix_cosim.contracts.PARAMETER_SECTIONS`
PARAMETER_FILE_SECTIONS = {name: (section.role, section.prefix)
                           for name, section in contracts.PARAMETER_SECTIONS.items()}

_TOP_KEYS = {"scenario", "simulation", "wind", "template", "turbines", "layout", "flow",
             "units", "connections"}
_FLOW_KEYS = {"fmu", "rate", "inflow", "parameters", "record"}
FLOW_INFLOWS = {"uniform": 0.0, "turbulent": 1.0}
_SCENARIO_KEYS = {"name", "description"}
_SIMULATION_KEYS = {
    "stop_time",
    "base_step",
    "algorithm",
    "record_interval",
    "output_dir",
    "fmu_dir",
    "progress",
}
_WIND_KEYS = {"speed", "shear_exponent"}
_TEMPLATE_KEYS = {"turbine", "controller"}
_ROLE_TEMPLATE_KEYS = {"fmu", "rate", "parameters", "record"}
_TURBINE_KEYS = {
    "name",
    "strategy",
    "controller_fmu",
    "turbine_fmu",
    "controller_parameters",
    "turbine_parameters",
    "turbine_inputs",
    "parameter_files",
    "position",
    "turbine_rate",
    "controller_rate",
    "record",
}
_UNIT_KEYS = {"name", "fmu", "rate", "parameters", "inputs", "record"}
_CONNECTION_KEYS = {"from", "to"}

#: source named by errors in a command-line override
COMMAND_LINE = "command line"
#: ``[simulation]`` key -> the command-line option that overrides it
OVERRIDE_OPTIONS = {
    "stop_time": "--stop-time",
    "base_step": "--base-step",
    "algorithm": "--algorithm",
    "fmu_dir": "--fmu-dir",
    "progress": "--no-progress",
    "output_dir": "--output-dir",
    "record_interval": "--record-interval",
}


@dataclass
class SimulationSettings:
    """Master settings. Times in seconds."""

    stop_time: float = 600.0
    base_step: float = 0.05
    algorithm: str = "gauss-seidel"
    record_interval: float = 0.5
    output_dir: Path = Path("results")
    fmu_dir: Path = Path("fmus")
    progress: bool = True


@dataclass
class UnitSpec:
    """One FMU instance of the system."""

    name: str
    fmu: Path
    role: str  # "turbine", "controller", "flow" or "unit"
    rate: int = 1
    parameters: dict[str, float] = field(default_factory=dict)
    inputs: dict[str, float] = field(default_factory=dict)
    record: list[str] = field(default_factory=list)
    #: outputs the template asks for: recorded where the FMU has them (templates serve
    #: any FMU of the role, e.g. a third-party controller without diagnostics)
    template_record: list[str] = field(default_factory=list)
    turbine: str | None = None  # owning turbine name for turbine/controller roles
    key: str = ""  # where it was declared, for error messages


#: an explicit ``[[connections]]`` entry (the generic system's connection)
ConnectionSpec = Connection


@dataclass
class TurbineSpec:
    name: str
    strategy: str | None
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # hub x, y, z [m]
    position_given: bool = False


@dataclass
class Scenario:
    """A validated scenario; units and extra connections are resolved, wiring comes later."""

    name: str
    source: str
    description: str
    simulation: SimulationSettings
    wind_speed: float
    shear_exponent: float
    turbines: list[TurbineSpec]
    units: list[UnitSpec]
    connections: list[Connection]
    raw: dict[str, Any]
    #: role -> outputs the ``[template.<role>] record`` list names (each must be an output of
    #: at least one unit of the role; checked against the FMUs by the farm template)
    template_records: dict[str, list[str]] = field(default_factory=dict)

    def unit(self, name: str) -> UnitSpec:
        for u in self.units:
            if u.name == name:
                return u
        raise KeyError(name)


# --------------------------------------------------------------------------------------------
def _number(source: str, key: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(source, key, f"must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(source, key, f"must be finite, got {value!r}")
    if positive and x <= 0.0:
        raise ScenarioError(source, key, f"must be > 0, got {value!r}")
    return x


def _rate(source: str, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ScenarioError(
            source, key, f"communication multiplier must be an integer >= 1, got {value!r}"
        )
    return int(value)


def _is_multiple(a: float, h: float) -> bool:
    n = round(a / h)
    return n >= 1 and abs(n * h - a) <= 1e-9 * max(1.0, a)


def _boolean(source: str, key: str, value: Any) -> bool:
    """A TOML boolean (``true``/``false``); strings such as ``"no"`` are refused."""
    if not isinstance(value, bool):
        raise ScenarioError(source, key, f"must be true or false (a TOML boolean, without "
                            f"quotes), got {value!r}")
    return value


def _path(source: str, key: str, value: Any) -> Path:
    """A path given as a non-empty string (or a path object, from the command line)."""
    if isinstance(value, os.PathLike) or (isinstance(value, str) and value.strip()):
        return Path(value).expanduser()
    raise ScenarioError(source, key, f"must be a path in quotes, got {value!r}")


def _text(source: str, key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ScenarioError(source, key, f"must be a string in quotes, got {value!r}")
    return value


def _string_list(source: str, key: str, value: Any) -> list[str]:
    """A list of strings (variable names, file paths), e.g. ``["thrust", "aero_power"]``."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ScenarioError(source, key, f"must be a list of strings, e.g. [\"a\", \"b\"], "
                            f"got {value!r}")
    return list(value)


def _table_list(source: str, key: str, value: Any) -> list[Any]:
    """An array of tables (``[[key]]``)."""
    if not isinstance(value, list):
        raise ScenarioError(source, key, f"must be an array of tables ([[{key}]]), got {value!r}")
    return value


def convert_parameters(source: str, key: str, params: Any,
                       role: str | None = None) -> dict[str, float]:
    """Turn a parameter table into SI values; ``x_deg = v`` becomes ``x = radians(v)``.

    With ``role`` ("turbine", "controller", "flow") the values are also checked against the
    documented ranges and whole-number parameters of that role
    (:func:`helix_cosim.cosim.plausibility.check_parameters`)."""
    if not isinstance(params, dict):
        raise ScenarioError(source, key, "must be a table of name = number")
    if role is not None:
        check_parameters(source, key, role, params)
    out: dict[str, float] = {}
    for name, value in params.items():
        v = _number(source, f"{key}.{name}", value)
        if name.endswith("_deg"):
            base = name[: -len("_deg")]
            if base in params:
                raise ScenarioError(source, f"{key}.{name}", f"given twice (also as {base!r})")
            out[base] = math.radians(v)
        else:
            out[name] = v
    return out


def load_parameter_file(path: Path, source: str, key: str) -> dict[str, dict[str, float]]:
    """Read a tuned-parameter TOML file -> {role: {fmu parameter: value}}.

    The format (sections, their mapping, metadata sub-tables such as ``[pitch_actuator.fit]``
    that are skipped) is :func:`helix_cosim.contracts.parameter_file_values`; a missing file is
    named with ``source`` and ``key`` (where the scenario names it), an error inside the file
    with the file and its key.
    """
    if not path.is_file():
        raise ScenarioError(source, key, f"parameter file {str(path)!r} does not exist")
    try:
        return contracts.parameter_file_values(path)
    except contracts.ParameterFileError as exc:
        raise ScenarioError(exc.file, exc.key, exc.message) from exc


def _initial_state_from_curve(turbine_parameters: dict[str, float]) -> None:
    """Template default for the turbine's initial state: the turbine FMU takes each of rotor
    speed and pitch that no template, file or ``turbine_parameters`` gives from its own
    operating curve at its ``wind_speed`` input (the flags of
    :data:`helix_cosim.contracts.INITIAL_STATE_FROM_CURVE`), so a run starts near its steady
    state instead of spinning up for minutes; a given value is used as it is."""
    for state, flag in contracts.INITIAL_STATE_FROM_CURVE.items():
        if state not in turbine_parameters:
            turbine_parameters.setdefault(flag, 1.0)


def _resolve(base: Path, p: str | Path) -> Path:
    p = Path(p).expanduser()
    return p if p.is_absolute() else (base / p)


class _Origin:
    """Where each ``[simulation]`` key came from: the file, or a command-line option."""

    def __init__(self, source: str, cli_keys: set[str]) -> None:
        self.source = source
        self.cli_keys = cli_keys

    def __call__(self, key: str) -> tuple[str, str]:
        """(source, key) to name in an error about ``[simulation] key``."""
        if key in self.cli_keys:
            return COMMAND_LINE, OVERRIDE_OPTIONS.get(key, f"override {key}")
        return self.source, f"simulation.{key}"

    def label(self, key: str) -> str:
        """How a message refers to another key: ``base_step`` or ``--base-step``."""
        return OVERRIDE_OPTIONS.get(key, key) if key in self.cli_keys else key


def _merge_overrides(source: str, sim_raw: dict[str, Any],
                     overrides: dict[str, Any]) -> tuple[dict[str, Any], set[str]]:
    """``[simulation]`` with the command-line overrides applied; also the overridden keys."""
    merged = dict(sim_raw)
    cli_keys = set()
    for k, v in overrides.items():
        if k not in _SIMULATION_KEYS:
            raise ScenarioError(source, f"override {k}", f"allowed: {sorted(_SIMULATION_KEYS)}")
        if v is not None:
            merged[k] = v
            cli_keys.add(k)
    return merged, cli_keys


def _simulation_settings(source: str, base_dir: Path, sim_raw: dict[str, Any],
                         overrides: dict[str, Any]) -> SimulationSettings:
    """Validated master settings; times in s. Errors in an override name the option."""
    merged, cli_keys = _merge_overrides(source, sim_raw, overrides)
    where = _Origin(source, cli_keys)
    sim = SimulationSettings()
    for key in ("stop_time", "base_step", "record_interval"):
        if key in merged:
            setattr(sim, key, _number(*where(key), merged[key], positive=True))
    if "algorithm" in merged:
        if merged["algorithm"] not in ALGORITHMS:
            raise ScenarioError(*where("algorithm"), f"{merged['algorithm']!r} is not one of "
                                f"{', '.join(ALGORITHMS)}")
        sim.algorithm = merged["algorithm"]
    if "progress" in merged:
        sim.progress = _boolean(*where("progress"), merged["progress"])
    if "output_dir" in merged:
        sim.output_dir = _path(*where("output_dir"), merged["output_dir"])
    if "fmu_dir" in merged:
        sim.fmu_dir = _resolve(base_dir, _path(*where("fmu_dir"), merged["fmu_dir"]))
    else:  # default: $HELIX_COSIM_FMU_DIR, else fmus/ in the working directory
        sim.fmu_dir = Path(os.environ.get(contracts.FMU_DIR_ENV,
                                          contracts.DEFAULT_FMU_DIR)).resolve()
    _check_times(sim, where)
    return sim


def _check_times(sim: SimulationSettings, where: _Origin) -> None:
    """stop_time <= MAX_STOP_TIME; record_interval <= stop_time; both multiples of base_step."""
    if sim.stop_time > MAX_STOP_TIME:
        raise ScenarioError(*where("stop_time"), f"{sim.stop_time:g} s is above the limit "
                            f"{MAX_STOP_TIME:g} s (11.6 days of simulated time); split the "
                            "run or lower the stop time")
    if sim.record_interval > sim.stop_time:
        raise ScenarioError(*where("record_interval"),
                            f"{sim.record_interval:g} s is longer than {where.label('stop_time')}"
                            f" {sim.stop_time:g} s: nothing would be recorded after t = 0; "
                            "give a record interval <= the stop time")
    step = where.label("base_step")
    for key in ("record_interval", "stop_time"):
        value = getattr(sim, key)
        if not _is_multiple(value, sim.base_step):
            raise ScenarioError(*where(key), f"{value} s is not an integer multiple of {step} "
                                f"{sim.base_step} s")


def _common_hub_height(source: str, turbines: list[TurbineSpec]) -> tuple[float, int] | None:
    """The hub height [m] the turbines' positions give (z = 0: not given) and the index of the
    first turbine that gives it; refuses turbines of different heights, because the flow FMUs
    have one ``hub_height`` for all turbines."""
    given = [(i, t) for i, t in enumerate(turbines) if t.position_given and t.position[2] != 0.0]
    if not given:
        return None
    i0, t0 = given[0]
    for i, t in given[1:]:
        if t.position[2] != t0.position[2]:
            raise ScenarioError(
                source, f"turbines[{i}].position",
                f"hub height z = {t.position[2]:g} m differs from {t0.name}'s "
                f"{t0.position[2]:g} m, but the flow FMU has one hub_height for every turbine: "
                "give every turbine the same z (or 0 for the flow's hub_height)")
    return t0.position[2], i0


def _agree(source: str, params: dict[str, float], name: str, value: float, key: str) -> None:
    """Set flow parameter ``name`` from a turbine's ``key``; refuse an explicit
    ``[flow.parameters]`` value that says otherwise."""
    if name in params and params[name] != value:
        raise ScenarioError(source, f"flow.parameters.{name}",
                            f"{params[name]:g} m disagrees with {key} ({value:g} m): give the "
                            "position in one place, or the same value in both")
    params[name] = value


def _flow_geometry(source: str, params: dict[str, float], turbines: list[TurbineSpec]) -> None:
    """Hub positions of the flow unit from the turbines' ``position`` (m)."""
    for i, t in enumerate(turbines):
        if t.position_given:
            _agree(source, params, flow_position_parameter(i, "x"), t.position[0],
                   f"turbines[{i}].position x")
            _agree(source, params, flow_position_parameter(i, "y"), t.position[1],
                   f"turbines[{i}].position y")
    hub = _common_hub_height(source, turbines)
    if hub is not None:
        _agree(source, params, FLOW_HUB_HEIGHT, hub[0], f"turbines[{hub[1]}].position z")


def _flow_unit(source: str, base_dir: Path, sim: SimulationSettings, flow_raw: dict,
               turbines: list[TurbineSpec], wind_speed: float) -> UnitSpec:
    """The flow unit of a coupled scenario: FMU by layout size, hub positions and wind from
    the turbines and ``[wind]``, inflow kind by name."""
    n = len(turbines)
    if "fmu" in flow_raw:
        fmu = _resolve(base_dir, _path(source, "flow.fmu", flow_raw["fmu"]))
    else:  # a size that is not built is named with its build command when it is loaded
        fmu = sim.fmu_dir / flow_fmu_name(n)
    params = convert_parameters(source, "flow.parameters", flow_raw.get("parameters", {}),
                                "flow")
    inflow = flow_raw.get("inflow", "uniform")
    if inflow not in FLOW_INFLOWS:
        raise ScenarioError(source, "flow.inflow",
                            f"{inflow!r} is not one of {', '.join(FLOW_INFLOWS)}")
    _flow_geometry(source, params, turbines)
    params.setdefault("inflow_kind", FLOW_INFLOWS[inflow])
    params.setdefault("wind_speed", wind_speed)
    return UnitSpec(name=FLOW_UNIT, fmu=fmu, role="flow",
                    rate=_rate(source, "flow.rate", flow_raw.get("rate", 1)), parameters=params,
                    record=_string_list(source, "flow.record", flow_raw.get("record", [])),
                    key="flow")


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; a binary or non-UTF-8 file or a syntax error names the file."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(path), "file", f"is not a UTF-8 text (TOML) file: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), "TOML", str(exc)) from exc


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load and validate ``path``; ``overrides`` replace ``[simulation]`` keys (CLI options)."""
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise ScenarioError(source, "file", "scenario file does not exist")
    raw = read_toml(path)
    return scenario_from_dict(raw, source=source, base_dir=path.parent, overrides=overrides,
                              default_name=path.stem)


@dataclass
class _Template:
    """``[template]``: per role ("turbine", "controller") the validated sub-table and the
    names of its ``record`` list."""

    tables: dict[str, dict[str, Any]]
    records: dict[str, list[str]]


@dataclass
class _Context:
    """What the per-turbine parser needs from the tables parsed before it."""

    source: str
    base_dir: Path
    sim: SimulationSettings
    wind_speed: float
    shear: float
    template: _Template
    coupled: bool  # a [flow] table: turbines read the flow's actuator-point velocities


def _parse_meta(source: str, raw: dict[str, Any], default_name: str) -> tuple[str, dict]:
    """``[scenario]``: the name (a plain folder name) and the table (description later)."""
    meta = check_keys(source, "scenario", raw.get("scenario", {}), _SCENARIO_KEYS)
    name = _text(source, "scenario.name", meta.get("name", default_name))
    if not name or any(c in name for c in "/\\ "):
        raise ScenarioError(source, "scenario.name", f"must be a plain folder name, got {name!r}")
    return name, meta


def _parse_wind(source: str, raw: dict[str, Any]) -> tuple[float, float]:
    """``[wind]``: speed [m/s] and shear exponent [-], in their plausible ranges."""
    wind = check_keys(source, "wind", raw.get("wind", {}), _WIND_KEYS)
    wind_speed = _number(source, "wind.speed", wind.get("speed", 9.0), positive=True)
    check_range(source, "wind.speed", wind_speed, wind_speed_range())
    shear = _number(source, "wind.shear_exponent", wind.get("shear_exponent", 0.0))
    check_range(source, "wind.shear_exponent", shear, SHEAR_EXPONENT)
    return wind_speed, shear


def _parse_template(source: str, raw: dict[str, Any]) -> _Template:
    """``[template.turbine]`` and ``[template.controller]``: keys and record lists (their
    parameters are converted per turbine, where the error names them)."""
    template = check_keys(source, "template", raw.get("template", {}), _TEMPLATE_KEYS)
    tables = {role: check_keys(source, f"template.{role}", template.get(role, {}),
                                _ROLE_TEMPLATE_KEYS)
              for role in ("turbine", "controller")}
    records = {role: _string_list(source, f"template.{role}.record",
                                  tables[role].get("record", []))
               for role in tables}
    return _Template(tables, records)


def _turbine_tables(source: str, raw: dict[str, Any]) -> list[Any]:
    """``[[turbines]]`` or ``[layout]`` (a row or grid in rotor diameters, cosim.layout)."""
    if "layout" in raw:
        if "turbines" in raw:
            raise ScenarioError(source, "layout", "give either [layout] or [[turbines]], not "
                                "both")
        turbines_raw = layout_turbines(source, raw["layout"])
    else:
        turbines_raw = raw.get("turbines", [])
    if not isinstance(turbines_raw, list) or not turbines_raw:
        raise ScenarioError(source, "turbines",
                            "at least one [[turbines]] entry is needed (name, strategy), or "
                            "a [layout] table")
    return turbines_raw


def _turbine_parameters(ctx: _Context, key: str, t_raw: dict[str, Any]) -> dict[str, dict]:
    """Per role the parameters of one turbine: template, then the template defaults (shear,
    inflow mode), parameter files, the turbine's own tables, and last the flags that let the
    turbine FMU take an initial state none of these gives from its operating curve."""
    source, tables = ctx.source, ctx.template.tables
    params = {role: convert_parameters(source, f"template.{role}.parameters",
                                       tables[role].get("parameters", {}), role)
              for role in ("turbine", "controller")}
    params["turbine"].setdefault("shear_exponent", ctx.shear)
    if ctx.coupled:
        params["turbine"].setdefault(INFLOW_MODE, INFLOW_MODE_COUPLED)  # fed by the flow unit
    files = _string_list(source, f"{key}.parameter_files", t_raw.get("parameter_files", []))
    for j, f in enumerate(files):
        loaded = load_parameter_file(_resolve(ctx.base_dir, f), source,
                                     f"{key}.parameter_files[{j}]")
        for role in params:
            params[role].update(loaded[role])
    for role in ("turbine", "controller"):
        params[role].update(convert_parameters(source, f"{key}.{role}_parameters",
                                               t_raw.get(f"{role}_parameters", {}), role))
    _initial_state_from_curve(params["turbine"])
    return params


def _parse_turbine(ctx: _Context, i: int, t_raw: Any,
                   earlier: list[TurbineSpec]) -> tuple[TurbineSpec, list[UnitSpec]]:
    """One ``[[turbines]]`` entry: the turbine and its controller and turbine units."""
    source, base_dir, sim, tables = ctx.source, ctx.base_dir, ctx.sim, ctx.template.tables
    key = f"turbines[{i}]"
    t_raw = check_keys(source, key, t_raw, _TURBINE_KEYS)
    tname = str(t_raw.get("name", contracts.turbine_label(i)))
    if not tname.isidentifier():
        raise ScenarioError(source, f"{key}.name", f"must be an identifier, got {tname!r}")
    if any(t.name == tname for t in earlier):
        raise ScenarioError(source, f"{key}.name", f"turbine name {tname!r} used twice")
    strategy = t_raw.get("strategy")
    if "controller_fmu" in t_raw:
        ctrl_fmu = _resolve(base_dir, _path(source, f"{key}.controller_fmu",
                                            t_raw["controller_fmu"]))
    else:
        strategy = strategy or contracts.DEFAULT_STRATEGY
        if strategy not in STRATEGY_FMUS:
            raise ScenarioError(source, f"{key}.strategy",
                                f"{strategy!r} is not one of {', '.join(STRATEGY_FMUS)} "
                                "(or give controller_fmu)")
        ctrl_fmu = sim.fmu_dir / STRATEGY_FMUS[strategy]
    turb_fmu = (_resolve(base_dir, _path(source, f"{key}.turbine_fmu", t_raw["turbine_fmu"]))
                if "turbine_fmu" in t_raw else
                _resolve(sim.fmu_dir, _path(source, "template.turbine.fmu",
                                            tables["turbine"].get(
                                                "fmu", TURBINE_FMU if ctx.coupled
                                                else TURBINE_BEM_FMU))))
    position_given = "position" in t_raw
    pos = t_raw.get("position", [0.0, 0.0, 0.0])
    if not (isinstance(pos, list) and len(pos) == 3):
        raise ScenarioError(source, f"{key}.position", "must be [x, y, z] in m")
    position = tuple(_number(source, f"{key}.position", p) for p in pos)

    params = _turbine_parameters(ctx, key, t_raw)
    inputs = {WIND_SPEED_INPUT: ctx.wind_speed}
    inputs.update(convert_parameters(source, f"{key}.turbine_inputs",
                                     t_raw.get("turbine_inputs", {}), "turbine_input"))
    record = _string_list(source, f"{key}.record", t_raw.get("record", []))
    turbine = TurbineSpec(tname, strategy, position, position_given)  # type: ignore[arg-type]
    records = ctx.template.records
    controller_unit_spec = UnitSpec(
        name=controller_unit(tname), fmu=ctrl_fmu, role="controller",
        rate=_rate(source, f"{key}.controller_rate",
                   t_raw.get("controller_rate", tables["controller"].get("rate", 1))),
        parameters=params["controller"],
        record=list(record),
        template_record=DEFAULT_RECORD["controller"] + records["controller"],
        turbine=tname, key=key,
    )
    turbine_unit_spec = UnitSpec(
        name=turbine_unit(tname), fmu=turb_fmu, role="turbine",
        rate=_rate(source, f"{key}.turbine_rate",
                   t_raw.get("turbine_rate", tables["turbine"].get("rate", 1))),
        parameters=params["turbine"], inputs=inputs,
        template_record=DEFAULT_RECORD["turbine"] + records["turbine"],
        turbine=tname, key=key,
    )
    return turbine, [controller_unit_spec, turbine_unit_spec]


def _parse_units(source: str, base_dir: Path, raw: dict[str, Any],
                 earlier: list[UnitSpec]) -> list[UnitSpec]:
    """``[[units]]``: extra FMUs (name, fmu, rate, parameters, inputs, record)."""
    units: list[UnitSpec] = []
    for i, u_raw in enumerate(_table_list(source, "units", raw.get("units", []))):
        key = f"units[{i}]"
        u_raw = check_keys(source, key, u_raw, _UNIT_KEYS)
        if "name" not in u_raw or "fmu" not in u_raw:
            raise ScenarioError(source, key, "needs name and fmu")
        uname = str(u_raw["name"])
        if not uname.isidentifier() or any(u.name == uname for u in [*earlier, *units]):
            raise ScenarioError(source, f"{key}.name",
                                f"{uname!r} must be a unique identifier")
        units.append(UnitSpec(
            name=uname, fmu=_resolve(base_dir, _path(source, f"{key}.fmu", u_raw["fmu"])),
            role="unit",
            rate=_rate(source, f"{key}.rate", u_raw.get("rate", 1)),
            parameters=convert_parameters(source, f"{key}.parameters",
                                          u_raw.get("parameters", {})),
            inputs=convert_parameters(source, f"{key}.inputs", u_raw.get("inputs", {})),
            record=_string_list(source, f"{key}.record", u_raw.get("record", [])), key=key,
        ))
    return units


def _parse_connections(source: str, raw: dict[str, Any]) -> list[Connection]:
    """``[[connections]]``: ``from = "unit.variable"``, ``to = "unit.variable"`` (checked
    against the FMUs by the farm template)."""
    connections: list[Connection] = []
    for i, c_raw in enumerate(_table_list(source, "connections", raw.get("connections", []))):
        key = f"connections[{i}]"
        c_raw = check_keys(source, key, c_raw, _CONNECTION_KEYS)
        ends = []
        for end in ("from", "to"):
            ref = c_raw.get(end)
            if not isinstance(ref, str) or ref.count(".") != 1:
                raise ScenarioError(source, f"{key}.{end}",
                                    f"must be 'unit.variable', got {ref!r}")
            ends.append(tuple(ref.split(".")))
        (su, sv), (du, dv) = ends
        connections.append(Connection(su, sv, du, dv, key=key))
    return connections


def scenario_from_dict(
    raw: dict[str, Any],
    *,
    source: str = "<dict>",
    base_dir: Path | None = None,
    overrides: dict[str, Any] | None = None,
    default_name: str = "scenario",
) -> Scenario:
    """Validate a scenario given as a dict (same schema as the TOML file): one parser per
    table, in the order of their dependencies."""
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    check_keys(source, "", raw, _TOP_KEYS)
    name, meta = _parse_meta(source, raw, default_name)
    sim = _simulation_settings(
        source, base_dir, check_keys(source, "simulation", raw.get("simulation", {}),
                                      _SIMULATION_KEYS), overrides or {})
    wind_speed, shear = _parse_wind(source, raw)
    template = _parse_template(source, raw)
    turbines_raw = _turbine_tables(source, raw)
    flow_raw = raw.get("flow")
    if flow_raw is not None:
        flow_raw = check_keys(source, "flow", flow_raw, _FLOW_KEYS)

    ctx = _Context(source, base_dir, sim, wind_speed, shear, template, flow_raw is not None)
    turbines: list[TurbineSpec] = []
    units: list[UnitSpec] = []
    for i, t_raw in enumerate(turbines_raw):
        turbine, turbine_units = _parse_turbine(ctx, i, t_raw, turbines)
        turbines.append(turbine)
        units += turbine_units
    if flow_raw is not None:
        units.append(_flow_unit(source, base_dir, sim, flow_raw, turbines, wind_speed))
    units += _parse_units(source, base_dir, raw, units)
    connections = _parse_connections(source, raw)

    return Scenario(
        name=name, source=source,
        description=_text(source, "scenario.description", meta.get("description", "")),
        simulation=sim, wind_speed=wind_speed, shear_exponent=shear, turbines=turbines,
        units=units, connections=connections, raw=raw, template_records=template.records,
    )
