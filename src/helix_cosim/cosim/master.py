"""Fixed-step master algorithms (Gauss-Seidel and Jacobi) with integer rate multipliers.

The base macro step is H; unit u communicates every k_u H, i.e. at base steps n with
n mod k_u = 0, where it gets its inputs and makes one ``doStep(t_n, k_u H)``.

* Gauss-Seidel (default): units step one after the other in the system's order (controller,
  then turbine, per turbine), each with the latest outputs of the others. A controller stepping
  at t_n uses the turbine's outputs at t_n and its commands are held by the turbine over
  [t_n, t_n + H): the ideal sample-and-hold loop, no extra delay.
* Jacobi: every unit due at t_n gets the outputs that all units had at t_n, then all step;
  parallel in principle, one macro step of delay on every connection.

Values are exchanged in batches: one ``getReal`` per unit per step for all the outputs that are
connected or recorded, one ``setReal`` per unit and source unit for its connected inputs. A
batch is sent only when its source has new outputs since the last send: FMI inputs keep their
values until set again, and with rate multipliers most steps would otherwise resend the same
values (a turbine got the flow's 3 x 512 point velocities every base step, the flow changes
them every fourth).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np

from helix_cosim.cosim.errors import SimulationError
from helix_cosim.cosim.fmu_unit import FmuUnit
from helix_cosim.cosim.wiring import System


@dataclass
class _InputPlan:
    src: int  # index of the source unit
    src_pos: np.ndarray  # positions in the source unit's tracked-output array
    dst_vrs: list[int]
    sent_version: int = -1  # the source's output version last sent (-1: never)


class Master:
    """Runs a wired :class:`System`. Times in seconds."""

    def __init__(self, system: System) -> None:
        self.system = system
        sim = system.scenario.simulation
        self.h = sim.base_step
        self.algorithm = sim.algorithm
        self.units = [FmuUnit(w.spec.name, w.info) for w in system.units]
        self.rates = [w.spec.rate for w in system.units]
        index = {w.spec.name: i for i, w in enumerate(system.units)}

        # tracked outputs per unit: connected sources and recorded outputs (position of each
        # name kept in a dict: the flow has thousands of connected outputs)
        tracked: list[list[str]] = [[] for _ in self.units]
        position: list[dict[str, int]] = [{} for _ in self.units]
        for unit, var in [(c.src_unit, c.src_var) for c in system.connections] + list(
                system.record):
            i = index[unit]
            if var not in position[i]:
                position[i][var] = len(tracked[i])
                tracked[i].append(var)
        self.tracked_names = tracked
        self.tracked_vrs = [u.vrs(names) for u, names in zip(self.units, tracked, strict=False)]
        self.outputs = [np.zeros(len(n)) for n in tracked]
        # incremented whenever a unit's outputs are read anew (see _set_inputs)
        self.output_versions = [0] * len(self.units)

        plans: list[list[_InputPlan]] = [[] for _ in self.units]
        grouped: dict[tuple[int, int], tuple[list[int], list[int]]] = {}
        for c in system.connections:
            s, d = index[c.src_unit], index[c.dst_unit]
            pos, vrs = grouped.setdefault((d, s), ([], []))
            pos.append(position[s][c.src_var])
            vrs.append(self.units[d].info.variables[c.dst_var].value_reference)
        for (d, s), (pos, vrs) in grouped.items():
            plans[d].append(_InputPlan(s, np.asarray(pos, dtype=int), vrs))
        self.plans = plans
        self.step_index = 0
        self.wall_time = np.zeros(len(self.units))  # seconds spent in each unit's doStep

    @property
    def time(self) -> float:
        return self.step_index * self.h

    # ------------------------------------------------------------------------------------
    def _set_inputs(self, i: int, outputs: list[np.ndarray]) -> None:
        """Send unit i the inputs whose source has new outputs since the last send. (In the
        Jacobi step ``outputs`` is the snapshot taken before any unit stepped, whose version
        is the current one.)"""
        unit = self.units[i]
        for p in self.plans[i]:
            version = self.output_versions[p.src]
            if p.sent_version != version:
                unit.set_reals(p.dst_vrs, outputs[p.src][p.src_pos])
                p.sent_version = version

    def _refresh(self, i: int) -> None:
        values = self.units[i].get_reals(self.tracked_vrs[i])
        bad = ~np.isfinite(values)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise SimulationError(
                self.time,
                f"non-finite output {self.units[i].name}.{self.tracked_names[i][k]} = "
                f"{values[k]} (numerical blow-up); run stopped",
            )
        self.outputs[i] = values
        self.output_versions[i] += 1

    def instantiate(self, stop_time: float) -> None:
        for u in self.units:
            try:
                u.instantiate(0.0, stop_time)
            except Exception as exc:
                u.failed = True
                raise SimulationError(0.0, f"could not instantiate {u.name} "
                                      f"({u.info.path}): {exc}; {u.last_error()}") from exc

    def initialize(self, propagation_sweeps: int = 3) -> None:
        """Parameters and constants, enter init, propagate initial outputs, exit init."""
        for w, u in zip(self.system.units, self.units, strict=False):
            names = list(w.spec.parameters) + list(w.constants)
            values = list(w.spec.parameters.values()) + list(w.constants.values())
            self._call(u, "setting parameters", u.set_reals, u.vrs(names), values)
            self._call(u, "enterInitializationMode", u.slave.enterInitializationMode)
        # initial-value propagation: outputs may depend on inputs (turbine <-> controller)
        for _ in range(propagation_sweeps):
            for i, u in enumerate(self.units):
                self._call(u, "getReal", self._refresh, i)
            for i, u in enumerate(self.units):
                self._call(u, "setReal", self._set_inputs, i, self.outputs)
        for u in self.units:
            self._call(u, "exitInitializationMode", u.slave.exitInitializationMode)
        for i, u in enumerate(self.units):
            self._call(u, "getReal", self._refresh, i)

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
        due = [i for i, k in enumerate(self.rates) if n % k == 0]
        if self.algorithm == "jacobi":
            snapshot = [o.copy() for o in self.outputs]
            for i in due:
                self._set_inputs(i, snapshot)
                self._do_step(i, t, self.rates[i] * h)
            for i in due:
                self._call(self.units[i], "getReal", self._refresh, i)
        else:
            for i in due:
                self._set_inputs(i, self.outputs)
                self._do_step(i, t, self.rates[i] * h)
                self._call(self.units[i], "getReal", self._refresh, i)
        self.step_index += 1

    def _do_step(self, i: int, t: float, h: float) -> None:
        unit = self.units[i]
        t0 = _time.perf_counter()
        self._call(unit, "doStep", unit.slave.doStep, t, h)
        self.wall_time[i] += _time.perf_counter() - t0

    def free(self) -> None:
        for u in self.units:
            u.free()
