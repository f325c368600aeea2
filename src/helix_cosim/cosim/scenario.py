"""Scenario files (TOML): schema, loading and validation of everything that needs no FMU.

A scenario says what to simulate: the simulation settings, the wind for ``bem`` mode, the
turbines (each a turbine FMU plus a controller FMU, wired by the per-turbine template in
:mod:`helix_cosim.cosim.wiring`), optional extra units and connections. The reference of every
key is in README.md ("Scenario files"). Every error names the file and the key, and lists the
allowed keys or values; values outside the documented physical ranges
(:mod:`helix_cosim.cosim.plausibility`) are refused with the range. Errors in a command-line
override (``--stop-time`` ...) name the option instead of the file.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from helix_cosim import contracts
from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.layout import layout_turbines
from helix_cosim.cosim.plausibility import (
    MAX_STOP_TIME,
    SHEAR_EXPONENT,
    check_parameters,
    check_range,
    wind_speed_range,
)

ALGORITHMS = ("gauss-seidel", "jacobi")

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

#: outputs every run records where the FMU has them (the template's ``record`` adds more)
DEFAULT_RECORD = {
    "turbine": ["aero_power", "generator_power", "thrust", "aero_torque", "tilt_moment",
                "yaw_moment", "blade_pitch_rate_1", "blade_pitch_rate_2",
                "blade_pitch_rate_3"],
    "controller": ["tilt_moment_filtered", "yaw_moment_filtered", "pitch_collective",
                   "pitch_tilt", "pitch_yaw", "generator_speed_filtered"],
}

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


@dataclass
class ConnectionSpec:
    """``src_unit.src_var -> dst_unit.dst_var``."""

    src_unit: str
    src_var: str
    dst_unit: str
    dst_var: str
    key: str = ""

    @property
    def label(self) -> str:
        return f"{self.src_unit}.{self.src_var} -> {self.dst_unit}.{self.dst_var}"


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
    connections: list[ConnectionSpec]
    raw: dict[str, Any]
    #: role -> outputs the ``[template.<role>] record`` list names (each must be an output of
    #: at least one unit of the role; checked against the FMUs by the wiring)
    template_records: dict[str, list[str]] = field(default_factory=dict)

    def unit(self, name: str) -> UnitSpec:
        for u in self.units:
            if u.name == name:
                return u
        raise KeyError(name)


# --------------------------------------------------------------------------------------------
def _check_keys(source: str, where: str, table: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ScenarioError(source, where, f"must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ScenarioError(
            source, f"{where}.{unknown[0]}" if where else unknown[0],
            f"unknown key; allowed keys: {', '.join(sorted(allowed))}",
        )
    return table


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
            _agree(source, params, f"t{i}_x", t.position[0], f"turbines[{i}].position x")
            _agree(source, params, f"t{i}_y", t.position[1], f"turbines[{i}].position y")
    hub = _common_hub_height(source, turbines)
    if hub is not None:
        _agree(source, params, "hub_height", hub[0], f"turbines[{hub[1]}].position z")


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
    return UnitSpec(name="flow", fmu=fmu, role="flow",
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


def scenario_from_dict(
    raw: dict[str, Any],
    *,
    source: str = "<dict>",
    base_dir: Path | None = None,
    overrides: dict[str, Any] | None = None,
    default_name: str = "scenario",
) -> Scenario:
    """Validate a scenario given as a dict (same schema as the TOML file)."""
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    _check_keys(source, "", raw, _TOP_KEYS)

    meta = _check_keys(source, "scenario", raw.get("scenario", {}), _SCENARIO_KEYS)
    name = _text(source, "scenario.name", meta.get("name", default_name))
    if not name or any(c in name for c in "/\\ "):
        raise ScenarioError(source, "scenario.name", f"must be a plain folder name, got {name!r}")

    sim = _simulation_settings(
        source, base_dir, _check_keys(source, "simulation", raw.get("simulation", {}),
                                      _SIMULATION_KEYS), overrides or {})

    wind = _check_keys(source, "wind", raw.get("wind", {}), _WIND_KEYS)
    wind_speed = _number(source, "wind.speed", wind.get("speed", 9.0), positive=True)
    check_range(source, "wind.speed", wind_speed, wind_speed_range())
    shear = _number(source, "wind.shear_exponent", wind.get("shear_exponent", 0.0))
    check_range(source, "wind.shear_exponent", shear, SHEAR_EXPONENT)

    template = _check_keys(source, "template", raw.get("template", {}), _TEMPLATE_KEYS)
    role_templates: dict[str, dict[str, Any]] = {}
    for role in ("turbine", "controller"):
        role_templates[role] = _check_keys(source, f"template.{role}", template.get(role, {}),
                                           _ROLE_TEMPLATE_KEYS)

    template_records = {role: _string_list(source, f"template.{role}.record",
                                           role_templates[role].get("record", []))
                        for role in role_templates}
    if "layout" in raw:  # a row or grid in rotor diameters instead of a list (cosim.layout)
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
    flow_raw = raw.get("flow")
    if flow_raw is not None:
        flow_raw = _check_keys(source, "flow", flow_raw, _FLOW_KEYS)
    turbines: list[TurbineSpec] = []
    units: list[UnitSpec] = []
    for i, t_raw in enumerate(turbines_raw):
        key = f"turbines[{i}]"
        t_raw = _check_keys(source, key, t_raw, _TURBINE_KEYS)
        tname = str(t_raw.get("name", f"T{i + 1}"))
        if not tname.isidentifier():
            raise ScenarioError(source, f"{key}.name", f"must be an identifier, got {tname!r}")
        if any(t.name == tname for t in turbines):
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
                                                role_templates["turbine"].get(
                                                    "fmu", TURBINE_FMU if flow_raw is not None
                                                    else TURBINE_BEM_FMU))))
        position_given = "position" in t_raw
        pos = t_raw.get("position", [0.0, 0.0, 0.0])
        if not (isinstance(pos, list) and len(pos) == 3):
            raise ScenarioError(source, f"{key}.position", "must be [x, y, z] in m")
        position = tuple(_number(source, f"{key}.position", p) for p in pos)

        params = {role: convert_parameters(source, f"template.{role}.parameters",
                                           role_templates[role].get("parameters", {}), role)
                  for role in ("turbine", "controller")}
        params["turbine"].setdefault("shear_exponent", shear)
        if flow_raw is not None:  # coupled to the flow unit
            params["turbine"].setdefault(contracts.INFLOW_MODE, float(contracts.COUPLED_MODE))
        files = _string_list(source, f"{key}.parameter_files", t_raw.get("parameter_files", []))
        for j, f in enumerate(files):
            loaded = load_parameter_file(_resolve(base_dir, f), source,
                                         f"{key}.parameter_files[{j}]")
            for role in params:
                params[role].update(loaded[role])
        for role in ("turbine", "controller"):
            params[role].update(convert_parameters(source, f"{key}.{role}_parameters",
                                                   t_raw.get(f"{role}_parameters", {}), role))
        _initial_state_from_curve(params["turbine"])
        inputs = {"wind_speed": wind_speed}
        inputs.update(convert_parameters(source, f"{key}.turbine_inputs",
                                         t_raw.get("turbine_inputs", {}), "turbine_input"))
        record = _string_list(source, f"{key}.record", t_raw.get("record", []))
        turbines.append(TurbineSpec(tname, strategy, position,  # type: ignore[arg-type]
                                    position_given))
        units.append(UnitSpec(
            name=f"{tname}_controller", fmu=ctrl_fmu, role="controller",
            rate=_rate(source, f"{key}.controller_rate",
                       t_raw.get("controller_rate", role_templates["controller"].get("rate", 1))),
            parameters=params["controller"],
            record=list(record),
            template_record=DEFAULT_RECORD["controller"] + template_records["controller"],
            turbine=tname, key=key,
        ))
        units.append(UnitSpec(
            name=f"{tname}_turbine", fmu=turb_fmu, role="turbine",
            rate=_rate(source, f"{key}.turbine_rate",
                       t_raw.get("turbine_rate", role_templates["turbine"].get("rate", 1))),
            parameters=params["turbine"], inputs=inputs,
            template_record=DEFAULT_RECORD["turbine"] + template_records["turbine"],
            turbine=tname, key=key,
        ))

    if flow_raw is not None:
        units.append(_flow_unit(source, base_dir, sim, flow_raw, turbines, wind_speed))

    for i, u_raw in enumerate(_table_list(source, "units", raw.get("units", []))):
        key = f"units[{i}]"
        u_raw = _check_keys(source, key, u_raw, _UNIT_KEYS)
        if "name" not in u_raw or "fmu" not in u_raw:
            raise ScenarioError(source, key, "needs name and fmu")
        uname = str(u_raw["name"])
        if not uname.isidentifier() or any(u.name == uname for u in units):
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

    connections: list[ConnectionSpec] = []
    for i, c_raw in enumerate(_table_list(source, "connections", raw.get("connections", []))):
        key = f"connections[{i}]"
        c_raw = _check_keys(source, key, c_raw, _CONNECTION_KEYS)
        ends = []
        for end in ("from", "to"):
            ref = c_raw.get(end)
            if not isinstance(ref, str) or ref.count(".") != 1:
                raise ScenarioError(source, f"{key}.{end}",
                                    f"must be 'unit.variable', got {ref!r}")
            ends.append(tuple(ref.split(".")))
        (su, sv), (du, dv) = ends
        connections.append(ConnectionSpec(su, sv, du, dv, key=key))

    return Scenario(
        name=name, source=source,
        description=_text(source, "scenario.description", meta.get("description", "")),
        simulation=sim, wind_speed=wind_speed, shear_exponent=shear, turbines=turbines,
        units=units, connections=connections, raw=raw, template_records=template_records,
    )
