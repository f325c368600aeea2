"""Field output to NetCDF: streamed snapshots of planes and time means after spin-up.

* ``<directory>/flow_snapshots.nc``: hub-height plane (x, y), vertical plane through the
  first turbine's axis (x, z) and cross-sections at the probes (y, z) of u, v, w at cell
  centres, appended along an unlimited ``time`` dimension with h5netcdf and flushed after
  every snapshot, so a run that fails mid-way leaves a readable file (xarray,
  engine="h5netcdf").
* ``<directory>/flow_means.nc``: time means after spin-up of u, v, w, u'u', v'v', w'w', u'w'
  at the cell centres (3-D), written by xarray on ``write_means`` / ``close``.
Coordinates are in m, velocities in m/s, stresses in m^2/s^2; attributes name the model.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5netcdf
import numpy as np
import xarray as xr

from . import operators
from .grid import Grid


@dataclass(frozen=True)
class OutputSettings:
    """What to write and where.

    Attributes:
        directory: output folder; None disables all file output.
        snapshot_interval: simulated time between plane snapshots [s]; 0 disables them.
        means: accumulate and write time means after spin-up.
    """

    directory: str | None = None
    snapshot_interval: float = 0.0
    means: bool = True

    def __post_init__(self) -> None:
        if self.snapshot_interval < 0.0:
            raise ValueError(
                f"output.snapshot_interval must be >= 0 s, got {self.snapshot_interval}"
            )


def _interp_index(coords: np.ndarray, value: float) -> tuple[int, int, float]:
    """Neighbours and weight for linear interpolation of ``value`` on ``coords``."""
    s = np.clip(np.searchsorted(coords, value) - 1, 0, coords.size - 2)
    f = (value - coords[s]) / (coords[s + 1] - coords[s])
    return int(s), int(s + 1), float(np.clip(f, 0.0, 1.0))


class FlowOutput:
    """Writer of plane snapshots and time means.

    Args:
        grid: LES grid.
        settings: OutputSettings.
        hub_height: height of the horizontal plane [m].
        side_y: y of the vertical (x, z) plane [m].
        cross_sections: name -> x [m] of the (y, z) planes.
        attrs: global attributes (e.g. the flow configuration summary).
    """

    def __init__(
        self,
        grid: Grid,
        settings: OutputSettings,
        hub_height: float,
        side_y: float,
        cross_sections: dict[str, float],
        attrs: dict[str, str | float | int] | None = None,
    ) -> None:
        self.grid = grid
        self.settings = settings
        self.attrs = dict(attrs or {})
        self._kz = _interp_index(grid.z_centres, hub_height)
        self._jy = _interp_index(grid.y_centres, side_y)
        self._cross = {n: _interp_index(grid.x_centres, x) for n, x in cross_sections.items()}
        self.hub_height, self.side_y = float(hub_height), float(side_y)
        self.cross_sections = dict(cross_sections)
        self._n_snap = 0
        self._next_snapshot = 0.0
        self._sums: dict[str, np.ndarray] = {}
        self._n_mean = 0
        self._mean_start: float | None = None
        self.directory = Path(settings.directory) if settings.directory else None
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)

    @property
    def snapshot_path(self) -> Path | None:
        return None if self.directory is None else self.directory / "flow_snapshots.nc"

    @property
    def means_path(self) -> Path | None:
        return None if self.directory is None else self.directory / "flow_means.nc"

    # --------------------------------------------------------------- snapshots
    def _create(self) -> h5netcdf.File:
        g = self.grid
        f = h5netcdf.File(self.snapshot_path, "w")
        f.dimensions = {"time": None, "x": g.nx, "y": g.ny, "z": g.nz}
        for name, values in (("x", g.x_centres), ("y", g.y_centres), ("z", g.z_centres)):
            var = f.create_variable(name, (name,), "f8")
            var[:] = values
            var.attrs["units"] = "m"
        t = f.create_variable("time", ("time",), "f8")
        t.attrs["units"] = "s"
        for comp in "uvw":
            for plane, dims, where in (
                ("hub", ("time", "x", "y"), f"z = {self.hub_height} m"),
                ("side", ("time", "x", "z"), f"y = {self.side_y} m"),
            ):
                var = f.create_variable(f"{plane}_{comp}", dims, "f4")
                var.attrs.update(units="m/s", long_name=f"{comp} at {where}")
            for name, x in self.cross_sections.items():
                var = f.create_variable(f"cross_{name}_{comp}", ("time", "y", "z"), "f4")
                var.attrs.update(units="m/s", long_name=f"{comp} at x = {x} m")
        f.attrs.update({k: str(v) for k, v in self.attrs.items()})
        f.attrs["description"] = "helix-cosim compact LES plane snapshots (cell centres)"
        return f

    def snapshot_due(self, time: float) -> bool:
        return (
            self.directory is not None
            and self.settings.snapshot_interval > 0.0
            and time >= self._next_snapshot - 1e-9
        )

    def write_snapshot(self, time: float, uc: np.ndarray, vc: np.ndarray, wc: np.ndarray) -> None:
        """Append one snapshot of the cell-centre velocities; the file is closed after."""
        f = self._create() if self._n_snap == 0 else h5netcdf.File(self.snapshot_path, "a")
        try:
            self._append(f, time, uc, vc, wc)
        finally:
            f.close()
        self._n_snap += 1
        self._next_snapshot = time + self.settings.snapshot_interval

    def _append(self, f: h5netcdf.File, time: float, uc, vc, wc) -> None:
        n = self._n_snap
        f.resize_dimension("time", n + 1)
        f.variables["time"][n] = time
        k0, k1, fk = self._kz
        j0, j1, fj = self._jy
        for comp, arr in zip("uvw", (uc, vc, wc), strict=True):
            f.variables[f"hub_{comp}"][n] = (1 - fk) * arr[:, :, k0] + fk * arr[:, :, k1]
            f.variables[f"side_{comp}"][n] = (1 - fj) * arr[:, j0, :] + fj * arr[:, j1, :]
            for name, (i0, i1, fi) in self._cross.items():
                f.variables[f"cross_{name}_{comp}"][n] = (1 - fi) * arr[i0] + fi * arr[i1]

    # ------------------------------------------------------------------- means
    def accumulate(self, time: float, uc: np.ndarray, vc: np.ndarray, wc: np.ndarray) -> None:
        """Add one sample (cell-centre velocities) to the running sums."""
        if not self.settings.means:
            return
        if self._mean_start is None:
            self._mean_start = time
            for key in ("u", "v", "w", "uu", "vv", "ww", "uw"):
                self._sums[key] = np.zeros(self.grid.shape)
        s = self._sums
        operators.add_moments(
            uc, vc, wc, s["u"], s["v"], s["w"], s["uu"], s["vv"], s["ww"], s["uw"]
        )
        self._n_mean += 1

    def means(self) -> xr.Dataset | None:
        """Time means so far (None before the first sample)."""
        if self._n_mean == 0:
            return None
        g, n, s = self.grid, self._n_mean, self._sums
        mu, mv, mw = s["u"] / n, s["v"] / n, s["w"] / n
        dims = ("x", "y", "z")
        data = {
            "u": (dims, mu, {"units": "m/s"}),
            "v": (dims, mv, {"units": "m/s"}),
            "w": (dims, mw, {"units": "m/s"}),
            "uu": (dims, s["uu"] / n - mu * mu, {"units": "m2/s2", "long_name": "u'u'"}),
            "vv": (dims, s["vv"] / n - mv * mv, {"units": "m2/s2", "long_name": "v'v'"}),
            "ww": (dims, s["ww"] / n - mw * mw, {"units": "m2/s2", "long_name": "w'w'"}),
            "uw": (dims, s["uw"] / n - mu * mw, {"units": "m2/s2", "long_name": "u'w'"}),
        }
        coords = {
            "x": ("x", g.x_centres, {"units": "m"}),
            "y": ("y", g.y_centres, {"units": "m"}),
            "z": ("z", g.z_centres, {"units": "m"}),
        }
        attrs = {k: str(v) for k, v in self.attrs.items()}
        attrs.update(samples=n, averaging_start_s=float(self._mean_start))
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def write_means(self) -> Path | None:
        """Write the current means (if any) to flow_means.nc; returns the path."""
        ds = self.means()
        if ds is None or self.directory is None:
            return None
        ds.astype(np.float32).to_netcdf(self.means_path, engine="h5netcdf")
        return self.means_path

    def close(self) -> None:
        """Write the means (the snapshot file is already closed after every write)."""
        self.write_means()
