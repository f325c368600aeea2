"""Inflow: Mann box generation, cache reuse/keying, turbulent target statistics, fringe."""

import json

import numpy as np
import pytest

from helix_cosim.flow.fringe import FringeSettings, smooth_step
from helix_cosim.flow.grid import Grid
from helix_cosim.flow.inflow import TurbulentInflow, UniformInflow
from helix_cosim.flow.turbulence_box import (
    MannBoxSpec,
    box_checksum,
    default_cache_dir,
    load_or_generate,
)


def _spec(seed: int = 3) -> MannBoxSpec:
    # L small against the 320 m x 240 m cross-section so the box holds the large eddies.
    return MannBoxSpec(nx=64, ny=16, nz=12, dx=20.0, dy=20.0, dz=20.0, length_scale=40.0, seed=seed)


def test_mann_box_is_cached_and_reused(tmp_path) -> None:
    box, path = load_or_generate(_spec(), tmp_path)
    assert box.shape == (3, 64, 16, 12) and box.dtype == np.float32
    assert box[0].std() == pytest.approx(1.0, rel=1e-5)
    assert abs(box[0].mean()) < 1e-5
    # Mann/IEC anisotropy: sigma_v, sigma_w below sigma_u.
    assert box[2].std() < box[1].std() < 1.0
    mtime = path.stat().st_mtime_ns
    again, path2 = load_or_generate(_spec(), tmp_path)
    assert path2 == path and path.stat().st_mtime_ns == mtime
    assert np.array_equal(again, box)
    other, path3 = load_or_generate(_spec(seed=4), tmp_path)
    assert path3 != path and not np.allclose(other, box)
    assert path.with_suffix(".json").exists()


