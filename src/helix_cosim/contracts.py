"""The contracts between helix-cosim's FMUs, its master and its tools, in one light module.

Everything that two sides must spell the same way lives here, and nothing else: the module
imports only the standard library (no numpy, no pythonfmu, no physics), so the master, the
scenario loader, the FMU builder and third-party code can all read it cheaply (a test imports
it in a fresh interpreter and checks).

* controller contract: the variable names every controller FMU has (inputs from the turbine,
  outputs to it) and the template's aliases (docs/interfaces.md, "Controller FMUs");
* actuator points: the grid (16 x 32), the names ``point_u_<k>`` ... of one rotor and the
  ``T<n>_`` prefix that pairs the n-th turbine (the scenario's ``T1``, ``T2``, ...) with its
  signals in the flow FMU; the wake probes' names (``T1_probe_3D``);
* turbine FMU: its model name, what ``inflow_mode`` means, the initial-state parameters;
* strategy registry: strategy -> controller FMU model, description, parameters
  (:data:`STRATEGIES`; the FMUs' adapter scripts are generated from it by ``fmi/build.py``);
* environment variables;
* the tuned-parameter TOML format (``helix-cosim tune`` writes it, scenarios' ``parameter_files``
  and ``build-fmus --parameters`` read it): :func:`write_parameter_file`,
  :func:`read_parameter_file`, :func:`parameter_file_values`;
* the flow names of older builds (``t0_x``, ``probe_3D_u``) and :func:`current_signal_name`,
  through which every reader of committed records and results folders maps them to today's.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# --------------------------------------------------------------------- environment variables
#: folder of the built FMUs when a scenario has no ``[simulation] fmu_dir``
FMU_DIR_ENV = "HELIX_COSIM_FMU_DIR"
#: folder of the flow FMU's field files when its ``output_dir`` parameter is empty (how our
#: master passes it: fmi2SetString corrupts the heap on pythonfmu 0.7, docs/cosim.md)
FLOW_OUTPUT_ENV = "HELIX_COSIM_FLOW_OUTPUT_DIR"
#: root folder of helix-cosim's caches (numba kernels, Mann boxes)
CACHE_ENV = "HELIX_COSIM_CACHE"
#: the FMU folder when neither the scenario nor FMU_DIR_ENV names one
DEFAULT_FMU_DIR = "fmus"

# --------------------------------------------------------------------- controller contract
N_BLADES = 3
#: inputs of every controller FMU (each an output of the turbine FMU of the same name, or of
#: the name CONTROLLER_INPUT_ALIASES gives)
CONTROLLER_INPUTS: tuple[str, ...] = (
    "azimuth", "rotor_speed", "generator_speed",
    *(f"blade_pitch_{b}" for b in range(1, N_BLADES + 1)),
    *(f"root_moment_oop_{b}" for b in range(1, N_BLADES + 1)),
    "wind_speed",
)  # fmt: skip
#: outputs of every controller FMU (each an input of the turbine FMU of the same name)
CONTROLLER_OUTPUTS: tuple[str, ...] = (
    *(f"pitch_command_{b}" for b in range(1, N_BLADES + 1)),
    "generator_torque_command",
)
#: template aliases: controller input <- turbine output of another name
CONTROLLER_INPUT_ALIASES: Mapping[str, str] = {"wind_speed": "rotor_wind_speed"}

# --------------------------------------------------------------------- actuator points
#: the actuator grid of one rotor, fixed when the FMUs are built (it sets the variable count)
N_RADIAL = 16
N_AZIMUTHAL = 32
N_POINTS = N_RADIAL * N_AZIMUTHAL
VELOCITY_COMPONENTS = ("u", "v", "w")  # along x, y, z
FORCE_COMPONENTS = ("x", "y", "z")
#: prefix of every actuator-point variable of one rotor
POINT_PREFIX = "point_"
_FLOW_PREFIX = re.compile(r"T([1-9]\d*)_(.+)")


def velocity_names(prefix: str = "") -> tuple[tuple[str, ...], ...]:
    """(u names, v names, w names) of ``<prefix>point_<c>_<k>`` [m/s]."""
    return tuple(tuple(f"{prefix}{POINT_PREFIX}{c}_{k}" for k in range(N_POINTS))
                 for c in VELOCITY_COMPONENTS)


def force_names(prefix: str = "") -> tuple[tuple[str, ...], ...]:
    """(fx names, fy names, fz names) of ``<prefix>point_f<c>_<k>`` [N on the fluid]."""
    return tuple(tuple(f"{prefix}{POINT_PREFIX}f{c}_{k}" for k in range(N_POINTS))
                 for c in FORCE_COMPONENTS)


def velocity_block(prefix: str = "") -> str:
    """Name of the value block of the 3 x N_POINTS velocities [m/s] (u, v, w rows)."""
    return f"{prefix}{POINT_PREFIX}velocities"


def force_block(prefix: str = "") -> str:
    """Name of the value block of the 3 x N_POINTS forces on the fluid [N] (x, y, z rows)."""
    return f"{prefix}{POINT_PREFIX}forces"


def turbine_label(turbine_index: int) -> str:
    """The scenario's default name of the turbine at position ``turbine_index`` (0-based):
    ``T1``, ``T2``, ... (1-based, as scenarios, the farm template and the records say)."""
    if turbine_index < 0:
        raise ValueError(f"turbine index must be >= 0, got {turbine_index}")
    return f"T{turbine_index + 1}"


def flow_prefix(turbine_index: int) -> str:
    """Prefix of the flow FMU's variables of the turbine at position ``turbine_index``
    (0-based): ``T<index + 1>_`` (``T1_x``, ``T1_point_u_0``, ``T2_rotor_wind_speed``)."""
    return f"{turbine_label(turbine_index)}_"


def flow_signal(turbine_index: int, name: str) -> str:
    """The flow FMU's name of turbine ``turbine_index``'s (0-based) signal ``name``."""
    return flow_prefix(turbine_index) + name


def split_flow_signal(name: str) -> tuple[int, str] | None:
    """(turbine index (0-based), turbine-side name) of a flow variable ``T<n>_<name>``, else
    None."""
    m = _FLOW_PREFIX.fullmatch(name)
    return (int(m.group(1)) - 1, m.group(2)) if m else None


def probe_label(turbine_index: int, distance: float) -> str:
    """Name of the wake probe ``distance`` rotor diameters behind the turbine at position
    ``turbine_index`` (0-based): ``T1_probe_3D``; the flow FMU's probe outputs are
    ``<label>_u``, ``<label>_u3``, ``<label>_wake_y``, ``<label>_wake_z``."""
    return f"{flow_prefix(turbine_index)}probe_{distance:g}D"


#: the flow FMUs' wake probes: behind the first turbine (0-based index), at these distances
#: [rotor diameters]
PROBE_TURBINE = 0
PROBE_DISTANCES = (3.0, 5.0, 7.0)
#: what each probe outputs: disk averages of u [m/s] and u^3 [m^3/s^3], wake centre y, z [m]
PROBE_QUANTITIES = ("u", "u3", "wake_y", "wake_z")


def probe_output(distance: float, quantity: str, turbine_index: int = PROBE_TURBINE) -> str:
    """The flow FMU's output ``quantity`` (one of :data:`PROBE_QUANTITIES`) of the probe
    ``distance`` rotor diameters behind turbine ``turbine_index``: ``T1_probe_5D_u3``."""
    if quantity not in PROBE_QUANTITIES:
        raise ValueError(f"probe quantity {quantity!r}; allowed: {', '.join(PROBE_QUANTITIES)}")
    return f"{probe_label(turbine_index, distance)}_{quantity}"


def is_point_signal(name: str) -> bool:
    """Whether ``name`` is an actuator-point variable of a rotor (``point_*``) or of a flow
    FMU's turbine (``T<n>_point_*``, any ``<prefix>_point_*``): exchanged every step, never
    recorded as a series."""
    return name.startswith(POINT_PREFIX) or f"_{POINT_PREFIX}" in name


# --------------------------------------------------------------------- turbine FMU
TURBINE_MODEL = "HelixTurbine"
#: the turbine FMU without the actuator-point interface (bem mode only, no ``inflow_mode``):
#: the turbine of a scenario without a flow unit
TURBINE_BEM_MODEL = "HelixTurbineBem"
#: parameter selecting how the turbine FMU gets its wind
INFLOW_MODE = "inflow_mode"
#: value of INFLOW_MODE -> mode: bem (standalone, scalar ``wind_speed``) or coupled (actuator
#: points exchanged with a flow FMU)
INFLOW_MODES: Mapping[int, str] = {0: "bem", 1: "coupled"}
BEM_MODE, COUPLED_MODE = 0, 1
#: the turbine FMU's scalar wind input (bem mode)
WIND_SPEED_INPUT = "wind_speed"
#: initial-state parameter -> its flag "take it from the turbine's operating curve at the
#: ``wind_speed`` input" (1) instead of the parameter's value (0, the FMU's default)
INITIAL_STATE_FROM_CURVE: Mapping[str, str] = {
    "initial_rotor_speed": "initial_rotor_speed_from_curve",
    "initial_pitch": "initial_pitch_from_curve",
}


# --------------------------------------------------------------------- flow FMU
def flow_model(n_turbines: int) -> str:
    """Model (class and FMU) name of the flow FMU of ``n_turbines``: ``HelixFlow<n>T``."""
    return f"HelixFlow{n_turbines}T"


# --------------------------------------------------------------------- strategy registry
@dataclass(frozen=True)
class StrategyEntry:
    """One controller strategy as the FMUs and the scenario see it.

    ``model`` is the controller FMU's model (class and file) name, ``description`` its
    modelDescription text, ``parameters`` the strategy's FMU parameters (SI; the control
    package's ``make_strategy`` takes the same keys, a test keeps the two in step) and
    ``extra_outputs`` the names of the strategy's diagnostic outputs beyond the controller's
    (``fmi/controller_base.py`` holds their units and descriptions).

    A strategy that is not one of ``helix_cosim.control``'s (ROSCO) has a hand-written
    ``adapter`` script in ``helix_cosim/fmi`` instead of a generated one, and ``requires``
    names the Python package without which its FMU is not built.
    """

    name: str
    model: str
    description: str
    parameters: tuple[str, ...]
    extra_outputs: tuple[str, ...] = ()
    adapter: str = ""
    requires: str = ""

    @property
    def generated(self) -> bool:
        """Whether the adapter script is generated from this entry (a strategy of the control
        package) rather than hand-written."""
        return not self.adapter

    @property
    def fmu(self) -> str:
        """The FMU file name: ``<model>.fmu``."""
        return f"{self.model}.fmu"

    @property
    def script(self) -> str:
        """The adapter script's file name (unique per FMU: pythonfmu imports it by name)."""
        return self.adapter or f"helix_controller_{self.name}.py"


