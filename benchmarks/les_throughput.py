"""Throughput of the compact LES at the default grid (160 x 60 x 40, 20 m cells) or at a level
of the convergence ladder (``--level wake10``: the stretched wake grid, its kernel and dt).

Prints, per case: ms per RK3 step, cell updates per second and the real-time factor
(simulated / wall time) of the flow solver alone at the default dt. Cases:

* ``empty-uniform``: uniform inflow, no rotors;
* ``empty-turbulent``: log law + Mann box inflow, wall model (the box is generated once and
  then read from the cache, see helix_cosim.flow.turbulence_box);
* ``two-rotors-turbulent``: as above with two rotors 5 D apart; every step the flow side of
  the coupling runs (point velocities sampled, point forces set and spread).

Then (unless ``--coupled-stop 0``) the full co-simulation of the default two-turbine
turbulent scenario (``scenarios/les_2t_turbulent.toml``: two DTU 10 MW turbines with their
controllers, 1536 point velocities and forces exchanged per turbine and flow step) on the
``--level`` grid of the solver cases, for ``--coupled-stop`` simulated seconds, printing its
real-time factor and, from run.json's ``unit_wall_time_s``, the share of the wall time
spent outside the flow unit (turbine and controller FMUs, master, recording) and outside the
flow *solver* (the above plus the flow FMU's adapter and coupling, estimated with the
solver-only ms/step of this run).

Then the memory-bandwidth bound: a triad a = b + s c over float32 arrays of the field size
gives the machine's streaming bandwidth B [bytes/s]; one RK3 step of the solver streams at
least BYTES_PER_CELL_STEP bytes per cell (the field arrays each kernel reads and writes,
counted below), so B / BYTES_PER_CELL_STEP cell-updates/s is the most a memory-bound
solver could do; printed as ``solver at <P> % of the bandwidth bound``.

The two-turbine turbulent scenario also runs on the converged configuration (``--converged
LEVEL``, default the flow FMU's default wake grid, helix_cosim/resolution.py; '' skips it) and
prints ``converged configuration: real-time x<F>``.

The FMUs of the coupled run come from ``$HELIX_COSIM_FMU_DIR`` if set, else ``fmus/``.

Usage: python benchmarks/les_throughput.py [--steps N] [--threads T] [--precision P]
       [--cases a,b] [--coupled-stop S] [--level L] [--converged L]
       python benchmarks/les_throughput.py --inflow-stats [--spin-up S] [--average A]

``--inflow-stats`` instead runs the empty turbulent default domain and prints the hub-height
TI and the shear exponent over the rotor at 3, 8 and 13 D from the inlet (docs/flow.md).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # spinning BLAS threads steal a core

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from helix_cosim.flow.model import FlowConfig, FlowModel  # noqa: E402
from helix_cosim.resolution import DEFAULT_WAKE_CELL  # noqa: E402

SCENARIO = Path(__file__).resolve().parents[1] / "src/helix_cosim/scenarios/les_2t_turbulent.toml"
#: the FMUs of the coupled run: ``$HELIX_COSIM_FMU_DIR`` if set, else the repository's fmus/
FMU_DIR = Path(os.environ.get("HELIX_COSIM_FMU_DIR",
                              Path(__file__).resolve().parents[1] / "fmus")).resolve()

D = 178.3
#: flow parameters that set the grid, the projection and the LES step: replaced as a whole
#: when a run is put on a ladder level's grid
GRID_KEYS = ("nx", "ny", "nz", "dx", "dy", "dz", "wake_cell", "kernel_width", "les_dt",
             "domain_length", "domain_width", "domain_height", "core_margin", "stretch_ratio",
             "max_cell")
CASES = ("empty-uniform", "empty-turbulent", "two-rotors-turbulent")
#: field arrays (of the cell count) streamed per RK3 stage: eddy viscosity 4 (u, v, w in,
#: nu out), momentum RHS 7 (u, v, w, nu in, 3 out), stage update 21 (rhs, forces, fringe
#: targets, registers, velocities in; registers and velocities out), divergence 4, pressure
#: solve 12 (transforms in and out, complex spectra count twice), gradient 7; plus the CFL
#: check (4) once per step. x 4 bytes (float32).
BYTES_PER_CELL_STEP = 4 * (3 * (4 + 7 + 21 + 4 + 12 + 7) + 4)


def level_flow(level: str) -> dict:
    """Flow config keys of a study resolution / ladder level (grid, kernel, dt)."""
    from helix_cosim.study.cases import RESOLUTIONS

    g = dict(RESOLUTIONS[level])
    if "wake_cell" not in g:
        return {"grid": g}
    dt = 0.8 / np.ceil(0.8 / g["les_dt"] - 1e-9)  # the substep the 0.8 s exchange gives
    return {"grid": {"cell": g["wake_cell"]}, "kernel_width": g["kernel_width"], "dt": dt}


def _config(case: str, threads: int, precision: str, fft_workers: int,
            level: str = "default") -> FlowConfig:  # fmt: skip
    data: dict = {"threads": threads, "precision": precision, "fft_workers": fft_workers,
                  **level_flow(level)}  # fmt: skip
    if "turbulent" in case:
        data["inflow"] = "turbulent"
    y = 600.0
    data["turbines"] = [{"x": 3 * D, "y": y}, {"x": 8 * D, "y": y}]
    if "rotors" not in case:
        # the grid (a wake grid is built around rotors) but no rotors in the flow
        cfg = FlowConfig.from_dict(data)
        data = {**data, "grid": cfg.grid, "turbines": []}
        return FlowConfig(**{k: v for k, v in data.items() if k != "turbines"})
    return FlowConfig.from_dict(data)


def last_level_cache_bytes() -> int:
    """Size [bytes] of the largest CPU cache (sysfs, else sysconf; 64 MiB if neither says)."""
    sizes = []
    for f in Path("/sys/devices/system/cpu/cpu0/cache").glob("index*/size"):
        text = f.read_text().strip().upper()
        scale = {"K": 2**10, "M": 2**20, "G": 2**30}.get(text[-1:], 1)
        digits = text.rstrip("KMG")
        if digits.isdigit():
            sizes.append(int(digits) * scale)
    if not sizes and hasattr(os, "sysconf"):
        try:
            sizes.append(int(os.sysconf("SC_LEVEL3_CACHE_SIZE")))
        except (ValueError, OSError):
            pass
    return max(sizes) if sizes and max(sizes) > 0 else 64 * 2**20


def triad_bandwidth(n: int, repeats: int = 20) -> float:
    """Streaming bandwidth [bytes/s] of a = b + s c over float32 arrays of n values
    (3 arrays x 4 bytes per element moved; best of ``repeats``)."""
    b = np.random.default_rng(0).standard_normal(n).astype(np.float32)
    c = b[::-1].copy()
    a = np.empty_like(b)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.multiply(c, np.float32(1.5), out=a)
        np.add(a, b, out=a)
        best = min(best, time.perf_counter() - t0)
    # two passes: a = s c (read c, write a), a += b (read a, b, write a): 5 x 4 bytes
    return 5 * 4 * n / best


def memory_triad_values(n_cells: int) -> int:
    """Array length of the bound's triad: the field size, but at least so large that each
    array is 4x the last-level cache. The solver streams ~30 field arrays per stage, far more
    than the cache holds, so its bound is main memory; three arrays of a 1 M-cell float32
    field (12 MB) would sit in a 48 MB L3 and measure the cache instead (32 vs 9 GB/s
    measured on the 2-core development machine)."""
    return max(n_cells, last_level_cache_bytes())  # 4 bytes a value: each array 4x the cache


def run_case(case: str, steps: int, threads: int, precision: str, fft_workers: int,
             level: str = "default") -> dict:  # fmt: skip
    cfg = _config(case, threads, precision, fft_workers, level)
    model = FlowModel(cfg)
    t0 = time.perf_counter()
    model.initialize()
    t_init = time.perf_counter() - t0
    n_turb = len(cfg.turbines)
    thrust = 0.5 * cfg.air_density * np.pi * 89.15**2 * 0.75 * cfg.wind_speed**2

    def one_step() -> None:
        for t in range(n_turb):
            u, _, _ = model.point_velocities(t)
            fx = -thrust * (u / cfg.wind_speed) ** 2 / u.size
            model.set_point_forces(t, fx, np.zeros_like(fx), np.zeros_like(fx))
        model.step(cfg.dt)

    for _ in range(3):  # warm-up (loads the numba cache)
        one_step()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        one_step()
    wall = (time.perf_counter() - t0) / steps
    cpu = (time.process_time() - c0) / steps
    return {
        "case": case,
        "init_s": t_init,
        "ms_per_step": 1e3 * wall,
        "cpu_ms_per_step": 1e3 * cpu,  # this process's CPU time (less sensitive to load)
        "cells_per_s": cfg.grid.n_cells / wall,
        "realtime_factor": cfg.dt / wall,
        "dt": cfg.dt,
        "cfl": model.last_cfl,
    }


def coupled_measure(stop_time: float, level: str | None = None,
                    profile: Path | None = None) -> dict:  # fmt: skip
    """Run the default two-turbine turbulent scenario with all FMUs in this process (on a
    ladder level's grid when ``level`` is given) and return run.json's figures: ``wall``
    [s], ``units`` (doStep wall time per unit [s]) and ``factor`` (real-time factor), and
    ``cpu``: this process's CPU time over the run [s] (on a loaded machine a steadier
    measure of the work than the wall time), ``cpu_main``: that of the calling thread alone
    (the master and every FMU; not the heartbeat or other threads).
    ``profile``: write a cProfile of the run (FMUs included: pythonfmu runs them in this
    interpreter) to that file."""
    import cProfile
    import tomllib

    from helix_cosim.cosim.runner import run_scenario
    from helix_cosim.cosim.scenario import scenario_from_dict
    from helix_cosim.study.cases import RESOLUTIONS

    raw = tomllib.loads(SCENARIO.read_text())
    if level is not None:
        params = raw["flow"].setdefault("parameters", {})
        for key in GRID_KEYS:  # the scenario's own grid first (a wake grid wins over nx..dz)
            params.pop(key, None)
        params.update(RESOLUTIONS[level])
        raw["scenario"]["name"] = f"les_2t_turbulent_{level}"
    with tempfile.TemporaryDirectory() as tmp:
        overrides = {"stop_time": stop_time, "fmu_dir": str(FMU_DIR), "progress": False}
        scenario = scenario_from_dict(raw, source=str(SCENARIO), base_dir=SCENARIO.parent,
                                      overrides=overrides)  # fmt: skip
        prof = cProfile.Profile() if profile is not None else None
        if prof is not None:
            prof.enable()
        c0, m0 = time.process_time(), time.thread_time()
        result = run_scenario(scenario, output_dir=tmp)
        cpu, cpu_main = time.process_time() - c0, time.thread_time() - m0
        if prof is not None:
            prof.disable()
            prof.dump_stats(str(profile))
        info = json.loads((result.folder / "run.json").read_text())
    return {"wall": info["wall_time_s"], "units": info["unit_wall_time_s"],
            "factor": float(info["real_time_factor"]), "cpu": cpu, "cpu_main": cpu_main}


def solver_seconds(solver_ms_per_step: float, stop_time: float, level: str | None = None) -> float:
    """Wall time [s] the flow solver alone takes for ``stop_time`` simulated seconds at
    ``solver_ms_per_step`` (the ``two-rotors-turbulent`` case of :func:`run_case`)."""
    dt = _config("two-rotors-turbulent", 1, "float32", 1, level or "default").dt
    return solver_ms_per_step * 1e-3 * stop_time / dt


def outside_solver_share(figures: dict, solver_ms_per_step: float, stop_time: float,
                         level: str | None = None) -> float:  # fmt: skip
    """Share [%] of a coupled run's wall time spent outside the flow solver's own steps."""
    return 100.0 * (1.0 - solver_seconds(solver_ms_per_step, stop_time, level) / figures["wall"])


def coupled_run(stop_time: float, solver_ms_per_step: float | None,
                level: str | None = None) -> float:  # fmt: skip
    """Run the default two-turbine turbulent scenario with all FMUs and print its figures
    (on a ladder level's grid when ``level`` is given); returns the real-time factor."""
    info = coupled_measure(stop_time, level)
    wall, units = info["wall"], info["units"]
    flow = units["flow"]
    print(
        f"coupled {SCENARIO.name}, {stop_time:g} s simulated: {wall:.1f} s wall, "
        f"real-time x{info['factor']:.2f}"
    )
    for name, t in units.items():
        print(f"  {name:>14s}: {t:7.1f} s ({100 * t / wall:4.1f} %)")
    rest = wall - sum(units.values())
    print(f"  {'master+record':>14s}: {rest:7.1f} s ({100 * rest / wall:4.1f} %)")
    print(f"  outside the flow unit: {100 * (1 - flow / wall):.1f} % of the wall time")
    if solver_ms_per_step is not None:
        solver = solver_seconds(solver_ms_per_step, stop_time, level)
        print(
            f"  (solver alone {solver_ms_per_step:.1f} ms/step x "
            f"{round(solver * 1e3 / solver_ms_per_step)} steps = {solver:.1f} s)"
        )
        if solver > flow:
            # the solver-only case ran slower per step than the whole flow unit did in the
            # run (few steps, another load): no share can be formed from it
            print(f"outside the flow solver: n/a (the solver-only estimate {solver:.1f} s "
                  f"exceeds the flow unit's {flow:.1f} s; in-run figure: python "
                  f"benchmarks/coupled_profile.py --level {level or 'default'})")
        else:
            print(f"outside the flow solver: "
                  f"{outside_solver_share(info, solver_ms_per_step, stop_time, level):.1f} %")
    return info["factor"]


def inflow_stats(spin_up: float, average: float, threads: int) -> None:
    """Hub-height TI and rotor shear exponent in the empty turbulent default domain."""
    cfg = FlowConfig.from_dict({"inflow": "turbulent", "threads": threads})
    model = FlowModel(cfg)
    model.initialize()
    g = cfg.grid
    columns = [round(n * D / g.dx) for n in (3, 8, 13)]
    k = int((cfg.hub_height - 0.5 * g.dz) // g.dz)  # cell centres below/above the hub
    f = (cfg.hub_height - g.z_centres[k]) / g.dz
    rotor = np.abs(g.z_centres - cfg.hub_height) <= 89.15
    hub_series, profiles = [], []
    t0 = time.perf_counter()
    while model.time < spin_up + average - 1e-9:
        model.step(cfg.dt)
        if model.time >= spin_up:
            u = model.solver.u
            hub_series.append([(1 - f) * u[i, :, k] + f * u[i, :, k + 1] for i in columns])
            profiles.append([u[i].mean(axis=0) for i in columns])
    wall = time.perf_counter() - t0
    hub = np.array(hub_series)  # (time, station, y)
    prof = np.array(profiles).mean(axis=0)  # (station, z)
    print(f"{len(hub)} samples after {spin_up:g} s spin-up, {wall:.0f} s wall time")
    for n, i in enumerate(columns):
        mean, std = hub[:, n].mean(axis=0), hub[:, n].std(axis=0)
        zr = g.z_centres[rotor]
        alpha = np.polyfit(np.log(zr / cfg.hub_height), np.log(prof[n][rotor]), 1)[0]
        print(
            f"x = {i * g.dx:6.0f} m: U_hub {mean.mean():.2f} m/s, TI_hub "
            f"{100 * np.mean(std / mean):.2f} %, shear exponent {alpha:.3f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--fft-workers", type=int, default=1)
    parser.add_argument("--precision", default="float32", choices=("float32", "float64"))
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument(
        "--coupled-stop",
        type=float,
        default=240.0,
        help="simulated seconds of the coupled scenario (0: skip)",
    )
    parser.add_argument("--level", default="default",
                        help="study resolution / ladder level of the solver cases")
    parser.add_argument("--converged", default=f"wake{DEFAULT_WAKE_CELL:g}",
                        help="ladder level whose coupled 2-turbine run is timed as the "
                        "converged configuration (default: the flow FMU's default, "
                        "docs/convergence.md; '' to skip)")
    parser.add_argument("--inflow-stats", action="store_true")
    parser.add_argument("--spin-up", type=float, default=400.0)
    parser.add_argument("--average", type=float, default=1200.0)
    args = parser.parse_args()
    if args.inflow_stats:
        inflow_stats(args.spin_up, args.average, args.threads)
        return
    g = _config("two-rotors-turbulent", 1, "float32", 1, args.level).grid
    print(
        f"level {args.level}: grid {g.nx} x {g.ny} x {g.nz} = {g.n_cells} cells, {g.dx:g} m "
        f"in x{'' if g.uniform else ' and in the wake core (stretched outside)'}; "
        f"precision {args.precision}, numba threads {args.threads}, fft workers "
        f"{args.fft_workers}, {args.steps} steps"
    )
    n_triad = memory_triad_values(g.n_cells)
    bandwidth = triad_bandwidth(n_triad)
    bound = bandwidth / BYTES_PER_CELL_STEP
    cached = triad_bandwidth(g.n_cells)
    print(f"triad bandwidth {bandwidth / 1e9:.1f} GB/s over {n_triad} float32 values "
          f"(main memory; {cached / 1e9:.1f} GB/s over the field's {g.n_cells}, "
          f"cache-resident): bound {bound / 1e6:.1f} M cell-updates/s at "
          f"{BYTES_PER_CELL_STEP} bytes per cell and step")  # fmt: skip
    dt = _config("two-rotors-turbulent", 1, "float32", 1, args.level).dt
    for target in (10.0, 20.0):
        need = target / dt * g.n_cells * BYTES_PER_CELL_STEP
        print(f"real-time x{target:g} at dt {dt:g} s needs {need / 1e9:.1f} GB/s "
              f"({100 * need / bandwidth:.0f} % of the measured bandwidth) even at the bound")
    solver_ms = None
    for case in args.cases.split(","):
        if case not in CASES:
            raise ValueError(f"unknown case {case!r}; allowed: {', '.join(CASES)}")
        r = run_case(case, args.steps, args.threads, args.precision, args.fft_workers,
                     args.level)  # fmt: skip
        if case == "two-rotors-turbulent":
            solver_ms = r["ms_per_step"]
        print(
            f"{r['case']:>22s}: {r['ms_per_step']:6.1f} ms/step  "
            f"{r['cells_per_s'] / 1e6:5.2f} M cell-updates/s  "
            f"real-time x{r['realtime_factor']:5.1f} at dt {r['dt']:g} s  "
            f"(CFL {r['cfl']:.2f}, init {r['init_s']:.1f} s)"
        )
        if case == "two-rotors-turbulent":
            print(f"solver at {100 * r['cells_per_s'] / bound:.0f} % of the bandwidth bound")
    if args.coupled_stop > 0:
        # on the solver cases' grid, so that "outside the flow solver" compares like with
        # like (the shipped scenario itself runs on the wake12.5 grid)
        factor = coupled_run(args.coupled_stop, solver_ms, args.level)
        print(f"coupled default: real-time x{factor:.1f}")
        if args.converged:
            solver = run_case("two-rotors-turbulent", args.steps, args.threads,
                              args.precision, args.fft_workers, args.converged)  # fmt: skip
            factor = coupled_run(args.coupled_stop, solver["ms_per_step"], args.converged)
            print(f"converged configuration: real-time x{factor:.1f} ({args.converged})")


if __name__ == "__main__":
    main()
