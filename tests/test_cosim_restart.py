"""Restart files (warm start, issue 14.2): a run forked from a spin-up's restart file continues
it bit for bit; the case's controller takes over at the fork; a restart file of another
layout, seed, grid, FMU build or time step is refused before anything runs."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import bem_scenario

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.restart import FORMAT, RestartError, read_restart
from helix_cosim.cosim.runner import run_system
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.cosim.wiring import build_system
from helix_cosim.study.cases import ROTOR_DIAMETER, WIND_SPEED, RunSpec, StudySettings

TINY = StudySettings(resolution="tiny", spin_up=2.0, averaging=2.4, base_step=0.4,
                     flow_rate=2, record_interval=0.4)
FORK = 2.4  # [s]: a multiple of the flow's 0.8 s exchange


def _les(fmu_dir: Path, case: str = "greedy", stop_time: float = 4.8, seed: int = 1,
         layout: str = "1T", settings: StudySettings = TINY):  # type: ignore[no-untyped-def]
    """The wired system of a tiny-grid study run (turbulent inflow, flow + turbines)."""
    run = RunSpec("caseII", layout, case, seed, 0.25, settings.spin_up, stop_time, 0.0,
                  settings)
    return build_system(scenario_from_dict(run.scenario_dict(fmu_dir), source=run.run_id))


def _series(folder: Path) -> dict[str, np.ndarray]:
    ds = open_timeseries(folder)
    return {"time": ds["time"].values, **{k: ds[k].values for k in ds.data_vars}}


@pytest.fixture(scope="module")
def les_runs(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Unforked greedy to 4.8 s; a greedy spin-up to the fork with its restart file; the
    greedy and the ccw4 case forked from it."""
    root = tmp_path_factory.mktemp("restart")
    run_system(_les(fmu_dir), root / "cold")
    restart = root / "spinup" / "restart.h5"
    run_system(_les(fmu_dir, stop_time=FORK), root / "spinup", save_restart=restart)
    run_system(_les(fmu_dir), root / "forked", restart_from=restart)
    run_system(_les(fmu_dir, case="ccw4"), root / "ccw4", restart_from=restart)
    return {"root": root, "restart": restart, "cold": root / "cold",
            "forked": root / "forked", "ccw4": root / "ccw4"}


def test_a_forked_greedy_run_equals_the_unforked_one_bit_for_bit(les_runs: dict) -> None:
    cold, forked = _series(les_runs["cold"]), _series(les_runs["forked"])
    assert sorted(cold) == sorted(forked)
    assert forked["time"][-1] == pytest.approx(4.8)
    after = cold["time"] > FORK + 1e-9
    assert after.sum() == 6
    for name, values in cold.items():
        assert values.tobytes() == forked[name].tobytes(), name  # every sample, every series
        assert np.isfinite(values[after]).all(), name
    # the flow's time means (accumulated after its 2 s spin-up, across the fork) too
    with h5py.File(les_runs["cold"] / "flow" / "flow_means.nc") as a, \
            h5py.File(les_runs["forked"] / "flow" / "flow_means.nc") as b:
        assert sorted(a) == sorted(b)
        for name in a:
            assert a[name][()].tobytes() == b[name][()].tobytes(), name
    info = json.loads((les_runs["forked"] / "run.json").read_text())
    assert info["restart_from"]["time_s"] == pytest.approx(FORK)
    assert info["restart_from"]["fresh_units"] == []


def test_the_restart_file_is_self_describing(les_runs: dict) -> None:
    restart = read_restart(les_runs["restart"])
    assert restart.time == pytest.approx(FORK) and restart.step_index == 6
    assert sorted(restart.units) == ["T1_controller", "T1_turbine", "flow"]
    flow = restart.units["flow"].identity
    assert flow["role"] == "flow" and flow["parameters"]["seed"] == 1.0
    assert len(flow["sha256"]) == 64 and flow["guid"]
    assert restart.units["flow"].state[:8] == b"HELIXST\x00"
    assert restart.record_time[-1] == pytest.approx(FORK)
    with h5py.File(les_runs["restart"]) as f:
        assert f.attrs["format"] == FORMAT


