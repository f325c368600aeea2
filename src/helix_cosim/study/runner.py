"""Run the study's simulations: resumable, one process per run, parallel up to the cores.

Layout of the study folder (default ``results/study``):

* ``study.lock``: held (fcntl.flock) by the study process while it runs; a second study in
  the same folder refuses to start (:class:`StudyBusy`).
* ``study.json``: settings, FMU digest, the runs of the latest settings (``run_ids`` and
  their folders ``run_folders``), one entry per invocation (start, end, wall time, whether
  it was interrupted); written when an invocation ends for any reason.
* ``fmus_<digest>/``: a frozen copy of the FMUs the runs use, so a rebuild of ``fmus/`` in
  the middle of a study cannot mix two model versions. ``fmus_<digest>/code/`` holds the
  ``helix_cosim`` package embedded in the flow FMU: every run's process imports the master
  *and* the physics from there (pythonfmu FMUs run in the master's interpreter and reuse the
  ``helix_cosim`` it has imported), so edits to ``src/`` during a study change nothing.
* ``runs/<run id>-<hash>/``: one complete results folder per run (``timeseries.nc``,
  ``run.json``, ``summary.json``, ``SystemStructure.ssd``, ``flow/``) plus ``case.json``
  (the run's identity, its hash and wall time). The identity is the run's full scenario
  (grid, steps, stop time, controller parameters, seeds, ...) and the FMUs' digest, so any
  setting that changes a result makes a different run in a different folder: a study with
  other settings computes its own runs and never replaces (or deletes) finished ones, and a
  study that goes back to earlier settings finds their runs again. A run is simulated in
  ``runs/.partial/<run id>-<hash>`` and renamed when it completed, so a folder in ``runs/``
  exists only for a finished run.
* ``runs/.failed/<run id>-<hash>/``: the partial results of a failed run (recomputed next
  time); ``runs/.tmp/``: the run processes' temporary files (the FMUs' extraction folders).

Each run is a separate Python process (``python -c WORKER_CODE``), one system per process as
pythonfmu needs; success is judged from the run's ``run.json`` and ``timeseries.nc``
(:func:`completion_problem`), not from the exit code (a pythonfmu 0.7 process may abort at
interpreter exit after finishing, docs/cosim.md). On Linux a run process dies with the study
process (PR_SET_PDEATHSIG), so no orphan writes into a folder a later study owns.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from helix_cosim.study import warm_start
from helix_cosim.study.cases import RunSpec, StudySettings
from helix_cosim.study.progress import RunProgress, StudyProgress

CASE_FILE = "case.json"
STUDY_FILE = "study.json"
LOCK_FILE = "study.lock"
#: how often the scheduler looks for finished run processes [s]
POLL_SECONDS = 0.5
#: how often the scheduler logs a progress line (runs done, rate, ETA) [s]
PROGRESS_SECONDS = 60.0


class StudyBusy(RuntimeError):
    """Another study process holds the study folder's lock."""


class StudyInterrupted(KeyboardInterrupt):
    """The study stopped on SIGINT or SIGTERM (its runs stopped, study.json written);
    ``exit_code`` is 128 + the signal's number."""

    def __init__(self, signum: int) -> None:
        self.exit_code = 128 + signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")


