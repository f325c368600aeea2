"""The study's case list and scenario dicts (helix_cosim.study.cases)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.study.cases import (
    CASE_NAMES,
    ROTOR_DIAMETER,
    StudySettings,
    excitation_period,
    study_runs,
)


def test_the_nine_cases_and_the_closed_loop_and_their_names() -> None:
    assert CASE_NAMES == (
        "greedy",
        "sic1",
        "sic2",
        "dic2.5",
        "ccw2.5",
        "cw2.5",
        "dic4",
        "ccw4",
        "cw4",
        "ccw_cl",
    )


def test_closed_loop_case_runs_the_closed_loop_fmu_on_t1_only() -> None:
    """ccw_cl: the helix_closed_loop strategy with its defaults (the moment of ccw4) and the
    study's excitation frequency; T2 is greedy."""
    run = next(r for r in study_runs(StudySettings(), cases=("ccw_cl",), sets=("caseII",))
               if r.case == "ccw_cl" and r.layout == "2T")
    assert run.run_id == "caseII_2T_s1_ccw_cl"
    turbines = run.scenario_dict(Path("fmus"))["turbines"]
    assert turbines[0]["strategy"] == "helix_closed_loop"
    assert turbines[0]["controller_parameters"] == {
        "strouhal": 0.25, "reference_wind_speed": 9.0, "rotor_diameter": ROTOR_DIAMETER}
    assert turbines[1]["strategy"] == "greedy" and "controller_parameters" not in turbines[1]


def test_default_averaging_covers_ten_periods_at_st_025() -> None:
    s = StudySettings()
    assert excitation_period(0.25) == pytest.approx(ROTOR_DIAMETER / (0.25 * 9.0))
    assert s.averaging >= 10 * excitation_period(0.25)


def test_study_runs_cover_both_layouts_case1_and_sweep() -> None:
    s = StudySettings(strouhal_sweep=(0.15, 0.25, 0.5))
    runs = study_runs(s)
    ids = [r.run_id for r in runs]
    assert len(ids) == len(set(ids))
    for layout in ("1T", "2T"):
        assert {
            r.case
            for r in runs
            if r.flow_set == "caseII" and r.layout == layout and math.isclose(r.strouhal, 0.25)
        } == set(CASE_NAMES)
    # St 0.25 of the sweep is the dic4 case of the nine, not a second run
    assert sorted(r.strouhal for r in runs if r.case == "dic4" and r.layout == "1T") == [
        0.15,
        0.25,
        0.5,
    ]
    assert "caseII_1T_s1_dic4_St0.15" in ids and "caseI_1T_s0_ccw4" in ids
    case1 = [r for r in runs if r.flow_set == "caseI"]
    assert all(r.snapshot_interval > 0 for r in case1)
    # a subset always carries the baseline
    sub = study_runs(s, cases=("cw4",), sets=("caseII",))
    assert sorted(r.case for r in sub) == ["cw4", "cw4", "greedy", "greedy"]


def test_the_first_seed_is_complete_before_the_second_starts() -> None:
    """A study stopped part way has whole tables of one inflow: every run of the first
    seed (both layouts, Case I, the sweep) comes before any run of the second."""
    runs = study_runs(StudySettings(seeds=(1, 2)))
    seeds = [r.seed for r in runs if r.flow_set == "caseII"]
    first_second = seeds.index(2)
    assert set(seeds[:first_second]) == {1} and set(seeds[first_second:]) == {2}
    first = [r for r in runs[: [r.seed for r in runs].index(2)]]
    assert {r.layout for r in first if r.flow_set == "caseII"} == {"1T", "2T"}
    assert any(r.flow_set == "caseI" for r in first)
    assert first[0].layout == "2T"  # the longer runs first within a group


def test_a_helix_sweep_adds_its_own_runs_and_old_settings_still_load() -> None:
    s = StudySettings(strouhal_sweep=(0.15, 0.5), sweep_cases=("dic4", "ccw4"))
    sweep = study_runs(s, sets=("sweep",))
    assert sorted(r.run_id for r in sweep) == [
        "caseII_1T_s1_ccw4_St0.15",
        "caseII_1T_s1_ccw4_St0.5",
        "caseII_1T_s1_dic4_St0.15",
        "caseII_1T_s1_dic4_St0.5",
    ]
    ccw = next(r for r in sweep if r.case == "ccw4")
    assert ccw.scenario_dict(Path("/fmus"))["turbines"][0]["controller_parameters"][
        "strouhal"
    ] == pytest.approx(0.15)
    # study.json written before sweep_cases existed
    old = {**StudySettings().to_dict(), "sweep_case": "dic4"}
    del old["sweep_cases"]
    assert StudySettings.from_dict(old).sweep_cases == ("dic4",)


