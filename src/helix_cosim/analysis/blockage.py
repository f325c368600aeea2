"""Blockage of a rotor in a bounded domain: the unconfined stream with the same rotor state.

The textbook model, kept as the reference a measurement is compared with: in our LES the
greedy rotor's blockage effect is a third to a quarter of what this model predicts
(tools/blockage_check.py, docs/flow.md "Blockage"), so the convergence ladder corrects with
the measured effect instead (study/convergence.py ``MEASURED_BLOCKAGE_SLOPE``).

The LES domain is a channel: free-slip lid and ground, periodic sides (a row of image rotors
one domain width apart). A rotor that blocks the fraction B = A / (L_y L_z) of the cross-section
pushes more flow through its disk than in an unbounded stream at the same upstream speed U,
so it produces more power and thrust than a BEM solution at U. Comparing the two therefore
needs the speed U' of the unbounded stream in which the rotor would run in the same state.

Model: the linear-momentum actuator disk in a channel (Garrett & Cummins, J. Fluid Mech. 588,
2007; Houlsby, Draper & Oldfield, OUEL 2297/08, 2008), inviscid, the free surface replaced by
the lid. With U = 1, rho = 1, channel area 1, disk area B, disk speed alpha, core wake speed
beta_w and bypass speed beta_b far downstream (equal pressure across both there):

    C_T = beta_b^2 - beta_w^2                               (Bernoulli in core and bypass)
    1 = B alpha + (1 - B alpha / beta_w) beta_b             (continuity)
    (beta_b^2 - 1) / 2 - B C_T / 2
        = B alpha beta_w + (1 - B alpha / beta_w) beta_b^2 - 1    (axial momentum)

with C_T = T / (1/2 rho A U^2). The unbounded stream with the same thrust and the same disk
speed (Glauert's principle for wind-tunnel corrections, Glauert 1935; as in Bahaj et al.,
Renewable Energy 32, 2007, and Mikkelsen & Sorensen, 2002) has speed

    U' / U = alpha + C_T / (4 alpha)

(from T = 2 rho A u_t (U' - u_t) of momentum theory at u_t = alpha U). The rotor's power and
thrust at U' in BEM are then the unconfined reference for the confined run. For small B this
is Glauert's first-order result U'/U = 1 + C_T B / (4 sqrt(1 - C_T)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq

#: the channel model needs 0 < B < this (a disk that fills the channel has no bypass)
MAX_BLOCKAGE = 0.5
#: C_T (on the upstream speed) may exceed 1 in a channel (the optimum does for B > ~0.05)
MAX_THRUST_COEFFICIENT = 3.0


@dataclass(frozen=True)
class ChannelDisk:
    """Actuator disk in a channel, speeds in units of the upstream speed U [-].

    Attributes:
        thrust_coefficient: C_T on U and the disk area; blockage: B = A / A_channel.
        disk: alpha, the speed through the disk; wake: beta_w, core wake speed far behind;
        bypass: beta_b, the bypass speed there; unconfined_speed: U' / U (module docstring).
    """

    thrust_coefficient: float
    blockage: float
    disk: float
    wake: float
    bypass: float
    unconfined_speed: float


def _bypass_and_disk(ct: float, b: float, wake: float) -> tuple[float, float]:
    bypass = math.sqrt(ct + wake * wake)
    return bypass, wake * (bypass - 1.0) / (b * (bypass - wake))


def _momentum_residual(ct: float, b: float, wake: float) -> float:
    bypass, disk = _bypass_and_disk(ct, b, wake)
    core = b * disk / wake  # far-wake core area
    lhs = 0.5 * (bypass * bypass - 1.0) - 0.5 * b * ct
    rhs = core * wake * wake + (1.0 - core) * bypass * bypass - 1.0
    return lhs - rhs


def channel_disk(thrust_coefficient: float, blockage: float) -> ChannelDisk:
    """Solve the channel actuator disk (module docstring) for C_T in (0,
    MAX_THRUST_COEFFICIENT] on the upstream speed and blockage B in (0, MAX_BLOCKAGE).
    ValueError names the bad argument."""
    ct, b = float(thrust_coefficient), float(blockage)
    if not (math.isfinite(ct) and 0.0 < ct <= MAX_THRUST_COEFFICIENT):
        raise ValueError(f"thrust_coefficient must be in (0, {MAX_THRUST_COEFFICIENT}], "
                         f"got {thrust_coefficient!r}")
    if not (math.isfinite(b) and 0.0 < b < MAX_BLOCKAGE):
        raise ValueError(f"blockage must be in (0, {MAX_BLOCKAGE}), got {blockage!r}")
    # physical branch: the bypass is faster than the upstream flow (beta_b > 1, i.e. beta_w >
    # sqrt(1 - C_T), where the disk speed -> 0+ and the residual -> -B C_T / 2 < 0) and the
    # core wake slower (beta_w < 1, where the residual is > 0)
    lo, hi = math.sqrt(max(1.0 - ct, 0.0)) * (1.0 + 1e-12) + 1e-15, 1.0 - 1e-12
    if _momentum_residual(ct, b, lo) >= 0.0:  # no core flow left: beyond the disk's limit
        raise ValueError(f"thrust_coefficient {ct!r} is more than a disk of blockage {b!r} "
                         "can carry with a through-flow (channel momentum theory)")
    wake = brentq(lambda w: _momentum_residual(ct, b, w), lo, hi, xtol=1e-14, rtol=1e-14)
    bypass, disk = _bypass_and_disk(ct, b, wake)
    return ChannelDisk(ct, b, disk, wake, bypass, disk + ct / (4.0 * disk))


def unconfined_speed_ratio(thrust_coefficient: float, blockage: float) -> float:
    """U' / U [-]: the unbounded stream in which the rotor's thrust and disk speed are those
    it has in the channel (module docstring)."""
    return channel_disk(thrust_coefficient, blockage).unconfined_speed
