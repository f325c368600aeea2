"""Read the study's finished runs: time series after the spin-up, identity, wall times."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.study.cases import BASELINE_STROUHAL
from helix_cosim.study.runner import CASE_FILE, completion_problem


@dataclass
class StudyRun:
    """One finished run.

    Attributes:
        folder: its results folder.
        identity: ``case.json`` identity (flow_set, layout, case, seed, strouhal, ...).
        ds: the whole time series (``time`` [s]).
        run_info: ``run.json``.
    """

    folder: Path
    identity: dict[str, Any]
    ds: xr.Dataset
    run_info: dict[str, Any]

    @property
    def spin_up(self) -> float:
        return float(self.identity["spin_up"])

    @property
    def window(self) -> np.ndarray:
        """Mask of the samples after the spin-up."""
        return self.ds["time"].values >= self.spin_up - 1e-9

    def series(self, name: str) -> np.ndarray:
        """Signal ``name`` after the spin-up (ValueError naming it when absent)."""
        if name not in self.ds:
            raise ValueError(
                f"signal {name!r} not in {self.folder / 'timeseries.nc'}; have "
                f"{', '.join(sorted(self.ds.data_vars))}"
            )
        return np.asarray(self.ds[name].values[self.window], dtype=float)

    def pitch_rates(self, turbine: str = "T1") -> np.ndarray:
        """Blade pitch rates [rad/s], shape (3, samples after spin-up)."""
        return np.stack([self.series(f"{turbine}_turbine.blade_pitch_rate_{b}") for b in (1, 2, 3)])

    @property
    def flow_dir(self) -> Path:
        return self.folder / "flow"


def _to_stderr(message: str) -> None:
    print(message, file=sys.stderr)


def load_runs(
    root: Path, run_ids: Collection[str] | None = None, warn: Callable[[str], None] | None = None
) -> list[StudyRun]:
    """The complete runs under ``root/runs`` (all, or the folders named in ``run_ids``).
    Folders without ``case.json`` or not completed are skipped; a folder that claims to be
    complete but is not (a truncated timeseries.nc, a run short of its stop time) is skipped
    with a message to ``warn`` (default: stderr) naming the folder and the problem."""
    runs = []
    base = Path(root) / "runs"
    if not base.is_dir():
        raise ValueError(f"no runs in {str(root)!r}: run the study first")
    warn = warn or _to_stderr
    for folder in sorted(base.iterdir()):
        if folder.name.startswith(".") or not (folder / CASE_FILE).is_file():
            continue
        if run_ids is not None and folder.name not in run_ids:
            continue
        try:
            case = json.loads((folder / CASE_FILE).read_text())
        except (OSError, ValueError) as exc:
            warn(f"warning: {folder}: unreadable {CASE_FILE} ({exc}); run left out")
            continue
        if case.get("status") != "completed":
            continue
        problem = completion_problem(folder)
        if problem is not None:
            warn(f"warning: {folder}: not a complete run ({problem}); left out, run the "
                 "study again to recompute it")
            continue
        runs.append(
            StudyRun(
                folder,
                case["identity"],
                open_timeseries(folder),
                json.loads((folder / "run.json").read_text()),
            )
        )
    return runs


def select(runs: list[StudyRun], **match: Any) -> list[StudyRun]:
    """Runs whose identity matches every ``key=value`` (floats compared to 1e-9)."""
    out = []
    for r in runs:
        ok = True
        for k, v in match.items():
            have = r.identity.get(k)
            if isinstance(v, float):
                ok = ok and have is not None and abs(float(have) - v) < 1e-9
            else:
                ok = ok and have == v
        if ok:
            out.append(r)
    return sorted(out, key=lambda r: r.identity["seed"])


def case_runs(
    runs: list[StudyRun], layout: str, case: str, strouhal: float = BASELINE_STROUHAL
) -> list[StudyRun]:
    """The Case II runs of ``case`` on ``layout`` at ``strouhal`` (one per seed, by seed):
    what every table row and figure compares."""
    return select(runs, flow_set="caseII", layout=layout, case=case, strouhal=strouhal)
