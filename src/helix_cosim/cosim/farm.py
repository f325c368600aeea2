"""The farm template: expands a scenario (turbines, flow, wind, strategies) into a generic
:class:`~helix_cosim.cosim.system.System` and checks it against the FMUs.

The master (:mod:`helix_cosim.cosim.master`) knows units, connections and rates only; every
helix naming convention (unit names per turbine, the flow's per-turbine variable prefix, the
actuator-point vectors, the turbine's inflow mode) lives in the block "Naming conventions"
below and nowhere else in the co-simulation layer.

Per turbine ``T``, the template connects by name (the controller contract, docs/interfaces.md):

* every output of ``T_turbine`` to the input of the same name of ``T_controller``, plus
  ``T_turbine.rotor_wind_speed -> T_controller.wind_speed``;
* every output of ``T_controller`` to the input of the same name of ``T_turbine``.

Explicit ``[[connections]]`` come on top and replace a template or constant source of the same
input. Everything is checked before any FMU is instantiated: parameters and inputs exist with
the right causality, both ends of every connection exist and are output -> input of the same
type and unit, no input has two sources, every input is connected or given a value, every name
of a template ``record`` list is an output of some unit of its role, the turbines of a flow are
at least one rotor diameter apart, and the record fits in memory.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from helix_cosim import contracts
from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.fmu_unit import INTEGER_TYPES, FmuInfo, VariableInfo, read_fmu_info
from helix_cosim.cosim.plausibility import MAX_RECORD_BYTES, check_spacing, summarise_names
from helix_cosim.cosim.system import Connection, System, Unit

if TYPE_CHECKING:  # scenario.py reads the naming conventions from here
    from helix_cosim.cosim.scenario import Scenario, UnitSpec

# ============================================================================================
# Naming conventions of the farm template: the one place in the co-simulation layer that
# knows them; the names shared with the FMUs are those of helix_cosim.contracts
# ============================================================================================
#: instance name of the flow unit
FLOW_UNIT = "flow"
#: prefix of the actuator-point vectors (turbine inputs: velocities; outputs: forces)
FIELD_PREFIX = contracts.POINT_PREFIX
#: turbine parameter choosing its inflow: 0 bem (scalar ``wind_speed``), 1 coupled (points)
INFLOW_MODE = contracts.INFLOW_MODE
INFLOW_MODE_COUPLED = float(contracts.COUPLED_MODE)
#: the turbine's scalar wind input of bem mode [m/s]
WIND_SPEED_INPUT = contracts.WIND_SPEED_INPUT
#: flow parameter of the common hub height [m]
FLOW_HUB_HEIGHT = "hub_height"
#: template aliases: controller input <- turbine output of another name
CONTROLLER_INPUT_ALIASES = contracts.CONTROLLER_INPUT_ALIASES
#: outputs every run records where the FMU has them (the template's ``record`` adds more)
DEFAULT_RECORD = {
    "turbine": ["aero_power", "generator_power", "thrust", "aero_torque", "tilt_moment",
                "yaw_moment", "blade_pitch_rate_1", "blade_pitch_rate_2",
                "blade_pitch_rate_3"],
    "controller": ["tilt_moment_filtered", "yaw_moment_filtered", "pitch_collective",
                   "pitch_tilt", "pitch_yaw", "generator_speed_filtered"],
}


def turbine_unit(turbine: str) -> str:
    """Instance name of turbine ``turbine``'s turbine FMU."""
    return f"{turbine}_turbine"


def controller_unit(turbine: str) -> str:
    """Instance name of turbine ``turbine``'s controller FMU."""
    return f"{turbine}_controller"


def flow_prefix(index: int) -> str:
    """Prefix of the flow FMU's variables of the turbine at position ``index`` (0-based):
    ``T<index + 1>_``."""
    return contracts.flow_prefix(index)


def flow_position_parameter(index: int, axis: str) -> str:
    """Flow parameter of hub coordinate ``axis`` ("x" or "y") of turbine ``index`` [m]."""
    return f"{flow_prefix(index)}{axis}"


def is_field_signal(var: str) -> bool:
    """Actuator-point vectors (``point_*``, ``T<n>_point_*``): exchanged every step but not
    recorded as time series (the flow unit writes fields to its own files)."""
    return contracts.is_point_signal(var)
# ============================================================================================


