"""Warm start of the study: one greedy spin-up per inflow and layout, every case forks from it.

Without a warm start every run simulates its spin-up (the flow developing over the rotors)
itself, on the same inflow as every other case of its seed. With ``helix-cosim study
--warm-start`` (:attr:`RunSpec.warm_start`) the runner simulates, per distinct spin-up, the
greedy run of that seed and layout up to :attr:`RunSpec.fork_time` and keeps its restart file
(cosim/restart.py); every warm-started case then starts from that file at the fork time, with
its own controller taking over there (docs/cosim.md "Restart files").

On the Dask runner (study/runner.py) each spin-up is a task (:func:`execute_spin_up`) submitted
ahead of the runs, and each fork's task takes the spin-up task's future as an argument
(run_task.execute_run's ``spin_up``): Dask starts a fork only after its spin-up finished, on
any worker, while the cold runs (Case I) and other spin-ups go on beside it; a spin-up that
fails fails its forks with its error and nothing else. The restart options reach the run's
process as the task's argument; the task writes them into the run's cleaned folder
(run_task.OPTIONS_FILE, ``warm_start.json``).

Layout under the study folder::

    spinups/<flow set>_<layout>_s<seed>-<hash>/   the spin-up's results folder, restart.h5
                                                 and spinup.json (identity, wall time)
    spinups/.partial/...                          a spin-up in progress (or failed)
    spinups/.tmp/...                              its process's temporary files
    runs/.partial/<run>/warm_start.json           what the run's process forks from

The spin-up's identity is the greedy run's (scenario and FMU digest) with the fork time as
stop time, so a new FMU build or other settings make a new spin-up and never reuse a file of
another build (the restart file refuses that too). Wall time saved: each forked run skips
the spin-up's simulated span, which costs about the spin-up's own wall time, and spends the
restore of the restart file (its run.json: ``restart_from.restore_wall_s``); the spin-ups
simulated in the same invocation are subtracted (:func:`wall_time_saved`). The study log
prints it and study.json's invocation entry keeps it under ``warm_start``
(``wall_time_saved_s``, ``spin_up_wall_saved_s``, ``restore_wall_s``,
``spin_up_wall_spent_s``, ``forked_runs``, the spin-ups' wall times).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any
from uuid import uuid4

from helix_cosim.study.cases import BASELINE_CASE, BASELINE_STROUHAL, RunSpec
from helix_cosim.study.run_task import WORKER_LOG, execute_run

SPINUP_DIR = "spinups"
SPINUP_FILE = "spinup.json"
RESTART_FILE = "restart.h5"


def spin_up_run(run: RunSpec) -> RunSpec:
    """The greedy run whose end ``run`` forks from: same inflow, layout, grid and steps,
    stopped at the fork time (St is the baseline's: greedy has no excitation)."""
    fork = run.fork_time
    if fork <= 0.0:
        raise ValueError(f"{run.run_id}: spin-up {run.spin_up:g} s is shorter than one flow "
                         "exchange: nothing to warm-start from (use a longer --spin-up or no "
                         "--warm-start)")
    return replace(run, case=BASELINE_CASE, strouhal=BASELINE_STROUHAL, stop_time=fork,
                   warm_start=False)


def spin_up_name(run: RunSpec, digest: str) -> str:
    """The spin-up folder of a warm-started run: ``<flow set>_<layout>_s<seed>-<hash>``."""
    from helix_cosim.study.runner import identity_hash, run_identity

    spin = spin_up_run(run)
    h = identity_hash({**run_identity(spin, digest), "spin_up_for": "warm start"})
    return f"{spin.flow_set}_{spin.layout}_s{spin.seed}-{h[:12]}"


def _spin_up_done(folder: Path) -> dict[str, Any] | None:
    """spinup.json of a finished spin-up (run completed, restart file written), else None."""
    try:
        info = json.loads((folder / SPINUP_FILE).read_text())
        status = json.loads((folder / "run.json").read_text()).get("status")
    except (OSError, ValueError):
        return None
    return info if status == "completed" and (folder / RESTART_FILE).is_file() else None


@dataclass
class SpinUps:
    """The spin-ups of one invocation: wall time [s] of each (by folder name) and which
    of them this invocation simulated."""

    wall: dict[str, float]
    simulated: list[str]
    failed: dict[str, str]


class SpinUpFailed(RuntimeError):
    """A spin-up's task ended without a completed run and its restart file; the runs that
    fork from it fail with this error (their Dask dependency)."""


def execute_spin_up(root: str, name: str, scenario: dict[str, Any], code_dir: str,
                    stop_event: str | None, identity: dict[str, Any]) -> dict[str, Any]:
    """The Dask task of one spin-up: simulate it (run_task.execute_run, in
    ``spinups/.partial/<name>``) writing its restart file, write spinup.json, check it and
    move the folder to ``spinups/<name>``. Returns ``restart_file`` (what the forks start
    from, :func:`run_task.execute_run`'s ``spin_up``), ``wall_time_s`` and the worker's
    details; raises SpinUpFailed (with the log's tail) when the spin-up did not complete."""
    base = Path(root) / SPINUP_DIR
    partial, final = base / ".partial" / name, base / name
    result = execute_run(root, name, scenario, code_dir, stop_event,
                         options={"save_restart": str(partial / RESTART_FILE)},
                         base=SPINUP_DIR)  # fmt: skip
    (partial / SPINUP_FILE).write_text(json.dumps(
        {"identity": identity, "wall_time_s": result["wall_time_s"],
         "fork_time_s": float(scenario["simulation"]["stop_time"])}, indent=2))
    if _spin_up_done(partial) is None:
        log = partial / WORKER_LOG
        tail = log.read_text()[-1000:].strip() if log.is_file() else ""
        why = "stopped" if result["stopped"] else f"exit code {result['exit_code']}"
        raise SpinUpFailed(f"spin-up {name} did not complete ({why}): {tail}")
    shutil.rmtree(final, ignore_errors=True)  # an unfinished leftover (finished ones are reused)
    os.replace(partial, final)
    return {**result, "restart_file": str(final / RESTART_FILE)}


def plan_spin_ups(runs: Sequence[RunSpec], root: Path, digest: str,
                  log: Callable[[str], None] = print
                  ) -> tuple[dict[str, RunSpec], SpinUps]:  # fmt: skip
    """The spin-ups that the warm-started ``runs`` need, by folder name, that are not
    finished yet, and the bookkeeping with the finished ones' wall times (spinup.json)."""
    base = Path(root) / SPINUP_DIR
    needed: dict[str, RunSpec] = {}
    for r in runs:
        if r.warm_start:
            needed.setdefault(spin_up_name(r, digest), spin_up_run(r))
    spin_ups, todo = SpinUps({}, [], {}), {}
    for name, spin in needed.items():
        info = _spin_up_done(base / name)
        if info is not None:
            spin_ups.wall[name] = float(info["wall_time_s"])
            log(f"  reuse   spin-up {name} (to t = {spin.stop_time:g} s)")
        else:
            todo[name] = spin
            log(f"  compute spin-up {name} (greedy to t = {spin.stop_time:g} s)")
    return todo, spin_ups


def submit_spin_ups(client: Any, runs: Sequence[RunSpec], root: Path, frozen: Path,
                    digest: str, code_dir: Path, stop_event: str, priority: int,
                    log: Callable[[str], None] = print
                    ) -> tuple[dict[str, Any], dict[Any, str], SpinUps]:  # fmt: skip
    """Submit the spin-ups that ``runs`` need and are not finished as Dask tasks
    (:func:`execute_spin_up`, ahead of every run: ``priority`` and up). Returns, by spin-up
    name, what a fork passes as ``spin_up`` to execute_run (the task's future: a Dask
    dependency; for a finished spin-up its restart file), the futures (future -> name) and
    the bookkeeping (:func:`book_spin_up` completes it)."""
    from helix_cosim.study.runner import run_identity

    todo, spin_ups = plan_spin_ups(runs, root, digest, log)
    arguments: dict[str, Any] = {
        name: {"restart_file": str(Path(root) / SPINUP_DIR / name / RESTART_FILE)}
        for name in spin_ups.wall}
    futures: dict[Any, str] = {}
    for i, (name, spin) in enumerate(todo.items()):
        shutil.rmtree(Path(root) / SPINUP_DIR / ".partial" / name, ignore_errors=True)
        future = client.submit(
            execute_spin_up, str(root), name, spin.scenario_dict(frozen), str(code_dir),
            stop_event, run_identity(spin, digest), key=f"helix-spinup-{name}-{uuid4().hex[:8]}",
            priority=priority + len(todo) - i, pure=False, retries=0)  # fmt: skip
        arguments[name] = future
        futures[future] = name
    return arguments, futures, spin_ups


def book_spin_up(name: str, future: Any, spin_ups: SpinUps,
                 log: Callable[[str], None] = print) -> None:  # fmt: skip
    """Record a spin-up whose task ended: its wall time, or why it failed."""
    try:
        result = future.result()
    except Exception as exc:  # noqa: BLE001 - a failed spin-up fails its forks only
        spin_ups.failed[name] = f"{type(exc).__name__}: {exc}"
        log(f"  spin-up {name}: failed ({spin_ups.failed[name]})")
        return
    spin_ups.wall[name] = float(result["wall_time_s"])
    spin_ups.simulated.append(name)
    log(f"  spin-up {name}: completed ({spin_ups.wall[name]:.0f} s)")


def _restore_wall(root: Path, run: RunSpec, digest: str) -> float:
    """How long the forked run took to restore its restart file [s] (its run.json)."""
    from helix_cosim.study.runner import run_folder_name

    try:
        info = json.loads((Path(root) / "runs" / run_folder_name(run, digest) / "run.json")
                          .read_text())
        return float(info["restart_from"]["restore_wall_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0.0


def wall_time_saved(spin_ups: SpinUps, forked: Sequence[RunSpec], digest: str,
                    root: Path) -> dict[str, Any]:  # fmt: skip
    """The study.json entry of the warm start: each forked run saved its spin-up's wall time
    (it did not simulate [0, t_fork]) less the time it took to restore the restart file;
    the spin-ups simulated now (the restart file's writing included) cost theirs once."""
    gross = sum(spin_ups.wall.get(spin_up_name(r, digest), 0.0) for r in forked)
    restore = sum(_restore_wall(root, r, digest) for r in forked)
    cost = sum(spin_ups.wall[n] for n in spin_ups.simulated)
    return {"spin_ups": dict(spin_ups.wall), "spin_ups_simulated": list(spin_ups.simulated),
            "spin_ups_failed": dict(spin_ups.failed), "forked_runs": len(forked),
            "spin_up_wall_saved_s": gross, "restore_wall_s": restore,
            "spin_up_wall_spent_s": cost, "wall_time_saved_s": gross - restore - cost}
