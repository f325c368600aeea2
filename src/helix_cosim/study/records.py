"""Compact study records: every finished run reduced to the series and planes the study's
tables, figures and report need, small enough to commit.

A study at the converged resolution takes longer than one working session (44 runs of
~8 min on one core each), and a new session may start on a new machine with only the
repository. So each finished run becomes ``<records>/runs/<run_id>.json`` (identity, the
configuration hash, the model's code digest, the run's wall times and parameters) plus
``<records>/runs/<run_id>.npz`` (the scalar time series, float32, and a few float32
planes); ``<records>/study.json`` names the settings and the runs of the study. The report
is written from the records alone, and a resumed study skips every run whose record
carries the configuration hash (:meth:`RunSpec.config_hash`: identity and full scenario,
not the FMU archives' bytes, which differ between builds) of the run it would compute.

What a record keeps (and why):

* every scalar signal of ``timeseries.nc`` over the whole run (the spin-up too: the moment
  figure shows the period before the averaging window);
* of the time-mean fields ``flow/flow_means.nc``: u in the hub-height plane (x, y), in the
  vertical plane through the rotor axis (x, z) and in the cross-planes 3, 5 and 7 D behind
  the first rotor (y, z), for the mean-velocity-change figure; the width-weighted mean over
  y of u and of the variance uu in the plane ``inflow.UPSTREAM_D`` ahead of the first
  rotor, for the inflow statistics;
* of the plane snapshots ``flow/flow_snapshots.nc`` (Case I): the 3 D cross-plane of u over
  the last excitation period, for the wake-phase figure.

The planes are linear interpolations of the stored fields, exactly what the figures drew
from the full fields before; the size is ~0.3-0.5 MB a run at the converged resolution.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from helix_cosim import contracts
from helix_cosim.cosim.recorder import open_timeseries, with_current_names
from helix_cosim.study.cases import (
    BASELINE_STROUHAL,
    FIRST_ROTOR_X_D,
    HUB_HEIGHT,
    ROTOR_DIAMETER,
    RunSpec,
    StudySettings,
    domain_width,
    excitation_period,
)
from helix_cosim.study.data import StudyRun
from helix_cosim.study.inflow import upstream_profile
from helix_cosim.study.runner import CASE_FILE, STUDY_FILE, completion_problem

FORMAT_VERSION = 1
#: the records' subfolder of a records folder; the study file sits next to it
RUNS_SUBDIR = "runs"
#: cross-planes of the mean field kept, behind the first rotor [rotor diameters]
CROSS_PLANES_D = (3.0, 5.0, 7.0)
#: Case I snapshot plane kept for the wake-phase figure (the flow unit's 3 D probe plane)
SNAPSHOT_PLANE = f"cross_{contracts.probe_label(contracts.PROBE_TURBINE, 3.0)}_u"
#: signals of the time series that are not kept (none of the report's; large in number)
DROPPED_SIGNALS = re.compile(r"(^|\.)point_")
#: run.json entries a record keeps (the report's timing section and pitch limits use them)
RUN_INFO_KEYS = ("status", "wall_time_s", "simulated_time_s", "real_time_factor",
                 "unit_wall_time_s", "stop_time_s", "record_interval_s")  # fmt: skip


def plane_name(kind: str, distance_d: float | None = None) -> str:
    """Key of a stored plane: ``mean_u_hub``, ``mean_u_axis``, ``mean_u_x3D``, ..."""
    return f"mean_u_{kind}" if distance_d is None else f"mean_u_x{distance_d:g}D"


def code_digest(code_dir: Path) -> str:
    """SHA-256 (16 hex digits) of a package's Python sources (relative names and bytes): the
    same for every build of the same sources, unlike the digest of the FMU archives."""
    h = hashlib.sha256()
    for f in sorted(Path(code_dir).rglob("*.py")):
        h.update(f.relative_to(code_dir).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


# ------------------------------------------------------------------ reduction


def _mean_planes(means: xr.Dataset, hub_y: float) -> dict[str, xr.DataArray]:
    """The planes of the time-mean u that the figures draw, and the inflow profile."""
    u = means["u"]
    x0 = FIRST_ROTOR_X_D * ROTOR_DIAMETER
    planes = {
        plane_name("hub"): u.interp(z=HUB_HEIGHT).drop_vars("z"),
        plane_name("axis"): u.interp(y=hub_y).drop_vars("y"),
    }
    for d in CROSS_PLANES_D:
        planes[plane_name("", d)] = u.interp(x=x0 + d * ROTOR_DIAMETER).drop_vars("x")
    if "uu" in means:
        u_z, uu_z = upstream_profile(means)
        planes["inflow_u"], planes["inflow_uu"] = u_z, uu_z
    return {k: v.astype(np.float32) for k, v in planes.items()}


def _last_period_snapshots(path: Path, period: float) -> dict[str, xr.DataArray]:
    """The snapshots of :data:`SNAPSHOT_PLANE` within the last excitation period."""
    with xr.open_dataset(path, engine="h5netcdf") as raw:
        ds = with_current_names(raw)
        if SNAPSHOT_PLANE not in ds:
            return {}
        t = ds["time"].values
        keep = np.nonzero(t >= float(t[-1]) - period - 1e-6)[0]
        plane = ds[SNAPSHOT_PLANE].isel(time=keep).load()
    return {f"snap_{SNAPSHOT_PLANE}": plane.astype(np.float32)}


def reduce_run_folder(folder: Path) -> StudyRun:
    """A finished run folder of the study reduced to its record's content (ValueError
    naming the folder when it is not a complete run)."""
    folder = Path(folder)
    problem = completion_problem(folder)
    if problem is not None:
        raise ValueError(f"{folder}: not a complete run ({problem})")
    case = json.loads((folder / CASE_FILE).read_text())
    info = json.loads((folder / "run.json").read_text())
    identity = case["identity"]
    ds = open_timeseries(folder)
    try:
        keep = [n for n, v in ds.data_vars.items()
                if v.dims == ("time",) and not DROPPED_SIGNALS.search(n)]  # fmt: skip
        series = xr.Dataset(
            {n: ("time", ds[n].values.astype(np.float32)) for n in keep},
            coords={"time": ds["time"].values.astype(np.float64)},
        )
    finally:
        ds.close()
    fields: dict[str, xr.DataArray] = {}
    means = folder / "flow" / "flow_means.nc"
    if means.is_file():
        with xr.open_dataset(means, engine="h5netcdf") as m:
            fields.update(_mean_planes(m.load(), 0.5 * domain_width(identity["grid"])))
    snaps = folder / "flow" / "flow_snapshots.nc"
    if snaps.is_file():
        period = excitation_period(float(identity.get("strouhal", BASELINE_STROUHAL)))
        fields.update(_last_period_snapshots(snaps, period))
    run_info = {k: info[k] for k in RUN_INFO_KEYS if k in info}
    limit = info.get("units", {}).get("T1_turbine", {}).get("parameters", {})
    if "actuator_max_rate" in limit:  # tables.max_pitch_rate reads it from here
        run_info["units"] = {"T1_turbine": {"parameters": {
            "actuator_max_rate": limit["actuator_max_rate"]}}}  # fmt: skip
    meta = {"run_id": case["run_id"], "hash": case["hash"], "run_folder": folder.name}
    return StudyRun(folder, identity, series, run_info, fields, meta)


def _to_stderr(message: str) -> None:
    print(message, file=sys.stderr)


def load_runs(root: Path, run_folders: Collection[str] | None = None,
              warn: Callable[[str], None] | None = None) -> list[StudyRun]:  # fmt: skip
    """The complete runs under ``root/runs`` (all, or the folders named in ``run_folders``),
    each reduced as a record would be. Folders without ``case.json`` or not completed are
    skipped; a folder that claims to be complete but is not (a truncated timeseries.nc, a
    run short of its stop time) is skipped with a message to ``warn`` (default: stderr)
    naming the folder and the problem."""
    base = Path(root) / "runs"
    if not base.is_dir():
        raise ValueError(f"no runs in {str(root)!r}: run the study first")
    warn = warn or _to_stderr
    runs = []
    for folder in sorted(base.iterdir()):
        if folder.name.startswith(".") or not (folder / CASE_FILE).is_file():
            continue
        if run_folders is not None and folder.name not in run_folders:
            continue
        try:
            case = json.loads((folder / CASE_FILE).read_text())
        except (OSError, ValueError) as exc:
            warn(f"warning: {folder}: unreadable {CASE_FILE} ({exc}); run left out")
            continue
        if case.get("status") != "completed":
            continue
        problem = completion_problem(folder)
        if problem is not None:
            warn(f"warning: {folder}: not a complete run ({problem}); left out, run the "
                 "study again to recompute it")
            continue
        runs.append(reduce_run_folder(folder))
    return runs


# ------------------------------------------------------------------ records on disk


def _npz_of(json_path: Path) -> Path:
    """The arrays file of a record's json (``<run_id>.json`` -> ``<run_id>.npz``)."""
    return json_path.with_name(json_path.name[: -len(".json")] + ".npz")


