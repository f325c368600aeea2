"""Effect of the flow's rotor tip radius (89.2 m of the turbine data vs 89.15 m, the flow
package's default) on a short coupled run: mean power and thrust, difference in %.

The flow FMU places its actuator disk with ``fmi/flow_base.py`` ``TIP_RADIUS`` (the turbine
data's 89.2 m, the radius of the turbine FMU's points). The second run sets it to 89.15 m in
this process before the flow FMU initialises (pythonfmu FMUs run in the master's interpreter
and import this package's modules), everything else equal: a one-turbine greedy run on a
coarse uniform grid, 9 m/s uniform inflow. Usage::

    HELIX_COSIM_FMU_DIR=fmus python benchmarks/tip_radius_effect.py [--stop-time 60]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

import helix_cosim.fmi.flow_base as flow_base
from helix_cosim.contracts import FMU_DIR_ENV
from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.flow.config import DEFAULT_TIP_RADIUS

COARSE = {"nx": 64, "ny": 32, "nz": 24, "dx": 40.0, "dy": 40.0, "dz": 40.0}


def _scenario(fmu_dir: Path, stop_time: float, name: str) -> dict:
    return {"scenario": {"name": name},
            "simulation": {"stop_time": stop_time, "base_step": 0.2, "record_interval": 0.4,
                           "fmu_dir": str(fmu_dir), "progress": False},
            "flow": {"inflow": "uniform", "rate": 4, "parameters": dict(COARSE)},
            "turbines": [{"name": "T1", "strategy": "greedy",
                          "position": [535.0, 640.0, 119.0]}]}


def run(fmu_dir: Path, stop_time: float, tip_radius: float, out: Path) -> dict[str, float]:
    """Mean aero power [W] and thrust [N] over the second half of a coupled run with the
    flow's disk of ``tip_radius`` [m]."""
    saved = flow_base.TIP_RADIUS
    flow_base.TIP_RADIUS = tip_radius
    try:
        name = f"tip_{tip_radius:g}".replace(".", "_")
        result = run_scenario(scenario_from_dict(_scenario(fmu_dir, stop_time, name),
                                                 source="tip_radius_effect"), output_dir=out)
    finally:
        flow_base.TIP_RADIUS = saved
    ds = open_timeseries(result.folder)
    t = ds["time"].values
    sel = t >= 0.5 * stop_time
    return {k: float(np.mean(ds[f"T1_turbine.{k}"].values[sel]))
            for k in ("aero_power", "thrust", "rotor_wind_speed")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=60.0)
    ap.add_argument("--fmu-dir", type=Path, default=Path(os.environ.get(FMU_DIR_ENV, "fmus")))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        present = run(args.fmu_dir, args.stop_time, flow_base.TIP_RADIUS, Path(tmp))
        default = run(args.fmu_dir, args.stop_time, DEFAULT_TIP_RADIUS, Path(tmp))
    print(f"coupled greedy run, 9 m/s uniform, coarse 40 m grid, means over "
          f"{0.5 * args.stop_time:g}..{args.stop_time:g} s")
    for key, unit in (("aero_power", "W"), ("thrust", "N"), ("rotor_wind_speed", "m/s")):
        a, b = present[key], default[key]
        print(f"  {key:16s} {flow_base.TIP_RADIUS:g} m: {a:.6g} {unit}  "
              f"{DEFAULT_TIP_RADIUS:g} m: {b:.6g} {unit}  difference {100 * (b - a) / a:+.3f} %")


if __name__ == "__main__":
    main()
