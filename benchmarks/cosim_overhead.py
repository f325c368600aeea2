"""Co-simulation speed: real-time factor, per-unit wall time, and the master's overhead.

Runs one turbine + controller in ``bem`` mode through the orchestrator (FMUs via fmpy) and the
same physics stepped directly in Python, and prints

* the real-time factor (simulated seconds per wall second) of both,
* the share of the co-simulation's wall time spent inside each unit's doStep,
* the overhead ratio co-simulation wall time / direct wall time.

Usage: ``python benchmarks/cosim_overhead.py [--fmu-dir fmus] [--stop-time 200] [--step 0.05]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from helix_cosim.control.controller import ControllerConfig, Measurements, WindTurbineController
from helix_cosim.control.strategies import make_strategy
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.turbine.model import TurbineConfig, TurbineModel
from helix_cosim.turbine.properties import load_turbine, operating_point

PARAMS = {"amplitude": np.radians(4.0), "strouhal": 0.25}


def direct(stop_time: float, h: float, wind: float = 9.0) -> float:
    """Wall time of the same physics without FMI [s]."""
    rotor_speed, pitch = operating_point(wind)  # the scenario's initial state (turbine FMU)
    turbine = TurbineModel(load_turbine(), TurbineConfig())
    turbine.initialize(wind_speed=wind, rotor_speed=rotor_speed, pitch=pitch)
    controller = WindTurbineController(ControllerConfig(), make_strategy("helix_ccw", PARAMS))
    t0 = time.perf_counter()
    for k in range(int(round(stop_time / h))):
        o = turbine.outputs()
        controller.step(k * h, h, Measurements.from_fmi({**o, "wind_speed": wind}))
        c = controller.outputs()
        turbine.step(h, np.array([c[f"pitch_command_{b}"] for b in (1, 2, 3)]),
                     c["generator_torque_command"], wind)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", type=Path, default=Path(os.environ.get("HELIX_COSIM_FMU_DIR",
                                                                         "fmus")))
    ap.add_argument("--stop-time", type=float, default=200.0)
    ap.add_argument("--step", type=float, default=0.05)
    args = ap.parse_args()
    raw = {
        "scenario": {"name": "bench_cosim"},
        "simulation": {"stop_time": args.stop_time, "base_step": args.step,
                       "record_interval": args.step, "fmu_dir": str(args.fmu_dir.resolve()),
                       "progress": False},
        "turbines": [{"name": "T1", "strategy": "helix_ccw",
                      "controller_parameters": {"amplitude_deg": 4.0, "strouhal": 0.25}}],
    }
    with tempfile.TemporaryDirectory() as out:
        result = run_scenario(scenario_from_dict(raw, source="benchmark"), output_dir=out)
    wall_direct = direct(args.stop_time, args.step)
    n = args.stop_time / args.step
    print(f"bem mode, 1 turbine + helix controller, H = {args.step} s, {args.stop_time} s")
    print(f"  co-simulation: {result.wall_time:7.2f} s wall, real-time factor "
          f"{args.stop_time / result.wall_time:6.1f}, {1e3 * result.wall_time / n:.3f} ms/step")
    for unit, w in result.unit_wall_time.items():
        print(f"    {unit:16s} doStep {w:6.2f} s ({100 * w / result.wall_time:4.1f} %)")
    rest = result.wall_time - sum(result.unit_wall_time.values())
    print(f"    master + recorder + FMI get/set {rest:6.2f} s "
          f"({100 * rest / result.wall_time:4.1f} %)")
    print(f"  direct Python:  {wall_direct:7.2f} s wall, real-time factor "
          f"{args.stop_time / wall_direct:6.1f}")
    print(f"  overhead ratio co-simulation / direct: {result.wall_time / wall_direct:.2f}")


if __name__ == "__main__":
    main()
