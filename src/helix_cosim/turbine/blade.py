"""Blade elements for the aerodynamic integration and polars blended by relative thickness.

Blade stations: the 40 data stations of the DTU HAWC2 blade axis (2.8-89.166 m, see
data/dtu10mw/PROVENANCE.md) are unevenly spaced, so the elements are a resampling: ``n``
elements between root and tip with cosine-spaced edges (clustered at root and tip, where the
Prandtl factors change fastest) and the midpoint rule. Chord, twist and thickness are
interpolated linearly in radius between the stations and held constant beyond the last one
(the 0.034 m between the blade's 89.166 m and the rotor's tip radius 89.2 m keeps the tip
chord 0.6 m; the tip-loss factor takes the load to zero there anyway).

Polar blending: the coefficients of an element with relative thickness t are interpolated
linearly in t between the two airfoils whose thickness brackets t (the usual practice of
HAWC2's thickness-interpolated airfoil sets), with t clamped to the thinnest (24.1 %) and the
thickest (cylinder, 100 %) airfoil. SOWFA instead truncates a linearly interpolated airfoil
index to an integer, which makes the polar jump at arbitrary radii and gives, e.g., the 93 %
thick station a 60 % airfoil.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from helix_cosim.turbine.properties import BladeGeometry, Polar, TurbineProperties

SPACINGS = ("cosine", "uniform")


@dataclass(frozen=True)
class BladeElements:
    """Blade elements of one blade (all arrays (n,)).

    Attributes:
        radius: element centre from the rotor centre [m].
        width: radial width dr [m] (sums to tip - root).
        chord: chord [m].
        twist: twist [rad].
        rel_thickness: relative thickness [-].
    """

    radius: np.ndarray
    width: np.ndarray
    chord: np.ndarray
    twist: np.ndarray
    rel_thickness: np.ndarray

    @property
    def n(self) -> int:
        """Number of elements."""
        return int(self.radius.size)


def element_edges(root_radius: float, tip_radius: float, n: int, spacing: str) -> np.ndarray:
    """Radii of the n + 1 element edges [m] from root to tip."""
    if n < 1:
        raise ValueError(f"number of elements must be >= 1, got {n!r}")
    if spacing == "cosine":
        s = 0.5 * (1.0 - np.cos(np.pi * np.arange(n + 1) / n))
    elif spacing == "uniform":
        s = np.arange(n + 1) / n
    else:
        raise ValueError(f"spacing must be one of {SPACINGS}, got {spacing!r}")
    return root_radius + (tip_radius - root_radius) * s


def interpolate_blade(geom: BladeGeometry, radius: np.ndarray, width: np.ndarray) -> BladeElements:
    """Elements at the given centre radii [m] with widths [m]; planform interpolated linearly."""
    r = np.asarray(radius, dtype=float)
    return BladeElements(
        radius=r,
        width=np.asarray(width, dtype=float),
        chord=np.interp(r, geom.radius, geom.chord),
        twist=np.interp(r, geom.radius, geom.twist),
        rel_thickness=np.interp(r, geom.radius, geom.rel_thickness),
    )


def make_elements(props: TurbineProperties, n: int = 40, spacing: str = "cosine") -> BladeElements:
    """Resample the blade of ``props`` into n elements between root and tip radius."""
    edges = element_edges(props.root_radius, props.tip_radius, n, spacing)
    return interpolate_blade(props.blade, 0.5 * (edges[:-1] + edges[1:]), np.diff(edges))


class BlendedPolars:
    """Per-element lift/drag tables blended by thickness; vectorised lookup in alpha.

    The tables are built once on the union of the polars' alpha grids (all -pi..pi); a lookup
    interpolates linearly in alpha (alpha wrapped into [-pi, pi)).
    """

    def __init__(self, polars: tuple[Polar, ...], rel_thickness: np.ndarray) -> None:
        if not polars:
            raise ValueError("polars must not be empty")
        ordered = sorted(polars, key=lambda p: p.relative_thickness)
        grid = np.unique(np.concatenate([p.alpha for p in ordered]))
        cl = np.array([np.interp(grid, p.alpha, p.cl) for p in ordered])  # (n_airfoil, n_a)
        cd = np.array([np.interp(grid, p.alpha, p.cd) for p in ordered])
        thick = np.array([p.relative_thickness for p in ordered])
        t = np.clip(np.asarray(rel_thickness, dtype=float), thick[0], thick[-1])
        # Weight of each airfoil per element: linear in thickness between the bracketing pair.
        weights = np.zeros((t.size, thick.size))
        if thick.size == 1:
            weights[:, 0] = 1.0
        else:
            hi = np.clip(np.searchsorted(thick, t, side="left"), 1, thick.size - 1)
            lo = hi - 1
            w_hi = (t - thick[lo]) / (thick[hi] - thick[lo])
            rows = np.arange(t.size)
            weights[rows, lo] = 1.0 - w_hi
            weights[rows, hi] += w_hi
        self.weights = weights
        self.alpha_grid = grid
        self.cl_table = weights @ cl  # (n_elem, n_a)
        self.cd_table = weights @ cd
        self._flat_cl = self.cl_table.ravel()
        self._flat_cd = self.cd_table.ravel()
        self._n_alpha = grid.size
        self._dalpha = np.diff(grid)

    @property
    def n_elements(self) -> int:
        """Number of elements (rows of the tables)."""
        return int(self.cl_table.shape[0])

    def coefficients(self, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lift and drag coefficients [-] at ``alpha`` [rad].

        ``alpha`` has shape (..., n_elements): its last axis is the element index.
        """
        a = np.asarray(alpha, dtype=float)
        a = (a + np.pi) % (2.0 * np.pi) - np.pi
        idx = np.searchsorted(self.alpha_grid, a, side="right") - 1
        np.clip(idx, 0, self._n_alpha - 2, out=idx)
        w = (a - self.alpha_grid[idx]) / self._dalpha[idx]
        flat = idx + self._n_alpha * np.arange(self.n_elements)
        cl0, cl1 = self._flat_cl[flat], self._flat_cl[flat + 1]
        cd0, cd1 = self._flat_cd[flat], self._flat_cd[flat + 1]
        return cl0 + w * (cl1 - cl0), cd0 + w * (cd1 - cd0)
