"""The generated study report ``docs/study.md``: settings, tables, figures, timing, and what
the numbers say about the hypotheses H1-H3 of docs/method.md (section 9): verdicts computed
from the tables, with the bootstrap standard errors; nothing in the text is typed in by hand."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from helix_cosim import contracts
from helix_cosim.study.cases import (
    BASELINE_CASE,
    BASELINE_STROUHAL,
    CASE_NAMES,
    DYNAMIC_CASES,
    HUB_HEIGHT,
    LAYOUTS,
    RESOLUTIONS,
    StudySettings,
    describe_resolution,
    domain_width,
    excitation_period,
)
from helix_cosim.study.data import StudyRun, case_runs, select
from helix_cosim.study.figures import all_figures
from helix_cosim.study.floris_compare import floris_side_by_side
from helix_cosim.study.inflow import UPSTREAM_D, profile_statistics
from helix_cosim.study.loads import BLADE_WOEHLER, SHAFT_WOEHLER, TOWER_WOEHLER
from helix_cosim.study.metrics import wake_rotation_rate
from helix_cosim.study.records import describe_sources, read_records, read_study_file
from helix_cosim.study.tables import (
    SEED_QUANTITIES,
    TWO_LOADS,
    build_tables,
    farm_table_name,
    write_tables,
)

#: a change counts as resolved when it is further than this many standard errors from zero
#: (about a 95 % two-sided interval for a normal sampling distribution)
SIGNIFICANCE_SE = 2.0
#: "far more pitch activity": the helix's mean |pitch rate| at least this many times DIC's
#: at the same amplitude (the blade pitch frequency ratio (f_r + f_e) / f_e is ~10 here;
#: 2 is a deliberately loose bar for "far more")
FAR_MORE_FACTOR = 2.0


def _row(rows: Any, case: str) -> dict | None:
    if isinstance(rows, str):
        return None
    return next((r for r in rows if r["case"] == case), None)


def _verdict(value: float, se: float) -> str:
    """ "+" resolved increase, "-" resolved decrease, "0" within SIGNIFICANCE_SE errors."""
    if not math.isfinite(se) or se == 0.0:
        return "+" if value > 0 else "-" if value < 0 else "0"
    if value > SIGNIFICANCE_SE * se:
        return "+"
    if value < -SIGNIFICANCE_SE * se:
        return "-"
    return "0"


def _difference(a: dict, b: dict, col: str, name_a: str, name_b: str) -> str:
    """``a`` minus ``b`` in column ``col`` (two runs on the same inflow: their standard errors
    combined as independent), with its verdict in words."""
    diff = a[col] - b[col]
    se = math.hypot(a[col + "_se"], b[col + "_se"])
    word = {"+": f"{name_a} higher", "-": f"{name_b} higher",
            "0": "no resolved difference"}[_verdict(diff, se)]  # fmt: skip
    return f"{diff:+.1f} ± {se:.1f} points ({word})"


def _fmt(row: dict, col: str) -> str:
    se = row[col + "_se"]
    d = 2 if se < 0.1 else 1
    return f"{row[col]:+.{d}f} ± {se:.{d}f} %"


def hypothesis_wake_recovery(tables: dict[str, Any]) -> list[str]:
    """H1: every dynamic strategy speeds up wake recovery (more energy at 5 and 7 D; more T2
    power)."""
    single, two = tables.get("single_turbine"), tables.get("two_turbine")
    out = [
        "**H1: all dynamic strategies speed up wake recovery.** Measure: wake energy at "
        "5 D and 7 D (single turbine) and T2 power (two turbines), each versus greedy."
    ]
    n_yes = n_no = n_tot = 0
    for case in DYNAMIC_CASES:
        r1, r2 = _row(single, case), _row(two, case)
        if r1 is None and r2 is None:
            continue
        parts, marks = [], []
        if r1 is not None:
            for d in ("5D", "7D"):
                parts.append(f"energy {d} {_fmt(r1, f'energy_{d}_pct')}")
                marks.append(_verdict(r1[f"energy_{d}_pct"], r1[f"energy_{d}_pct_se"]))
        if r2 is not None:
            parts.append(f"T2 power {_fmt(r2, 'power_T2_pct')}")
            marks.append(_verdict(r2["power_T2_pct"], r2["power_T2_pct_se"]))
        n_tot += 1
        if all(m == "+" for m in marks):
            word = "supported"
            n_yes += 1
        elif any(m == "-" for m in marks):
            word = "**contradicted** (a resolved decrease)"
            n_no += 1
        else:
            word = "not resolved (within the uncertainty or mixed)"
        out.append(f"- {case}: {', '.join(parts)}: {word}.")
    out.append(f"Summary: supported for {n_yes} of {n_tot} dynamic cases, contradicted for {n_no}.")
    return out


def hypothesis_variations(tables: dict[str, Any]) -> list[str]:
    """H2: DIC strongly increases T1's power and thrust variance, the helix does not."""
    single = tables.get("single_turbine")
    out = [
        "**H2: DIC strongly increases the excited turbine's power and thrust variations, "
        "the helix does not.** Measure: variance of T1 power and thrust (single turbine) "
        "versus greedy."
    ]
    for amp in ("2.5", "4"):
        d = _row(single, f"dic{amp}")
        helix = [r for c in (f"ccw{amp}", f"cw{amp}") if (r := _row(single, c)) is not None]
        if d is None or not helix:
            continue
        for q, label in (("var_power_T1_pct", "power"), ("var_thrust_T1_pct", "thrust")):
            hx = ", ".join(f"{h['case']} {_fmt(h, q)}" for h in helix)
            dic_up = _verdict(d[q], d[q + "_se"]) == "+"
            helix_below = all(
                h[q] < d[q] - SIGNIFICANCE_SE * math.hypot(h[q + "_se"], d[q + "_se"])
                for h in helix
            )
            word = (
                "supported"
                if dic_up and helix_below
                else "**not supported**"
                if not dic_up
                else "**only partly**: a helix case is not clearly below DIC"
            )
            out.append(f"- A = {amp} deg, {label} variance: dic{amp} {_fmt(d, q)}; {hx}: {word}.")
    return out


