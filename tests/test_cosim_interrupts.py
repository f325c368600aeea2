"""Signals and faults during a run: SIGINT/SIGTERM end as "interrupted" with the time reached
and exit 130/143, a killed run reads as "stale" from its heartbeat, an unwritable results
folder is reported in one line."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import bem_scenario

from helix_cosim import cli
from helix_cosim.cosim import runner as cosim_runner
from helix_cosim.cosim.recorder import Recorder, open_timeseries
from helix_cosim.cosim.runner import STALE_AFTER_S, run_scenario, run_state, staging_folder
from helix_cosim.cosim.scenario import scenario_from_dict

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "orchestrator" / "scenarios" / "bem_greedy.toml"
STOP = 600.0  # about 30 s of wall time: long enough to be signalled mid-run


def _start_cli_run(fmu_dir: Path, out: Path) -> subprocess.Popen:
    """``helix-cosim run`` of the shipped BEM scenario in its own process."""
    cmd = [sys.executable, "-m", "helix_cosim.cli", "run", str(SCENARIO), "-o", str(out),
           "--fmu-dir", str(fmu_dir), "--stop-time", f"{STOP:g}", "--no-plot", "--no-progress"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_until_stepping(proc: subprocess.Popen, folder: Path, timeout: float = 60.0) -> None:
    """Wait until the run's run.json reports simulated time (its heartbeat, every 5 s, does
    once the run steps)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        assert proc.poll() is None, proc.communicate()
        try:
            if json.loads((folder / "run.json").read_text()).get("simulated_time_s", 0) > 0:
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the run never reported simulated time")


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_run_as_interrupted_with_the_time_reached(
    fmu_dir: Path, tmp_path: Path, signum: int, code: int
) -> None:
    proc = _start_cli_run(fmu_dir, tmp_path)
    _wait_until_stepping(proc, staging_folder(tmp_path, "bem_greedy"))
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    folder = tmp_path / "bem_greedy"
    info = json.loads((folder / "run.json").read_text())
    assert info["status"] == "interrupted", info
    assert signal.Signals(signum).name in info["error"]
    reached = info["simulated_time_s"]
    assert 0.0 < reached < STOP
    assert f"t = {reached:.6g} s" in info["error"]
    ds = open_timeseries(folder)
    assert ds.attrs["status"] == "interrupted"
    assert reached - 0.1 - 1e-9 <= ds["time"].values[-1] <= reached  # nothing lost
    assert np.all(np.isfinite(ds["T1_turbine.rotor_speed"].values))
    assert (folder / "summary.json").is_file()
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err


def test_a_killed_run_reads_as_stale(fmu_dir: Path, tmp_path: Path) -> None:
    proc = _start_cli_run(fmu_dir, tmp_path)
    staging = staging_folder(tmp_path, "bem_greedy")
    _wait_until_stepping(proc, staging)
    assert run_state(staging) == "running"
    proc.kill()
    proc.communicate(timeout=30)
    info = json.loads((staging / "run.json").read_text())
    assert info["status"] == "running" and info["pid"] == proc.pid
    assert run_state(staging) == "stale"


def test_an_old_heartbeat_is_stale_even_with_a_live_pid(tmp_path: Path) -> None:
    """A writer on another host (or a reused pid) is judged by the heartbeat's age."""
    now = time.time()
    info = {"status": "running", "pid": os.getpid(), "host": socket.gethostname(),
            "heartbeat": now}
    (tmp_path / "run.json").write_text(json.dumps(info))
    assert run_state(tmp_path, now=now + 1.0) == "running"
    assert run_state(tmp_path, now=now + STALE_AFTER_S + 1.0) == "stale"
    (tmp_path / "run.json").write_text(json.dumps({**info, "status": "completed"}))
    assert run_state(tmp_path, now=now + 1e6) == "completed"


def test_the_heartbeat_is_rewritten_while_the_run_goes_on(
    fmu_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    beats: list[float] = []
    real_replace = os.replace

    def spy(src: str | Path, dst: str | Path) -> None:
        if Path(dst).name == "run.json":
            info = json.loads(Path(src).read_text())
            if info["status"] == "running":
                beats.append(info["heartbeat"])
        real_replace(src, dst)

    monkeypatch.setattr(cosim_runner, "HEARTBEAT_S", 0.02)
    monkeypatch.setattr(cosim_runner, "RUN_JSON_REFRESH_S", 1e9)  # only the heartbeat writes
    monkeypatch.setattr(cosim_runner.os, "replace", spy)
    raw = bem_scenario(fmu_dir, stop_time=40.0, name="beat")
    run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    assert len(beats) >= 5 and beats == sorted(beats)


def test_an_unwritable_results_folder_is_reported_in_one_line(
    fmu_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """At t = 5 s the folder stops taking files (a directory where each file's temporary
    copy goes: works for root, who ignores permissions)."""
    real_record = Recorder.record

    def record(self: Recorder, t: float, values: np.ndarray) -> None:
        if t < 5.0:
            self.flush_seconds = 0.0  # every sample on disk before the fault
        elif not (self.path.parent / "timeseries.nc.tmp").is_dir():
            for name in ("timeseries.nc.tmp", "run.json.tmp", "summary.json"):
                (self.path.parent / name).mkdir()
        real_record(self, t, values)

    monkeypatch.setattr(Recorder, "record", record)
    code = cli.main(["run", str(SCENARIO), "-o", str(tmp_path), "--fmu-dir", str(fmu_dir),
                     "--stop-time", "20", "--no-plot", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1
    assert len(err.strip().splitlines()) == 1, err
    assert "cannot write the results into" in err and "bem_greedy" in err
    assert "up to t = 4.9 s" in err
    ds = open_timeseries(tmp_path / "bem_greedy")  # what was written before is kept
    assert ds["time"].values[-1] == pytest.approx(4.9)
