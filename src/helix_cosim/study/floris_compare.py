"""An engineering-model side-by-side: the two-turbine cases in FLORIS v4 (empirical Gaussian
wake model, "emgauss", with its active-wake-mixing term for the helix).

A comparison, not a target: nothing of our models is adjusted toward these numbers.

Set-up (stated in the report by :func:`setup_lines`):

* Turbine: the DTU 10 MW of our package data, its power and thrust curve from **our own
  steady BEM** (:func:`helix_cosim.turbine.steady.steady_operating_point`, the rotor the
  turbine FMU runs): region 1.5/2 under the k_opt omega^2 torque law at fine pitch, and above
  rated the collective pitch that holds the rated aerodynamic power at rated rotor speed.
  FLORIS's power is the generator power, aerodynamic power x generator efficiency (what the
  study records). Hub height and rotor diameter from ``data/dtu10mw/turbine.toml``.
* Layout: T1 and T2 on one line along the wind, ROW_SPACING_D (5 D) apart.
* Inflow: hub speed, turbulence intensity and power-law shear exponent measured upstream of
  T1 in the study's greedy single-turbine runs (:mod:`helix_cosim.study.inflow`, mean over the
  seeds), else the study's targets. FLORIS's emgauss ignores the ambient TI unless its
  ``atmospheric_ti_gain`` is non-zero (0 in FLORIS's defaults, kept here).
* Cases: greedy (FLORIS's "cosine-loss" operation model, no yaw); SIC as derating (FLORIS's
  "simple-derating" model: T1's power setpoint is the greedy power times the ratio of our
  steady BEM's power with the pitch offset to that without; FLORIS then lowers Ct in
  proportion); helix CCW/CW with FLORIS's "awc" operation model (amplitude in degrees, the
  frequency f_e = St U / D). DIC has no steady model in FLORIS (its AWC model implements the
  helix only) and the closed-loop helix has no fixed pitch amplitude: both ``n/a``.
* FLORIS's helix term depends on the amplitude only: the wake-expansion rate grows by
  A^awc_wake_exp / awc_wake_denominator (A in degrees), the frequency is stored but unused
  (FLORIS 4.7), and there is no sense of rotation, so CCW and CW get the same numbers. The
  helix turbine's own power and thrust loss uses FLORIS's fit P = P0 (1 - (b + c P0) A^a); no
  fit exists for the DTU 10 MW, so the coefficients of FLORIS's IEA 10 MW definition (the
  library turbine of the same rating) are used.

Sources (facts read from FLORIS 4.7, NREL, https://github.com/NREL/floris): the emgauss
documentation page "Empirical Gaussian model"; the helix wake term
``awc_added_wake_mixing`` in ``floris/core/wake_velocity/empirical_gauss.py``; the helix
turbine model ``AWCTurbine`` and the derating model ``SimpleDeratingTurbine`` in
``floris/core/turbine/operation_models.py``; the IEA 10 MW fit in
``floris/turbine_library/iea_10MW.yaml``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from helix_cosim.study.cases import (
    BASELINE_CASE,
    BASELINE_STROUHAL,
    CONTROL_CASES,
    ROW_SPACING_D,
    TURBULENCE_INTENSITY,
    WIND_SPEED,
)

#: FLORIS wake model set-up: the empirical Gaussian velocity and deflection models, the
#: wake-induced-mixing turbulence model, sum-of-squares combination (FLORIS's emgauss example)
WAKE_MODELS = {
    "velocity_model": "empirical_gauss",
    "deflection_model": "empirical_gauss",
    "turbulence_model": "wake_induced_mixing",
    "combination_model": "sosfs",
}
#: FLORIS's IEA 10 MW helix fit (floris/turbine_library/iea_10MW.yaml): P = P0 (1 - (b + c
#: P0 [W]) A^a), likewise Ct; used for want of a DTU 10 MW fit
HELIX_TURBINE_FIT = {
    "helix_a": 1.719,
    "helix_power_b": 4.823e-03,
    "helix_power_c": 2.314e-10,
    "helix_thrust_b": 1.157e-03,
    "helix_thrust_c": 1.167e-04,
}
#: wind speeds of the turbine table [m/s]: cut-in to cut-out (data/dtu10mw/turbine.toml),
#: every 0.5 m/s up to rated (where the study's turbines operate), every 1 m/s above
CURVE_SPEEDS = np.concatenate([np.arange(4.0, 11.51, 0.5), np.arange(12.0, 25.01, 1.0)])
#: the cases FLORIS cannot represent, with the reason (footnote of the table)
NO_MODEL = {
    "dic": "FLORIS has no steady model of dynamic induction control (its AWC operation model "
    "implements the helix only)",
    "helix_closed_loop": "the closed-loop helix has no fixed pitch amplitude to give FLORIS",
}


def floris_version() -> str | None:
    """The installed FLORIS version, or None when FLORIS is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        import floris  # noqa: F401
    except ImportError:
        return None
    try:
        return version("floris")
    except PackageNotFoundError:  # imported from a source tree without metadata
        return "unknown"