_CONTROLLER = "helix-cosim controller (DTU 10 MW torque law, pitch PI)"
_EXCITATION = ("strouhal", "reference_wind_speed", "rotor_diameter")
_CLOSED_LOOP = (
    *_EXCITATION, "direction", "moment_amplitude", "moment_phase", "moment_sensitivity", "kp",
    "ki", "kf", "fixed_phase", "antiwindup_gain", "filter_frequency", "filter_damping",
    "actuator_frequency", "actuator_damping", "loop_delay", "max_pitch_rate", "feedforward",
)  # fmt: skip

#: strategy name -> its entry; adding a strategy: its entry here, its builder in
#: ``control/strategies.py`` (docs/control.md, "Adding a strategy")
STRATEGIES: Mapping[str, StrategyEntry] = {e.name: e for e in (
    StrategyEntry("greedy", "HelixControllerGreedy", f"{_CONTROLLER}, strategy greedy", ()),
    StrategyEntry("sic", "HelixControllerSic", f"{_CONTROLLER}, strategy sic",
                  ("pitch_offset",)),
    StrategyEntry("dic", "HelixControllerDic", f"{_CONTROLLER}, strategy dic",
                  ("amplitude", *_EXCITATION)),
    StrategyEntry("helix_ccw", "HelixControllerHelixCcw", f"{_CONTROLLER}, strategy helix_ccw",
                  ("amplitude", *_EXCITATION, "azimuth_offset", "amplitude_gain")),
    StrategyEntry("helix_cw", "HelixControllerHelixCw", f"{_CONTROLLER}, strategy helix_cw",
                  ("amplitude", *_EXCITATION, "azimuth_offset", "amplitude_gain")),
    StrategyEntry("helix_closed_loop", "HelixControllerHelixClosedLoop",
                  f"{_CONTROLLER}, strategy helix_closed_loop: tilt/yaw moments track a "
                  "reference rotating at f_e", _CLOSED_LOOP,
                  ("tilt_moment_reference", "yaw_moment_reference", "helix_moment_error",
                   "helix_integrator", "fixed_integrator", "pitch_shortfall")),
    StrategyEntry("rosco", "HelixControllerRosco",
                  "helix-cosim controller: NREL ROSCO (libdiscon, DISCON.IN tuned for the "
                  "DTU 10 MW by ROSCO's toolbox), baseline, open- or closed-loop helix (AWC)",
                  ("mode", "amplitude", "strouhal", "reference_wind_speed", "rotor_diameter",
                   "excitation_phase", "moment_amplitude", "moment_phase", "awc_kp",
                   "awc_time_constant", "generator_efficiency", "discon_file"),
                  ("pitch_collective", "pitch_tilt", "pitch_yaw"),
                  adapter="helix_controller_rosco.py", requires="rosco"),
)}
#: the strategies of ``helix_cosim.control`` (``make_strategy``), whose adapters are generated
CONTROL_STRATEGIES: tuple[str, ...] = tuple(n for n, e in STRATEGIES.items() if e.generated)
#: the strategy of a turbine that names none
DEFAULT_STRATEGY = "greedy"


