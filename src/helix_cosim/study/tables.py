"""The study's tables: per case, relative to the greedy baseline, with bootstrap errors.

* Single-turbine table (``single_turbine.csv/.md``): mean power, variance of power and of
  thrust of T1, damage-equivalent loads (DEL) of T1, available wind energy in the wake at 3,
  5, 7 D (the rotor-disk average of the time-mean u^3, i.e. the mean streamwise
  kinetic-energy flux through a disk coaxial with the rotor divided by rho/2), all in percent
  versus greedy; pitch activity of T1 in absolute numbers (mean |pitch rate|, pitch-rate
  variance, actuator duty cycle).
* Two-turbine table (``two_turbine.csv/.md``): mean power of T1, T2 and the farm, variance of
  power and thrust and the DELs of both turbines, in percent versus greedy; with FLORIS
  installed, the same power changes in FLORIS's emgauss model as well
  (:mod:`helix_cosim.study.floris_compare`, columns ``floris_power_<T>_pct``, NaN where
  FLORIS has no model of the case).
* Strouhal sweep (``strouhal_sweep.csv/.md``): wake energy and mean disk velocity at 3, 5,
  7 D versus greedy for each swept case (DIC by default) and Strouhal number.
* Seed to seed (``seeds.csv/.md``, with two or more inflow seeds): the main quantities of
  each seed on its own, to check the bootstrap error against the spread between inflows.

Every ``<q>_pct`` column has a ``<q>_pct_se`` column: the standard error from the paired
moving-block bootstrap of :mod:`helix_cosim.study.metrics`, block = one excitation period at
St 0.25 (79 s: longer than the hub-height integral time scale of the inflow, ~20 s for a
150 m Mann length at 9 m/s, and it keeps whole excitation cycles together).

CSV columns (``<T>`` = T1, and T2 in the two-turbine table):

* ``case``; the percent changes ``<q>_pct`` with ``<q>_pct_se``: ``power_<T>``,
  ``power_total`` (farm), ``var_power_<T>``, ``var_thrust_<T>``, ``energy_<d>`` and
  (sweep) ``u_<d>`` with d = 3D, 5D, 7D, and the DELs (:mod:`helix_cosim.study.loads`)
  ``del_blade_<T>`` (blade-root out-of-plane moment, mean of the three blades' DELs,
  m = 10), ``del_thrust_<T>`` (rotor thrust, the proxy of the tower-base fore-aft moment,
  m = 4), ``del_shaft_<T>`` (low-speed-shaft aerodynamic torque, m = 4);
* ``n_seeds``: the inflow seeds pooled;
* absolute, per case: ``power_<T>_MW``, ``power_total_MW``; the DELs ``del_blade_<T>_MNm``,
  ``del_thrust_<T>_MN``, ``del_shaft_<T>_MNm`` (N_eq = averaging time x 1 Hz); pitch activity
  ``pitch_rate_mean_abs_T1_deg_s``, ``pitch_rate_var_T1_deg2_s2``, ``duty_cycle_T1_percent``;
* (sweep) ``strouhal``; (seeds) ``s<seed>_<q>_pct`` and ``s<seed>_<q>_pct_se``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from helix_cosim import contracts
from helix_cosim.study.cases import (
    BASELINE_CASE,
    BASELINE_STROUHAL,
    CASE_NAMES,
    LAYOUTS,
    excitation_period,
)
from helix_cosim.study.data import StudyRun, case_runs, select
from helix_cosim.study.loads import (
    BLADE_WOEHLER,
    REFERENCE_FREQUENCY,
    SHAFT_WOEHLER,
    TOWER_WOEHLER,
    damage_sum,
    equivalent_cycles,
    relative_del,
)
from helix_cosim.study.metrics import (
    actuator_duty_cycle,
    mean_abs_rate,
    rate_variance,
    relative_change,
)

PROBE_DISTANCES = tuple(f"{d:g}D" for d in contracts.PROBE_DISTANCES)  # column labels


@dataclass(frozen=True)
class Relative:
    """A percent-change column: statistic of a series provided by ``get``."""

    column: str
    get: Callable[[StudyRun], np.ndarray]
    statistic: str
    label: str


def _signal(name: str) -> Callable[[StudyRun], np.ndarray]:
    return lambda run: run.series(name)


def _probe_signal(distance: str, quantity: str) -> str:
    """The recorded series of the flow unit's probe ``distance`` ("3D") behind T1."""
    return f"flow.{contracts.probe_output(float(distance.removesuffix('D')), quantity)}"


