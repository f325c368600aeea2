"""Thin base class shared by every helix-cosim FMU adapter (pythonfmu, FMI 2.0 co-simulation).

The adapters only translate between FMI variables and the physics objects of
``helix_cosim.turbine``, ``helix_cosim.control`` and ``helix_cosim.flow``. This base class does
the FMI bookkeeping once:

* variables are declared as :class:`VariableSpec` rows (name, causality, unit, description,
  start) and stored in one dict, so the unit post-processor of ``fmi.build`` can read them;
* in initialisation mode every ``getReal`` sees outputs consistent with the parameters and
  inputs set so far (any master's initial-value propagation works, ours and libcosim's);
* the FMI 2.0 co-simulation state machine is enforced (:class:`Phase`), and every call is
  checked before it acts: value references and types, finite values, step size in
  (0, :attr:`HelixFmuBase.max_step_size`], the communication point equal to the FMU's time.
  A refused call or an exception in the physics is logged (``logStatusError``, with the
  reason) and returns an error status; after a failure in the physics the instance only
  answers getters, ``fmi2SetFMUstate``, ``fmi2Reset`` and ``fmi2FreeInstance``;
* FMU state save/restore is exact (a deep copy in memory); serialised states are data only
  (``fmi/fmu_state.py``), never pickle;
* large vectors (the actuator-point velocities and forces, ``VariableSpec.block``) live in one
  float64 array indexed by value reference, and a ``getReal``/``setReal`` of block variables
  moves them as numpy slices (:meth:`HelixFmuBase._batch_index`) instead of one Python
  getter/setter call per value reference (pythonfmu's ``Fmi2Slave.get_real``); every other
  variable keeps its Python value in a name-keyed dict.

**pythonfmu 0.7's wrapper and Python exceptions.** Its C++ side turns every exception raised
into a Python method it calls into ``fmi2Fatal`` (there is no way to return ``fmi2Error``) and,
in ``handle_py_exception``, releases one reference each to the FMU class, the instance and
its log queue (``cleanPyObject``) without forgetting them; ``fmi2FreeInstance`` releases them
again. Unguarded, the instance is freed by the first exception: the next call uses freed
memory (the reported segfaults) and the free corrupts the heap. :func:`_fmi_refusal` therefore
takes one extra reference to each of the three objects before an exception leaves a method
(:func:`_wrapper_keep_alive`), so the instance stays valid after ``fmi2Fatal``; the price is a
small leak per refused call. State handles given to the master are kept alive the same way,
so a freed (even doubly freed) state is recognised and refused instead of read from freed
memory.
"""

from __future__ import annotations

import copy
import ctypes
import json
import math
import sys
import traceback
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from functools import wraps
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pythonfmu import (
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Slave,
    Fmi2Variability,
    Integer,
    Real,
    String,
)
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from helix_cosim import __version__
from helix_cosim.fmi import fmu_state
from helix_cosim.fmi.native import guard_library_exit

CAUSALITIES = ("parameter", "input", "output", "local")

#: Extra references to the globals of every module that defines an FMU class. pythonfmu 0.7's
#: native loader (findClass in its PySlaveInstance) re-executes the adapter module in that
#: module's globals and then releases one reference to the globals dict that it never owned
#: (PyModule_GetDict returns a borrowed reference). With the master in the same interpreter
#: the dict is freed after a few instantiations: the module turns into ``<module '?'>``,
#: later instantiations fail ("module has no attribute <Model>") or the process crashes.
#: Every execution of a class statement below adds one reference here, so each
#: instantiation brings the reference it takes away.
_PYTHONFMU_GLOBALS_GUARD: list[dict] = []

_py_incref = ctypes.pythonapi.Py_IncRef
_py_incref.argtypes = [ctypes.py_object]
_py_incref.restype = None

#: every live adapter instance (weakly), for refusals in the class-level state functions
_LIVE: weakref.WeakSet = weakref.WeakSet()


#: (log queue, message) of class-level refusals logged to instances that were not the caller
_STRAY_MESSAGES: list[tuple[list, Any]] = []


def _purge_stray_messages() -> None:
    """Remove class-level refusal messages that the calling instance did not deliver: the
    wrapper flushed the caller's queue right after the refusal, the others still hold them."""
    for queue, msg in _STRAY_MESSAGES:
        if msg in queue:
            queue.remove(msg)
    _STRAY_MESSAGES.clear()


def _wrapper_keep_alive(*objects: object) -> None:
    """Take one reference to each object that is never given back: it stands for the one the
    pythonfmu wrapper releases when the exception now being raised reaches it."""
    for obj in objects:
        _py_incref(obj)


class FmiCallRefused(RuntimeError):
    """An FMI call this instance does not carry out; the message says why."""


class Phase(Enum):
    """FMI 2.0 co-simulation states of an instance."""

    INSTANTIATED = "instantiated"
    INITIALIZATION = "initialization mode"
    STEP_COMPLETE = "initialized"
    TERMINATED = "terminated"
    FAILED = "failed"


#: kinds of variable an adapter declares and the FMI 2.0 type each is declared as
KINDS = {"real": "Real", "integer": "Integer", "enumeration": "Enumeration", "string": "String"}


