"""``helix-cosim study``: run the helix study (resumable) and write its tables, figures and
report. ``register(subparsers)`` adds the command to the main CLI; ``orchestrator/study.py``
calls :func:`main` directly."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from helix_cosim.study.cases import (
    CASE_NAMES,
    DYNAMIC_CASES,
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
        default=Path("docs"),
        help="where study.md and study/ (figures, tables) go; default docs",
    )
    p.add_argument(
        "--fmu-dir",
        type=Path,
        default=Path(os.environ.get("HELIX_COSIM_FMU_DIR", "fmus")),
        help="built FMUs (copied into the study folder); default fmus",
    )
    p.add_argument(
        "--resolution",
        choices=tuple(RESOLUTIONS),
        default=d.resolution,
        help="LES grid (default: the flow unit's 20 m grid)",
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
        help="subset of the nine cases (greedy is always added)",
    )
    p.add_argument(
        "--sets",
        nargs="+",
        choices=SETS,
        default=list(SETS),
        help="run groups: caseII (nine cases x two layouts), caseI (mechanism), "
        "sweep (Strouhal sweep)",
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
        help="extra Strouhal numbers of the sweep (St 0.25 comes from the nine cases)",
    )
    p.add_argument(
        "--case1-periods",
        type=float,
        default=d.case1_periods,
        help="Case I excitation periods after its spin-up",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="parallel runs (default: the available cores)"
    )
    p.add_argument("--note", default="", help="model/calibration state, quoted in the report")
    p.add_argument("--no-run", action="store_true", help="only (re)write tables and report")
    p.add_argument("--no-report", action="store_true", help="only run the simulations")


def _input_error(args: argparse.Namespace) -> str | None:
    """What is wrong with the options that no settings check sees (None: nothing)."""
    if args.workers is not None and args.workers < 1:
        return f"--workers must be >= 1, got {args.workers}"
    if not args.no_run:
        fmu_dir = Path(args.fmu_dir)
        if not fmu_dir.is_dir():
            return f"--fmu-dir {str(fmu_dir)!r} is not a folder (build the FMUs: make fmus)"
        if not any(fmu_dir.glob("*.fmu")):
            return f"--fmu-dir {str(fmu_dir)!r} holds no .fmu files (build them: make fmus)"
    return None


def cmd_study(args: argparse.Namespace) -> int:
    from helix_cosim.study.report import analyze_study
    from helix_cosim.study.runner import STUDY_FILE, StudyBusy, StudyInterrupted, run_study

    problem = _input_error(args)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    if not args.no_run:
        try:
            settings = StudySettings(
                resolution=args.resolution,
                spin_up=args.spin_up,
                averaging=args.averaging,
                seeds=tuple(args.seeds),
                strouhal_sweep=tuple(args.strouhal),
                sweep_cases=tuple(args.sweep_cases),
                case1_periods=args.case1_periods,
            )
            runs = study_runs(settings, tuple(args.cases) if args.cases else None, tuple(args.sets))
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        t0 = time.perf_counter()
        try:
            outcomes = run_study(
                runs,
                args.output_dir,
                args.fmu_dir,
                workers=args.workers,
                note=args.note,
                log=lambda m: print(f"{time.strftime('%H:%M:%S')} {m}", flush=True),
            )
        except (StudyBusy, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except StudyInterrupted as exc:
            print(f"study {exc} (finished runs kept; run again to resume)", file=sys.stderr)
            return exc.exit_code
        print(f"simulations: {(time.perf_counter() - t0) / 60:.1f} min wall")
        failed = [o for o in outcomes if o.status == "failed"]
        if failed:
            print(
                f"{len(failed)} run(s) failed: {', '.join(o.run_id for o in failed)} "
                "(partial results in runs/.failed; run again to retry)",
                file=sys.stderr,
            )
    else:
        failed = []
    if not args.no_report:
        if not (Path(args.output_dir) / STUDY_FILE).is_file():
            print(f"error: no {Path(args.output_dir) / STUDY_FILE}: run the study first",
                  file=sys.stderr)
            return 2
        report = analyze_study(args.output_dir, args.docs_dir, note=args.note)
        print(f"report: {report}")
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