def _turbine_names(n: int) -> list[str]:
    return [f"T{i + 1}" for i in range(n)]


def _farm_power_of(n: int) -> Callable[[StudyRun], np.ndarray]:
    """Sum of the generator powers of T1..Tn [W]."""

    def farm(run: StudyRun) -> np.ndarray:
        return sum(run.series(f"{t}_turbine.generator_power") for t in _turbine_names(n))

    return farm



def farm_relative(n: int) -> list[Relative]:
    """The percent columns of a row of ``n`` turbines: the power of each and of the farm,
    then the variances of power and thrust of each."""
    names = _turbine_names(n)
    return [
        *[Relative(f"power_{t}_pct", _signal(f"{t}_turbine.generator_power"), "mean",
                   f"power {t}") for t in names],
        Relative("power_total_pct", _farm_power_of(n), "mean", "power farm"),
        *[Relative(f"var_power_{t}_pct", _signal(f"{t}_turbine.generator_power"), "var",
                   f"var power {t}") for t in names],
        *[Relative(f"var_thrust_{t}_pct", _signal(f"{t}_turbine.thrust"), "var",
                   f"var thrust {t}") for t in names],
    ]  # fmt: skip


SINGLE_RELATIVE = [
    Relative("power_T1_pct", _signal("T1_turbine.generator_power"), "mean", "power T1"),
    Relative("var_power_T1_pct", _signal("T1_turbine.generator_power"), "var", "var power T1"),
    Relative("var_thrust_T1_pct", _signal("T1_turbine.thrust"), "var", "var thrust T1"),
    *[
        Relative(f"energy_{d}_pct", _signal(_probe_signal(d, "u3")), "mean", f"energy {d}")
        for d in PROBE_DISTANCES
    ],
]
TWO_RELATIVE = farm_relative(2)


@dataclass(frozen=True)
class Load:
    """A damage-equivalent-load column: the mean of the DELs of ``signals`` (the three
    blades, or one signal) with Woehler exponent ``m``, absolute in ``unit`` (MNm or MN)."""

    column: str
    signals: tuple[str, ...]
    m: float
    unit: str
    label: str


def turbine_loads(turbine: str) -> list[Load]:
    """The DEL columns of one turbine: blade root (out-of-plane), thrust (the tower-base
    fore-aft moment's proxy: thrust x hub height for a rigid tower), shaft torque."""
    u = f"{turbine}_turbine"
    return [
        Load(f"del_blade_{turbine}", tuple(f"{u}.root_moment_oop_{b}" for b in (1, 2, 3)),
             BLADE_WOEHLER, "MNm", f"DEL blade root {turbine}"),
        Load(f"del_thrust_{turbine}", (f"{u}.thrust",), TOWER_WOEHLER, "MN",
             f"DEL thrust {turbine}"),
        Load(f"del_shaft_{turbine}", (f"{u}.aero_torque",), SHAFT_WOEHLER, "MNm",
             f"DEL shaft torque {turbine}"),
    ]  # fmt: skip


def farm_loads(n: int) -> list[Load]:
    """The DEL columns of T1..Tn."""
    return [load for t in _turbine_names(n) for load in turbine_loads(t)]


SINGLE_LOADS = turbine_loads("T1")
TWO_LOADS = farm_loads(2)
SWEEP_RELATIVE = [
    *[
        Relative(f"energy_{d}_pct", _signal(_probe_signal(d, "u3")), "mean", f"energy {d}")
        for d in PROBE_DISTANCES
    ],
    *[
        Relative(f"u_{d}_pct", _signal(_probe_signal(d, "u")), "mean", f"u {d}")
        for d in PROBE_DISTANCES
    ],
]


