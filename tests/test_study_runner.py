"""The study runner on a tiny grid: resumable, complete run folders, report from the runs."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from helix_cosim.study import runner as study_runner
from helix_cosim.study.cases import StudySettings, study_runs
from helix_cosim.study.report import analyze_study
from helix_cosim.study.runner import (
    CASE_FILE,
    is_complete,
    run_folder_name,
    run_study,
)

TINY = StudySettings(
    resolution="tiny", spin_up=2.0, averaging=4.0, base_step=0.4, flow_rate=2, record_interval=0.4
)


def _runs() -> list:
    return [r for r in study_runs(TINY, cases=("ccw4",), sets=("caseII",)) if r.layout == "1T"]


def _folder(root: Path, run) -> Path:  # type: ignore[no-untyped-def]
    """The run's folder in the module's study (freeze_code=False): named by its identity,
    which includes the digest of the FMUs the study froze."""
    (frozen,) = root.glob("fmus_*")
    return root / "runs" / run_folder_name(run, frozen.name[len("fmus_") :] + "-live")


@pytest.fixture(scope="module")
def study(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    root = tmp_path_factory.mktemp("study")
    tmp = tmp_path_factory.mktemp("tmpdir")  # the run processes' TMPDIR unless the study sets one
    messages: list[str] = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(study_runner, "PROGRESS_SECONDS", 0.0)  # a progress line every poll
        mp.setenv("TMPDIR", str(tmp))
        outcomes = run_study(
            _runs(), root, fmu_dir, workers=2, freeze_code=False, log=messages.append
        )
    assert sorted(o.status for o in outcomes) == ["completed", "completed"], messages
    messages.append(f"left in TMPDIR: {sorted(p.name for p in tmp.iterdir())}")
    return root, messages


def test_the_run_processes_leave_no_temporary_folders(study: tuple[Path, list]) -> None:
    """Each run's FMUs unpack into helix_fmu_* folders; the run processes remove them
    (their os._exit skipped the atexit cleanup, 3-4 folders of 2.5 MB per run)."""
    root, messages = study
    assert messages[-1] == "left in TMPDIR: []"
    assert not any((root / "runs" / ".tmp").glob("*/*"))


def test_the_study_logs_progress_lines(study: tuple[Path, list]) -> None:
    """Every progress line has the runs done, the running runs, the simulated time, the rate
    and an ETA field (a number once a cost is known; the ETA arithmetic itself is tested in
    test_study_progress.py)."""
    _, messages = study
    lines = [m for m in messages if m.lstrip().startswith("progress:")]
    assert lines, messages
    pattern = re.compile(
        r"progress: [0-2]/2 runs done, running caseII_1T_s1_\S+ \d+ %.*; "
        r"\d+/12 s simulated, [\d.]+ simulated s per wall s; "
        r"ETA (unknown|\d+ min \(\d\d:\d\d\))$"
    )
    for line in lines:
        assert pattern.search(line), line


def test_each_run_folder_is_complete_on_its_own(study: tuple[Path, list]) -> None:
    root, _ = study
    for run in _runs():
        folder = _folder(root, run)
        for name in (
            "timeseries.nc",
            "run.json",
            "summary.json",
            CASE_FILE,
            "SystemStructure.ssd",
            "flow/flow_means.nc",
        ):
            assert (folder / name).is_file(), name
        case = json.loads((folder / CASE_FILE).read_text())
        assert case["identity"]["case"] == run.case
        assert json.loads((folder / "run.json").read_text())["status"] == "completed"
    assert not any((root / "runs" / ".partial").iterdir())
    # the runs used a frozen copy of the FMUs, which carries the flow FMU's package
    frozen = [p for p in root.iterdir() if p.name.startswith("fmus_")]
    assert len(frozen) == 1 and any(frozen[0].glob("*.fmu"))
    assert (frozen[0] / "code" / "helix_cosim" / "cosim" / "runner.py").is_file()
    scenario = json.loads((_folder(root, _runs()[0]) / "scenario.json").read_text())
    assert Path(scenario["simulation"]["fmu_dir"]) == frozen[0]


def test_finished_runs_are_not_recomputed_and_interrupted_ones_are(
    study: tuple[Path, list], fmu_dir: Path
) -> None:
    root, _ = study
    greedy, ccw = sorted(_runs(), key=lambda r: r.case != "greedy")
    g_nc = _folder(root, greedy) / "timeseries.nc"
    mtime = g_nc.stat().st_mtime_ns
    # an interrupted run: its folder never got renamed, a partial one lies around
    ccw_folder = _folder(root, ccw)
    partial = root / "runs" / ".partial" / ccw_folder.name
    shutil.move(ccw_folder, partial)
    (partial / "run.json").write_text('{"status": "running"}')
    messages: list[str] = []
    outcomes = {
        o.run_id: o.status
        for o in run_study(
            _runs(), root, fmu_dir, workers=2, freeze_code=False, log=messages.append
        )
    }
    assert outcomes == {greedy.run_id: "skipped", ccw.run_id: "completed"}
    assert "1 already complete, 1 to simulate" in messages[0]
    assert f"  reuse   {_folder(root, greedy).name}" in messages
    assert f"  compute {ccw_folder.name} (not run yet)" in messages
    assert g_nc.stat().st_mtime_ns == mtime
    assert not partial.exists()
    study_file = json.loads((root / "study.json").read_text())
    assert len(study_file["invocations"]) == 2
    assert study_file["invocations"][1]["simulated"] == [ccw.run_id]


def test_a_run_with_another_identity_is_recomputed(study: tuple[Path, list]) -> None:
    root, _ = study
    run = _runs()[0]
    folder = _folder(root, run)
    case = json.loads((folder / CASE_FILE).read_text())
    assert is_complete(folder, case["hash"])
    assert not is_complete(folder, "0" * 16)


def test_report_from_the_runs(study: tuple[Path, list], tmp_path: Path) -> None:
    root, _ = study
    report = analyze_study(root, tmp_path, note="tiny test grid")
    text = report.read_text()
    assert "| ccw4 |" in text and "tiny test grid" in text
    assert "Two turbines" in text and "Not available" in text  # no 2T runs here
    assert (tmp_path / "study" / "single_turbine.csv").is_file()
    assert (tmp_path / "study" / "mean_velocity_change_A4.png").is_file()
    assert "Sum of the runs' wall times" in text


def test_workers_must_be_positive(fmu_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="workers"):
        run_study(_runs(), tmp_path, fmu_dir, workers=0)
    with pytest.raises(ValueError, match="fmu_dir"):
        run_study(_runs(), tmp_path, tmp_path / "none")