def hypothesis_pitch_activity(tables: dict[str, Any]) -> list[str]:
    """H3: the helix needs far more pitch activity than DIC."""
    single = tables.get("single_turbine")
    out = [
        "**H3: the helix needs far more pitch activity than DIC** (blade pitch at about "
        "f_r instead of f_e). Measure: mean |pitch rate| and ADC of T1, ratio helix / DIC "
        f'("far more" read as a ratio >= {FAR_MORE_FACTOR:g}).'
    ]
    for amp in ("2.5", "4"):
        d = _row(single, f"dic{amp}")
        if d is None:
            continue
        for c in (f"ccw{amp}", f"cw{amp}"):
            h = _row(single, c)
            if h is None:
                continue
            ratio = h["pitch_rate_mean_abs_T1_deg_s"] / max(
                d["pitch_rate_mean_abs_T1_deg_s"], 1e-12
            )
            word = "supported" if ratio >= FAR_MORE_FACTOR else "**not supported**"
            out.append(
                f"- {c} vs dic{amp}: mean |pitch rate| "
                f"{h['pitch_rate_mean_abs_T1_deg_s']:.3f} vs "
                f"{d['pitch_rate_mean_abs_T1_deg_s']:.3f} deg/s (x{ratio:.1f}), ADC "
                f"{h['duty_cycle_T1_percent']:.1f} % vs {d['duty_cycle_T1_percent']:.1f} %: "
                f"{word}."
            )
    return out


def helix_direction(tables: dict[str, Any]) -> list[str]:
    """CCW versus CW at the same amplitude: the difference in wake energy at 5 D and T2
    power, in percentage points with a combined standard error (the errors of two runs on
    the same inflow are treated as independent, which overstates the error a little)."""
    single, two = tables.get("single_turbine"), tables.get("two_turbine")
    out = []
    for amp in ("2.5", "4"):
        parts = []
        for rows, col, label in (
            (single, "energy_5D_pct", "energy 5D"),
            (two, "power_T2_pct", "T2 power"),
        ):
            ccw, cw = _row(rows, f"ccw{amp}"), _row(rows, f"cw{amp}")
            if ccw is None or cw is None:
                continue
            parts.append(f"{label} {_difference(ccw, cw, col, 'CCW', 'CW')}")
        if parts:
            out.append(f"- A = {amp} deg, CCW minus CW: {'; '.join(parts)}.")
    if out:
        out.insert(
            0, "**CCW versus CW** (an open question of the method: do the two senses differ?)."
        )
    return out


#: quantities of the closed-loop comparison: (table, column, words)
CLOSED_LOOP_QUANTITIES = (
    ("single_turbine", "energy_5D_pct", "energy 5D"),
    ("single_turbine", "energy_7D_pct", "energy 7D"),
    ("single_turbine", "power_T1_pct", "T1 power"),
    ("single_turbine", "var_thrust_T1_pct", "var thrust T1"),
    ("single_turbine", "del_blade_T1_pct", "T1 blade-root DEL"),
    ("two_turbine", "power_T2_pct", "T2 power"),
    ("two_turbine", "power_total_pct", "farm power"),
)


