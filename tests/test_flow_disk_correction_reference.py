"""The filtered-disk correction against a reference saved from the all-float64 code (commit
6cf5494, dense convolution matrices), and its factorised operators against those matrices.

``tests/data/disk_correction_reference.npz``: the actuator points of one DTU 10 MW rotor on
the default grid (eps 40 m, 33 x 33 auxiliary points) and with eps = 60 m, a sheared and noisy
sampled velocity (7 m/s at the hub), the point forces the coupled rotor gives for it, and the
corrected velocity u_d of the float64 code. Tolerance 1e-4 m/s (the converged value must not
move by more). The float32 dense products used in between were 5e-6 m/s from it; the
factorised float64 operators are 6e-8 m/s from it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helix_cosim.flow.disk_correction import FilteredDiskCorrection

REFERENCE = Path(__file__).resolve().parent / "data" / "disk_correction_reference.npz"
TOL = 1e-4  # m/s


@pytest.mark.parametrize("case", ["default", "wide"])
def test_correction_matches_float64_reference(case: str) -> None:
    ref = np.load(REFERENCE)

    def r(key: str) -> np.ndarray:
        return ref[f"{case}_{key}"]

    corr = FilteredDiskCorrection(r("y"), r("z"), r("area"), float(r("eps")), float(r("rho")))
    u_d = corr.correct(r("u"), r("fx"))
    err = np.max(np.abs(u_d - r("ud")))
    assert err < TOL, f"{case}: max |u_d - reference| = {err:.3g} m/s"
    assert np.max(np.abs(r("ud") - r("u"))) > 100 * TOL  # the correction is not trivial


def test_separable_operators_equal_the_dense_kernel_matrices() -> None:
    """The factorised spreading, sampling and free-speed averaging are the dense convolution
    matrices of the module docstring (built here from the 2-D Gaussian), to round-off."""
    ref = np.load(REFERENCE)
    y, z, area, eps = ref["default_y"], ref["default_z"], ref["default_area"], 40.0
    corr = FilteredDiskCorrection(y, z, area, eps, 1.225)
    d2 = (corr.aux_y[:, None] - y[None, :]) ** 2 + (corr.aux_z[:, None] - z[None, :]) ** 2
    s1 = np.exp(-d2 / eps**2) / (np.pi * eps**2)  # (n_aux, n)
    spread = s1 * area[None, :]
    sample = s1.T / s1.T.sum(axis=1, keepdims=True)
    weights = spread / spread.sum(axis=1, keepdims=True)
    rng = np.random.default_rng(3)
    q, field = rng.uniform(0.0, 300.0, y.size), rng.uniform(5.0, 9.0, corr.n_aux)
    np.testing.assert_allclose(corr.spread_to_aux(q), spread @ q, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(corr.sample_from_aux(field), sample @ field, rtol=1e-12)
    np.testing.assert_allclose(corr.free_speed_to_aux(q), weights @ q, rtol=1e-12)
    np.testing.assert_allclose(corr.sample_from_aux(np.full(corr.n_aux, 7.0)), 7.0, rtol=1e-14)


def test_narrow_kernel_factors_hold_no_subnormals() -> None:
    """At a kernel far narrower than any shipped level (eps 6 m on the 178 m rotor) the far
    factors are set to 0 instead of becoming subnormal, so every product stays a normal
    float64; the operators still reproduce a uniform field and conserve the spread load."""
    from helix_cosim.flow.disk_correction import MIN_KERNEL_FACTOR

    ref = np.load(REFERENCE)
    y, z, area = ref["default_y"], ref["default_z"], ref["default_area"]
    corr = FilteredDiskCorrection(y, z, area, 6.0, 1.225)
    for g, aux, pts in ((corr._gy, corr.aux_y, y), (corr._gz, corr.aux_z, z)):
        assert np.all((g == 0.0) | (g >= MIN_KERNEL_FACTOR))
        # the case exercises the clipping: the plain Gaussian has entries in (0, 1e-150)
        lattice = np.unique(aux)
        raw = np.exp(-((lattice[:, None] - pts[None, :]) ** 2) / 6.0**2)
        assert np.any((raw > 0.0) & (raw < MIN_KERNEL_FACTOR))
    np.testing.assert_allclose(corr.sample_from_aux(np.full(corr.n_aux, 8.0)), 8.0, rtol=1e-13)
    h2 = (6.0 / 3.0) ** 2  # aux cell area, AUX_POINTS_PER_WIDTH = 3
    q = np.full(y.size, 100.0)
    assert corr.spread_to_aux(q).sum() * h2 == pytest.approx(np.sum(q * area), rel=1e-3)
