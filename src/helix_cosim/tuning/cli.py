"""``helix-cosim tune ...``: command-line front end of the tuning package.

``register(subparsers)`` adds the ``tune`` command to an argparse sub-parser collection (the
main ``helix-cosim`` CLI calls it); ``main(argv)`` runs it standalone
(``python -m helix_cosim.tuning.cli tune ...``). Sub-commands:

* ``tune actuator DATA.csv -o PARAMS.toml [--plot FILE]``: identify the pitch actuator.
* ``tune helix --actuator PARAMS.toml --step DT -o OUT.toml [--plot FILE]``: helix
  compensation for the tuned actuator and a controller step DT [s].
* ``tune filter -o OUT.toml [--max-phase-lag-deg X] [--plot FILE]``: design the MBC moment
  filter and the generator-speed filter.
* ``tune make-example -o DATA.csv``: write the synthetic example record.

Bad input ends with exit code 2 and a one-line message that names the file (a record that does
not excite the actuator dynamics is bad input too); an optimisation that does not converge
ends with exit code 3 and a message naming the problem and IPOPT's status, and writes
nothing. The output paths (``-o``, ``--plot``) are checked for writability before any work
is done.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from helix_cosim.contracts import (
    FIT_TABLE,
    HELIX_COMPENSATION,
    MOMENT_FILTER,
    PITCH_ACTUATOR,
    SPEED_FILTER,
    read_parameter_file,
    section_values,
    write_parameter_file,
)
from helix_cosim.control.controller import ControllerConfig
from helix_cosim.tuning.actuator_fit import fit_actuator
from helix_cosim.tuning.actuator_record import (
    load_actuator_csv,
    record_warnings,
    write_actuator_csv,
)
from helix_cosim.tuning.filter_design import (
    DEFAULT_EXCITATION_FREQUENCY,
    DEFAULT_MAX_PHASE_LAG_DEG,
    DEFAULT_ROTOR_FREQUENCY,
    FilterDesignSpec,
    describe_problem,
    design_low_pass,
    evaluate_design,
    filter_toml_tables,
)
from helix_cosim.tuning.helix_compensation import HelixCase, compute_helix_compensation
from helix_cosim.tuning.nlp import ConvergenceError
from helix_cosim.tuning.synthetic_actuator import (
    RichActuatorParameters,
    example_header,
    make_example_record,
)
from helix_cosim.turbine.actuator import ActuatorParameters

# The speed filter sits inside the speed regulation loop, so it gets a tighter default bound
# on its phase lag at f_e than the diagnostic moment filter.
DEFAULT_SPEED_MAX_PHASE_LAG_DEG = 5.0

ACTUATOR_UNITS = {
    f"{PITCH_ACTUATOR}.natural_frequency": "Hz",
    f"{PITCH_ACTUATOR}.dead_time": "s",
    f"{PITCH_ACTUATOR}.max_rate": "rad/s",
    f"{PITCH_ACTUATOR}.max_acceleration": "rad/s^2",
    f"{PITCH_ACTUATOR}.{FIT_TABLE}.rms_residual_deg": "deg",
    f"{PITCH_ACTUATOR}.{FIT_TABLE}.sample_time": "s",
}


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``tune`` command (with its sub-commands) to ``subparsers``; returns its parser."""
    tune = subparsers.add_parser("tune", help="model tuning with casadi (actuator, helix, filters)")
    sub = tune.add_subparsers(dest="tune_command", required=True)

    p = sub.add_parser("actuator", help="identify the pitch actuator from a CSV record")
    p.add_argument("data", type=Path, help="CSV: time_s, pitch_command_deg, pitch_measured_deg")
    p.add_argument("-o", "--output", type=Path, required=True, help="parameter TOML to write")
    p.add_argument("--plot", type=Path, help="write a figure of the fit to this file")
    p.add_argument("--max-dead-time", type=float, default=0.5, help="s (default 0.5)")
    p.set_defaults(tune_func=_cmd_actuator)

    p = sub.add_parser("helix", help="helix compensation (azimuth offset, amplitude gain)")
    p.add_argument("--actuator", type=Path, required=True, help="TOML with [pitch_actuator]")
    p.add_argument("--step", type=float, required=True, help="controller step dt_c [s]")
    p.add_argument("-o", "--output", type=Path, required=True)
    p.add_argument("--direction", choices=("ccw", "cw"), default="ccw")
    p.add_argument("--amplitude-deg", type=float, default=2.5)
    p.add_argument("--rotor-speed-rpm", type=float, default=DEFAULT_ROTOR_FREQUENCY * 60.0)
    p.add_argument("--excitation-frequency", type=float, default=DEFAULT_EXCITATION_FREQUENCY)
    p.add_argument("--plot", type=Path, help="figure of realised tilt/yaw before/after")
    p.set_defaults(tune_func=_cmd_helix)

    p = sub.add_parser("filter", help="design the moment and generator-speed low-pass filters")
    p.add_argument("-o", "--output", type=Path, required=True)
    p.add_argument(
        "--max-phase-lag-deg",
        type=float,
        default=DEFAULT_MAX_PHASE_LAG_DEG,
        help="moment filter: phase-lag bound at f_e [deg]",
    )
    p.add_argument(
        "--speed-max-phase-lag-deg",
        type=float,
        default=DEFAULT_SPEED_MAX_PHASE_LAG_DEG,
        help="speed filter: phase-lag bound at f_e [deg]",
    )
    p.add_argument("--rotor-speed-rpm", type=float, default=DEFAULT_ROTOR_FREQUENCY * 60.0)
    p.add_argument("--excitation-frequency", type=float, default=DEFAULT_EXCITATION_FREQUENCY)
    p.add_argument("--controller-step", type=float, default=0.1, help="s (sets f_c <= Nyquist/4)")
    p.add_argument("--plot", type=Path, help="Bode plot of the designs")
    p.set_defaults(tune_func=_cmd_filter)

    p = sub.add_parser("make-example", help="write the synthetic actuator record (CSV)")
    p.add_argument("-o", "--output", type=Path, required=True)
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--duration", type=float, default=120.0, help="s")
    p.add_argument("--sample-time", type=float, default=0.02, help="s")
    p.set_defaults(tune_func=_cmd_make_example)
    tune.set_defaults(func=run)
    return tune