def optional_inputs(spec: UnitSpec, info: FmuInfo) -> set[str]:
    """Inputs of a unit that its mode does not use: a turbine in ``bem`` mode
    (``inflow_mode`` 0) ignores the actuator-point velocities, one in ``coupled`` mode the
    scalar ``wind_speed``."""
    if spec.role != "turbine" or INFLOW_MODE not in info.variables:
        return set()
    mode = spec.parameters.get(INFLOW_MODE, info.variables[INFLOW_MODE].start)
    coupled = int(round(float(mode or 0))) == contracts.COUPLED_MODE
    if coupled:
        return {WIND_SPEED_INPUT}
    return {n for n in info.names("input") if n.startswith(FIELD_PREFIX)}


@dataclass(kw_only=True)
class WiredUnit(Unit):
    """A unit of the farm, with the scenario entry it came from."""

    spec: UnitSpec


@dataclass(kw_only=True)
class FarmSystem(System):
    """A farm scenario expanded into a generic system (units in Gauss-Seidel order:
    controller, turbine per turbine, then the flow and extra units), with the scenario."""

    scenario: Scenario
    units: list[WiredUnit]  # type: ignore[assignment]


def _suggest(name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=3)
    if close:
        return f"did you mean {', '.join(close)}?"
    return f"available: {', '.join(sorted(choices)[:40])}"


def _template_connections(scenario: Scenario, infos: dict[str, FmuInfo]) -> list[Connection]:
    conns = []
    for t in scenario.turbines:
        tu, cu = turbine_unit(t.name), controller_unit(t.name)
        t_info, c_info = infos[tu], infos[cu]
        t_out, c_out = set(t_info.names("output")), set(c_info.names("output"))
        for inp in c_info.names("input"):
            src = inp if inp in t_out else CONTROLLER_INPUT_ALIASES.get(inp)
            if src in t_out:
                conns.append(Connection(tu, src, cu, inp, key=f"template {t.name}"))
        for inp in t_info.names("input"):
            if inp in c_out:
                conns.append(Connection(cu, inp, tu, inp, key=f"template {t.name}"))
    if FLOW_UNIT in infos and any(u.role == "flow" for u in scenario.units):
        f_info = infos[FLOW_UNIT]
        f_out, f_in = set(f_info.names("output")), f_info.names("input")
        for i, t in enumerate(scenario.turbines):
            tu, prefix = turbine_unit(t.name), flow_prefix(i)
            t_info = infos[tu]
            t_out = set(t_info.names("output"))
            for inp in t_info.names("input"):
                if prefix + inp in f_out and inp.startswith(FIELD_PREFIX):
                    conns.append(Connection(FLOW_UNIT, prefix + inp, tu, inp,
                                                key=f"template flow {t.name}"))
            for inp in f_in:
                if inp.startswith(prefix) and inp[len(prefix):] in t_out:
                    conns.append(Connection(tu, inp[len(prefix):], FLOW_UNIT, inp,
                                                key=f"template flow {t.name}"))
    return conns


def _unconnected_message(spec: UnitSpec, info: FmuInfo, missing: list[str]) -> str:
    """What is unconnected (summarised: count, first names, patterns) and what to do."""
    text = (f"unconnected required input(s) of {info.path.name}: {summarise_names(missing)}; "
            "connect them or give a value")
    if spec.role == "turbine" and all(is_field_signal(m) for m in missing):
        text += ("; the actuator-point inputs come from a flow unit: add a [flow] table, or run "
                 "the turbine in bem mode (inflow_mode = 0)")
    return text


def _check_template_records(scenario: Scenario, infos: dict[str, FmuInfo]) -> None:
    """Every name of ``[template.<role>] record`` must be an output of at least one unit of
    that role or one of the built-in diagnostics (DEFAULT_RECORD): the template serves FMUs
    with and without them, anything else is a typo."""
    for role, names in scenario.template_records.items():
        outputs = sorted({o for u in scenario.units if u.role == role
                          for o in infos[u.name].names("output") if not is_field_signal(o)})
        known = set(outputs) | set(DEFAULT_RECORD.get(role, ()))
        for r in names:
            if r not in known:
                close = difflib.get_close_matches(r, outputs, n=3)
                hint = f"did you mean {', '.join(close)}? " if close else ""
                raise ScenarioError(scenario.source, f"template.{role}.record {r!r}",
                                    f"not an output of any {role} FMU of the scenario; {hint}"
                                    f"allowed: {', '.join(outputs)}")


def _flow_value(flow: UnitSpec, info: FmuInfo, name: str) -> float | None:
    """A flow parameter [SI]: the scenario's value, else the FMU's start value."""
    if name in flow.parameters:
        return flow.parameters[name]
    var = info.variables.get(name)
    return None if var is None or var.start is None else float(var.start)


