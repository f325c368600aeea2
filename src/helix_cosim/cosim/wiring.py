"""From a scenario to a wired system: the per-turbine template and all checks against the FMUs.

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
from dataclasses import dataclass, field

from helix_cosim import contracts
from helix_cosim.cosim.errors import ScenarioError
from helix_cosim.cosim.fmu_unit import INTEGER_TYPES, FmuInfo, VariableInfo, read_fmu_info
from helix_cosim.cosim.plausibility import MAX_RECORD_BYTES, check_spacing, summarise_names
from helix_cosim.cosim.scenario import DEFAULT_RECORD, ConnectionSpec, Scenario, UnitSpec

#: template aliases: controller input <- turbine output of another name
CONTROLLER_INPUT_ALIASES = contracts.CONTROLLER_INPUT_ALIASES


def optional_inputs(spec: UnitSpec, info: FmuInfo) -> set[str]:
    """Inputs of a unit that its mode does not use: a turbine in ``bem`` mode
    (``inflow_mode`` 0) ignores the actuator-point velocities, one in ``coupled`` mode the
    scalar ``wind_speed``."""
    if spec.role != "turbine" or contracts.INFLOW_MODE not in info.variables:
        return set()
    mode = spec.parameters.get(contracts.INFLOW_MODE,
                               info.variables[contracts.INFLOW_MODE].start)
    coupled = int(round(float(mode or 0))) == contracts.COUPLED_MODE
    if coupled:
        return {contracts.WIND_SPEED_INPUT}
    return {n for n in info.names("input") if n.startswith(contracts.POINT_PREFIX)}


@dataclass
class WiredUnit:
    spec: UnitSpec
    info: FmuInfo
    constants: dict[str, float] = field(default_factory=dict)  # unconnected inputs


@dataclass
class System:
    """The validated system: units in Gauss-Seidel order, connections, what to record."""

    scenario: Scenario
    units: list[WiredUnit]
    connections: list[ConnectionSpec]
    record: list[tuple[str, str]]  # (unit, output variable)

    def unit(self, name: str) -> WiredUnit:
        for u in self.units:
            if u.spec.name == name:
                return u
        raise KeyError(name)


def _suggest(name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=3)
    if close:
        return f"did you mean {', '.join(close)}?"
    return f"available: {', '.join(sorted(choices)[:40])}"


def _template_connections(scenario: Scenario, infos: dict[str, FmuInfo]) -> list[ConnectionSpec]:
    conns = []
    for t in scenario.turbines:
        tu, cu = f"{t.name}_turbine", f"{t.name}_controller"
        t_info, c_info = infos[tu], infos[cu]
        t_out, c_out = set(t_info.names("output")), set(c_info.names("output"))
        for inp in c_info.names("input"):
            src = inp if inp in t_out else CONTROLLER_INPUT_ALIASES.get(inp)
            if src in t_out:
                conns.append(ConnectionSpec(tu, src, cu, inp, key=f"template {t.name}"))
        for inp in t_info.names("input"):
            if inp in c_out:
                conns.append(ConnectionSpec(cu, inp, tu, inp, key=f"template {t.name}"))
    if "flow" in infos and any(u.role == "flow" for u in scenario.units):
        f_info = infos["flow"]
        f_out, f_in = set(f_info.names("output")), f_info.names("input")
        for i, t in enumerate(scenario.turbines):
            tu, prefix = f"{t.name}_turbine", contracts.flow_prefix(i)
            t_info = infos[tu]
            t_out = set(t_info.names("output"))
            for inp in t_info.names("input"):
                if prefix + inp in f_out and inp.startswith(contracts.POINT_PREFIX):
                    conns.append(ConnectionSpec("flow", prefix + inp, tu, inp,
                                                key=f"template flow {t.name}"))
            for inp in f_in:
                if inp.startswith(prefix) and inp[len(prefix):] in t_out:
                    conns.append(ConnectionSpec(tu, inp[len(prefix):], "flow", inp,
                                                key=f"template flow {t.name}"))
    return conns


def is_field_signal(var: str) -> bool:
    """Actuator-point vectors (``point_*``, ``t<i>_point_*``): exchanged every step but not
    recorded as time series (the flow unit writes fields to its own files)."""
    return contracts.is_point_signal(var)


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
        hub_z = _flow_value(flow, info, "hub_height")
        hubs = []
        for i, t in enumerate(scenario.turbines):
            x = _flow_value(flow, info, contracts.flow_signal(i, "x"))
            y = _flow_value(flow, info, contracts.flow_signal(i, "y"))
            if x is None or y is None or hub_z is None:
                return  # a flow FMU without our layout parameters
            hubs.append((t.name, f"turbines[{i}]", (x, y, hub_z)))
        check_spacing(scenario.source, hubs)


def _check_flow_config(scenario: Scenario, infos: dict[str, FmuInfo]) -> None:
    """Build the flow model's configuration as the flow FMU will at t = 0 (grid, time step,
    fringe, rotors in the domain, kernel resolution) so that ``validate`` refuses what the
    run would; only for our flow FMUs (they have ``les_dt`` and ``t<i>_x``)."""
    for flow in (u for u in scenario.units if u.role == "flow"):
        info = infos[flow.name]
        if "les_dt" not in info.variables:
            continue
        from helix_cosim.fmi.flow_base import flow_config_from_parameters

        n = sum(1 for name in info.variables
                if (split := contracts.split_flow_signal(name)) and split[1] == "x")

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


def build_system(scenario: Scenario) -> System:
    """Read every FMU's model description and wire and check the system."""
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

    connections: dict[tuple[str, str], ConnectionSpec] = {}
    for c in _template_connections(scenario, infos):
        connections[(c.dst_unit, c.dst_var)] = c
    seen_explicit: dict[tuple[str, str], ConnectionSpec] = {}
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
        wired.append(WiredUnit(spec=units_by_name[u.name], info=info, constants=constants))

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
    return System(scenario=scenario, units=wired, connections=list(connections.values()),
                  record=record)
