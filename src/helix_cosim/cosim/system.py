"""A generic co-simulation system: FMU units, the connections between them, the master settings.

This is what :class:`~helix_cosim.cosim.master.Master` runs, and all it knows: no turbines, no
flow, no naming conventions (the farm template, :mod:`helix_cosim.cosim.farm`, expands a
scenario into such a system, the way an SSP file describes one for libcosim). A system is

* units: one FMU instance each (``name``, the FMU's model description, parameter values,
  values of inputs that nothing feeds, and the communication multiplier ``rate``: the unit
  communicates every ``rate * base_step``);
* connections: ``src_unit.src_var -> dst_unit.dst_var`` (:class:`Connection`), or a whole
  vector at once by value-reference ranges (:class:`VectorConnection`: the i-th output
  reference of the source range feeds the i-th input reference of the target range);
* ``record``: the outputs (unit, variable) the master reads after every step of their unit
  and offers to observers (every connected scalar should be among them: see master.py);
* the algorithm (``gauss-seidel``, in the order of ``units``, or ``jacobi``) and the base
  macro step [s].

:func:`check_system` refuses a malformed system with a message naming the unit, variable and
allowed values, before any FMU is instantiated. Only Real variables are exchanged.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from helix_cosim.cosim.errors import SystemDefinitionError
from helix_cosim.cosim.fmu_unit import FmuInfo, read_fmu_info

#: master algorithms
ALGORITHMS = ("gauss-seidel", "jacobi")


@dataclass(kw_only=True)
class Unit:
    """One FMU instance: its model description, parameters and constant inputs (SI values)
    and its communication multiplier."""

    name: str
    info: FmuInfo
    parameters: dict[str, float] = field(default_factory=dict)
    #: values of inputs that no connection feeds, set once before initialisation
    constants: dict[str, float] = field(default_factory=dict)
    rate: int = 1  # communicates every rate * base_step

    @classmethod
    def from_fmu(cls, name: str, fmu: str | Path, *, parameters: dict[str, float] | None = None,
                 constants: dict[str, float] | None = None, rate: int = 1) -> Unit:
        """A unit of the FMU file ``fmu`` (its model description is read here)."""
        info = read_fmu_info(Path(fmu), str(fmu), f"unit {name} fmu")
        return cls(name=name, info=info, parameters=dict(parameters or {}),
                   constants=dict(constants or {}), rate=rate)


@dataclass
class Connection:
    """``src_unit.src_var -> dst_unit.dst_var``; ``key`` says where it was declared."""

    src_unit: str
    src_var: str
    dst_unit: str
    dst_var: str
    key: str = ""

    @property
    def label(self) -> str:
        return f"{self.src_unit}.{self.src_var} -> {self.dst_unit}.{self.dst_var}"


@dataclass
class VectorConnection:
    """Outputs ``src_vrs`` of ``src_unit`` -> inputs ``dst_vrs`` of ``dst_unit``, element by
    element (value references; both ranges of the same length)."""

    src_unit: str
    src_vrs: range
    dst_unit: str
    dst_vrs: range
    key: str = ""

    @property
    def label(self) -> str:
        def span(r: range) -> str:
            return f"[vr {r.start}:{r.stop}" + (f":{r.step}]" if r.step != 1 else "]")
        return f"{self.src_unit}{span(self.src_vrs)} -> {self.dst_unit}{span(self.dst_vrs)}"


@dataclass(kw_only=True)
class System:
    """Units (Gauss-Seidel order), connections, recorded outputs and master settings."""

    units: list[Unit]
    connections: list[Connection | VectorConnection]
    record: list[tuple[str, str]] = field(default_factory=list)  # (unit, output variable)
    base_step: float  # H [s]
    algorithm: str = "gauss-seidel"

    def unit(self, name: str) -> Unit:
        for u in self.units:
            if u.name == name:
                return u
        raise KeyError(name)

    def value_reference_pairs(self) -> Iterator[tuple[str, int, str, int]]:
        """Every scalar link ``(src unit, src vr, dst unit, dst vr)``, in connection order."""
        for c in self.connections:
            if isinstance(c, VectorConnection):
                for s, d in zip(c.src_vrs, c.dst_vrs, strict=True):
                    yield c.src_unit, s, c.dst_unit, d
            else:
                src = self.unit(c.src_unit).info.variables[c.src_var].value_reference
                dst = self.unit(c.dst_unit).info.variables[c.dst_var].value_reference
                yield c.src_unit, src, c.dst_unit, dst


def _hint(name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=3)
    return f"did you mean {', '.join(close)}?" if close else \
        f"allowed: {', '.join(sorted(choices)[:40])}"


def _real_by_reference(info: FmuInfo, causality: str) -> dict[int, str]:
    """Value reference -> name of the Real variables of ``causality``."""
    return {v.value_reference: v.name for v in info.variables.values()
            if v.causality == causality and v.type == "Real"}


def _article(word: str) -> str:
    return f"an {word}" if word[:1] in "aeiou" else f"a {word}"


def _check_variable(unit: Unit, var: str, causality: str, what: str) -> None:
    """``unit.var`` exists with ``causality`` (and, if exchanged, is Real)."""
    v = unit.info.variables.get(var)
    if v is None:
        raise SystemDefinitionError(f"{what}: {unit.name} ({unit.info.path.name}) has no variable "
                                    f"{var!r}; " + _hint(var, unit.info.names(causality)))
    if v.causality != causality:
        raise SystemDefinitionError(f"{what}: {unit.name}.{var} is {_article(v.causality)}, "
                                    f"not {_article(causality)}")
    if causality != "parameter" and v.type != "Real":
        raise SystemDefinitionError(f"{what}: {unit.name}.{var} is {v.type}; only Real "
                                    "variables are exchanged")


def _check_units(system: System) -> dict[str, Unit]:
    if not isinstance(system.base_step, (int, float)) or not system.base_step > 0:
        raise SystemDefinitionError(f"base_step must be > 0 s, got {system.base_step!r}")
    if system.algorithm not in ALGORITHMS:
        raise SystemDefinitionError(f"algorithm {system.algorithm!r} is not one of "
                                    f"{', '.join(ALGORITHMS)}")
    units: dict[str, Unit] = {}
    for u in system.units:
        if u.name in units:
            raise SystemDefinitionError(f"unit name {u.name!r} used twice")
        if isinstance(u.rate, bool) or not isinstance(u.rate, int) or u.rate < 1:
            raise SystemDefinitionError(f"unit {u.name}: rate must be an integer >= 1, got "
                                        f"{u.rate!r}")
        for p in u.parameters:
            _check_variable(u, p, "parameter", f"unit {u.name} parameter")
        for i in u.constants:
            _check_variable(u, i, "input", f"unit {u.name} constant input")
        units[u.name] = u
    return units


def check_system(system: System) -> None:
    """Refuse a malformed system (SystemDefinitionError naming the unit and variable): unknown
    or repeated units, bad rates, parameters and constants that are not parameters and inputs,
    connections whose ends do not exist or are not Real output -> Real input, vector ranges of
    different lengths, an input with two sources, recorded names that are not outputs."""
    units = _check_units(system)

    def unit_of(name: str, what: str) -> Unit:
        if name not in units:
            raise SystemDefinitionError(f"{what}: unknown unit {name!r}; "
                                        + _hint(name, list(units)))
        return units[name]

    for c in system.connections:
        what = f"connection {c.label}"
        src, dst = unit_of(c.src_unit, what), unit_of(c.dst_unit, what)
        if isinstance(c, VectorConnection):
            if len(c.src_vrs) != len(c.dst_vrs) or not len(c.src_vrs):
                raise SystemDefinitionError(f"{what}: the ranges hold {len(c.src_vrs)} and "
                                            f"{len(c.dst_vrs)} references; give two non-empty "
                                            "ranges of the same length")
            for unit, vrs, causality in ((src, c.src_vrs, "output"), (dst, c.dst_vrs, "input")):
                known = _real_by_reference(unit.info, causality)
                bad = [vr for vr in vrs if vr not in known]
                if bad:
                    raise SystemDefinitionError(f"{what}: value reference {bad[0]} is not a Real "
                                                f"{causality} of {unit.name} "
                                                f"({unit.info.path.name})")
        else:
            _check_variable(src, c.src_var, "output", what)
            _check_variable(dst, c.dst_var, "input", what)
    inputs = {name: _real_by_reference(u.info, "input") for name, u in units.items()}
    sources: dict[tuple[str, int], str] = {}
    for su, _, du, dv in system.value_reference_pairs():
        name = inputs[du][dv]
        if (du, dv) in sources:
            raise SystemDefinitionError(f"input {du}.{name} has two sources "
                                        f"({sources[(du, dv)]} and {su})")
        if name in units[du].constants:
            raise SystemDefinitionError(f"input {du}.{name} is connected and given a constant; "
                                        "give one of them")
        sources[(du, dv)] = su
    for unit, var in system.record:
        _check_variable(unit_of(unit, f"record {unit}.{var}"), var, "output",
                        f"record {unit}.{var}")