def available_cores() -> int:
    """Cores this process may use (affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


def fmu_digest(fmu_dir: Path) -> str:
    """SHA-256 (16 hex digits) over the names and bytes of every ``*.fmu`` in ``fmu_dir``
    (the bytes include each FMU's modelDescription.xml and so its GUID)."""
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
#: the package's folder inside an FMU
CODE_PREFIX = "resources/helix_cosim/"


def member_target(base: Path, member: str) -> Path:
    """Where archive ``member`` (``resources/helix_cosim/...``) unpacks under ``base``;
    ValueError for a member that would leave ``base`` (``..``, an absolute path: zip-slip)."""
    relative = member[len("resources/") :]
    base = base.resolve()
    target = (base / relative).resolve()
    if relative.startswith(("/", "\\")) or not target.is_relative_to(base) or target == base:
        raise ValueError(f"archive member {member!r} leaves the folder {str(base)!r}: refused")
    return target


def _unpack_code(source: Path, code: Path) -> None:
    """Unpack the ``helix_cosim`` package embedded in FMU ``source`` into ``code``; every
    member is checked before anything is written."""
    with zipfile.ZipFile(source) as z:
        members = [m for m in z.namelist() if m.startswith(CODE_PREFIX) and not m.endswith("/")]
        if not members:
            raise ValueError(f"{source.name} embeds no helix_cosim package")
        targets = [(m, member_target(code, m)) for m in members]
        for m, out in targets:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(z.read(m))
    (code / "SOURCE.txt").write_text(f"helix_cosim package unpacked from {source.name}\n")


def freeze_fmus(fmu_dir: Path, root: Path) -> tuple[Path, str]:
    """Copy the FMUs into ``root/fmus_<digest>`` (once), with the flow FMU's embedded
    ``helix_cosim`` package unpacked into its ``code/``; returns that folder and digest."""
    digest = fmu_digest(fmu_dir)
    target = root / f"fmus_{digest}"
    if not target.is_dir():
        tmp = root / f".fmus_{digest}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        try:
            for f in sorted(Path(fmu_dir).glob("*.fmu")):
                shutil.copy2(f, tmp / f.name)
            source = next((tmp / n for n in CODE_SOURCES if (tmp / n).is_file()), None)
            if source is None:
                raise ValueError(
                    f"fmu_dir {str(fmu_dir)!r}: no flow FMU ({', '.join(CODE_SOURCES)})"
                )
            _unpack_code(source, tmp / "code")
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        os.replace(tmp, target)
    return target, digest


def run_identity(run: RunSpec, digest: str) -> dict[str, Any]:
    """Everything that defines a run's result: the case's fields, its full scenario (without
    the FMU folder) and the FMUs' digest."""
    ident = run.identity()
    ident["scenario"] = run.scenario_identity()
    ident["fmu_digest"] = digest
    return ident


def identity_hash(identity: dict[str, Any]) -> str:
    """SHA-256 (16 hex digits) of an identity."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16]


def run_folder_name(run: RunSpec, digest: str) -> str:
    """The run's folder under ``runs/``: ``<run id>-<first 12 digits of its hash>``."""
    return f"{run.run_id}-{identity_hash(run_identity(run, digest))[:12]}"


def _timeseries_end(path: Path) -> tuple[float, str]:
    """Last time [s] and status attribute of a timeseries.nc (raises if unreadable)."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        t = ds["time"].values
        return (float(t[-1]) if len(t) else -math.inf), str(ds.attrs.get("status", ""))


def completion_problem(folder: Path, expected_hash: str | None = None) -> str | None:
    """Why ``folder`` is not a complete run (None when it is): case.json with the expected
    identity hash (when given), run.json status "completed" at its stop time, and a
    readable timeseries.nc that reaches the stop time (a truncated file is not complete)."""
    try:
        case = json.loads((folder / CASE_FILE).read_text())
        run = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError) as exc:
        return f"no readable {CASE_FILE} and run.json ({type(exc).__name__})"
    if expected_hash is not None and case.get("hash") != expected_hash:
        return "another identity"
    if run.get("status") != "completed":
        return f"status {run.get('status')!r}"
    try:
        stop = float(run["stop_time_s"])
        reached = float(run["simulated_time_s"])
        record = float(run.get("record_interval_s", 0.0))
    except (KeyError, TypeError, ValueError):
        return "run.json lacks its stop and simulated times"
    if reached < stop - 1e-6:
        return f"stopped at t = {reached:g} s of {stop:g} s"
    try:
        t_end, status = _timeseries_end(folder / "timeseries.nc")
    except Exception as exc:  # noqa: BLE001 - h5py/netCDF raise many kinds for a bad file
        return f"timeseries.nc unreadable ({type(exc).__name__}: {exc})".splitlines()[0]
    if t_end < stop - record - 1e-6 or status != "completed":
        return f"timeseries.nc ends at t = {t_end:g} s (status {status!r})"
    return None


def is_complete(folder: Path, expected_hash: str) -> bool:
    """True when ``folder`` holds a completed run with the expected identity hash."""
    return completion_problem(folder, expected_hash) is None


@contextmanager
def study_lock(root: Path) -> Iterator[None]:
    """Hold ``root/study.lock`` (fcntl.flock, released when the process dies, however);
    StudyBusy if another process holds it."""
    fd = os.open(root / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise StudyBusy(
                f"another study (pid {holder}) is running in {root}; wait for it to end"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


@dataclass
class RunOutcome:
    run_id: str
    status: str  # "completed", "skipped" (already complete), "failed"
    wall_time: float
    error: str | None = None
    folder: str = ""  # its folder under runs/ (run id and hash)


#: the program of a run's process: the master and FMUs from the frozen package on PYTHONPATH.
#: argv: scenario.json, results folder, the study process's pid. On Linux the process gets
#: SIGKILL when the study process dies (and exits at once if it already has).
WORKER_CODE = """
import os, sys, json
if sys.platform.startswith("linux"):
    import ctypes, signal
    ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    if os.getppid() != int(sys.argv[3]):
        os._exit(1)
from pathlib import Path
from helix_cosim.cosim import fmu_unit
from helix_cosim.cosim.runner import run_system
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.cosim.wiring import build_system
from helix_cosim.study.warm_start import worker_options
raw = json.loads(Path(sys.argv[1]).read_text())
code = 0
try:
    system = build_system(scenario_from_dict(raw, source=sys.argv[1]))
    run_system(system, Path(sys.argv[2]), progress=False, **worker_options(Path(sys.argv[2])))
except BaseException as exc:
    print(f"run failed: {type(exc).__name__}: {exc}", file=sys.stderr)
    code = getattr(exc, "exit_code", 1)
fmu_unit._cleanup()  # the FMUs' extraction folders (os._exit skips atexit)
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)  # skip interpreter teardown: pythonfmu 0.7 may abort there (docs/cosim.md)
"""
WORKER_LOG = "worker.log"
SCENARIO_FILE = "scenario.json"


def _child_env(code_dir: Path, tmp: Path) -> dict[str, str]:
    """The run process's environment: the frozen package first on the path; temporary files
    in ``tmp`` (removed after the run, even if the process was killed); one BLAS thread
    (OpenBLAS workers left spinning after a small matrix product stole the second core from
    numba: an LES step of 119 ms took 71 ms with OPENBLAS_NUM_THREADS=1, measured on 2
    cores); numba's own default is one thread per flow model."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(code_dir)
    env["TMPDIR"] = str(tmp)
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
    folder: str  # the run's folder name under runs/


