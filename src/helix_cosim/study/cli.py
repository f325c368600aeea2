"""``helix-cosim study``: run the helix study (resumable) and write its tables, figures and
report. ``register(subparsers)`` adds the command to the main CLI; ``orchestrator/study.py``
calls :func:`main` directly."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from helix_cosim.contracts import DEFAULT_FMU_DIR, FMU_DIR_ENV
from helix_cosim.study.cases import (
    CASE_NAMES,
    DYNAMIC_CASES,
    LAYOUTS,
    RESOLUTIONS,
    StudySettings,
    study_runs,
)

SETS = ("caseII", "caseI", "sweep")


def add_arguments(p: argparse.ArgumentParser) -> None:
    d = StudySettings()
    p.add_argument(
        "-o",
        "--output-dir",
        type=Path,
        default=Path("results") / "study",
        help="study folder (runs, frozen FMUs, study.json); default results/study",
    )
    p.add_argument(
        "--docs-dir",
        type=Path,
        default=None,
        help="where study.md and study/ (figures, tables) go; default docs (with "
        "--warm-start: <output-dir>/report)",
    )
    p.add_argument(
        "--records",
        type=Path,
        default=None,
        help="compact run records and the study file (small; commit them); default "
        "<docs-dir>/study/records/<resolution> (with --warm-start: <output-dir>/records)",
    )
    p.add_argument(
        "--warm-start",
        action="store_true",
        help="spin up the flow once per seed and layout (greedy) and fork every Case II "
        "and sweep run from its restart file (docs/cosim.md 'Restart files', docs/study.md "
        "'Run time'); off by default: the committed study was run cold",
    )
    p.add_argument(
        "--fmu-dir",
        type=Path,
        default=Path(os.environ.get(FMU_DIR_ENV, DEFAULT_FMU_DIR)),
        help="built FMUs (copied into the study folder); default fmus",
    )
    p.add_argument(
        "--resolution",
        choices=tuple(RESOLUTIONS),
        default=d.resolution,
        help=f"LES grid (default {d.resolution}: the converged wake grid, docs/convergence.md)",
    )
    p.add_argument(
        "--spin-up",
        type=float,
        default=d.spin_up,
        help=f"Case II spin-up excluded from the statistics [s] ({d.spin_up:g})",
    )
    p.add_argument(
        "--averaging",
        type=float,
        default=d.averaging,
        help=f"Case II averaging time after the spin-up [s] ({d.averaging:g})",
    )
    p.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=list(d.seeds),
        help="inflow seeds; every case runs on each (default 1)",
    )
    p.add_argument(
        "--cases",
        nargs="+",
        choices=CASE_NAMES,
        default=None,
        help="subset of the cases (the nine and ccw_cl; greedy is always added)",
    )
    p.add_argument(
        "--sets",
        nargs="+",
        choices=SETS,
        default=list(SETS),
        help="run groups: caseII (every case x two layouts), caseI (mechanism), "
        "sweep (Strouhal sweep)",
    )
    p.add_argument(
        "--layouts",
        nargs="+",
        choices=tuple(LAYOUTS),
        default=list(d.layouts),
        help="Case II layouts (default 1T 2T; row3 adds a row of three with its farm table)",
    )
    p.add_argument(
        "--sweep-cases",
        nargs="+",
        choices=DYNAMIC_CASES,
        default=list(d.sweep_cases),
        help="cases whose Strouhal number the sweep varies (default dic4, as the method asks)",
    )
    p.add_argument(
        "--strouhal",
        type=float,
        nargs="+",
        default=list(d.strouhal_sweep),
        help="extra Strouhal numbers of the sweep (St 0.25 comes from the Case II runs)",
    )
    p.add_argument(
        "--case1-periods",
        type=float,
        default=d.case1_periods,
        help="Case I excitation periods after its spin-up",
    )
    p.add_argument(
        "--workers", type=int, default=None,
        help="local worker processes, i.e. parallel runs (default: the available cores)",
    )
    p.add_argument("--scheduler", default=None,
                   help="run on the existing dask cluster of this scheduler (tcp://HOST:PORT); "
                   "its workers must see --output-dir at the same path")  # fmt: skip
    p.add_argument("--note", default="", help="model/calibration state, quoted in the report")
    p.add_argument("--no-run", action="store_true",
                   help="no simulations: record the finished runs of --output-dir, then "
                   "(re)write tables and report from the records")  # fmt: skip
    p.add_argument("--no-report", action="store_true", help="only run the simulations")


def _input_error(args: argparse.Namespace) -> str | None:
    """What is wrong with the options that no settings check sees (None: nothing)."""
    if args.workers is not None and args.workers < 1:
        return f"--workers must be >= 1, got {args.workers}"
    if args.scheduler is not None:
        from helix_cosim.study.cluster import scheduler_address_problem

        problem = scheduler_address_problem(args.scheduler)
        if problem is not None:
            return problem
    if not args.no_run:
        fmu_dir = Path(args.fmu_dir)
        if not fmu_dir.is_dir():
            return f"--fmu-dir {str(fmu_dir)!r} is not a folder (build the FMUs: make fmus)"
        if not any(fmu_dir.glob("*.fmu")):
            return f"--fmu-dir {str(fmu_dir)!r} holds no .fmu files (build them: make fmus)"
    return None


def _settings(args: argparse.Namespace) -> StudySettings:
    return StudySettings(
        resolution=args.resolution,
        spin_up=args.spin_up,
        averaging=args.averaging,
        seeds=tuple(args.seeds),
        strouhal_sweep=tuple(args.strouhal),
        sweep_cases=tuple(args.sweep_cases),
        case1_periods=args.case1_periods,
        layouts=tuple(args.layouts),
    )


def cmd_study(args: argparse.Namespace) -> int:
    """Record what finished, simulate what has no record, write the report from the records."""
    from helix_cosim.study.records import (
        collect_records,
        default_records_dir,
        recorded,
        write_study_file,
    )
    from helix_cosim.study.report import analyze_study
    from helix_cosim.study.resume import simulate_unrecorded

    def log(message: str) -> None:
        print(f"{time.strftime('%H:%M:%S')} {message}", flush=True)

    if args.docs_dir is None:  # a warm-started study never overwrites the committed report
        args.docs_dir = Path(args.output_dir) / "report" if args.warm_start else Path("docs")
    if args.warm_start and args.records is None:
        args.records = Path(args.output_dir) / "records"
    problem = _input_error(args)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    try:
        settings = _settings(args)
        runs = study_runs(settings, tuple(args.cases) if args.cases else None, tuple(args.sets),
                          warm_start=args.warm_start)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    records = args.records or default_records_dir(args.docs_dir, settings.resolution)
    collect_records(args.output_dir, records, runs, log)  # runs finished by an earlier call
    if args.no_run and not recorded(records, runs):
        print(f"error: no records of these runs in {records} and no finished ones in "
              f"{args.output_dir}: run the study first", file=sys.stderr)  # fmt: skip
        return 2
    write_study_file(records, settings, runs, args.note)
    failed = []
    if not args.no_run:
        code, failed = simulate_unrecorded(
            "study", runs, records, args.output_dir, args.fmu_dir, workers=args.workers,
            scheduler=args.scheduler, note=args.note, log=log)  # fmt: skip
        if code is not None:
            return code
    if not args.no_report:
        report = analyze_study(records, args.docs_dir, note=args.note)
        print(f"report: {report}; records: {records} (commit them)")
    return 1 if failed else 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``study`` command to the main CLI's subparsers."""
    p = subparsers.add_parser(
        "study", help="run the helix study and write its report", description=__doc__
    )
    add_arguments(p)
    p.set_defaults(func=cmd_study)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="study", description=__doc__)
    add_arguments(parser)
    return cmd_study(parser.parse_args(argv))