def closed_loop_summary(tables: dict[str, Any], case: str = "ccw_cl",
                        open_loop: str = "ccw4") -> list[str]:
    """The closed-loop helix against the open loop whose moment it tracks: differences in
    percentage points with a combined standard error (two runs on the same inflow, errors
    treated as independent), and the pitch activity of both."""
    parts = []
    for table, col, label in CLOSED_LOOP_QUANTITIES:
        rows = tables.get(table) or []
        c, o = _row(rows, case), _row(rows, open_loop)
        if c is None or o is None or col not in c or col not in o:
            continue
        diff = c[col] - o[col]
        se = math.hypot(c[col + "_se"], o[col + "_se"])
        word = {"+": "closed loop higher", "-": "open loop higher",
                "0": "no resolved difference"}[_verdict(diff, se)]
        parts.append(f"{label} {diff:+.1f} ± {se:.1f} points ({word})")
    if not parts:
        return []
    out = [f"**Closed-loop helix.** {case} (tilt/yaw moments track the moment {open_loop} "
           "realises in uniform inflow, shear rejected; docs/control.md) minus "
           f"{open_loop}: {'; '.join(parts)}."]
    single = tables.get("single_turbine") or []
    c, o = _row(single, case), _row(single, open_loop)
    key = "pitch_rate_mean_abs_T1_deg_s"
    if c is not None and o is not None and key in c and key in o:
        out.append(f"- Mean |pitch rate| of T1: {c[key]:.3f} ({case}) vs {o[key]:.3f} deg/s "
                   f"({open_loop}).")
    return out


def sweep_summary(tables: dict[str, Any]) -> list[str]:
    """For each swept case, the Strouhal number with the largest wake-energy gain at 5 and
    7 D (one inflow seed: read it with the errors)."""
    rows = tables.get("strouhal_sweep")
    if isinstance(rows, str) or not rows:
        return []
    out = ["**Strouhal sweep: where the wake gains most** (energy versus greedy)."]
    for case in dict.fromkeys(r["case"] for r in rows):
        own = [r for r in rows if r["case"] == case]
        parts = []
        for d in ("5D", "7D"):
            col = f"energy_{d}_pct"
            best, *rest = sorted(own, key=lambda r: -r[col])
            text = f"at {d} St {best['strouhal']:g} ({_fmt(best, col)}"
            if rest:  # is the best one resolved against the next best?
                gap = best[col] - rest[0][col]
                se = math.hypot(best[col + "_se"], rest[0][col + "_se"])
                word = "resolved" if _verdict(gap, se) == "+" else "not resolved"
                text += f", {gap:.1f} ± {se:.1f} points ahead of St {rest[0]['strouhal']:g}: {word}"
            parts.append(text + ")")
        tried = ", ".join(f"{r['strouhal']:g}" for r in own)
        out.append(f"- {case} (St {tried}): largest gain {'; '.join(parts)}.")
    return out


def farm_summary(tables: dict[str, Any]) -> list[str]:
    """Which strategies gain farm power, and at what cost to T1."""
    two = tables.get("two_turbine")
    if isinstance(two, str) or not two:
        return []
    out = ["**Farm power (two turbines).**"]
    for r in two:
        if r["case"] == "greedy":
            continue
        v = _verdict(r["power_total_pct"], r["power_total_pct_se"])
        word = {"+": "gain", "-": "loss", "0": "no resolved change"}[v]
        out.append(
            f"- {r['case']}: farm {_fmt(r, 'power_total_pct')} ({word}); T1 "
            f"{_fmt(r, 'power_T1_pct')}, T2 {_fmt(r, 'power_T2_pct')}."
        )
    return out


#: the DEL columns in the report's words: (column stem, name)
_LOAD_WORDS = (("del_blade", "blade root"), ("del_thrust", "thrust"), ("del_shaft", "shaft torque"))


def _greedy_loads(row: dict, turbine: str) -> str:
    """The greedy row's absolute DELs of ``turbine``, in words."""
    names = dict(_LOAD_WORDS)
    return ", ".join(
        f"{names[load.column.rsplit('_', 1)[0]]} {row[f'{load.column}_{load.unit}']:.3g} "
        f"{load.unit.replace('MNm', 'MN m')}"
        for load in TWO_LOADS
        if load.column.endswith("_" + turbine)
    )


