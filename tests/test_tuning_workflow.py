"""Tuned values reach the FMUs: as build-time start values and through a scenario's
``parameter_files`` (data -> tune -> build -> run, docs/tuning.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import bem_scenario
from fmpy import read_model_description
from fmu_helpers import open_fmu

from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.fmi.build import FmuBuildError, build_all

TUNED = """
[moment_filter]
frequency = 0.0523
damping = 0.52
[moment_filter.design]
worst_ripple_gain_db = -31.6
[helix_compensation]
azimuth_offset = 0.2718
amplitude_gain = 0.9968
[helix_compensation.fit]
direction = "ccw"
"""


def test_build_time_parameters_become_start_values(tmp_path: Path) -> None:
    pfile = tmp_path / "tuned.toml"
    pfile.write_text(TUNED)
    (fmu,) = build_all(tmp_path / "fmus", parameter_files=[pfile],
                       only=["HelixControllerHelixCcw"], verbose=False)
    md = read_model_description(str(fmu))
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["moment_filter_frequency"]) == pytest.approx(0.0523)
    assert float(start["azimuth_offset"]) == pytest.approx(0.2718)
    # the FMU's own defaults agree with its XML (no master sets them here)
    opened = open_fmu(fmu, "tuned_check", initialize=False, md=md)
    got = opened.get(["moment_filter_damping", "amplitude_gain"])
    assert got == pytest.approx([0.52, 0.9968])
    opened.slave.terminate()


def test_unknown_tuned_parameter_is_refused(tmp_path: Path) -> None:
    pfile = tmp_path / "typo.toml"
    pfile.write_text("[moment_filter]\nfrequncy = 0.05\n")
    with pytest.raises(FmuBuildError, match="moment_filter_frequncy"):
        build_all(tmp_path / "fmus", parameter_files=[pfile], verbose=False)


def test_scenario_parameter_files_reach_the_controller(fmu_dir: Path, tmp_path: Path) -> None:
    pfile = tmp_path / "tuned.toml"
    pfile.write_text(TUNED)
    raw = bem_scenario(fmu_dir, "helix_ccw", controller_parameters={"amplitude_deg": 4.0},
                       parameter_files=[str(pfile)])
    controller = scenario_from_dict(raw, source="test").unit("T1_controller")
    assert controller.parameters["moment_filter_damping"] == 0.52
    assert controller.parameters["azimuth_offset"] == 0.2718
