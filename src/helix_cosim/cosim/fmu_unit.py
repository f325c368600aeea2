"""One FMU instance behind fmpy's low-level FMU2Slave, with preallocated value batches.

Kept deliberately thin (the fmpy pattern): reading the model description, instantiating with a
logger that keeps the FMU's messages (so a Python exception inside an FMU reaches the user),
and batched gets and sets. A :class:`RealBatch` holds the ctypes value-reference and value
arrays of one fixed list of value references (built once by the master), so a call is one
``fmi2GetReal``/``fmi2SetReal`` with no per-call list or ctypes array building (fmpy's
``getReal``/``setReal`` build both every call: ~1 ms per 3072 values).
"""

from __future__ import annotations

import atexit
import re
import shutil
import tempfile
from collections.abc import Sequence
from ctypes import Array, byref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Integer,
    fmi2Real,
    fmi2ValueReference,
)

from helix_cosim.cosim.errors import ScenarioError

_EXTRACTED: dict[str, str] = {}  # extraction folders, removed at exit
#: instance name -> that unit's message list. fmpy's native logger proxy keeps ONE Python
#: logger per process (the last registered), so one dispatcher serves every instance.
_MESSAGES: dict[str, list[str]] = {}
_CALLBACKS: list[Any] = []


def _dispatch_log(_env: Any, instance: bytes, status: int, category: bytes,
                  message: bytes) -> None:
    label = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"][min(status, 5)]
    name = instance.decode("utf-8", "replace") if instance else ""
    text = message.decode("utf-8", "replace") if message else ""
    _MESSAGES.setdefault(name, []).append(f"[{label}] {text}")


def _callbacks() -> Any:
    """The process-wide FMI 2 callback structure with the dispatching logger."""
    if not _CALLBACKS:
        from fmpy.fmi1 import calloc, free
        from fmpy.logging import addLoggerProxy

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_dispatch_log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        _CALLBACKS.append(cb)  # kept alive for the life of the process
    return _CALLBACKS[0]


def _cleanup() -> None:
    for d in _EXTRACTED.values():
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_cleanup)


@dataclass(frozen=True)
class VariableInfo:
    name: str
    value_reference: int
    causality: str
    variability: str
    type: str
    unit: str
    description: str
    start: Any
    #: an Enumeration's items: value -> name (empty for other types)
    items: dict[int, str] = field(default_factory=dict)
    display_unit: str = ""

    def allowed_items(self) -> str:
        """The items as "0 (bem), 1 (coupled)" (for error messages)."""
        return ", ".join(f"{k} ({n})" for k, n in sorted(self.items.items()))


#: FMI types set with fmi2SetInteger (an FMI 2.0 Enumeration is one)
INTEGER_TYPES = ("Integer", "Enumeration")


@dataclass
class FmuInfo:
    """What the orchestrator needs from a modelDescription.xml."""

    path: Path
    model_identifier: str
    model_name: str
    guid: str
    variables: dict[str, VariableInfo]
    log_categories: list[str] = field(default_factory=list)

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.variables.values() if v.causality == causality]


def read_fmu_info(path: Path, source: str, key: str) -> FmuInfo:
    """Read ``path``'s model description; a missing or invalid FMU is a ScenarioError."""
    path = Path(path)
    if not path.is_file():
        here = sorted(p.name for p in path.parent.glob("*.fmu")) if path.parent.is_dir() else []
        hint = (f"FMUs in {path.parent}: {', '.join(here)}" if here
                else f"no FMUs in {path.parent}; build them with `make fmus`")
        layout = re.fullmatch(r"HelixFlow(\d+)T\.fmu", path.name)
        if layout:  # a flow FMU holds a fixed number of turbines; any size can be built
            hint += (f"; build this layout's with `helix-cosim build-fmus -o {path.parent} "
                     f"--turbines {layout.group(1)}`")
        raise ScenarioError(source, key, f"FMU {str(path)!r} does not exist ({hint})")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:
        raise ScenarioError(source, key, f"{str(path)!r} is not a valid FMU: {exc}") from exc
    if md.coSimulation is None:
        raise ScenarioError(source, key, f"{str(path)!r} has no co-simulation interface")
    variables = {}
    for v in md.modelVariables:
        items = ({int(i.value): i.name for i in v.declaredType.items}
                 if v.type == "Enumeration" and v.declaredType is not None else {})
        variables[v.name] = VariableInfo(
            name=v.name, value_reference=v.valueReference, causality=v.causality,
            variability=v.variability, type=v.type,
            unit=(v.unit or (v.declaredType.unit if v.declaredType is not None else "") or ""),
            description=v.description or "", start=v.start, items=items,
            display_unit=v.displayUnit or "",
        )
    return FmuInfo(path=path, model_identifier=md.coSimulation.modelIdentifier,
                   model_name=md.modelName, guid=md.guid, variables=variables,
                   log_categories=[c.name for c in md.logCategories])


def _extracted_dir(path: Path) -> str:
    key = str(Path(path).resolve())
    if key not in _EXTRACTED:
        _EXTRACTED[key] = extract(key, unzipdir=tempfile.mkdtemp(prefix="helix_fmu_"))
    return _EXTRACTED[key]


