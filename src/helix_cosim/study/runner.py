"""Run the study's simulations on Dask: resumable, one process per run, parallel on a local
or an existing cluster.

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

The runs are Dask tasks (``dask.distributed``): by default on a LocalCluster of
single-threaded worker processes on this machine (``workers`` of them, the available cores),
or on an existing cluster by its scheduler's address (:mod:`helix_cosim.study.cluster`). Each
task starts the run as a separate Python process (``python -c WORKER_CODE``,
:mod:`helix_cosim.study.run_task`), one system per process as pythonfmu needs, on the frozen
code; success is judged here, in the study process, from the run's ``run.json`` and
``timeseries.nc`` (:func:`completion_problem`), not from the exit code (a pythonfmu 0.7
process may abort at interpreter exit after finishing, docs/cosim.md). A run's failure (its
process, or its task: a worker that died) fails that run only. On Linux a run process dies
with its worker and the local workers with the study process, so no orphan writes into a
folder a later study owns; on SIGINT/SIGTERM the study stops its runs (each writes status
"interrupted") before it writes study.json.

With the warm start (``RunSpec.warm_start``, study/warm_start.py) the greedy spin-ups are
tasks too, in ``spinups/``, submitted ahead of the runs; a fork's task depends on its
spin-up's task (it gets that task's result, the restart file, as an argument), so it starts
after it, and fails with it. study.json's invocation entry keeps the wall time saved
(``warm_start``).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import math
import os
import shutil
import signal
import time
import uuid
import zipfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from helix_cosim.study import warm_start
from helix_cosim.study.cases import RunSpec, StudySettings
from helix_cosim.study.cluster import open_client, scheduler_address_problem, worker_threads
from helix_cosim.study.progress import RunProgress, StudyProgress
from helix_cosim.study.run_task import (  # noqa: F401 - WORKER_CODE: the runs' program
    SCENARIO_FILE,
    STOP_GRACE_SECONDS,
    WORKER_CODE,
    WORKER_LOG,
    execute_run,
)

CASE_FILE = "case.json"
STUDY_FILE = "study.json"
LOCK_FILE = "study.lock"
#: how often the study looks for finished runs' tasks [s]
POLL_SECONDS = 0.5
#: how often the study logs a progress line (runs done, rate, ETA) [s]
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


def _run_progress(root: Path, folder: str) -> RunProgress | None:
    """How far a run is, from the run.json its process refreshes (None: its task has not
    started, i.e. made the run's partial folder, which the study cleared before submitting;
    0 s while its process loads the FMUs)."""
    partial = root / "runs" / ".partial" / folder
    if not partial.is_dir():
        return None
    try:
        info = json.loads((partial / "run.json").read_text())
        return RunProgress(float(info.get("wall_time_s", 0.0)),
                           float(info.get("simulated_time_s", 0.0)))  # fmt: skip
    except (OSError, ValueError, TypeError):  # not written yet, or being replaced
        return RunProgress(0.0, 0.0)


def _set_aside(folder: Path, failed_root: Path) -> None:
    """Move a folder that is not a finished run to ``failed_root`` (replacing the previous
    failed attempt of the same run there)."""
    target = failed_root / folder.name
    shutil.rmtree(target, ignore_errors=True)
    failed_root.mkdir(parents=True, exist_ok=True)
    os.replace(folder, target)


def _finish(run: RunSpec, root: Path, digest: str, result: dict[str, Any] | None,
            task_error: str | None = None) -> RunOutcome:  # fmt: skip
    """Judge a run whose task ended by its results; move the folder to runs/ or runs/.failed.
    ``result``: what the task returned (:func:`run_task.execute_run`), None when the task
    itself failed with ``task_error`` (e.g. its worker died). A finished run is never
    replaced: the folder name holds the identity's hash."""
    name = run_folder_name(run, digest)
    runs = root / "runs"
    partial = runs / ".partial" / name
    shutil.rmtree(runs / ".tmp" / name, ignore_errors=True)
    identity = run_identity(run, digest)
    h = identity_hash(identity)
    wall = float(result["wall_time_s"]) if result else 0.0
    exit_code = result["exit_code"] if result else None
    case = {"run_id": run.run_id, "hash": h, "identity": identity, "status": "failed",
            "wall_time_s": wall, "error": None, "exit_code": exit_code,
            "worker": {k: result[k] for k in ("host", "worker_pid") if k in result}
            if result else None}  # fmt: skip
    if not partial.is_dir():  # the task never started its run
        error = task_error or "the run's folder was never made"
        return RunOutcome(run.run_id, "failed", wall, error, name)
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
        case["error"] = info.get("error") or task_error or (
            f"{problem}; exit code {exit_code}: {log_tail}"
        )
    (partial / CASE_FILE).write_text(json.dumps(case, indent=2))
    final = runs / name
    if problem is not None:
        _set_aside(partial, runs / ".failed")
        return RunOutcome(run.run_id, "failed", wall, case["error"], name)
    if final.exists():  # an unfinished leftover of the same identity (a finished one is reused)
        _set_aside(final, runs / ".failed")
    os.replace(partial, final)
    return RunOutcome(run.run_id, "completed", wall, None, name)