def test_the_case_controller_takes_over_at_the_fork_with_the_absolute_helix_phase(
        les_runs: dict) -> None:
    greedy, ccw = _series(les_runs["cold"]), _series(les_runs["ccw4"])
    info = json.loads((les_runs["ccw4"] / "run.json").read_text())
    assert info["restart_from"]["fresh_units"] == ["T1_controller"]
    t = ccw["time"]
    before, after = t <= FORK + 1e-9, t > FORK + 1e-9
    for name in ("T1_turbine.generator_power", "flow.T1_rotor_wind_speed",
                 "T1_controller.pitch_tilt"):
        assert ccw[name][before].tobytes() == greedy[name][before].tobytes(), name
    assert np.all(greedy["T1_controller.pitch_tilt"] == 0.0)
    # after the fork: the helix's tilt/yaw pitch at the phase 2 pi f_e t of absolute time;
    # the sample at t holds what the controller computed at its last step, t - H
    tilt, yaw = ccw["T1_controller.pitch_tilt"][after], ccw["T1_controller.pitch_yaw"][after]
    amplitude = np.hypot(tilt, yaw)
    assert amplitude == pytest.approx(math.radians(4.0), rel=1e-9)
    f_e = 0.25 * WIND_SPEED / ROTOR_DIAMETER
    commanded_at = t[after] - TINY.base_step
    phase = np.angle(np.exp(1j * (np.arctan2(tilt, yaw) - 2.0 * math.pi * f_e * commanded_at)))
    assert np.abs(phase).max() < 1e-9
    # the pitch integrator started at the measured pitch: no jump in the collective pitch
    jump = np.abs(np.diff(ccw["T1_controller.pitch_collective"][t >= FORK - 1e-9][:2]))
    assert jump.max() < math.radians(0.5)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_fork_is_exact_for_both_master_algorithms(fmu_dir: Path, tmp_path: Path,
                                                    algorithm: str) -> None:
    def system(stop: float):  # type: ignore[no-untyped-def]
        raw = bem_scenario(fmu_dir, "helix_ccw", stop_time=stop, base_step=0.05,
                           algorithm=algorithm, controller_parameters={"amplitude_deg": 3.0})
        return build_system(scenario_from_dict(raw, source="test"))

    run_system(system(3.0), tmp_path / "cold")
    run_system(system(1.5), tmp_path / "spin", save_restart=tmp_path / "r.h5")
    run_system(system(3.0), tmp_path / "forked", restart_from=tmp_path / "r.h5")
    cold, forked = _series(tmp_path / "cold"), _series(tmp_path / "forked")
    assert len(cold["time"]) == 61
    for name, values in cold.items():
        assert values.tobytes() == forked[name].tobytes(), name


@pytest.mark.parametrize(("change", "what"), [
    ({"seed": 2}, "seed of unit flow"),
    ({"settings": StudySettings(**{**TINY.to_dict(), "resolution": "coarse"})},
     "grid of unit flow"),
    ({"settings": StudySettings(**{**TINY.to_dict(), "base_step": 0.2, "flow_rate": 4})},
     "time step"),
    ({"layout": "2T"}, "layout"),
])
def test_a_restart_file_of_another_run_is_refused_naming_the_file(
        les_runs: dict, fmu_dir: Path, tmp_path: Path, change: dict, what: str) -> None:
    with pytest.raises(RestartError, match=what) as err:
        run_system(_les(fmu_dir, **change), tmp_path / "run", restart_from=les_runs["restart"])
    assert str(les_runs["restart"]) in str(err.value)
    assert not (tmp_path / "run").exists()  # refused before anything was written