def loads_summary(tables: dict[str, Any]) -> list[str]:
    """Damage-equivalent loads per case against greedy: T1 on its own (single turbine), T2
    behind it (two turbines), each change with its verdict, and the helix against DIC at the
    same amplitude (two runs on the same inflow, errors combined as independent)."""
    single, two = tables.get("single_turbine"), tables.get("two_turbine")
    g1, g2 = _row(single, BASELINE_CASE), _row(two, BASELINE_CASE)
    if g1 is None and g2 is None:
        return []
    word = {"+": "up", "-": "down", "0": "not resolved"}
    out = [
        "**Fatigue loads (damage-equivalent loads by rainflow counting; Woehler exponent "
        f"m = {BLADE_WOEHLER:g} blade root, {TOWER_WOEHLER:g} thrust, {SHAFT_WOEHLER:g} "
        "shaft torque; N_eq = averaging time x 1 Hz).**"
        + (f" Greedy T1 (one turbine): {_greedy_loads(g1, 'T1')}." if g1 else "")
        + (f" Greedy T2 (behind T1): {_greedy_loads(g2, 'T2')}." if g2 else "")
    ]
    n_up = n_down = n_tot = 0
    for case in [c for c in CASE_NAMES if c != BASELINE_CASE]:
        parts = []
        for rows, turbine in ((single, "T1"), (two, "T2")):
            r = _row(rows, case)
            if r is None:
                continue
            for stem, name in _LOAD_WORDS:
                col = f"{stem}_{turbine}_pct"
                v = _verdict(r[col], r[col + "_se"])
                n_tot += 1
                n_up += v == "+"
                n_down += v == "-"
                parts.append(f"{turbine} {name} {_fmt(r, col)} ({word[v]})")
        if parts:
            out.append(f"- {case}: {'; '.join(parts)}.")
    out.append(
        f"Summary: of {n_tot} load changes, {n_up} are resolved increases and {n_down} "
        "resolved decreases."
    )
    for amp in ("2.5", "4"):
        d = _row(single, f"dic{amp}")
        if d is None:
            continue
        parts = []
        for helix in (f"ccw{amp}", f"cw{amp}"):
            h = _row(single, helix)
            if h is None:
                continue
            for stem, name in _LOAD_WORDS:
                col = f"{stem}_T1_pct"
                parts.append(f"{helix} {name} {_difference(h, d, col, 'helix', 'DIC')}")
        if parts:
            out.append(f"- A = {amp} deg, T1 helix minus DIC: {'; '.join(parts)}.")
    return out


def seed_agreement(rows: list[dict]) -> tuple[int, int, float, str]:
    """(agreeing pairs, pairs, largest difference in combined standard errors, where) over
    the seed table's quantities, comparing consecutive seeds."""
    n_pairs = n_agree = 0
    worst, where = 0.0, ""
    for row in rows:
        for _, column, label in SEED_QUANTITIES:
            keys = sorted(k for k in row if k.endswith("_" + column))
            for a, b in zip(keys, keys[1:], strict=False):
                diff = abs(float(row[a]) - float(row[b]))
                se = math.hypot(float(row[a + "_se"]), float(row[b + "_se"]))
                n_pairs += 1
                n_agree += diff <= SIGNIFICANCE_SE * se
                if se > 0 and diff / se > worst:
                    worst, where = diff / se, f"{row['case']} {label}"
    return n_agree, n_pairs, worst, where


def seed_consistency(tables: dict[str, Any]) -> list[str]:
    """Do the seeds agree within their bootstrap errors? (A check on the error bars: the
    bootstrap covers the sampling error of one inflow, the seeds sample other inflows.)"""
    rows = tables.get("seeds")
    if isinstance(rows, str) or not rows:
        return []
    n_agree, n_pairs, worst, where = seed_agreement(rows)
    if not n_pairs:
        return []
    return [
        f"Seeds agree within {SIGNIFICANCE_SE:g} combined standard errors in {n_agree} of "
        f"{n_pairs} comparisons (largest difference: {where}, {worst:.1f} standard "
        "errors). Where they do not, the spread between inflows is larger than one record's "
        "bootstrap error, and the pooled ± values understate the uncertainty."
    ]


