"""Run a scenario end to end: validate, wire, export SSP, simulate, record, summarise.

``run_scenario`` is what both ``orchestrator/run.py`` and ``helix-cosim run`` call. Results go
to ``<output_dir>/<scenario name>/``, a fresh folder: a run refuses an existing one unless
asked to overwrite, simulates into ``<output_dir>/.<name>.running/`` while holding the lock
file ``<output_dir>/.<name>.lock`` (a second run of the same name refuses to start), and
renames that folder into place when it ends, so the folder never mixes two runs' files:

* ``timeseries.nc`` - every connected signal and every requested output, with units;
* ``run.json`` - status ("running", "completed", "failed", "interrupted"), error message,
  package version, FMU paths and GUIDs, wall time per unit, the resolved scenario; while
  running it is rewritten every ``RUN_JSON_REFRESH_S`` and every ``HEARTBEAT_S`` (from a
  thread) with the simulated and wall time so far (the study scheduler reads it for its ETA)
  and a heartbeat (``heartbeat``, ``pid``, ``host``): :func:`run_state` calls a "running"
  run whose writer is gone "stale";
* ``summary.json`` - per turbine mean power, thrust and their variance, pitch activity;
* ``SystemStructure.ssd`` - the wired system as SSP 1.0 (FMU sources: absolute paths);
* ``SystemStructure.ssp`` - the same as a self-contained SSP archive (FMUs inside);
* ``scenario.toml`` - a copy of the input file;
* ``restart.h5`` - with ``save_restart``: the full co-simulation state at the stop time, to
  fork other runs from (``restart_from``; cosim/restart.py, docs/cosim.md "Restart files").

SIGINT and SIGTERM stop a run at the next macro step: the results so far are written with
status "interrupted" and the time reached, and :class:`RunInterrupted` is raised (the CLI
exits 130 or 143).
"""

from __future__ import annotations

import errno
import fcntl
import json
import math
import os
import shutil
import signal
import socket
import sys
import threading
import time as _time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from helix_cosim import __version__
from helix_cosim.contracts import FLOW_OUTPUT_ENV
from helix_cosim.cosim.errors import (
    ResultsFolderError,
    ResultsWriteError,
    RunInterrupted,
    ScenarioError,
    SimulationError,
)
from helix_cosim.cosim.farm import FarmSystem, build_system, turbine_unit
from helix_cosim.cosim.master import Master
from helix_cosim.cosim.observers import (
    Observer,
    ProgressObserver,
    RecordingObserver,
    RunOutcome,
    finish_observers,
)
from helix_cosim.cosim.recorder import Recorder
from helix_cosim.cosim.restart import (
    Restart,
    check_restart,
    read_restart,
    restore_master,
    restore_recorder,
    write_restart,
)
from helix_cosim.cosim.scenario import Scenario, load_scenario
from helix_cosim.cosim.ssp import write_ssd, write_ssp

#: how often a running simulation rewrites run.json with its progress [s of wall time]
RUN_JSON_REFRESH_S = 20.0
#: how often a background thread rewrites run.json with a fresh heartbeat [s]
HEARTBEAT_S = 5.0
#: a "running" run.json whose heartbeat is older than this is "stale" (its writer died) [s]
STALE_AFTER_S = 30.0
#: the restart file of ``run_scenario(save_restart=True)`` in the results folder
RESTART_FILE = "restart.h5"
#: folder names that a run may write (the scenario name): no path parts, not hidden
_RESERVED_NAMES = ("", ".", "..")


@dataclass
class RunResult:
    scenario: Scenario
    folder: Path
    status: str
    wall_time: float
    summary: dict[str, Any]
    unit_wall_time: dict[str, float]