def test_a_restart_file_of_another_fmu_build_is_refused(les_runs: dict, fmu_dir: Path,
                                                        tmp_path: Path) -> None:
    other = tmp_path / "other.h5"
    shutil.copyfile(les_runs["restart"], other)
    with h5py.File(other, "a") as f:
        identity = json.loads(f["units/T1_turbine"].attrs["identity"])
        identity["sha256"] = "0" * 64
        f["units/T1_turbine"].attrs["identity"] = json.dumps(identity)
    with pytest.raises(RestartError, match="FMU build of unit T1_turbine: sha256"):
        run_system(_les(fmu_dir), tmp_path / "run", restart_from=other)


def test_a_file_that_is_not_a_restart_file_is_refused(fmu_dir: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5")
    with pytest.raises(RestartError, match="bad.h5: restart file: cannot be read"):
        run_system(_les(fmu_dir), tmp_path / "run", restart_from=bad)
    with pytest.raises(RestartError, match="fork time"):  # a fork at or after the stop time
        read = tmp_path / "late"
        raw = bem_scenario(fmu_dir, stop_time=1.0)
        run_system(build_system(scenario_from_dict(raw, source="t")), read,
                   save_restart=tmp_path / "late.h5")
        run_system(build_system(scenario_from_dict(raw, source="t")), tmp_path / "again",
                   restart_from=tmp_path / "late.h5")


def test_the_run_command_saves_and_forks_from_a_restart_file(
        fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from helix_cosim import cli
    from helix_cosim.cosim.runner import RESTART_FILE

    scenario = Path(cli.__file__).parent / "scenarios" / "bem_greedy.toml"
    common = [str(scenario), "--fmu-dir", str(fmu_dir), "--no-plot", "--no-progress"]
    assert cli.main(["run", *common, "--stop-time", "1.0", "--save-restart",
                     "-o", str(tmp_path / "spin")]) == 0
    (restart,) = (tmp_path / "spin").glob(f"*/{RESTART_FILE}")
    assert cli.main(["run", *common, "--stop-time", "2.0", "--restart-from", str(restart),
                     "-o", str(tmp_path / "fork")]) == 0
    (run_json,) = (tmp_path / "fork").glob("*/run.json")
    assert json.loads(run_json.read_text())["restart_from"]["time_s"] == pytest.approx(1.0)
    capsys.readouterr()
    assert cli.main(["run", *common, "--stop-time", "2.0", "--base-step", "0.1",
                     "--restart-from", str(restart), "-o", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert str(restart) in err and "time step" in err
    assert not list((tmp_path / "bad").glob("*/run.json"))


def test_a_restart_file_that_cannot_be_written_fails_the_run(fmu_dir: Path,
                                                             tmp_path: Path) -> None:
    """The restart file is written at the end of a completed run, before the recorder and
    run.json take their status: a file that cannot be written fails the run, and the results
    folder says so."""
    from helix_cosim.cosim.errors import ResultsWriteError

    raw = bem_scenario(fmu_dir, stop_time=1.0)
    with pytest.raises(ResultsWriteError, match="cannot write the results"):
        run_system(build_system(scenario_from_dict(raw, source="t")), tmp_path / "run",
                   save_restart=tmp_path / "no such folder" / "r.h5")
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["status"] == "failed" and "cannot write the results" in info["error"]
    assert info["simulated_time_s"] == pytest.approx(1.0)
    assert open_timeseries(tmp_path / "run").attrs["status"] == "failed"
    assert not (tmp_path / "run" / "summary.json").exists()


@pytest.mark.parametrize(("key", "what"), [("T1_x", "layout"), ("T12_y", "layout"),
                                           ("hub_height", "layout"), ("nx", "grid"),
                                           ("seed", "seed"), ("T1_rotor_wind_speed",
                                                              "flow parameter")])
def test_a_differing_flow_parameter_is_named_by_what_it_is(key: str, what: str) -> None:
    """The flow FMU's hub positions (``T<n>_x``, ``T<n>_y``) are the layout."""
    from helix_cosim.cosim.restart import _what

    assert _what("flow", key) == what