@dataclass(frozen=True)
class TurbineCurve:
    """Steady curve of the DTU 10 MW: wind_speed [m/s], power [kW] (generator), ct [-]."""

    wind_speed: np.ndarray
    power_kw: np.ndarray
    ct: np.ndarray


def steady_point(wind_speed: float, pitch: float = 0.0) -> tuple[float, float]:
    """Our steady BEM rotor at ``wind_speed`` [m/s] with collective ``pitch`` [rad]: generator
    power [W] and Ct [-]; above rated (rated aero power exceeded, or the rotor faster than
    rated) the pitch is raised to hold the rated aerodynamic power at rated rotor speed."""
    from scipy.optimize import brentq

    from helix_cosim.turbine.steady import steady_operating_point

    rotor = _rotor()
    props = rotor.props
    op = steady_operating_point(rotor, wind_speed, pitch)
    if op.aero_power <= props.rated_aero_power and op.rotor_speed <= props.rated_rotor_speed:
        return op.aero_power * props.generator_efficiency, op.ct
    w = props.rated_rotor_speed

    def excess(p: float) -> float:
        return rotor.loads(wind_speed, w, p).power - props.rated_aero_power

    lo = pitch
    if excess(lo) <= 0.0:  # rated speed reached below rated power (region 2.5): fine pitch
        loads = rotor.loads(wind_speed, w, lo)
    else:
        p = brentq(excess, lo, math.radians(30.0), xtol=1e-7)
        loads = rotor.loads(wind_speed, w, p)
    q = 0.5 * props.air_density * wind_speed**2 * props.rotor_area
    return loads.power * props.generator_efficiency, loads.thrust / q


@lru_cache(maxsize=1)
def _rotor():  # noqa: ANN202 (BEMRotor, imported lazily)
    from helix_cosim.turbine.bem import BEMRotor
    from helix_cosim.turbine.properties import load_turbine

    return BEMRotor(load_turbine("dtu10mw"))


@lru_cache(maxsize=1)
def turbine_curve() -> TurbineCurve:
    """Our steady BEM curve on CURVE_SPEEDS (about 3 s; cached)."""
    points = [steady_point(float(u)) for u in CURVE_SPEEDS]
    return TurbineCurve(
        wind_speed=CURVE_SPEEDS.copy(),
        power_kw=np.array([max(p, 0.0) for p, _ in points]) / 1e3,
        ct=np.array([ct for _, ct in points]),
    )


def floris_turbine(curve: TurbineCurve | None = None) -> dict[str, Any]:
    """FLORIS turbine definition of the DTU 10 MW from our data and steady curve (zero power
    outside cut-in..cut-out)."""
    from helix_cosim.turbine.properties import load_turbine

    props = load_turbine("dtu10mw")
    c = turbine_curve() if curve is None else curve
    eps = 1e-3
    speeds = [0.0, c.wind_speed[0] - eps, *c.wind_speed, c.wind_speed[-1] + eps, 50.0]
    return {
        "turbine_type": "dtu10mw_helix_cosim",
        "hub_height": float(props.hub_height),
        "rotor_diameter": float(props.rotor_diameter),
        "TSR": float(props.optimal_tsr),
        "operation_model": "cosine-loss",
        "power_thrust_table": {
            "ref_air_density": float(props.air_density),
            # our rotor axis lies along the wind (turbine.toml: tilt ignored by the model)
            "ref_tilt": 0.0,
            "cosine_loss_exponent_yaw": 1.88,
            "cosine_loss_exponent_tilt": 1.88,
            **HELIX_TURBINE_FIT,
            "wind_speed": [float(u) for u in speeds],
            "power": [0.0, 0.0, *map(float, c.power_kw), 0.0, 0.0],
            "thrust_coefficient": [0.0, 0.0, *map(float, c.ct), 0.0, 0.0],
        },
    }