def wake_rotation(runs: list[StudyRun]) -> list[str]:
    """Direction in which the wake centre at 3 D turns in Case I, seen from upstream."""
    out = []
    fe = 1.0 / excitation_period(BASELINE_STROUHAL)
    for run in select(runs, flow_set="caseI"):
        t = run.ds["time"].values[run.window]
        hub_y = 0.5 * domain_width(run.identity["grid"])
        rate = wake_rotation_rate(
            t, run.series(f"flow.{contracts.probe_output(3.0, 'wake_y')}"),
            run.series(f"flow.{contracts.probe_output(3.0, 'wake_z')}"), hub_y, HUB_HEIGHT,
        )
        sense = "counter-clockwise" if rate > 0 else "clockwise"
        out.append(
            f"- {run.identity['case']}: the wake centre at 3 D turns {sense} seen from "
            f"upstream (looking downstream), at {rate / (2 * math.pi):+.4f} Hz "
            f"(f_e = {fe:.4f} Hz; positive = counter-clockwise)."
        )
    return out


def inflow_lines(runs: list[StudyRun]) -> list[str]:
    """The inflow each seed's greedy single-turbine run saw, against the targets."""
    out = []
    for run in case_runs(runs, "1T", BASELINE_CASE):
        u, uu = run.plane("inflow_u"), run.plane("inflow_uu")
        if u is None or uu is None:
            continue
        stats = profile_statistics(u.astype(float), uu.astype(float))
        out.append(
            f"- Inflow as simulated (seed {run.identity['seed']}, greedy single-turbine run, "
            f"time mean after the spin-up, {UPSTREAM_D:g} D ahead of T1, averaged across the "
            "domain's width): hub "
            f"speed {stats.hub_speed:.2f} m/s (target 9.0), TI "
            f"{100 * stats.turbulence_intensity:.1f} % (target 5), shear exponent "
            f"{stats.shear_exponent:.3f} (power law fitted over the rotor span)."
        )
    return out


