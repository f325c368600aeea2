"""FlowModel API: lifecycle, substeps, coupling calls, probes, output files, blow-up."""

import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from helix_cosim.flow.errors import FlowBlowUpError
from helix_cosim.flow.model import FlowConfig, FlowModel

SMALL = {"grid": {"nx": 64, "ny": 24, "nz": 20}, "dt": 0.8}


def _model(tmp_path=None, **extra) -> FlowModel:
    data = {**SMALL, "turbines": [{"x": 300.0, "y": 240.0}], **extra}
    if tmp_path is not None:
        data["output"] = {"directory": str(tmp_path), "snapshot_interval": 4.0}
    return FlowModel(FlowConfig.from_dict(data))


def test_init_is_cheap_and_initialize_required() -> None:
    model = _model()
    assert model.solver is None and model.time == 0.0
    with pytest.raises(RuntimeError, match="initialize"):
        model.step(1.0)


def test_uniform_flow_without_forces_stays_uniform_and_substeps() -> None:
    model = _model()
    model.initialize()
    model.step(2.0)  # ceil(2.0 / 0.8) = 3 substeps
    assert model.time == pytest.approx(2.0)
    # CFL of a substep of 2/3 s at 9 m/s on 20 m cells (one 2-s step would give 0.9)
    assert model.last_cfl == pytest.approx(9.0 * (2.0 / 3.0) / 20.0, rel=1e-4)
    assert np.allclose(model.solver.u, 9.0, atol=1e-5)
    u, v, w = model.point_velocities(0)
    assert u.shape == (16 * 32,) and np.allclose(u, 9.0, atol=1e-5)
    assert model.rotor_averaged_wind_speed(0) == pytest.approx(9.0, abs=1e-5)
    probes = model.probe_values()
    assert set(probes) == {
        f"T1_probe_{d}D_{q}" for d in (3, 5, 7) for q in ("u_disk", "u3_disk", "wake_y", "wake_z")
    }
    assert probes["T1_probe_3D_u_disk"] == pytest.approx(9.0, abs=1e-5)
    assert probes["T1_probe_3D_u3_disk"] == pytest.approx(729.0, rel=1e-5)
    assert np.isnan(probes["T1_probe_3D_wake_y"])  # no deficit, no centre


def test_forces_make_a_centred_wake(tmp_path) -> None:
    model = _model(tmp_path, probes=[{"distance": 1.0}, {"distance": 2.0, "name": "two"}])
    model.initialize()
    n = model.n_points(0)
    disk = model._disks[0]
    thrust = 0.5 * 1.225 * np.pi * 89.15**2 * 0.75 * 81.0
    for _ in range(25):
        model.set_point_forces(
            0, -thrust * disk.radius / disk.radius.sum(), np.zeros(n), np.zeros(n)
        )
        model.step(1.6)
    p = model.probe_values()
    assert set(p) >= {"T1_probe_1D_u_disk", "two_u_disk"}
    assert p["T1_probe_1D_u_disk"] < 8.0  # wake
    assert p["T1_probe_1D_wake_y"] == pytest.approx(240.0, abs=5.0)  # symmetric load: on axis
    assert p["T1_probe_1D_wake_z"] == pytest.approx(119.0, abs=20.0)
    assert model.rotor_averaged_wind_speed(0) < 8.5
    model.close()
    snaps = xr.open_dataset(tmp_path / "flow_snapshots.nc", engine="h5netcdf")
    assert snaps.sizes["time"] == 11  # t = 0, 4, ..., 40 s
    assert snaps["hub_u"].attrs["units"] == "m/s" and snaps["x"].attrs["units"] == "m"
    assert float(snaps["hub_u"].isel(time=-1).min()) < 8.0
    means = xr.open_dataset(tmp_path / "flow_means.nc", engine="h5netcdf")
    assert set(means.data_vars) >= {"u", "v", "w", "uu", "ww", "uw"}
    assert means.attrs["samples"] > 1