def max_pitch_rate(run: StudyRun) -> float:
    """The T1 actuator's rate limit [rad/s]: the run's parameter, else the turbine data."""
    params = run.run_info.get("units", {}).get("T1_turbine", {}).get("parameters", {})
    if "actuator_max_rate" in params:
        return float(params["actuator_max_rate"])
    from helix_cosim.turbine.properties import load_turbine

    return float(load_turbine("dtu10mw").actuator_max_rate)


def bootstrap_block(run: StudyRun) -> int:
    """Bootstrap block [samples]: one excitation period at St 0.25."""
    dt = float(run.identity["record_interval"])
    return max(1, int(round(excitation_period(BASELINE_STROUHAL) / dt)))


def _relative_row(
    cases: list[StudyRun],
    bases: list[StudyRun],
    specs: list[Relative],
    loads: Sequence[Load] = (),
) -> dict[str, float]:
    """The percent columns of one case (``specs``, then the DELs of ``loads``) against the
    baseline, on the seeds both have, each series cut to the shorter of the pair."""
    seeds = sorted({r.identity["seed"] for r in cases} & {r.identity["seed"] for r in bases})
    if not seeds:
        raise ValueError("no seed with both the case and the baseline")
    c = [next(r for r in cases if r.identity["seed"] == s) for s in seeds]
    b = [next(r for r in bases if r.identity["seed"] == s) for s in seeds]
    block = bootstrap_block(b[0])
    row: dict[str, float] = {}
    for spec in specs:
        xs, ys = [spec.get(r) for r in c], [spec.get(r) for r in b]
        n = [min(x.size, y.size) for x, y in zip(xs, ys, strict=True)]
        pct, se = relative_change(
            [x[:k] for x, k in zip(xs, n, strict=True)],
            [y[:k] for y, k in zip(ys, n, strict=True)],
            spec.statistic,
            block=block,
        )
        row[spec.column] = pct
        row[spec.column + "_se"] = se
    for load in loads:
        xs = [[r.series(name) for name in load.signals] for r in c]
        ys = [[r.series(name) for name in load.signals] for r in b]
        n = [min(x.size for x in (*xc, *yb)) for xc, yb in zip(xs, ys, strict=True)]
        pct, se = relative_del(
            [[x[:k] for x in xc] for xc, k in zip(xs, n, strict=True)],
            [[y[:k] for y in yb] for yb, k in zip(ys, n, strict=True)],
            load.m,
            block=block,
        )
        row[load.column + "_pct"] = pct
        row[load.column + "_pct_se"] = se
    row["n_seeds"] = float(len(seeds))
    return row


def _del_columns(runs: list[StudyRun], loads: Sequence[Load]) -> dict[str, float]:
    """Absolute DELs [MN m or MN] of the runs (seeds pooled: damage summed over the seeds,
    N_eq of their total averaging time at the reference frequency)."""
    out = {}
    for load in loads:
        dels = []
        for name in load.signals:
            series = [r.series(name) for r in runs]
            duration = sum(x.size * float(r.identity["record_interval"])
                           for x, r in zip(series, runs, strict=True))  # fmt: skip
            damage = sum(damage_sum(x, load.m) for x in series)
            n_eq = equivalent_cycles(duration, REFERENCE_FREQUENCY)
            dels.append((damage / n_eq) ** (1.0 / load.m))
        out[f"{load.column}_{load.unit}"] = float(np.mean(dels)) / 1e6
    return out


def _pitch_columns(runs: list[StudyRun]) -> dict[str, float]:
    rates = np.concatenate([r.pitch_rates("T1").ravel() for r in runs])
    deg = math.degrees(1.0)
    return {
        "pitch_rate_mean_abs_T1_deg_s": mean_abs_rate(rates) * deg,
        "pitch_rate_var_T1_deg2_s2": rate_variance(rates) * deg**2,
        "duty_cycle_T1_percent": 100.0 * actuator_duty_cycle(rates, max_pitch_rate(runs[0])),
    }


def _mean_mw(runs: list[StudyRun], get: Callable[[StudyRun], np.ndarray]) -> float:
    return float(np.mean(np.concatenate([get(r) for r in runs]))) / 1e6


