"""The parameter sweep (``helix-cosim sweep``): strategy x amplitude x Strouhal number on one
layout, and its farm-power map.

Every sweep point is a study run (:class:`~helix_cosim.study.cases.RunSpec`, Case II,
turbulent inflow) of the sweep case ``<strategy><amplitude>`` (``ccw3``, ``dic2.5``; the
study's own case where one has that strategy and amplitude, e.g. ``ccw4``) on T1 of the
layout, the other turbines greedy, at the point's Strouhal number, on each inflow seed; one
greedy run per seed is the baseline. So the sweep runs, resumes and records exactly as the
study does (run folders by identity hash, records by configuration hash).

The map's quantities, per point, relative to greedy on the same inflow seeds:

* ``farm_power_gain_pct``: change of the mean farm power (sum of the generator powers of all
  turbines of the layout; T1's alone on ``1T``) [%];
* ``T1_power_loss_pct``: loss of T1's mean generator power, i.e. minus its change [%]
  (positive: the excited turbine produces less);

each with ``<column>_se``, the standard error of the study's paired moving-block bootstrap
(:mod:`helix_cosim.study.metrics`, block one excitation period at St 0.25, as the study's
tables); and the absolute means ``farm_power_MW``, ``T1_power_MW``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from helix_cosim.study.cases import (
    BASELINE_CASE,
    BASELINE_STROUHAL,
    LAYOUTS,
    SWEEP_MAX_AMPLITUDE_DEG,
    SWEEP_STRATEGIES,
    RunSpec,
    StudySettings,
    sweep_case_name,
)
from helix_cosim.study.data import StudyRun, select
from helix_cosim.study.tables import (
    Relative,
    _relative_row,
    farm_relative,
    markdown_table,
    write_csv,
)

#: allowed Strouhal numbers (0, max]: St 1 is an excitation period of 20 s at 9 m/s, close to
#: the rotor's own time scales (a revolution is ~7.5 s); the studied range is 0.15-0.5
SWEEP_MAX_STROUHAL = 1.0
#: the table's files in the output folder
TABLE_NAME = "sweep"


@dataclass(frozen=True)
class SweepGrid:
    """The points of a sweep: every strategy x amplitude [deg] x Strouhal number [-] on
    ``layout`` (a key of :data:`~helix_cosim.study.cases.LAYOUTS`)."""

    strategies: tuple[str, ...]
    amplitudes: tuple[float, ...]
    strouhals: tuple[float, ...]
    layout: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitudes", tuple(float(a) for a in self.amplitudes))
        object.__setattr__(self, "strouhals", tuple(float(s) for s in self.strouhals))
        problem = self.problem()
        if problem is not None:
            raise ValueError(problem)

    def problem(self) -> str | None:
        """What is wrong with the grid, naming the option and the allowed values."""
        allowed = ", ".join(SWEEP_STRATEGIES)
        if not self.strategies:
            return f"--strategies is empty: allowed {allowed}"
        for s in self.strategies:
            if s not in SWEEP_STRATEGIES:
                return f"--strategies {s!r}: allowed {allowed}"
        if not self.amplitudes:
            return f"--amplitudes is empty: allowed 0 < A <= {SWEEP_MAX_AMPLITUDE_DEG:g} deg"
        for a in self.amplitudes:
            if not (math.isfinite(a) and 0.0 < a <= SWEEP_MAX_AMPLITUDE_DEG):
                return (f"--amplitudes {a:g}: allowed 0 < A <= {SWEEP_MAX_AMPLITUDE_DEG:g} "
                        "deg (the pitch actuator's rate limit)")  # fmt: skip
        if not self.strouhals:
            return f"--strouhal is empty: allowed 0 < St <= {SWEEP_MAX_STROUHAL:g}"
        for st in self.strouhals:
            if not (math.isfinite(st) and 0.0 < st <= SWEEP_MAX_STROUHAL):
                return f"--strouhal {st:g}: allowed 0 < St <= {SWEEP_MAX_STROUHAL:g}"
        if self.layout not in LAYOUTS:
            return f"--layout {self.layout!r}: allowed {', '.join(LAYOUTS)}"
        for name, values in (("--strategies", self.strategies), ("--amplitudes", self.amplitudes),
                             ("--strouhal", self.strouhals)):  # fmt: skip
            if len(set(values)) != len(values):
                return f"{name} lists a value twice: {' '.join(map(str, values))}"
        return None


def sweep_runs(settings: StudySettings, grid: SweepGrid) -> list[RunSpec]:
    """The sweep's runs: per seed the greedy baseline, then every point of the grid (all of
    the same stop time, the study's spin-up plus averaging)."""
    stop = math.ceil((settings.spin_up + settings.averaging) / settings.base_step - 1e-9)
    stop_time = stop * settings.base_step
    runs = []
    for seed in settings.seeds:
        runs.append(RunSpec("caseII", grid.layout, BASELINE_CASE, int(seed), BASELINE_STROUHAL,
                            settings.spin_up, stop_time, 0.0, settings))  # fmt: skip
        for strategy in grid.strategies:
            for a in grid.amplitudes:
                for st in grid.strouhals:
                    runs.append(RunSpec("caseII", grid.layout, sweep_case_name(strategy, a),
                                        int(seed), st, settings.spin_up, stop_time, 0.0,
                                        settings))  # fmt: skip
    return runs


