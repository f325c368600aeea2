"""Measure the domain blockage in the LES directly: the greedy rotor in uniform inflow on the
uniform 20 m grid (the ladder's `default` level: eps 40 m, LES step 0.8 s) in domains of
three cross-sections, against BEM at the upstream speed and at the channel-corrected speed
U' of analysis/blockage.py (docs/flow.md, "Blockage").

Usage: OPENBLAS_NUM_THREADS=1 python tools/blockage_check.py [--fmu-dir fmus] [-o DIR]
(about 10 min on one core: 0.38, 0.86 and 1.5 M cells, 300 s each).
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

from helix_cosim.analysis.blockage import unconfined_speed_ratio
from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.turbine.bem import BEMRotor
from helix_cosim.turbine.properties import load_turbine
from helix_cosim.turbine.steady import steady_operating_point

WIND = 9.0  # m/s
CELL = 20.0  # m
#: (ny, nz): cross-sections 1200 x 800 m (the study's), 1800 x 1200 m, 2400 x 1600 m
SECTIONS = ((60, 40), (90, 60), (120, 80))
STOP, AVERAGE_FROM = 300.0, 200.0  # s


def run(ny: int, nz: int, fmu_dir: Path, out: Path) -> tuple[float, float]:
    """(aero power [W], thrust [N]) of the greedy rotor, mean over AVERAGE_FROM..STOP."""
    raw = {
        "scenario": {"name": f"blockage_{ny}x{nz}"},
        "simulation": {"stop_time": STOP, "base_step": 0.2, "record_interval": 1.0,
                       "fmu_dir": str(fmu_dir), "progress": False},
        "wind": {"speed": WIND},
        "flow": {"inflow": "uniform", "rate": 4,
                 "parameters": {"nx": 160, "ny": ny, "nz": nz, "dx": CELL, "dy": CELL,
                                "dz": CELL}},
        "turbines": [{"name": "T1", "strategy": "greedy",
                      "position": [535.0, 0.5 * ny * CELL, 119.0]}],
    }  # fmt: skip
    result = run_scenario(scenario_from_dict(raw, source="blockage_check"), output_dir=out)
    ds = open_timeseries(result.folder)
    late = ds["time"].values >= AVERAGE_FROM
    return (float(ds["T1_turbine.aero_power"].values[late].mean()),
            float(ds["T1_turbine.thrust"].values[late].mean()))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fmu-dir", type=Path, default=Path("fmus"))
    ap.add_argument("-o", "--output-dir", type=Path, default=None)
    args = ap.parse_args()
    props = load_turbine()
    area = math.pi * props.tip_radius**2
    bem = steady_operating_point(BEMRotor(props), WIND)
    out = args.output_dir or Path(tempfile.mkdtemp(prefix="blockage_"))
    print(f"BEM at {WIND:g} m/s: {bem.aero_power / 1e6:.4f} MW, {bem.thrust / 1e3:.1f} kN")
    rows = []
    for ny, nz in SECTIONS:
        power, thrust = run(ny, nz, args.fmu_dir, out)
        b = area / (ny * CELL * nz * CELL)
        ct = thrust / (0.5 * props.air_density * area * WIND**2)
        ratio = unconfined_speed_ratio(ct, b)
        ref = steady_operating_point(BEMRotor(props), WIND * ratio)
        rows.append((b, power, thrust))
        print(f"{ny * CELL:g} x {nz * CELL:g} m (B {100 * b:.2f} %): {power / 1e6:.4f} MW "
              f"({100 * (power / bem.aero_power - 1):+.2f} % vs BEM at U), {thrust / 1e3:.1f} kN "
              f"({100 * (thrust / bem.thrust - 1):+.2f} %); channel model U'/U {ratio:.4f}: "
              f"{100 * (power / ref.aero_power - 1):+.2f} %, "
              f"{100 * (thrust / ref.thrust - 1):+.2f} % vs BEM at U'", flush=True)  # fmt: skip
    b, p, t = (np.array(c) for c in zip(*rows, strict=True))
    for name, y, ref in (("power", p, bem.aero_power), ("thrust", t, bem.thrust)):
        slope, zero = np.polyfit(b, y, 1)
        print(f"{name}: linear in B, at B = 0 {100 * (zero / ref - 1):+.2f} % vs BEM at U; "
              f"slope {100 * slope / zero / 100:+.3f} % per % of blockage")  # fmt: skip


if __name__ == "__main__":
    main()