@dataclass(frozen=True)
class VariableSpec:
    """One FMI variable of an adapter.

    ``unit`` is an SI unit string ("rad", "rad/s", "N.m", "W", "N", "m/s", "s", "Hz", "1").
    Parameters are ``fixed`` (structural, e.g. inflow mode) or ``tunable``; causality
    ``local`` declares a constant fixed by the build (variability ``constant``: readable,
    never set, e.g. the actuator-grid size).

    ``kind``: "real", "integer" (an FMI Integer: a non-integer value cannot be set),
    "enumeration" (an FMI Enumeration of :attr:`items`, set through ``fmi2SetInteger``; the
    item values are 0, 1, ... in the order given) or "string" (parameters only, e.g. an
    output folder). Outputs are ``initial="calculated"``: the FMU computes them at
    initialisation from its parameters and inputs. ``initial_depends`` names the variables
    an output's initial value depends on (None: every input and parameter); ``display_unit``
    is a unit to show the value in (``deg`` for rad, ``rpm`` for rad/s).
    """

    name: str
    causality: str
    unit: str
    description: str
    start: float | int | str = 0.0
    tunable: bool = False
    kind: str = "real"
    #: name of the value block holding it ("": a scalar): a block's variables are declared
    #: one after the other (consecutive value references) and live in one float64 array
    block: str = ""
    #: enumeration only: the declared type's name (FMI TypeDefinitions) and its items as
    #: (name, description) pairs; item k has the value k
    type_name: str = ""
    items: tuple[tuple[str, str], ...] = ()
    display_unit: str = ""
    initial_depends: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"variable {self.name!r}: kind {self.kind!r} not in "
                             f"{tuple(KINDS)}")
        if self.block and (self.kind != "real" or self.causality == "parameter"):
            raise ValueError(f"variable {self.name!r}: only Real inputs and outputs may be in "
                             "a block")
        if self.kind == "string" and self.causality != "parameter":
            raise ValueError(f"variable {self.name!r}: only parameters may be strings")
        if self.causality not in CAUSALITIES:
            raise ValueError(
                f"variable {self.name!r}: causality {self.causality!r} not in {CAUSALITIES}"
            )
        if self.kind == "enumeration":
            if not (self.type_name and self.items):
                raise ValueError(f"variable {self.name!r}: an enumeration needs type_name "
                                 "and items")
            if self.start not in range(len(self.items)):
                raise ValueError(f"variable {self.name!r}: start {self.start!r} is not an item "
                                 f"value (0..{len(self.items) - 1})")
        elif self.items or self.type_name:
            raise ValueError(f"variable {self.name!r}: items and type_name are for "
                             "enumerations")
        if self.kind in ("integer", "enumeration") and (
                isinstance(self.start, bool) or not isinstance(self.start, int)):
            raise ValueError(f"variable {self.name!r}: start {self.start!r} of an {self.kind} "
                             "must be an int")
        if self.causality == "local" and self.kind == "string":
            raise ValueError(f"variable {self.name!r}: constants are numbers")
        if self.initial_depends is not None and self.causality != "output":
            raise ValueError(f"variable {self.name!r}: initial_depends is for outputs")

    @property
    def fmi_type(self) -> str:
        """The FMI 2.0 type element: Real, Integer, Enumeration or String."""
        return KINDS[self.kind]

    def allowed_values(self) -> str:
        """An enumeration's items as "0 (bem), 1 (coupled)" (for error messages)."""
        return ", ".join(f"{k} ({n})" for k, (n, _) in enumerate(self.items))


def _make_variable(spec: VariableSpec, values: dict[str, Any]) -> Real | String | Integer:
    """Create the pythonfmu variable for ``spec``, backed by ``values[spec.name]``."""
    name = spec.name

    def getter() -> Any:
        return values[name]

    if spec.kind == "string":
        def set_string(value: str) -> None:
            values[name] = str(value)

        return String(name, causality=Fmi2Causality.parameter,
                      variability=Fmi2Variability.fixed, description=spec.description,
                      getter=getter, setter=set_string)

    if spec.kind in ("integer", "enumeration"):
        def set_integer(value: int) -> None:
            values[name] = int(value)

        return _integer_variable(spec, getter, set_integer)

    def setter(value: float) -> None:
        values[name] = float(value)

    return _real_variable(spec, getter, setter)


def _integer_variable(spec: VariableSpec, getter: Callable[[], Any],
                      setter: Callable[[int], None]) -> Integer:
    """The pythonfmu Integer of an integer or enumeration parameter or constant (an
    enumeration is an Integer for pythonfmu: ``fmi.build`` rewrites its XML element)."""
    if spec.causality == "local":
        return Integer(spec.name, causality=Fmi2Causality.local,
                       variability=Fmi2Variability.constant, initial=Fmi2Initial.exact,
                       description=spec.description, getter=getter)
    if spec.causality != "parameter":
        raise ValueError(f"variable {spec.name!r}: integer and enumeration variables are "
                         "parameters or constants")
    variability = Fmi2Variability.tunable if spec.tunable else Fmi2Variability.fixed
    return Integer(spec.name, causality=Fmi2Causality.parameter, variability=variability,
                   description=spec.description, getter=getter, setter=setter)


def _make_block_variable(spec: VariableSpec, store: np.ndarray, vr: int) -> Real:
    """Create the pythonfmu variable of a block member, backed by ``store[vr]`` (what the
    per-variable path uses: start values at build time, short or mixed reference lists)."""

    def getter() -> float:
        return float(store[vr])

    def setter(value: float) -> None:
        store[vr] = float(value)

    return _real_variable(spec, getter, setter)