def test_scenario_dict_validates_and_sets_the_strategy(tmp_path: Path) -> None:
    s = StudySettings(resolution="coarse", seeds=(3,))
    run = next(r for r in study_runs(s, sets=("caseII",)) if r.run_id == "caseII_2T_s3_ccw2.5")
    raw = run.scenario_dict(tmp_path)
    scenario = scenario_from_dict(raw, source="test")
    ctrl = scenario.unit("T1_controller")
    assert ctrl.fmu.name == "HelixControllerHelixCcw.fmu"
    assert ctrl.parameters["amplitude"] == pytest.approx(math.radians(2.5))
    assert ctrl.parameters["strouhal"] == pytest.approx(0.25)
    assert scenario.unit("T2_controller").fmu.name == "HelixControllerGreedy.fmu"
    flow = scenario.unit("flow").parameters
    assert flow["inflow_kind"] == 1.0 and flow["seed"] == 3.0 and flow["nx"] == 80
    assert flow["T2_x"] - flow["T1_x"] == pytest.approx(5 * ROTOR_DIAMETER)
    assert scenario.simulation.stop_time == pytest.approx(s.spin_up + s.averaging)


def test_identity_hash_changes_with_what_defines_a_run() -> None:
    a = study_runs(StudySettings(), cases=("greedy",), sets=("caseII",))[0]
    b = study_runs(StudySettings(averaging=900.0), cases=("greedy",), sets=("caseII",))[0]
    assert a.run_id == b.run_id and a.config_hash() != b.config_hash()


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"resolution": "ultra"}, "resolution"),
        ({"averaging": 0.0}, "averaging"),
        ({"spin_up": -1.0}, "spin_up"),
        ({"seeds": ()}, "seeds"),
        ({"sweep_cases": ("sic1",)}, "sweep case 'sic1'"),
        ({"sweep_cases": ()}, "sweep_cases is empty"),
        ({"case1_cases": ("helix",)}, "helix"),
    ],
)
def test_bad_settings_name_the_key(kwargs: dict, key: str) -> None:
    with pytest.raises(ValueError, match=key):
        StudySettings(**kwargs)


def test_bad_case_and_set_names() -> None:
    with pytest.raises(ValueError, match="allowed greedy"):
        study_runs(StudySettings(), cases=("dic3",))
    with pytest.raises(ValueError, match="sets"):
        study_runs(StudySettings(), sets=("caseIII",))


def test_adding_ccw_cl_left_the_other_run_identities_alone() -> None:
    """A study runs on the nine cases: their scenario dicts (and so config hashes) are the
    ones from before ccw_cl was added (values computed on main before the change)."""
    hashes = {r.run_id: r.config_hash() for r in study_runs(StudySettings())}
    assert hashes["caseII_2T_s1_ccw4"] == "2f333c615f73717f"
    assert hashes["caseII_1T_s1_greedy"] == "bc13b87234978601"
    assert hashes["caseII_1T_s1_dic4_St0.15"] == "13cd7b370398b491"
    assert hashes["caseI_1T_s0_cw4"] == "298b8f0af6d0a49c"
    assert hashes["caseII_2T_s1_sic2"] == "ff00623036087c13"


def test_the_run_identity_does_not_depend_on_int_or_float_settings() -> None:
    """The command line passes floats; a study built in Python with ints must hash alike."""
    a = study_runs(StudySettings(spin_up=200, averaging=800, case1_periods=2,
                                 strouhal_sweep=(0.15, 1)))  # fmt: skip
    b = study_runs(StudySettings(spin_up=200.0, averaging=800.0, case1_periods=2.0,
                                 strouhal_sweep=(0.15, 1.0)))  # fmt: skip
    assert [r.config_hash() for r in a] == [r.config_hash() for r in b]


def test_a_row_of_three_runs_on_a_longer_domain_and_leaves_the_others_alone() -> None:
    s = StudySettings(layouts=("1T", "2T", "row3"))
    runs = study_runs(s, cases=("ccw4",), sets=("caseII",))
    row = [r for r in runs if r.layout == "row3"]
    assert sorted(r.case for r in row) == ["ccw4", "greedy"]
    flow = row[0].scenario_dict(Path("."))["flow"]["parameters"]
    # T3 at 13 D = 2318 m, 7 D of wake and the 400 m fringe: 3966 m -> 4000 m = 320 cells
    assert flow["domain_length"] == 4000.0
    positions = [t["position"][0] for t in row[0].scenario_dict(Path("."))["turbines"]]
    assert positions == pytest.approx([3 * ROTOR_DIAMETER, 8 * ROTOR_DIAMETER,
                                       13 * ROTOR_DIAMETER])  # fmt: skip
    for r in runs:
        if r.layout != "row3":  # one and two turbines keep their scenario (and records)
            assert "domain_length" not in r.scenario_dict(Path("."))["flow"]["parameters"]
    default = {r.run_id: r.config_hash() for r in study_runs(StudySettings(), sets=("caseII",))}
    assert all(default[r.run_id] == r.config_hash() for r in runs if r.run_id in default)
    with pytest.raises(ValueError, match="layout '4T': allowed 1T, 2T, row3"):
        StudySettings(layouts=("4T",))