def timing_section(runs: list[StudyRun]) -> list[str]:
    """Wall time of the runs and where it went (per unit), from the runs' own figures."""
    lines = []
    groups: dict[str, list[StudyRun]] = {}
    for r in runs:
        groups.setdefault(f"{r.identity['flow_set']} {r.identity['layout']}", []).append(r)
    lines += [
        "",
        "| runs | n | simulated [s] | wall per run [s] | real-time factor | flow | "
        "turbines | controllers | master, recorder, start-up |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    cpu = 0.0
    for key, rs in sorted(groups.items()):
        walls = np.array([r.run_info.get("wall_time_s", np.nan) for r in rs])
        sim = np.array([r.run_info.get("simulated_time_s", np.nan) for r in rs])
        shares = {"flow": 0.0, "turbine": 0.0, "controller": 0.0}
        for r in rs:
            for unit, w in r.run_info.get("unit_wall_time_s", {}).items():
                kind = (
                    "flow"
                    if unit == "flow"
                    else "turbine"
                    if unit.endswith("_turbine")
                    else "controller"
                )
                shares[kind] += w
        wsum = float(np.nansum(walls))
        cpu += wsum
        rest = wsum - sum(shares.values())
        pct = {k: 100 * v / wsum for k, v in shares.items()} if wsum > 0 else shares
        lines.append(
            f"| {key} | {len(rs)} | {np.nanmean(sim):.0f} | {np.nanmean(walls):.0f} | "
            f"{np.nansum(sim) / wsum:.1f} | {pct['flow']:.0f} % | "
            f"{pct['turbine']:.0f} % | {pct['controller']:.0f} % | "
            f"{100 * rest / wsum:.0f} % |"
        )
    lines.append("")
    lines.append(f"Sum of the runs' wall times: {cpu / 60:.1f} process-minutes.")
    lines += ["", *warm_start_lines(runs)]
    return lines


def _fork_time(identity: dict[str, Any]) -> float:
    """The fork time of a run's identity [s] (RunSpec.fork_time)."""
    exchange = float(identity["base_step"]) * int(identity["flow_rate"])
    return math.floor(float(identity["spin_up"]) / exchange + 1e-9) * exchange


def warm_start_lines(runs: list[StudyRun]) -> list[str]:
    """What the warm start (study/warm_start.py) saved, or would save, by the runs' own wall
    times: a run's spin-up costs about its wall time times fork / simulated span (the LES
    step costs the same throughout), and one spin-up per inflow and layout is paid once."""
    forkable = [r for r in runs if not float(r.identity.get("snapshot_interval", 0.0))
                and _fork_time(r.identity) > 0.0
                and np.isfinite(r.run_info.get("wall_time_s", np.nan))]
    if not forkable:
        return []
    warm = [r for r in forkable if r.identity.get("warm_start")]
    groups: dict[tuple, list[float]] = {}
    for r in (warm or forkable):
        ident = r.identity
        fork, stop = _fork_time(ident), float(ident["stop_time"])
        span = stop - fork if ident.get("warm_start") else stop
        key = (ident["flow_set"], ident["layout"], ident["seed"], fork)
        groups.setdefault(key, []).append(float(r.run_info["wall_time_s"]) * fork / span)
    skipped = sum(sum(c) for c in groups.values())
    spent = sum(float(np.mean(c)) for c in groups.values())
    forks = sorted({k[3] for k in groups})
    at = ", ".join(f"{f:g}" for f in forks)
    if warm:
        return [f"**Warm start.** {len(warm)} runs forked at t = {at} s from {len(groups)} "
                "greedy spin-ups (one per seed and layout, `helix-cosim study "
                "--warm-start`); they skipped about "
                f"{skipped / 60:.1f} process-minutes of spin-up, the spin-ups cost about "
                f"{spent / 60:.1f}: {(skipped - spent) / 60:.1f} process-minutes saved (the "
                "study log and study.json give the measured figures)."]
    return [f"**Warm start: off.** Every run simulated its own spin-up. Forked from one "
            f"greedy spin-up per seed and layout (`--warm-start`, to t = {at} s), the "
            f"{len(forkable)} Case II and sweep runs would skip about {skipped / 60:.1f} "
            f"process-minutes and pay {spent / 60:.1f} for {len(groups)} spin-ups: about "
            f"{(skipped - spent) / 60:.1f} process-minutes saved (their own wall times "
            "times fork / stop time, before each run's restore of the restart file, "
            "docs/cosim.md \"Restart files\"). It is off by default because these "
            "records were made cold: a warm start changes what the averaging window sees "
            "(the case's controller starts at the fork, its wake still developing), so a "
            "warm-started study is another study (other run identities, its own records "
            "and report) and switching to it means rerunning every case."]


def _settings_section(settings: StudySettings, note: str) -> list[str]:
    g = RESOLUTIONS[settings.resolution]
    period = excitation_period(BASELINE_STROUHAL)
    return [
        f"- Resolution `{settings.resolution}`: {describe_resolution(g)}.",
        f"- Case II (turbulent, 9 m/s, TI 5 % target, Mann box through the fringe, seeds "
        f"{', '.join(map(str, settings.seeds))}; every case of a seed sees the same inflow): "
        f"spin-up {settings.spin_up:g} s excluded, then {settings.averaging:g} s averaged = "
        f"{settings.averaging / period:.1f} excitation periods at St 0.25 "
        f"(period {period:.1f} s).",
        f"- Case I (uniform laminar 9 m/s): {', '.join(settings.case1_cases)}, spin-up "
        f"{settings.case1_spin_up:g} s, then {settings.case1_periods:g} periods.",
        f"- Strouhal sweep: {', '.join(settings.sweep_cases)} at St "
        f"{', '.join(f'{s:g}' for s in sorted({*settings.strouhal_sweep, BASELINE_STROUHAL}))}"
        f" on one turbine, inflow seed {settings.seeds[0]} (same averaging window, so fewer "
        "periods at low St).",
        f"- Macro step {settings.base_step:g} s (turbines, controllers), flow every "
        f"{settings.flow_rate} steps ({settings.base_step * settings.flow_rate:g} s), "
        f"recording every {settings.record_interval:g} s.",
        "- Layouts: T1 at x = 3 D behind the inflow plane, centred in y; T2 5 D behind T1; "
        "only T1 is excited.",
        f"- Calibration / model state: {note or 'not stated'}.",
    ]


DEFINITIONS = """\
Definitions:
- Power: generator power; variance: time variance after the spin-up.
- Available wind energy at 3/5/7 D: the rotor-disk average of the **time-mean u^3** on a disk of
  the rotor's radius coaxial with T1 (the flow unit's `T1_probe_<d>D_u3`, 12 x 36 polar points),
  i.e. the mean streamwise flux of streamwise kinetic energy through that disk divided by
  rho/2; on the single-turbine layout.
- Pitch activity of T1 (absolute, all three blades pooled): mean |pitch rate|, pitch-rate
  variance, and the actuator duty cycle ADC = mean |pitch rate| / rate limit (10 deg/s),
  Bossanyi (2003).
- Damage-equivalent loads (DEL) of T1 and T2: blade-root out-of-plane moment (each blade's
  DEL, averaged over the three blades; Woehler exponent m = 10, glass-fibre composite), rotor
  thrust (the proxy of the tower-base fore-aft moment, thrust x hub height for a rigid tower;
  m = 4, welded steel) and low-speed-shaft aerodynamic torque (m = 4, steel): DEL =
  (sum n_i S_i^m / N_eq)^(1/m) over the rainflow ranges S_i and counts n_i (ASTM E1049-85,
  half cycles 0.5) of the record after the spin-up, N_eq = averaging time x 1 Hz; ranges only,
  no mean-load correction. docs/method.md ("Loads") gives the sources.
- Uncertainty (± values): standard error from a **paired moving-block bootstrap over time**
  (1000 replicates, block = one excitation period at St 0.25 = 79 s, the same blocks for the
  case and the baseline because both saw the same inflow). With ~10 blocks per run it is a
  rough figure; it covers the sampling error of a finite record of one inflow realisation, not
  the model error. With several inflow seeds the blocks are drawn within each seed and the
  seeds' resampled series pooled; the seed-to-seed table then shows whether one record's error
  covers the difference between inflows. A change is called resolved when it exceeds 2
  standard errors. For a DEL each replicate is the rainflow count of the resampled series
  (the blocks concatenated, their joints included), with the same blocks as the other columns.
"""


def _shown(path: Path) -> str:
    """``path`` relative to the working folder when it lies below it (the report is read in
    the repository, where an absolute path of the machine that wrote it means nothing)."""
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path.cwd())).as_posix()
    except ValueError:  # another drive (Windows)
        return str(path)


