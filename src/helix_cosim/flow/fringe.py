"""Fringe region: forces the flow back to an inflow state near the outlet end.

With periodic x, a fringe region at the end of the domain, where the momentum equation gets
the term -lambda(x) (u - u_target), turns the x direction into inflow/outflow: the wakes
leaving the domain are damped and the flow re-entering at x = 0 is the target (Spalart &
Watmuff 1993; Nordstrom, Nordin & Henningson 1999, SIAM J. Sci. Comput. 20, whose smooth
profile is used here):

    lambda(x) = lambda_max [S((x - x_start) / d_rise) - S((x - x_end) / d_fall + 1)],
    S(a) = 0 (a <= 0),  1 / (1 + exp(1 / (a - 1) + 1 / a)) (0 < a < 1),  1 (a >= 1).

Default: the last 400 m (12.5 % of the default 3.2 km domain, 2.2 D), rise and fall over a
quarter of it each, lambda_max = 0.5 1/s: a fluid parcel spends ~30 s in the plateau, so
deviations from the target decay by exp(-15). lambda_max dt must stay below the real-axis
stability limit of RK3 (2.51); FringeSettings rejects lambda_max dt > 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import Grid


def smooth_step(a: np.ndarray) -> np.ndarray:
    """C-infinity step S(a) of Nordstrom et al. (1999): 0 for a <= 0, 1 for a >= 1."""
    a = np.asarray(a, dtype=np.float64)
    out = np.where(a >= 1.0, 1.0, 0.0)
    inside = (a > 0.0) & (a < 1.0)
    ai = a[inside]
    out[inside] = 1.0 / (1.0 + np.exp(1.0 / (ai - 1.0) + 1.0 / ai))
    return out


@dataclass(frozen=True)
class FringeSettings:
    """Fringe geometry and strength.

    Attributes:
        length: fringe length at the outlet end of the domain [m].
        rise_fraction, fall_fraction: fractions of ``length`` over which lambda ramps up and
            down [-].
        strength: lambda_max [1/s].
    """

    length: float = 400.0
    rise_fraction: float = 0.25
    fall_fraction: float = 0.25
    strength: float = 0.5

    def validate(self, grid: Grid, dt: float) -> None:
        """Raise ValueError naming the key if the fringe does not fit the grid or dt."""
        if not 2.0 * grid.dx <= self.length <= 0.5 * grid.lx:
            raise ValueError(
                f"fringe.length must be between 2 dx = {2 * grid.dx} m and half the domain "
                f"length {0.5 * grid.lx} m, got {self.length}"
            )
        for key in ("rise_fraction", "fall_fraction"):
            value = getattr(self, key)
            if not 0.0 < value <= 0.5:
                raise ValueError(f"fringe.{key} must be in (0, 0.5], got {value}")
        if not self.strength > 0.0:
            raise ValueError(f"fringe.strength must be > 0 1/s, got {self.strength}")
        if self.strength * dt > 2.0:
            raise ValueError(
                f"fringe.strength * dt = {self.strength * dt:.3g} must be <= 2 (RK3 stability)"
            )

    def rate(self, x: np.ndarray, lx: float) -> np.ndarray:
        """lambda(x) [1/s] for positions x in [0, lx) [m]."""
        x_start = lx - self.length
        rise = self.rise_fraction * self.length
        fall = self.fall_fraction * self.length
        x = np.asarray(x, dtype=np.float64)
        return self.strength * (
            smooth_step((x - x_start) / rise) - smooth_step((x - lx) / fall + 1.0)
        )

    def rates(self, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
        """lambda at the u faces and at the cell centres (used for v and w) [1/s]."""
        return self.rate(grid.x_faces, grid.lx), self.rate(grid.x_centres, grid.lx)