def _jsonable(x: Any) -> Any:
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def summarize(ds: Any, scenario: Scenario, t_start: float = 0.0) -> dict[str, Any]:
    """Per-turbine statistics over t >= t_start (SI units)."""
    out: dict[str, Any] = {}
    t = ds["time"].values
    sel = t >= t_start
    for tb in scenario.turbines:
        stats: dict[str, float] = {}
        for var in ("generator_power", "aero_power", "thrust", "rotor_speed"):
            name = f"{turbine_unit(tb.name)}.{var}"
            if name in ds:
                x = ds[name].values[sel]
                stats[f"mean_{var}"] = float(np.mean(x))
                stats[f"var_{var}"] = float(np.var(x))
        rates = [f"{turbine_unit(tb.name)}.blade_pitch_rate_{b}" for b in (1, 2, 3)]
        if all(r in ds for r in rates):
            pr = np.concatenate([ds[r].values[sel] for r in rates])
            stats["mean_abs_pitch_rate"] = float(np.mean(np.abs(pr)))
            stats["var_pitch_rate"] = float(np.var(pr))
        out[tb.name] = stats
    return out


def _progress(total_steps: int, enabled: bool, desc: str):  # type: ignore[no-untyped-def]
    if not enabled:
        return None
    import sys

    from tqdm import tqdm

    interactive = sys.stderr.isatty()
    return tqdm(total=total_steps, desc=desc, unit="step", smoothing=0.05,
                mininterval=0.5 if interactive else 15.0,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}, "
                           "{rate_fmt}{postfix}]")


def check_plain_name(name: str, source: str) -> None:
    """Refuse a scenario name that is not a plain folder name (``..``, ``a/b``, ``.x``): the
    results folder must lie directly in the output folder."""
    bad = (name in _RESERVED_NAMES or name.startswith(".") or any(c in name for c in "/\\\0")
           or Path(name).name != name)
    if bad:
        raise ScenarioError(source, "[scenario] name",
                            f"{name!r} is not a plain folder name: use letters, digits, "
                            "'_', '-' and '.', not starting with '.', without '/' or '\\'")


class RunFile:
    """``run.json`` of a live run, rewritten atomically (other processes read it while the run
    goes on). Every write stamps ``heartbeat`` (Unix time); a daemon thread rewrites it every
    ``HEARTBEAT_S`` so readers can tell a dead writer (:func:`run_state`). A write error of
    the thread is kept in ``error`` for the run loop to report."""

    def __init__(self, folder: Path, info: dict[str, Any]) -> None:
        self.path = folder / "run.json"
        self.info = info
        self.info.update(pid=os.getpid(), host=socket.gethostname(),
                         heartbeat_interval_s=HEARTBEAT_S)
        self.error: OSError | None = None
        self._progress: tuple[float, float] | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def note_progress(self, simulated: float, wall: float) -> None:
        """Simulated and wall time so far [s], reported by the next write (no file access)."""
        self._progress = (simulated, wall)

    def update(self, **fields: Any) -> None:
        """Merge the progress noted and ``fields`` into the record and rewrite the file."""
        with self._lock:
            if self._progress is not None:
                self.info["simulated_time_s"], self.info["wall_time_s"] = self._progress
            self.info.update(fields)
            self.info["heartbeat"] = _time.time()
            tmp = self.path.with_name("run.json.tmp")
            tmp.write_text(json.dumps(_jsonable(self.info), indent=2))
            os.replace(tmp, self.path)

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            try:
                self.update()
            except OSError as exc:
                self.error = exc
                return

    def start_heartbeat(self) -> None:
        """Start the heartbeat thread."""
        self._thread = threading.Thread(target=self._beat, name="run.json heartbeat",
                                        daemon=True)
        self._thread.start()

    def stop_heartbeat(self) -> None:
        """Stop the heartbeat thread (before the final write)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def run_state(folder: str | Path, now: float | None = None) -> str:
    """The status of the run in ``folder`` as a reader should take it: run.json's
    ``status``, but "stale" for a "running" run whose writer is gone (its process is dead on
    this host, or its heartbeat is older than ``STALE_AFTER_S``); "missing" without a
    readable run.json."""
    try:
        info = json.loads((Path(folder) / "run.json").read_text())
    except (OSError, ValueError):
        return "missing"
    status = str(info.get("status", "missing"))
    if status != "running":
        return status
    now = _time.time() if now is None else now
    beat = info.get("heartbeat")
    if not isinstance(beat, (int, float)) or now - beat > STALE_AFTER_S:
        return "stale"
    pid = info.get("pid")
    if info.get("host") == socket.gethostname() and isinstance(pid, int) and not _pid_alive(pid):
        return "stale"
    return "running"


class _StopRequest:
    """While active (main thread only), SIGINT and SIGTERM only ask the run to stop at the
    next macro step: an exception raised inside an FMU's Python code would fail its doStep.
    A second signal interrupts at once (KeyboardInterrupt)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt(f"signal {signum}")
        self.signum = signum

    def check(self, t: float) -> None:
        """Raise RunInterrupted at time ``t`` if a signal came."""
        if self.signum is not None:
            raise RunInterrupted(t, self.signum)

    def __enter__(self) -> _StopRequest:
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self._previous[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc: Any) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def _write_inputs(system: FarmSystem, folder: Path) -> None:
    """The run's inputs next to its results: scenario copy, SSD and SSP archive."""
    scenario = system.scenario
    folder.mkdir(parents=True, exist_ok=True)
    if Path(scenario.source).is_file():
        shutil.copyfile(scenario.source, folder / "scenario.toml")
    write_ssd(system, folder)
    write_ssp(system, folder)