@dataclass(frozen=True)
class Inflow:
    """FLORIS inflow: hub speed [m/s], TI [-], shear exponent [-], and where it came from."""

    wind_speed: float
    turbulence_intensity: float
    shear_exponent: float
    source: str

    def __post_init__(self) -> None:
        if not self.wind_speed > 0.0:
            raise ValueError(f"FLORIS inflow: wind_speed must be > 0 m/s, got {self.wind_speed}")
        if not 0.0 <= self.turbulence_intensity < 1.0:
            raise ValueError("FLORIS inflow: turbulence_intensity must be in [0, 1), got "
                             f"{self.turbulence_intensity}")  # fmt: skip


TARGET_INFLOW = Inflow(WIND_SPEED, TURBULENCE_INTENSITY, 0.0, "the study's targets (no "
                       "measured inflow in the records; no shear)")  # fmt: skip


def study_inflow(runs: list) -> Inflow:
    """The inflow measured in the greedy single-turbine runs (mean over the seeds of
    :func:`helix_cosim.study.inflow.profile_statistics`), else TARGET_INFLOW."""
    from helix_cosim.study.data import case_runs
    from helix_cosim.study.inflow import profile_statistics

    stats, seeds = [], []
    for run in case_runs(runs, "1T", BASELINE_CASE):
        u, uu = run.plane("inflow_u"), run.plane("inflow_uu")
        if u is None or uu is None:
            continue
        stats.append(profile_statistics(u.astype(float), uu.astype(float)))
        seeds.append(str(run.identity["seed"]))
    if not stats:
        return TARGET_INFLOW
    return Inflow(
        float(np.mean([s.hub_speed for s in stats])),
        float(np.mean([s.turbulence_intensity for s in stats])),
        float(np.mean([s.shear_exponent for s in stats])),
        "measured upstream of T1 in the greedy single-turbine run"
        + (f" of seed {seeds[0]}" if len(seeds) == 1 else f"s of seeds {', '.join(seeds)} (mean)"),
    )


def floris_model(inflow: Inflow, n_turbines: int = 2, spacing_d: float = ROW_SPACING_D):
    """A FlorisModel (emgauss) of ``n_turbines`` in a row along the wind, ``spacing_d``
    rotor diameters apart, in ``inflow`` (wind from the west, 270 deg)."""
    from floris import FlorisModel

    turbine = floris_turbine()
    config = copy.deepcopy(FlorisModel.get_defaults())
    d = turbine["rotor_diameter"]
    config["name"] = "helix-cosim side-by-side"
    config["farm"] = {
        "layout_x": [i * spacing_d * d for i in range(n_turbines)],
        "layout_y": [0.0] * n_turbines,
        "turbine_type": [turbine],
    }
    config["flow_field"].update(
        air_density=turbine["power_thrust_table"]["ref_air_density"],
        reference_wind_height=turbine["hub_height"],
        wind_speeds=[inflow.wind_speed],
        wind_directions=[270.0],
        turbulence_intensities=[inflow.turbulence_intensity],
        wind_shear=inflow.shear_exponent,
        wind_veer=0.0,
    )
    wake = config["wake"]
    wake["model_strings"] = dict(WAKE_MODELS)
    wake.update(
        enable_secondary_steering=False,
        enable_yaw_added_recovery=False,
        enable_transverse_velocities=False,
        enable_active_wake_mixing=True,
    )
    config["logging"]["console"]["level"] = "ERROR"
    return FlorisModel(config)


def _kind(case: str) -> str:
    strategy = CONTROL_CASES[case][0]
    return {"greedy": "greedy", "sic": "derate", "helix_ccw": "helix",
            "helix_cw": "helix"}.get(strategy, strategy)  # fmt: skip


