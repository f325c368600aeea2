"""One study run as a Dask task: the task starts the run's own Python process and waits for it.

Why a process per run inside the task (and not the run in the Dask worker itself): pythonfmu
FMUs run in the interpreter that loads them and reuse the ``helix_cosim`` it has imported, and
one interpreter holds one co-simulation system. A run therefore needs a fresh interpreter whose
path starts with the study's frozen code (``fmus_<digest>/code``), which a long-lived worker
process (that has imported ``distributed`` and maybe ``helix_cosim`` from elsewhere) is not.
The run process also isolates the worker from a run that crashes or aborts at exit (pythonfmu
0.7, docs/cosim.md). The worker keeps one thread (``nthreads=1``) so that it takes one run at a
time and the cluster's thread count is the number of runs in parallel.

The task runs on a worker and touches only the study folder it is given, so that folder must be
on a file system the workers share with the study process (one machine: always). On Linux the
run process gets SIGKILL when the worker's task thread dies (PR_SET_PDEATHSIG), and the
workers of the study's own LocalCluster die with the study process (distributed's parent pipe),
so a killed study leaves no run behind. A run stops (SIGTERM: it writes status "interrupted")
when the study sets the task's stop event or the scheduler cancels the task (the study's client
is gone).

A run's process options (fork from a restart file, write one at the end: the warm start,
study/warm_start.py) travel as the task's argument and are written into the run's folder
(:data:`OPTIONS_FILE`) by the task itself, after it cleaned that folder; a run that forks gets
the result of its spin-up's task as an argument, which makes it a Dask dependency: it starts
only after the spin-up finished, and fails with the spin-up's error if that one failed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

#: the program of a run's process: the master and FMUs from the frozen package on PYTHONPATH.
#: argv: scenario.json, results folder, the pid of the process that starts it (the Dask
#: worker). On Linux the process gets SIGKILL when that parent dies (and exits at once if it
#: already has). run_system's restart options come from the folder's OPTIONS_FILE.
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
from helix_cosim.study.run_task import worker_options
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
#: in a run's folder: run_system's restart options (``restart_from``, ``save_restart``: paths)
OPTIONS_FILE = "warm_start.json"
#: the run_system keywords that OPTIONS_FILE may set
RUN_OPTIONS = ("restart_from", "save_restart")
#: how often a task looks at its run process and its stop signals [s]
TASK_POLL_SECONDS = 0.5
#: how long a stopped run may take to write its results before it is killed [s]
STOP_GRACE_SECONDS = 60.0


def child_env(code_dir: Path, tmp: Path) -> dict[str, str]:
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


def worker_options(folder: Path) -> dict[str, Path]:
    """run_system keywords of the run in ``folder`` (its OPTIONS_FILE; none for a cold run)."""
    path = Path(folder) / OPTIONS_FILE
    if not path.is_file():
        return {}
    return {k: Path(v) for k, v in json.loads(path.read_text()).items() if k in RUN_OPTIONS}


def _stop_requested(stop_event: str | None) -> bool:
    """True when the study set the stop event or the scheduler cancelled this task (its client,
    the study, went away). Outside a Dask worker (a direct call) nothing stops the run."""
    try:
        from distributed import Event, get_worker
        from distributed.worker import thread_state

        worker = get_worker()
    except (ImportError, ValueError):  # not in a worker
        return False
    state = worker.state.tasks.get(getattr(thread_state, "key", None))
    if state is not None and state.state == "cancelled":
        return True
    if stop_event is None:
        return False
    try:
        return bool(Event(stop_event).is_set())
    except Exception:  # noqa: BLE001 - the scheduler is unreachable: nobody collects the run
        return True


def execute_run(
    root: str,
    name: str,
    scenario: dict[str, Any],
    code_dir: str,
    stop_event: str | None = None,
    options: dict[str, str] | None = None,
    spin_up: dict[str, Any] | None = None,
    base: str = "runs",
) -> dict[str, Any]:
    """Simulate one run into ``<root>/<base>/.partial/<name>`` in its own process and wait.

    Args:
        root: the study folder (absolute; shared with the study process).
        name: the run's folder name (run id and identity hash).
        scenario: the run's scenario dict (its ``fmu_dir`` the frozen FMUs).
        code_dir: the package the run process imports (the frozen code).
        stop_event: name of the Dask Event the study sets to stop its runs.
        options: run_system's restart options (:data:`RUN_OPTIONS`, absolute paths).
        spin_up: what the task of the spin-up this run forks from returned
            (warm_start.execute_spin_up; submitted as that task's future, so the run starts
            after it): the run forks from its ``restart_file``.
        base: the folder under ``root`` whose ``.partial/`` and ``.tmp/`` the run uses
            ("runs"; the warm start's spin-ups: "spinups").
    Returns the run process's exit code, its wall time [s], the host and the worker's pid.
    Judging the run (complete or not) is the study's job (runner.completion_problem).
    """
    options = dict(options or {})
    if spin_up is not None:
        options["restart_from"] = str(spin_up["restart_file"])
    unknown = sorted(set(options) - set(RUN_OPTIONS))
    if unknown:
        raise ValueError(f"run {name}: unknown run options {unknown}; allowed: {RUN_OPTIONS}")
    partial = Path(root) / base / ".partial" / name
    tmp = Path(root) / base / ".tmp" / name
    for d in (partial, tmp):  # a retried task (its worker died) starts clean
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
    (partial / SCENARIO_FILE).write_text(json.dumps(scenario, indent=2))
    if options:  # after the cleaning above: the run's process reads it (worker_options)
        (partial / OPTIONS_FILE).write_text(json.dumps(options, indent=2))
    started = time.perf_counter()
    stopped = False
    with (partial / WORKER_LOG).open("w") as log:
        proc = subprocess.Popen(
            [sys.executable, "-c", WORKER_CODE, str(partial / SCENARIO_FILE), str(partial),
             str(os.getpid())],
            cwd=str(root),
            env=child_env(Path(code_dir), tmp),
            stdout=log,
            stderr=subprocess.STDOUT,
        )  # fmt: skip
        try:
            while proc.poll() is None:
                try:
                    proc.wait(timeout=TASK_POLL_SECONDS)
                except subprocess.TimeoutExpired:
                    if not stopped and _stop_requested(stop_event):
                        stopped = True
                        proc.terminate()  # the run writes status "interrupted" and exits
                        try:
                            proc.wait(timeout=STOP_GRACE_SECONDS)
                        except subprocess.TimeoutExpired:
                            proc.kill()
        finally:
            if proc.poll() is None:  # the task itself was interrupted
                proc.kill()
                proc.wait()
    shutil.rmtree(tmp, ignore_errors=True)
    return {
        "exit_code": proc.returncode,
        "wall_time_s": time.perf_counter() - started,
        "stopped": stopped,
        "host": os.uname().nodename,
        "worker_pid": os.getpid(),
    }
