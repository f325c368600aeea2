"""The recorder's block writes: a file grown by appends equals one written at once, stays a
netCDF-4 file that xarray (h5netcdf and netCDF4 engines) reads, and carries the latest global
attributes; the point-variable copies of the FMU adapters keep every value exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from helix_cosim.cosim.recorder import Recorder, open_timeseries


def _recorder(path: Path, n_signals: int = 7) -> Recorder:
    signals = [(f"T{j % 2}_turbine", f"var{j}") for j in range(n_signals)]
    units = {f"{u}.{v}": "W" for u, v in signals}
    desc = {f"{u}.{v}": f"signal {v}" for u, v in signals}
    return Recorder(signals, units, desc, 5000, path, flush_seconds=1e9)


@pytest.mark.parametrize("engine", ["h5netcdf", "netcdf4"])
def test_appended_file_equals_the_recorded_samples(tmp_path: Path, engine: str) -> None:
    pytest.importorskip("netCDF4" if engine == "netcdf4" else "h5netcdf")
    rec = _recorder(tmp_path / "timeseries.nc")
    rec.attrs.update(scenario="test", guids={"a": "b"}, status="running", error="old")
    rng = np.random.default_rng(3)
    flushes = {0, 1, 2, 1500, 2047, 2048, 3100}  # around the 1024-sample chunks too
    for k in range(3500):
        values = rng.standard_normal(7)
        if k == 40:
            values[2] = np.nan  # a gap in a signal survives
        rec.record(0.2 * k, values)
        if k in flushes:
            rec.flush()
            assert rec.flushed_count == k + 1
            assert rec.flushed_time == pytest.approx(0.2 * k)
    rec.attrs["status"] = "completed"
    del rec.attrs["error"]
    rec.flush()
    ref = rec.to_dataset()
    with xr.open_dataset(tmp_path / "timeseries.nc", engine=engine) as ds:
        ds = ds.load()
    assert ds.sizes["time"] == 3500
    for name in ref.variables:
        np.testing.assert_array_equal(ds[name].values, ref[name].values)  # bit-identical
        assert ds[name].attrs["units"] == ref[name].attrs["units"]
        assert ds[name].attrs["long_name"] == ref[name].attrs["long_name"]
    assert ds.attrs["status"] == "completed" and "error" not in ds.attrs
    assert ds.attrs["guids"] == '{"a": "b"}'
    assert not (tmp_path / "timeseries.nc.tmp").exists()
    xr.testing.assert_identical(open_timeseries(tmp_path).drop_attrs(), ref.drop_attrs())


def test_first_flush_with_no_file_on_disk_creates_it(tmp_path: Path) -> None:
    rec = _recorder(tmp_path / "timeseries.nc", n_signals=1)
    rec.record(0.0, np.array([1.0]))
    rec.flush()
    (tmp_path / "timeseries.nc").unlink()  # gone (e.g. removed by hand): written anew
    rec.record(0.2, np.array([2.0]))
    rec.flush()
    np.testing.assert_array_equal(open_timeseries(tmp_path)["T0_turbine.var0"].values,
                                  [1.0, 2.0])


def test_a_timeseries_of_former_flow_names_opens_under_todays(tmp_path: Path) -> None:
    """Results folders of an older build (``flow.t0_rotor_wind_speed``, ``flow.probe_5D_u3``)
    open with today's names (``flow.T1_...``, ``flow.T1_probe_5D_u3``), values unchanged;
    other signals keep theirs."""
    t = np.arange(4) * 0.5
    xr.Dataset({"flow.t0_rotor_wind_speed": ("time", [9.0, 8.9, 8.8, 8.7]),
                "flow.probe_5D_u3": ("time", np.full(4, 512.0)),
                "T1_turbine.thrust": ("time", np.ones(4))},
               coords={"time": t}).to_netcdf(tmp_path / "timeseries.nc", engine="h5netcdf")
    ds = open_timeseries(tmp_path)
    assert sorted(ds.data_vars) == ["T1_turbine.thrust", "flow.T1_probe_5D_u3",
                                    "flow.T1_rotor_wind_speed"]
    assert ds["flow.T1_rotor_wind_speed"].values.tolist() == [9.0, 8.9, 8.8, 8.7]
