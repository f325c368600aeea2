"""``helix-cosim convergence``: run the wake convergence ladder and write its page.

Resumable across machines: a run whose compact record is in ``--records`` is never run
again; finished runs are reduced to records as soon as their level's runs end. Without
``--no-run`` the missing runs are simulated level by level (coarse first), the first inflow
seed on every level before the second seed's runs, and after each group
``ladder.csv``, ``ladder.png`` and ``docs/convergence.md`` are rewritten from the records.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from helix_cosim.study.cases import RESOLUTIONS
from helix_cosim.study.compact import read_all
from helix_cosim.study.convergence import (
    LEVELS,
    collect,
    done_keys,
    ladder_figure,
    ladder_rows,
    ladder_runs,
    results_root,
    write_ladder_csv,
    write_report,
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--levels", nargs="+", default=list(LEVELS), choices=tuple(RESOLUTIONS),
                   help="ladder levels, coarse to fine (default: %(default)s)")
    p.add_argument("--seeds", nargs="+", type=int, default=[1, 2],
                   help="inflow seeds: the first on every level, all on the two finest")
    p.add_argument("--spin-up", type=float, default=200.0, help="Case II spin-up [s]")
    p.add_argument("--averaging", type=float, default=800.0, help="Case II averaging [s]")
    p.add_argument("--case1-spin-up", type=float, default=240.0, help="Case I spin-up [s]")
    p.add_argument("--case1-periods", type=float, default=2.0,
                   help="Case I excitation periods after the spin-up")
    p.add_argument("--flows", nargs="+", default=["caseI", "caseII"],
                   choices=("caseI", "caseII"),
                   help="simulate only these inflow cases' runs (Case I: uniform laminar, "
                   "cheap; Case II: turbulent); the page uses every record either way")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes, i.e. parallel runs (default: cores)")
    p.add_argument("--scheduler", default=None,
                   help="run on the existing dask cluster of this scheduler (tcp://HOST:PORT); "
                   "its workers must see --output-dir at the same path")  # fmt: skip
    p.add_argument("--fmu-dir", type=Path, default=Path("fmus"), help="built FMUs")
    p.add_argument("-o", "--output-dir", type=Path, default=Path("results/convergence"),
                   help="run folders (large; not committed)")
    p.add_argument("--records", type=Path, default=Path("docs/convergence/runs"),
                   help="compact run records (small; commit them)")
    p.add_argument("--docs-dir", type=Path, default=Path("docs"),
                   help="where convergence.md and convergence/ladder.* go")
    p.add_argument("--no-run", action="store_true", help="only rewrite the table and page")


def write_outputs(records: Path, docs: Path) -> Path:
    """ladder.csv, ladder.png and convergence.md from the records; returns the page."""
    rows = ladder_rows(read_all(records))
    out = docs / "convergence"
    write_ladder_csv(rows, out / "ladder.csv")
    figure = ladder_figure(rows, out / "ladder.png") if rows else None
    expected = [r.key for r in ladder_runs()]
    done = done_keys(records)
    return write_report(rows, docs, figure, [k for k in expected if k not in done],
                        len(expected))  # fmt: skip


def cmd_convergence(args: argparse.Namespace) -> int:
    from helix_cosim.study.runner import StudyBusy, StudyInterrupted

    try:
        return _convergence(args)
    except StudyBusy as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except StudyInterrupted as exc:
        print(f"convergence: interrupted ({exc}); finished runs are kept, rerun to resume",
              file=sys.stderr)  # fmt: skip
        return exc.exit_code


def _convergence(args: argparse.Namespace) -> int:
    from helix_cosim.study.cluster import scheduler_address_problem
    from helix_cosim.study.runner import run_study

    def log(msg: str) -> None:
        print(f"{time.strftime('%H:%M:%S')} {msg}", flush=True)

    try:
        runs = ladder_runs(tuple(args.levels), tuple(args.seeds), args.spin_up, args.averaging,
                           args.case1_spin_up, args.case1_periods)  # fmt: skip
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        if args.scheduler is not None and scheduler_address_problem(args.scheduler):
            raise ValueError(scheduler_address_problem(args.scheduler))
        if not args.no_run and not (args.fmu_dir / "HelixFlow1T.fmu").is_file():
            raise ValueError(f"--fmu-dir {args.fmu_dir}: no HelixFlow1T.fmu (run make fmus)")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    collect(args.output_dir, args.records, tuple(args.levels), log)
    failed = 0
    if not args.no_run:
        done = done_keys(args.records)
        todo = [r for r in runs if r.key not in done and r.run.flow_set in args.flows]
        log(f"convergence: {len(runs)} runs, {len(runs) - len(todo)} with a record or "
            f"not of --flows {' '.join(args.flows)}, {len(todo)} to simulate")  # fmt: skip
        # first seed on every level (coarse to fine) first: the verdict's comparison of the
        # finest levels is complete before the second seed's runs start
        first = args.seeds[0]
        for phase in ([r for r in todo if r.run.seed in (0, first)],
                      [r for r in todo if r.run.seed not in (0, first)]):  # fmt: skip
            for level in args.levels:
                level_runs = [r.run for r in phase if r.level == level]
                if not level_runs:
                    continue
                outcomes = run_study(level_runs, results_root(args.output_dir, level),
                                     args.fmu_dir, workers=args.workers,
                                     scheduler=args.scheduler, log=log)  # fmt: skip
                failed += sum(o.status == "failed" for o in outcomes)
                collect(args.output_dir, args.records, (level,), log)
                write_outputs(args.records, args.docs_dir)
    page = write_outputs(args.records, args.docs_dir)
    log(f"convergence: {page}, {args.docs_dir / 'convergence' / 'ladder.csv'}")
    return 1 if failed else 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``convergence`` command to the main CLI's subparsers."""
    p = subparsers.add_parser("convergence", help="run the wake convergence ladder",
                              description=__doc__)  # fmt: skip
    add_arguments(p)
    p.set_defaults(func=cmd_convergence)
    return p
