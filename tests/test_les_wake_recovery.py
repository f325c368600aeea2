"""A greedy wake recovers with distance in turbulent inflow (Case II at 30 m, 500 s).

On the 40 m test grid the wake barely recovers between 3 and 7 D (docs/flow.md: numerical
and subgrid mixing there are too weak to show it); at 30 m, with the Case II turbulence, the
rotor-disk average of u grows from 3 D to 5 D to 7 D, as the wake entrains the faster outer
flow. The averaging window starts after the wake has passed 7 D (about 150 s at 9 m/s).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict

T_AVERAGE, T_END = 200.0, 500.0  # s


def test_greedy_wake_recovers_with_distance(fmu_dir: Path, tmp_path: Path) -> None:
    raw = {
        "scenario": {"name": "wake_recovery"},
        "simulation": {"stop_time": T_END, "base_step": 0.4, "record_interval": 0.8,
                       "fmu_dir": str(fmu_dir), "progress": False},
        "flow": {"inflow": "turbulent", "rate": 2,
                 "parameters": {"nx": 108, "ny": 40, "nz": 27, "dx": 30.0, "dy": 30.0,
                                "dz": 30.0, "ti": 0.05, "seed": 1}},
        "turbines": [{"name": "T1", "strategy": "greedy", "position": [535.0, 600.0, 119.0]}],
    }
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    ds = open_timeseries(result.folder)
    keep = ds["time"].values > T_AVERAGE
    u = [float(np.mean(ds[f"flow.T1_probe_{d}D_u"].values[keep])) for d in (3, 5, 7)]
    free = float(ds["flow.T1_rotor_wind_speed"].values[0])
    assert u[0] < u[1] < u[2], u
    assert u[2] - u[0] > 0.05, u  # m/s, a clear recovery, not noise
    assert u[2] < free, (u, free)  # still a wake at 7 D
