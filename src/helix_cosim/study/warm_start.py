"""Warm start of the study: one greedy spin-up per inflow and layout, every case forks from it.

Without a warm start every run simulates its spin-up (the flow developing over the rotors)
itself, on the same inflow as every other case of its seed. With ``helix-cosim study
--warm-start`` (:attr:`RunSpec.warm_start`) the runner first simulates, per distinct spin-up,
the greedy run of that seed and layout up to :attr:`RunSpec.fork_time` and keeps its restart
file (cosim/restart.py); every warm-started case then starts from that file at the fork time,
with its own controller taking over there (docs/cosim.md "Restart files").

Layout under the study folder::

    spinups/<flow set>_<layout>_s<seed>-<hash>/   the spin-up's results folder, restart.h5
                                                 and spinup.json (identity, wall time)
    spinups/.partial/...                          a spin-up in progress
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
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from helix_cosim.study.cases import BASELINE_CASE, BASELINE_STROUHAL, RunSpec

SPINUP_DIR = "spinups"
SPINUP_FILE = "spinup.json"
RESTART_FILE = "restart.h5"
#: in a run's folder: the restart file to fork from, or where to write one (spin-ups)
OPTIONS_FILE = "warm_start.json"
POLL_SECONDS = 0.5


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


def restart_file(root: Path, run: RunSpec, digest: str) -> Path:
    """The restart file a warm-started run forks from."""
    return Path(root) / SPINUP_DIR / spin_up_name(run, digest) / RESTART_FILE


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


def write_options(run: RunSpec, folder: Path, root: Path, digest: str) -> None:
    """Tell the run's process (WORKER_CODE) to fork from its spin-up's restart file."""
    if run.warm_start:
        (Path(folder) / OPTIONS_FILE).write_text(json.dumps(
            {"restart_from": str(restart_file(root, run, digest))}))


def worker_options(folder: Path) -> dict[str, Path]:
    """run_system keywords of the run in ``folder``: ``restart_from`` / ``save_restart``
    from its warm_start.json (none for a cold run)."""
    path = Path(folder) / OPTIONS_FILE
    if not path.is_file():
        return {}
    return {k: Path(v) for k, v in json.loads(path.read_text()).items()
            if k in ("restart_from", "save_restart")}


def prepare_spin_ups(runs: Sequence[RunSpec], root: Path, frozen: Path, digest: str,
                     code_dir: Path, workers: int,
                     log: Callable[[str], None] = print) -> SpinUps:
    """Simulate the spin-ups that the warm-started ``runs`` need and that are not finished
    yet (up to ``workers`` at once, each in its own process like a run). A failed spin-up is
    reported in ``failed``; its cases then fail on the missing restart file."""
    from helix_cosim.study.runner import WORKER_CODE, WORKER_LOG, _child_env, run_identity

    base = Path(root) / SPINUP_DIR
    needed: dict[str, RunSpec] = {}
    for r in runs:
        if r.warm_start:
            needed.setdefault(spin_up_name(r, digest), spin_up_run(r))
    wall, simulated, failed = {}, [], {}
    todo = []
    for name, spin in needed.items():
        info = _spin_up_done(base / name)
        if info is not None:
            wall[name] = float(info["wall_time_s"])
            log(f"  reuse   spin-up {name} (to t = {spin.stop_time:g} s)")
        else:
            todo.append((name, spin))
            log(f"  compute spin-up {name} (greedy to t = {spin.stop_time:g} s)")
    active: list[tuple[str, RunSpec, subprocess.Popen, Any, float]] = []
    try:
        while todo or active:
            while todo and len(active) < workers:
                name, spin = todo.pop(0)
                partial, tmp = base / ".partial" / name, base / ".tmp" / name
                for d in (partial, tmp):
                    shutil.rmtree(d, ignore_errors=True)
                    d.mkdir(parents=True)
                scenario = partial / "scenario.json"
                scenario.write_text(json.dumps(spin.scenario_dict(frozen), indent=2))
                (partial / OPTIONS_FILE).write_text(json.dumps(
                    {"save_restart": str(partial / RESTART_FILE)}))
                log_file = (partial / WORKER_LOG).open("w")
                proc = subprocess.Popen(
                    [sys.executable, "-c", WORKER_CODE, str(scenario), str(partial),
                     str(os.getpid())], cwd=str(root), env=_child_env(code_dir, tmp),
                    stdout=log_file, stderr=subprocess.STDOUT)
                active.append((name, spin, proc, log_file, time.perf_counter()))
            time.sleep(POLL_SECONDS)
            for item in [a for a in active if a[2].poll() is not None]:
                active.remove(item)
                name, spin, proc, log_file, started = item
                log_file.close()
                seconds = time.perf_counter() - started
                partial = base / ".partial" / name
                shutil.rmtree(base / ".tmp" / name, ignore_errors=True)
                (partial / SPINUP_FILE).write_text(json.dumps(
                    {"identity": run_identity(spin, digest), "wall_time_s": seconds,
                     "fork_time_s": spin.stop_time}, indent=2))
                if _spin_up_done(partial) is None:
                    tail = (partial / WORKER_LOG).read_text()[-1000:].strip()
                    failed[name] = f"exit code {proc.returncode}: {tail}"
                    log(f"  spin-up {name}: failed ({failed[name]})")
                    continue
                shutil.rmtree(base / name, ignore_errors=True)
                os.replace(partial, base / name)
                wall[name] = seconds
                simulated.append(name)
                log(f"  spin-up {name}: completed ({seconds:.0f} s)")
    finally:
        for _, _, proc, log_file, _ in active:  # interrupted: stop the spin-ups still going
            if proc.poll() is None:
                proc.terminate()
                proc.wait()
            log_file.close()
    return SpinUps(wall, simulated, failed)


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