class RealBatch:
    """The arguments of ``fmi2GetReal``/``fmi2SetReal`` for one fixed list of value
    references: ctypes arrays of the references and of the values, and ``values``, a numpy
    view of the latter (what a get fills and a set sends)."""

    def __init__(self, vrs: Sequence[int], c_values: Array | None = None) -> None:
        """``c_values``: an existing ctypes double array of len(vrs) to use as the value
        buffer (shared memory, e.g. a :meth:`prefix` of another batch)."""
        self.vrs = [int(vr) for vr in vrs]
        self.n = len(self.vrs)
        self.c_vrs = (fmi2ValueReference * self.n)(*self.vrs)
        self.c_values = (fmi2Real * self.n)() if c_values is None else c_values
        self.values = (np.ctypeslib.as_array(self.c_values) if self.n
                       else np.empty(0))

    def prefix(self, n: int) -> Array:
        """A ctypes double array over the first ``n`` values of this batch (same memory)."""
        return (fmi2Real * n).from_buffer(self.c_values)


class FmuUnit:
    """A live FMU instance. ``messages`` collects what the FMU logged."""

    def __init__(self, name: str, info: FmuInfo) -> None:
        self.name = name
        self.info = info
        self.messages: list[str] = []
        #: set when an FMI call failed: such an instance is dead and must not be called
        #: again (terminate/free on a failed pythonfmu instance crashes the process)
        self.failed = False
        self._slave: FMU2Slave | None = None

    def instantiate(self, start_time: float, stop_time: float) -> None:
        _MESSAGES[self.name] = self.messages
        cb = _callbacks()
        unzip_dir = _extracted_dir(self.info.path)
        self._slave = FMU2Slave(
            guid=self.info.guid, unzipDirectory=unzip_dir,
            modelIdentifier=self.info.model_identifier, instanceName=self.name,
        )
        self._slave.instantiate(callbacks=cb, loggingOn=True)
        # pythonfmu forwards messages (the text of a Python exception included) only for the
        # categories switched on here
        self._slave.setDebugLogging(True, self.info.log_categories)
        self._slave.setupExperiment(startTime=start_time, stopTime=stop_time)

    @property
    def slave(self) -> FMU2Slave:
        if self._slave is None:
            raise RuntimeError(f"unit {self.name} is not instantiated")
        return self._slave

    def vrs(self, names: list[str]) -> list[int]:
        return [self.info.variables[n].value_reference for n in names]

    def set_batch(self, batch: RealBatch) -> None:
        """Set the batch's variables to its ``values`` (one fmi2SetReal; none if empty)."""
        if batch.n:
            slave = self.slave
            slave.fmi2SetReal(slave.component, batch.c_vrs, batch.n, batch.c_values)

    def get_batch(self, batch: RealBatch) -> np.ndarray:
        """Read the batch's variables into its ``values`` and return that view (one
        fmi2GetReal; none if empty). The view is overwritten by the next get."""
        if batch.n:
            slave = self.slave
            slave.fmi2GetReal(slave.component, batch.c_vrs, batch.n, batch.c_values)
        return batch.values

    def set_reals(self, vrs: list[int], values: np.ndarray | list[float]) -> None:
        """Set the Real variables ``vrs`` to ``values`` (one fmi2SetReal; a one-off call:
        repeated exchanges keep a :class:`RealBatch`)."""
        batch = RealBatch(vrs)
        batch.values[:] = np.asarray(values, dtype=float)
        self.set_batch(batch)

    def set_start_values(self, names: list[str], values: list[float]) -> None:
        """Set parameters and constant inputs by name, each through the setter of its FMI
        type: Reals in one fmi2SetReal, Integers and Enumerations in one fmi2SetInteger (the
        wiring has checked that their values are whole numbers)."""
        reals = [(n, v) for n, v in zip(names, values, strict=True)
                 if self.info.variables[n].type not in INTEGER_TYPES]
        integers = [(n, v) for n, v in zip(names, values, strict=True)
                    if self.info.variables[n].type in INTEGER_TYPES]
        if reals:
            self.set_reals(self.vrs([n for n, _ in reals]), [v for _, v in reals])
        if integers:
            vrs = self.vrs([n for n, _ in integers])
            c_vrs = (fmi2ValueReference * len(vrs))(*vrs)
            c_values = (fmi2Integer * len(vrs))(*(int(round(v)) for _, v in integers))
            slave = self.slave
            slave.fmi2SetInteger(slave.component, c_vrs, len(vrs), c_values)

    def get_reals(self, vrs: list[int]) -> np.ndarray:
        """The Real variables ``vrs`` (a new float64 array; one fmi2GetReal)."""
        return self.get_batch(RealBatch(vrs)).copy()

    def last_error(self) -> str:
        """The FMU's latest error messages (what an exception in Python said)."""
        errs = [m for m in self.messages if m.startswith(("[ERROR]", "[FATAL]"))]
        return "\n".join(errs[-2:]) if errs else "(the FMU logged no message)"

    def free(self) -> None:
        """Terminate (if healthy) and free the instance; the library stays loaded (pythonfmu's
        bridge keeps a thread and the interpreter state for the process). A failed pythonfmu
        instance is only dropped: calling it again after a fatal error crashes the process."""
        if self._slave is not None and not self.failed:
            try:
                self._slave.terminate()
                self._slave.fmi2FreeInstance(self._slave.component)
            except Exception:  # noqa: BLE001 - an instance may refuse terminate
                pass
        self._slave = None
