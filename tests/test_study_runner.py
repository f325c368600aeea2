"""The study runner on a tiny grid: resumable, complete run folders, compact records, the
report from the records."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from helix_cosim.study import runner as study_runner
from helix_cosim.study.cases import StudySettings, study_runs
from helix_cosim.study.records import (
    collect_records,
    load_runs,
    read_records,
    recorded,
    write_study_file,
)
from helix_cosim.study.report import analyze_study
from helix_cosim.study.runner import (
    CASE_FILE,
    is_complete,
    run_folder_name,
    run_study,
)
from helix_cosim.study.tables import build_tables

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
    """Every progress line has the runs done and their rate, the running runs, the simulated
    time, its rate and an ETA field (a number once a cost is known; the ETA arithmetic itself
    is tested in test_study_progress.py)."""
    _, messages = study
    lines = [m for m in messages if m.lstrip().startswith("progress:")]
    assert lines, messages
    pattern = re.compile(
        r"progress: [0-2]/2 runs done \([\d.]+ runs/h\), "
        r"running caseII_1T_s1_\S+ \d+ %.*; "
        r"\d+/12 s simulated, [\d.]+ simulated s per wall s; "
        r"ETA (unknown|\d+ min \(\d\d:\d\d\))$"
    )
    for line in lines:
        assert pattern.search(line), line


def test_each_run_folder_is_complete_on_its_own(study: tuple[Path, list]) -> None:
    root, _ = study
    pids = set()  # the Dask workers that started the runs' processes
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
        pids.add(case["worker"]["worker_pid"])
        assert json.loads((folder / "run.json").read_text())["status"] == "completed"
    assert not any((root / "runs" / ".partial").iterdir())
    assert len(pids) == 2 and os.getpid() not in pids  # two local workers, not this process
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


def test_records_carry_what_the_report_needs(study: tuple[Path, list], tmp_path: Path) -> None:
    """Each finished run becomes a small record; the tables from the records equal those
    from the run folders, and the report is written from the records alone."""
    root, _ = study
    records = tmp_path / "records"
    write_study_file(records, TINY, _runs(), note="tiny test grid")
    written = collect_records(root, records, _runs(), log=lambda m: None)
    assert len(written) == 2
    assert collect_records(root, records, _runs(), log=lambda m: None) == []  # once only
    assert recorded(records, _runs()) == {r.run_id for r in _runs()}
    from_folders = sorted(load_runs(root), key=lambda r: r.identity["case"])
    from_records = sorted(read_records(records / "runs"), key=lambda r: r.identity["case"])
    assert [r.identity for r in from_records] == [r.identity for r in from_folders]
    assert build_tables(from_records, ("dic4",)) == build_tables(from_folders, ("dic4",))
    for a, b in zip(from_records, from_folders, strict=True):
        assert set(a.fields) == set(b.fields) >= {"mean_u_hub", "mean_u_x5D", "inflow_uu"}
        for key in a.fields:
            assert np.array_equal(a.fields[key].values, b.fields[key].values), key
    for path in written:
        assert path.stat().st_size + path.with_suffix(".npz").stat().st_size < 200_000
    docs = tmp_path / "docs"
    report = analyze_study(records, docs)
    text = report.read_text()
    assert "| ccw4 |" in text and "tiny test grid" in text
    assert "Two turbines" in text and "Not available" in text  # no 2T runs here
    assert "Study in progress" not in text
    assert (docs / "study" / "single_turbine.csv").is_file()
    assert (docs / "study" / "mean_velocity_change_A4.png").is_file()
    assert "Sum of the runs' wall times" in text


def test_a_record_of_other_settings_is_not_reused(study: tuple[Path, list], tmp_path: Path) -> None:
    root, _ = study
    records = tmp_path / "records"
    collect_records(root, records, _runs(), log=lambda m: None)
    longer = StudySettings(**{**TINY.to_dict(), "averaging": 8.0})
    other = [r for r in study_runs(longer, cases=("ccw4",), sets=("caseII",)) if r.layout == "1T"]
    assert recorded(records, other) == set()
    assert collect_records(root, records, other, log=lambda m: None) == []  # no such run


def test_the_report_of_a_study_in_progress_names_the_missing_runs(
    study: tuple[Path, list], tmp_path: Path
) -> None:
    root, _ = study
    records = tmp_path / "records"
    both_layouts = study_runs(TINY, cases=("ccw4",), sets=("caseII",))
    write_study_file(records, TINY, both_layouts)
    collect_records(root, records, both_layouts, log=lambda m: None)
    stale = tmp_path / "docs" / "study" / "farm_energy.png"  # of an earlier, complete study
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"not this study's")
    text = analyze_study(records, tmp_path / "docs").read_text()
    assert not stale.exists()  # no 2T runs recorded: no farm figure
    assert "Study in progress: 2 of 4 runs recorded" in text
    assert "caseII_2T_s1_ccw4" in text and "caseII_2T_s1_greedy" in text


def test_workers_must_be_positive(fmu_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="workers"):
        run_study(_runs(), tmp_path, fmu_dir, workers=0)
    with pytest.raises(ValueError, match="fmu_dir"):
        run_study(_runs(), tmp_path, tmp_path / "none")
