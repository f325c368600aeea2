"""Compact study records on their own: names, round trip, the resume key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from helix_cosim.study.cases import StudySettings, study_runs
from helix_cosim.study.data import StudyRun
from helix_cosim.study.records import read_record, read_records, recorded, write_record


def _run(run_id: str) -> StudyRun:
    t = np.arange(10) * 0.4
    ds = xr.Dataset({"T1_turbine.thrust": ("time", np.linspace(1.0, 2.0, 10, dtype=np.float32))},
                    coords={"time": t})
    plane = xr.DataArray(np.ones((3, 2), np.float32), dims=("y", "z"),
                         coords={"y": [0.0, 1.0, 2.0], "z": [5.0, 6.0]})
    return StudyRun(Path("/nowhere"), {"case": "ccw2.5", "spin_up": 0.0}, ds,
                    {"wall_time_s": 1.0}, {"mean_u_x3D": plane}, {"run_id": run_id})


def test_a_run_id_with_dots_keeps_its_name(tmp_path: Path) -> None:
    """``caseII_1T_s1_ccw2.5`` must not become ``caseII_1T_s1_ccw2.json`` (with_suffix)."""
    run = next(r for r in study_runs(StudySettings(), cases=("ccw2.5",), sets=("caseII",))
               if r.layout == "1T" and r.case == "ccw2.5")
    path = write_record(_run(run.run_id), tmp_path / "runs", {"config_hash": run.config_hash()})
    assert path.name == "caseII_1T_s1_ccw2.5.json"
    assert (tmp_path / "runs" / "caseII_1T_s1_ccw2.5.npz").is_file()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [
        "caseII_1T_s1_ccw2.5.json", "caseII_1T_s1_ccw2.5.npz"]
    assert recorded(tmp_path, [run]) == {run.run_id}
    back = read_record(path)
    assert np.array_equal(back.ds["T1_turbine.thrust"].values, _run("x").ds["T1_turbine.thrust"])
    assert back.fields["mean_u_x3D"].dims == ("y", "z")
    assert [r.meta["run_id"] for r in read_records(tmp_path / "runs")] == [run.run_id]


def test_an_unreadable_record_is_named_and_left_out(tmp_path: Path) -> None:
    write_record(_run("a"), tmp_path)
    (tmp_path / "b.json").write_text("{not json")
    warnings: list[str] = []
    runs = read_records(tmp_path, warn=warnings.append)
    assert [r.meta["run_id"] for r in runs] == ["a"]
    assert len(warnings) == 1 and "b.json" in warnings[0]


def _named_run(names: dict[str, str]) -> StudyRun:
    """A Case I run whose flow signals and snapshot plane carry ``names`` (key -> name)."""
    t = np.arange(12) * 0.5
    ds = xr.Dataset({names["wake_y"]: ("time", 600.0 + np.cos(t)),
                     names["wake_z"]: ("time", 119.0 + np.sin(t)),
                     names["u3"]: ("time", np.full(12, 700.0))}, coords={"time": t})
    plane = xr.DataArray(np.ones((2, 3, 2), np.float32), dims=("time", "y", "z"),
                         coords={"time": [5.0, 5.5], "y": [0.0, 1.0, 2.0], "z": [5.0, 6.0]})
    return StudyRun(Path("/nowhere"), {"case": "greedy", "spin_up": 0.0}, ds, {},
                    {names["plane"]: plane}, {"run_id": names["id"]})


def test_old_and_new_flow_names_read_alike(tmp_path: Path) -> None:
    """A record of the flow FMU's former names (``flow.probe_3D_wake_y``, 0-based
    ``flow.t0_...``, the plane ``snap_cross_probe_3D_u``) and one of today's read back under
    today's names, with the same values: what the report, tables and figures ask for."""
    from helix_cosim import contracts
    from helix_cosim.study.figures import SNAPSHOT_KEY

    old = {"id": "old", "wake_y": "flow.probe_3D_wake_y", "wake_z": "flow.probe_3D_wake_z",
           "u3": "flow.t0_rotor_wind_speed", "plane": "snap_cross_probe_3D_u"}
    new = {"id": "new", "wake_y": f"flow.{contracts.probe_output(3.0, 'wake_y')}",
           "wake_z": f"flow.{contracts.probe_output(3.0, 'wake_z')}",
           "u3": f"flow.{contracts.flow_signal(0, 'rotor_wind_speed')}", "plane": SNAPSHOT_KEY}
    assert new["wake_y"] == "flow.T1_probe_3D_wake_y" and new["plane"] == \
        "snap_cross_T1_probe_3D_u"
    back = {n["id"]: read_record(write_record(_named_run(n), tmp_path)) for n in (old, new)}
    for run in back.values():
        assert sorted(run.ds.data_vars) == sorted([new["wake_y"], new["wake_z"], new["u3"]])
        assert list(run.fields) == [SNAPSHOT_KEY]
        assert np.array_equal(run.series(new["wake_y"]), 600.0 + np.cos(np.arange(12) * 0.5))
    assert back["old"].ds.equals(back["new"].ds)
    # a record holding both names of one signal is refused, not silently half-read
    both = _named_run(new)
    both.ds[old["wake_y"]] = both.ds[new["wake_y"]]
    with pytest.raises(ValueError, match=r"both/new.json: .* both name 'flow.T1_probe_3D_wake_y'"):
        read_record(write_record(both, tmp_path / "both"))


def test_the_committed_records_read_under_todays_names() -> None:
    """A committed Case I record (made before the rename) gives the series and the snapshot
    plane the report reads by today's names."""
    from helix_cosim.study.figures import SNAPSHOT_KEY

    path = next((Path(__file__).resolve().parents[1] / "docs" / "study" / "records").glob(
        "*/runs/caseI_1T_*.json"))
    run = read_record(path)
    assert "flow.T1_probe_3D_wake_y" in run.ds and "flow.T1_rotor_wind_speed" in run.ds
    assert not any(n.startswith(("flow.probe_", "flow.t0_")) for n in run.ds.data_vars)
    assert SNAPSHOT_KEY in run.fields