def check_writable(path: Path, option: str) -> None:
    """Refuse an output ``path`` that cannot be written, before any work is done: an existing
    folder, or a place whose nearest existing parent is not a writable folder (probed by
    creating a temporary file there, which also catches read-only mounts)."""
    if path.is_dir():
        raise ValueError(f"{option} {path}: is a folder; give a file name")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{option} {path}: {parent} is not a folder; give a path in a folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{option} {path}: the file is not writable")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as error:
        raise ValueError(f"{option} {path}: cannot write into {parent} "
                         f"({error.strerror}); give a writable place") from error


def _check_outputs(args: argparse.Namespace) -> None:
    """Check ``-o`` and ``--plot`` of any tune command for writability."""
    for attr, option in (("output", "-o"), ("plot", "--plot")):
        path = getattr(args, attr, None)
        if path is not None:
            check_writable(Path(path), option)


def run(args: argparse.Namespace) -> int:
    """Dispatch a parsed ``tune`` command; returns the exit code (2 with a message on
    stderr for bad input, 3 for an optimisation that did not converge: both
    ``helix-cosim tune`` and :func:`main` come through here)."""
    try:
        _check_outputs(args)
        return int(args.tune_func(args))
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except ConvergenceError as error:
        print(f"error: {error}", file=sys.stderr)
        return 3


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry point: ``python -m helix_cosim.tuning.cli tune ...``."""
    parser = argparse.ArgumentParser(prog="helix-cosim")
    register(parser.add_subparsers(dest="command", required=True))
    return run(parser.parse_args(argv))


def load_actuator_parameters(path: Path) -> ActuatorParameters:
    """ActuatorParameters from the ``[pitch_actuator]`` table of a tuned-parameter file
    (``fit`` ignored)."""
    data = read_parameter_file(path)
    if PITCH_ACTUATOR not in data:
        raise ValueError(f"{path}: no [{PITCH_ACTUATOR}] table")
    return ActuatorParameters.from_dict(section_values(data[PITCH_ACTUATOR]))


def _cmd_actuator(args: argparse.Namespace) -> int:
    record = load_actuator_csv(args.data)
    for warning in record_warnings(record):
        print(f"warning: {warning}", file=sys.stderr)
    fit = fit_actuator(record, max_dead_time=args.max_dead_time)
    print(fit.report())
    write_parameter_file(
        args.output,
        fit.toml_tables(),
        header=f"Pitch actuator identified from {record.source} by helix-cosim tune actuator.",
        units=ACTUATOR_UNITS,
    )
    print(f"wrote {args.output}")
    if args.plot:
        from helix_cosim.tuning.plots import plot_actuator_fit

        print(f"wrote {plot_actuator_fit(record, fit, args.plot)}")
    return 0


def _cmd_helix(args: argparse.Namespace) -> int:
    params = load_actuator_parameters(args.actuator)
    case = HelixCase(
        controller_step=args.step,
        rotor_speed=args.rotor_speed_rpm * 2.0 * math.pi / 60.0,
        excitation_frequency=args.excitation_frequency,
        amplitude=math.radians(args.amplitude_deg),
        direction=args.direction,
    )
    comp = compute_helix_compensation(params, case)
    from helix_cosim.tuning.helix_verification import simulate_helix_tracking

    before = simulate_helix_tracking(params, case)
    after = simulate_helix_tracking(params, case, comp.azimuth_offset, comp.amplitude_gain)
    print(
        f"helix {case.direction}, dt_c = {case.controller_step} s, A = {args.amplitude_deg} deg, "
        f"blade pitch at {case.blade_frequency:.4g} Hz"
    )
    print(
        f"  azimuth_offset = {comp.azimuth_offset:.5f} rad "
        f"({math.degrees(comp.azimuth_offset):.2f} "
        f"deg), amplitude_gain = {comp.amplitude_gain:.5f} (linear estimate "
        f"{math.degrees(comp.linear_azimuth_offset):.2f} deg, {comp.linear_amplitude_gain:.5f})"
    )
    print(f"  real controller + actuator, before: {before.error.report()}")
    print(f"  real controller + actuator, after:  {after.error.report()}")
    tables = comp.toml_tables(actuator_source=str(args.actuator))
    fit = tables[HELIX_COMPENSATION][FIT_TABLE]
    fit["verified_relative_error_before"] = before.error.relative_error
    fit["verified_relative_error_after"] = after.error.relative_error
    write_parameter_file(
        args.output,
        tables,
        header="Helix compensation computed by helix-cosim tune helix.",
        units={f"{HELIX_COMPENSATION}.azimuth_offset": "rad"},
    )
    print(f"wrote {args.output}")
    if args.plot:
        from helix_cosim.tuning.plots import plot_helix_tracking

        print(f"wrote {plot_helix_tracking(before, after, args.plot)}")
    return 0


def _cmd_filter(args: argparse.Namespace) -> int:
    common = {
        "excitation_frequency": args.excitation_frequency,
        "rotor_frequency": args.rotor_speed_rpm / 60.0,
        "controller_step": args.controller_step,
    }
    moment_spec = FilterDesignSpec(
        "moment_filter", max_phase_lag_deg=args.max_phase_lag_deg, **common
    )
    speed_spec = FilterDesignSpec(
        "speed_filter", max_phase_lag_deg=args.speed_max_phase_lag_deg, **common
    )
    defaults = ControllerConfig()
    designs, references = [], []
    for spec, (f_ref, z_ref) in (
        (moment_spec, (defaults.moment_filter_frequency, defaults.moment_filter_damping)),
        (speed_spec, (defaults.speed_filter_frequency, defaults.speed_filter_damping)),
    ):
        print(describe_problem(spec))
        design = design_low_pass(spec)
        reference = evaluate_design(spec, f_ref, z_ref)
        print("  result:    " + design.report())
        print("  reference (controller default): " + reference.report())
        designs.append(design)
        references.append(reference)
    write_parameter_file(
        args.output,
        filter_toml_tables(*designs),
        header="Controller low-pass filters designed by helix-cosim tune filter "
        "(keys map to ControllerConfig.<table>_frequency / _damping).",
        units={f"{MOMENT_FILTER}.frequency": "Hz", f"{SPEED_FILTER}.frequency": "Hz"},
    )
    print(f"wrote {args.output}")
    if args.plot:
        from helix_cosim.tuning.plots import plot_filter_designs

        print(f"wrote {plot_filter_designs(designs, references, args.plot)}")
    return 0


def _cmd_make_example(args: argparse.Namespace) -> int:
    params = RichActuatorParameters()
    record = make_example_record(params, args.duration, args.sample_time, args.seed)
    write_actuator_csv(args.output, record, example_header(params, args.seed))
    print(
        f"wrote {args.output}: {len(record)} samples, dt = {record.sample_time} s, SYNTHETIC "
        "(richer actuator model, see helix_cosim.tuning.synthetic_actuator)"
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