def _real_variable(spec: VariableSpec, getter: Callable[[], Any],
                   setter: Callable[[float], None]) -> Real:
    """The pythonfmu Real of ``spec`` with its causality, variability and initial."""
    name = spec.name
    if spec.causality == "parameter":
        variability = Fmi2Variability.tunable if spec.tunable else Fmi2Variability.fixed
        return Real(
            name,
            causality=Fmi2Causality.parameter,
            variability=variability,
            description=spec.description,
            getter=getter,
            setter=setter,
        )
    if spec.causality == "input":
        return Real(
            name,
            causality=Fmi2Causality.input,
            variability=Fmi2Variability.continuous,
            description=spec.description,
            getter=getter,
            setter=setter,
        )
    if spec.causality == "local":
        raise ValueError(f"variable {name!r}: constants are integers")
    # computed at initialisation: fmi.build lists every output in ModelStructure's
    # InitialUnknowns (pythonfmu 0.7 writes no InitialUnknowns)
    return Real(
        name,
        causality=Fmi2Causality.output,
        variability=Fmi2Variability.continuous,
        initial=Fmi2Initial.calculated,
        description=spec.description,
        getter=getter,
    )


@dataclass(frozen=True)
class BlockLayout:
    """Where the block variables of an FMU class sit: value references are the positions in
    ``variable_specs()`` (pythonfmu numbers registered variables 0, 1, ...)."""

    n_vars: int
    names: tuple[str, ...]  # every block variable, in value-reference order
    vrs: tuple[int, ...]  # their value references
    blocks: dict[str, slice]  # block name -> its range of value references
    inputs: tuple[int, ...]  # value references of the block inputs (settable)


def block_layout(specs: list[VariableSpec]) -> BlockLayout:
    """The block layout of ``specs``; a block whose variables are not declared one after the
    other is refused (its values must be one slice of the store)."""
    members: dict[str, list[int]] = {}
    for vr, spec in enumerate(specs):
        if spec.block:
            members.setdefault(spec.block, []).append(vr)
    blocks = {}
    for block, vrs in members.items():
        if vrs != list(range(vrs[0], vrs[0] + len(vrs))):
            raise ValueError(f"block {block!r}: its variables are not declared consecutively")
        blocks[block] = slice(vrs[0], vrs[0] + len(vrs))
    in_block = [(vr, s) for vr, s in enumerate(specs) if s.block]
    return BlockLayout(
        n_vars=len(specs), names=tuple(s.name for _, s in in_block),
        vrs=tuple(vr for vr, _ in in_block), blocks=blocks,
        inputs=tuple(vr for vr, s in in_block if s.causality == "input"))


#: shortest reference list served as a numpy batch; shorter ones take the per-variable path
#: (as fast for a few values, and it keeps the exact per-variable checks and messages)
MIN_BATCH = 8


def _fmi_call(name: str) -> Callable:
    """Decorator for a method the wrapper calls: any exception becomes a logged, guarded
    refusal (:meth:`HelixFmuBase._refusal`)."""
    def decorate(method: Callable) -> Callable:
        @wraps(method)
        def call(self: HelixFmuBase, *args: Any) -> Any:
            if _STRAY_MESSAGES:
                _purge_stray_messages()
            try:
                return method(self, *args)
            except Exception as exc:  # noqa: BLE001 - every failure must be reported
                raise self._refusal(name, exc) from None
        return call
    return decorate


# -- FMU state handles ------------------------------------------------------------------------
#: references taken (and never given back) on every state handle: one for the master's
#: fmi2FreeFMUstate, one spare for a second free of the same state
_HANDLE_KEEP = 2


class _StateHandle:
    """What ``fmi2GetFMUstate`` hands out: the saved state (``payload``) of one FMU class.
    Handles are never freed (:data:`_HANDLE_KEEP`); once the master has freed one its payload is
    dropped and it is refused."""

    __slots__ = ("model", "payload", "blob", "released", "__weakref__")

    def __init__(self, model: str, payload: dict[str, Any] | None,
                 blob: bytes | None = None) -> None:
        self.model = model
        self.payload = payload
        self.blob = blob
        self.released = False


_OPEN_HANDLES: list[weakref.ref] = []
_RELEASED_REFCOUNT: list[int] = []  # calibrated once: refcount seen in a check when released
_SWEEP_PROBE: list[weakref.ref] = []  # a handle nobody holds, kept like the real ones


def _keep_handle(handle: _StateHandle) -> _StateHandle:
    for _ in range(_HANDLE_KEEP):
        _py_incref(handle)
    _OPEN_HANDLES.append(weakref.ref(handle))
    return handle


class _Probe:
    """Measures an argument's reference count with the same shape of call as the wrapper's
    calls of the state functions (a bound method, one positional argument from a tuple)."""

    def count(self, state: object) -> int:
        return sys.getrefcount(state)


def _released_refcount() -> int:
    """The reference count a state function sees for a handle the master no longer holds:
    measured on a probe handle kept exactly like real ones, through the same call path."""
    if not _RELEASED_REFCOUNT:
        probe = _StateHandle("probe", None)
        for _ in range(_HANDLE_KEEP):
            _py_incref(probe)
        args = (probe,)
        del probe
        _RELEASED_REFCOUNT.append(_Probe().count(*args))
    return _RELEASED_REFCOUNT[0]