def strategy_entry(name: str) -> StrategyEntry:
    """The registry entry of strategy ``name`` (ValueError listing the known ones)."""
    if name not in STRATEGIES:
        raise ValueError(f"unknown strategy {name!r}; allowed: {', '.join(STRATEGIES)}")
    return STRATEGIES[name]


# --------------------------------------------------------------------- tuned-parameter files
@dataclass(frozen=True)
class ParameterSection:
    """A table of a tuned-parameter file: the role of the FMU its keys go to and the prefix
    that turns a key into the FMU parameter name (``[pitch_actuator] dead_time`` ->
    turbine ``actuator_dead_time``)."""

    role: str  # "turbine" | "controller"
    prefix: str


#: the tables of a tuned-parameter file: ``tune actuator`` writes [pitch_actuator], ``tune
#: filter`` [moment_filter] and [speed_filter], ``tune helix`` [helix_compensation]
PITCH_ACTUATOR, MOMENT_FILTER, SPEED_FILTER, HELIX_COMPENSATION = (
    "pitch_actuator", "moment_filter", "speed_filter", "helix_compensation")
#: table -> where its keys go
PARAMETER_SECTIONS: Mapping[str, ParameterSection] = {
    PITCH_ACTUATOR: ParameterSection("turbine", "actuator_"),
    MOMENT_FILTER: ParameterSection("controller", "moment_filter_"),
    SPEED_FILTER: ParameterSection("controller", "speed_filter_"),
    HELIX_COMPENSATION: ParameterSection("controller", ""),
}
#: the sub-table in which ``tune`` reports how it found a table's values (metadata; the
#: filter design calls its own ``design``): any sub-table is skipped by the readers
FIT_TABLE = "fit"
#: the FMU roles a tuned-parameter file sets
PARAMETER_ROLES = ("turbine", "controller")