@contextmanager
def _flow_output_folder(folder: Path) -> Iterator[None]:
    """The flow unit writes its fields into <results>/flow; the folder travels through the
    environment variable FLOW_OUTPUT_ENV, which the flow FMU reads while it initialises. Set
    only for that span and restored after, so that processes started later (a study's next
    run, a test's child) never inherit it and two flow units never share a means file."""
    previous = os.environ.get(FLOW_OUTPUT_ENV)
    os.environ[FLOW_OUTPUT_ENV] = str((folder / "flow").resolve())
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop(FLOW_OUTPUT_ENV, None)
        else:
            os.environ[FLOW_OUTPUT_ENV] = previous


def _make_recorder(system: FarmSystem, folder: Path, n_samples: int) -> Recorder:
    """The recorder of ``system.record`` (timeseries.nc, with the run's attributes)."""
    scenario = system.scenario
    units = {f"{u}.{v}": system.unit(u).info.variables[v].unit for u, v in system.record}
    desc = {f"{u}.{v}": system.unit(u).info.variables[v].description for u, v in system.record}
    recorder = Recorder(system.record, units, desc, n_samples, folder / "timeseries.nc")
    recorder.attrs.update({"title": f"helix-cosim results: {scenario.name}",
                           "helix_cosim_version": __version__,
                           "scenario": json.dumps(_jsonable(scenario.raw)),
                           "fmu_guids": json.dumps({w.spec.name: w.info.guid
                                                    for w in system.units}),
                           "status": "running"})
    return recorder


def _run_info(system: FarmSystem) -> dict[str, Any]:
    """The first content of run.json: what runs, with which FMUs and parameters."""
    scenario, sim = system.scenario, system.scenario.simulation
    return {
        "helix_cosim_version": __version__,
        "scenario": scenario.name,
        "scenario_source": scenario.source,
        "algorithm": sim.algorithm,
        "base_step_s": sim.base_step,
        "stop_time_s": sim.stop_time,
        "record_interval_s": sim.record_interval,
        "units": {w.spec.name: {"fmu": str(w.info.path), "guid": w.info.guid,
                                "model": w.info.model_name, "rate": w.spec.rate,
                                "parameters": w.spec.parameters, "constant_inputs": w.constants}
                  for w in system.units},
        "status": "running",
    }


