"""MBC (Coleman) transform: identities, conventions, shapes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helix_cosim.control import blade_azimuths, mbc_forward, mbc_inverse

RNG = np.random.default_rng(20240611)


def test_blade_azimuths_spacing_and_shape():
    psi = blade_azimuths(np.array([0.0, 1.0]))
    assert psi.shape == (2, 3)
    np.testing.assert_allclose(psi[0], [0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0])
    np.testing.assert_allclose(np.diff(psi[1]), 2.0 * math.pi / 3.0)
    assert blade_azimuths(0.3).shape == (3,)


def test_inverse_of_forward_is_identity_vectorised():
    values = RNG.normal(size=(500, 3)) * 1e6
    azimuth = RNG.uniform(0.0, 2.0 * math.pi, size=500)
    c, t, y = mbc_forward(values, azimuth)
    assert np.shape(c) == (500,)
    np.testing.assert_allclose(mbc_inverse(c, t, y, azimuth), values, rtol=1e-12, atol=1e-6)


def test_forward_of_inverse_is_identity():
    c, t, y = RNG.normal(size=(3, 200))
    azimuth = RNG.uniform(-10.0, 10.0, size=200)  # unwrapped azimuths work too
    back = mbc_forward(mbc_inverse(c, t, y, azimuth), azimuth)
    for got, want in zip(back, (c, t, y), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_scalar_sample_returns_floats():
    c, t, y = mbc_forward([1.0, 2.0, 3.0], 0.4)
    assert all(isinstance(v, float) for v in (c, t, y))
    assert c == pytest.approx(2.0)


def test_forward_matches_the_method_equations_directly():
    """Written out per blade as in docs/method.md (Coleman transform), for one sample."""
    m = np.array([3.0e6, -1.0e6, 0.5e6])
    psi1 = 0.7
    psi = [psi1 + b * 2.0 * math.pi / 3.0 for b in range(3)]
    c, t, y = mbc_forward(m, psi1)
    assert c == pytest.approx((2.0 / 3.0) * sum(0.5 * mb for mb in m))
    assert t == pytest.approx(
        (2.0 / 3.0) * sum(math.cos(p) * mb for p, mb in zip(psi, m, strict=True))
    )
    assert y == pytest.approx(
        (2.0 / 3.0) * sum(math.sin(p) * mb for p, mb in zip(psi, m, strict=True))
    )


def test_tilt_and_yaw_conventions_against_blade_geometry():
    """A blade load proportional to the blade's height above the hub (cos psi) is pure tilt;
    one proportional to -y (sin psi, blade tip at (0, -sin psi, cos psi)) is pure yaw."""
    psi1 = np.linspace(0.0, 2.0 * math.pi, 37)
    psi = blade_azimuths(psi1)
    c, t, y = mbc_forward(2.0 * np.cos(psi), psi1)
    np.testing.assert_allclose([c, y], 0.0, atol=1e-12)
    np.testing.assert_allclose(t, 2.0)
    c, t, y = mbc_forward(-3.0 * np.sin(psi), psi1)
    np.testing.assert_allclose([c, t], 0.0, atol=1e-12)
    np.testing.assert_allclose(y, -3.0)


def test_physical_hub_moment_is_three_halves_of_mbc_tilt():
    """docs/interfaces.md: sum_b M_b cos psi_b = (3/2) MBC tilt."""
    m = RNG.normal(size=(50, 3))
    psi1 = RNG.uniform(0.0, 2.0 * math.pi, size=50)
    _, t, y = mbc_forward(m, psi1)
    psi = blade_azimuths(psi1)
    np.testing.assert_allclose(np.sum(m * np.cos(psi), axis=-1), 1.5 * t)
    np.testing.assert_allclose(np.sum(m * np.sin(psi), axis=-1), 1.5 * y)


def test_bad_shape_raises():
    with pytest.raises(ValueError, match="blade_values"):
        mbc_forward(np.zeros((4, 2)), 0.0)
    with pytest.raises(ValueError, match="blade_values"):
        mbc_forward(1.0, 0.0)
