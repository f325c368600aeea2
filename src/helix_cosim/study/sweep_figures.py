"""The sweep's farm-power map: per strategy, farm power gain and T1 power loss against the
pitch amplitude A and the Strouhal number St, every point annotated with its value and
bootstrap standard error (matplotlib, Agg, PNG)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from helix_cosim.study.sweep import point_grid  # noqa: E402

DPI = 110
#: the two panels: column, title, colour map (red = more farm power / more T1 loss)
PANELS = (
    ("farm_power_gain_pct", "farm power gain vs greedy [%]", "RdBu_r"),
    ("T1_power_loss_pct", "T1 power loss vs greedy [%]", "RdBu_r"),
)
STRATEGY_LABELS = {"ccw": "helix CCW", "cw": "helix CW", "dic": "DIC"}


def _edges(v: np.ndarray, half_single: float) -> np.ndarray:
    """Cell edges around the points ``v`` (ascending): midpoints, the outer cells as wide as
    their neighbours; ``half_single`` is the half-width of a lone point's cell."""
    if v.size == 1:
        return np.array([v[0] - half_single, v[0] + half_single])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate(([v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]))


def _panel(ax: plt.Axes, amps: np.ndarray, sts: np.ndarray, values: np.ndarray,
           errors: np.ndarray, title: str, cmap: str) -> None:  # fmt: skip
    """One map: filled contours where the grid has two values of A and of St (cells
    otherwise), colour centred on 0, each point annotated "value ± se"."""
    finite = values[np.isfinite(values)]
    vmax = max(float(np.max(np.abs(finite))), 1e-6) if finite.size else 1.0
    a_edges, st_edges = _edges(amps, 0.5), _edges(sts, 0.05)
    if amps.size >= 2 and sts.size >= 2 and finite.size == values.size:
        levels = np.linspace(-vmax, vmax, 21)
        art = ax.contourf(amps, sts, values, levels=levels, cmap=cmap, extend="both")
    else:  # a line of points or a gap in the grid: one cell per point
        art = ax.pcolormesh(a_edges, st_edges, np.ma.masked_invalid(values), cmap=cmap,
                            vmin=-vmax, vmax=vmax)  # fmt: skip
    ax.set_xlim(a_edges[0], a_edges[-1])  # room for the labels of the outer points
    ax.set_ylim(st_edges[0], st_edges[-1])
    plt.colorbar(art, ax=ax, label="%", format="%.1f")
    for i, st in enumerate(sts):
        for j, a in enumerate(amps):
            if np.isfinite(values[i, j]):
                d = 2 if errors[i, j] < 0.1 else 1  # small (paired) errors keep two decimals
                ax.plot(a, st, "k.", ms=3)
                ax.annotate(f"{values[i, j]:+.{d}f}\n± {errors[i, j]:.{d}f}", (a, st),
                            textcoords="offset points", xytext=(0, 3), ha="center",
                            va="bottom", fontsize=7,
                            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                                  "alpha": 0.7})  # fmt: skip
    ax.set_xlabel("pitch amplitude A [deg]")
    ax.set_ylabel("Strouhal number St = f_e D / U")
    ax.set_title(title, fontsize=9, pad=8)


def sweep_maps(rows: Sequence[dict[str, float | str]], out_dir: Path,
               layout: str) -> list[Path]:  # fmt: skip
    """``sweep_<strategy>.png`` in ``out_dir`` for every strategy in ``rows``: farm power gain
    and T1 power loss against (A, St); returns the paths."""
    paths = []
    for strategy in dict.fromkeys(str(r["strategy"]) for r in rows):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), squeeze=False)
        for ax, (column, title, cmap) in zip(axes[0], PANELS, strict=True):
            amps, sts, values = point_grid(rows, strategy, column)
            _, _, errors = point_grid(rows, strategy, column + "_se")
            _panel(ax, amps, sts, values, errors, title, cmap)
        label = STRATEGY_LABELS.get(strategy, strategy)
        fig.suptitle(f"Case II, layout {layout}, {label} on T1 (± bootstrap standard error)",
                     fontsize=10)  # fmt: skip
        fig.tight_layout()
        path = Path(out_dir) / f"sweep_{strategy}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=DPI, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
