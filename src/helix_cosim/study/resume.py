"""Simulate the runs of a study or sweep that have no record yet, recording each as it ends
(shared by ``helix-cosim study`` and ``helix-cosim sweep``)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from helix_cosim.study.cases import RunSpec
from helix_cosim.study.records import collect_records, recorded
from helix_cosim.study.runner import RunOutcome, StudyBusy, StudyInterrupted, run_study


def simulate_unrecorded(
    label: str,
    runs: Sequence[RunSpec],
    records: Path,
    output_dir: str | Path,
    fmu_dir: str | Path,
    *,
    workers: int | None,
    scheduler: str | None,
    note: str,
    log: Callable[[str], None],
) -> tuple[int | None, list[RunOutcome]]:
    """Run every run of ``runs`` without a record in ``records`` (study folder
    ``output_dir``), writing its record the moment it finishes.

    Returns (exit code if the command must stop now: 2 refused, the interrupt's code when
    stopped; else None, the failed outcomes). Messages go to ``log`` and stderr.
    """
    done = recorded(records, runs)
    todo = [r for r in runs if r.run_id not in done]
    log(f"{label}: {len(runs)} runs, {len(done)} with a record in {records}, "
        f"{len(todo)} to simulate")  # fmt: skip
    if not todo:
        return None, []
    by_id = {r.run_id: r for r in todo}
    t0 = time.perf_counter()
    try:
        outcomes = run_study(
            todo, output_dir, fmu_dir, workers=workers, scheduler=scheduler, note=note,
            log=log,
            on_completed=lambda o: collect_records(output_dir, records, [by_id[o.run_id]], log),
        )  # fmt: skip
    except (StudyBusy, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2, []
    except StudyInterrupted as exc:
        print(f"{label} {exc} (finished runs kept and recorded; run again to resume)",
              file=sys.stderr)  # fmt: skip
        return exc.exit_code, []
    print(f"simulations: {(time.perf_counter() - t0) / 60:.1f} min wall")
    failed = [o for o in outcomes if o.status == "failed"]
    if failed:
        print(f"{len(failed)} run(s) failed: {', '.join(o.run_id for o in failed)} "
              "(partial results in runs/.failed; run again to retry)", file=sys.stderr)
    return None, failed