def _atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """``write`` to a temporary file next to ``path``, then rename it: whole or absent."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}{path.suffix}")
    write(tmp)
    os.replace(tmp, path)


def write_record(run: StudyRun, out_dir: Path, extra: dict[str, Any] | None = None) -> Path:
    """Write ``run`` as ``out_dir/<run_id>.json`` + ``.npz`` (the npz first, then the json:
    a record whose json exists is whole). ``extra``: more metadata (code digest, config
    hash). Returns the json's path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    run_id = run.meta["run_id"]
    arrays: dict[str, np.ndarray] = {"time": run.ds["time"].values}
    for name in run.ds.data_vars:
        arrays[f"series/{name}"] = run.ds[name].values
    dims: dict[str, list[str]] = {}
    for key, field in run.fields.items():
        arrays[f"field/{key}"] = field.values
        dims[key] = list(field.dims)
        for dim in field.dims:
            arrays[f"coord/{key}/{dim}"] = field[dim].values
    # run ids carry dots (ccw2.5, St0.15): never Path.with_suffix on them
    npz, json_path = out_dir / f"{run_id}.npz", out_dir / f"{run_id}.json"
    _atomic_write(npz, lambda p: np.savez_compressed(p, **arrays))
    meta = {
        "format": FORMAT_VERSION,
        **run.meta,
        "identity": run.identity,
        "run_info": run.run_info,
        "field_dims": dims,
        **(extra or {}),
    }
    text = json.dumps(meta, indent=1, sort_keys=True)
    _atomic_write(json_path, lambda p: p.write_text(text))
    return json_path


