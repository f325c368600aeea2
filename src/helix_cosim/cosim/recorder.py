"""Records signals at a fixed interval and writes them as self-describing NetCDF.

The file ``timeseries.nc`` (NetCDF-4 through h5netcdf, readable by xarray, netCDF4, ncdump)
holds a ``time`` coordinate [s] and one variable per signal named ``unit.variable`` with
``units`` and ``long_name`` attributes; global attributes carry the scenario, the package
version, the FMU GUIDs and the run status. The recorder flushes to disk every
``flush_seconds`` of wall time and when the run ends for any reason, so a failure mid-run
leaves a readable file up to the last recorded sample.
"""

from __future__ import annotations

import json
import os
import time as _time
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr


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
        ds.attrs.update({k: (v if isinstance(v, (str, int, float)) else json.dumps(v))
                         for k, v in self.attrs.items()})
        return ds

    def flush(self) -> None:
        """Write what was recorded so far (atomically: write then rename)."""
        tmp = self.path.with_suffix(".nc.tmp")
        count = self.count
        self._last_flush = _time.perf_counter()  # a failing disk is not retried every sample
        self.to_dataset().to_netcdf(tmp, engine="h5netcdf")
        os.replace(tmp, self.path)
        self.flushed_count = count


def open_timeseries(path: str | Path) -> xr.Dataset:
    """Open a results ``timeseries.nc`` (or its results folder) fully into memory."""
    p = Path(path)
    if p.is_dir():
        p = p / "timeseries.nc"
    with xr.open_dataset(p, engine="h5netcdf") as ds:
        return ds.load()
