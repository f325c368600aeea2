"""The study's warm start (issue 14.2) on a tiny grid: one greedy spin-up per seed and layout,
every case forks from it, the forked greedy run equals the cold one bit for bit, the wall time
saved is reported; the warm start is part of a run's identity only when enabled. The spin-ups
and runs are Dask tasks (study/runner.py): a fork waits for its spin-up's task, and a spin-up
that fails fails its forks only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.study import warm_start
from helix_cosim.study.cases import RunSpec, StudySettings, study_runs
from helix_cosim.study.run_task import execute_run
from helix_cosim.study.runner import STUDY_FILE, run_folder_name, run_study

REPO = Path(__file__).resolve().parents[1]
TINY = StudySettings(resolution="tiny", spin_up=2.0, averaging=2.4, base_step=0.4,
                     flow_rate=2, record_interval=0.4)


def _runs(warm: bool) -> list:
    return [r for r in study_runs(TINY, cases=("ccw4",), sets=("caseII",), warm_start=warm)
            if r.layout == "1T"]


def _failing_fork() -> RunSpec:
    """A warm-started row of three on the tiny grid (2.4 km): T3 at 13 D lies in the outlet
    fringe, which the flow unit refuses when its spin-up's process sets it up."""
    return RunSpec("caseII", "row3", "greedy", 1, 0.25, TINY.spin_up,
                   TINY.spin_up + TINY.averaging, 0.0, TINY, warm_start=True)