def _power_specs(n: int) -> list[Relative]:
    """The percent columns the map needs: T1's and the farm's mean power."""
    return [r for r in farm_relative(n) if r.column in ("power_T1_pct", "power_total_pct")]


def sweep_table(runs: list[StudyRun], grid: SweepGrid) -> list[dict[str, float | str]]:
    """Rows (strategy, amplitude, Strouhal number ascending) of the points whose runs are in
    ``runs``; ValueError when the greedy baseline is missing."""
    base = select(runs, flow_set="caseII", layout=grid.layout, case=BASELINE_CASE)
    if not base:
        raise ValueError(f"sweep table: no greedy baseline run on layout {grid.layout}")
    n = LAYOUTS[grid.layout]
    specs = _power_specs(n)
    turbines = [f"T{i + 1}_turbine.generator_power" for i in range(n)]
    rows: list[dict[str, float | str]] = []
    for strategy in grid.strategies:
        for a in sorted(grid.amplitudes):
            case = sweep_case_name(strategy, a)
            for st in sorted(grid.strouhals):
                sel = select(runs, flow_set="caseII", layout=grid.layout, case=case,
                             strouhal=st)  # fmt: skip
                if not sel:
                    continue
                rel = _relative_row(sel, base, specs)
                farm = np.concatenate([sum(r.series(t) for t in turbines) for r in sel])
                t1 = np.concatenate([r.series(turbines[0]) for r in sel])
                rows.append({
                    "strategy": strategy,
                    "amplitude_deg": a,
                    "strouhal": st,
                    "case": case,
                    "farm_power_gain_pct": rel["power_total_pct"],
                    "farm_power_gain_pct_se": rel["power_total_pct_se"],
                    "T1_power_loss_pct": -rel["power_T1_pct"],
                    "T1_power_loss_pct_se": rel["power_T1_pct_se"],
                    "farm_power_MW": float(np.mean(farm)) / 1e6,
                    "T1_power_MW": float(np.mean(t1)) / 1e6,
                    "n_seeds": rel["n_seeds"],
                })  # fmt: skip
    return rows


SWEEP_HEADERS = {
    "strategy": "strategy",
    "amplitude_deg": "A [deg]",
    "strouhal": "St",
    "farm_power_gain_pct": "farm power gain [%]",
    "T1_power_loss_pct": "T1 power loss [%]",
    "farm_power_MW": "farm power [MW]",
    "T1_power_MW": "T1 power [MW]",
}


def write_sweep_table(rows: list[dict[str, float | str]], out_dir: Path) -> tuple[Path, Path]:
    """``sweep.csv`` (every column) and ``sweep.md`` (estimate ± standard error) in
    ``out_dir``; returns both paths."""
    csv_path = write_csv(rows, Path(out_dir) / f"{TABLE_NAME}.csv")
    md_path = Path(out_dir) / f"{TABLE_NAME}.md"
    md_path.write_text(markdown_table(rows, SWEEP_HEADERS))
    return csv_path, md_path


def point_grid(rows: Sequence[dict[str, float | str]], strategy: str, column: str,
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Amplitudes [deg], Strouhal numbers and the (St x A) array of ``column`` of one
    strategy's rows (NaN where a point has no row)."""
    own = [r for r in rows if r["strategy"] == strategy]
    amps = np.array(sorted({float(r["amplitude_deg"]) for r in own}))
    sts = np.array(sorted({float(r["strouhal"]) for r in own}))
    values = np.full((sts.size, amps.size), np.nan)
    for r in own:
        i = int(np.searchsorted(sts, float(r["strouhal"])))
        j = int(np.searchsorted(amps, float(r["amplitude_deg"])))
        values[i, j] = float(r[column])
    return amps, sts, values
