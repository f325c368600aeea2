"""Study tables on synthetic runs with known answers: the CSV schema and the numbers."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from helix_cosim.study.cases import CASE_NAMES, RESOLUTIONS
from helix_cosim.study.data import StudyRun
from helix_cosim.study.report import (
    closed_loop_summary,
    helix_direction,
    loads_summary,
    seed_agreement,
    seed_consistency,
    sweep_summary,
)
from helix_cosim.study.tables import build_tables, write_tables

SPIN_UP, DT, N = 100.0, 0.4, 3000
MAX_RATE = math.radians(10.0)


def _run(
    layout: str,
    case: str,
    power_scale: float,
    t2_scale: float = 1.0,
    pitch_amp_deg: float = 0.0,
    strouhal: float = 0.25,
    seed: int = 1,
    load_scale: float = 1.0,
    t2_load_scale: float = 1.0,
) -> StudyRun:
    t = np.arange(N) * DT
    rng = np.random.default_rng(7 + seed)  # the same "inflow" for every case of a seed
    p = 5e6 * (1 + 0.05 * rng.standard_normal(N))
    thrust = 1e6 * (1 + 0.03 * rng.standard_normal(N))
    # spin-up samples carry junk, which must not enter the statistics
    junk = t < SPIN_UP
    data = {
        "T1_turbine.generator_power": np.where(junk, 1e9, power_scale * p),
        "T1_turbine.thrust": np.where(junk, 1e9, thrust),
    }
    w = 2 * math.pi * 0.13
    for b in (1, 2, 3):
        data[f"T1_turbine.blade_pitch_rate_{b}"] = (
            math.radians(pitch_amp_deg) * w * np.cos(w * t + 2 * math.pi * b / 3)
        )
    for d, f in (("3D", 1.02), ("5D", 1.04), ("7D", 1.06)):
        u = 7.0 * np.ones(N) * (f if case != "greedy" else 1.0)
        data[f"flow.T1_probe_{d}_u"] = u
        data[f"flow.T1_probe_{d}_u3"] = u**3
    if layout == "2T":
        data["T2_turbine.generator_power"] = t2_scale * 3e6 * (1 + 0.1 * rng.standard_normal(N))
        data["T2_turbine.thrust"] = 8e5 * (1 + 0.03 * rng.standard_normal(N))
    # blade-root moments and shaft torque: two sines each (1P and f_e; f_e and 0.3 Hz); a
    # factor on the fluctuation multiplies every rainflow range, and so the DEL, by exactly
    # that factor (the same series in most runs: each new series costs a rainflow count of
    # every bootstrap block)
    slow = np.sin(2 * math.pi * 0.0126 * t + 0.7 * seed)
    for turbine, scale in (("T1", load_scale), ("T2", t2_load_scale))[: 1 + (layout == "2T")]:
        for b in (1, 2, 3):
            one_p = np.sin(2 * math.pi * 0.12 * t + 2 * math.pi * b / 3)
            moment = 1.8e7 + scale * (3e6 * one_p + 1e6 * slow)
            data[f"{turbine}_turbine.root_moment_oop_{b}"] = np.where(junk, 1e12, moment)
        torque = 7e6 + scale * (3.5e5 * slow + 1.4e5 * np.sin(2 * math.pi * 0.3 * t))
        data[f"{turbine}_turbine.aero_torque"] = np.where(junk, 1e12, torque)
    ds = xr.Dataset({k: ("time", v) for k, v in data.items()}, coords={"time": t})
    identity = {
        "flow_set": "caseII",
        "layout": layout,
        "case": case,
        "seed": seed,
        "strouhal": strouhal,
        "spin_up": SPIN_UP,
        "record_interval": DT,
        "grid": RESOLUTIONS["tiny"],
    }
    info = {"units": {"T1_turbine": {"parameters": {"actuator_max_rate": MAX_RATE}}}}
    return StudyRun(Path(f"/nonexistent/{case}_s{seed}"), identity, ds, info)


@pytest.fixture(scope="module")
def tables() -> dict:
    runs = []
    for i, case in enumerate(CASE_NAMES):
        scale = 1.0 - 0.01 * i  # power T1 changes by -i %
        # loads: dic4's T1 blades and shaft swing 10 % more, T2's 20 %
        load = {"load_scale": 1.1, "t2_load_scale": 1.2} if case == "dic4" else {}
        runs.append(_run("1T", case, scale, pitch_amp_deg=float(i), **load))
        runs.append(_run("2T", case, scale, t2_scale=1.0 + 0.02 * i, **load))
    runs.append(_run("1T", "dic4", 1.0, strouhal=0.4))
    return build_tables(runs, ("dic4",))


def test_single_turbine_numbers(tables: dict) -> None:
    rows = {r["case"]: r for r in tables["single_turbine"]}
    assert list(rows) == list(CASE_NAMES)
    for i, case in enumerate(CASE_NAMES):
        r = rows[case]
        assert r["power_T1_pct"] == pytest.approx(-float(i), abs=1e-9)
        assert r["var_power_T1_pct"] == pytest.approx(100 * ((1 - 0.01 * i) ** 2 - 1))
        assert r["var_thrust_T1_pct"] == pytest.approx(0.0, abs=1e-9)
        # DELs: dic4's blade root and shaft +10 % (fluctuation x 1.1), thrust unchanged;
        # exact in every bootstrap replicate, so without error
        expect = 10.0 if case == "dic4" else 0.0
        for col, pct in (("del_blade_T1", expect), ("del_shaft_T1", expect), ("del_thrust_T1", 0)):
            assert r[f"{col}_pct"] == pytest.approx(pct, abs=1e-9)
            assert r[f"{col}_pct_se"] == pytest.approx(0.0, abs=1e-9)
        expect_e = 0.0 if case == "greedy" else 100 * (1.04**3 - 1)
        assert r["energy_5D_pct"] == pytest.approx(expect_e, abs=1e-9)
        # pitch activity, absolute: mean |A w cos| = 2 A w / pi
        mean_abs = 2 * i * 2 * math.pi * 0.13 / math.pi
        assert r["pitch_rate_mean_abs_T1_deg_s"] == pytest.approx(mean_abs, rel=2e-3)
        assert r["duty_cycle_T1_percent"] == pytest.approx(10.0 * mean_abs, rel=2e-3)


def test_two_turbine_numbers(tables: dict) -> None:
    rows = {r["case"]: r for r in tables["two_turbine"]}
    r = rows["dic4"]  # i = 6: T1 -6 %, T2 +12 %
    assert r["power_T1_pct"] == pytest.approx(-6.0, abs=1e-9)
    assert r["power_T2_pct"] == pytest.approx(12.0, abs=1e-9)
    p1 = 5e6 * 0.94
    # farm: (mean T1 + mean T2) / (mean T1 + mean T2 of greedy); T1 has noise, so compare
    # with the mean powers the table reports
    g = rows["greedy"]
    assert r["power_total_pct"] == pytest.approx(
        100 * (r["power_total_MW"] / g["power_total_MW"] - 1), rel=1e-9
    )
    assert r["power_T1_MW"] == pytest.approx(p1 / 1e6, rel=0.01)
    # loads: T2's blades and shaft swing 20 % more, T1's 10 %, the thrusts as in greedy
    for col, pct in (("blade_T1", 10.0), ("shaft_T1", 10.0), ("blade_T2", 20.0),
                     ("shaft_T2", 20.0), ("thrust_T1", 0.0), ("thrust_T2", 0.0)):  # fmt: skip
        assert r[f"del_{col}_pct"] == pytest.approx(pct, abs=1e-9)
        assert r[f"del_{col}_pct_se"] == pytest.approx(0.0, abs=1e-9)
    assert r["del_blade_T2_MNm"] == pytest.approx(1.2 * g["del_blade_T2_MNm"], rel=1e-9)


def test_absolute_dels_of_the_greedy_row(tables: dict) -> None:
    # two superposed sines, amplitudes a (slow, f_s) and b (fast, f_f; f_f b > f_s a): per
    # slow period one cycle of range ~2 (a + b) and the rest ~2 b (tests/test_study_loads.py
    # shows it exactly), so DEL^m ~ f_s (2 (a + b))^m + f_f (2 b)^m at N_eq = T x 1 Hz
    def two_sines(a: float, f_s: float, b: float, f_f: float, m: float) -> float:
        return (f_s * (2 * (a + b)) ** m + f_f * (2 * b) ** m) ** (1 / m)

    g = {r["case"]: r for r in tables["single_turbine"]}["greedy"]
    assert g["del_blade_T1_MNm"] == pytest.approx(two_sines(1.0, 0.0126, 3.0, 0.12, 10), rel=0.05)
    assert g["del_shaft_T1_MNm"] == pytest.approx(two_sines(0.35, 0.0126, 0.14, 0.3, 4), rel=0.05)
    assert 0.0 < g["del_thrust_T1_MN"] < 0.3  # white noise of 30 kN r.m.s.
    two = {r["case"]: r for r in tables["two_turbine"]}["greedy"]
    assert two["del_blade_T1_MNm"] == pytest.approx(g["del_blade_T1_MNm"], rel=1e-12)


def test_sweep_rows(tables: dict) -> None:
    rows = tables["strouhal_sweep"]
    assert [(r["case"], r["strouhal"]) for r in rows] == [("dic4", 0.25), ("dic4", 0.4)]
    assert rows[0]["u_7D_pct"] == pytest.approx(6.0)


def test_sweep_of_two_cases_keeps_them_apart(tmp_path: Path) -> None:
    runs = [_run("1T", c, 1.0) for c in ("greedy", "dic4", "ccw4")]
    runs += [_run("1T", c, 1.0, strouhal=st) for c in ("dic4", "ccw4") for st in (0.15, 0.5)]
    rows = build_tables(runs, ("dic4", "ccw4"))["strouhal_sweep"]
    assert [(r["case"], r["strouhal"]) for r in rows] == [
        ("dic4", 0.15), ("dic4", 0.25), ("dic4", 0.5),
        ("ccw4", 0.15), ("ccw4", 0.25), ("ccw4", 0.5),
    ]  # fmt: skip
    md = write_tables({"strouhal_sweep": rows}, tmp_path)["strouhal_sweep"]
    assert md.splitlines()[0].startswith("| case | St |") and md.count("ccw4") == 3


def test_csv_schema(tables: dict, tmp_path: Path) -> None:
    write_tables(tables, tmp_path)
    for name, required in (
        (
            "single_turbine",
            [
                "power_T1_pct",
                "var_power_T1_pct",
                "var_thrust_T1_pct",
                "del_blade_T1_pct",
                "del_thrust_T1_pct",
                "del_shaft_T1_pct",
                "del_blade_T1_MNm",
                "del_thrust_T1_MN",
                "del_shaft_T1_MNm",
                "energy_3D_pct",
                "energy_5D_pct",
                "energy_7D_pct",
                "pitch_rate_mean_abs_T1_deg_s",
                "pitch_rate_var_T1_deg2_s2",
                "duty_cycle_T1_percent",
            ],
        ),
        (
            "two_turbine",
            [
                "power_T1_pct",
                "power_T2_pct",
                "power_total_pct",
                "var_power_T1_pct",
                "var_power_T2_pct",
                "var_thrust_T1_pct",
                "var_thrust_T2_pct",
                *[f"del_{q}_{t}_pct" for t in ("T1", "T2") for q in ("blade", "thrust", "shaft")],
                *[
                    f"del_{q}_{t}_MN{'' if q == 'thrust' else 'm'}"
                    for t in ("T1", "T2")
                    for q in ("blade", "thrust", "shaft")
                ],  # fmt: skip
            ],
        ),
    ):
        with (tmp_path / f"{name}.csv").open() as f:
            rows = list(csv.DictReader(f))
        assert [r["case"] for r in rows] == list(CASE_NAMES)
        header = list(rows[0])
        assert header[0] == "case"
        for col in required:
            assert col in header
            if col.endswith("_pct"):
                assert col + "_se" in header
                assert float(rows[0][col]) == 0.0  # greedy versus itself
        md = (tmp_path / f"{name}.md").read_text()
        assert md.count("\n") == len(CASE_NAMES) + 2 and "±" in md
        assert "| DEL blade root T1 [%] | DEL thrust T1 [%] | DEL shaft torque T1 [%] |" in md


def test_missing_baseline_is_reported_not_raised() -> None:
    out = build_tables([_run("1T", "ccw4", 1.0)], ("dic4",))
    assert "greedy baseline run is missing" in out["single_turbine"]
    assert isinstance(out["two_turbine"], str)


def test_one_seed_has_no_seed_table(tables: dict) -> None:
    assert tables["seeds"] == "one inflow seed only"


def test_seed_table_keeps_each_seed_apart(tmp_path: Path) -> None:
    """Seed 1: T2 gains 2 i %, seed 2: 4 i % (i = case index); the pooled table averages,
    the seed table shows each, and the check counts the disagreement."""
    runs = []
    for seed, gain in ((1, 0.02), (2, 0.04)):
        for i, case in enumerate(CASE_NAMES):
            runs.append(_run("1T", case, 1.0, seed=seed))
            runs.append(_run("2T", case, 1.0, t2_scale=1.0 + gain * i, seed=seed))
    runs.append(_run("1T", "dic4", 1.0, strouhal=0.4, seed=1))  # the sweep: first seed only
    tables = build_tables(runs, ("dic4",))
    # every sweep row on the sweep's inflow, St 0.25 included
    assert [r["n_seeds"] for r in tables["strouhal_sweep"]] == [1.0, 1.0]
    rows = {r["case"]: r for r in tables["seeds"]}
    assert "greedy" not in rows and len(rows) == len(CASE_NAMES) - 1
    i = CASE_NAMES.index("ccw4")
    assert rows["ccw4"]["s1_power_T2_pct"] == pytest.approx(2.0 * i, abs=1e-9)
    assert rows["ccw4"]["s2_power_T2_pct"] == pytest.approx(4.0 * i, abs=1e-9)
    assert rows["ccw4"]["s1_energy_5D_pct"] == pytest.approx(100 * (1.04**3 - 1))
    pooled = {r["case"]: r for r in tables["two_turbine"]}["ccw4"]
    assert 2.0 * i < pooled["power_T2_pct"] < 4.0 * i
    assert pooled["n_seeds"] == 2.0
    md = write_tables(tables, tmp_path)["seeds"]
    assert "T2 power s1 [%]" in md and "T2 power s2 [%]" in md
    assert (tmp_path / "seeds.csv").is_file()
    # T2 power differs by 2 i % between seeds: far outside the small paired errors
    n_agree, n_pairs, worst, where = seed_agreement(tables["seeds"])
    assert n_pairs == 4 * (len(CASE_NAMES) - 1)
    # the cases with i >= 1 disagree on T2 and farm power; energy and thrust agree exactly
    assert n_agree == 2 * (len(CASE_NAMES) - 1) and worst > 2.0
    assert where.endswith("power")
    (line,) = seed_consistency(tables)
    assert f"{n_agree} of {n_pairs} comparisons" in line


def test_ccw_and_cw_compared_at_each_amplitude(tables: dict) -> None:
    # synthetic: the same wake energy for every dynamic case; T2 gains 2 % per case index
    lines = helix_direction(tables)
    assert lines[0].startswith("**CCW versus CW**") and len(lines) == 3
    step = 2.0 * (CASE_NAMES.index("ccw4") - CASE_NAMES.index("cw4"))
    assert "energy 5D +0.0 ± 0.0 points (no resolved difference)" in lines[2]
    assert f"T2 power {step:+.1f}" in lines[2] and "CW higher" in lines[2]


def test_closed_loop_summary_compares_ccw_cl_with_ccw4(tables: dict) -> None:
    """Synthetic tables: T1 power falls by 1 % per case index, T2 power rises by 2 %, so
    ccw_cl (index 9) minus ccw4 (index 7) is -2 and +4 points, without error."""
    head, pitch = closed_loop_summary(tables)
    assert head.startswith("**Closed-loop helix.** ccw_cl") and "minus ccw4" in head
    assert "T1 power -2.0 ± 0.0 points (open loop higher)" in head
    assert "T2 power +4.0 ± 0.0 points (closed loop higher)" in head
    assert pitch.startswith("- Mean |pitch rate| of T1:")
    assert closed_loop_summary({"single_turbine": []}) == []


def test_sweep_summary_names_the_best_strouhal_number() -> None:
    runs = [_run("1T", c, 1.0) for c in ("greedy", "ccw4")]
    runs += [_run("1T", "ccw4", 1.0, strouhal=st) for st in (0.15, 0.5)]
    tables = build_tables(runs, ("ccw4",))
    # synthetic: every St gives the same gain, so the first (lowest) St is the maximum
    (head, line) = sweep_summary(tables)
    assert head.startswith("**Strouhal sweep") and line.startswith("- ccw4 (St 0.15, 0.25, 0.5)")
    assert "at 5D St 0.15" in line and "at 7D St 0.15" in line


def test_loads_summary_is_computed_from_the_tables(tables: dict) -> None:
    lines = loads_summary(tables)
    g = {r["case"]: r for r in tables["single_turbine"]}["greedy"]
    assert lines[0].startswith("**Fatigue loads") and "m = 10 blade root" in lines[0]
    assert f"blade root {g['del_blade_T1_MNm']:.3g} MN m" in lines[0]
    (dic4,) = [line for line in lines if line.startswith("- dic4:")]
    assert "T1 blade root +10.00 ± 0.00 % (up)" in dic4
    assert "T2 shaft torque +20.00 ± 0.00 % (up)" in dic4
    assert "T1 thrust +0.00 ± 0.00 % (not resolved)" in dic4
    # (cases - greedy) x 2 turbines x 3 loads; dic4's blades and shafts of both turbines go up
    n = 6 * (len(CASE_NAMES) - 1)
    assert f"Summary: of {n} load changes, 4 are resolved increases and 0 resolved" in lines[-3]
    assert lines[-1].startswith("- A = 4 deg, T1 helix minus DIC: ccw4 blade root -10.0")
    assert "(DIC higher)" in lines[-1]


def test_a_row_of_three_gets_its_own_farm_table() -> None:
    """Layout row3: per-turbine and farm power, T3's changes computed like T2's."""
    from helix_cosim.study.tables import farm_headers, farm_table

    def row3(case: str, scale: float, t3_scale: float) -> StudyRun:
        run = _run("2T", case, scale, t2_scale=1.0)
        run.identity["layout"] = "row3"
        t2 = run.ds["T2_turbine.generator_power"].values
        run.ds["T3_turbine.generator_power"] = ("time", t3_scale * 0.8 * t2)
        for name in ("thrust", "root_moment_oop_1", "root_moment_oop_2", "root_moment_oop_3",
                     "aero_torque"):
            if f"T2_turbine.{name}" in run.ds:
                run.ds[f"T3_turbine.{name}"] = run.ds[f"T2_turbine.{name}"]
        return run

    runs = [row3("greedy", 1.0, 1.0), row3("ccw4", 0.96, 1.10)]
    rows = farm_table(runs, "row3")
    assert [r["case"] for r in rows] == ["greedy", "ccw4"]
    ccw = rows[1]
    assert ccw["power_T1_pct"] == pytest.approx(-4.0, abs=1e-9)
    assert ccw["power_T3_pct"] == pytest.approx(10.0, abs=1e-9)
    assert ccw["power_T3_MW"] == pytest.approx(1.10 * rows[0]["power_T3_MW"], rel=1e-12)
    assert "power_total_pct_se" in ccw and "del_blade_T3_pct" in ccw
    assert farm_headers(3)["power_T3_pct"] == "power T3 [%]"
    tables = build_tables(runs, ("dic4",))
    assert isinstance(tables["farm_row3"], list) and len(tables["farm_row3"]) == 2