def _check_parameter_type(source: str, key: str, var: VariableInfo, value: float,
                          fmu: str) -> None:
    """An Integer or Enumeration parameter takes a whole number (an Enumeration one of its
    items): 0.5 is refused here, before any FMU runs, rather than rounded."""
    if var.type not in INTEGER_TYPES:
        return
    if not float(value).is_integer():
        raise ScenarioError(source, key, f"= {value!r}: {var.name} is an {var.type} of {fmu}, "
                            "it takes a whole number"
                            + (f" (allowed {var.allowed_items()})" if var.items else ""))
    if var.items and int(value) not in var.items:
        raise ScenarioError(source, key, f"= {value!r}: not an item of {var.name} in {fmu}; "
                            f"allowed {var.allowed_items()}")


def _check_rotor_spacing(scenario: Scenario, infos: dict[str, FmuInfo]) -> None:
    """Turbines of a flow unit stand at least one rotor diameter apart (positions as the flow
    sees them: given or the FMU's default layout)."""
    for flow in (u for u in scenario.units if u.role == "flow"):
        info = infos[flow.name]
        hub_z = _flow_value(flow, info, FLOW_HUB_HEIGHT)
        hubs = []
        for i, t in enumerate(scenario.turbines):
            x = _flow_value(flow, info, flow_position_parameter(i, "x"))
            y = _flow_value(flow, info, flow_position_parameter(i, "y"))
            if x is None or y is None or hub_z is None:
                return  # a flow FMU without our layout parameters
            hubs.append((t.name, f"turbines[{i}]", (x, y, hub_z)))
        check_spacing(scenario.source, hubs)


def _check_flow_config(scenario: Scenario, infos: dict[str, FmuInfo]) -> None:
    """Build the flow model's configuration as the flow FMU will at t = 0 (grid, time step,
    fringe, rotors in the domain, kernel resolution) so that ``validate`` refuses what the
    run would; only for our flow FMUs (they have ``les_dt`` and ``T<n>_x``)."""
    for flow in (u for u in scenario.units if u.role == "flow"):
        info = infos[flow.name]
        if "les_dt" not in info.variables:
            continue
        from helix_cosim.fmi.flow_base import flow_config_from_parameters

        n = 0  # turbines of the flow FMU: its hub x parameters
        while flow_position_parameter(n, "x") in info.variables:
            n += 1

        def value(name: str, flow: UnitSpec = flow, info: FmuInfo = info) -> float | str:
            if name in flow.parameters:
                return flow.parameters[name]
            var = info.variables[name]
            return str(var.start or "") if var.type == "String" else float(var.start)

        try:
            flow_config_from_parameters(value, n, None)
        except ValueError as exc:
            raise ScenarioError(scenario.source, f"{flow.key}.parameters", str(exc)) from exc


def _check_record_size(scenario: Scenario, n_signals: int) -> None:
    """The recorder holds every sample in memory: at most MAX_RECORD_BYTES."""
    sim = scenario.simulation
    samples = math.floor(sim.stop_time / sim.record_interval) + 1
    size = samples * (n_signals + 1) * 8
    if size > MAX_RECORD_BYTES:
        raise ScenarioError(scenario.source, "simulation.record_interval",
                            f"recording {n_signals} signals every {sim.record_interval:g} s for "
                            f"{sim.stop_time:g} s needs {size / 2**30:.3g} GiB of memory, more "
                            f"than the {MAX_RECORD_BYTES / 2**30:g} GiB limit: raise "
                            "record_interval or lower the stop time")