class ParameterFileError(ValueError):
    """A tuned-parameter file that is missing or malformed; ``file`` and ``key`` say where."""

    def __init__(self, file: str, key: str, message: str) -> None:
        super().__init__(f"{file}: {key}: {message}")
        self.file, self.key, self.message = file, key, message


def _format_value(value: Any, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{where}: TOML value must be finite, got {value!r}")
        return repr(value)
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{escaped}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_format_value(v, where) for v in value) + "]"
    if hasattr(value, "item"):  # a numpy scalar (duck-typed: no numpy import here)
        return _format_value(value.item(), where)
    raise ValueError(f"{where}: cannot write a value of type {type(value).__name__} to TOML")


def _write_table(lines: list[str], name: str, table: Mapping[str, Any],
                 units: Mapping[str, str]) -> None:
    lines.append(f"[{name}]")
    subtables = []
    for key, value in table.items():
        if isinstance(value, Mapping):
            subtables.append((key, value))
            continue
        text = f"{key} = {_format_value(value, f'{name}.{key}')}"
        unit = units.get(f"{name}.{key}")
        lines.append(f"{text:40s} # {unit}" if unit else text)
    lines.append("")
    for key, value in subtables:
        _write_table(lines, f"{name}.{key}", value, units)


def write_parameter_file(path: str | Path, tables: Mapping[str, Mapping[str, Any]],
                         header: str = "", units: Mapping[str, str] | None = None) -> Path:
    """Write a tuned-parameter file: ``tables`` (a name of :data:`PARAMETER_SECTIONS` ->
    table) to ``path``; returns the path.

    Values: float, int, bool, str, lists of those; a nested table (dict) becomes a
    ``[section.sub]`` table after the section's plain keys and is metadata that readers skip
    (how a fit reports itself). ``header`` lines become '#' comments at the top; ``units``
    maps ``"section.key"`` to a trailing ``# unit`` comment. The file is read back before
    this returns, so a file the reader refuses is never left behind unnoticed."""
    path = Path(path)
    unknown = [name for name in tables if name not in PARAMETER_SECTIONS]
    if unknown:
        raise ValueError(f"{path}: unknown section(s) {unknown}; allowed: "
                         f"{', '.join(PARAMETER_SECTIONS)}")
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    if lines:
        lines.append("")
    for name, table in tables.items():
        if not isinstance(table, Mapping):
            raise ValueError(f"top-level entry '{name}' must be a table (dict)")
        _write_table(lines, name, table, units or {})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    read_parameter_file(path)
    return path


