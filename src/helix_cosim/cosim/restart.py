"""Restart files: the full co-simulation state at a macro step, to fork runs from (warm start).

A restart file (HDF5, ``restart.h5``; layout in docs/cosim.md "Restart files") holds

* the master: time [s], step counter, base step [s], algorithm, every unit's rate;
* per unit: its FMU's serialised state (``fmi2SerializeFMUstate``: the data-only format of
  ``fmi/fmu_state.py``, the flow's fields included), its identity (role, FMU file name, model,
  GUID, SHA-256 of the FMU archive, parameters, constant inputs) and its tracked outputs as
  the master last read them;
* the recorder: every sample up to and including the fork time, by signal name;
* the scenario's name and source, for the reader.

The master's exchange buffers are not stored: every one holds outputs of a unit read after its
last doStep (or at send time from a unit that has not stepped since), which the restored FMU
state reproduces exactly. A restored master therefore re-reads the outputs (and checks them
bit for bit against the saved ones: a restore that is not exact is refused) and resends every
input at the first step; an input set to the value it already holds changes nothing.

Forking (:func:`restore_master`): a unit of the new system whose identity equals the saved
one's is restored; a controller whose identity differs (the case's controller replacing the
spin-up's greedy one) starts fresh at the fork time: instantiated with ``startTime`` =
t_fork, initialised from the restored turbine's outputs (its filters start at the measured
values, its pitch integrator at the measured pitch, ``WindTurbineController.reset``); the
excitation phase of the DIC and helix strategies is absolute time (``sin(2 pi f_e t)``), the
same phase an unforked run of the case has at that time. Any other difference (layout, seed,
grid, another FMU build, time step, a turbine or flow parameter) is refused with
:class:`RestartError` naming the file and what differs, before anything runs.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from helix_cosim import __version__, contracts
from helix_cosim.cosim.errors import ScenarioError, SimulationError
from helix_cosim.cosim.farm import FarmSystem, WiredUnit
from helix_cosim.cosim.master import Master
from helix_cosim.cosim.recorder import Recorder

#: the ``format`` attribute of a restart file, and its version
FORMAT = "helix-cosim restart"
FORMAT_VERSION = 1
#: flow parameters by what they are, for the refusal message
_GRID_KEYS = {"nx", "ny", "nz", "dx", "dy", "dz", "wake_cell", "domain_length", "domain_width",
              "domain_height", "core_margin", "stretch_ratio", "max_cell", "les_dt",
              "kernel_width", "precision"}
_LAYOUT_KEYS = {"hub_height"}


class RestartError(ScenarioError):
    """A restart file that cannot start this run (another layout, seed, grid, FMU build, time
    step), or that is not a readable restart file; the message names the file and the key."""


def fmu_sha256(path: Path) -> str:
    """SHA-256 of an FMU archive (its bytes include modelDescription.xml and the code)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def unit_identity(unit: WiredUnit, digests: dict[Path, str] | None = None) -> dict[str, Any]:
    """What defines a unit's state: role, FMU (file name, model, GUID, SHA-256), rate,
    parameters and constant inputs. ``digests`` caches the SHA-256 per FMU path."""
    path = Path(unit.info.path)
    if digests is not None and path in digests:
        sha = digests[path]
    else:
        sha = fmu_sha256(path)
        if digests is not None:
            digests[path] = sha
    return {"role": unit.spec.role, "fmu": path.name, "model": unit.info.model_name,
            "guid": unit.info.guid, "sha256": sha, "rate": unit.rate,
            "parameters": {k: _plain(v) for k, v in sorted(unit.parameters.items())},
            "constants": {k: _plain(v) for k, v in sorted(unit.constants.items())}}


def _plain(v: Any) -> Any:
    """A parameter value as JSON keeps it (floats exactly: JSON writes repr)."""
    if isinstance(v, (bool, int, float, str)):
        return v
    return float(v)


# -- writing ----------------------------------------------------------------------------------
def write_restart(path: Path, master: Master, recorder: Recorder, system: FarmSystem) -> Path:
    """Write the co-simulation state now (after a macro step) to ``path`` (atomically).
    Returns the path. Raises SimulationError if an FMU refuses to give its state."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    digests: dict[Path, str] = {}
    t = master.time
    with h5py.File(tmp, "w") as f:
        f.attrs.update({"format": FORMAT, "format_version": FORMAT_VERSION,
                        "helix_cosim_version": __version__, "time_s": t,
                        "step_index": master.step_index, "base_step_s": master.h,
                        "algorithm": master.algorithm,
                        "scenario": system.scenario.name,
                        "scenario_source": str(system.scenario.source)})
        units = f.create_group("units")
        for i, (w, u) in enumerate(zip(system.units, master.units, strict=True)):
            g = units.create_group(w.name)
            g.attrs["identity"] = json.dumps(unit_identity(w, digests), sort_keys=True)
            g.attrs["tracked"] = json.dumps(master.tracked_names[i])
            g.create_dataset("outputs", data=master.outputs[i])
            g.create_dataset("state", data=np.frombuffer(_serialize(u, t), dtype=np.uint8))
        rec = f.create_group("recorder")
        rec.attrs["names"] = json.dumps(recorder.names)
        rec.create_dataset("time", data=recorder.time[:recorder.count])
        rec.create_dataset("data", data=recorder.data[:recorder.count])
    tmp.replace(path)
    return path


def _serialize(unit: Any, t: float) -> bytes:
    """The unit's FMU state as bytes (get, serialise, free)."""
    slave = unit.slave
    try:
        state = slave.getFMUstate()
        try:
            return bytes(slave.serializeFMUstate(state))
        finally:
            slave.freeFMUstate(state)
    except Exception as exc:
        raise SimulationError(t, f"{unit.name}: cannot save its FMU state for the restart "
                                 f"file: {exc}; {unit.last_error()}") from exc


