"""Progress of a study: runs done and their rate, simulated time done and its rate, and an
ETA over runs of unequal cost.

A study mixes runs that cost very differently (a two-turbine run at 20 m costs about four
times a single-turbine one), so one study-wide rate would give a poor ETA while the queue
still holds the cheap runs. The estimate therefore keeps a cost per simulated second for each
*kind* of run (``<flow set>_<layout>``, e.g. ``caseII_2T``), learnt from the finished runs of
that kind or, before any has finished, from the running ones (their ``run.json`` is refreshed
while they run, see ``cosim.runner``). Kinds not seen yet borrow the dearest known cost, so
the ETA errs on the long side.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field


@dataclass
class RunProgress:
    """A running run: wall seconds since its process started, simulated seconds so far."""

    elapsed: float
    simulated: float


@dataclass
class StudyProgress:
    """Bookkeeping for the ETA of one study invocation.

    Args:
        stop_times: simulated duration [s] of every run to do, by run id.
        kinds: cost class of every run, by run id.
        n_workers: runs simulated at the same time.
    """

    stop_times: dict[str, float]
    kinds: dict[str, str]
    n_workers: int
    started: float = field(default_factory=time.perf_counter)
    finished: dict[str, float] = field(default_factory=dict)  # run id -> wall time [s]
    failed: set[str] = field(default_factory=set)

    def finish(self, run_id: str, wall_time: float, completed: bool) -> None:
        """Record a run that ended (failed runs count as done but teach no cost)."""
        self.finished[run_id] = wall_time
        if not completed:
            self.failed.add(run_id)

    def _cost_per_simulated_second(self, running: dict[str, RunProgress]) -> dict[str, float]:
        """Wall seconds per simulated second, by kind: finished runs first, running ones
        where no run of the kind has finished."""
        from_finished: dict[str, list[float]] = {}
        from_running: dict[str, list[float]] = {}
        for rid, wall in self.finished.items():
            if rid not in self.failed and self.stop_times[rid] > 0:
                from_finished.setdefault(self.kinds[rid], []).append(wall / self.stop_times[rid])
        for rid, p in running.items():
            if p.simulated > 0:
                from_running.setdefault(self.kinds[rid], []).append(p.elapsed / p.simulated)
        cost = {k: sum(v) / len(v) for k, v in from_finished.items()}
        for k, v in from_running.items():
            cost.setdefault(k, sum(v) / len(v))
        return cost

    def eta_seconds(self, running: dict[str, RunProgress]) -> float | None:
        """Wall seconds until every run is done, or None before any cost is known."""
        cost = self._cost_per_simulated_second(running)
        if not cost:
            return None
        fallback = max(cost.values())
        remaining = 0.0
        for rid, stop in self.stop_times.items():
            if rid in self.finished:
                continue
            simulated = running[rid].simulated if rid in running else 0.0
            remaining += cost.get(self.kinds[rid], fallback) * max(stop - simulated, 0.0)
        workers = max(1, min(self.n_workers, len(self.stop_times) - len(self.finished)))
        return remaining / workers

    def runs_per_hour(self) -> float:
        """Runs ended (completed or failed) per wall hour since the invocation started."""
        elapsed = time.perf_counter() - self.started
        return 3600.0 * len(self.finished) / elapsed if elapsed > 0 else 0.0

    def line(self, running: dict[str, RunProgress]) -> str:
        """One progress line: runs done and their rate, the running runs, simulated time and
        its rate, ETA."""
        total = sum(self.stop_times.values())
        done = sum(self.stop_times[r] for r in self.finished) + sum(
            p.simulated for p in running.values()
        )
        elapsed = time.perf_counter() - self.started
        rate = done / elapsed if elapsed > 0 else 0.0
        now = ", ".join(
            f"{rid} {100.0 * p.simulated / self.stop_times[rid]:.0f} %"
            for rid, p in running.items()
            if self.stop_times[rid] > 0
        )
        eta = self.eta_seconds(running)
        if eta is None:
            eta_text = "ETA unknown"
        else:
            at = time.strftime("%H:%M", time.localtime(time.time() + eta))
            eta_text = f"ETA {eta / 60:.0f} min ({at})"
        return (
            f"  progress: {len(self.finished)}/{len(self.stop_times)} runs done "
            f"({self.runs_per_hour():.1f} runs/h)"
            + (f", running {now}" if now else "")
            + f"; {done:.0f}/{total:.0f} s simulated, {rate:.1f} simulated s per wall s; {eta_text}"
        )
