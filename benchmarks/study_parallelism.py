"""How a study should use the cores: runs in parallel (one thread each) or one run on all.

A study is many independent runs; on a machine with N cores it can run N single-threaded
runs at once (the default: ``study/cluster.py`` starts one single-threaded Dask worker per
core) or one run after the other with the LES on N numba threads (and N FFT workers). This
benchmark times the flow solver's step of a study run (two rotors, turbulent inflow, on the
study's grid; the flow unit is ~95 % of a run's wall time there, docs/flow.md "Throughput")
both ways, each in fresh processes, and prints

* ``N runs in parallel: <X> simulated s per wall s`` (N concurrent processes, 1 thread each),
* ``one run on N threads: <Y> simulated s per wall s``,
* which is faster, by how much.

Usage: OPENBLAS_NUM_THREADS=1 python benchmarks/study_parallelism.py [--level wake12.5]
       [--steps 60] [--cores N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from helix_cosim.resolution import DEFAULT_WAKE_CELL

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import les_throughput as lt
r = lt.run_case("two-rotors-turbulent", int(sys.argv[2]), int(sys.argv[3]), "float32",
                int(sys.argv[3]), sys.argv[4])
print("RESULT " + json.dumps(r))
"""


def _start(steps: int, threads: int, level: str) -> subprocess.Popen:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": str(max(threads, 1))}
    return subprocess.Popen([sys.executable, "-c", CHILD, str(HERE), str(steps), str(threads),
                             level], stdout=subprocess.PIPE, text=True, env=env)  # fmt: skip


def _result(proc: subprocess.Popen) -> dict:
    out, _ = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"benchmark child failed (exit {proc.returncode})")
    line = next(s for s in out.splitlines() if s.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--level", default=f"wake{DEFAULT_WAKE_CELL:g}",
                    help="study resolution / ladder level (default: the flow FMU's default)")
    ap.add_argument("--steps", type=int, default=60, help="timed LES steps per run")
    ap.add_argument("--cores", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    n = max(1, args.cores)
    print(f"level {args.level}, {args.steps} timed steps per run, {n} cores")
    parallel = [_result(p) for p in [_start(args.steps, 1, args.level) for _ in range(n)]]
    rate_parallel = sum(r["realtime_factor"] for r in parallel)
    for i, r in enumerate(parallel):
        print(f"  parallel run {i + 1}: {r['ms_per_step']:.1f} ms/step "
              f"(real-time x{r['realtime_factor']:.2f})")  # fmt: skip
    print(f"{n} runs in parallel: {rate_parallel:.2f} simulated s per wall s")
    threaded = _result(_start(args.steps, n, args.level))
    rate_threaded = threaded["realtime_factor"]
    print(f"  threaded run: {threaded['ms_per_step']:.1f} ms/step")
    print(f"one run on {n} threads: {rate_threaded:.2f} simulated s per wall s")
    faster = "runs in parallel" if rate_parallel >= rate_threaded else "one run on all threads"
    ratio = max(rate_parallel, rate_threaded) / min(rate_parallel, rate_threaded)
    print(f"faster: {faster}, by x{ratio:.2f} (the study's default: one single-threaded "
          "worker per core)")


if __name__ == "__main__":
    main()