# -- reading and checking ---------------------------------------------------------------------
@dataclass
class SavedUnit:
    identity: dict[str, Any]
    tracked: list[str]
    outputs: np.ndarray
    state: bytes


@dataclass
class Restart:
    """A restart file read into memory."""

    path: Path
    time: float
    step_index: int
    base_step: float
    algorithm: str
    units: dict[str, SavedUnit]
    record_names: list[str]
    record_time: np.ndarray
    record_data: np.ndarray


def read_restart(path: str | Path) -> Restart:
    """Read a restart file; RestartError (naming it) when it is not one."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise RestartError(str(path), "format", f"not a {FORMAT} file")
            version = int(f.attrs.get("format_version", -1))
            if version != FORMAT_VERSION:
                raise RestartError(str(path), "format_version",
                                   f"version {version}; this helix-cosim reads version "
                                   f"{FORMAT_VERSION}")
            units = {name: SavedUnit(json.loads(g.attrs["identity"]),
                                     json.loads(g.attrs["tracked"]), g["outputs"][()],
                                     g["state"][()].tobytes())
                     for name, g in f["units"].items()}
            rec = f["recorder"]
            return Restart(path, float(f.attrs["time_s"]), int(f.attrs["step_index"]),
                           float(f.attrs["base_step_s"]), str(f.attrs["algorithm"]), units,
                           json.loads(rec.attrs["names"]), rec["time"][()], rec["data"][()])
    except RestartError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise RestartError(str(path), "restart file",
                           f"cannot be read ({type(exc).__name__}: {exc})") from None


def _what(role: str, key: str) -> str:
    """What a differing parameter is, in the words of the refusal."""
    if role == "flow":
        if key == "seed":
            return "seed"
        if key in _GRID_KEYS:
            return "grid"
        turbine = contracts.split_flow_signal(key)  # a hub position T<n>_x, T<n>_y
        if key in _LAYOUT_KEYS or (turbine is not None and turbine[1] in ("x", "y")):
            return "layout"
        return "flow parameter"
    return f"{role} parameter"


def _identity_difference(saved: dict[str, Any], now: dict[str, Any]) -> tuple[str, str] | None:
    """(what, detail) of the first difference between two unit identities, None if equal."""
    for key, what in (("model", "FMU"), ("fmu", "FMU"), ("guid", "FMU build"),
                      ("sha256", "FMU build"), ("rate", "time step (communication rate)")):
        if saved.get(key) != now.get(key):
            return what, f"{key} is {saved.get(key)!r} in the restart file, {now.get(key)!r} here"
    for group in ("parameters", "constants"):
        a, b = saved.get(group, {}), now.get(group, {})
        # case-blind order: the hub positions (T1_x) after the grid (nx, dx), as before the
        # flow FMU's turbines were renamed from t0_x: a new grid is named as the grid
        for key in sorted(set(a) | set(b), key=str.lower):
            if a.get(key) != b.get(key):
                what = _what(now["role"], key) if group == "parameters" else "constant input"
                return what, (f"{group[:-1]} {key} is {a.get(key, '(unset)')!r} in the restart "
                              f"file, {b.get(key, '(unset)')!r} here")
    return None


def check_restart(restart: Restart, system: FarmSystem) -> dict[str, bool]:
    """Which units of ``system`` the restart restores (name -> True) and which start fresh
    (False: controllers whose identity differs). Raises RestartError naming the file and
    the first difference that a fork cannot bridge."""
    src = str(restart.path)
    sim = system.scenario.simulation
    if not math.isclose(restart.base_step, sim.base_step, rel_tol=1e-12, abs_tol=0.0):
        raise RestartError(src, "time step", f"base step {restart.base_step:g} s in the "
                           f"restart file, {sim.base_step:g} s in {system.scenario.source}")
    if restart.algorithm != sim.algorithm:
        raise RestartError(src, "master algorithm", f"{restart.algorithm!r} in the restart "
                           f"file, {sim.algorithm!r} here")
    names = [w.name for w in system.units]
    missing = [n for n in restart.units if n not in names]
    added = [n for n in names if n not in restart.units
             and system.unit(n).spec.role != "controller"]
    if missing or added:
        raise RestartError(src, "layout", f"units {', '.join(missing) or '-'} only in the "
                           f"restart file, {', '.join(added) or '-'} only here")
    rates = [w.rate for w in system.units]
    cycle = math.lcm(*rates) if rates else 1
    if restart.step_index % cycle:
        raise RestartError(src, "fork time", f"t = {restart.time:g} s (step "
                           f"{restart.step_index}) is not a step where every unit "
                           f"communicates (every {cycle} base steps)")
    if restart.time >= sim.stop_time - 0.5 * sim.base_step:
        raise RestartError(src, "fork time", f"t = {restart.time:g} s is not before the stop "
                           f"time {sim.stop_time:g} s")
    restored: dict[str, bool] = {}
    digests: dict[Path, str] = {}
    for w in system.units:
        name = w.name
        saved = restart.units.get(name)
        if saved is None:  # a controller the spin-up did not have
            restored[name] = False
            continue
        diff = _identity_difference(saved.identity, unit_identity(w, digests))
        if diff is None:
            restored[name] = True
        elif w.spec.role == "controller" and saved.identity.get("role") == "controller":
            restored[name] = False  # the case's controller replaces the spin-up's
        else:
            what, detail = diff
            raise RestartError(src, f"{what} of unit {name}", detail)
    _check_snapshots(restart, system)
    return restored


def _check_snapshots(restart: Restart, system: FarmSystem) -> None:
    """The flow's plane snapshots go to one file per results folder: a forked run would
    continue a file that is not in its folder, so a flow with snapshots is refused."""
    for w in system.units:
        if w.spec.role == "flow" and float(w.parameters.get("snapshot_interval", 0.0)):
            raise RestartError(str(restart.path), f"unit {w.name} snapshot_interval",
                               "a flow with plane snapshots cannot be forked (its snapshot "
                               "file stays with the spin-up); set snapshot_interval = 0 or "
                               "run without the restart file")


# -- restoring ----------------------------------------------------------------------------------
def restore_master(master: Master, restart: Restart, restored: dict[str, bool],
                   stop_time: float) -> None:
    """Instantiate the master's units at the fork: restore the saved ones, start the others
    (the case's controllers) fresh at t_fork, then prepare the first exchange."""
    t = restart.time
    master.step_index = restart.step_index
    for w, u in zip(master.system.units, master.units, strict=True):
        try:
            u.instantiate(t, stop_time)
        except Exception as exc:
            u.failed = True
            raise SimulationError(t, f"could not instantiate {u.name} ({u.info.path}): "
                                     f"{exc}; {u.last_error()}") from exc
        if restored[w.name]:
            master._call(u, "fmi2SetFMUstate (restart file)", _set_state, u,
                         restart.units[w.name].state)
    fresh = [i for i, w in enumerate(master.system.units) if not restored[w.name]]
    for i, w in enumerate(master.system.units):
        if restored[w.name]:
            master._call(master.units[i], "getReal", master._refresh, i)
            _check_exact(master, i, restart.units[w.name], restart.path)
    if fresh:
        master.initialize(units=fresh)
    for plans in master.plans:  # every input is resent at the first step
        for p in plans:
            p.sent_version = -1
            p.fetched_version = -1


def _set_state(unit: Any, blob: bytes) -> None:
    slave = unit.slave
    state = slave.deSerializeFMUstate(blob)
    try:
        slave.setFMUstate(state)
    finally:
        slave.freeFMUstate(state)


def _check_exact(master: Master, i: int, saved: SavedUnit, path: Path) -> None:
    """The restored unit's outputs are those saved, bit for bit (else the restore is not
    exact and the fork would not continue the spin-up)."""
    for k, name in enumerate(master.tracked_names[i]):
        if name not in saved.tracked:
            continue
        old = saved.outputs[saved.tracked.index(name)]
        new = master.outputs[i][k]
        if old.tobytes() != new.tobytes():
            raise SimulationError(master.time, f"restart file {path}: unit {master.units[i].name} "
                                  f"output {name} is {new!r} after the restore, {old!r} when "
                                  "saved: the FMU state does not restore exactly")


def restore_recorder(recorder: Recorder, restart: Restart) -> None:
    """The samples up to the fork, by signal name (a signal the restart lacks, e.g. a
    diagnostic of the case's controller, is NaN before the fork)."""
    n = len(restart.record_time)
    if n > len(recorder.time):
        raise RestartError(str(restart.path), "recorder", f"{n} samples up to the fork, more "
                           f"than the {len(recorder.time)} of this run")
    recorder.time[:n] = restart.record_time
    column = {name: j for j, name in enumerate(restart.record_names)}
    for j, name in enumerate(recorder.names):
        if name in column:
            recorder.data[:n, j] = restart.record_data[:, column[name]]
    recorder.count = n