def _remove_stale(out_dir: Path, tables: dict[str, Any], figs: dict[str, Path]) -> None:
    """Delete the tables and figures of an earlier report that this one did not write (a
    figure of other runs next to this report's tables would mislead); the folder belongs to
    the generator, and only its top-level .png/.csv/.md files are touched."""
    keep = {Path(p).name for p in figs.values()}
    keep |= {f"{n}.{ext}" for n, rows in tables.items() if not isinstance(rows, str)
             for ext in ("csv", "md")}  # fmt: skip
    for path in out_dir.iterdir():
        if path.is_file() and path.suffix in (".png", ".csv", ".md") and path.name not in keep:
            path.unlink()


def _farm_sections(md: dict[str, str]) -> list[str]:
    """A section per row layout beyond two turbines that has a table (``--layouts row3``)."""
    out = []
    for layout, n in LAYOUTS.items():
        name = farm_table_name(layout)
        if n <= 2 or name not in md:
            continue
        out += [
            f"## A row of {n} turbines 5 D apart (Case II, layout `{layout}`), relative to "
            "greedy",
            "",
            md[name],
            f"CSV: `docs/study/{name}.csv` (absolute mean powers `power_<T>_MW` and DELs of "
            "every turbine as well).",
            "",
        ]
    return out


def _missing_lines(missing: list[str], expected: int) -> list[str]:
    """The warning of a study in progress: which runs have no record yet."""
    if not missing:
        return []
    return [
        f"> **Study in progress: {expected - len(missing)} of {expected} runs recorded.** "
        "Tables and figures use the recorded runs only; rows or figures whose runs are "
        f"missing are absent. Missing: {', '.join(missing)}. Run the study's command "
        "below to compute them (finished runs are kept).",
        "",
    ]


