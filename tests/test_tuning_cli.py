"""The ``tune`` command line: make-example -> actuator -> helix, and filter."""

from __future__ import annotations

import argparse
import tomllib

import pytest

from helix_cosim.cli import main as helix_cosim_main
from helix_cosim.control.controller import ControllerConfig
from helix_cosim.tuning.cli import load_actuator_parameters, main, register


def test_register_adds_tune_command():
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["tune", "filter", "-o", "x.toml"])
    assert args.command == "tune" and args.tune_command == "filter"


def test_workflow(tmp_path, capsys):
    data = tmp_path / "data.csv"
    assert main(["tune", "make-example", "-o", str(data), "--duration", "20"]) == 0
    assert "SYNTHETIC" in data.read_text().splitlines()[0]
    actuator = tmp_path / "actuator.toml"
    plot = tmp_path / "fit.png"
    assert main(["tune", "actuator", str(data), "-o", str(actuator), "--plot", str(plot)]) == 0
    assert plot.stat().st_size > 10_000
    tables = tomllib.loads(actuator.read_text())
    fit = tables["pitch_actuator"]["fit"]
    assert fit["source"] == "data.csv" and fit["rms_residual_deg"] < 0.03
    params = load_actuator_parameters(actuator)
    assert 0.5 < params.natural_frequency < 1.5

    helix = tmp_path / "helix.toml"
    argv = ["tune", "helix", "--actuator", str(actuator), "--step", "0.2", "-o", str(helix)]
    assert main(argv) == 0
    comp = tomllib.loads(helix.read_text())["helix_compensation"]
    assert 0.1 < comp["azimuth_offset"] < 0.6 and 0.9 < comp["amplitude_gain"] < 1.1
    assert comp["fit"]["verified_relative_error_after"] < 0.01

    filters = tmp_path / "filters.toml"
    assert main(["tune", "filter", "-o", str(filters), "--max-phase-lag-deg", "12"]) == 0
    design = tomllib.loads(filters.read_text())
    config = ControllerConfig.from_dict(
        {
            f"{name}_{key}": design[name][key]
            for name in ("moment_filter", "speed_filter")
            for key in ("frequency", "damping")
        }
    )
    assert config.moment_filter_frequency == design["moment_filter"]["frequency"]
    out = capsys.readouterr().out
    assert "minimise" in out and "phase lag" in out


@pytest.mark.parametrize("entry", [main, helix_cosim_main], ids=["tuning.cli", "helix-cosim"])
def test_bad_csv_exits_with_message(entry, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,pitch_command_deg\n0,1\n")
    assert entry(["tune", "actuator", str(bad), "-o", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "missing column" in err
    assert not (tmp_path / "x.toml").exists()