def read_record(json_path: Path) -> StudyRun:
    """A record as a StudyRun (ValueError naming the file if it is unreadable, incomplete or
    of another format)."""
    json_path = Path(json_path)
    try:
        meta = json.loads(json_path.read_text())
        with np.load(_npz_of(json_path), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"study record {json_path} is unreadable: {exc}") from exc
    if meta.get("format") != FORMAT_VERSION:
        raise ValueError(f"study record {json_path} has format {meta.get('format')!r}; this "
                         f"version reads {FORMAT_VERSION}")  # fmt: skip
    # a record keeps the names of the build that ran it: read under today's names
    try:
        series = xr.Dataset(
            contracts.current_names({k[len("series/"):]: ("time", v) for k, v in arrays.items()
                                     if k.startswith("series/")}),
            coords={"time": arrays["time"]},
        )
        fields = contracts.current_names({
            key: xr.DataArray(arrays[f"field/{key}"], dims=dims,
                              coords={d: arrays[f"coord/{key}/{d}"] for d in dims})
            for key, dims in meta.get("field_dims", {}).items()
        })
    except ValueError as exc:
        raise ValueError(f"study record {json_path}: {exc}") from exc
    info = {k: v for k, v in meta.items() if k not in ("identity", "run_info", "field_dims")}
    return StudyRun(json_path, meta["identity"], series, meta["run_info"], fields, info)


def read_records(folder: Path, warn: Callable[[str], None] = print) -> list[StudyRun]:
    """Every readable record in ``folder`` (an unreadable one is named through ``warn`` and
    left out: the study recomputes it)."""
    runs = []
    for path in sorted(Path(folder).glob("*.json")):
        try:
            runs.append(read_record(path))
        except ValueError as exc:
            warn(f"warning: {exc}; left out")
    return runs


