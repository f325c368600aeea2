"""Where the coupled default scenario spends its wall time outside the LES solver.

Runs ``scenarios/les_2t_turbulent.toml`` (two DTU 10 MW turbines + controllers + the flow FMU,
1536 point values each way per turbine and 0.8 s flow step) in this process for
``--stop-time`` simulated seconds, ``--repeats`` times, each run next to a solver-only
measurement (the ``two-rotors-turbulent`` case of ``les_throughput.py``, whose method this
reuses: the solver's ms/step x the number of flow steps is the solver's share of the coupled
wall time). Prints per repeat and as medians (the machine is shared, so single numbers are
noisy):

* ``coupled default: real-time x<F>`` (run.json's real-time factor: simulated / wall time,
  the wall time counting instantiation and initialisation of all FMUs);
* ``outside the flow solver: <P> %`` (run.json's wall time minus the solver-only time, over
  run.json's wall time);
* the same share without the start-up (instantiate + initialise, timed around the master's
  calls), which is what a long run converges to, and run.json's doStep time per unit;
* the same shares from this process's CPU time (solver-only CPU ms/step against the coupled
  run's CPU time): on the shared, loaded machine the wall times of the solver-only case and
  the coupled run are taken minutes apart under different loads, the CPU times much less so.

``--fmi-estimate`` times, per flow step, the FMI value traffic through pythonfmu 0.7's
``get_real``/``set_real`` (one Python getter/setter call per value reference, what
``fmi/base.py`` inherits today) against reading/writing the same values as numpy slices by
value-reference range (what a batched ``HelixFmuBase.get_real``/``set_real`` could do): the
saving that change would bring, measured here without making it.

``--profile FILE`` also writes a cProfile of one more run (FMUs included: pythonfmu runs
them in this interpreter) and prints its top functions by internal time.

Usage: python benchmarks/coupled_profile.py [--stop-time 40] [--repeats 3] [--solver-steps 30]
       [--profile out.prof]
(the FMUs come from ``$HELIX_COSIM_FMU_DIR`` or the repository's ``fmus/``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # spinning BLAS threads steal a core

import argparse  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import les_throughput as lt  # noqa: E402

from helix_cosim.cosim.master import Master  # noqa: E402

_STARTUP: list[float] = []


_STARTUP_CPU: list[float] = []


def _timed(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` with its wall and CPU time [s] appended to ``_STARTUP`` and ``_STARTUP_CPU``."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            _STARTUP.append(time.perf_counter() - t0)
            _STARTUP_CPU.append(time.process_time() - c0)

    return wrapper


def measure(stop_time: float, solver_steps: int, profile: Path | None = None) -> dict:
    """One solver-only measurement and one coupled run; the figures of the pair."""
    case = lt.run_case("two-rotors-turbulent", solver_steps, 1, "float32", 1)
    solver_ms = case["ms_per_step"]
    _STARTUP.clear()
    _STARTUP_CPU.clear()
    fig = lt.coupled_measure(stop_time, profile=profile)
    startup = sum(_STARTUP)
    solver_cpu = lt.solver_seconds(case["cpu_ms_per_step"], stop_time)
    run_cpu = fig["cpu"] - sum(_STARTUP_CPU)
    solver = lt.solver_seconds(solver_ms, stop_time)
    wall = fig["wall"]
    return {
        "solver_ms": solver_ms,
        "wall": wall,
        "startup": startup,
        "factor": fig["factor"],
        "outside": lt.outside_solver_share(fig, solver_ms, stop_time),
        "outside_steady": 100.0 * (1.0 - solver / (wall - startup)),
        "cpu": fig["cpu"],
        "startup_cpu": sum(_STARTUP_CPU),
        "solver_cpu_ms": case["cpu_ms_per_step"],
        "outside_cpu": 100.0 * (1.0 - solver_cpu / fig["cpu"]),
        "outside_cpu_steady": 100.0 * (1.0 - solver_cpu / run_cpu),
        "cpu_main": fig["cpu_main"],
        "outside_cpu_main": 100.0 * (1.0 - solver_cpu / fig["cpu_main"]),
        "units": fig["units"],
    }


def fmi_batching_estimate(repeats: int = 20) -> None:
    """Print the cost of pythonfmu's per-value get/set against numpy slices, per call and per
    flow step of the default scenario: the flow's 3072 velocities read and 3072 forces set,
    each turbine's 1536 velocities set once and its 1536 forces read at every one of the 4
    base steps (the master reads every connected output after each doStep)."""
    import numpy as np

    from helix_cosim.fmi.helix_flow_2t import HelixFlow2T
    from helix_cosim.fmi.helix_turbine import HelixTurbine

    def best(fn: Callable[[], Any]) -> float:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    rows = []
    for cls, get_names, set_names in (
        (HelixFlow2T, lambda n: ("_point_u_" in n or "_point_v_" in n or "_point_w_" in n),
         lambda n: "_point_f" in n),
        (HelixTurbine, lambda n: n.startswith("point_f"),
         lambda n: n.startswith("point_") and not n.startswith("point_f")),
    ):
        fmu = cls(instance_name="estimate")
        vr_of = {v.name: vr for vr, v in fmu.vars.items()}
        get_vrs = [vr_of[n] for n in vr_of if get_names(n)]
        set_vrs = [vr_of[n] for n in vr_of if set_names(n)]
        values = [0.5] * len(set_vrs)
        t_get = best(lambda fmu=fmu, vrs=get_vrs: fmu.get_real(vrs))
        t_set = best(lambda fmu=fmu, vrs=set_vrs, v=values: fmu.set_real(vrs, v))
        # the same traffic as numpy slices of a value array indexed by value reference
        store = np.zeros(len(fmu.vars))
        g0, s0 = min(get_vrs), min(set_vrs)
        contiguous = (get_vrs == list(range(g0, g0 + len(get_vrs)))
                      and set_vrs == list(range(s0, s0 + len(set_vrs))))
        get_slice = slice(g0, g0 + len(get_vrs))
        set_slice = slice(s0, s0 + len(set_vrs))
        t_get_np = best(lambda st=store, sl=get_slice: st[sl].tolist())
        t_set_np = best(lambda st=store, sl=set_slice, v=values: st.__setitem__(sl, v))
        rows.append((cls.__name__, len(get_vrs), len(set_vrs), t_get, t_set, t_get_np,
                     t_set_np, contiguous))
    print("FMI value traffic (median of repeats; the flow FMU once, each turbine FMU once):")
    total_now = total_np = 0.0
    for name, ng, ns, tg, ts, tgn, tsn, contiguous in rows:
        # per flow step: the flow gets and sets once; each of 2 turbines is read 4 times
        k_get, k_set = (1, 1) if name == "HelixFlow2T" else (8, 2)
        total_now += k_get * tg + k_set * ts
        total_np += k_get * tgn + k_set * tsn
        print(f"  {name}: get {ng} values {1e3 * tg:.2f} ms, set {ns} {1e3 * ts:.2f} ms "
              f"(pythonfmu per value); as numpy slices {1e3 * tgn:.2f} / {1e3 * tsn:.2f} ms; "
              f"value references contiguous: {contiguous}")
    print(f"  per 0.8 s flow step (flow + 2 turbines x 4 base steps): {1e3 * total_now:.1f} ms "
          f"now, {1e3 * total_np:.1f} ms by value-reference slices")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=40.0, help="simulated seconds")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--solver-steps", type=int, default=30,
                    help="timed steps of the solver-only case per repeat")
    ap.add_argument("--profile", type=Path, default=None,
                    help="write a cProfile of one extra coupled run to this file")
    ap.add_argument("--top", type=int, default=40, help="profile lines printed")
    ap.add_argument("--fmi-estimate", action="store_true",
                    help="only time pythonfmu's get/set against value-reference slices")
    args = ap.parse_args()
    if args.fmi_estimate:
        fmi_batching_estimate()
        return
    Master.instantiate = _timed(Master.instantiate)  # type: ignore[method-assign]
    Master.initialize = _timed(Master.initialize)  # type: ignore[method-assign]
    print(f"FMUs from {lt.FMU_DIR}; {args.stop_time:g} s simulated per coupled run, "
          f"load average {os.getloadavg()[0]:.1f} at start")
    rows = []
    for k in range(args.repeats):
        r = measure(args.stop_time, args.solver_steps)
        rows.append(r)
        units = ", ".join(f"{n} {t:.1f}" for n, t in r["units"].items())
        print(f"repeat {k + 1}: solver {r['solver_ms']:.1f} ms/step; coupled {r['wall']:.1f} s "
              f"wall (start-up {r['startup']:.1f} s), real-time x{r['factor']:.2f}, outside "
              f"the solver {r['outside']:.1f} % ({r['outside_steady']:.1f} % after start-up); "
              f"doStep s: {units}; CPU: solver {r['solver_cpu_ms']:.1f} ms/step, coupled "
              f"{r['cpu']:.1f} s (start-up {r['startup_cpu']:.1f} s), outside the solver "
              f"{r['outside_cpu']:.1f} % ({r['outside_cpu_steady']:.1f} % after start-up); "
              f"main thread {r['cpu_main']:.1f} s, outside the solver "
              f"{r['outside_cpu_main']:.1f} %",
              flush=True)

    def med(key: str) -> float:
        return statistics.median(r[key] for r in rows)

    units = {n: statistics.median(r["units"][n] for r in rows) for n in rows[0]["units"]}
    wall = med("wall")
    print(f"medians of {len(rows)} (load average {os.getloadavg()[0]:.1f} at the end):")
    print(f"  solver alone {med('solver_ms'):.1f} ms/step, coupled wall {wall:.1f} s, "
          f"start-up {med('startup'):.1f} s")
    for n, t in units.items():
        print(f"  {n:>14s} doStep {t:6.2f} s ({100 * t / wall:4.1f} %)")
    rest = wall - sum(units.values())
    print(f"  {'master+record':>14s}        {rest:6.2f} s ({100 * rest / wall:4.1f} %) "
          "(start-up, FMI get/set, recorder)")
    print(f"  outside the flow solver after start-up: {med('outside_steady'):.1f} %")
    print(f"  CPU time: solver alone {med('solver_cpu_ms'):.1f} ms/step, coupled run "
          f"{med('cpu'):.1f} s (start-up {med('startup_cpu'):.1f} s); outside the flow solver "
          f"{med('outside_cpu'):.1f} %, after start-up {med('outside_cpu_steady'):.1f} %; "
          f"main thread alone {med('cpu_main'):.1f} s, outside the solver "
          f"{med('outside_cpu_main'):.1f} %")
    print(f"coupled default: real-time x{med('factor'):.2f}")
    print(f"outside the flow solver: {med('outside'):.1f} %")
    if args.profile is not None:
        measure(args.stop_time, args.solver_steps, profile=args.profile)
        stats = pstats.Stats(str(args.profile))
        stats.sort_stats("tottime").print_stats(args.top)
        stats.sort_stats("cumulative").print_stats(args.top)


if __name__ == "__main__":
    main()
