"""The wake convergence ladder: the study's single-turbine cases on ever finer wake grids.

Each level refines the rotor/wake cell of a stretched grid (flow.grid.WakeGridSpec) and the
force-projection width together (kernel = ``cases.KERNEL_CELLS_LADDER`` cells), on the same
inflow realisation per seed (the Mann box is generated at 20 m for every level, so what
changes between levels is the resolution of the rotor and its wake only). Per level:
Case II (turbulent) greedy, ccw4 and dic4 on the first seed, on a second seed at the two
finest levels, and Case I (uniform laminar) greedy and ccw4. The row ``default`` is the
uniform 20 m grid with today's 40 m kernel, the reference the ladder starts from.

Every finished run is reduced to a compact record (``compact.py``: the series the metrics
need after the spin-up, the mean u plane 1 D behind the rotor, wall time, cells) written
under ``docs/convergence/runs/<level>/``, small enough to commit; the ladder resumes from those
records on any machine, and ``ladder.csv``, the figure and ``docs/convergence.md`` are
regenerated from them alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from helix_cosim.study.cases import (
    BASELINE_STROUHAL,
    RESOLUTIONS,
    RunSpec,
    StudySettings,
    excitation_period,
)

#: ladder levels, coarse to fine: (level name = resolution key); "default" is the reference
LEVELS: tuple[str, ...] = ("default", "wake20", "wake16", "wake12.5", "wake10")
#: Case II cases of every level
CASE_II_CASES: tuple[str, ...] = ("greedy", "ccw4", "dic4")
#: Case I cases of every level (greedy is the baseline of the Case I gain)
CASE_I_CASES: tuple[str, ...] = ("greedy", "ccw4")
#: the second inflow seed runs at this many finest levels
FINE_LEVELS_WITH_SECOND_SEED = 2


@dataclass(frozen=True)
class LadderRun:
    """One run of the ladder: its level and the study run."""

    level: str
    run: RunSpec

    @property
    def key(self) -> str:
        return f"{self.level}/{self.run.run_id}"


def level_settings(level: str, seeds: tuple[int, ...], spin_up: float, averaging: float,
                   case1_spin_up: float, case1_periods: float) -> StudySettings:  # fmt: skip
    """The StudySettings of one level (its resolution, the study's steps and averaging)."""
    if level not in RESOLUTIONS:
        raise ValueError(f"ladder level {level!r}: allowed {', '.join(RESOLUTIONS)}")
    return StudySettings(
        resolution=level, spin_up=spin_up, averaging=averaging, seeds=seeds,
        case1_spin_up=case1_spin_up, case1_periods=case1_periods, case1_cases=CASE_I_CASES,
    )  # fmt: skip


def ladder_runs(
    levels: tuple[str, ...] = LEVELS,
    seeds: tuple[int, ...] = (1, 2),
    spin_up: float = 200.0,
    averaging: float = 800.0,
    case1_spin_up: float = 240.0,
    case1_periods: float = 2.0,
) -> list[LadderRun]:
    """Every run of the ladder, level by level (coarse first)."""
    if not levels:
        raise ValueError("levels is empty")
    runs: list[LadderRun] = []
    n_fine = min(FINE_LEVELS_WITH_SECOND_SEED, len(levels))
    for index, level in enumerate(levels):
        fine = index >= len(levels) - n_fine
        level_seeds = tuple(seeds) if fine else tuple(seeds[:1])
        s = level_settings(level, level_seeds, spin_up, averaging, case1_spin_up, case1_periods)
        stop2 = math.ceil((spin_up + averaging) / s.base_step - 1e-9) * s.base_step
        for seed in level_seeds:
            for case in CASE_II_CASES:
                runs.append(LadderRun(level, RunSpec(
                    "caseII", "1T", case, int(seed), BASELINE_STROUHAL, spin_up, stop2, 0.0, s,
                )))  # fmt: skip
        period = excitation_period()
        stop1 = math.ceil((case1_spin_up + case1_periods * period) / s.base_step - 1e-9)
        for case in CASE_I_CASES:
            runs.append(LadderRun(level, RunSpec(
                "caseI", "1T", case, 0, BASELINE_STROUHAL, case1_spin_up, stop1 * s.base_step,
                0.0, s,
            )))  # fmt: skip
    return runs


def results_root(root: Path, level: str) -> Path:
    """The study folder of one level inside the ladder's results folder."""
    return Path(root) / level