def _open_refcount(ref: weakref.ref) -> int:
    handle = ref()
    return sys.getrefcount(handle)


def _sweep_released_handles() -> None:
    """Drop the payload of every handle the master has freed (memory of old states)."""
    if not _OPEN_HANDLES:
        return
    if not _SWEEP_PROBE:
        probe = _StateHandle("probe", None)
        for _ in range(_HANDLE_KEEP):
            _py_incref(probe)
        _SWEEP_PROBE.append(weakref.ref(probe))
        del probe
    released = _open_refcount(_SWEEP_PROBE[0])
    for ref in list(_OPEN_HANDLES):
        if _open_refcount(ref) <= released:
            _release(ref())
            _OPEN_HANDLES.remove(ref)


def _release(handle: _StateHandle | None) -> None:
    if handle is not None:
        handle.payload = None
        handle.blob = None
        handle.released = True


class HelixFmuBase(Fmi2Slave):
    """Common FMI behaviour; subclasses implement the hooks below.

    Hooks:
      * :meth:`variable_specs` -> list of :class:`VariableSpec` (class method, cheap);
      * :meth:`_initialize` builds the physics object from the current parameters and inputs
        and writes the initial outputs;
      * :meth:`_step` advances from ``t`` to ``t + h`` and writes the outputs;
      * :meth:`_terminate` releases resources (files) at ``fmi2Terminate``;
      * :attr:`fmu_description` one-line text for modelDescription.xml;
      * :attr:`max_step_size` the longest communication step one ``doStep`` accepts [s]
        (bounds the work of one call; a master splits longer intervals).
    """

    author = "helix-cosim developers"
    license = "MIT"
    version = __version__
    fmu_description: ClassVar[str] = "helix-cosim unit"
    #: default experiment (start, stop, step) [s], shown by ``fmpy info`` and used by
    #: ``fmpy simulate``
    default_experiment_times: ClassVar[tuple[float, float, float]] = (0.0, 100.0, 0.1)
    #: longest step one doStep carries out [s]; longer steps are refused
    max_step_size: ClassVar[float] = 10.0

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        module = sys.modules.get(cls.__module__)
        if module is not None:
            _PYTHONFMU_GLOBALS_GUARD.append(module.__dict__)

    @classmethod
    def variable_specs(cls) -> list[VariableSpec]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.description = self.fmu_description
        start, stop, step = self.default_experiment_times
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop,
                                                    step_size=step)
        self._values: dict[str, Any] = {}  # scalar variables: name -> Python float or str
        self._phase = Phase.INSTANTIATED
        self._failure = ""
        self._dirty = True
        self._model: Any = None
        self._start_time: float | None = None
        self._time: float | None = None
        self._register(self.variable_specs())
        self._apply_build_parameters(kwargs.get("resources"))
        guard_library_exit(kwargs.get("resources"), type(self).__name__)
        _LIVE.add(self)

    def _register(self, specs: list[VariableSpec]) -> None:
        """Register the variables: scalars in the name dict, block members in the store."""
        layout = block_layout(specs)
        n = layout.n_vars
        self._layout = layout
        #: one float64 slot per value reference; the block members' values live here
        self._store = np.zeros(n)
        self._block_vr = dict(zip(layout.names, layout.vrs, strict=True))
        #: value references a batched get / set may serve (block members / block inputs)
        self._batch_get = np.zeros(n, dtype=bool)
        self._batch_get[list(layout.vrs)] = True
        self._batch_set = np.zeros(n, dtype=bool)
        self._batch_set[list(layout.inputs)] = True
        seen: set[str] = set()
        for vr, spec in enumerate(specs):
            if spec.name in seen:
                raise ValueError(f"{type(self).__name__}: variable {spec.name!r} declared twice")
            seen.add(spec.name)
            if spec.block:
                self._store[vr] = float(spec.start)
                var = _make_block_variable(spec, self._store, vr)
            else:
                self._values[spec.name] = _typed(spec, spec.start)
                var = _make_variable(spec, self._values)
            self.register_variable(var, nested=False)
            if var.value_reference != vr:  # the store is indexed by value reference
                raise RuntimeError(f"{spec.name}: value reference {var.value_reference}, "
                                   f"expected {vr}")

    def _apply_build_parameters(self, resources: str | None) -> None:
        """Start values tuned at build time (``resources/<Model>.parameters.json``)."""
        if not resources:
            return
        path = Path(resources) / f"{type(self).__name__}.parameters.json"
        if path.is_file():
            specs = {s.name: s for s in self.variable_specs()}
            for name, value in json.loads(path.read_text()).items():
                if name in self._values:
                    self._values[name] = _typed(specs[name], value)

    # -- hooks -------------------------------------------------------------------------------
    def _initialize(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _step(self, t: float, h: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _terminate(self) -> None:
        """Release resources at fmi2Terminate (default: nothing)."""

    # -- helpers for subclasses --------------------------------------------------------------
    def value(self, name: str) -> Any:
        """Current value of variable ``name`` (float, or str for string parameters)."""
        try:
            return self._values[name]
        except KeyError:
            return float(self._store[self._block_vr[name]])

    def block(self, name: str) -> np.ndarray:
        """The values of block ``name`` in value-reference order: a writable view of the
        store (what ``getReal`` reads and ``setReal`` writes), valid for the instance's life."""
        return self._store[self._layout.blocks[name]]

    def _assign_values(self, values: dict[str, Any]) -> None:
        """Set variables by name (a saved state): scalars into the dict, block members into
        the store."""
        store, block_vr = self._store, self._block_vr
        for name, val in values.items():
            vr = block_vr.get(name)
            if vr is None:
                self._values[name] = val
            else:
                store[vr] = val

    def write_outputs(self, outputs: dict[str, float]) -> None:
        """Copy the physics object's outputs into the FMI variables of the same names."""
        values = self._values
        for name, val in outputs.items():
            if name in values:
                values[name] = float(val)

    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None,
            debug: bool | None = None) -> None:
        """Queue a message for the master's logger. FMI messages are printf formats (fmpy's
        proxy formats them), so every ``%`` is doubled."""
        super().log(msg.replace("%", "%%"), status=status, category=category, debug=debug)

    # -- refusals and failures ---------------------------------------------------------------
    def _label(self) -> str:
        return f"{type(self).__name__} '{self.instance_name}'"

    def _refusal(self, call: str, exc: Exception) -> FmiCallRefused:
        """Log why ``call`` failed and make the instance survive the wrapper's clean-up; the
        exception to raise. An exception from the physics (not a refused argument) also puts
        the instance into :attr:`Phase.FAILED`."""
        if isinstance(exc, FmiCallRefused):
            reason = str(exc).removeprefix(f"{call}: ")
            detail = ""
        else:
            reason = f"{type(exc).__name__}: {exc}"
            detail = "\n" + traceback.format_exc()
            self._fail(f"{call}: {reason}")
        self.log(f"{self._label()}: {call} refused: {reason}{detail}", status=Fmi2Status.error)
        _wrapper_keep_alive(self, type(self), self.log_queue)
        return FmiCallRefused(f"{self._label()}: {call}: {reason}")

    def _fail(self, reason: str) -> None:
        """Enter :attr:`Phase.FAILED` (the physics may be inconsistent now)."""
        if self._phase is not Phase.FAILED:
            self._phase = Phase.FAILED
            self._failure = reason

    def _require(self, call: str, *phases: Phase) -> None:
        """Refuse ``call`` unless the instance is in one of ``phases``."""
        if self._phase in phases:
            return
        if self._phase is Phase.FAILED:
            raise FmiCallRefused(f"{call} after a failure ({self._failure}); only getters, "
                                 "fmi2SetFMUstate, fmi2Reset and fmi2FreeInstance are allowed")
        hint = {Phase.INSTANTIATED: "before initialisation (call fmi2EnterInitializationMode "
                                    "and fmi2ExitInitializationMode first)",
                Phase.INITIALIZATION: "in initialization mode (call "
                                      "fmi2ExitInitializationMode first)",
                Phase.STEP_COMPLETE: "after initialisation",
                Phase.TERMINATED: "after fmi2Terminate"}[self._phase]
        raise FmiCallRefused(f"{call} is not allowed {hint}")

    def _run_physics(self, fn: Callable, *args: Any) -> None:
        """Run a physics hook; an exception marks the instance failed (and is re-raised)."""
        try:
            fn(*args)
        except Exception as exc:
            self._fail(f"{type(exc).__name__}: {exc}")
            raise

    def _check_refs(self, call: str, vrs: list[int], kind: type) -> None:
        """Every value reference exists and is of the pythonfmu variable ``kind``."""
        n = len(self.vars)
        for vr in vrs:
            var = self.vars.get(vr) if isinstance(vr, int) else None
            if var is None:
                raise FmiCallRefused(f"{call}: value reference {vr} does not exist "
                                     f"(this FMU has 0..{n - 1})")
            if not isinstance(var, kind):
                raise FmiCallRefused(f"{call}: value reference {vr} ({var.name}) is not a "
                                     f"{kind.__name__} variable")

    # -- FMI life cycle ----------------------------------------------------------------------
    @_fmi_call("fmi2SetupExperiment")
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._require("fmi2SetupExperiment", Phase.INSTANTIATED)
        if not math.isfinite(start_time):
            raise FmiCallRefused(f"fmi2SetupExperiment: start time {start_time} is not finite")
        if stop_time is not None and not stop_time >= start_time:
            raise FmiCallRefused(f"fmi2SetupExperiment: stop time {stop_time} is before the "
                                 f"start time {start_time}")
        self._start_time = float(start_time)

    @_fmi_call("fmi2EnterInitializationMode")
    def enter_initialization_mode(self) -> None:
        self._require("fmi2EnterInitializationMode", Phase.INSTANTIATED)
        self._phase = Phase.INITIALIZATION
        self._dirty = True

    @_fmi_call("fmi2ExitInitializationMode")
    def exit_initialization_mode(self) -> None:
        self._require("fmi2ExitInitializationMode", Phase.INITIALIZATION)
        self._run_physics(self._initialize)
        self._phase = Phase.STEP_COMPLETE
        self._dirty = False
        self._time = self._start_time

    @_fmi_call("fmi2DoStep")
    def do_step(self, current_time: float, step_size: float) -> bool:
        self._require("fmi2DoStep", Phase.STEP_COMPLETE)
        self._check_step(current_time, step_size)
        self._run_physics(self._step, current_time, step_size)
        self._time = current_time + step_size
        return True

    def _check_step(self, t: float, h: float) -> None:
        """Refuse a non-finite, non-positive or too long step, and a communication point that
        is not the FMU's current time (going backwards or skipping an interval)."""
        if not (math.isfinite(t) and math.isfinite(h)):
            raise FmiCallRefused(f"fmi2DoStep: current time {t} and step size {h} must be "
                                 "finite")
        if h <= 0.0:
            raise FmiCallRefused(f"fmi2DoStep: step size {h} s must be > 0")
        if h > self.max_step_size:
            raise FmiCallRefused(
                f"fmi2DoStep: step size {h:g} s exceeds this FMU's limit of "
                f"{self.max_step_size:g} s per doStep (max_step_size; split the step)")
        now = self._time
        if now is not None and abs(t - now) > 1e-9 * max(1.0, abs(now), h):
            what = "goes backwards" if t < now else "skips an interval"
            raise FmiCallRefused(f"fmi2DoStep: communication point t = {t!r} s {what}: the "
                                 f"FMU is at t = {now!r} s")

    @_fmi_call("fmi2Terminate")
    def terminate(self) -> None:
        if self._phase is Phase.TERMINATED:
            return
        if self._phase is Phase.FAILED:
            try:  # best effort: flush what can be flushed, the instance stays failed
                self._terminate()
            except Exception as exc:  # noqa: BLE001
                self.log(f"{self._label()}: fmi2Terminate after a failure: {exc}",
                         status=Fmi2Status.warning)
            return
        self._run_physics(self._terminate)
        self._phase = Phase.TERMINATED

    # -- getters and setters -----------------------------------------------------------------
    @_fmi_call("fmi2GetReal")
    def get_real(self, vrs: list[int]) -> list[float]:
        index = self._batch_index(vrs, self._batch_get, ordered=False)
        if index is None:
            self._check_refs("fmi2GetReal", vrs, Real)
        if self._phase is Phase.INITIALIZATION and self._dirty:
            self._run_physics(self._initialize)
            self._dirty = False
        if index is None:
            return super().get_real(vrs)
        return self._store[index].tolist()  # the wrapper reads a list of Python floats

    @_fmi_call("fmi2SetReal")
    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._require("fmi2SetReal", Phase.INSTANTIATED, Phase.INITIALIZATION,
                      Phase.STEP_COMPLETE)
        index = self._batch_index(vrs, self._batch_set, ordered=True)
        if index is not None and _finite_numbers(values, len(vrs)):
            self._store[index] = np.fromiter(values, float, len(vrs))
        else:
            self._set_per_variable(vrs, values)
        if self._phase is Phase.INITIALIZATION:
            self._dirty = True

    def _set_per_variable(self, vrs: list[int], values: list[float]) -> None:
        """pythonfmu's setReal, one setter per value, after checking every reference and
        value (the first offending one is named)."""
        self._check_settable("fmi2SetReal", vrs, Real)
        for vr, value in zip(vrs, values, strict=True):
            if not (isinstance(value, float | int) and math.isfinite(value)):
                raise FmiCallRefused(f"fmi2SetReal: {self.vars[vr].name} = {value!r} is not a "
                                     "finite number")
        super().set_real(vrs, values)

    def _batch_index(self, vrs: list[int], allowed: np.ndarray,
                     ordered: bool) -> slice | np.ndarray | None:
        """Where the values of ``vrs`` sit in the store, when every reference is one that
        ``allowed`` (bool per value reference) marks: a slice for an ascending run of
        consecutive references (the master's batches), else an index array (for ``ordered``
        only a strictly ascending one: a repeated reference must be set in list order).
        None: the per-variable path serves the call (a short list, one with a scalar, a
        refused or non-int reference, whose message that path writes)."""
        try:
            n = len(vrs)
            if n < MIN_BATCH:
                return None
            # a float or string element makes the sum a float or raises: only Python ints
            # (what the wrapper passes) take this path
            if type(sum(vrs)) is not int:
                return None
            index = np.fromiter(vrs, np.intp, n)
        except (TypeError, ValueError, OverflowError):
            return None
        first, last = int(index[0]), int(index[-1])
        step = np.diff(index)
        if last - first == n - 1 and first >= 0 and last < allowed.size and (step == 1).all():
            run = slice(first, last + 1)
            return run if allowed[run].all() else None
        if ordered and not (step > 0).all():
            return None
        if index.min() < 0 or index.max() >= allowed.size or not allowed[index].all():
            return None
        return index

    def _check_settable(self, call: str, vrs: list[int], kind: type) -> None:
        self._check_refs(call, vrs, kind)
        for vr in vrs:
            var = self.vars[vr]
            if var.setter is None:
                what = ("a constant fixed by the build" if var.causality == Fmi2Causality.local
                        else "an output")
                raise FmiCallRefused(f"{call}: {var.name} is {what} and cannot be set")

    @_fmi_call("fmi2GetString")
    def get_string(self, vrs: list[int]) -> list[str]:
        self._check_refs("fmi2GetString", vrs, String)
        return super().get_string(vrs)

    @_fmi_call("fmi2SetString")
    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._require("fmi2SetString", Phase.INSTANTIATED, Phase.INITIALIZATION,
                      Phase.STEP_COMPLETE)
        self._check_settable("fmi2SetString", vrs, String)
        super().set_string(vrs, values)
        if self._phase is Phase.INITIALIZATION:
            self._dirty = True

    @staticmethod
    def _none_of_type(call: str, vrs: list[int], kind: str) -> None:
        """Our FMUs have no Boolean variables: any reference is refused."""
        if vrs:
            raise FmiCallRefused(f"{call}: value reference {vrs[0]} is not an {kind} "
                                 f"variable (this FMU has none)")

    @_fmi_call("fmi2GetInteger")
    def get_integer(self, vrs: list[int]) -> list[int]:
        self._check_refs("fmi2GetInteger", vrs, Integer)
        return super().get_integer(vrs)

    @_fmi_call("fmi2SetInteger")
    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._require("fmi2SetInteger", Phase.INSTANTIATED, Phase.INITIALIZATION,
                      Phase.STEP_COMPLETE)
        self._check_settable("fmi2SetInteger", vrs, Integer)
        specs = self._specs_by_vr()
        for vr, value in zip(vrs, values, strict=True):
            spec = specs[vr]
            if isinstance(value, bool) or not isinstance(value, int):
                raise FmiCallRefused(f"fmi2SetInteger: {spec.name} = {value!r} is not an "
                                     "integer")
            if spec.kind == "enumeration" and value not in range(len(spec.items)):
                raise FmiCallRefused(f"fmi2SetInteger: {spec.name} = {value} is not an item "
                                     f"of {spec.type_name}; allowed {spec.allowed_values()}")
        super().set_integer(vrs, values)
        if self._phase is Phase.INITIALIZATION:
            self._dirty = True

    def _specs_by_vr(self) -> list[VariableSpec]:
        """The variable specs in value-reference order (cached per instance)."""
        specs = getattr(self, "_spec_list", None)
        if specs is None:
            specs = self._spec_list = list(self.variable_specs())
        return specs

    @_fmi_call("fmi2GetBoolean")
    def get_boolean(self, vrs: list[int]) -> list[bool]:
        self._none_of_type("fmi2GetBoolean", vrs, "Boolean")
        return []

    @_fmi_call("fmi2SetBoolean")
    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._none_of_type("fmi2SetBoolean", vrs, "Boolean")

    # -- exact state save/restore ------------------------------------------------------------
    def _snapshot(self) -> dict[str, Any]:
        """Everything a state restores: variable values, the physics object, FMI bookkeeping."""
        return {"values": dict(self._values), "store": self._store.copy(),
                "model": copy.deepcopy(self._model),
                "phase": self._phase.value, "failure": self._failure, "dirty": self._dirty,
                "start_time": self._start_time, "time": self._time}

    @_fmi_call("fmi2GetFMUstate")
    def _get_fmu_state(self) -> _StateHandle:
        self._require("fmi2GetFMUstate", Phase.INSTANTIATED, Phase.INITIALIZATION,
                      Phase.STEP_COMPLETE, Phase.TERMINATED)
        _sweep_released_handles()
        return _keep_handle(_StateHandle(type(self).__name__, self._snapshot()))

    def _set_fmu_state(self, state: Any) -> None:
        # the reference count is read first, before any local name adds to it
        refs = sys.getrefcount(state)
        try:
            self._check_handle("fmi2SetFMUstate", state, refs)
            self._restore(state.payload)
        except Exception as exc:  # noqa: BLE001
            raise self._refusal("fmi2SetFMUstate", _as_refusal(exc)) from None

    def _check_handle(self, call: str, state: Any, refs: int) -> None:
        """Refuse anything but a live state of this FMU class."""
        if not isinstance(state, _StateHandle):
            raise FmiCallRefused(f"{call}: not an FMU state of this FMU")
        if state.released or refs <= _released_refcount():
            _release(state)
            raise FmiCallRefused(f"{call}: this FMU state was freed (fmi2FreeFMUstate)")
        if state.model != type(self).__name__:
            raise FmiCallRefused(f"{call}: the state belongs to {state.model}, not "
                                 f"{type(self).__name__}")

    def _restore(self, payload: dict[str, Any]) -> None:
        """Apply a payload: a deep copy in memory, or a checked tree loaded from bytes."""
        if payload.get("loaded"):
            self._restore_loaded(payload)
        else:
            self._values.clear()
            self._values.update(payload["values"])
            self._store[:] = payload["store"]  # in place: the variables' getters hold it
            self._model = copy.deepcopy(payload["model"])
        self._phase = Phase(payload["phase"])
        self._failure = payload["failure"]
        self._dirty = payload["dirty"]
        self._start_time = payload["start_time"]
        self._time = payload["time"]

    def _restore_loaded(self, payload: dict[str, Any]) -> None:
        """Rebuild the physics object from the saved parameters, then put the saved data into
        it (structure checked); on any mismatch the instance is left as it was."""
        old_values, old_store, old_model = dict(self._values), self._store.copy(), self._model
        try:
            self._assign_values(payload["values"])
            if payload["model"]["t"] == "n":
                self._model = None
            else:
                self._initialize()
                self._model = fmu_state.restore_tree(self._model, payload["model"])
            self._assign_values(payload["values"])
        except Exception:
            self._values.clear()
            self._values.update(old_values)
            self._store[:] = old_store
            self._model = old_model
            raise

    @classmethod
    def _class_refusal(cls, call: str, exc: Exception) -> FmiCallRefused:
        """A refusal in a class-level state function: the wrapper then releases references of
        the calling instance, which is not known here, so every live instance of the class
        keeps one (a leak of the others, never a crash)."""
        reason = _as_refusal(exc)
        _wrapper_keep_alive(cls)
        for inst in list(_LIVE):
            if type(inst) is cls:
                _wrapper_keep_alive(inst, inst.log_queue)
                # the caller's queue is delivered by the wrapper now; the others' are purged
                inst.log(f"{inst._label()}: {call} refused: {reason}", status=Fmi2Status.error)
                _STRAY_MESSAGES.append((inst.log_queue, inst.log_queue[-1]))
        return FmiCallRefused(f"{cls.__name__}: {call}: {reason}")

    @classmethod
    def _fmu_state_to_bytes(cls, state: Any) -> bytes:
        refs = sys.getrefcount(state)
        try:
            cls._check_class_handle("fmi2SerializeFMUstate", state, refs)
            if state.blob is None:
                state.blob = cls._encode_state(state.payload)
            return state.blob
        except Exception as exc:  # noqa: BLE001
            raise cls._class_refusal("fmi2SerializeFMUstate", exc) from None

    @classmethod
    def _check_class_handle(cls, call: str, state: Any, refs: int) -> None:
        if not isinstance(state, _StateHandle) or state.model != cls.__name__:
            raise FmiCallRefused(f"{call}: not an FMU state of {cls.__name__}")
        if state.released or refs <= _released_refcount():
            _release(state)
            raise FmiCallRefused(f"{call}: this FMU state was freed (fmi2FreeFMUstate)")

    @classmethod
    def _encode_state(cls, payload: dict[str, Any]) -> bytes:
        header = {"fmu": cls.__name__, "package_version": __version__,
                  "values": cls._named_values(payload),
                  **{k: payload[k] for k in ("phase", "failure", "dirty", "start_time",
                                             "time")}}
        try:
            return fmu_state.encode(header, payload["model"])
        except fmu_state.StateError as exc:
            raise FmiCallRefused(f"the state cannot be serialised: {exc}") from None

    @classmethod
    def _named_values(cls, payload: dict[str, Any]) -> dict[str, Any]:
        """Every variable's saved value by name, in declaration order (block members from
        the saved store): the serialised form, as before the store existed."""
        if payload.get("loaded"):
            return dict(payload["values"])
        values, store = payload["values"], payload["store"]
        return {s.name: (float(store[vr]) if s.block else values[s.name])
                for vr, s in enumerate(cls.variable_specs())}

    @classmethod
    def _fmu_state_from_bytes(cls, state: bytes) -> _StateHandle:
        try:
            payload = cls._decode_state(state)
        except Exception as exc:  # noqa: BLE001
            raise cls._class_refusal("fmi2DeSerializeFMUstate", exc) from None
        _sweep_released_handles()
        return _keep_handle(_StateHandle(cls.__name__, payload, bytes(state)))

    @classmethod
    def _decode_state(cls, blob: bytes) -> dict[str, Any]:
        """Parse and check serialised bytes (data only) against this FMU class."""
        try:
            doc = fmu_state.decode(blob)
        except fmu_state.StateError as exc:
            raise FmiCallRefused(f"refused: {exc}") from None
        if doc.get("fmu") != cls.__name__:
            raise FmiCallRefused(f"refused: the state is of FMU {doc.get('fmu')!r}, not "
                                 f"{cls.__name__}")
        specs = {s.name: s for s in cls.variable_specs()}
        values = doc.get("values")
        if not isinstance(values, dict) or set(values) != set(specs):
            raise FmiCallRefused("refused: the saved variables are not this FMU's")
        for name, v in values.items():
            want = {"string": str, "integer": int, "enumeration": int}.get(specs[name].kind,
                                                                             (float, int))
            if not isinstance(v, want) or isinstance(v, bool):
                raise FmiCallRefused(f"refused: saved {name} = {v!r} has the wrong type")
        if doc.get("phase") not in {p.value for p in Phase}:
            raise FmiCallRefused(f"refused: unknown phase {doc.get('phase')!r}")
        for key in ("start_time", "time"):
            if doc.get(key) is not None and not isinstance(doc[key], float | int):
                raise FmiCallRefused(f"refused: {key} = {doc[key]!r} is not a number")
        return {"loaded": True, "values": {k: _typed(specs[k], v) for k, v in values.items()},
                "model": doc["model"], "phase": doc["phase"],
                "failure": str(doc.get("failure", "")), "dirty": bool(doc.get("dirty")),
                "start_time": doc.get("start_time"), "time": doc.get("time")}


def _typed(spec: VariableSpec, value: Any) -> float | int | str:
    """``value`` as the Python type of ``spec``'s variable: str, int or float."""
    if spec.kind == "string":
        return str(value)
    if spec.kind in ("integer", "enumeration"):
        return int(value)
    return float(value)


def _finite_numbers(values: list[float], n: int) -> bool:
    """``values`` is a list of ``n`` finite Python floats or ints (the sum is one C loop: a
    NaN or an infinity makes it non-finite, a string raises); False sends the call to the
    per-variable path, which names the offending value (or accepts a sum that overflowed)."""
    try:
        total = sum(values)
        return len(values) == n and type(total) in (float, int) and math.isfinite(total)
    except (TypeError, OverflowError):
        return False


def _as_refusal(exc: Exception) -> Exception:
    """A refusal as is; any other exception keeps its type name in the message."""
    if isinstance(exc, FmiCallRefused):
        return exc
    return FmiCallRefused(f"{type(exc).__name__}: {exc}")
