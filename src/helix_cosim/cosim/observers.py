"""Observers of a run: what the run loop calls at its start, after every macro step and at
its end (the pattern of fmpy's ``step_finished`` callback, libcosim's observers and
Oceananigans' output writers).

The loop (:meth:`helix_cosim.cosim.master.Master.run`) calls

* ``on_start(master)`` once, after initialisation (the outputs at t = 0 are readable);
* ``on_step(t, master)`` after every base macro step, ``t`` the time reached [s];
* ``on_finish(outcome, master)`` once at the end, whatever the end was (completed, failed,
  interrupted; also when the run failed before ``on_start``), through
  :func:`finish_observers`, in the order given.

An observer reads values through the master: ``master.value(unit, var)`` or, faster, the
position from ``master.output_index(unit, var)`` (taken once in ``on_start``) into
``master.outputs``. Only the system's recorded outputs are read after every step. An
observer must not change the master's state; raising from ``on_step`` stops the run (it
fails with that error).

The built-in observers of a scenario run (:func:`helix_cosim.cosim.runner.run_system`) are
the recorder (:class:`RecordingObserver`), the summary, the run.json heartbeat and the
progress bar (:class:`ProgressObserver`); users can add their own, e.g. a
:class:`SignalCollector`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from helix_cosim.cosim.master import Master
    from helix_cosim.cosim.recorder import Recorder


@dataclass
class RunOutcome:
    """How a run ended, as ``on_finish`` sees it: ``status`` "completed", "failed" or
    "interrupted", the error message, the wall time [s] of the run, and the exception that
    ended it (``failure``) or the first write failure of a finishing observer."""

    status: str
    error: str | None = None
    wall_time: float = 0.0
    failure: BaseException | None = None
    #: the first OSError of an ``on_finish`` (as the caller's ``wrap`` made it), if any
    write_failure: BaseException | None = None


class Observer:
    """Base class of an observer: every hook does nothing (override what you need)."""

    def on_start(self, master: Master) -> None:
        """After initialisation, before the first step."""

    def on_step(self, t: float, master: Master) -> None:
        """After the macro step that reached time ``t`` [s]."""

    def on_finish(self, outcome: RunOutcome, master: Master) -> None:
        """Once, when the run ended (also after a failure before ``on_start``)."""


def finish_observers(observers: Sequence[Observer], master: Master, outcome: RunOutcome,
                     wrap: Callable[[OSError], BaseException] | None = None) -> None:
    """Call every observer's ``on_finish`` in order. An OSError of one (a file it could not
    write) fails the run: ``outcome`` becomes "failed" with that error (``wrap`` turns it
    into the exception to report) and the later observers see that; the first one is kept
    in ``outcome.write_failure``."""
    for o in observers:
        try:
            o.on_finish(outcome, master)
        except OSError as exc:
            failure = wrap(exc) if wrap is not None else exc
            outcome.status, outcome.error = "failed", str(failure)
            if outcome.write_failure is None:
                outcome.write_failure = failure


class RecordingObserver(Observer):
    """Samples the recorder's signals at the start (t = 0; not with ``sample_at_start``
    False: a run forked from a restart file, whose recorder holds the samples up to the
    fork) and every ``every`` base steps; at the end it stamps the status (and error) into
    the file's attributes and flushes it."""

    def __init__(self, recorder: Recorder, every: int, sample_at_start: bool = True) -> None:
        self.recorder = recorder
        self.every = every
        self.sample_at_start = sample_at_start
        self._pick: list[tuple[int, int]] = []

    def _sample(self, master: Master) -> None:
        self.recorder.record(master.time,
                             np.array([master.outputs[i][k] for i, k in self._pick]))

    def on_start(self, master: Master) -> None:
        self._pick = [master.output_index(u, v) for u, v in self.recorder.signals]
        if self.sample_at_start:
            self._sample(master)

    def on_step(self, t: float, master: Master) -> None:
        if master.step_index % self.every == 0:
            self._sample(master)

    def on_finish(self, outcome: RunOutcome, master: Master) -> None:
        self.recorder.attrs["status"] = outcome.status
        if outcome.error:
            self.recorder.attrs["error"] = outcome.error
        self.recorder.flush()


class ProgressObserver(Observer):
    """Moves a tqdm progress bar (``bar``: anything with ``update``, ``set_postfix_str``,
    ``close`` and ``n``) every 20 steps and at the last, showing the simulated time."""

    def __init__(self, bar: Any, total_steps: int) -> None:
        self.bar = bar
        self.total = total_steps

    def on_step(self, t: float, master: Master) -> None:
        k = master.step_index
        if k % 20 == 0 or k == self.total:
            self.bar.update(k - self.bar.n)
            self.bar.set_postfix_str(f"t={t:.0f}s", refresh=False)

    def on_finish(self, outcome: RunOutcome, master: Master) -> None:
        self.bar.close()


class SignalCollector(Observer):
    """Collects recorded outputs (``"unit.variable"`` names) at t = 0 and after every macro
    step, in memory: ``times`` [s] and ``values[name]`` (lists), e.g. to watch a signal of a
    run without reading the results file."""

    def __init__(self, signals: Sequence[str]) -> None:
        self.signals = list(signals)
        self.times: list[float] = []
        self.values: dict[str, list[float]] = {s: [] for s in self.signals}
        self._pick: list[tuple[str, int, int]] = []

    def on_start(self, master: Master) -> None:
        self._pick = []
        for s in self.signals:
            unit, sep, var = s.partition(".")
            if not sep:
                raise KeyError(f"signal {s!r}: give it as 'unit.variable'")
            self._pick.append((s, *master.output_index(unit, var)))
        self._collect(master.time, master)

    def on_step(self, t: float, master: Master) -> None:
        self._collect(t, master)

    def _collect(self, t: float, master: Master) -> None:
        self.times.append(t)
        for s, i, k in self._pick:
            self.values[s].append(float(master.outputs[i][k]))
