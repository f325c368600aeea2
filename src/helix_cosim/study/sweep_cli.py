"""``helix-cosim sweep``: a grid of strategy x pitch amplitude x Strouhal number on one layout,
run like the study (Dask, resumable, records), and its farm-power map: ``sweep.csv``,
``sweep.md`` and ``sweep_<strategy>.png`` (farm power gain and T1 power loss against A and St,
with bootstrap standard errors) in the output folder."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from helix_cosim.study.cases import LAYOUTS, RESOLUTIONS, SWEEP_STRATEGIES, StudySettings


def add_arguments(p: argparse.ArgumentParser) -> None:
    d = StudySettings()
    p.add_argument("-o", "--output-dir", type=Path, default=Path("results") / "sweep",
                   help="sweep folder (runs, frozen FMUs, records, table and figures); "
                   "default results/sweep")  # fmt: skip
    p.add_argument("--records", type=Path, default=None,
                   help="compact run records (small; commit them to keep the sweep); default "
                   "<output-dir>/records")  # fmt: skip
    p.add_argument("--fmu-dir", type=Path,
                   default=Path(os.environ.get("HELIX_COSIM_FMU_DIR", "fmus")),
                   help="built FMUs (copied into the sweep folder); default fmus")  # fmt: skip
    p.add_argument("--strategies", nargs="+", default=list(SWEEP_STRATEGIES),
                   help=f"excitation of T1: {', '.join(SWEEP_STRATEGIES)} (helix "
                   "counter-clockwise, clockwise, dynamic induction); default all")  # fmt: skip
    p.add_argument("--amplitudes", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0, 5.0],
                   help="pitch amplitudes A [deg] (default 1 2 3 4 5)")  # fmt: skip
    p.add_argument("--strouhal", type=float, nargs="+", default=[0.15, 0.25, 0.35, 0.5],
                   help="Strouhal numbers St = f_e D / U (default 0.15 0.25 0.35 0.5)")
    p.add_argument("--layout", default="2T",
                   help=f"turbine row: {', '.join(LAYOUTS)} (default 2T: T2 5 D behind T1)")
    p.add_argument("--seeds", type=int, nargs="+", default=list(d.seeds),
                   help="inflow seeds; every point runs on each (default 1)")  # fmt: skip
    p.add_argument("--resolution", default=d.resolution,
                   help=f"LES grid: {', '.join(RESOLUTIONS)} (default {d.resolution})")
    p.add_argument("--spin-up", type=float, default=d.spin_up,
                   help=f"spin-up excluded from the statistics [s] ({d.spin_up:g})")
    p.add_argument("--averaging", type=float, default=d.averaging,
                   help=f"averaging time after the spin-up [s] ({d.averaging:g})")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes, i.e. parallel runs (default: the available "
                   "cores)")  # fmt: skip
    p.add_argument("--scheduler", default=None,
                   help="run on the existing dask cluster of this scheduler (tcp://HOST:PORT); "
                   "its workers must see the output folder at the same path")  # fmt: skip
    p.add_argument("--no-run", action="store_true",
                   help="no simulations: record the finished runs, then write the table and "
                   "figures from the records")  # fmt: skip


def input_error(args: argparse.Namespace) -> str | None:
    """What is wrong with the options (None: nothing), naming the option and the allowed
    values; checked before anything runs."""
    from helix_cosim.study.cluster import scheduler_address_problem
    from helix_cosim.study.sweep import SweepGrid

    if args.resolution not in RESOLUTIONS:
        return f"--resolution {args.resolution!r}: allowed {', '.join(RESOLUTIONS)}"
    if not (math.isfinite(args.spin_up) and args.spin_up >= 0.0):
        return f"--spin-up {args.spin_up:g}: allowed >= 0 s"
    if not (math.isfinite(args.averaging) and args.averaging > 0.0):
        return f"--averaging {args.averaging:g}: allowed > 0 s"
    if any(s < 0 for s in args.seeds) or len(set(args.seeds)) != len(args.seeds):
        return f"--seeds {' '.join(map(str, args.seeds))}: allowed distinct integers >= 0"
    if args.workers is not None and args.workers < 1:
        return f"--workers must be >= 1, got {args.workers}"
    if args.scheduler is not None:
        problem = scheduler_address_problem(args.scheduler)
        if problem is not None:
            return problem
    try:
        SweepGrid(tuple(args.strategies), tuple(args.amplitudes), tuple(args.strouhal),
                  args.layout)  # fmt: skip
    except ValueError as exc:
        return str(exc)
    if not args.no_run:
        fmu_dir = Path(args.fmu_dir)
        if not fmu_dir.is_dir():
            return f"--fmu-dir {str(fmu_dir)!r} is not a folder (build the FMUs: make fmus)"
        if not any(fmu_dir.glob("*.fmu")):
            return f"--fmu-dir {str(fmu_dir)!r} holds no .fmu files (build them: make fmus)"
    return None


def cmd_sweep(args: argparse.Namespace) -> int:
    """Record what finished, simulate what has no record, write the map from the records."""
    from helix_cosim.study.records import (
        RUNS_SUBDIR,
        collect_records,
        read_records,
        write_study_file,
    )
    from helix_cosim.study.resume import simulate_unrecorded
    from helix_cosim.study.sweep import SweepGrid, sweep_runs, sweep_table, write_sweep_table
    from helix_cosim.study.sweep_figures import sweep_maps

    def log(message: str) -> None:
        print(f"{time.strftime('%H:%M:%S')} {message}", flush=True)

    problem = input_error(args)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    settings = StudySettings(resolution=args.resolution, spin_up=args.spin_up,
                             averaging=args.averaging, seeds=tuple(args.seeds),
                             layouts=(args.layout,))  # fmt: skip
    grid = SweepGrid(tuple(args.strategies), tuple(args.amplitudes), tuple(args.strouhal),
                     args.layout)  # fmt: skip
    runs = sweep_runs(settings, grid)
    records = args.records or Path(args.output_dir) / "records"
    collect_records(args.output_dir, records, runs, log)
    write_study_file(records, settings, runs, note="helix-cosim sweep")
    failed = []
    if not args.no_run:
        code, failed = simulate_unrecorded(
            "sweep", runs, records, args.output_dir, args.fmu_dir, workers=args.workers,
            scheduler=args.scheduler, note="helix-cosim sweep", log=log)  # fmt: skip
        if code is not None:
            return code
    wanted = {r.run_id: r.config_hash() for r in runs}
    have = [r for r in read_records(Path(records) / RUNS_SUBDIR)
            if wanted.get(r.meta.get("run_id")) == r.meta.get("config_hash")]  # fmt: skip
    try:
        rows = sweep_table(have, grid)
    except ValueError as exc:
        print(f"error: {exc}: run the sweep first (records in {records})", file=sys.stderr)
        return 2
    if not rows:
        print(f"error: no sweep point recorded in {records}: run the sweep first",
              file=sys.stderr)  # fmt: skip
        return 2
    csv_path, md_path = write_sweep_table(rows, args.output_dir)
    figures = sweep_maps(rows, args.output_dir, args.layout)
    missing = len(runs) - len(have)
    points = len(grid.strategies) * len(grid.amplitudes) * len(grid.strouhals)
    print(f"sweep: {len(rows)} points of {points}"
          f"{f' ({missing} runs missing)' if missing else ''}; table {csv_path}, {md_path}; "
          f"figures {', '.join(str(f) for f in figures)}")  # fmt: skip
    return 1 if failed else 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``sweep`` command to the main CLI's subparsers."""
    p = subparsers.add_parser("sweep", help="strategy x amplitude x Strouhal sweep and its "
                              "farm-power map", description=__doc__)  # fmt: skip
    add_arguments(p)
    p.set_defaults(func=cmd_sweep)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sweep", description=__doc__)
    add_arguments(parser)
    return cmd_sweep(parser.parse_args(argv))