def case_powers(model, case: str, inflow: Inflow) -> np.ndarray:  # noqa: ANN001
    """Turbine powers [W] of ``case`` (T1 excited, the others greedy) in FLORIS; raises
    KeyError for a case FLORIS has no model of (NO_MODEL)."""
    strategy, params = CONTROL_CASES[case]
    if strategy in NO_MODEL:
        raise KeyError(case)
    n = model.core.farm.n_turbines
    model.reset_operation()
    kind = _kind(case)
    if kind == "greedy":
        model.set_operation_model("cosine-loss")
    elif kind == "derate":
        model.set_operation_model("cosine-loss")
        model.run()
        greedy_t1 = float(model.get_turbine_powers()[0, 0])
        pitch = math.radians(params["pitch_offset_deg"])
        ratio = steady_point(inflow.wind_speed, pitch)[0] / steady_point(inflow.wind_speed)[0]
        model.set_operation_model("simple-derating")
        model.set(power_setpoints=[[greedy_t1 * ratio] + [None] * (n - 1)])
    elif kind == "helix":
        d = model.core.farm.rotor_diameters[0]
        f_e = BASELINE_STROUHAL * inflow.wind_speed / float(np.ravel(d)[0])
        model.set_operation_model("awc")
        model.set(
            awc_modes=np.array([["helix"] + ["baseline"] * (n - 1)]),
            awc_amplitudes=np.array([[params["amplitude_deg"]] + [0.0] * (n - 1)]),
            awc_frequencies=np.array([[f_e] + [0.0] * (n - 1)]),
        )
    else:  # a strategy added to CONTROL_CASES without a FLORIS mapping
        raise KeyError(case)
    model.run()
    return np.asarray(model.get_turbine_powers()[0], dtype=float)


@dataclass(frozen=True)
class FlorisComparison:
    """FLORIS results of the two-turbine cases: ``rows`` {case: {power_T1_pct, power_T2_pct,
    power_total_pct, power_T1_MW, power_T2_MW}}, ``missing`` {case: reason}, the inflow,
    the FLORIS version and the greedy powers (``power_T1_MW``, ``power_T2_MW``)."""

    rows: dict[str, dict[str, float]]
    missing: dict[str, str]
    inflow: Inflow
    version: str
    greedy: dict[str, float]


def compare_two_turbine(cases: list[str] | tuple[str, ...], inflow: Inflow) -> FlorisComparison:
    """Percent changes of T1, T2 and the farm versus greedy in FLORIS for each of ``cases``
    FLORIS can represent (the others in ``missing`` with the reason)."""
    unknown = [c for c in cases if c not in CONTROL_CASES]
    if unknown:
        raise ValueError(f"FLORIS comparison: case(s) {', '.join(map(repr, unknown))}: "
                         f"allowed {', '.join(CONTROL_CASES)}")  # fmt: skip
    version = floris_version()
    if version is None:
        raise ImportError("FLORIS is not installed (pip install 'helix-cosim[floris]')")
    model = floris_model(inflow)
    base = case_powers(model, BASELINE_CASE, inflow)
    rows: dict[str, dict[str, float]] = {}
    missing: dict[str, str] = {}
    for case in cases:
        strategy = CONTROL_CASES[case][0]
        if strategy in NO_MODEL:
            missing[case] = NO_MODEL[strategy]
            continue
        p = case_powers(model, case, inflow)
        rows[case] = {
            "power_T1_pct": float(100.0 * (p[0] / base[0] - 1.0)),
            "power_T2_pct": float(100.0 * (p[1] / base[1] - 1.0)),
            "power_total_pct": float(100.0 * (p.sum() / base.sum() - 1.0)),
            "power_T1_MW": float(p[0]) / 1e6,
            "power_T2_MW": float(p[1]) / 1e6,
        }
    greedy = {"power_T1_MW": float(base[0]) / 1e6, "power_T2_MW": float(base[1]) / 1e6}
    return FlorisComparison(rows, missing, inflow, version, greedy)


def wake_parameters() -> dict[str, float]:
    """FLORIS's emgauss parameters as used (its defaults)."""
    from floris import FlorisModel

    params = FlorisModel.get_defaults()["wake"]["wake_velocity_parameters"]["empirical_gauss"]
    return dict(params)


def _greedy_words(row: dict) -> str:
    t1, t2 = float(row["power_T1_MW"]), float(row["power_T2_MW"])
    return f"T1 {t1:.2f} MW, T2 {t2:.2f} MW (T2 / T1 = {t2 / t1:.2f})"