def test_coupling_input_validation() -> None:
    model = _model()
    model.initialize()
    n = model.n_points(0)
    with pytest.raises(ValueError, match="fx must have 512 values"):
        model.set_point_forces(0, np.zeros(3), np.zeros(n), np.zeros(n))
    with pytest.raises(ValueError, match="turbine must be an index in \\[0, 1\\)"):
        model.point_velocities(1)
    with pytest.raises(ValueError, match="fy of turbine 0 contains non-finite"):
        model.set_point_forces(0, np.zeros(n), np.full(n, np.nan), np.zeros(n))
    with pytest.raises(ValueError, match="dt must be a positive"):
        model.step(0.0)


def test_blow_up_leaves_readable_snapshot_file(tmp_path) -> None:
    model = _model(tmp_path)
    model.initialize()
    model.step(8.0)
    model.solver.u[10, 5, 3] = np.inf
    with pytest.raises(FlowBlowUpError) as info:
        model.step(0.8)
    assert info.value.quantity == "u" and info.value.location == pytest.approx((200, 110, 70))
    # Read it from another process without closing the model, as a user would.
    code = (
        "import xarray as xr, sys; "
        f"d = xr.open_dataset(r'{tmp_path / 'flow_snapshots.nc'}', engine='h5netcdf'); "
        "print(d.sizes['time'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.strip()) == 3  # t = 0, 4, 8 s
    model.close()


def test_time_means_and_variances_match_numpy(tmp_path) -> None:
    """FlowOutput's running sums (operators.add_moments) against numpy mean and var."""
    from helix_cosim.flow.grid import Grid
    from helix_cosim.flow.output import FlowOutput, OutputSettings

    grid = Grid(8, 6, 4, 20.0, 20.0, 20.0)
    out = FlowOutput(grid, OutputSettings(directory=str(tmp_path)), 40.0, 60.0, {})
    rng = np.random.default_rng(3)
    samples = [rng.normal(8.0, 1.0, (3, *grid.shape)).astype(np.float32) for _ in range(5)]
    for n, (uc, vc, wc) in enumerate(samples):
        out.accumulate(float(n), uc, vc, wc)
    means = out.means()
    u, v, w = (np.stack([s[c].astype(np.float64) for s in samples]) for c in range(3))
    assert means.attrs["samples"] == 5
    assert np.allclose(means["u"], u.mean(0), rtol=1e-6)
    assert np.allclose(means["uu"], u.var(0), rtol=1e-4, atol=1e-5)
    assert np.allclose(means["vv"], v.var(0), rtol=1e-4, atol=1e-5)
    assert np.allclose(means["ww"], w.var(0), rtol=1e-4, atol=1e-5)
    assert np.allclose(means["uw"], (u * w).mean(0) - u.mean(0) * w.mean(0), atol=1e-4)
    out.close()


def test_wake_grid_model_runs_with_probes_and_a_centred_wake(tmp_path) -> None:
    """The whole model on a stretched wake grid: turbulent inflow through the resampled box,
    forces, probes (disk averages and wake centre on the stretched cross-plane)."""
    cfg = FlowConfig.from_dict({
        "inflow": "uniform", "grid": {"cell": 20.0, "lx": 960.0, "ly": 800.0, "lz": 500.0,
                                      "max_cell": 40.0, "margin": 40.0},
        "turbines": [{"x": 300.0, "y": 400.0}], "kernel_width": 30.0, "dt": 1.6,
        "probes": [{"distance": 1.0}],
    })  # fmt: skip
    assert not cfg.grid.uniform
    model = FlowModel(cfg)
    model.initialize()
    n, disk = model.n_points(0), model._disks[0]
    thrust = 0.5 * 1.225 * np.pi * 89.15**2 * 0.75 * 81.0
    for _ in range(20):
        model.set_point_forces(0, -thrust * disk.radius / disk.radius.sum(), np.zeros(n),
                               np.zeros(n))  # fmt: skip
        model.step(1.6)
    p = model.probe_values()
    assert p["T1_probe_1D_u_disk"] < 8.0
    assert p["T1_probe_1D_wake_y"] == pytest.approx(400.0, abs=5.0)
    assert p["T1_probe_1D_wake_z"] == pytest.approx(119.0, abs=20.0)
    assert np.abs(model.solver.divergence()).max() < 1e-5
