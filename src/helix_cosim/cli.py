"""Command line: ``helix-cosim run|validate|build-fmus|demo|plot|describe|tune|study|convergence``.

``orchestrator/run.py SCENARIO`` is the same as ``helix-cosim run SCENARIO``.
Exit codes: 0 success, 1 simulation failed (partial results on disk), 2 bad input or a
results folder that exists or is in use (nothing ran), 130/143 interrupted by SIGINT/SIGTERM
(the results up to then on disk, status "interrupted").
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from helix_cosim import __version__
from helix_cosim.contracts import DEFAULT_FMU_DIR, FMU_DIR_ENV


def _default_fmu_dir() -> Path:
    return Path(os.environ.get(FMU_DIR_ENV, DEFAULT_FMU_DIR))


def _add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a scenario file (TOML)")
    p.add_argument("scenario", type=Path, help="scenario TOML file")
    p.add_argument("-o", "--output-dir", type=Path, default=None,
                   help="parent folder of the results (default: [simulation] output_dir)")
    p.add_argument("--stop-time", type=float, default=None, help="override stop time [s]")
    p.add_argument("--base-step", type=float, default=None, help="override macro step H [s]")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default=None)
    p.add_argument("--fmu-dir", type=Path, default=None, help="override [simulation] fmu_dir")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plot", action="store_true", help="skip the summary figure")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing results folder of the same name")
    p.add_argument("--save-restart", action="store_true",
                   help="write the restart file <results>/restart.h5 at the stop time (the "
                   "full co-simulation state, docs/cosim.md 'Restart files')")
    p.add_argument("--restart-from", type=Path, default=None, metavar="RESTART_H5",
                   help="fork from a restart file: start at its time with its state (a "
                   "controller that differs starts fresh there)")
    p.set_defaults(func=cmd_run)

    v = sub.add_parser("validate", help="check a scenario and its FMUs without running it")
    v.add_argument("scenario", type=Path)
    v.add_argument("--fmu-dir", type=Path, default=None)
    v.set_defaults(func=cmd_validate)


def _overrides(args: argparse.Namespace) -> dict:
    return {
        "stop_time": getattr(args, "stop_time", None),
        "base_step": getattr(args, "base_step", None),
        "algorithm": getattr(args, "algorithm", None),
        "fmu_dir": str(args.fmu_dir.resolve()) if getattr(args, "fmu_dir", None) else None,
        "progress": False if getattr(args, "no_progress", False) else None,
    }


def cmd_run(args: argparse.Namespace) -> int:
    from helix_cosim.cosim.runner import run_scenario

    result = run_scenario(args.scenario, output_dir=args.output_dir, overrides=_overrides(args),
                          overwrite=args.overwrite, restart_from=args.restart_from,
                          save_restart=args.save_restart)
    print(f"results: {result.folder}  ({result.status}, {result.wall_time:.1f} s wall, "
          f"{result.scenario.simulation.stop_time / max(result.wall_time, 1e-9):.1f}x real time)")
    for turbine, stats in result.summary.items():
        if "mean_generator_power" in stats:
            print(f"  {turbine}: mean generator power {stats['mean_generator_power'] / 1e6:.3f} MW,"
                  f" thrust {stats.get('mean_thrust', float('nan')) / 1e3:.0f} kN")
    if not args.no_plot:
        from helix_cosim.analysis.plots import plot_run

        png = plot_run(result.folder)
        print(f"figure: {png}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from helix_cosim.cosim.runner import check_plain_name
    from helix_cosim.cosim.scenario import load_scenario
    from helix_cosim.cosim.wiring import build_system

    scenario = load_scenario(args.scenario, overrides=_overrides(args))
    check_plain_name(scenario.name, scenario.source)
    system = build_system(scenario)
    print(f"{args.scenario}: ok ({len(system.units)} units, {len(system.connections)} "
          f"connections, {len(system.record)} recorded signals)")
    return 0


def cmd_build(args: argparse.Namespace) -> int:
    from helix_cosim.contracts import ParameterFileError
    from helix_cosim.fmi.build import FmuBuildError, build_all

    try:
        build_all(args.output, parameter_files=args.parameters, only=args.only or None,
                  flow_turbines=tuple(args.turbines) if args.turbines else None)
    except (FmuBuildError, ParameterFileError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from helix_cosim.demo import run_demo

    run_demo(fmu_dir=args.fmu_dir, output_dir=args.output_dir, stop_time=args.stop_time,
             bem=args.bem)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from helix_cosim.analysis.plots import plot_comparison, plot_run

    if len(args.results) == 1:
        print(f"figure: {plot_run(args.results[0])}")
    else:
        out = args.output or (args.results[0].parent / "comparison.png")
        print(f"figure: {plot_comparison(args.results, out)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="helix-cosim", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-V", "--version", action="version", version=__version__)
    sub = parser.add_subparsers(dest="command", required=True)
    _add_run(sub)

    b = sub.add_parser("build-fmus", help="build every FMU into a folder (default fmus/)")
    b.add_argument("-o", "--output", type=Path, default=_default_fmu_dir())
    b.add_argument("--parameters", type=Path, action="append", default=[],
                   help="tuned-parameter TOML file (repeatable): becomes FMU start values")
    b.add_argument("--only", action="append", default=[], help="build only this model")
    b.add_argument("--turbines", type=int, nargs="+", default=None, metavar="N",
                   help="flow FMUs for these layout sizes (HelixFlow<N>T; default 1 2 3 4)")
    b.set_defaults(func=cmd_build)

    d = sub.add_parser("demo", help="two turbines in the LES: greedy vs CCW helix "
                       "(--bem: one turbine, no flow unit)")
    d.add_argument("--bem", action="store_true",
                   help="the fast standalone demo: one turbine in bem mode")
    d.add_argument("--fmu-dir", type=Path, default=_default_fmu_dir())
    d.add_argument("-o", "--output-dir", type=Path, default=Path("results") / "demo")
    d.add_argument("--stop-time", type=float, default=None)
    d.set_defaults(func=cmd_demo)

    pl = sub.add_parser("plot", help="plot one results folder, or compare several")
    pl.add_argument("results", type=Path, nargs="+")
    pl.add_argument("-o", "--output", type=Path, default=None)
    pl.set_defaults(func=cmd_plot)

    from helix_cosim.describe import register as register_describe
    from helix_cosim.study.cli import register as register_study
    from helix_cosim.study.convergence_cli import register as register_convergence
    from helix_cosim.study.sweep_cli import register as register_sweep
    from helix_cosim.tuning.cli import register as register_tuning

    register_describe(sub)
    register_tuning(sub)
    register_study(sub)
    register_convergence(sub)
    register_sweep(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from helix_cosim.cosim.errors import (
        ResultsFolderError,
        RunInterrupted,
        ScenarioError,
        SimulationError,
    )

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ScenarioError, ResultsFolderError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RunInterrupted as exc:
        print(f"interrupted: {exc} (partial results on disk, status 'interrupted')",
              file=sys.stderr)
        return exc.exit_code
    except SimulationError as exc:
        print(f"simulation failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