class RunFileObserver(Observer):
    """run.json of the live run: the progress is noted after every macro step (the heartbeat
    thread writes it), the file rewritten every ``RUN_JSON_REFRESH_S``, a failed heartbeat
    write stops the run; at the end the heartbeat stops and the final record is written."""

    def __init__(self, run_file: RunFile) -> None:
        self.run_file = run_file
        self._wall0 = _time.perf_counter()  # set-up ends here: the run's wall clock starts
        self._next_refresh = self._wall0 + RUN_JSON_REFRESH_S

    def on_start(self, master: Master) -> None:
        self._next_refresh = _time.perf_counter() + RUN_JSON_REFRESH_S

    def on_step(self, t: float, master: Master) -> None:
        now = _time.perf_counter()
        self.run_file.note_progress(t, now - self._wall0)
        if now > self._next_refresh:
            self.run_file.update()
            self._next_refresh = _time.perf_counter() + RUN_JSON_REFRESH_S
        if self.run_file.error is not None:
            raise self.run_file.error

    def on_finish(self, outcome: RunOutcome, master: Master) -> None:
        self.run_file.stop_heartbeat()
        wall = outcome.wall_time
        unit_wall = {u.name: float(w) for u, w in zip(master.units, master.wall_time,
                                                      strict=False)}
        self.run_file.update(status=outcome.status, error=outcome.error, wall_time_s=wall,
                             simulated_time_s=master.time,
                             real_time_factor=master.time / wall if wall > 0 else math.inf,
                             unit_wall_time_s=unit_wall)


class SummaryObserver(Observer):
    """summary.json at the end: per-turbine statistics of what the recorder holds (not
    written when an earlier observer could not write its file)."""

    def __init__(self, recorder: Recorder, scenario: Scenario, folder: Path) -> None:
        self.recorder = recorder
        self.scenario = scenario
        self.path = folder / "summary.json"
        self.summary: dict[str, Any] = {}

    def on_finish(self, outcome: RunOutcome, master: Master) -> None:
        self.summary = summarize(self.recorder.to_dataset(), self.scenario)
        if outcome.write_failure is None:
            self.path.write_text(json.dumps(self.summary, indent=2))


def _write_failure(folder: Path, recorder: Recorder, t: float, exc: OSError) -> ResultsWriteError:
    """The one-line error for a results folder that stopped taking writes."""
    kept = recorder.flushed_time
    what = (f"timeseries.nc holds the run up to t = {kept:.6g} s" if kept is not None
            else "no time series was written")
    reason = exc.strerror or type(exc).__name__
    where = f" ({exc.filename})" if exc.filename else ""
    return ResultsWriteError(t, f"cannot write the results into {folder}: {reason}{where}; "
                             f"{what}")


class RestartWriter(Observer):
    """Writes the restart file of a completed run (cosim/restart.py) at its end. It comes
    first among the observers: the FMUs are still alive then, and a restart file that
    cannot be written fails the run before the recorder and run.json stamp its status (an
    OSError as a ResultsWriteError, through finish_observers; an FMU that refuses its state
    as that SimulationError)."""

    def __init__(self, path: Path, recorder: Recorder, system: FarmSystem) -> None:
        self.path = Path(path)
        self.recorder = recorder
        self.system = system

    def on_finish(self, outcome: RunOutcome, master: Master) -> None:
        if outcome.status != "completed":
            return
        try:
            write_restart(self.path, master, self.recorder, self.system)
        except SimulationError as exc:
            outcome.status, outcome.error, outcome.failure = "failed", str(exc), exc


def _run_observed(master: Master, observers: list[Observer], stop: _StopRequest,
                  n_steps: int, folder: Path,
                  fork: tuple[Restart, dict[str, bool]] | None = None,
                  run_file: RunFile | None = None) -> None:  # fmt: skip
    """Instantiate and initialise (the flow writes into ``folder/flow``), or restore the
    state of the restart file of ``fork`` (its restore time noted in ``run_file``), then
    step to the stop time with the observers; a stop request ends the run after a macro
    step."""
    wall0 = _time.perf_counter()
    with _flow_output_folder(folder):
        if fork is None:
            master.instantiate(n_steps * master.h)
            master.initialize()
        else:
            restore_master(master, fork[0], fork[1], n_steps * master.h)
            if run_file is not None:
                info = dict(run_file.info["restart_from"])
                run_file.update(restart_from={**info,
                                              "restore_wall_s": _time.perf_counter() - wall0})
    master.run(n_steps - master.step_index, observers, check=stop.check)