def test_cache_dir_from_environment(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("HELIX_COSIM_CACHE", str(tmp_path / "c"))
    assert default_cache_dir() == tmp_path / "c"
    monkeypatch.delenv("HELIX_COSIM_CACHE")
    assert default_cache_dir().name == "helix-cosim"


def test_turbulent_target_has_log_profile_and_requested_ti(tmp_path) -> None:
    grid = Grid(40, 16, 12, 20.0, 20.0, 20.0)
    box, _ = load_or_generate(MannBoxSpec(256, 16, 12, 20.0, 20.0, 20.0, seed=5), tmp_path)
    inflow = TurbulentInflow(grid, 9.0, 119.0, 2e-4, 0.05, box, np.arange(30, 40))
    assert inflow.mean_profile(np.array([119.0]))[0] == pytest.approx(9.0)
    u = np.zeros(grid.shape)
    v, w = np.zeros(grid.shape), np.zeros(grid.shape_w)
    samples = []
    for t in np.arange(0.0, 500.0, 10.0):  # the box passes by at 9 m/s
        inflow.fill_target(t, u, v, w)
        samples.append(u[35].copy())
    samples = np.array(samples)
    k_hub = int(119.0 // 20.0)
    sigma = samples[:, :, k_hub].std()
    assert sigma / 9.0 == pytest.approx(0.05, rel=0.25)  # finite sample of one box
    mean = samples.mean(axis=(0, 1))
    assert np.allclose(mean, inflow.mean_profile(grid.z_centres), atol=0.3)
    assert np.all(w[35, :, 0] == 0) and np.all(w[35, :, -1] == 0)
    # Frozen turbulence: the pattern moves downstream with the hub speed.
    inflow.fill_target(0.0, u, v, w)
    a = u[31].copy()
    inflow.fill_target(20.0 / 9.0, u, v, w)
    assert np.allclose(u[32], a, atol=1e-5)


def test_inflow_rejects_bad_input() -> None:
    grid = Grid(16, 8, 6, 20.0, 20.0, 20.0)
    with pytest.raises(ValueError, match="wind_speed"):
        UniformInflow(grid, 0.0)
    with pytest.raises(ValueError, match="turbulence box must have shape"):
        TurbulentInflow(grid, 9.0, 60.0, 2e-4, 0.05, np.zeros((3, 8, 4, 6)), np.arange(2))
    with pytest.raises(ValueError, match="mann box nx"):
        MannBoxSpec(nx=2, ny=8, nz=8, dx=1.0, dy=1.0, dz=1.0)


def test_fringe_profile_is_smooth_and_confined() -> None:
    grid = Grid(160, 8, 4, 20.0, 20.0, 20.0)
    fringe = FringeSettings()
    lam_u, lam_c = fringe.rates(grid)
    inside = grid.x_faces >= grid.lx - fringe.length
    assert np.all(lam_u[~inside] == 0.0)
    assert lam_u.max() == pytest.approx(fringe.strength, rel=1e-3)
    assert lam_u[-1] < 0.05 * fringe.strength  # falls back to ~0 at the periodic inlet
    assert np.all(np.abs(np.diff(lam_c)) < 0.4 * fringe.strength)  # ramps over 5 cells
    s = smooth_step(np.array([-1.0, 0.0, 0.5, 1.0, 2.0]))
    assert s.tolist() == pytest.approx([0.0, 0.0, 0.5, 1.0, 1.0])


def test_box_resampled_to_a_stretched_grid_keeps_the_inflow(tmp_path) -> None:
    """On a stretched grid the 20 m box is interpolated to the cell centres: identical where
    a centre coincides with a box point, the mean profile and TI as requested, and the same
    realisation as on the 20 m grid (correlation of the hub-height u series)."""
    from helix_cosim.flow.grid import WakeGridSpec
    from helix_cosim.flow.inflow import resample_box

    coarse = Grid(40, 16, 12, 20.0, 20.0, 20.0)
    fine = WakeGridSpec(cell=10.0, lx=800.0, ly=320.0, lz=240.0, margin=10.0).build(
        [(160.0, 119.0, 50.0)]
    )
    box, _ = load_or_generate(MannBoxSpec(256, 16, 12, 20.0, 20.0, 20.0, seed=5), tmp_path)
    assert resample_box(box, 20.0, 20.0, coarse) is box  # same lattice: untouched
    fine_box = resample_box(box, 20.0, 20.0, fine)
    assert fine_box.shape == (3, 256, fine.ny, fine.nz)
    yb, zb = (np.arange(16) + 0.5) * 20.0, (np.arange(12) + 0.5) * 20.0
    for j, y in enumerate(fine.y_centres):
        for k, z in enumerate(fine.z_centres):
            jb, kb = np.flatnonzero(np.isclose(yb, y)), np.flatnonzero(np.isclose(zb, z))
            if jb.size and kb.size:
                assert np.array_equal(fine_box[:, :, j, k], box[:, :, jb[0], kb[0]])
    # the fluctuation at a fine cell centre between box points is the interpolation of the
    # coarse grid's (the same realisation), sampled at the same x as it is advected
    from scipy.interpolate import RegularGridInterpolator

    j = int(np.argmin(np.abs(fine.y_centres - 171.0)))
    k = int(np.argmin(np.abs(fine.z_centres - 109.0)))
    point = (fine.y_centres[j], fine.z_centres[k])
    fluct = {}
    for name, grid in (("coarse", coarse), ("fine", fine)):
        columns = np.array([0])
        inflow = TurbulentInflow(grid, 9.0, 119.0, 2e-4, 0.05, box, columns,
                                 box_spacing=(20.0, 20.0, 20.0))  # fmt: skip
        u, v, w = np.zeros(grid.shape), np.zeros(grid.shape), np.zeros(grid.shape_w)
        mean = inflow.mean_profile(grid.z_centres)
        values = []
        for t in np.arange(0.0, 500.0, 2.0):
            inflow.fill_target(t, u, v, w)
            plane = u[0] - mean[None, :]
            if name == "coarse":
                interp = RegularGridInterpolator((grid.y_centres, grid.z_centres), plane)
                values.append(float(np.asarray(interp(point)).reshape(-1)[0]))
            else:
                values.append(float(plane[j, k]))
        fluct[name] = np.array(values)
    assert fluct["fine"].std() > 0.1  # turbulent (m/s), not a trivially equal zero series
    assert np.allclose(fluct["fine"], fluct["coarse"], atol=1e-5)


@pytest.mark.parametrize("damage", ["zeros", "truncated", "metadata"])
def test_a_damaged_cached_box_is_regenerated_with_a_warning_naming_it(tmp_path, damage) -> None:
    box, path = load_or_generate(_spec(), tmp_path)
    if damage == "zeros":  # a well-formed box of the right shape, but not the generated one
        np.save(path, np.zeros_like(box))
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[:1000])
    else:
        path.with_suffix(".json").unlink()
    with pytest.warns(UserWarning, match=str(path.name)):
        again, path2 = load_or_generate(_spec(), tmp_path)
    assert path2 == path and np.array_equal(again, box)
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["sha256"] == box_checksum(box)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a whole box loads without a warning
        assert np.array_equal(load_or_generate(_spec(), tmp_path)[0], box)