def _start(run: RunSpec, root: Path, frozen: Path, digest: str, code_dir: Path) -> _Active:
    """Prepare ``runs/.partial/<folder>`` and start the run's process."""
    name = run_folder_name(run, digest)
    partial = root / "runs" / ".partial" / name
    tmp = root / "runs" / ".tmp" / name
    for d in (partial, tmp):
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
    (partial / SCENARIO_FILE).write_text(json.dumps(run.scenario_dict(frozen), indent=2))
    warm_start.write_options(run, partial, root, digest)
    log = (partial / WORKER_LOG).open("w")
    proc = subprocess.Popen(
        [sys.executable, "-c", WORKER_CODE, str(partial / SCENARIO_FILE), str(partial),
         str(os.getpid())],
        cwd=str(root),
        env=_child_env(code_dir, tmp),
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    return _Active(run, proc, log, time.perf_counter(), run_identity(run, digest), name)


def _run_progress(active: _Active, root: Path) -> RunProgress:
    """How far a running run is, from the run.json its process refreshes."""
    try:
        info = json.loads((root / "runs" / ".partial" / active.folder / "run.json").read_text())
        simulated = float(info.get("simulated_time_s", 0.0))
    except (OSError, ValueError, TypeError):  # not written yet
        simulated = 0.0
    return RunProgress(time.perf_counter() - active.started, simulated)


def _set_aside(folder: Path, failed_root: Path) -> None:
    """Move a folder that is not a finished run to ``failed_root`` (replacing the previous
    failed attempt of the same run there)."""
    target = failed_root / folder.name
    shutil.rmtree(target, ignore_errors=True)
    failed_root.mkdir(parents=True, exist_ok=True)
    os.replace(folder, target)


def _finish(active: _Active, root: Path) -> RunOutcome:
    """Judge a finished process by its results; move the folder to runs/ or runs/.failed.
    A finished run is never replaced: the folder name holds the identity's hash."""
    active.log.close()
    run = active.run
    runs = root / "runs"
    partial = runs / ".partial" / active.folder
    shutil.rmtree(runs / ".tmp" / active.folder, ignore_errors=True)
    wall = time.perf_counter() - active.started
    h = identity_hash(active.identity)
    case = {"run_id": run.run_id, "hash": h, "identity": active.identity, "status": "failed",
            "wall_time_s": wall, "error": None, "exit_code": active.proc.returncode}
    (partial / CASE_FILE).write_text(json.dumps(case, indent=2))  # completion_problem reads it
    problem = completion_problem(partial, h)
    if problem is None:
        case["status"] = "completed"
    else:
        try:
            info = json.loads((partial / "run.json").read_text())
        except (OSError, ValueError):
            info = {}
        log_path = partial / WORKER_LOG
        log_tail = log_path.read_text()[-2000:].strip() if log_path.is_file() else ""
        case["error"] = info.get("error") or (
            f"{problem}; exit code {active.proc.returncode}: {log_tail}"
        )
    (partial / CASE_FILE).write_text(json.dumps(case, indent=2))
    final = runs / active.folder
    if problem is not None:
        _set_aside(partial, runs / ".failed")
        return RunOutcome(run.run_id, "failed", wall, case["error"], active.folder)
    if final.exists():  # an unfinished leftover of the same identity (a finished one is reused)
        _set_aside(final, runs / ".failed")
    os.replace(partial, final)
    return RunOutcome(run.run_id, "completed", wall, None, active.folder)


def _update_study_file(
    root: Path,
    settings: StudySettings,
    digest: str,
    entry: dict[str, Any],
    folders: dict[str, str],
    note: str,
) -> None:
    """Record an invocation in study.json (atomically); ``folders``: run id -> folder."""
    path = root / STUDY_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        data = {"invocations": []}
    if data.get("settings") == settings.to_dict() and data.get("fmu_digest") == digest:
        old = dict(zip(data.get("run_ids", []), data.get("run_folders", []), strict=False))
        folders = {**old, **folders}  # same study, more runs
    ids = sorted(folders)
    data.update(
        {
            "settings": settings.to_dict(),
            "fmu_digest": digest,
            "run_ids": ids,
            "run_folders": [folders[i] for i in ids],
            "note": note or data.get("note", ""),
        }
    )
    data.setdefault("invocations", []).append(entry)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def _run_folders(base: Path, run_id: str) -> list[str]:
    """Folders in ``base`` of run ``run_id`` under any identity: ``<run id>-<hash>``, and
    ``<run id>`` of a study version before the hashed folders."""
    if not base.is_dir():
        return []
    return sorted(
        p.name
        for p in base.iterdir()
        if p.is_dir()
        and (p.name == run_id
             or (p.name.startswith(run_id + "-") and p.name[len(run_id) + 1 :].isalnum()))
    )


def _plan(runs: Sequence[RunSpec], root: Path, digest: str) -> tuple[list[RunSpec], list[str]]:
    """The runs to compute and one line per run: what is reused, what will be computed and
    why (never run, an incomplete attempt, other settings whose runs are kept)."""
    base = root / "runs"
    todo, lines = [], []
    for r in runs:
        name = run_folder_name(r, digest)
        problem = completion_problem(base / name, identity_hash(run_identity(r, digest)))
        if problem is None:
            lines.append(f"  reuse   {name}")
            continue
        todo.append(r)
        others = [n for n in _run_folders(base, r.run_id) if n != name]
        if (base / name).exists():
            why = f"the previous attempt is incomplete: {problem}"
        elif others:
            why = f"new settings or FMUs; kept: {', '.join(others)}"
        else:
            why = "not run yet"
        lines.append(f"  compute {name} ({why})")
    return todo, lines


def _invocation(started: float, n_workers: int, outcomes: list[RunOutcome],
                interrupted: bool) -> dict[str, Any]:
    """The study.json entry of one invocation."""
    ended = time.time()
    return {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(started)),
        "ended": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(ended)),
        "wall_time_s": ended - started,
        "workers": n_workers,
        "simulated": [o.run_id for o in outcomes if o.status == "completed"],
        "failed": [o.run_id for o in outcomes if o.status == "failed"],
        "interrupted": interrupted,
    }