def analyze_study(records: Path, docs_dir: Path, note: str = "") -> Path:
    """Tables, figures and ``docs_dir/study.md`` from the compact records in ``records``
    (:mod:`helix_cosim.study.records`; the folder's study.json names the settings and the
    runs expected); returns the report path. Figures and tables go to ``docs_dir/study/``.
    A study still in progress gets a report of the runs recorded so far, which says which
    runs are missing."""
    records, docs_dir = Path(records), Path(docs_dir)
    study = read_study_file(records)
    settings = StudySettings.from_dict(study["settings"])
    note = note or study.get("note", "")
    runs = [r for r in read_records(records / "runs") if r.meta.get("run_id") in study["run_ids"]]
    missing = sorted(set(study["run_ids"]) - {r.meta.get("run_id") for r in runs})
    out_dir = docs_dir / "study"
    out_dir.mkdir(parents=True, exist_ok=True)
    tables = build_tables(runs, settings.sweep_cases)
    floris_lines = floris_side_by_side(tables, runs)
    two = tables.get("two_turbine")
    has_floris = bool(two) and not isinstance(two, str) and "floris_power_T1_pct" in two[0]
    md = write_tables(tables, out_dir)
    figs = all_figures(
        runs,
        {k: v for k, v in tables.items() if not isinstance(v, str)},
        out_dir,
        settings.averaging,
        settings.case1_cases,
    )
    _remove_stale(out_dir, tables, figs)

    def fig(key: str, caption: str) -> list[str]:
        if key not in figs:
            return [f"*Figure not available ({caption}).*", ""]
        rel = os.path.relpath(figs[key], docs_dir)
        return [f"![{caption}]({rel})", "", f"*{caption}*", ""]

    lines = [
        "# Helix study: results",
        "",
        "Generated by `helix-cosim study` (`helix_cosim.study`) from the compact run records "
        f"in `{_shown(records)}` ({describe_sources(runs)}); do not edit by hand. Method and "
        "hypotheses: docs/method.md.",
        "",
        *_missing_lines(missing, len(study["run_ids"])),
        "## Set-up",
        *_settings_section(settings, note),
        *inflow_lines(runs),
        "",
        "Reproduce (resumable; finished runs are kept): `helix-cosim study --resolution "
        f"{settings.resolution} --spin-up {settings.spin_up:g} --averaging "
        f"{settings.averaging:g} --seeds {' '.join(map(str, settings.seeds))} --strouhal "
        f"{' '.join(f'{x:g}' for x in settings.strouhal_sweep)} --sweep-cases "
        f"{' '.join(settings.sweep_cases)} --case1-periods "
        f"{settings.case1_periods:g}"
        + ("" if tuple(settings.layouts) == ("1T", "2T")
           else f" --layouts {' '.join(settings.layouts)}")
        + "` (or `python orchestrator/study.py ...`); "
        "`--no-run` rewrites tables, figures and this page from the records. The runs "
        "execute on Dask: a local cluster of one single-threaded worker per core "
        "(`--workers N`), or an existing cluster with `--scheduler tcp://HOST:PORT` whose "
        "workers see the study folder at the same path (README, \"The helix study\"). A grid "
        "of strategy x pitch amplitude x Strouhal number with its farm-power map: "
        "`helix-cosim sweep`.",
        "",
        DEFINITIONS,
        "## Single turbine (Case II), relative to greedy",
        "",
        md.get("single_turbine", ""),
        "CSV: `docs/study/single_turbine.csv` (percent columns `<q>_pct`, standard errors "
        "`<q>_pct_se`, absolute `power_T1_MW`, DELs `del_blade_T1_MNm`, `del_thrust_T1_MN`, "
        "`del_shaft_T1_MNm` and pitch activity).",
        "",
        "## Two turbines 5 D apart (Case II), relative to greedy",
        "",
        md.get("two_turbine", ""),
        "CSV: `docs/study/two_turbine.csv` (absolute mean powers `power_<T>_MW` and DELs "
        "`del_<q>_<T>_MNm` / `_MN` of T1 and T2 as well"
        + ("; FLORIS's changes `floris_power_<T>_pct`, T = T1, T2, total" if has_floris
           else "")
        + ").",
        "",
        *floris_lines,
        *([""] if floris_lines else []),
        *_farm_sections(md),
        "## Strouhal sweep (Case II, one turbine), relative to greedy",
        "",
        md.get("strouhal_sweep", ""),
        "## Seed to seed (Case II), each inflow seed on its own, relative to greedy",
        "",
        md.get("seeds", ""),
        *seed_consistency(tables),
        "",
        "## What the numbers say",
        "",
        *hypothesis_wake_recovery(tables),
        "",
        *hypothesis_variations(tables),
        "",
        *hypothesis_pitch_activity(tables),
        "",
        *farm_summary(tables),
        "",
        *loads_summary(tables),
        "",
        *helix_direction(tables),
        "",
        *closed_loop_summary(tables),
        "",
        *sweep_summary(tables),
        "",
        "**Direction of the helix (Case I).** CCW/CW name the pitch-frequency rule "
        "(CCW: blade pitch at f_r + f_e); the measured turning of the wake centre:",
        *wake_rotation(runs),
        "",
        "## Figures",
        "",
        *fig("wake_phases", "Case I: u at 3 D at eight instants of one excitation period"),
        *fig("moments", "MBC tilt and yaw moments of the helix turbine"),
        *fig("mean_change_2.5", "Time-mean velocity change vs greedy, A = 2.5 deg"),
        *fig("mean_change_4", "Time-mean velocity change vs greedy, A = 4 deg"),
        *fig("series_2.5", "Power and thrust of both turbines, A = 2.5 deg"),
        *fig("series_4", "Power and thrust of both turbines, A = 4 deg"),
        *fig("farm_energy", "Farm energy per strategy"),
        *fig("strouhal", "Strouhal sweep: wake velocity at 3, 5, 7 D"),
        "## Run time",
        "",
        *timing_section(runs),
        "",
    ]
    report = docs_dir / "study.md"
    report.write_text("\n".join(lines))
    return report
