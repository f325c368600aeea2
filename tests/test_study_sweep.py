"""The sweep without simulations: its runs (identities shared with the study), its table
against a direct computation from the series, its figure, its option checks, and the
committed study records still found by the resume (sweep cases changed no identity)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from helix_cosim import cli
from helix_cosim.study.cases import (
    CASE_NAMES,
    StudySettings,
    control_case,
    study_runs,
    sweep_case_name,
)
from helix_cosim.study.data import StudyRun
from helix_cosim.study.records import RUNS_SUBDIR, recorded
from helix_cosim.study.sweep import SweepGrid, point_grid, sweep_runs, sweep_table
from helix_cosim.study.sweep_figures import sweep_maps

REPO = Path(__file__).resolve().parents[1]
SPIN_UP, DT, N = 100.0, 0.4, 2500


def _run(case: str, strouhal: float, t1_scale: float, t2_scale: float) -> StudyRun:
    """A synthetic two-turbine run: the same noisy "inflow" powers for every case (one seed),
    T1 and T2 scaled; spin-up samples are junk that must not enter the statistics."""
    t = np.arange(N) * DT
    rng = np.random.default_rng(3)
    p1 = 5e6 * (1 + 0.05 * rng.standard_normal(N))
    p2 = 3e6 * (1 + 0.1 * rng.standard_normal(N))
    junk = t < SPIN_UP
    ds = xr.Dataset({
        "T1_turbine.generator_power": ("time", np.where(junk, 1e9, t1_scale * p1)),
        "T2_turbine.generator_power": ("time", np.where(junk, 1e9, t2_scale * p2)),
    }, coords={"time": t})  # fmt: skip
    identity = {"flow_set": "caseII", "layout": "2T", "case": case, "seed": 1,
                "strouhal": strouhal, "spin_up": SPIN_UP, "record_interval": DT}  # fmt: skip
    return StudyRun(Path(case), identity, ds, {})


GRID = SweepGrid(("ccw", "dic"), (2.0, 4.0), (0.25, 0.4), "2T")
#: (strategy, A, St) -> (T1 factor, T2 factor): known answers
SCALES = {
    ("ccw", 2.0, 0.25): (0.99, 1.06), ("ccw", 4.0, 0.25): (0.97, 1.12),
    ("ccw", 2.0, 0.4): (0.985, 1.04), ("ccw", 4.0, 0.4): (0.96, 1.08),
    ("dic", 2.0, 0.25): (0.995, 1.01), ("dic", 4.0, 0.25): (0.98, 1.03),
}  # fmt: skip


@pytest.fixture(scope="module")
def rows() -> list[dict]:
    runs = [_run("greedy", 0.25, 1.0, 1.0)]
    runs += [_run(sweep_case_name(s, a), st, f1, f2) for (s, a, st), (f1, f2) in SCALES.items()]
    return sweep_table(runs, GRID)


def test_the_table_matches_the_powers_computed_directly(rows: list[dict]) -> None:
    """Farm gain = 100 (mean(f1 p1 + f2 p2) / mean(p1 + p2) - 1) after the spin-up; the T1
    loss is exactly 100 (1 - f1) (the same inflow series); points without runs are absent."""
    base = _run("greedy", 0.25, 1.0, 1.0)
    p1 = base.series("T1_turbine.generator_power")
    p2 = base.series("T2_turbine.generator_power")
    assert len(rows) == len(SCALES)
    for row in rows:
        f1, f2 = SCALES[(row["strategy"], row["amplitude_deg"], row["strouhal"])]
        gain = 100.0 * (np.mean(f1 * p1 + f2 * p2) / np.mean(p1 + p2) - 1.0)
        assert row["farm_power_gain_pct"] == pytest.approx(gain, rel=1e-9)
        assert row["T1_power_loss_pct"] == pytest.approx(100.0 * (1.0 - f1), rel=1e-9)
        assert row["farm_power_MW"] == pytest.approx(np.mean(f1 * p1 + f2 * p2) / 1e6)
        # paired bootstrap on one inflow: a pure factor on T1 has (nearly) no sampling error,
        # the farm's (T2 scaled differently) has some
        assert 0.0 <= row["T1_power_loss_pct_se"] < 1e-6 < row["farm_power_gain_pct_se"] < 1.0
    assert [(r["strategy"], r["amplitude_deg"], r["strouhal"]) for r in rows][:2] == [
        ("ccw", 2.0, 0.25), ("ccw", 2.0, 0.4)]  # fmt: skip


def test_the_figure_puts_each_point_on_its_a_and_st(rows: list[dict], tmp_path: Path) -> None:
    amps, sts, values = point_grid(rows, "ccw", "T1_power_loss_pct")
    assert list(amps) == [2.0, 4.0] and list(sts) == [0.25, 0.4]
    assert values[1, 0] == pytest.approx(1.5) and values[0, 1] == pytest.approx(3.0)
    _, _, dic = point_grid(rows, "dic", "farm_power_gain_pct")
    assert dic.shape == (1, 2)  # DIC only at St 0.25 here: a line of cells, not contours
    paths = sweep_maps(rows, tmp_path, "2T")
    assert [p.name for p in paths] == ["sweep_ccw.png", "sweep_dic.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000


def test_sweep_points_are_study_runs() -> None:
    """A sweep case of a study case's strategy and amplitude is that case (the same run,
    identity and record); other amplitudes get their own case."""
    assert sweep_case_name("ccw", 4.0) == "ccw4" and sweep_case_name("dic", 2.5) == "dic2.5"
    assert control_case("cw3") == ("helix_cw", {"amplitude_deg": 3.0})
    with pytest.raises(ValueError, match="allowed greedy"):
        control_case("helix3")
    settings = StudySettings(resolution="tiny", spin_up=2.0, averaging=4.0, layouts=("2T",))
    runs = sweep_runs(settings, SweepGrid(("ccw",), (3.0, 4.0), (0.25,), "2T"))
    assert [r.run_id for r in runs] == ["caseII_2T_s1_greedy", "caseII_2T_s1_ccw3",
                                        "caseII_2T_s1_ccw4"]  # fmt: skip
    study = {r.run_id: r for r in study_runs(settings, cases=("ccw4",), sets=("caseII",))}
    for run in (runs[0], runs[2]):
        assert run.config_hash() == study[run.run_id].config_hash()
    turbine = runs[1].scenario_dict(Path("fmus"))["turbines"][0]
    assert turbine["strategy"] == "helix_ccw"
    assert turbine["controller_parameters"]["amplitude_deg"] == 3.0


def test_the_committed_study_records_are_still_found() -> None:
    """Every record in docs/study/records/<resolution> carries the configuration hash of the
    run the study builds today, so a resume skips them all."""
    folders = sorted((REPO / "docs" / "study" / "records").glob("*/study.json"))
    assert folders, "no committed study records"
    for study_file in folders:
        records = study_file.parent
        data = json.loads(study_file.read_text())
        runs = study_runs(StudySettings.from_dict(data["settings"]), CASE_NAMES)
        by_id = {r.run_id: r for r in runs}
        assert set(data["run_ids"]) <= set(by_id), records
        have = {p.stem for p in (records / RUNS_SUBDIR).glob("*.json")}
        assert have and recorded(records, [by_id[i] for i in data["run_ids"]]) == have, records


@pytest.mark.parametrize(("extra", "fragment"), [
    (["--strategies", "ccw", "helix"], "--strategies 'helix': allowed ccw, cw, dic"),
    (["--amplitudes", "0"], "--amplitudes 0: allowed 0 < A <= 10 deg"),
    (["--amplitudes", "12"], "--amplitudes 12: allowed 0 < A <= 10 deg"),
    (["--strouhal", "0.25", "-0.1"], "--strouhal -0.1: allowed 0 < St <= 1"),
    (["--layout", "3T"], "--layout '3T': allowed 1T, 2T, row3"),
    (["--resolution", "fine"], "--resolution 'fine': allowed default, medium"),
    (["--averaging", "0"], "--averaging 0: allowed > 0 s"),
    (["--seeds", "1", "1"], "--seeds 1 1: allowed distinct integers >= 0"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--scheduler", "localhost:8786"], "--scheduler 'localhost:8786': expected tcp://HOST:PORT"),
    (["--scheduler", "tcp://h:99999"], "port 1..65535"),
])  # fmt: skip
def test_bad_sweep_options_are_refused_before_anything_runs(
    extra: list[str], fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    assert cli.main(["sweep", "-o", str(out), "--fmu-dir", str(tmp_path), *extra]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and fragment in err, err
    assert not out.exists()  # nothing made


def test_a_sweep_without_records_says_so(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    assert cli.main(["sweep", "-o", str(tmp_path / "s"), "--no-run", "--resolution", "tiny",
                     "--layout", "1T"]) == 2  # fmt: skip
    assert "run the sweep first" in capsys.readouterr().err


def test_the_sweep_table_is_written_as_csv_and_markdown(rows: list[dict], tmp_path: Path) -> None:
    from helix_cosim.study.sweep import write_sweep_table

    csv_path, md_path = write_sweep_table(rows, tmp_path)
    with csv_path.open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows) and table[0]["strategy"] == "ccw"
    assert float(table[0]["T1_power_loss_pct"]) == pytest.approx(1.0, rel=1e-5)
    md = md_path.read_text()
    assert "| strategy | A [deg] | St | farm power gain [%] | T1 power loss [%] |" in md
    assert "| ccw | 2 | 0.25 |" in md and " ± " in md


@pytest.mark.parametrize("command", ["study", "convergence"])
def test_the_study_and_the_ladder_refuse_a_bad_scheduler(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [command, "-o", str(tmp_path / "out"), "--fmu-dir", str(REPO / "fmus"),
            "--records", str(tmp_path / "records"), "--scheduler", "tcp//host:1"]  # fmt: skip
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "expected tcp://HOST:PORT" in err, err
    assert not (tmp_path / "out").exists()
