"""Run the study's simulations: resumable, one process per run, parallel up to the cores.

Layout of the study folder (default ``results/study``):

* ``study.json``: settings, FMU digest, one entry per invocation (start, end, wall time).
* ``fmus_<digest>/``: a frozen copy of the FMUs the runs use, so a rebuild of ``fmus/`` in
  the middle of a study cannot mix two model versions; the digest is part of every run's
  identity, so changed FMUs make the runs compute again. ``fmus_<digest>/code/`` holds the
  ``helix_cosim`` package embedded in the flow FMU: every run's process imports the master
  *and* the physics from there (pythonfmu FMUs run in the master's interpreter and reuse the
  ``helix_cosim`` it has imported), so edits to ``src/`` during a study change nothing.
* ``runs/<run id>/``: one complete results folder per run (``timeseries.nc``, ``run.json``,
  ``summary.json``, ``SystemStructure.ssd``, ``flow/``) plus ``case.json`` (the run's
  identity, its hash and wall time). A run is simulated in ``runs/.partial/<run id>`` and
  renamed when it completed, so ``runs/<run id>`` exists only for finished runs and an
  interrupted study continues with the runs that are missing.
* ``runs/.failed/<run id>/``: the partial results of a failed run (recomputed next time).

Each run is a separate Python process (``python -c WORKER_CODE``), one system per process as
pythonfmu needs; success is judged from the run's ``run.json``, not from the exit code (a
pythonfmu 0.7 process may abort at interpreter exit after finishing, docs/cosim.md).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from helix_cosim.study.cases import RunSpec, StudySettings
from helix_cosim.study.progress import RunProgress, StudyProgress

CASE_FILE = "case.json"
STUDY_FILE = "study.json"
#: how often the scheduler looks for finished run processes [s]
POLL_SECONDS = 0.5
#: how often the scheduler logs a progress line (runs done, rate, ETA) [s]
PROGRESS_SECONDS = 60.0


def available_cores() -> int:
    """Cores this process may use (affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


def fmu_digest(fmu_dir: Path) -> str:
    """SHA-256 (16 hex digits) over the names and bytes of every ``*.fmu`` in ``fmu_dir``."""
    files = sorted(Path(fmu_dir).glob("*.fmu"))
    if not files:
        raise ValueError(f"fmu_dir {str(fmu_dir)!r} holds no .fmu files (run make fmus)")
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


#: flow FMUs whose embedded package becomes the study's code, first found wins
CODE_SOURCES = ("HelixFlow2T.fmu", "HelixFlow1T.fmu")


def freeze_fmus(fmu_dir: Path, root: Path) -> tuple[Path, str]:
    """Copy the FMUs into ``root/fmus_<digest>`` (once), with the flow FMU's embedded
    ``helix_cosim`` package unpacked into its ``code/``; returns that folder and digest."""
    digest = fmu_digest(fmu_dir)
    target = root / f"fmus_{digest}"
    if not target.is_dir():
        tmp = root / f".fmus_{digest}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for f in sorted(Path(fmu_dir).glob("*.fmu")):
            shutil.copy2(f, tmp / f.name)
        source = next((tmp / n for n in CODE_SOURCES if (tmp / n).is_file()), None)
        if source is None:
            raise ValueError(f"fmu_dir {str(fmu_dir)!r}: no flow FMU ({', '.join(CODE_SOURCES)})")
        with zipfile.ZipFile(source) as z:
            members = [m for m in z.namelist() if m.startswith("resources/helix_cosim/")]
            if not members:
                raise ValueError(f"{source.name} embeds no helix_cosim package")
            for m in members:
                out = tmp / "code" / m[len("resources/") :]
                if m.endswith("/"):
                    continue
                out.parent.mkdir(parents=True, exist_ok=True)
                out.write_bytes(z.read(m))
        (tmp / "code" / "SOURCE.txt").write_text(
            f"helix_cosim package unpacked from {source.name}\n"
        )
        os.replace(tmp, target)
    return target, digest


def run_identity(run: RunSpec, digest: str) -> dict[str, Any]:
    ident = run.identity()
    ident["fmu_digest"] = digest
    return ident


def identity_hash(identity: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16]


def is_complete(folder: Path, expected_hash: str) -> bool:
    """True when ``folder`` holds a completed run with the expected identity hash."""
    try:
        case = json.loads((folder / CASE_FILE).read_text())
        run = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return False
    return (
        case.get("hash") == expected_hash
        and run.get("status") == "completed"
        and (folder / "timeseries.nc").is_file()
    )


@dataclass
class RunOutcome:
    run_id: str
    status: str  # "completed", "skipped" (already complete), "failed"
    wall_time: float
    error: str | None = None


#: the program of a run's process: the master and FMUs from the frozen package on PYTHONPATH
WORKER_CODE = """
import os, sys, json
from pathlib import Path
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
raw = json.loads(Path(sys.argv[1]).read_text())
code = 0
try:
    run_scenario(scenario_from_dict(raw, source=sys.argv[1]), output_dir=sys.argv[2],
                 progress=False)
except Exception as exc:
    print(f"run failed: {type(exc).__name__}: {exc}", file=sys.stderr)
    code = 1
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)  # skip interpreter teardown: pythonfmu 0.7 may abort there (docs/cosim.md)
"""
WORKER_LOG = "worker.log"
SCENARIO_FILE = "scenario.json"


def _child_env(code_dir: Path) -> dict[str, str]:
    """The run process's environment: the frozen package first on the path; one BLAS thread
    (spinning OpenBLAS workers stole the second core from numba, DESIGN.md); numba's own
    default is one thread per flow model."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(code_dir)
    env["OPENBLAS_NUM_THREADS"] = "1"
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("MKL_NUM_THREADS", "1")
    return env


@dataclass
class _Active:
    run: RunSpec
    proc: subprocess.Popen
    log: Any
    started: float
    identity: dict[str, Any]


def _start(run: RunSpec, root: Path, frozen: Path, digest: str, code_dir: Path) -> _Active:
    """Prepare ``runs/.partial/<run id>`` and start the run's process."""
    partial = root / "runs" / ".partial" / run.run_id
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    (partial / SCENARIO_FILE).write_text(json.dumps(run.scenario_dict(frozen), indent=2))
    log = (partial / WORKER_LOG).open("w")
    proc = subprocess.Popen(
        [sys.executable, "-c", WORKER_CODE, str(partial / SCENARIO_FILE), str(partial.parent)],
        cwd=str(root),
        env=_child_env(code_dir),
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    return _Active(run, proc, log, time.perf_counter(), run_identity(run, digest))


def _run_progress(active: _Active, root: Path) -> RunProgress:
    """How far a running run is, from the run.json its process refreshes."""
    try:
        info = json.loads((root / "runs" / ".partial" / active.run.run_id / "run.json").read_text())
        simulated = float(info.get("simulated_time_s", 0.0))
    except (OSError, ValueError, TypeError):  # not written yet
        simulated = 0.0
    return RunProgress(time.perf_counter() - active.started, simulated)


def _finish(active: _Active, root: Path) -> RunOutcome:
    """Judge a finished process by its run.json; move the folder to runs/ or runs/.failed."""
    active.log.close()
    run = active.run
    runs = root / "runs"
    partial = runs / ".partial" / run.run_id
    wall = time.perf_counter() - active.started
    try:
        info = json.loads((partial / "run.json").read_text())
    except (OSError, ValueError):
        info = {}
    status = (
        "completed"
        if (info.get("status") == "completed" and (partial / "timeseries.nc").is_file())
        else "failed"
    )
    error = None
    if status == "failed":
        log_tail = (
            (partial / WORKER_LOG).read_text()[-2000:] if (partial / WORKER_LOG).is_file() else ""
        )
        error = info.get("error") or f"exit code {active.proc.returncode}: {log_tail.strip()}"
    case = {
        "run_id": run.run_id,
        "hash": identity_hash(active.identity),
        "identity": active.identity,
        "status": status,
        "wall_time_s": wall,
        "error": error,
        "exit_code": active.proc.returncode,
    }
    (partial / CASE_FILE).write_text(json.dumps(case, indent=2))
    if status != "completed":
        failed = runs / ".failed" / run.run_id
        shutil.rmtree(failed, ignore_errors=True)
        failed.parent.mkdir(parents=True, exist_ok=True)
        os.replace(partial, failed)
        return RunOutcome(run.run_id, "failed", wall, error)
    final = runs / run.run_id
    if final.exists():  # a stale run of another identity
        shutil.rmtree(final)
    os.replace(partial, final)
    return RunOutcome(run.run_id, "completed", wall)


def _update_study_file(
    root: Path,
    settings: StudySettings,
    digest: str,
    entry: dict[str, Any],
    run_ids: list[str],
    note: str,
) -> None:
    path = root / STUDY_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        data = {"invocations": []}
    if data.get("settings") == settings.to_dict() and data.get("fmu_digest") == digest:
        run_ids = sorted(set(run_ids) | set(data.get("run_ids", [])))  # same study, more runs
    data.update(
        {
            "settings": settings.to_dict(),
            "fmu_digest": digest,
            "run_ids": run_ids,
            "note": note or data.get("note", ""),
        }
    )
    data.setdefault("invocations", []).append(entry)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def run_study(
    runs: Sequence[RunSpec],
    root: Path,
    fmu_dir: Path,
    *,
    workers: int | None = None,
    note: str = "",
    freeze_code: bool = True,
    log: Callable[[str], None] = print,
) -> list[RunOutcome]:
    """Run every missing run of ``runs`` into ``root`` (see the module docstring).

    Args:
        runs: the runs (``cases.study_runs``); they share one StudySettings.
        root: the study folder.
        fmu_dir: folder with the built FMUs (copied into ``root`` first).
        workers: parallel processes (None: the available cores; never more than the runs).
        note: free text stored in ``study.json`` and the report (e.g. the model's
            calibration state).
        freeze_code: run the package embedded in the flow FMU (default); False: the
            ``helix_cosim`` this process imported (tests: its numba cache is warm, a frozen
            copy compiles the LES kernels once, ~40 s).
        log: progress messages.
    Returns the outcome of every run, in completion order.
    """
    if not runs:
        raise ValueError("runs is empty: nothing to simulate")
    settings = runs[0].settings
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    root = Path(root).resolve()  # the run processes work in root: absolute paths only
    root.mkdir(parents=True, exist_ok=True)
    frozen, digest = freeze_fmus(Path(fmu_dir).resolve(), root)
    if freeze_code:
        code_dir = frozen / "code"
    else:
        import helix_cosim

        code_dir = Path(helix_cosim.__file__).resolve().parents[1]
        digest += "-live"  # not the FMUs' code: never mistaken for a frozen run
    todo = [
        r
        for r in runs
        if not is_complete(root / "runs" / r.run_id, identity_hash(run_identity(r, digest)))
    ]
    n_workers = min(workers or available_cores(), max(1, len(todo)))
    log(
        f"study: {len(runs)} runs, {len(runs) - len(todo)} already complete, "
        f"{len(todo)} to simulate on {n_workers} process(es); FMUs {digest}"
    )
    started = time.time()
    outcomes = [RunOutcome(r.run_id, "skipped", 0.0) for r in runs if r not in todo]
    queue, active = list(todo), []
    progress = StudyProgress(
        {r.run_id: r.stop_time for r in todo},
        {r.run_id: f"{r.flow_set}_{r.layout}" for r in todo},
        n_workers,
    )
    next_progress = time.perf_counter() + PROGRESS_SECONDS

    def _terminate(signum: int, frame: Any) -> None:  # SIGTERM: stop like Ctrl-C
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        while queue or active:
            while queue and len(active) < n_workers:
                active.append(_start(queue.pop(0), root, frozen, digest, code_dir))
            time.sleep(POLL_SECONDS)
            for a in [a for a in active if a.proc.poll() is not None]:
                active.remove(a)
                out = _finish(a, root)
                outcomes.append(out)
                progress.finish(out.run_id, out.wall_time, out.status == "completed")
                done = sum(o.status != "skipped" for o in outcomes)
                msg = f"  [{done}/{len(todo)}] {out.run_id}: {out.status} ({out.wall_time:.0f} s)"
                log(msg + (f": {out.error}" if out.error else ""))
            if time.perf_counter() > next_progress and active:
                log(progress.line({a.run.run_id: _run_progress(a, root) for a in active}))
                next_progress = time.perf_counter() + PROGRESS_SECONDS
    finally:  # interrupted: stop the runs still going; their partial folders are redone
        signal.signal(signal.SIGTERM, previous)
        for a in active:
            a.proc.terminate()
            a.proc.wait()
            a.log.close()
    ended = time.time()
    _update_study_file(
        root,
        settings,
        digest,
        {
            "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(started)),
            "ended": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(ended)),
            "wall_time_s": ended - started,
            "workers": n_workers,
            "simulated": [o.run_id for o in outcomes if o.status == "completed"],
            "failed": [o.run_id for o in outcomes if o.status == "failed"],
        },
        [r.run_id for r in runs],
        note,
    )
    return outcomes