def _stop(active: list[_Active]) -> None:
    """Stop the run processes still going (SIGTERM: they write 'interrupted' and exit)."""
    for a in active:
        if a.proc.poll() is None:
            a.proc.terminate()
    for a in active:
        try:
            a.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            a.proc.kill()
            a.proc.wait()
        a.log.close()


def run_study(
    runs: Sequence[RunSpec],
    root: Path,
    fmu_dir: Path,
    *,
    workers: int | None = None,
    note: str = "",
    freeze_code: bool = True,
    log: Callable[[str], None] = print,
    on_completed: Callable[[RunOutcome], None] | None = None,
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
        on_completed: called with the outcome of each run as soon as it completed (e.g. to
            write its compact record); an exception there is logged, the study goes on.
    Returns the outcome of every run, in completion order. Raises StudyBusy when another
    study holds ``root``, ValueError for bad arguments, StudyInterrupted after SIGINT or
    SIGTERM (study.json records the invocation).
    """
    if not runs:
        raise ValueError("runs is empty: nothing to simulate")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    root = Path(root).resolve()  # the run processes work in root: absolute paths only
    root.mkdir(parents=True, exist_ok=True)
    with study_lock(root):
        return _run_locked(runs, root, Path(fmu_dir).resolve(), workers, note, freeze_code, log,
                           on_completed)  # fmt: skip


def _run_locked(
    runs: Sequence[RunSpec],
    root: Path,
    fmu_dir: Path,
    workers: int | None,
    note: str,
    freeze_code: bool,
    log: Callable[[str], None],
    on_completed: Callable[[RunOutcome], None] | None = None,
) -> list[RunOutcome]:
    """run_study with the study folder locked."""
    settings = runs[0].settings
    frozen, digest = freeze_fmus(fmu_dir, root)
    if freeze_code:
        code_dir = frozen / "code"
    else:
        import helix_cosim

        code_dir = Path(helix_cosim.__file__).resolve().parents[1]
        digest += "-live"  # not the FMUs' code: never mistaken for a frozen run
    shutil.rmtree(root / "runs" / ".tmp", ignore_errors=True)  # of killed runs; we hold the lock
    todo, plan = _plan(runs, root, digest)
    n_workers = min(workers or available_cores(), max(1, len(todo)))
    log(
        f"study: {len(runs)} runs, {len(runs) - len(todo)} already complete, "
        f"{len(todo)} to simulate on {n_workers} process(es); FMUs {digest}"
    )
    for line in plan:
        log(line)
    started = time.time()
    outcomes = [
        RunOutcome(r.run_id, "skipped", 0.0, folder=run_folder_name(r, digest))
        for r in runs
        if r not in todo
    ]
    queue, active = list(todo), []
    progress = StudyProgress(
        {r.run_id: r.stop_time for r in todo},
        {r.run_id: f"{r.flow_set}_{r.layout}" for r in todo},
        n_workers,
    )
    next_progress = time.perf_counter() + PROGRESS_SECONDS

    def _terminate(signum: int, frame: Any) -> None:  # SIGTERM: stop like Ctrl-C
        raise StudyInterrupted(signum)

    previous = signal.signal(signal.SIGTERM, _terminate)
    interrupted = True
    spin_ups = None
    try:
        if any(r.warm_start for r in todo):  # the greedy spin-ups the forks start from
            spin_ups = warm_start.prepare_spin_ups(todo, root, frozen, digest, code_dir,
                                                   n_workers, log)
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
                if on_completed is not None and out.status == "completed":
                    try:
                        on_completed(out)
                    except Exception as exc:  # noqa: BLE001 - a finished run must not stop the rest
                        log(f"  {out.run_id}: after-run step failed: {type(exc).__name__}: {exc}")
            if time.perf_counter() > next_progress and active:
                log(progress.line({a.run.run_id: _run_progress(a, root) for a in active}))
                next_progress = time.perf_counter() + PROGRESS_SECONDS
        interrupted = False
    except StudyInterrupted:
        raise
    except KeyboardInterrupt:
        raise StudyInterrupted(signal.SIGINT) from None
    finally:  # interrupted: stop the runs still going; their partial folders are redone
        signal.signal(signal.SIGTERM, previous)
        _stop(active)
        entry = _invocation(started, n_workers, outcomes, interrupted)
        if spin_ups is not None:
            done = {o.run_id for o in outcomes if o.status == "completed"}
            entry["warm_start"] = saved = warm_start.wall_time_saved(
                spin_ups, [r for r in todo if r.warm_start and r.run_id in done], digest, root)
            log(f"study: warm start: {saved['forked_runs']} run(s) forked from "
                f"{len(spin_ups.wall)} spin-up(s); wall time saved "
                f"{saved['wall_time_saved_s'] / 60:.1f} min (spin-ups skipped "
                f"{saved['spin_up_wall_saved_s'] / 60:.1f} min, restores "
                f"{saved['restore_wall_s'] / 60:.1f} min, spin-ups simulated now "
                f"{saved['spin_up_wall_spent_s'] / 60:.1f} min)")
        _update_study_file(
            root,
            settings,
            digest,
            entry,
            {r.run_id: run_folder_name(r, digest) for r in runs},
            note,
        )
    return outcomes