def _case_table(
    runs: list[StudyRun],
    layout: str,
    specs: list[Relative],
    loads: Sequence[Load],
    absolute: Callable[[list[StudyRun]], dict[str, float]],
) -> list[dict[str, float | str]]:
    """Rows (one per case present, in the order of CASE_NAMES) of the Case II table of
    ``layout``: the ``specs`` and the DELs of ``loads`` relative to greedy, then the
    ``absolute`` columns and the absolute DELs."""
    base = case_runs(runs, layout, BASELINE_CASE)
    if not base:
        name = {"1T": "single-turbine", "2T": "two-turbine"}.get(layout, f"{layout} farm")
        raise ValueError(f"{name} table: the greedy baseline run is missing")
    rows: list[dict[str, float | str]] = []
    for case in CASE_NAMES:
        sel = case_runs(runs, layout, case)
        if sel:
            rows.append(
                {
                    "case": case,
                    **_relative_row(sel, base, specs, loads),
                    **absolute(sel),
                    **_del_columns(sel, loads),
                }
            )
    return rows


def single_turbine_table(runs: list[StudyRun], loads: bool = True) -> list[dict[str, float | str]]:
    """Rows of the single-turbine table (relative columns, T1 power [MW], pitch activity,
    and with ``loads`` T1's DELs)."""
    return _case_table(
        runs,
        "1T",
        SINGLE_RELATIVE,
        SINGLE_LOADS if loads else (),
        lambda sel: {
            "power_T1_MW": _mean_mw(sel, _signal("T1_turbine.generator_power")),
            **_pitch_columns(sel),
        },
    )


def farm_table(runs: list[StudyRun], layout: str,
               loads: bool = True) -> list[dict[str, float | str]]:  # fmt: skip
    """Rows of the table of a row layout (relative columns, mean powers [MW], and with
    ``loads`` every turbine's DELs)."""
    n = LAYOUTS[layout]
    return _case_table(
        runs,
        layout,
        farm_relative(n),
        farm_loads(n) if loads else (),
        lambda sel: {
            **{f"power_{t}_MW": _mean_mw(sel, _signal(f"{t}_turbine.generator_power"))
               for t in _turbine_names(n)},
            "power_total_MW": _mean_mw(sel, _farm_power_of(n)),
        },  # fmt: skip
    )


def two_turbine_table(runs: list[StudyRun], loads: bool = True) -> list[dict[str, float | str]]:
    """Rows of the two-turbine table (relative columns, mean powers [MW], and with
    ``loads`` both turbines' DELs)."""
    return farm_table(runs, "2T", loads)


def strouhal_sweep_table(
    runs: list[StudyRun], sweep_cases: tuple[str, ...]
) -> list[dict[str, float | str]]:
    """Rows (per sweep case, one per Strouhal number, ascending) of the Strouhal sweep on the
    single turbine."""
    base = case_runs(runs, "1T", BASELINE_CASE)
    rows: list[dict[str, float | str]] = []
    for case in sweep_cases:
        sweep = select(runs, flow_set="caseII", layout="1T", case=case)
        if not base or not sweep:
            continue
        groups = {
            st: [r for r in sweep if abs(float(r.identity["strouhal"]) - st) < 1e-9]
            for st in sorted({float(r.identity["strouhal"]) for r in sweep})
        }
        # every Strouhal number on the same inflows (the sweep runs on the first seed only,
        # the St 0.25 case on all seeds)
        seeds = set.intersection(*({r.identity["seed"] for r in g} for g in groups.values()))
        for st, group in groups.items():
            row: dict[str, float | str] = {"case": case, "strouhal": st}
            row.update(
                _relative_row(
                    [r for r in group if r.identity["seed"] in seeds],
                    [r for r in base if r.identity["seed"] in seeds],
                    SWEEP_RELATIVE,
                )
            )
            rows.append(row)
    return rows


#: the quantities compared seed by seed: (table, column, header label)
SEED_QUANTITIES = (
    ("two_turbine", "power_total_pct", "farm power"),
    ("two_turbine", "power_T2_pct", "T2 power"),
    ("single_turbine", "energy_5D_pct", "energy 5D"),
    ("single_turbine", "var_thrust_T1_pct", "var thrust T1"),
)