def build_system(scenario: Scenario) -> FarmSystem:
    """Expand ``scenario`` into a system: read every FMU's model description, wire the
    template and the explicit connections and check everything (ScenarioError naming the
    scenario key)."""
    src = scenario.source
    infos: dict[str, FmuInfo] = {}
    for u in scenario.units:
        key = f"{u.key} ({u.role} of {u.turbine})" if u.turbine else u.key
        infos[u.name] = read_fmu_info(u.fmu, src, f"{key} fmu")

    # parameters: must exist and be parameters
    for u in scenario.units:
        info = infos[u.name]
        params = info.names("parameter")
        for p in u.parameters:
            if p not in info.variables:
                raise ScenarioError(src, f"{u.key} {u.role} parameter {p!r}",
                                    f"not a variable of {info.path.name}; "
                                    + _suggest(p, params))
            if info.variables[p].causality != "parameter":
                raise ScenarioError(src, f"{u.key} {u.role} parameter {p!r}",
                                    f"is a {info.variables[p].causality} of {info.path.name}, "
                                    "not a parameter")
            _check_parameter_type(src, f"{u.key} {u.role} parameter {p!r}",
                                  info.variables[p], u.parameters[p], info.path.name)

    explicit = list(scenario.connections)
    units_by_name = {u.name: u for u in scenario.units}
    for c in explicit:
        for unit, var, want, end in ((c.src_unit, c.src_var, "output", "from"),
                                     (c.dst_unit, c.dst_var, "input", "to")):
            if unit not in infos:
                raise ScenarioError(src, f"{c.key}.{end}",
                                    f"unknown unit {unit!r}; " + _suggest(unit, list(infos)))
            info = infos[unit]
            if var not in info.variables:
                raise ScenarioError(src, f"{c.key}.{end}",
                                    f"{unit} ({info.path.name}) has no variable {var!r}; "
                                    + _suggest(var, info.names(want)))
            if info.variables[var].causality != want:
                raise ScenarioError(src, f"{c.key}.{end}",
                                    f"{unit}.{var} is a {info.variables[var].causality}, "
                                    f"a connection needs an {want} here")

    connections: dict[tuple[str, str], Connection] = {}
    for c in _template_connections(scenario, infos):
        connections[(c.dst_unit, c.dst_var)] = c
    seen_explicit: dict[tuple[str, str], Connection] = {}
    for c in explicit:
        dst = (c.dst_unit, c.dst_var)
        if dst in seen_explicit:
            raise ScenarioError(src, c.key, f"input {c.dst_unit}.{c.dst_var} already has a "
                                f"source ({seen_explicit[dst].label})")
        seen_explicit[dst] = c
        connections[dst] = c

    # type and unit agreement
    for c in connections.values():
        a = infos[c.src_unit].variables[c.src_var]
        b = infos[c.dst_unit].variables[c.dst_var]
        if a.type != b.type:
            raise ScenarioError(src, c.key or c.label,
                                f"{c.label}: type mismatch {a.type} -> {b.type}")
        if a.unit and b.unit and a.unit != b.unit:
            raise ScenarioError(src, c.key or c.label,
                                f"{c.label}: unit mismatch {a.unit!r} -> {b.unit!r}")

    wired: list[WiredUnit] = []
    for u in scenario.units:
        info = infos[u.name]
        constants = {}
        for name, value in u.inputs.items():
            if name not in info.variables or info.variables[name].causality != "input":
                raise ScenarioError(src, f"{u.key} input {name!r}",
                                    f"not an input of {info.path.name}; "
                                    + _suggest(name, info.names("input")))
            if (u.name, name) not in connections:
                constants[name] = value
        optional = optional_inputs(u, info)
        missing = [i for i in info.names("input")
                   if (u.name, i) not in connections and i not in constants
                   and i not in optional]
        if missing:
            raise ScenarioError(src, f"{u.key} ({u.name})", _unconnected_message(u, info, missing))
        spec = units_by_name[u.name]
        wired.append(WiredUnit(name=spec.name, info=info, parameters=spec.parameters,
                               constants=constants, rate=spec.rate, spec=spec))

    record: list[tuple[str, str]] = []
    seen: set[tuple[str, str]] = set()
    for c in connections.values():
        key = (c.src_unit, c.src_var)
        if key not in seen and not is_field_signal(c.src_var):
            record.append(key)
            seen.add(key)
    for u in scenario.units:
        outputs = infos[u.name].names("output")
        for r in u.record:
            if r not in outputs:
                raise ScenarioError(src, f"{u.key} record {r!r}",
                                    f"not an output of {infos[u.name].path.name}; "
                                    + _suggest(r, outputs))
            if (u.name, r) not in seen:
                record.append((u.name, r))
                seen.add((u.name, r))
        for r in u.template_record:
            if r in outputs and (u.name, r) not in seen:
                record.append((u.name, r))
                seen.add((u.name, r))
        if u.role == "flow":  # the probes and rotor-averaged winds are the flow's scalars
            for r in outputs:
                if not is_field_signal(r) and (u.name, r) not in seen:
                    record.append((u.name, r))
                    seen.add((u.name, r))
    _check_template_records(scenario, infos)
    _check_rotor_spacing(scenario, infos)
    _check_flow_config(scenario, infos)
    _check_record_size(scenario, len(record))
    return FarmSystem(scenario=scenario, units=wired, connections=list(connections.values()),
                      record=record, base_step=scenario.simulation.base_step,
                      algorithm=scenario.simulation.algorithm)
