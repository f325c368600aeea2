"""Records signals at a fixed interval and writes them as self-describing NetCDF.

The file ``timeseries.nc`` (NetCDF-4 through h5netcdf, readable by xarray, netCDF4, ncdump)
holds a ``time`` coordinate [s] and one variable per signal named ``unit.variable`` with
``units`` and ``long_name`` attributes; global attributes carry the scenario, the package
version, the FMU GUIDs and the run status. The recorder flushes to disk every
``flush_seconds`` of wall time and when the run ends for any reason, so a failure mid-run
leaves a readable file up to the last recorded sample.

Writing in blocks: the first flush creates the file (``time`` an unlimited dimension, every
signal a chunked variable attached to it as an HDF5 dimension scale, the netCDF-4 layout);
every later flush copies the file, appends the samples recorded since the last flush to
every variable (one slice write each), updates the global attributes and renames the copy
over the file. So a reader or a killed process never sees a half-written file, and a flush
costs a file copy plus one write per variable instead of rebuilding every variable through
xarray (which took ~2 s per flush for the 73 signals of the default coupled scenario on the
loaded 2-core machine, docs/cosim.md "Speed").
"""

from __future__ import annotations

import json
import os
import shutil
import time as _time
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import xarray as xr

from helix_cosim import contracts

#: samples per HDF5 chunk of every variable (8 kB of float64)
_CHUNK = 1024


class Recorder:
    """Preallocated buffer of ``n_max`` samples for ``signals`` (list of (unit, var))."""

    def __init__(self, signals: list[tuple[str, str]], units: dict[str, str],
                 descriptions: dict[str, str], n_max: int, path: Path,
                 flush_seconds: float = 10.0) -> None:
        self.signals = signals
        self.names = [f"{u}.{v}" for u, v in signals]
        self.units = units
        self.descriptions = descriptions
        self.time = np.full(n_max, np.nan)
        self.data = np.full((n_max, len(signals)), np.nan)
        self.count = 0
        self.path = Path(path)
        self.flush_seconds = flush_seconds
        self._last_flush = _time.perf_counter()
        #: samples in the file on disk (after the last successful flush)
        self.flushed_count = 0
        self.attrs: dict[str, Any] = {}

    @property
    def flushed_time(self) -> float | None:
        """Time of the last sample on disk [s], None before the first flush."""
        return float(self.time[self.flushed_count - 1]) if self.flushed_count else None

    def record(self, t: float, values: np.ndarray) -> None:
        if self.count >= len(self.time):
            raise IndexError("recorder is full")
        self.time[self.count] = t
        self.data[self.count] = values
        self.count += 1
        if _time.perf_counter() - self._last_flush > self.flush_seconds:
            self.flush()

    def to_dataset(self) -> xr.Dataset:
        n = self.count
        data_vars = {}
        for j, name in enumerate(self.names):
            data_vars[name] = ("time", self.data[:n, j].copy(), {
                "units": self.units.get(name, "") or "1",
                "long_name": self.descriptions.get(name, name),
            })
        ds = xr.Dataset(data_vars, coords={"time": ("time", self.time[:n].copy(),
                                                    {"units": "s", "long_name": "time"})})
        ds.attrs.update(self._global_attrs())
        return ds

    def _global_attrs(self) -> dict[str, str | int | float]:
        """The global attributes as written (non-scalars as JSON text)."""
        return {k: (v if isinstance(v, (str, int, float)) else json.dumps(v))
                for k, v in self.attrs.items()}

    def _create(self, tmp: Path, count: int) -> None:
        """Write a new file holding samples [0, count)."""
        with h5py.File(tmp, "w") as f:
            time = f.create_dataset("time", data=self.time[:count], maxshape=(None,),
                                    chunks=(_CHUNK,), dtype="f8")
            time.make_scale("time")
            time.attrs["units"] = "s"
            time.attrs["long_name"] = "time"
            for j, name in enumerate(self.names):
                var = f.create_dataset(name, data=self.data[:count, j], maxshape=(None,),
                                       chunks=(_CHUNK,), dtype="f8", fillvalue=np.nan)
                var.dims[0].attach_scale(time)
                var.attrs["units"] = self.units.get(name, "") or "1"
                var.attrs["long_name"] = self.descriptions.get(name, name)
            f.attrs.update(self._global_attrs())

    def _append(self, tmp: Path, start: int, count: int) -> None:
        """Copy the file to ``tmp`` and append samples [start, count) to every variable."""
        shutil.copyfile(self.path, tmp)
        with h5py.File(tmp, "a") as f:
            for name, column in (("time", self.time), *zip(self.names, self.data.T,
                                                            strict=True)):
                var = f[name]
                var.resize((count,))
                var[start:count] = column[start:count]
            for k in list(f.attrs):
                if k not in self.attrs:
                    del f.attrs[k]
            f.attrs.update(self._global_attrs())

    def flush(self) -> None:
        """Write what was recorded so far (atomically: write a copy, then rename it)."""
        tmp = self.path.with_suffix(".nc.tmp")
        count = self.count
        self._last_flush = _time.perf_counter()  # a failing disk is not retried every sample
        if self.flushed_count > 0 and self.path.is_file():
            self._append(tmp, self.flushed_count, count)
        else:
            self._create(tmp, count)
        os.replace(tmp, self.path)
        self.flushed_count = count


def with_current_names(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with the variables an older build named otherwise (``flow.t0_x``,
    ``flow.probe_3D_u3``, ``cross_probe_3D_u``) under today's names
    (:func:`helix_cosim.contracts.current_signal_name`)."""
    renames = {n: contracts.current_signal_name(str(n)) for n in ds.data_vars}
    return ds.rename_vars({old: new for old, new in renames.items() if old != new})


def open_timeseries(path: str | Path) -> xr.Dataset:
    """Open a results ``timeseries.nc`` (or its results folder) fully into memory, the
    signals of an older build under today's names (:func:`with_current_names`)."""
    p = Path(path)
    if p.is_dir():
        p = p / "timeseries.nc"
    with xr.open_dataset(p, engine="h5netcdf") as ds:
        return with_current_names(ds.load())
