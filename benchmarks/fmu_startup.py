"""Start-up time of a flow FMU (instantiate + initialise), cold and warm kernel cache.

Each measurement runs in a fresh Python process that loads the FMU through fmpy's low-level
API only (it never imports helix_cosim, so the FMU runs its own package copy, as in any
foreign master), from a fresh extraction folder. "cold" uses an empty kernel cache
(``HELIX_COSIM_CACHE`` pointed at a new folder), "warm" the same folder afterwards.
``--concurrent`` also starts two cold processes at once on another empty cache and checks that
both succeed and a third process then finds the cache warm.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/fmu_startup.py [--fmu fmus/HelixFlow1T.fmu]

Prints ``cold start-up: <s> s`` and ``warm start-up: <s> s`` (wall time of instantiate +
initialise), with the first doStep (numba compiles lazily, at the first call of a kernel) and
the CPU time of both (the figure to compare on a loaded machine).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, sys, tempfile, time
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
unzip = extract(path, unzipdir=tempfile.mkdtemp(prefix="fmu_startup_"))
slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="startup")
t0, c0 = time.perf_counter(), time.process_time()
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.exitInitializationMode()
t1, c1 = time.perf_counter(), time.process_time()
slave.doStep(0.0, float(md.defaultExperiment.stepSize or 0.8) if md.defaultExperiment else 0.8)
t2, c2 = time.perf_counter(), time.process_time()
slave.terminate()
slave.freeInstance()
print(json.dumps({"startup_s": t1 - t0, "first_step_s": t2 - t1, "startup_cpu_s": c1 - c0,
                  "first_step_cpu_s": c2 - c1}))
"""


def measure(fmu: Path, cache: Path) -> dict[str, float]:
    """Start one child process on ``fmu`` with kernel cache root ``cache``; its timings."""
    proc = start(fmu, cache)
    out, err = proc.communicate()
    return finish(proc, out, err)


def start(fmu: Path, cache: Path) -> subprocess.Popen:
    """Launch the measuring child without waiting."""
    env = {**os.environ, "HELIX_COSIM_CACHE": str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("HELIX_COSIM_FLOW_OUTPUT_DIR", None)  # no field files
    return subprocess.Popen([sys.executable, "-c", CHILD, str(fmu)], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=tempfile.gettempdir())


def finish(proc: subprocess.Popen, out: str, err: str) -> dict[str, float]:
    """Parse a finished child's timings; raise with its stderr when it measured nothing. A
    child that measured and then died at exit (the pythonfmu exit abort of FMUs built before
    fmi/native.py) is reported, not hidden."""
    lines = out.strip().splitlines()
    if not lines or not lines[-1].startswith("{"):
        raise RuntimeError(f"child exited {proc.returncode}:\n{err[-3000:]}")
    result = json.loads(lines[-1])
    if proc.returncode != 0:
        print(f"note: the child exited {proc.returncode} after measuring: "
              f"{err.strip().splitlines()[-1] if err.strip() else ''}")
    return result


def concurrent_check(fmu: Path, cache: Path) -> tuple[list[float], float]:
    """Two cold processes at once on one empty cache, then one more; their start-up times."""
    procs = [start(fmu, cache) for _ in range(2)]
    both = [finish(p, *p.communicate())["startup_s"] for p in procs]
    return both, measure(fmu, cache)["startup_s"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=Path("fmus/HelixFlow1T.fmu"))
    parser.add_argument("--concurrent", action="store_true",
                        help="also check two cold processes sharing one cache")
    args = parser.parse_args(argv)
    fmu = args.fmu.resolve()
    with tempfile.TemporaryDirectory(prefix="helix_cache_bench_") as tmp:
        cache = Path(tmp) / "cache"
        t0 = time.perf_counter()
        cold = measure(fmu, cache)
        warm = measure(fmu, cache)
        print(f"FMU: {fmu.name}")
        for label, r in (("cold", cold), ("warm", warm)):
            print(f"{label} start-up: {r['startup_s']:.2f} s "
                  f"(first doStep {r['first_step_s']:.2f} s; CPU {r['startup_cpu_s']:.2f} s "
                  f"+ {r['first_step_cpu_s']:.2f} s)")
        if args.concurrent:
            both, after = concurrent_check(fmu, Path(tmp) / "shared")
            print(f"two concurrent cold processes: {both[0]:.2f} s, {both[1]:.2f} s; "
                  f"then warm: {after:.2f} s")
        print(f"(benchmark wall time {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
