"""Inflow statistics of the report against a field with known speed, TI and shear."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from helix_cosim.study.inflow import inflow_statistics


def _means(alpha: float, ti: float, hub_speed: float = 9.0) -> xr.Dataset:
    x, y, z = (
        np.arange(10.0, 1600.0, 20.0),
        np.arange(10.0, 1200.0, 20.0),
        np.arange(10.0, 800.0, 20.0),
    )
    u = hub_speed * (z / 119.0) ** alpha
    u3 = np.broadcast_to(u, (x.size, y.size, z.size))
    uu = np.full_like(u3, (ti * hub_speed) ** 2)  # the same sigma_u at every height
    return xr.Dataset(
        {"u": (("x", "y", "z"), u3.copy()), "uu": (("x", "y", "z"), uu)},
        coords={"x": x, "y": y, "z": z},
    )


@pytest.mark.parametrize("alpha,ti", [(0.1, 0.05), (0.2, 0.08)])
def test_recovers_the_power_law_and_ti(alpha: float, ti: float) -> None:
    stats = inflow_statistics(_means(alpha, ti))
    # linear interpolation of a power law between 20 m grid points: ~0.2 % at the hub
    assert stats.hub_speed == pytest.approx(9.0, rel=3e-3)
    assert stats.turbulence_intensity == pytest.approx(ti, rel=3e-3)
    assert stats.shear_exponent == pytest.approx(alpha, rel=0.02)


def test_missing_variance_is_named() -> None:
    with pytest.raises(ValueError, match="'uu'"):
        inflow_statistics(_means(0.1, 0.05)[["u"]])
