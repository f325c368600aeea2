"""Compact records of finished study runs: the few series and fields a report needs, small
enough to commit, so a long computation survives a new machine and its report regenerates
from the repository alone.

A record is two files named after the run: ``<run_id>.json`` (identity, hash, FMU digest,
status, wall time, grid size, model settings) and ``<run_id>.npz`` (float32 series after the
spin-up at the record interval, and the time-mean u plane one rotor diameter behind the
first rotor with its coordinates).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from helix_cosim import contracts
from helix_cosim.cosim.recorder import open_timeseries

#: series kept in a record: (key in the record, signal in timeseries.nc)
COMPACT_SIGNALS: tuple[tuple[str, str], ...] = (
    ("power_T1", "T1_turbine.generator_power"),
    ("aero_power_T1", "T1_turbine.aero_power"),
    ("thrust_T1", "T1_turbine.thrust"),
    ("rotor_speed_T1", "T1_turbine.rotor_speed"),
    *[(f"u3_{d:g}D", f"flow.{contracts.probe_output(d, 'u3')}")
      for d in contracts.PROBE_DISTANCES],
    *[(f"u_{d:g}D", f"flow.{contracts.probe_output(d, 'u')}") for d in contracts.PROBE_DISTANCES],
)
#: distance of the near-wake plane behind the first rotor [rotor diameters]
NEAR_WAKE_D = 1.0
FORMAT_VERSION = 1


@dataclass
class CompactRun:
    """A compact record: ``meta`` (the JSON) and ``data`` (the arrays)."""

    meta: dict[str, Any]
    data: dict[str, np.ndarray]

    def series(self, key: str) -> np.ndarray:
        if key not in self.data:
            raise ValueError(
                f"record {self.meta.get('run_id')!r} has no series {key!r}; have "
                f"{', '.join(sorted(self.data))}"
            )
        return np.asarray(self.data[key], dtype=float)


def _near_wake_plane(means_path: Path, x_rotor: float, diameter: float) -> dict[str, np.ndarray]:
    """Time-mean u on the cross-plane NEAR_WAKE_D behind the rotor (linear in x)."""
    with xr.open_dataset(means_path, engine="h5netcdf") as ds:
        x = ds["x"].values
        xp = x_rotor + NEAR_WAKE_D * diameter
        i = int(np.clip(np.searchsorted(x, xp) - 1, 0, x.size - 2))
        f = float(np.clip((xp - x[i]) / (x[i + 1] - x[i]), 0.0, 1.0))
        u = ds["u"].values
        plane = (1.0 - f) * u[i] + f * u[i + 1]
        return {"near_wake_u": plane.astype(np.float32), "near_wake_y": ds["y"].values,
                "near_wake_z": ds["z"].values}  # fmt: skip


def write_compact(run_folder: Path, out_dir: Path, extra: dict[str, Any]) -> Path:
    """Reduce a completed run folder to ``out_dir/<run_id>.json`` + ``.npz``.

    Args:
        run_folder: the study's run folder (case.json, run.json, timeseries.nc, flow/).
        out_dir: where the record goes (created).
        extra: more metadata (e.g. level, cells, kernel width) stored in the JSON.
    Returns the JSON path. Writes atomically (a record is either whole or absent).
    """
    run_folder, out_dir = Path(run_folder), Path(out_dir)
    case = json.loads((run_folder / "case.json").read_text())
    info = json.loads((run_folder / "run.json").read_text())
    if info.get("status") != "completed":
        raise ValueError(f"{run_folder}: run status is {info.get('status')!r}, not completed")
    identity = case["identity"]
    ds = open_timeseries(run_folder)
    try:
        t = ds["time"].values
        keep = t >= float(identity["spin_up"]) - 1e-9
        data: dict[str, np.ndarray] = {"time": t[keep].astype(np.float32)}
        for key, name in COMPACT_SIGNALS:
            if name in ds:
                data[key] = np.asarray(ds[name].values[keep], dtype=np.float32)
    finally:
        ds.close()
    means = run_folder / "flow" / "flow_means.nc"
    if means.is_file() and "x_rotor" in extra and "diameter" in extra:
        data.update(_near_wake_plane(means, float(extra["x_rotor"]), float(extra["diameter"])))
    meta = {
        "format": FORMAT_VERSION,
        "run_id": case["run_id"],
        "hash": case["hash"],
        "identity": identity,
        "wall_time_s": float(info.get("wall_time_s") or case.get("wall_time_s") or 0.0),
        "real_time_factor": info.get("real_time_factor"),
        "unit_wall_time_s": info.get("unit_wall_time_s", {}),
        **extra,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = out_dir / case["run_id"]  # run ids carry dots (ccw2.5): no Path.with_suffix
    tmp_npz = stem.with_name(f".{stem.name}.{os.getpid()}.npz")
    np.savez_compressed(tmp_npz, **data)
    os.replace(tmp_npz, stem.with_name(f"{stem.name}.npz"))
    tmp_json = stem.with_name(f".{stem.name}.{os.getpid()}.json")
    tmp_json.write_text(json.dumps(meta, indent=1, sort_keys=True))
    os.replace(tmp_json, stem.with_name(f"{stem.name}.json"))
    return stem.with_name(f"{stem.name}.json")


def read_compact(json_path: Path) -> CompactRun:
    """Load a record (ValueError naming the file when it is incomplete or of another format)."""
    json_path = Path(json_path)
    try:
        meta = json.loads(json_path.read_text())
        with np.load(json_path.with_name(json_path.name[: -len(".json")] + ".npz"),
                     allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"compact record {json_path} is unreadable: {exc}") from exc
    if meta.get("format") != FORMAT_VERSION:
        raise ValueError(
            f"compact record {json_path} has format {meta.get('format')!r}, this version "
            f"reads {FORMAT_VERSION}"
        )
    return CompactRun(meta, data)


def read_all(folder: Path) -> list[CompactRun]:
    """Every record below ``folder`` (recursively), sorted by path."""
    return [read_compact(p) for p in sorted(Path(folder).rglob("*.json"))]