def _task_result(future: Any) -> tuple[dict[str, Any] | None, str | None]:
    """A finished future's result, or None and why its task failed (the worker died
    repeatedly: KilledWorker; the task raised; it was cancelled)."""
    try:
        return future.result(), None
    except Exception as exc:  # noqa: BLE001 - every task failure is one failed run
        return None, f"dask task failed: {type(exc).__name__}: {exc}".splitlines()[0]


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


def run_study(
    runs: Sequence[RunSpec],
    root: Path,
    fmu_dir: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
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
        workers: worker processes of the local Dask cluster (None: the available cores;
            never more than the runs); ignored with ``scheduler``.
        scheduler: address (``tcp://host:port``) of an existing Dask cluster to run on, whose
            workers see ``root`` at the same path; None: a LocalCluster on this machine.
        note: free text stored in ``study.json`` and the report (e.g. the model's
            calibration state).
        freeze_code: run the package embedded in the flow FMU (default); False: the
            ``helix_cosim`` this process imported (tests: its numba cache is warm, a frozen
            copy compiles the LES kernels once, ~40 s).
        log: progress messages.
        on_completed: called with the outcome of each run as soon as it completed (e.g. to
            write its compact record); an exception there is logged, the study goes on.
    Returns the outcome of every run, in completion order. Raises StudyBusy when another
    study holds ``root``, ValueError for bad arguments (a malformed or silent scheduler
    address), StudyInterrupted after SIGINT or SIGTERM (study.json records the invocation).
    """
    if not runs:
        raise ValueError("runs is empty: nothing to simulate")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if scheduler is not None:
        problem = scheduler_address_problem(scheduler)
        if problem is not None:
            raise ValueError(problem)
    root = Path(root).resolve()  # the run processes work in root: absolute paths only
    root.mkdir(parents=True, exist_ok=True)
    with study_lock(root):
        return _run_locked(runs, root, Path(fmu_dir).resolve(), workers, scheduler, note,
                           freeze_code, log, on_completed)  # fmt: skip


def _run_locked(
    runs: Sequence[RunSpec],
    root: Path,
    fmu_dir: Path,
    workers: int | None,
    scheduler: str | None,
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
    n_local = min(workers or available_cores(), max(1, len(todo)))
    where = f"the dask cluster {scheduler}" if scheduler else f"{n_local} local worker(s)"
    log(
        f"study: {len(runs)} runs, {len(runs) - len(todo)} already complete, "
        f"{len(todo)} to simulate on {where}; FMUs {digest}"
    )
    for line in plan:
        log(line)
    started = time.time()
    outcomes = [
        RunOutcome(r.run_id, "skipped", 0.0, folder=run_folder_name(r, digest))
        for r in runs
        if r not in todo
    ]
    n_workers = n_local

    def _terminate(signum: int, frame: Any) -> None:  # SIGTERM: stop like Ctrl-C
        raise StudyInterrupted(signum)

    previous = signal.signal(signal.SIGTERM, _terminate)
    interrupted = True
    spin_ups: warm_start.SpinUps | None = None
    try:
        if todo:
            n_workers, spin_ups = _dispatch(todo, root, frozen, digest, code_dir, n_local,
                                            scheduler, log, on_completed, outcomes)  # fmt: skip
        interrupted = False
    except StudyInterrupted:
        raise
    except KeyboardInterrupt:
        raise StudyInterrupted(signal.SIGINT) from None
    finally:  # interrupted: the runs still going were stopped; their partial folders are redone
        signal.signal(signal.SIGTERM, previous)
        entry = _invocation(started, n_workers, outcomes, interrupted)
        if spin_ups is not None:
            entry["warm_start"] = _warm_start_entry(spin_ups, todo, outcomes, root, digest, log)
        _update_study_file(
            root,
            settings,
            digest,
            entry,
            {r.run_id: run_folder_name(r, digest) for r in runs},
            note,
        )
    return outcomes


def _warm_start_entry(spin_ups: warm_start.SpinUps, todo: Sequence[RunSpec],
                      outcomes: list[RunOutcome], root: Path, digest: str,
                      log: Callable[[str], None]) -> dict[str, Any]:  # fmt: skip
    """study.json's record of the warm start (warm_start.wall_time_saved), logged too."""
    done = {o.run_id for o in outcomes if o.status == "completed"}
    forked = [r for r in todo if r.warm_start and r.run_id in done]
    saved = warm_start.wall_time_saved(spin_ups, forked, digest, root)
    log(f"study: warm start: {saved['forked_runs']} run(s) forked from "
        f"{len(spin_ups.wall)} spin-up(s); wall time saved "
        f"{saved['wall_time_saved_s'] / 60:.1f} min (spin-ups skipped "
        f"{saved['spin_up_wall_saved_s'] / 60:.1f} min, restores "
        f"{saved['restore_wall_s'] / 60:.1f} min, spin-ups simulated now "
        f"{saved['spin_up_wall_spent_s'] / 60:.1f} min)")
    return saved


def _dispatch(
    todo: list[RunSpec],
    root: Path,
    frozen: Path,
    digest: str,
    code_dir: Path,
    n_local: int,
    scheduler: str | None,
    log: Callable[[str], None],
    on_completed: Callable[[RunOutcome], None] | None,
    outcomes: list[RunOutcome],
) -> tuple[int, warm_start.SpinUps | None]:
    """Submit every run of ``todo`` as a Dask task (after the warm start's spin-ups, on which
    the forks depend), judge each as its task ends (appending to ``outcomes``), log
    progress; on an interrupt stop the runs still going before the interrupt goes on.
    Returns the worker threads the runs had and the spin-ups' bookkeeping (None: no run
    warm-starts)."""
    with open_client(scheduler, n_local, log) as client:
        from distributed import Event

        n_workers = worker_threads(client)
        stop = Event(f"helix-study-stop-{uuid.uuid4().hex}", client=client)
        spin_ups, spin_args, spin_pending = None, {}, {}
        if any(r.warm_start for r in todo):  # their spin-ups first: top priority
            spin_args, spin_pending, spin_ups = warm_start.submit_spin_ups(
                client, todo, root, frozen, digest, code_dir, stop.name, len(todo), log)
        futures = {}
        for i, r in enumerate(todo):  # the study's order: the dearest runs first
            name = run_folder_name(r, digest)
            # an interrupted attempt's folder goes now (we hold the lock): a partial folder
            # then means that the run's task has started
            shutil.rmtree(root / "runs" / ".partial" / name, ignore_errors=True)
            fork = {}  # a warm-started run waits for its spin-up's task and forks from it
            if r.warm_start:
                fork["spin_up"] = spin_args[warm_start.spin_up_name(r, digest)]
            futures[client.submit(
                execute_run, str(root), name, r.scenario_dict(frozen), str(code_dir), stop.name,
                key=f"helix-run-{name}-{uuid.uuid4().hex[:8]}", priority=len(todo) - i,
                pure=False, retries=0, **fork,
            )] = r  # fmt: skip
        progress = StudyProgress(
            {r.run_id: r.stop_time for r in todo},
            {r.run_id: f"{r.flow_set}_{r.layout}" for r in todo},
            n_workers,
        )
        next_progress = time.perf_counter() + PROGRESS_SECONDS
        pending = dict(futures)
        try:
            while pending or spin_pending:
                time.sleep(POLL_SECONDS)
                for future in [f for f in spin_pending if f.done()]:
                    warm_start.book_spin_up(spin_pending.pop(future), future, spin_ups, log)
                for future in [f for f in pending if f.done()]:
                    run = pending.pop(future)
                    out = _finish(run, root, digest, *_task_result(future))
                    _report(out, len(todo), outcomes, progress, log, on_completed)
                if time.perf_counter() > next_progress and pending:
                    if scheduler is not None:  # a cluster may grow or shrink
                        progress.n_workers = worker_threads(client)
                    running = {
                        r.run_id: p for r in pending.values()
                        if (p := _run_progress(root, run_folder_name(r, digest))) is not None
                    }  # fmt: skip
                    log(progress.line(running))
                    next_progress = time.perf_counter() + PROGRESS_SECONDS
        except BaseException:
            _stop(client, stop, pending, root, digest, outcomes, list(spin_pending))
            raise
    return n_workers, spin_ups


def _report(out: RunOutcome, n_todo: int, outcomes: list[RunOutcome], progress: StudyProgress,
            log: Callable[[str], None],
            on_completed: Callable[[RunOutcome], None] | None) -> None:  # fmt: skip
    """Book a judged run: outcomes, progress, its log line, then ``on_completed``."""
    outcomes.append(out)
    progress.finish(out.run_id, out.wall_time, out.status == "completed")
    done = sum(o.status != "skipped" for o in outcomes)
    msg = f"  [{done}/{n_todo}] {out.run_id}: {out.status} ({out.wall_time:.0f} s)"
    log(msg + (f": {out.error}" if out.error else ""))
    if on_completed is not None and out.status == "completed":
        try:
            on_completed(out)
        except Exception as exc:  # noqa: BLE001 - a finished run must not stop the rest
            log(f"  {out.run_id}: after-run step failed: {type(exc).__name__}: {exc}")


def _stop(client: Any, stop: Any, pending: dict[Any, RunSpec], root: Path, digest: str,
          outcomes: list[RunOutcome], spin_ups: Sequence[Any] = ()) -> None:  # fmt: skip
    """Stop the runs still going: set the stop event (each task sends SIGTERM to its run,
    which writes 'interrupted' and exits), wait for their tasks, cancel the queued ones. A
    run that completed meanwhile is kept; the others stay in runs/.partial, redone later.
    ``spin_ups``: the warm start's spin-up tasks still going, stopped the same way (a
    stopped spin-up stays in spinups/.partial, redone later)."""
    try:
        stop.set()
        queued = [f for f in pending if f.status == "pending"
                  and _run_progress(root, run_folder_name(pending[f], digest)) is None]
        client.cancel(queued)  # not started yet (a fork waiting for its spin-up too)
        t_end = time.monotonic() + STOP_GRACE_SECONDS + 30.0
        while (any(not f.done() for f in [*pending, *spin_ups])
               and time.monotonic() < t_end):  # fmt: skip
            time.sleep(POLL_SECONDS)
        client.cancel([*pending, *spin_ups])
    except Exception:  # noqa: BLE001, S110 - the cluster is going away: the runs die with it
        pass
    for run in pending.values():  # keep a run that completed while the others stopped
        info_path = root / "runs" / ".partial" / run_folder_name(run, digest) / "run.json"
        try:
            info = json.loads(info_path.read_text())
        except (OSError, ValueError):
            continue
        if info.get("status") == "completed":
            result = {"exit_code": None, "wall_time_s": float(info.get("wall_time_s", 0.0))}
            outcomes.append(_finish(run, root, digest, result))