def run_system(system: FarmSystem, folder: Path, progress: bool | None = None,
               observers: Sequence[Observer] = (), restart_from: Path | None = None,
               save_restart: Path | None = None) -> RunResult:  # fmt: skip
    """Simulate an expanded scenario into ``folder`` (created if needed; :func:`run_scenario`
    gives it a fresh one): set up the results folder and the observers (restart writer,
    recorder, summary, the user's ``observers``, run.json, progress bar), run the master
    loop, and finish the observers with how it ended. Raises RunInterrupted after
    SIGINT/SIGTERM, ResultsWriteError when the folder stopped taking writes, SimulationError
    for a failed run, each after writing what it could.

    ``restart_from``: a restart file (cosim/restart.py) to fork from: the run starts at its
    time, with its samples before; RestartError before anything runs if it does not fit.
    ``save_restart``: where to write the restart file of the completed run's end
    (:class:`RestartWriter`)."""
    scenario = system.scenario
    sim = scenario.simulation
    n_steps = int(round(sim.stop_time / sim.base_step))
    rec_every = int(round(sim.record_interval / sim.base_step))
    fork = None
    if restart_from is not None:
        restart = read_restart(restart_from)
        fork = (restart, check_restart(restart, system))
    master = Master(system)
    recorder = _make_recorder(system, folder, n_steps // rec_every + 1)
    if fork is not None:
        restore_recorder(recorder, fork[0])

    run_file = RunFile(folder, _run_info(system))
    if fork is not None:
        run_file.info["restart_from"] = {
            "file": str(Path(restart_from).resolve()), "time_s": fork[0].time,
            "fresh_units": sorted(n for n, kept in fork[1].items() if not kept)}
    try:
        _write_inputs(system, folder)
        run_file.update()
    except OSError as exc:  # nothing ran
        raise _write_failure(folder, recorder, 0.0, exc) from None
    run_file.start_heartbeat()
    summary = SummaryObserver(recorder, scenario, folder)
    # a forked run's recorder holds the restart file's samples up to the fork, that one too
    chain: list[Observer] = [RecordingObserver(recorder, rec_every,
                                               sample_at_start=fork is None),
                             summary, *observers, RunFileObserver(run_file)]
    if save_restart is not None:  # first: the FMUs are alive, the status not yet stamped
        chain.insert(0, RestartWriter(save_restart, recorder, system))
    bar = _progress(n_steps, sim.progress if progress is None else progress, scenario.name)
    if bar is not None:
        chain.append(ProgressObserver(bar, n_steps))
    wall0 = _time.perf_counter()
    outcome = RunOutcome(status="failed")
    with _StopRequest() as stop:
        try:
            _run_observed(master, chain, stop, n_steps, folder, fork, run_file)
            outcome.status = "completed"
        except RunInterrupted as exc:
            outcome.status, outcome.error, outcome.failure = "interrupted", str(exc), exc
        except KeyboardInterrupt:  # a second signal, or one outside the main thread
            outcome.failure = RunInterrupted(master.time, signal.SIGINT)
            outcome.status, outcome.error = "interrupted", str(outcome.failure)
        except SimulationError as exc:
            outcome.error, outcome.failure = str(exc), exc
        except OSError as exc:  # the recorder's or run.json's writes (FMU errors are above)
            outcome.failure = _write_failure(folder, recorder, master.time, exc)
            outcome.error = str(outcome.failure)
        except Exception as exc:
            outcome.failure = SimulationError(master.time, f"{type(exc).__name__}: {exc}")
            outcome.failure.__cause__ = exc
            outcome.error = str(outcome.failure)
        outcome.wall_time = _time.perf_counter() - wall0
        try:
            finish_observers(chain, master, outcome,
                             wrap=lambda exc: _write_failure(folder, recorder, master.time, exc))
        finally:
            master.free()
    failure = outcome.failure or outcome.write_failure  # the cause of a failed run comes first
    if failure is not None:
        raise failure
    unit_wall = {u.name: float(w) for u, w in zip(master.units, master.wall_time, strict=False)}
    return RunResult(scenario, folder, outcome.status, outcome.wall_time, summary.summary,
                     unit_wall)


@contextmanager
def results_lock(output_dir: Path, name: str) -> Iterator[None]:
    """Hold ``<output_dir>/.<name>.lock`` (fcntl.flock) for the life of one run; a second run
    of the same name refuses with ResultsFolderError naming the holder."""
    path = output_dir / f".{name}.lock"
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise ResultsFolderError(f"cannot create the results folder {output_dir / name}: "
                                 f"{exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise ResultsFolderError(f"another run (pid {holder}) is writing "
                                     f"{output_dir / name}; wait for it or choose another "
                                     "scenario name or output folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


def staging_folder(output_dir: Path, name: str) -> Path:
    """Where a run of ``name`` writes while it runs: ``<output_dir>/.<name>.running``."""
    return output_dir / f".{name}.running"


def _prepare_staging(output_dir: Path, name: str, overwrite: bool) -> Path:
    """A fresh, empty staging folder; refuses existing results (or an unfinished run's
    folder) unless ``overwrite``."""
    final, staging = output_dir / name, staging_folder(output_dir, name)
    if not overwrite:
        if final.exists():
            raise ResultsFolderError(f"{final} exists (a {run_state(final)} run); pass "
                                     "--overwrite to replace it, or -o for another folder")
        if staging.exists():
            raise ResultsFolderError(f"{staging} holds an unfinished run "
                                     f"({run_state(staging)}); pass --overwrite to replace it")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    return staging


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders in one step (Linux renameat2 RENAME_EXCHANGE); False where the
    system cannot (then nothing moved)."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):  # kernel or file system lacks it
        return False
    raise OSError(err, os.strerror(err), str(b))


def _publish(staging: Path, final: Path) -> None:
    """Move the finished staging folder to ``final``, replacing what was there whole: an
    existing ``final`` is swapped with the staging folder in one step (readers see the old
    run or the new one, never neither), then the old run is removed."""
    if final.exists():
        if _exchange(staging, final):
            shutil.rmtree(staging)
            return
        old = final.with_name(f".{final.name}.old")
        os.replace(final, old)
        os.replace(staging, final)
        shutil.rmtree(old)
        return
    os.replace(staging, final)


def run_scenario(scenario: Scenario | str | Path, output_dir: str | Path | None = None,
                 overrides: dict[str, Any] | None = None,
                 progress: bool | None = None, overwrite: bool = False,
                 observers: Sequence[Observer] = (),
                 restart_from: str | Path | None = None,
                 save_restart: bool = False) -> RunResult:
    """Load (if a path), validate and run a scenario into ``<output_dir>/<name>``;
    ``observers`` (:mod:`helix_cosim.cosim.observers`) watch the run besides the built-in
    ones.

    ``restart_from``: fork from this restart file; ``save_restart``: write
    ``<results>/restart.h5`` at the stop time (:func:`run_system`).

    Raises ScenarioError (bad input, a restart file that does not fit: RestartError) or
    ResultsFolderError (the folder exists and not ``overwrite``, or another run holds it)
    before running; SimulationError (and its RunInterrupted, ResultsWriteError) after
    writing the partial results."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides=overrides)
    check_plain_name(scenario.name, scenario.source)
    system = build_system(scenario)
    base = Path(output_dir) if output_dir is not None else scenario.simulation.output_dir
    final = base / scenario.name
    with results_lock(base, scenario.name):
        staging = _prepare_staging(base, scenario.name, overwrite)
        try:
            result = run_system(
                system, staging, progress=progress, observers=observers,
                restart_from=Path(restart_from).resolve() if restart_from else None,
                save_restart=staging / RESTART_FILE if save_restart else None)
        except BaseException:
            if (staging / "run.json").is_file():  # it ran: the partial results replace
                try:
                    _publish(staging, final)
                except OSError:  # they stay in staging, which the error names
                    pass
            else:  # it never started: the old results stay as they were
                shutil.rmtree(staging, ignore_errors=True)
            raise
        try:
            _publish(staging, final)
        except OSError as exc:
            raise ResultsWriteError(scenario.simulation.stop_time, "cannot move the results "
                                    f"from {staging} to {final}: {exc.strerror or exc}; they "
                                    f"stay in {staging}") from None
    result.folder = final
    return result