def read_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a tuned-parameter file as its tables (section -> table, metadata included);
    ParameterFileError (a ValueError) names the file and the key when the file is missing,
    not UTF-8 TOML, or has a section outside :data:`PARAMETER_SECTIONS` or one that is no
    table."""
    path = Path(path)
    if not path.is_file():
        raise ParameterFileError(str(path), "file", "parameter file does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ParameterFileError(str(path), "file", f"is not a UTF-8 text (TOML) file: "
                                 f"{exc.reason} at byte {exc.start}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ParameterFileError(str(path), "TOML", str(exc)) from exc
    for section, table in data.items():
        if section not in PARAMETER_SECTIONS:
            raise ParameterFileError(str(path), section, "unknown section; allowed: "
                                     f"{', '.join(PARAMETER_SECTIONS)}")
        if not isinstance(table, dict):
            raise ParameterFileError(str(path), section, f"must be a table ([{section}] with "
                                     f"name = value lines), got {table!r}")
    return data


def section_values(table: Mapping[str, Any]) -> dict[str, Any]:
    """The parameters of one table: its plain keys without the metadata sub-tables."""
    return {k: v for k, v in table.items() if not isinstance(v, dict)}


def parameter_file_values(path: str | Path) -> dict[str, dict[str, float]]:
    """A tuned-parameter file as FMU parameter values: {role: {FMU parameter: value}} for the
    roles of :data:`PARAMETER_ROLES`. Sub-tables (``[pitch_actuator.fit]``) and text or
    boolean entries (units, sources) are metadata and skipped; any other value must be a
    finite number (ParameterFileError naming the key)."""
    path = Path(path)
    by_role: dict[str, dict[str, float]] = {role: {} for role in PARAMETER_ROLES}
    for section, table in read_parameter_file(path).items():
        target = PARAMETER_SECTIONS[section]
        for name, value in section_values(table).items():
            if isinstance(value, (str, bool)):
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(float(value)):
                raise ParameterFileError(str(path), f"{section}.{name}",
                                         f"must be a finite number, got {value!r}")
            by_role[target.role][target.prefix + name] = float(value)
    return by_role


# --------------------------------------------------------------------- names of older builds
#: an old flow-FMU turbine variable, optionally behind a unit name or a key prefix
#: (``flow.t0_x``, ``series/flow.t1_point_u_5``): 0-based ``t<i>_``
_OLD_TURBINE = re.compile(r"(?P<head>^|[./])t(?P<index>\d+)_")
#: an old probe without its turbine (``probe_3D_u``, ``cross_probe_3D_u``: always turbine 0)
#: and the flow model's old default label after the turbine is renamed (``T1_3D_u_disk``)
_OLD_PROBE = re.compile(r"(?<![0-9]_)probe_(?=\d+(?:\.\d+)?D_)")
_OLD_MODEL_PROBE = re.compile(r"(?P<turbine>(?:^|[./])T\d+_)(?=\d+(?:\.\d+)?D_)")


def current_signal_name(name: str) -> str:
    """Today's name of a flow signal, parameter, series key or plane name written by an older
    build; today's names come back unchanged.

    The committed study records, the exchange test reference and results folders of
    earlier runs keep the names of their time: the flow FMU named its turbines 0-based
    (``t0_x``, ``flow.t1_point_w_300``, now ``T1_x``, ``flow.T2_point_w_300``) and its wake
    probes without their turbine (``flow.probe_3D_u3``, the snapshot plane
    ``cross_probe_3D_u``; always behind the first turbine: now ``flow.T1_probe_3D_u3``,
    ``cross_T1_probe_3D_u``), the flow model's default probes ``t0_3D`` (now
    ``T1_probe_3D``). Every reader of such files (records, ``timeseries.nc``, ``run.json``
    parameters, snapshot files) maps their keys through this one function, so old and new
    files read alike and no record needs rewriting."""
    name = _OLD_TURBINE.sub(
        lambda m: f"{m.group('head')}{flow_prefix(int(m.group('index')))}", name)
    name = _OLD_PROBE.sub(f"{flow_prefix(0)}probe_", name)
    return _OLD_MODEL_PROBE.sub(lambda m: f"{m.group('turbine')}probe_", name)


def current_names(mapping: Mapping[str, Any]) -> dict[str, Any]:
    """``mapping`` with every key through :func:`current_signal_name` (ValueError when two
    keys, an old and a new name of one signal, land on the same name)."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        new = current_signal_name(key)
        if new in out:
            raise ValueError(f"{key!r} and another key both name {new!r}")
        out[new] = value
    return out