def setup_lines(comparison: FlorisComparison, les_greedy: dict | None = None) -> list[str]:
    """The FLORIS set-up in words, for the report (with the greedy row of the LES table,
    its absolute powers next to FLORIS's)."""
    inflow = comparison.inflow
    p = wake_parameters()
    fit = ", ".join(f"{k} {v:g}" for k, v in HELIX_TURBINE_FIT.items())
    from helix_cosim.turbine.properties import load_turbine

    t = floris_turbine()
    g = comparison.greedy
    eta = load_turbine("dtu10mw").generator_efficiency
    return [
        f"- FLORIS {comparison.version}, wake models {', '.join(WAKE_MODELS.values())} "
        f"(velocity, deflection, turbulence, combination); emgauss parameters as FLORIS's "
        f"defaults: wake_expansion_rates {p['wake_expansion_rates']}, breakpoints_D "
        f"{p['breakpoints_D']}, sigma_0_D {p['sigma_0_D']:g}, smoothing_length_D "
        f"{p['smoothing_length_D']:g}, mixing_gain_velocity {p['mixing_gain_velocity']:g}, "
        f"awc_wake_exp {p['awc_wake_exp']:g}, awc_wake_denominator "
        f"{p['awc_wake_denominator']:g}; atmospheric_ti_gain 0 (so the TI does not enter); "
        "solver turbine_grid, 3 x 3 rotor points, cubic-mean rotor speed.",
        f"- Turbine: DTU 10 MW (hub height {t['hub_height']:g} m, D {t['rotor_diameter']:g} "
        f"m), power (generator, efficiency {eta:g}) and Ct from our own steady BEM (fine pitch "
        "under the k_opt omega^2 law below rated, pitch to rated aerodynamic power above), "
        f"{CURVE_SPEEDS[0]:g}-{CURVE_SPEEDS[-1]:g} m/s (every 0.5 m/s to 11.5 m/s, then every "
        "1 m/s); FLORIS clips Ct to 0.9999 (our BEM's Ct exceeds 1 below about 5.5 m/s, "
        "region 1.5 at fine pitch).",
        f"- Inflow: {inflow.wind_speed:.2f} m/s at hub height, TI "
        f"{100 * inflow.turbulence_intensity:.1f} %, shear exponent "
        f"{inflow.shear_exponent:.3f}: {inflow.source}; T2 5 D behind T1 on the wind's line.",
        "- Cases: greedy = FLORIS's cosine-loss model at zero yaw; SIC = FLORIS's "
        "simple-derating model, T1's setpoint = FLORIS's greedy T1 power x our steady BEM's "
        "power ratio with/without the pitch offset (FLORIS lowers Ct in proportion to power); "
        "helix = FLORIS's awc model on T1, amplitude in degrees, f_e = St U / D stored but "
        "unused by FLORIS, no sense of rotation (CCW and CW equal); the helix turbine's own "
        f"loss from FLORIS's IEA 10 MW fit ({fit}), there being none for the DTU 10 MW.",
        f"- Greedy in FLORIS: {_greedy_words(g)}"
        + (f"; in the LES: {_greedy_words(les_greedy)}." if les_greedy and
           "power_T1_MW" in les_greedy else "."),
        "- A comparison, not a target: none of our models is adjusted toward FLORIS.",
    ]


#: the FLORIS columns of the two-turbine CSV (NaN where FLORIS has no model of the case)
FLORIS_CSV_COLUMNS = ("power_T1_pct", "power_T2_pct", "power_total_pct")


def add_floris_columns(rows: list[dict[str, float | str]], comparison: FlorisComparison) -> None:
    """Add ``floris_<q>`` (q in FLORIS_CSV_COLUMNS) to each two-turbine row, in place."""
    for row in rows:
        result = comparison.rows.get(str(row["case"]))
        for q in FLORIS_CSV_COLUMNS:
            row[f"floris_{q}"] = float(result[q]) if result is not None else math.nan


def floris_side_by_side(tables: dict[str, Any], runs: list) -> list[str]:
    """Add the FLORIS columns to ``tables["two_turbine"]`` (in place; inflow from the
    greedy single-turbine ``runs``, :func:`study_inflow`) and return the report's lines on
    it: the set-up and what ``n/a`` means, or one line saying that FLORIS is not installed
    (the column is then omitted)."""
    rows = tables.get("two_turbine")
    if isinstance(rows, str) or not rows:
        return []
    if floris_version() is None:
        return [
            "FLORIS is not installed (`pip install 'helix-cosim[floris]'`): the FLORIS "
            "emgauss column of the two-turbine table is omitted."
        ]
    comparison = compare_two_turbine([str(r["case"]) for r in rows], study_inflow(runs))
    add_floris_columns(rows, comparison)
    lines = [
        "**FLORIS side-by-side** (column \"FLORIS emgauss\": the change of T1, T2 and farm "
        "power versus greedy in FLORIS's steady engineering model, same layout and inflow).",
        *setup_lines(comparison, next((r for r in rows if r["case"] == BASELINE_CASE), None)),
    ]
    reasons: dict[str, list[str]] = {}
    for case, why in comparison.missing.items():
        reasons.setdefault(why, []).append(case)
    lines += [f"- n/a ({', '.join(cases)}): {why}." for why, cases in reasons.items()]
    return lines