def case_seeds(runs: list[StudyRun]) -> list[int]:
    """The Case II inflow seeds present in ``runs``."""
    return sorted({int(r.identity["seed"]) for r in select(runs, flow_set="caseII")})


def seed_table(runs: list[StudyRun]) -> list[dict[str, float | str]]:
    """Rows (one per case) with the SEED_QUANTITIES of each seed on its own (columns
    ``s<seed>_<q>`` and their bootstrap errors), empty with fewer than two seeds: shows
    whether one seed's block-bootstrap error covers the difference between inflows."""
    seeds = case_seeds(runs)
    if len(seeds) < 2:
        return []
    per_seed = {}
    for seed in seeds:
        own = [r for r in runs if r.identity["seed"] == seed]
        per_seed[seed] = {
            # the seed table compares no loads: their bootstrap would cost time for nothing
            "single_turbine": single_turbine_table(own, loads=False),
            "two_turbine": two_turbine_table(own, loads=False),
        }
    rows: list[dict[str, float | str]] = []
    for case in CASE_NAMES:
        if case == BASELINE_CASE:
            continue
        row: dict[str, float | str] = {"case": case}
        for table, column, _ in SEED_QUANTITIES:
            for seed in seeds:
                match = [r for r in per_seed[seed][table] if r["case"] == case]
                if not match:
                    break
                row[f"s{seed}_{column}"] = match[0][column]
                row[f"s{seed}_{column}_se"] = match[0][column + "_se"]
        if len(row) > 1:
            rows.append(row)
    return rows


def seed_headers(rows: list[dict[str, float | str]]) -> dict[str, str]:
    """Markdown headers of :func:`seed_table`'s rows."""
    headers = {"case": "case"}
    for key in rows[0] if rows else ():
        if key == "case" or key.endswith("_se"):
            continue
        seed, column = key.split("_", 1)
        label = next(lab for _, c, lab in SEED_QUANTITIES if c == column)
        headers[key] = f"{label} {seed} [%]"
    return headers


