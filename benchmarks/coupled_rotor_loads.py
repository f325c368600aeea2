"""Cost of one coupled-rotor loads evaluation (turbine/coupled.py), per tip-loss form.

The turbine FMU evaluates ``CoupledRotor.loads`` once per aero sub-step (<= 0.05 s, so 20
times per simulated second per turbine); this prints the time of one call on the FMUs'
actuator grid (16 x 32 points) for the three tip-loss forms, and the momentum form's blade
velocity (the secant of ``CoupledRotor._blade_velocity``) compiled against its numpy
reference. Input: the DTU 10 MW at 0.74 rad/s, fine pitch, a disk velocity of 6.5 m/s with
0.3 m/s of noise and the annulus loads of a first evaluation (what the co-simulation feeds).

Prints microseconds per call (best of ``--repeats`` batches of ``--number`` calls: the
machine is shared, and the minimum is the least disturbed figure) and the speed-up.

Usage: python benchmarks/coupled_rotor_loads.py [--number 200] [--repeats 7]
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable

import numpy as np

from helix_cosim.contracts import N_AZIMUTHAL, N_RADIAL
from helix_cosim.turbine.coupled import TIP_LOSS_FORMS, CoupledRotor, make_actuator_grid
from helix_cosim.turbine.properties import load_turbine

ROTOR_SPEED = 0.74  # rad/s, the greedy speed at 9 m/s
DISK_VELOCITY = 6.5  # m/s


def best_us(call: Callable[[], object], number: int, repeats: int) -> float:
    """Best time of one call [us] over ``repeats`` batches of ``number`` calls."""
    call()  # compile / warm the caches
    return min(timeit.repeat(call, number=number, repeat=repeats)) / number * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--number", type=int, default=200, help="calls per batch")
    ap.add_argument("--repeats", type=int, default=7, help="batches")
    args = ap.parse_args()
    props = load_turbine()
    grid = make_actuator_grid(props.root_radius, props.tip_radius, N_RADIAL, N_AZIMUTHAL)
    rotor = CoupledRotor(props, grid)
    rng = np.random.default_rng(0)
    shape = (N_RADIAL, N_AZIMUTHAL)
    u = DISK_VELOCITY + 0.3 * rng.standard_normal(shape)
    v, w = 0.2 * rng.standard_normal(shape), 0.2 * rng.standard_normal(shape)
    pitch = np.zeros(N_AZIMUTHAL)
    rho = props.air_density
    load = rotor.annulus_load(rotor.loads(u, v, w, ROTOR_SPEED, pitch, rho))
    vy = ROTOR_SPEED * grid.radius[:, None] + 0.0 * u
    print(f"coupled rotor loads, {N_RADIAL} x {N_AZIMUTHAL} points "
          f"(best of {args.repeats} x {args.number} calls)")  # fmt: skip
    for form in TIP_LOSS_FORMS:
        t = best_us(lambda f=form: rotor.loads(u, v, w, ROTOR_SPEED, pitch, rho, tip_loss=f,
                                               annulus_load=load), args.number, args.repeats)
        print(f"  loads, tip_loss={form!r}: {t:.0f} us per call")
    compiled = best_us(lambda: rotor._blade_velocity(u, load, vy, rho), args.number,
                       args.repeats)  # fmt: skip
    reference = best_us(lambda: rotor._blade_velocity_numpy(u, load, vy, rho), args.number,
                        args.repeats)  # fmt: skip
    print(f"  blade velocity (momentum form): compiled {compiled:.0f} us, numpy "
          f"{reference:.0f} us, speed-up x{reference / compiled:.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