def record_hash(records: Path, run_id: str) -> str | None:
    """The configuration hash of the record of ``run_id`` in ``records`` (None: none)."""
    path = Path(records) / RUNS_SUBDIR / f"{run_id}.json"
    if not (path.is_file() and _npz_of(path).is_file()):
        return None
    try:
        return json.loads(path.read_text()).get("config_hash")
    except (OSError, ValueError):
        return None


def recorded(records: Path, runs: Sequence[RunSpec]) -> set[str]:
    """Run ids of ``runs`` whose record in ``records`` is of the same configuration."""
    return {r.run_id for r in runs if record_hash(records, r.run_id) == r.config_hash()}


def collect_records(root: Path, records: Path, runs: Sequence[RunSpec],
                    log: Callable[[str], None] = print) -> list[Path]:  # fmt: skip
    """Write the record of every run of ``runs`` that finished in the study folder ``root``
    (``root/runs/<run id>-<hash>``) and has no record of its configuration in
    ``records/runs`` yet; returns the records written."""
    base = Path(root) / "runs"
    if not base.is_dir():
        return []
    written = []
    have = recorded(records, runs)
    for run in runs:
        if run.run_id in have:
            continue
        candidates = sorted(p for p in base.glob(f"{run.run_id}-*") if p.is_dir())
        for folder in reversed(candidates):  # the newest of a run id's folders first
            try:
                case = json.loads((folder / CASE_FILE).read_text())
            except (OSError, ValueError):
                continue
            scenario = case.get("identity", {}).get("scenario")
            if scenario != json.loads(json.dumps(run.scenario_identity())):  # JSON's types
                continue
            # a warm-started run has the scenario of its cold twin (study/warm_start.py)
            if case["identity"].get("warm_start") != run.identity().get("warm_start"):
                continue
            if completion_problem(folder) is not None:
                continue
            frozen = Path(root) / f"fmus_{case['identity']['fmu_digest']}" / "code"
            extra = {
                "config_hash": run.config_hash(),
                "code_digest": code_digest(frozen) if frozen.is_dir() else None,
                "fmu_digest": case["identity"]["fmu_digest"],
            }
            out = Path(records) / RUNS_SUBDIR
            written.append(write_record(reduce_run_folder(folder), out, extra))
            log(f"study: record {out / run.run_id}.json")
            break
    return written


def default_records_dir(docs_dir: Path, resolution: str) -> Path:
    """Where the study's records of a resolution go: ``<docs>/study/records/<resolution>``."""
    return Path(docs_dir) / "study" / "records" / resolution


def write_study_file(records: Path, settings: StudySettings, runs: Sequence[RunSpec],
                     note: str = "") -> Path:  # fmt: skip
    """``records/study.json``: the settings, the note and the run ids of the study whose
    records the folder holds (the report's set-up and its list of missing runs). A note
    already there is kept when ``note`` is empty."""
    path = Path(records) / STUDY_FILE
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        old = {}
    data = {
        "settings": settings.to_dict(),
        "note": note or old.get("note", ""),
        "run_ids": sorted(r.run_id for r in runs),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=1, sort_keys=True)
    _atomic_write(path, lambda p: p.write_text(text))
    return path


def read_study_file(records: Path) -> dict[str, Any]:
    """The content of ``records/study.json`` (ValueError naming the file when absent or
    unreadable)."""
    path = Path(records) / STUDY_FILE
    try:
        data = json.loads(path.read_text())
        data["settings"], data["run_ids"]  # noqa: B018 - both are required
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"no readable study file {path} ({type(exc).__name__}): run the "
                         "study (or its --no-run with the same options) first") from None
    return data


def describe_sources(runs: Sequence[StudyRun]) -> str:
    """One sentence on the model versions (code digests) the records came from."""
    digests: dict[str, list[str]] = {}
    for r in runs:
        digests.setdefault(str(r.meta.get("code_digest")), []).append(r.meta.get("run_id", "?"))
    if len(digests) == 1:
        (d,) = digests
        return f"all {len(runs)} runs from one model version (code digest {d})"
    parts = [f"{d}: {len(ids)} runs" for d, ids in sorted(digests.items())]
    return "runs from several model versions (code digests " + "; ".join(parts) + ")"
