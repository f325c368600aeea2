"""Flow figures of the LES demo (analysis/flow_plots.py) on a short coarse two-turbine run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helix_cosim.analysis.flow_plots import (
    open_snapshots,
    plot_cross_section,
    plot_hub_snapshot,
    plot_turbine_power,
)
from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict

COARSE = {"nx": 64, "ny": 32, "nz": 24, "dx": 40.0, "dy": 40.0, "dz": 40.0,
          "snapshot_interval": 4.0}  # fmt: skip


@pytest.fixture(scope="module")
def run_folder(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    raw = {
        "scenario": {"name": "plots_2t"},
        "simulation": {"stop_time": 12.0, "base_step": 0.2, "record_interval": 0.4,
                       "fmu_dir": str(fmu_dir), "progress": False},
        "flow": {"inflow": "uniform", "rate": 4, "parameters": dict(COARSE)},
        "turbines": [{"name": f"T{i + 1}", "strategy": "greedy",
                      "position": [535.0 + 891.5 * i, 640.0, 119.0]} for i in range(2)],
    }  # fmt: skip
    result = run_scenario(scenario_from_dict(raw, source="test"),
                          output_dir=tmp_path_factory.mktemp("plots"))  # fmt: skip
    assert result.status == "completed"
    return result.folder


def test_figures_are_written_and_power_means_add_up(run_folder: Path, tmp_path: Path) -> None:
    snaps = open_snapshots(run_folder)
    assert snaps.sizes["time"] >= 3
    # the last hub-height snapshot shows both rotors slowing the flow
    u = snaps["hub_u"].isel(time=-1)
    assert float(u.sel(x=560.0, y=640.0, method="nearest")) < 8.9
    assert float(u.sel(x=1450.0, y=640.0, method="nearest")) < 8.9
    for png in (
        plot_hub_snapshot([run_folder], tmp_path / "hub.png"),
        plot_cross_section([run_folder], tmp_path / "cross.png", t_start=4.0),
    ):
        assert png.is_file() and png.stat().st_size > 10_000
    png, means = plot_turbine_power([run_folder, run_folder], tmp_path / "power.png", 4.0)
    assert png.is_file()
    m = means[run_folder.name]
    ds = open_timeseries(run_folder)
    late = ds["time"].values >= 4.0
    expect = ds["T2_turbine.generator_power"].values[late].mean()
    assert m["T2"] == pytest.approx(expect)
    assert m["farm"] == pytest.approx(m["T1"] + m["T2"])
    assert np.isfinite(list(m.values())).all()


def test_bad_arguments_name_the_allowed_values(run_folder: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="component must be one of u, v, w"):
        plot_hub_snapshot([run_folder], tmp_path / "x.png", component="p")
    with pytest.raises(ValueError, match="probe 'T1_probe_9D' not in the snapshots; allowed"):
        plot_cross_section([run_folder], tmp_path / "x.png", probe="T1_probe_9D")
    with pytest.raises(ValueError, match="snapshot_interval > 0"):
        open_snapshots(tmp_path)