@pytest.fixture(scope="module")
def study(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("warm")
    messages: list[str] = []
    cold = [r for r in _runs(False) if r.case == "greedy"]
    warm = _runs(True)
    outcomes = run_study(cold + warm + [_failing_fork()], root, fmu_dir, workers=2,
                         freeze_code=False, log=messages.append)
    status = {(o.run_id, o.folder): o.status for o in outcomes}
    assert sorted(status.values()) == ["completed"] * 3 + ["failed"], messages
    (frozen,) = root.glob("fmus_*")
    digest = frozen.name[len("fmus_"):] + "-live"
    return {"root": root, "messages": messages, "cold": cold, "warm": warm, "digest": digest,
            "outcomes": outcomes}


def _folder(study: dict, run) -> Path:  # type: ignore[no-untyped-def]
    return study["root"] / "runs" / run_folder_name(run, study["digest"])


def test_one_spin_up_per_seed_and_layout_serves_every_case(study: dict) -> None:
    spin_ups = sorted(p.name for p in (study["root"] / warm_start.SPINUP_DIR).iterdir()
                      if not p.name.startswith("."))
    assert len(spin_ups) == 1 and spin_ups[0].startswith("caseII_1T_s1-")
    spin = study["root"] / warm_start.SPINUP_DIR / spin_ups[0]
    assert (spin / warm_start.RESTART_FILE).is_file()
    assert json.loads((spin / "run.json").read_text())["stop_time_s"] == pytest.approx(1.6)
    for run in study["warm"]:
        info = json.loads((_folder(study, run) / "run.json").read_text())
        assert info["restart_from"]["file"] == str(spin / warm_start.RESTART_FILE)
        assert info["restart_from"]["time_s"] == pytest.approx(run.fork_time) == 1.6
        expected = [] if run.case == "greedy" else ["T1_controller"]
        assert info["restart_from"]["fresh_units"] == expected
    assert any("compute spin-up caseII_1T_s1-" in m for m in study["messages"])


def test_a_failed_spin_up_fails_its_forks_only(study: dict) -> None:
    """The row-of-three spin-up fails in its task: its fork fails with the spin-up's error
    (it never started: no folder of its own) and the other spin-up's runs completed."""
    (failed,) = [o for o in study["outcomes"] if o.status == "failed"]
    assert failed.run_id == "caseII_row3_s1_greedy"
    assert "SpinUpFailed" in (failed.error or "") and "fringe" in failed.error, failed.error
    name = warm_start.spin_up_name(_failing_fork(), study["digest"])
    assert not (study["root"] / warm_start.SPINUP_DIR / name).exists()
    log = study["root"] / warm_start.SPINUP_DIR / ".partial" / name / "worker.log"
    assert "fringe" in log.read_text()
    assert not (study["root"] / "runs" / ".failed" / failed.folder).exists()
    entry = json.loads((study["root"] / STUDY_FILE).read_text())["invocations"][-1]
    assert list(entry["warm_start"]["spin_ups_failed"]) == [name]
    assert entry["failed"] == ["caseII_row3_s1_greedy"]
    assert any(f"spin-up {name}: failed" in m for m in study["messages"])


def test_unknown_run_options_are_refused_before_anything_runs(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"unknown run options \['restart'\]; allowed"):
        execute_run(str(tmp_path), "x", {}, str(tmp_path), options={"restart": "a.h5"})
    assert not (tmp_path / "runs").exists()


def test_the_forked_greedy_study_run_equals_the_cold_one_bit_for_bit(study: dict) -> None:
    (cold,) = study["cold"]
    (warm,) = [r for r in study["warm"] if r.case == "greedy"]
    a, b = open_timeseries(_folder(study, cold)), open_timeseries(_folder(study, warm))
    assert sorted(a.data_vars) == sorted(b.data_vars)
    assert a["time"].values.tobytes() == b["time"].values.tobytes()
    for name in a.data_vars:
        assert a[name].values.tobytes() == b[name].values.tobytes(), name


def test_the_wall_time_saved_is_reported(study: dict) -> None:
    entry = json.loads((study["root"] / STUDY_FILE).read_text())["invocations"][-1]
    saved = entry["warm_start"]
    assert saved["forked_runs"] == 2 and len(saved["spin_ups_simulated"]) == 1
    (spin_wall,) = saved["spin_ups"].values()
    assert spin_wall > 0.0
    assert saved["spin_up_wall_saved_s"] == pytest.approx(2 * spin_wall)
    restores = [json.loads((_folder(study, r) / "run.json").read_text())["restart_from"]
                ["restore_wall_s"] for r in study["warm"]]
    assert all(0.0 < w < spin_wall for w in restores)
    assert saved["restore_wall_s"] == pytest.approx(sum(restores))
    assert saved["wall_time_saved_s"] == pytest.approx(spin_wall - sum(restores))
    assert any("warm start: 2 run(s) forked from 1 spin-up(s)" in m for m in study["messages"])


def test_a_second_invocation_reuses_the_spin_up(study: dict, fmu_dir: Path) -> None:
    messages: list[str] = []
    sweep = [r for r in study_runs(TINY, cases=("ccw4",), sets=("sweep",), warm_start=True)
             if r.strouhal == 0.15]  # another Strouhal number: same inflow, same spin-up
    outcomes = run_study(sweep, study["root"], fmu_dir, workers=1, freeze_code=False,
                         log=messages.append)
    assert [o.status for o in outcomes] == ["completed"], messages
    assert any("reuse   spin-up caseII_1T_s1-" in m for m in messages)
    saved = json.loads((study["root"] / STUDY_FILE).read_text())["invocations"][-1]["warm_start"]
    assert saved["spin_ups_simulated"] == [] and saved["wall_time_saved_s"] > 0.0


def test_the_warm_start_enters_the_identity_only_when_enabled() -> None:
    cold, warm = _runs(False), _runs(True)
    for a, b in zip(cold, warm, strict=True):
        assert a.run_id == b.run_id and a.scenario_identity() == b.scenario_identity()
        assert "warm_start" not in a.identity() and a.config_hash() != b.config_hash()
        assert b.identity()["warm_start"] == {"fork_time": 1.6, "spin_up_case": "greedy"}
    # Case I (plane snapshots) stays cold
    case1 = study_runs(TINY, sets=("caseI",), warm_start=True)
    assert case1 and not any(r.warm_start for r in case1)


def test_the_committed_records_keep_their_hashes() -> None:
    """The records in docs/study/records were made cold: their runs hash as before, so a
    study without --warm-start finds them and resumes."""
    records = REPO / "docs" / "study" / "records"
    checked = 0
    for folder in sorted(p for p in records.iterdir() if p.is_dir()):
        study_file = json.loads((folder / "study.json").read_text())
        settings = StudySettings.from_dict(study_file["settings"])
        runs = {r.run_id: r for r in study_runs(settings)}
        for path in sorted((folder / "runs").glob("*.json")):
            record = json.loads(path.read_text())
            run = runs[record["run_id"]]
            assert run.config_hash() == record["config_hash"], path.name
            assert warm_start.spin_up_run(run).warm_start is False
            checked += 1
    assert checked >= 30


def test_a_spin_up_shorter_than_one_exchange_is_refused() -> None:
    settings = StudySettings(**{**TINY.to_dict(), "spin_up": 0.4})
    (run,) = [r for r in study_runs(settings, cases=("greedy",), sets=("caseII",),
                                    warm_start=True) if r.layout == "1T"]
    with pytest.raises(ValueError, match="spin-up 0.4 s is shorter than one flow exchange"):
        warm_start.spin_up_run(run)


def test_records_and_report_keep_warm_and_cold_runs_apart(study: dict, tmp_path: Path) -> None:
    """A cold and a warm run of one case share run id and scenario: each record is made from
    the folder of its own identity, and the report says what the warm start saved."""
    from helix_cosim.study.records import collect_records, read_records
    from helix_cosim.study.report import warm_start_lines

    lines = {}
    for kind in ("cold", "warm"):
        records = tmp_path / kind
        collect_records(study["root"], records, study[kind], log=lambda m: None)
        runs = read_records(records / "runs")
        assert len(runs) == len(study[kind])
        assert all(bool(r.identity.get("warm_start")) == (kind == "warm") for r in runs)
        (lines[kind],) = warm_start_lines(runs)
    assert lines["warm"].startswith("**Warm start.** 2 runs forked at t = 1.6 s from 1 "
                                    "greedy spin-ups")
    assert lines["cold"].startswith("**Warm start: off.**")


def test_a_warm_started_study_keeps_records_and_report_in_its_folder(
        fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The committed records and docs/study.md are the cold study's: --warm-start never
    writes there unless asked (--records, --docs-dir)."""
    from helix_cosim import cli

    out = tmp_path / "s"
    assert cli.main(["study", "-o", str(out), "--resolution", "tiny", "--no-run",
                     "--warm-start", "--fmu-dir", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    assert f"no records of these runs in {out / 'records'}" in err
