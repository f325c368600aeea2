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


def _panel(ax: plt.Axes, amps: np.ndarray, sts: np.ndarray, values: np.ndarray,
           errors: np.ndarray, title: str, cmap: str) -> None:  # fmt: skip
    """One map: filled contours where the grid has two values of A and of St (cells
    otherwise), colour centred on 0, each point annotated "value ± se"."""
    finite = values[np.isfinite(values)]
    vmax = max(float(np.max(np.abs(finite))), 1e-6) if finite.size else 1.0
    if amps.size >= 2 and sts.size >= 2 and finite.size == values.size:
        levels = np.linspace(-vmax, vmax, 21)
        art = ax.contourf(amps, sts, values, levels=levels, cmap=cmap, extend="both")
    else:  # a line of points or a gap in the grid: one cell per point
        art = ax.pcolormesh(amps, sts, np.ma.masked_invalid(values), shading="nearest",
                            cmap=cmap, vmin=-vmax, vmax=vmax)  # fmt: skip
    plt.colorbar(art, ax=ax, label="%")
    for i, st in enumerate(sts):
        for j, a in enumerate(amps):
            if np.isfinite(values[i, j]):
                ax.plot(a, st, "k.", ms=3)
                ax.annotate(f"{values[i, j]:+.1f}\n± {errors[i, j]:.1f}", (a, st),
                            textcoords="offset points", xytext=(0, 4), ha="center",
                            fontsize=7)  # fmt: skip
    ax.set_xlabel("pitch amplitude A [deg]")
    ax.set_ylabel("Strouhal number St = f_e D / U")
    ax.set_title(title, fontsize=9)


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
