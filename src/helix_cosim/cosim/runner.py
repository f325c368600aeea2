"""Run a scenario end to end: validate, wire, export SSP, simulate, record, summarise.

``run_scenario`` is what both ``orchestrator/run.py`` and ``helix-cosim run`` call. Results go
to ``<output_dir>/<scenario name>/``:

* ``timeseries.nc`` - every connected signal and every requested output, with units;
* ``run.json`` - status ("running", "completed", "failed"), error message, package version,
  FMU paths and GUIDs, wall time per unit, the resolved scenario; while running it is
  rewritten every ``RUN_JSON_REFRESH_S`` with the simulated and wall time so far (the
  study scheduler reads it for its ETA);
* ``summary.json`` - per turbine mean power, thrust and their variance, pitch activity;
* ``SystemStructure.ssd`` - the wired system as SSP;
* ``scenario.toml`` - a copy of the input file.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from helix_cosim import __version__
from helix_cosim.cosim.errors import SimulationError
from helix_cosim.cosim.master import Master
from helix_cosim.cosim.recorder import Recorder
from helix_cosim.cosim.scenario import Scenario, load_scenario
from helix_cosim.cosim.ssp import write_ssd
from helix_cosim.cosim.wiring import System, build_system
from helix_cosim.fmi.flow_base import FLOW_OUTPUT_ENV

#: how often a running simulation rewrites run.json with its progress [s of wall time]
RUN_JSON_REFRESH_S = 20.0


@dataclass
class RunResult:
    scenario: Scenario
    folder: Path
    status: str
    wall_time: float
    summary: dict[str, Any]
    unit_wall_time: dict[str, float]


def _jsonable(x: Any) -> Any:
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def summarize(ds: Any, scenario: Scenario, t_start: float = 0.0) -> dict[str, Any]:
    """Per-turbine statistics over t >= t_start (SI units)."""
    out: dict[str, Any] = {}
    t = ds["time"].values
    sel = t >= t_start
    for tb in scenario.turbines:
        stats: dict[str, float] = {}
        for var in ("generator_power", "aero_power", "thrust", "rotor_speed"):
            name = f"{tb.name}_turbine.{var}"
            if name in ds:
                x = ds[name].values[sel]
                stats[f"mean_{var}"] = float(np.mean(x))
                stats[f"var_{var}"] = float(np.var(x))
        rates = [f"{tb.name}_turbine.blade_pitch_rate_{b}" for b in (1, 2, 3)]
        if all(r in ds for r in rates):
            pr = np.concatenate([ds[r].values[sel] for r in rates])
            stats["mean_abs_pitch_rate"] = float(np.mean(np.abs(pr)))
            stats["var_pitch_rate"] = float(np.var(pr))
        out[tb.name] = stats
    return out


def _progress(total_steps: int, enabled: bool, desc: str):  # type: ignore[no-untyped-def]
    if not enabled:
        return None
    import sys

    from tqdm import tqdm

    interactive = sys.stderr.isatty()
    return tqdm(total=total_steps, desc=desc, unit="step", smoothing=0.05,
                mininterval=0.5 if interactive else 15.0,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}, "
                           "{rate_fmt}{postfix}]")


def run_system(system: System, folder: Path, progress: bool | None = None) -> RunResult:
    """Simulate a wired system into ``folder``."""
    scenario = system.scenario
    sim = scenario.simulation
    folder.mkdir(parents=True, exist_ok=True)
    if Path(scenario.source).is_file():
        shutil.copyfile(scenario.source, folder / "scenario.toml")
    write_ssd(system, folder)
    # The flow unit writes its fields into <results>/flow. The folder travels through an
    # environment variable, not the FMU's string parameter: fmi2SetString on a pythonfmu 0.7
    # FMU corrupted the heap here (an abort at interpreter exit), see docs/cosim.md.
    os.environ[FLOW_OUTPUT_ENV] = str((folder / "flow").resolve())

    n_steps = int(round(sim.stop_time / sim.base_step))
    rec_every = int(round(sim.record_interval / sim.base_step))
    master = Master(system)
    units = {f"{u}.{v}": system.unit(u).info.variables[v].unit for u, v in system.record}
    desc = {f"{u}.{v}": system.unit(u).info.variables[v].description for u, v in system.record}
    recorder = Recorder(system.record, units, desc, n_steps // rec_every + 1,
                        folder / "timeseries.nc")
    pick = []
    for u, v in system.record:
        i = [w.spec.name for w in system.units].index(u)
        pick.append((i, master.tracked_names[i].index(v)))

    run_info: dict[str, Any] = {
        "helix_cosim_version": __version__,
        "scenario": scenario.name,
        "scenario_source": scenario.source,
        "algorithm": sim.algorithm,
        "base_step_s": sim.base_step,
        "stop_time_s": sim.stop_time,
        "record_interval_s": sim.record_interval,
        "units": {w.spec.name: {"fmu": str(w.info.path), "guid": w.info.guid,
                                "model": w.info.model_name, "rate": w.spec.rate,
                                "parameters": w.spec.parameters, "constant_inputs": w.constants}
                  for w in system.units},
        "status": "running",
    }
    recorder.attrs.update({"title": f"helix-cosim results: {scenario.name}",
                           "helix_cosim_version": __version__,
                           "scenario": json.dumps(_jsonable(scenario.raw)),
                           "fmu_guids": json.dumps({w.spec.name: w.info.guid
                                                    for w in system.units}),
                           "status": "running"})

    def write_run_json() -> None:  # atomic: other processes read it while the run goes on
        tmp = folder / "run.json.tmp"
        tmp.write_text(json.dumps(_jsonable(run_info), indent=2))
        os.replace(tmp, folder / "run.json")

    write_run_json()
    wall0 = _time.perf_counter()
    bar = _progress(n_steps, sim.progress if progress is None else progress, scenario.name)
    status, error = "failed", None
    try:
        master.instantiate(sim.stop_time)
        master.initialize()

        def sample() -> None:
            recorder.record(master.time, np.array([master.outputs[i][k] for i, k in pick]))

        sample()
        next_refresh = _time.perf_counter() + RUN_JSON_REFRESH_S
        for n in range(n_steps):
            master.step()
            if (n + 1) % rec_every == 0:
                sample()
                if _time.perf_counter() > next_refresh:
                    run_info["simulated_time_s"] = master.time
                    run_info["wall_time_s"] = _time.perf_counter() - wall0
                    write_run_json()
                    next_refresh = _time.perf_counter() + RUN_JSON_REFRESH_S
            if bar is not None and (n % 20 == 19 or n == n_steps - 1):
                bar.update(n + 1 - bar.n)
                bar.set_postfix_str(f"t={master.time:.0f}s", refresh=False)
        status = "completed"
    except SimulationError as exc:
        error = str(exc)
        raise
    except KeyboardInterrupt:
        error = f"interrupted by the user at t = {master.time:.6g} s"
        status = "interrupted"
        raise
    except Exception as exc:
        error = f"at t = {master.time:.6g} s: {type(exc).__name__}: {exc}"
        raise SimulationError(master.time, f"{type(exc).__name__}: {exc}") from exc
    finally:
        if bar is not None:
            bar.close()
        wall = _time.perf_counter() - wall0
        unit_wall = {u.name: float(w) for u, w in zip(master.units, master.wall_time, strict=False)}
        run_info.update({"status": status, "error": error, "wall_time_s": wall,
                         "simulated_time_s": master.time,
                         "real_time_factor": master.time / wall if wall > 0 else math.inf,
                         "unit_wall_time_s": unit_wall})
        recorder.attrs["status"] = status
        if error:
            recorder.attrs["error"] = error
        recorder.flush()
        summary = summarize(recorder.to_dataset(), scenario)
        (folder / "summary.json").write_text(json.dumps(summary, indent=2))
        write_run_json()
        master.free()
    return RunResult(scenario, folder, status, wall, summary, unit_wall)


def run_scenario(scenario: Scenario | str | Path, output_dir: str | Path | None = None,
                 overrides: dict[str, Any] | None = None,
                 progress: bool | None = None) -> RunResult:
    """Load (if a path), validate and run a scenario. Raises ScenarioError before running
    for bad input, SimulationError (after writing the partial results) for a failed run."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides=overrides)
    system = build_system(scenario)
    base = Path(output_dir) if output_dir is not None else scenario.simulation.output_dir
    return run_system(system, base / scenario.name, progress=progress)
