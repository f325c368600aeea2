"""``helix-cosim describe``: an FMU's parameters with start values and units, its inputs and
outputs with numbered families collapsed, read from the FMU's own modelDescription.xml."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmpy import read_model_description

from helix_cosim.cli import main
from helix_cosim.describe import describe


def test_the_flow_fmu_lists_every_parameter_and_collapses_the_point_families(
    fmu_dir: Path,
) -> None:
    fmu = fmu_dir / "HelixFlow1T.fmu"
    text = describe(fmu)
    md = read_model_description(str(fmu))
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    assert f"Parameters (name = start [unit]: description): {len(params)}" in text
    for v in params:  # every parameter on a line of its own, with its start value
        assert f"\n  {v.name}" in text, v.name
    assert "  wake_cell = 12.5 [m]: " in text
    n_in = sum(v.causality == "input" for v in md.modelVariables)
    assert f"Inputs: {n_in}" in text and n_in == 3 * 512
    assert "T1_point_fx_0..511 [N] (512 variables): force on the fluid along x at actuator " \
           "point k of turbine T1" in text
    assert "T1_point_fx_1 " not in text  # collapsed, not listed one by one


def test_bad_paths_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["describe", str(tmp_path / "none.fmu")]) == 2
    assert "none.fmu: no such FMU file" in capsys.readouterr().err
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    assert main(["describe", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.fmu: not a readable FMU" in err and len(err.strip().splitlines()) == 1
