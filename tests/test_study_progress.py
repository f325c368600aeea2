"""The study's progress line: ETA over runs of unequal cost, and the run.json it reads."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from conftest import bem_scenario

from helix_cosim.cosim import runner as cosim_runner
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.study.progress import RunProgress, StudyProgress

# two dear runs (cost 4 wall s per simulated s once measured) and two cheap ones (cost 1)
STOP = {"a_2T": 100.0, "b_2T": 100.0, "c_1T": 100.0, "d_1T": 100.0}
KINDS = {"a_2T": "2T", "b_2T": "2T", "c_1T": "1T", "d_1T": "1T"}


def test_no_estimate_before_anything_ran() -> None:
    p = StudyProgress(STOP, KINDS, n_workers=1)
    assert p.eta_seconds({}) is None
    assert "ETA unknown" in p.line({})
    assert "0/4 runs done" in p.line({})


def test_running_runs_give_the_first_estimate() -> None:
    p = StudyProgress(STOP, KINDS, n_workers=1)
    running = {"a_2T": RunProgress(elapsed=100.0, simulated=25.0)}  # 4 s per simulated s
    # a_2T has 75 s to go, the other three (one kind unseen: the dearest cost) 100 s each
    assert p.eta_seconds(running) == pytest.approx(4.0 * (75 + 100 + 100 + 100))


def test_each_kind_uses_its_own_cost_and_workers_share_the_rest() -> None:
    p = StudyProgress(STOP, KINDS, n_workers=2)
    p.finish("a_2T", 400.0, completed=True)
    p.finish("c_1T", 100.0, completed=True)
    running = {"b_2T": RunProgress(elapsed=200.0, simulated=50.0)}
    # b_2T: 50 s left at 4; d_1T: 100 s at 1; two workers
    assert p.eta_seconds(running) == pytest.approx((4.0 * 50 + 1.0 * 100) / 2)
    line = p.line(running)
    assert "2/4 runs done" in line and "b_2T 50 %" in line
    assert "250/400 s simulated" in line
    # the last run alone cannot use two workers
    p.finish("b_2T", 400.0, completed=True)
    assert p.eta_seconds({"d_1T": RunProgress(10.0, 10.0)}) == pytest.approx(90.0)


def test_a_failed_run_teaches_no_cost() -> None:
    p = StudyProgress(STOP, KINDS, n_workers=1)
    p.finish("a_2T", 1.0, completed=False)  # died at once: not a cost of 0.01 s per s
    assert p.eta_seconds({}) is None


def test_the_line_gives_the_rate_of_runs() -> None:
    """Runs per wall hour since the invocation started: two runs in half an hour is 4/h."""
    import time

    p = StudyProgress(STOP, KINDS, n_workers=2, started=time.perf_counter() - 1800.0)
    assert "0/4 runs done (0.0 runs/h)" in p.line({})
    p.finish("a_2T", 900.0, completed=True)
    p.finish("c_1T", 100.0, completed=False)  # a failed run ended too
    assert p.runs_per_hour() == pytest.approx(4.0, rel=1e-3)
    assert "2/4 runs done (4.0 runs/h)" in p.line({})


def test_a_running_simulation_refreshes_its_run_json(
    fmu_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The study reads run.json of running runs; it must say how far they got."""
    seen: list[dict] = []
    real_replace = os.replace

    def spy(src: str | Path, dst: str | Path) -> None:
        if Path(dst).name == "run.json":
            seen.append(json.loads(Path(src).read_text()))
        real_replace(src, dst)

    monkeypatch.setattr(cosim_runner, "RUN_JSON_REFRESH_S", 0.0)
    monkeypatch.setattr(cosim_runner.os, "replace", spy)
    raw = bem_scenario(fmu_dir, stop_time=2.0, base_step=0.1, name="refresh")
    run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    running = [s for s in seen if s["status"] == "running"]
    times = [s.get("simulated_time_s", 0.0) for s in running]
    assert len(running) > 5 and times == sorted(times) and 0.0 < times[-1] <= 2.0
    assert all(s["wall_time_s"] >= 0.0 for s in running if "wall_time_s" in s)
    assert seen[-1]["status"] == "completed" and seen[-1]["simulated_time_s"] == pytest.approx(2.0)
