"""Thin base class shared by every helix-cosim FMU adapter (pythonfmu, FMI 2.0 co-simulation).

The adapters only translate between FMI variables and the physics objects of
``helix_cosim.turbine``, ``helix_cosim.control`` and ``helix_cosim.flow``. This base class does
the FMI bookkeeping once:

* variables are declared as :class:`VariableSpec` rows (name, causality, unit, description,
  start) and stored in one dict, so the unit post-processor of ``fmi.build`` can read them;
* in initialisation mode every ``getReal`` sees outputs consistent with the parameters and
  inputs set so far (any master's initial-value propagation works, ours and libcosim's);
* an exception in a step is logged with its message (fmpy reports only "fatal" otherwise);
* FMU state save/restore pickles the whole physics object, so rollback is exact.
"""

from __future__ import annotations

import copy
import json
import pickle
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from helix_cosim import __version__

CAUSALITIES = ("parameter", "input", "output")

#: Extra references to the globals of every module that defines an FMU class. pythonfmu 0.7's
#: native loader (findClass in its PySlaveInstance) re-executes the adapter module in that
#: module's globals and then releases one reference to the globals dict that it never owned
#: (PyModule_GetDict returns a borrowed reference). With the master in the same interpreter
#: the dict is freed after a few instantiations: the module turns into ``<module '?'>``,
#: later instantiations fail ("module has no attribute <Model>") or the process crashes.
#: Every execution of a class statement below adds one reference here, so each
#: instantiation brings the reference it takes away.
_PYTHONFMU_GLOBALS_GUARD: list[dict] = []


@dataclass(frozen=True)
class VariableSpec:
    """One FMI Real variable of an adapter.

    ``unit`` is an SI unit string ("rad", "rad/s", "N.m", "W", "N", "m/s", "s", "Hz", "1").
    Parameters are ``fixed`` (structural, e.g. inflow mode) or ``tunable``.
    """

    name: str
    causality: str
    unit: str
    description: str
    start: float | str = 0.0
    tunable: bool = False
    kind: str = "real"  # "real", or "string" (parameters only, e.g. an output folder)

    def __post_init__(self) -> None:
        if self.kind not in ("real", "string"):
            raise ValueError(f"variable {self.name!r}: kind {self.kind!r} not real/string")
        if self.kind == "string" and self.causality != "parameter":
            raise ValueError(f"variable {self.name!r}: only parameters may be strings")
        if self.causality not in CAUSALITIES:
            raise ValueError(
                f"variable {self.name!r}: causality {self.causality!r} not in {CAUSALITIES}"
            )


def _make_variable(spec: VariableSpec, values: dict[str, Any]) -> Real | String:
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

    def setter(value: float) -> None:
        values[name] = float(value)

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
    # initial="exact" on every output: fmpy.validation.validate_fmu (0.3.32) expects each
    # "approx"/"calculated" output in ModelStructure/InitialUnknowns, which pythonfmu 0.7 does
    # not write (docs/cosim.md, "FMI tooling facts").
    return Real(
        name,
        causality=Fmi2Causality.output,
        variability=Fmi2Variability.continuous,
        initial=Fmi2Initial.exact,
        description=spec.description,
        getter=getter,
    )


class HelixFmuBase(Fmi2Slave):
    """Common FMI behaviour; subclasses implement the four hooks below.

    Hooks:
      * :meth:`variable_specs` -> list of :class:`VariableSpec` (class method, cheap);
      * :meth:`_initialize` builds the physics object from the current parameters and inputs
        and writes the initial outputs;
      * :meth:`_step` advances from ``t`` to ``t + h`` and writes the outputs;
      * :attr:`fmu_description` one-line text for modelDescription.xml.
    """

    author = "helix-cosim developers"
    license = "MIT"
    version = __version__
    fmu_description: ClassVar[str] = "helix-cosim unit"
    #: default experiment (start, stop, step) [s], shown by ``fmpy info`` and used by
    #: ``fmpy simulate``
    default_experiment_times: ClassVar[tuple[float, float, float]] = (0.0, 100.0, 0.1)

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
        self._values: dict[str, Any] = {}
        self._in_init = False
        self._dirty = True
        self._model: Any = None
        for spec in self.variable_specs():
            if spec.name in self._values:
                raise ValueError(f"{type(self).__name__}: variable {spec.name!r} declared twice")
            self._values[spec.name] = (str(spec.start) if spec.kind == "string"
                                       else float(spec.start))
            self.register_variable(_make_variable(spec, self._values), nested=False)
        self._apply_build_parameters(kwargs.get("resources"))

    def _apply_build_parameters(self, resources: str | None) -> None:
        """Start values tuned at build time (``resources/<Model>.parameters.json``)."""
        if not resources:
            return
        path = Path(resources) / f"{type(self).__name__}.parameters.json"
        if path.is_file():
            for name, value in json.loads(path.read_text()).items():
                if name in self._values:
                    self._values[name] = (value if isinstance(self._values[name], str)
                                          else float(value))

    # -- hooks -------------------------------------------------------------------------------
    def _initialize(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _step(self, t: float, h: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- helpers for subclasses --------------------------------------------------------------
    def value(self, name: str) -> Any:
        """Current value of variable ``name`` (float, or str for string parameters)."""
        return self._values[name]

    def write_outputs(self, outputs: dict[str, float]) -> None:
        """Copy the physics object's outputs into the FMI variables of the same names."""
        values = self._values
        for name, val in outputs.items():
            if name in values:
                values[name] = float(val)

    # -- FMI life cycle ----------------------------------------------------------------------
    def enter_initialization_mode(self) -> None:
        self._in_init = True
        self._dirty = True

    def exit_initialization_mode(self) -> None:
        self._guarded(self._initialize)
        self._in_init = False
        self._dirty = False

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._in_init and self._dirty:
            self._guarded(self._initialize)
            self._dirty = False
        return super().get_real(vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        super().set_real(vrs, values)
        if self._in_init:
            self._dirty = True

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        super().set_string(vrs, values)
        if self._in_init:
            self._dirty = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._model is None:
            self._guarded(self._initialize)
        self._guarded(self._step, current_time, step_size)
        return True

    def _guarded(self, fn: Any, *args: Any) -> None:
        """Run ``fn``; on error log the message and traceback so the master can show it."""
        try:
            fn(*args)
        except Exception as exc:
            self.log(
                f"{type(self).__name__} '{self.instance_name}': {type(exc).__name__}: {exc}\n"
                + traceback.format_exc(),
                status=Fmi2Status.error,
            )
            raise

    # -- exact state save/restore ------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        return {
            "values": dict(self._values),
            "model": copy.deepcopy(self._model),
            "in_init": self._in_init,
            "dirty": self._dirty,
        }

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        self._values.clear()
        self._values.update(state["values"])
        self._model = copy.deepcopy(state["model"])
        self._in_init = state["in_init"]
        self._dirty = state["dirty"]

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return pickle.dumps(state)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        return pickle.loads(state)
