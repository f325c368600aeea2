"""Fixed-step master algorithms (Gauss-Seidel and Jacobi) with integer rate multipliers.

The base macro step is H; unit u communicates every k_u H, i.e. at base steps n with
n mod k_u = 0, where it gets its inputs and makes one ``doStep(t_n, k_u H)``.

* Gauss-Seidel (default): units step one after the other in the system's order (controller,
  then turbine, per turbine), each with the latest outputs of the others. A controller stepping
  at t_n uses the turbine's outputs at t_n and its commands are held by the turbine over
  [t_n, t_n + H): the ideal sample-and-hold loop, no extra delay.
* Jacobi: every unit due at t_n gets the outputs that all units had at t_n, then all step;
  parallel in principle, one macro step of delay on every connection.

Values are exchanged in preallocated batches (:class:`~helix_cosim.cosim.fmu_unit.RealBatch`,
built once here: no per-step lists of names or value references):

* a unit's *tracked* outputs, the recorded ones (every connected scalar among them), are
  read with one ``getReal`` after each of its doSteps and checked for non-finite values;
* connected outputs that are not recorded (the actuator-point vectors: 3 x 512 velocities
  and forces per turbine) are read only when a consumer is sent them: one ``getReal`` from
  the source straight into the value buffer of the consumer's ``setReal``. A turbine's 1536
  forces are then read once per flow exchange (every 4th base step), not after each of its
  steps; their non-finite check moves to that read.

A unit gets one ``setReal`` per source unit, and only when that source has stepped since the
last send: FMI inputs keep their values until set again, and with rate multipliers most
steps would otherwise resend the same values (a turbine got the flow's 3 x 512 point
velocities every base step, the flow changes them every fourth). Reading an output at send
time gives the value an eager read would have: in Gauss-Seidel a unit's outputs are read
after it stepped, and the Jacobi step sends every due unit its inputs before any of them
steps. In initialisation mode (outputs follow the inputs just set) every output is read at
the sweep's read, as before.

The master runs any :class:`~helix_cosim.cosim.system.System` (units, connections by name or
by value-reference ranges, rates); :meth:`Master.run` steps it and calls the observers
(:mod:`helix_cosim.cosim.observers`) after every macro step, and :func:`simulate` does a
whole run of a system (instantiate, initialise, run, finish the observers, free).
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from helix_cosim.cosim.errors import SimulationError
from helix_cosim.cosim.fmu_unit import FmuUnit, RealBatch
from helix_cosim.cosim.observers import Observer, RunOutcome, finish_observers
from helix_cosim.cosim.system import System, check_system

#: longest cycle of due-unit tuples precomputed (the least common multiple of the rates)
_MAX_DUE_CYCLE = 10_000


@dataclass
class _InputPlan:
    """The inputs of one unit from unit ``src``: one ``setReal`` of ``send`` (its value
    buffer holds the fetched outputs first, then the tracked ones)."""

    src: int  # index of the source unit
    send: RealBatch  # the destination's value references and the values sent
    tracked_pos: np.ndarray  # positions in the source's tracked outputs (after the fetched)
    fetch: RealBatch | None  # source outputs read at send time (a prefix of send's values)
    fetch_names: tuple[str, ...]  # their names, for the non-finite message
    sent_version: int = -1  # the source's output version last sent (-1: never)
    fetched_version: int = -1  # the source's output version in the fetched values


class Master:
    """Runs a :class:`System` (checked here: :func:`check_system`). Times in seconds."""

    def __init__(self, system: System) -> None:
        check_system(system)
        self.system = system
        self.h = system.base_step
        self.algorithm = system.algorithm
        self.units = [FmuUnit(u.name, u.info) for u in system.units]
        self.rates = [u.rate for u in system.units]
        self._index = {u.name: i for i, u in enumerate(system.units)}
        # output value reference -> name, per unit (for messages about fetched outputs)
        self._output_names = [{v.value_reference: v.name for v in u.info.variables.values()
                               if v.causality == "output"} for u in system.units]

        # tracked outputs per unit: the recorded ones (positions by value reference)
        tracked: list[list[str]] = [[] for _ in self.units]
        position: list[dict[int, int]] = [{} for _ in self.units]
        self._tracked_position: list[dict[str, int]] = [{} for _ in self.units]  # by name
        for unit, var in system.record:
            i = self._index[unit]
            if var not in self._tracked_position[i]:
                vr = self.units[i].info.variables[var].value_reference
                position[i].setdefault(vr, len(tracked[i]))
                self._tracked_position[i][var] = len(tracked[i])
                tracked[i].append(var)
        self.tracked_names = tracked
        self._tracked = [RealBatch(u.vrs(names)) for u, names in zip(self.units, tracked,
                                                                      strict=True)]
        self.outputs = [np.zeros(len(n)) for n in tracked]
        # incremented whenever a unit's outputs change (its doStep; every read in init)
        self.output_versions = [0] * len(self.units)
        self.plans = self._input_plans(position)
        #: plans that fetch from each unit (read at that unit's reads in init mode)
        self._fetching = [[p for plans in self.plans for p in plans
                           if p.src == i and p.fetch is not None]
                          for i in range(len(self.units))]
        self._due = self._due_cycle()
        self._init_mode = False
        self.step_index = 0
        self.wall_time = np.zeros(len(self.units))  # seconds spent in each unit's doStep

    def _input_plans(self, position: list[dict[int, int]]) -> list[list[_InputPlan]]:
        """One plan per (destination, source) unit pair: outputs tracked by the source are
        sent from ``outputs``, the others fetched from the source at send time."""
        grouped: dict[tuple[int, int], tuple[list, list]] = {}
        for src_unit, src_vr, dst_unit, dst_vr in self.system.value_reference_pairs():
            s, d = self._index[src_unit], self._index[dst_unit]
            fetched, tracked = grouped.setdefault((d, s), ([], []))
            if src_vr in position[s]:
                tracked.append((dst_vr, position[s][src_vr]))
            else:
                fetched.append((dst_vr, src_vr))
        plans: list[list[_InputPlan]] = [[] for _ in self.units]
        for (d, s), (fetched, tracked) in grouped.items():
            fetched.sort()  # ascending destination references: one slice in the FMU's store
            send = RealBatch([vr for vr, _ in fetched] + [vr for vr, _ in tracked])
            names = tuple(self._output_names[s][vr] for _, vr in fetched)
            fetch = (RealBatch([vr for _, vr in fetched], send.prefix(len(names)))
                     if names else None)
            plans[d].append(_InputPlan(s, send, np.asarray([p for _, p in tracked], dtype=int),
                                       fetch, names))
        return plans

    def _due_cycle(self) -> list[tuple[int, ...]] | None:
        """The units due at base step n, for n modulo the rates' least common multiple
        (None when that cycle is too long to keep)."""
        cycle = math.lcm(*self.rates) if self.rates else 1
        if cycle > _MAX_DUE_CYCLE:
            return None
        return [self._due_at(n) for n in range(cycle)]

    def _due_at(self, n: int) -> tuple[int, ...]:
        return tuple(i for i, k in enumerate(self.rates) if n % k == 0)

    @property
    def time(self) -> float:
        return self.step_index * self.h

    def output_index(self, unit: str, var: str) -> tuple[int, int]:
        """Where output ``unit.var`` sits: ``outputs[i][k]``; only recorded outputs are read
        after every step (KeyError naming the recorded ones otherwise)."""
        i = self._index.get(unit)
        if i is None:
            raise KeyError(f"no unit {unit!r}; units: {', '.join(self._index)}")
        k = self._tracked_position[i].get(var)
        if k is None:
            raise KeyError(f"{unit}.{var} is not a recorded output; recorded outputs of {unit}: "
                           f"{', '.join(self.tracked_names[i])}")
        return i, k

    def value(self, unit: str, var: str) -> float:
        """The latest value of recorded output ``unit.var``."""
        i, k = self.output_index(unit, var)
        return float(self.outputs[i][k])

    # ------------------------------------------------------------------------------------
    def _set_inputs(self, i: int) -> None:
        """Send unit i the inputs whose source has new outputs since the last send."""
        unit = self.units[i]
        for p in self.plans[i]:
            version = self.output_versions[p.src]
            if p.sent_version == version:
                continue
            if p.fetch is not None and p.fetched_version != version:
                self._call(self.units[p.src], "getReal", self._fetch, p)
            if p.tracked_pos.size:
                np.take(self.outputs[p.src], p.tracked_pos,
                        out=p.send.values[len(p.fetch_names):])
            unit.set_batch(p.send)
            p.sent_version = version

    def _fetch(self, p: _InputPlan) -> None:
        """Read the plan's untracked source outputs into its send buffer (checked)."""
        values = self.units[p.src].get_batch(p.fetch)
        if not np.isfinite(values).all():
            k = int(np.flatnonzero(~np.isfinite(values))[0])
            raise SimulationError(
                self.time,
                f"non-finite output {self.units[p.src].name}.{p.fetch_names[k]} = "
                f"{values[k]} (numerical blow-up); run stopped",
            )
        p.fetched_version = self.output_versions[p.src]

    def _refresh(self, i: int) -> None:
        """Read unit i's tracked outputs after its step (in init mode: all its outputs that
        are connected too, which follow the inputs set in the sweep)."""
        values = self.units[i].get_batch(self._tracked[i])
        if not np.isfinite(values).all():
            k = int(np.flatnonzero(~np.isfinite(values))[0])
            raise SimulationError(
                self.time,
                f"non-finite output {self.units[i].name}.{self.tracked_names[i][k]} = "
                f"{values[k]} (numerical blow-up); run stopped",
            )
        np.copyto(self.outputs[i], values)
        self.output_versions[i] += 1
        if self._init_mode:
            for p in self._fetching[i]:
                self._fetch(p)

    def instantiate(self, stop_time: float) -> None:
        for u in self.units:
            try:
                u.instantiate(0.0, stop_time)
            except Exception as exc:
                u.failed = True
                raise SimulationError(0.0, f"could not instantiate {u.name} "
                                      f"({u.info.path}): {exc}; {u.last_error()}") from exc

    def initialize(self, propagation_sweeps: int = 3,
                   units: Sequence[int] | None = None) -> None:
        """Parameters and constants, enter init, propagate initial outputs, exit init.

        ``units``: the indices of the units to initialise (default: all); the others must
        be stepping already (a fork from a restart file: the case's fresh controllers get
        their inputs from the restored turbines)."""
        chosen = list(range(len(self.units))) if units is None else list(units)
        for i in chosen:
            w, u = self.system.units[i], self.units[i]
            names = list(w.parameters) + list(w.constants)
            values = list(w.parameters.values()) + list(w.constants.values())
            # by FMI type: Reals with fmi2SetReal, Integers and Enumerations fmi2SetInteger
            self._call(u, "setting parameters", u.set_start_values, names, values)
            self._call(u, "enterInitializationMode", u.slave.enterInitializationMode)
        # initial-value propagation: outputs may depend on inputs (turbine <-> controller)
        self._init_mode = True
        try:
            for _ in range(propagation_sweeps):
                for i in chosen:
                    self._call(self.units[i], "getReal", self._refresh, i)
                for i in chosen:
                    self._call(self.units[i], "setReal", self._set_inputs, i)
            for i in chosen:
                u = self.units[i]
                self._call(u, "exitInitializationMode", u.slave.exitInitializationMode)
            for i in chosen:
                self._call(self.units[i], "getReal", self._refresh, i)
        finally:
            self._init_mode = False

    def _call(self, unit: FmuUnit, what: str, fn, *args) -> None:  # type: ignore[no-untyped-def]
        try:
            fn(*args)
        except SimulationError:
            raise
        except Exception as exc:
            unit.failed = True
            raise SimulationError(self.time, f"{unit.name} ({unit.info.path.name}) {what} "
                                  f"failed: {exc}\n{unit.last_error()}") from exc

    def step(self) -> None:
        """Advance the system by one base macro step H."""
        n, h, t = self.step_index, self.h, self.time
        due = self._due[n % len(self._due)] if self._due is not None else self._due_at(n)
        if self.algorithm == "jacobi":
            # every due unit gets the outputs all units had at t before any steps (the
            # tracked ones change only in the reads below, fetched ones at the doSteps)
            for i in due:
                self._call(self.units[i], "setReal", self._set_inputs, i)
            for i in due:
                self._do_step(i, t, self.rates[i] * h)
            for i in due:
                self._call(self.units[i], "getReal", self._refresh, i)
        else:
            for i in due:
                self._call(self.units[i], "setReal", self._set_inputs, i)
                self._do_step(i, t, self.rates[i] * h)
                self._call(self.units[i], "getReal", self._refresh, i)
        self.step_index += 1

    def _do_step(self, i: int, t: float, h: float) -> None:
        unit = self.units[i]
        t0 = _time.perf_counter()
        self._call(unit, "doStep", unit.slave.doStep, t, h)
        self.wall_time[i] += _time.perf_counter() - t0

    def run(self, n_steps: int, observers: Sequence[Observer] = (),
            check: Callable[[float], None] | None = None) -> None:
        """Step ``n_steps`` base steps from the initialised state. ``on_start`` of every
        observer comes first (the values after initialisation, t = 0), ``on_step`` after
        every macro step; ``check(t)`` after each of them may raise to stop the run (the
        runner's stop request). ``on_finish`` is the caller's (:func:`finish_observers`),
        because only it knows how the run ended."""
        for o in observers:
            o.on_start(self)
        if check is not None:
            check(self.time)
        for _ in range(n_steps):
            self.step()
            t = self.time
            for o in observers:
                o.on_step(t, self)
            if check is not None:
                check(t)

    def free(self) -> None:
        for u in self.units:
            u.free()