def write_csv(rows: list[dict[str, float | str]], path: Path) -> Path:
    """Rows as CSV (columns in the order of the first row; floats with 6 significant
    digits)."""
    if not rows:
        raise ValueError(f"no rows for {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = list(rows[0])
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for row in rows:
            w.writerow([f"{row[c]:.6g}" if isinstance(row[c], float) else row[c] for c in columns])
    return path


#: the two-turbine table's FLORIS column (study.floris_compare): its Markdown cell shows the
#: CSV columns ``floris_power_T1_pct``, ``floris_power_T2_pct``, ``floris_power_total_pct``
FLORIS_COLUMN = "floris_emgauss"
FLORIS_HEADER = "FLORIS emgauss T1 / T2 / farm [%]"


def _floris_cell(row: dict[str, float | str]) -> str:
    values = [float(row[f"floris_power_{t}_pct"]) for t in ("T1", "T2", "total")]
    if not all(math.isfinite(v) for v in values):
        return "n/a"
    return " / ".join(f"{v:+.1f}" for v in values)


def _cell(row: dict[str, float | str], column: str) -> str:
    if column == FLORIS_COLUMN:
        return _floris_cell(row)
    v = row[column]
    if isinstance(v, str):
        return v
    if column.endswith("_pct") and column + "_se" in row:
        se = float(row[column + "_se"])
        if not math.isfinite(se):
            return f"{v:+.1f}"
        d = 2 if se < 0.1 else 1  # small errors (paired, same inflow) keep two decimals
        return f"{v:+.{d}f} ± {se:.{d}f}"
    if abs(v) < 1e-6:  # round-off of an idle actuator (greedy, SIC)
        return "0"
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def markdown_table(rows: list[dict[str, float | str]], headers: dict[str, str]) -> str:
    """A Markdown table of ``headers`` (column -> header text); percent columns show
    "estimate ± standard error"."""
    cols = list(headers)
    lines = [
        "| " + " | ".join(headers[c] for c in cols) + " |",
        "|" + "|".join("---" for _ in cols) + "|",
    ]
    lines += ["| " + " | ".join(_cell(r, c) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


SINGLE_HEADERS = {
    "case": "case",
    "power_T1_pct": "power T1 [%]",
    "var_power_T1_pct": "var power T1 [%]",
    "var_thrust_T1_pct": "var thrust T1 [%]",
    **{f"{load.column}_pct": f"{load.label} [%]" for load in SINGLE_LOADS},
    "energy_3D_pct": "energy 3D [%]",
    "energy_5D_pct": "energy 5D [%]",
    "energy_7D_pct": "energy 7D [%]",
    "pitch_rate_mean_abs_T1_deg_s": "mean abs pitch rate [deg/s]",
    "pitch_rate_var_T1_deg2_s2": "var pitch rate [deg²/s²]",
    "duty_cycle_T1_percent": "ADC [%]",
}
def farm_headers(n: int) -> dict[str, str]:
    """Markdown headers of the table of a row of ``n`` turbines."""
    return {
        "case": "case",
        **{spec.column: f"{spec.label} [%]" for spec in farm_relative(n)},
        **{f"{load.column}_pct": f"{load.label} [%]" for load in farm_loads(n)},
    }


TWO_HEADERS = farm_headers(2)
SWEEP_HEADERS = {
    "case": "case",
    "strouhal": "St",
    **{f"u_{d}_pct": f"u {d} [%]" for d in PROBE_DISTANCES},
    **{f"energy_{d}_pct": f"energy {d} [%]" for d in PROBE_DISTANCES},
}


def build_tables(runs: list[StudyRun], sweep_cases: tuple[str, ...]) -> dict[str, list | str]:
    """{table name: rows}, or {table name: reason} where the runs do not allow the table."""
    out: dict[str, list | str] = {}
    farms = sorted({r.identity["layout"] for r in runs} - {"1T", "2T"},
                   key=lambda lay: LAYOUTS.get(lay, 0))  # fmt: skip
    for name, make in (
        ("single_turbine", single_turbine_table),
        ("two_turbine", two_turbine_table),
        *[(farm_table_name(lay), lambda rs, lay=lay: farm_table(rs, lay)) for lay in farms
          if lay in LAYOUTS],
        ("strouhal_sweep", lambda rs: strouhal_sweep_table(rs, sweep_cases)),
        ("seeds", seed_table),
    ):
        try:
            rows = make(runs)
        except ValueError as exc:
            out[name] = str(exc)
            continue
        out[name] = rows if rows else ("one inflow seed only" if name == "seeds" else "no runs")
    return out


def farm_table_name(layout: str) -> str:
    """The table (and file) name of a row layout beyond two turbines: ``farm_<layout>``."""
    return f"farm_{layout}"


TABLE_HEADERS = {
    "single_turbine": SINGLE_HEADERS,
    "two_turbine": TWO_HEADERS,
    "strouhal_sweep": SWEEP_HEADERS,
    **{farm_table_name(lay): farm_headers(n) for lay, n in LAYOUTS.items() if n > 2},
}


def write_tables(tables: dict[str, list | str], out_dir: Path) -> dict[str, str]:
    """Write each table as ``<name>.csv`` and ``<name>.md`` into ``out_dir``; returns
    {table name: Markdown text} (a note where the table is not available)."""
    md: dict[str, str] = {}
    for name, rows in tables.items():
        if isinstance(rows, str):
            md[name] = f"*Not available: {rows}.*\n"
            continue
        write_csv(rows, out_dir / f"{name}.csv")
        headers = TABLE_HEADERS[name] if name in TABLE_HEADERS else seed_headers(rows)
        if "floris_power_T1_pct" in rows[0]:  # the FLORIS side-by-side, after the farm power
            items = list(headers.items())
            at = [c for c, _ in items].index("power_total_pct") + 1
            headers = dict([*items[:at], (FLORIS_COLUMN, FLORIS_HEADER), *items[at:]])
        md[name] = markdown_table(rows, headers)
        (out_dir / f"{name}.md").write_text(md[name])
    return md
