"""The ``tune`` command line: make-example -> actuator -> helix, and filter."""

from __future__ import annotations

import argparse
import math
import tomllib

import numpy as np
import pytest

from helix_cosim.cli import main as helix_cosim_main
from helix_cosim.control.controller import ControllerConfig
from helix_cosim.tuning.actuator_record import load_actuator_csv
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


# ---------------------------------------------------------------- input checks (issue 11.4)
HEADER = "time_s,pitch_command_deg,pitch_measured_deg\n"


def _example(tmp_path, name="data.csv", duration="20"):
    path = tmp_path / name
    assert main(["tune", "make-example", "-o", str(path), "--duration", duration]) == 0
    return path


def _rewrite(path, out, time_scale=1.0, pitch_scale=1.0):
    """``path``'s data rows with time and pitch columns scaled, no comments, into ``out``."""
    lines = [HEADER]
    for line in path.read_text().splitlines():
        if line and line[0].isdigit():
            t, c, m = (float(x) for x in line.split(","))
            lines.append(f"{t * time_scale:.6g},{c * pitch_scale:.6g},{m * pitch_scale:.6g}\n")
    out.write_text("".join(lines))
    return out


def _no_fit(*args, **kwargs):
    raise AssertionError("the fit ran before the input was refused")


def _actuator(tmp_path, data, *extra):
    return main(["tune", "actuator", str(data), "-o", str(tmp_path / "a.toml"), *extra])


@pytest.mark.parametrize("where", ["under_a_file", "a_folder", "plot_under_a_file"])
def test_unwritable_output_is_refused_before_the_fit(tmp_path, capsys, monkeypatch, where):
    data = _example(tmp_path)
    capsys.readouterr()
    monkeypatch.setattr("helix_cosim.tuning.cli.fit_actuator", _no_fit)
    blocker = tmp_path / "plain_file"
    blocker.write_text("x")
    out, plot = tmp_path / "a.toml", []
    if where == "under_a_file":
        out = blocker / "sub" / "a.toml"
    elif where == "a_folder":
        out = tmp_path
    else:
        plot = ["--plot", str(blocker / "fit.png")]
    assert main(["tune", "actuator", str(data), "-o", str(out), *plot]) == 2
    err = capsys.readouterr().err
    option = "--plot" if plot else "-o"
    assert err.startswith(f"error: {option} ") and ("not a folder" in err or "is a folder" in err)


def test_unwritable_output_of_the_other_commands(tmp_path, capsys):
    blocker = tmp_path / "plain_file"
    blocker.write_text("x")
    out = str(blocker / "x.toml")
    assert main(["tune", "filter", "-o", out]) == 2
    assert main(["tune", "make-example", "-o", out]) == 2
    assert capsys.readouterr().err.count("error: -o ") == 2


def test_record_in_milliseconds_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("helix_cosim.tuning.cli.fit_actuator", _no_fit)
    ms = _rewrite(_example(tmp_path), tmp_path / "ms.csv", time_scale=1000.0)
    assert _actuator(tmp_path, ms) == 2
    err = capsys.readouterr().err
    assert str(ms) in err and "milliseconds" in err and "0.02 s" in err


def test_coarse_record_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("helix_cosim.tuning.cli.fit_actuator", _no_fit)
    coarse = _rewrite(_example(tmp_path), tmp_path / "coarse.csv", time_scale=25.0)  # 0.5 s
    assert _actuator(tmp_path, coarse) == 2
    assert "more than the 0.1 s" in capsys.readouterr().err


def test_record_in_radians_gets_a_warning(tmp_path, capsys, monkeypatch):
    def stop(*args, **kwargs):
        raise ValueError("fit skipped by the test")

    monkeypatch.setattr("helix_cosim.tuning.cli.fit_actuator", stop)
    data = _example(tmp_path)
    degrees = _rewrite(data, tmp_path / "deg.csv")
    radians = _rewrite(data, tmp_path / "rad.csv", pitch_scale=math.pi / 180.0)
    capsys.readouterr()
    _actuator(tmp_path, degrees)
    assert "warning" not in capsys.readouterr().err
    _actuator(tmp_path, radians)
    err = capsys.readouterr().err
    assert err.startswith("warning: rad.csv: every pitch value lies within") and "57.3" in err


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    data = _rewrite(_example(tmp_path), tmp_path / "plain.csv")
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + data.read_bytes())
    commented = tmp_path / "bom_commented.csv"
    commented.write_bytes(b"\xef\xbb\xbf# exported\n" + data.read_bytes())
    reference = load_actuator_csv(data)
    for path in (bom, commented):
        np.testing.assert_array_equal(load_actuator_csv(path).measured, reference.measured)


@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", b"time_s\x00\x00\n"])
def test_binary_input_names_the_file(tmp_path, capsys, content):
    blob = tmp_path / "blob.csv"
    blob.write_bytes(content)
    assert _actuator(tmp_path, blob) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {blob}: not a") and "CSV" in err
    assert main(["tune", "helix", "--actuator", str(blob), "--step", "0.2",
                 "-o", str(tmp_path / "h.toml")]) == 2
    assert capsys.readouterr().err.startswith(f"error: {blob}: ")  # named, no traceback


@pytest.mark.parametrize(("bad_row", "text", "fragment"), [
    (1, "nan,1.0,1.0", "NaN/inf value(s), first at data row 1 (line 3)"),
    (31, "0.0,1.0,1.0", "strictly increasing (at data row 31 (line 33))"),
    (40, "0.78,abc,1.0", "data row 40 (line 42) is not numeric"),
])
def test_rows_are_counted_from_one(tmp_path, capsys, bad_row, text, fragment):
    rows = [f"{0.02 * k:.2f},{float(k >= 10)},{float(k >= 10)}" for k in range(60)]
    rows[bad_row - 1] = text
    data = tmp_path / "rows.csv"
    data.write_text("# comment on line 1\n" + HEADER + "\n".join(rows) + "\n")
    assert _actuator(tmp_path, data) == 2
    assert fragment in capsys.readouterr().err
