"""Figures of coupled (LES) runs: flow snapshots and the power of every turbine (PNG files).

Inputs are results folders of `helix-cosim run` with a `[flow]` table: `<folder>/flow/
flow_snapshots.nc` (planes written by `helix_cosim.flow.output`, velocities in m/s at cell
centres, coordinates in m) and `<folder>/timeseries.nc`. Each function overlays or tiles
several runs (e.g. greedy against CCW helix) and returns the PNG path.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from helix_cosim import contracts  # noqa: E402
from helix_cosim.analysis.plots import turbine_names  # noqa: E402
from helix_cosim.cosim.recorder import open_timeseries, with_current_names  # noqa: E402
from helix_cosim.turbine.data import turbine_scalar  # noqa: E402

#: m, DTU 10 MW (circle drawn on the cross-sections): the tip radius of the flow FMU's rotor
ROTOR_RADIUS = turbine_scalar("tip_radius")
#: the probe plane drawn by default: 3 D behind the first turbine
DEFAULT_PROBE = contracts.probe_label(contracts.PROBE_TURBINE, 3.0)


def open_snapshots(folder: str | Path) -> xr.Dataset:
    """The plane snapshots of one run (loaded into memory, file closed; the planes of an
    older build under today's names, ``cross_T1_probe_3D_u``)."""
    path = Path(folder) / "flow" / "flow_snapshots.nc"
    if not path.is_file():
        raise ValueError(f"{path} does not exist: run the scenario with "
                         "[flow.parameters] snapshot_interval > 0")  # fmt: skip
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return with_current_names(ds.load())


def _snapshot_index(ds: xr.Dataset, time: float | None) -> int:
    if ds.sizes.get("time", 0) == 0:
        raise ValueError("the snapshot file holds no snapshot yet")
    if time is None:
        return ds.sizes["time"] - 1
    return int(np.argmin(np.abs(ds["time"].values - time)))


def _flow_parameters(folder: Path) -> dict[str, float]:
    """The flow unit's parameters as run (run.json; an older build's names mapped to
    today's)."""
    info = json.loads((folder / "run.json").read_text())
    return contracts.current_names(info["units"].get("flow", {}).get("parameters", {}))


def _turbine_positions(folder: Path) -> list[tuple[float, float]]:
    """Hub (x, y) [m] of every turbine from the flow unit's parameters in run.json."""
    params = _flow_parameters(folder)
    out, i = [], 0
    while contracts.flow_signal(i, "x") in params:
        out.append((float(params[contracts.flow_signal(i, "x")]),
                    float(params[contracts.flow_signal(i, "y")])))
        i += 1
    return out


def _save(fig: plt.Figure, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_hub_snapshot(
    folders: list[str | Path], out: str | Path, time: float | None = None, component: str = "u"
) -> Path:
    """Hub-height plane of u (or v, w) [m/s], one panel per run, at the snapshot nearest to
    ``time`` [s] (None: the last one); rotors drawn as bars."""
    if component not in ("u", "v", "w"):
        raise ValueError(f"component must be one of u, v, w, got {component!r}")
    fig, axes = plt.subplots(len(folders), 1, figsize=(11, 2.6 * len(folders) + 0.6),
                             squeeze=False, sharex=True)  # fmt: skip
    for ax, folder in zip(axes[:, 0], folders, strict=True):
        folder = Path(folder)
        ds = open_snapshots(folder)
        n = _snapshot_index(ds, time)
        field = ds[f"hub_{component}"].isel(time=n).values  # (x, y)
        mesh = ax.pcolormesh(ds["x"].values, ds["y"].values, field.T, shading="auto",
                             cmap="viridis")  # fmt: skip
        for x, y in _turbine_positions(folder):
            ax.plot([x, x], [y - ROTOR_RADIUS, y + ROTOR_RADIUS], color="w", lw=2.5)
        ax.set_aspect("equal")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{folder.name}: {component} at hub height, t = "
                     f"{float(ds['time'].values[n]):.0f} s", fontsize=9)  # fmt: skip
        fig.colorbar(mesh, ax=ax, label=f"{component} [m/s]", shrink=0.9)
    axes[-1, 0].set_xlabel("x [m] (flow from left to right)")
    fig.tight_layout()
    return _save(fig, out)


def plot_cross_section(
    folders: list[str | Path], out: str | Path, probe: str = DEFAULT_PROBE, t_start: float = 0.0
) -> Path:
    """Cross-section of u [m/s] at a probe plane (default 3 D behind the first turbine): the
    last snapshot and the mean over the snapshots after ``t_start`` [s], per run, as seen
    from upstream looking downstream (the y axis points left)."""
    fig, axes = plt.subplots(len(folders), 2, figsize=(9, 3.6 * len(folders)), squeeze=False)
    for row, folder in zip(axes, folders, strict=True):
        folder = Path(folder)
        ds = open_snapshots(folder)
        name = f"cross_{probe}_u"
        if name not in ds:
            have = sorted(v[len("cross_"):-2] for v in ds.data_vars if v.startswith("cross_")
                          and v.endswith("_u"))  # fmt: skip
            raise ValueError(f"probe {probe!r} not in the snapshots; allowed: {have}")
        y, z = ds["y"].values, ds["z"].values
        late = ds["time"].values >= t_start
        if not np.any(late):
            late = np.ones(ds.sizes["time"], dtype=bool)
        positions = _turbine_positions(folder)
        y_hub = positions[0][1] if positions else 0.5 * (y[0] + y[-1])
        z_hub = float(_flow_parameters(folder).get("hub_height", turbine_scalar("hub_height")))
        fields = (
            ("last snapshot", ds[name].isel(time=-1).values),
            (f"mean after {t_start:g} s", ds[name].values[late].mean(axis=0)),
        )
        for ax, (label, field) in zip(row, fields, strict=True):
            mesh = ax.pcolormesh(y, z, field.T, shading="auto", cmap="viridis")
            circle = np.linspace(0.0, 2.0 * np.pi, 100)
            ax.plot(y_hub + ROTOR_RADIUS * np.cos(circle), z_hub + ROTOR_RADIUS *
                    np.sin(circle), "w--", lw=1)  # fmt: skip
            ax.set_xlim(y_hub + 2.5 * ROTOR_RADIUS, y_hub - 2.5 * ROTOR_RADIUS)  # viewer's view
            ax.set_ylim(0.0, min(z[-1], z_hub + 2.5 * ROTOR_RADIUS))
            ax.set_aspect("equal")
            ax.set_xlabel("y [m] (seen from upstream)")
            ax.set_ylabel("z [m]")
            ax.set_title(f"{folder.name}: u at {probe}, {label}", fontsize=8)
            fig.colorbar(mesh, ax=ax, label="u [m/s]", shrink=0.8)
    fig.tight_layout()
    return _save(fig, out)


def plot_turbine_power(
    folders: list[str | Path], out: str | Path, t_start: float = 0.0
) -> tuple[Path, dict[str, dict[str, float]]]:
    """Generator power [MW] of every turbine and their sum, per run, after ``t_start`` [s].

    Returns the PNG path and the mean powers {run: {turbine or "farm": W}}."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    means: dict[str, dict[str, float]] = {}
    for k, folder in enumerate(folders):
        folder = Path(folder)
        ds = open_timeseries(folder)
        t = ds["time"].values
        keep = t >= t_start
        names = turbine_names(ds)
        farm = np.zeros(int(keep.sum()))
        run_means = {}
        for j, name in enumerate(names[:2]):
            p = ds[f"{name}_turbine.generator_power"].values[keep]
            farm += p
            run_means[name] = float(p.mean())
            axes[j].plot(t[keep], p / 1e6, color=colors[k % len(colors)],
                         label=f"{folder.name} (mean {p.mean() / 1e6:.2f} MW)")  # fmt: skip
            axes[j].set_ylabel(f"{name} power [MW]")
        run_means["farm"] = float(farm.mean())
        axes[2].plot(t[keep], farm / 1e6, color=colors[k % len(colors)],
                     label=f"{folder.name} (mean {farm.mean() / 1e6:.2f} MW)")  # fmt: skip
        means[folder.name] = run_means
    axes[2].set_ylabel("sum [MW]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return _save(fig, out), means
