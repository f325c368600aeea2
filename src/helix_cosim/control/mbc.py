"""Multi-blade coordinate (Coleman) transform for a three-bladed rotor.

Conventions (docs/interfaces.md, docs/method.md): azimuth psi = 0 is blade 1 pointing up and
increases in the direction of rotation; blade b has psi_b = psi_1 + (b - 1) 2 pi / 3.

Forward (rotating frame -> fixed frame), for example blade root moments M_b [N m]::

    M_0    = (2/3) sum_b 0.5 M_b         (collective, = the blade mean)
    M_tilt = (2/3) sum_b cos(psi_b) M_b
    M_yaw  = (2/3) sum_b sin(psi_b) M_b

Inverse (fixed frame -> rotating frame), for example pitch signals [rad]::

    theta_b = theta_0 + cos(psi_b) theta_tilt + sin(psi_b) theta_yaw

For three equally spaced blades sum_b cos^2 = sum_b sin^2 = 3/2 and the cross sums vanish, so
the two maps are exact inverses of each other. Units pass through unchanged.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

N_BLADES = 3
BLADE_SPACING = 2.0 * np.pi / N_BLADES  # rad between neighbouring blades

FloatOrArray = float | NDArray[np.float64]


def blade_azimuths(azimuth1: ArrayLike) -> NDArray[np.float64]:
    """Azimuths of the three blades [rad], shape ``(..., 3)``, from blade 1's azimuth [rad].

    Not wrapped to [0, 2 pi): the transforms only use cos and sin.
    """
    psi1 = np.asarray(azimuth1, dtype=float)
    return psi1[..., np.newaxis] + BLADE_SPACING * np.arange(N_BLADES)


def mbc_forward(
    blade_values: ArrayLike, azimuth1: ArrayLike
) -> tuple[FloatOrArray, FloatOrArray, FloatOrArray]:
    """Forward MBC: per-blade values ``(..., 3)`` -> (collective, tilt, yaw), each of shape ``...``.

    ``azimuth1`` [rad] is a scalar or broadcasts against ``blade_values[..., 0]`` (one azimuth
    per time sample). Returns floats for a single sample.
    """
    values = np.asarray(blade_values, dtype=float)
    if values.ndim == 0 or values.shape[-1] != N_BLADES:
        raise ValueError(
            f"blade_values must have a last axis of length {N_BLADES}, got shape {values.shape}"
        )
    psi = blade_azimuths(azimuth1)
    collective = values.mean(axis=-1)  # (2/3) * sum(0.5 * M_b)
    tilt = (2.0 / 3.0) * np.sum(np.cos(psi) * values, axis=-1)
    yaw = (2.0 / 3.0) * np.sum(np.sin(psi) * values, axis=-1)
    return _scalarise(collective), _scalarise(tilt), _scalarise(yaw)


def mbc_inverse(
    collective: ArrayLike, tilt: ArrayLike, yaw: ArrayLike, azimuth1: ArrayLike
) -> NDArray[np.float64]:
    """Inverse MBC: fixed-frame (collective, tilt, yaw) -> per-blade values of shape ``(..., 3)``.

    All inputs broadcast against each other (scalars or arrays of time samples).
    """
    psi = blade_azimuths(azimuth1)
    c = np.asarray(collective, dtype=float)[..., np.newaxis]
    t = np.asarray(tilt, dtype=float)[..., np.newaxis]
    y = np.asarray(yaw, dtype=float)[..., np.newaxis]
    return c + np.cos(psi) * t + np.sin(psi) * y


def _scalarise(x: NDArray[np.float64]) -> FloatOrArray:
    """Return a Python float for 0-d results, the array otherwise."""
    return float(x) if np.ndim(x) == 0 else x