def simulate(system: System, stop_time: float, observers: Sequence[Observer] = ()) -> Master:
    """Run ``system`` from 0 to ``stop_time`` [s] (a multiple of its base step): instantiate,
    initialise, step, then ``on_finish`` of every observer with the outcome, and free the
    FMUs. Raises the SimulationError of a failed run after the observers have seen it;
    returns the (freed) master, whose ``wall_time`` and ``outputs`` stay readable."""
    n_steps = int(round(stop_time / system.base_step))
    if n_steps < 1 or abs(n_steps * system.base_step - stop_time) > 1e-9 * max(1.0, stop_time):
        raise ValueError(f"stop_time {stop_time!r} s is not a positive multiple of the base "
                         f"step {system.base_step} s")
    master = Master(system)
    outcome = RunOutcome(status="failed")
    wall0 = _time.perf_counter()
    try:
        master.instantiate(stop_time)
        master.initialize()
        master.run(n_steps, observers)
        outcome.status = "completed"
    except SimulationError as exc:
        outcome.error, outcome.failure = str(exc), exc
    except Exception as exc:
        failure = SimulationError(master.time, f"{type(exc).__name__}: {exc}")
        failure.__cause__ = exc
        outcome.error, outcome.failure = str(failure), failure
    finally:
        outcome.wall_time = _time.perf_counter() - wall0
        try:
            finish_observers(observers, master, outcome)
        finally:
            master.free()
    if outcome.failure is not None:
        raise outcome.failure
    return master
