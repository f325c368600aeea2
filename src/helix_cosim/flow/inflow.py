"""Inflow states that the fringe forces the flow towards.

* ``UniformInflow`` (Case I): u = wind_speed, v = w = 0, no turbulence.
* ``TurbulentInflow`` (Case II; the inexpensive inflow, ready in seconds, used instead of a
  precursor; Mann 1998, docs/flow.md "Inflow"): a log-law mean profile
  U(z) = U_hub ln(z / z0) / ln(z_hub / z0) plus a Mann box (turbulence_box.py) advected
  through the fringe with the hub-height speed (Taylor's frozen turbulence):
  u'(x, t) = s * box(x - U_hub t), with the scale s = ti * U_hub, so that the *target* has
  the requested TI at every height. What reaches the rotor is measured, not assumed
  (docs/flow.md): the LES removes part of the fluctuations on the way.

Both provide ``initial_field`` (the same state everywhere, so spin-up is short) and
``fill_target(time, tu, tv, tw)`` for the fringe (only the fringe columns are written).
"""

from __future__ import annotations

import numpy as np

from .grid import Grid
from .wall import friction_velocity, log_law_speed


class UniformInflow:
    """Uniform laminar inflow [m/s]."""

    def __init__(self, grid: Grid, wind_speed: float) -> None:
        if not wind_speed > 0.0:
            raise ValueError(f"wind_speed must be > 0 m/s, got {wind_speed}")
        self.grid = grid
        self.wind_speed = float(wind_speed)
        self._filled = False

    def mean_profile(self, z: np.ndarray) -> np.ndarray:
        """Mean streamwise speed U(z) [m/s]."""
        return np.full(np.shape(z), self.wind_speed)

    def initial_field(self, u: np.ndarray, v: np.ndarray, w: np.ndarray) -> None:
        """Fill the whole domain with the inflow state [m/s]."""
        u[:] = self.wind_speed
        v[:] = 0.0
        w[:] = 0.0

    def fill_target(self, time: float, tu: np.ndarray, tv: np.ndarray, tw: np.ndarray) -> None:
        """Fringe target at ``time`` [s] (time independent: filled once)."""
        if self._filled:
            return  # time independent
        self.initial_field(tu, tv, tw)
        self._filled = True


class TurbulentInflow:
    """Log-law mean profile + frozen Mann turbulence advected at the hub-height speed.

    Args:
        grid: LES grid; the box must have ny, nz of the grid and spacing dx, dy, dz.
        wind_speed: mean speed at hub height [m/s].
        hub_height: [m].
        z0: roughness length of the mean profile [m].
        ti: target turbulence intensity sigma_u / U_hub of the fringe state [-].
        box: (3, nxb, nyb, nzb) fluctuations with unit u standard deviation, on a uniform
            box lattice of spacing ``box_spacing`` (point (a, b, c) at ((a + 1/2) sx,
            (b + 1/2) sy, (c + 1/2) sz)) that spans the domain's width and height.
        fringe_columns: x indices where the target is needed (the fringe).
        box_spacing: (sx, sy, sz) [m]; None: the grid's (dx, dy, dz) (box on the LES cells).

    On a grid whose cell centres are the box points the box is used as it is; otherwise
    (stretched grid, other spacing) every component is interpolated linearly in y (periodic)
    and z at the cell centres, once, at construction (the w faces take the value of the
    cell above them, as on the box's own grid).
    """

    def __init__(
        self,
        grid: Grid,
        wind_speed: float,
        hub_height: float,
        z0: float,
        ti: float,
        box: np.ndarray,
        fringe_columns: np.ndarray,
        box_spacing: tuple[float, float, float] | None = None,
    ) -> None:
        if not wind_speed > 0.0:
            raise ValueError(f"wind_speed must be > 0 m/s, got {wind_speed}")
        if not 0.0 <= ti < 0.5:
            raise ValueError(f"ti must be in [0, 0.5), got {ti}")
        first_level = 0.5 * float(grid.dz_cells[0])
        if not 0.0 < z0 < first_level:
            raise ValueError(f"z0 must be in (0, dz/2 = {first_level}) m, got {z0}")
        if box.ndim != 4 or box.shape[0] != 3:
            raise ValueError(f"turbulence box must have shape (3, nxb, nyb, nzb), got {box.shape}")
        sx, sy, sz = box_spacing if box_spacing is not None else (grid.dx, grid.dy, grid.dz)
        if box_spacing is None and box.shape[2:] != (grid.ny, grid.nz):
            raise ValueError(
                f"turbulence box must have shape (3, nxb, {grid.ny}, {grid.nz}), got {box.shape}"
            )
        self.box_dx = float(sx)
        box = resample_box(box, sy, sz, grid)
        self.grid = grid
        self.wind_speed = float(wind_speed)
        self.hub_height = float(hub_height)
        self.z0 = float(z0)
        self.ti = float(ti)
        self.box = box
        self.scale = self.ti * self.wind_speed
        self.columns = np.asarray(fringe_columns, dtype=np.int64)
        self._profile = self.mean_profile(grid.z_centres)

    def mean_profile(self, z: np.ndarray) -> np.ndarray:
        """U(z) = U_hub ln(z/z0) / ln(z_hub/z0) [m/s] (0 at and below z0): the log law
        through U_hub at hub height."""
        z = np.maximum(np.asarray(z, dtype=np.float64), self.z0)
        u_star = friction_velocity(self.wind_speed, self.hub_height, self.z0)
        return log_law_speed(z, u_star, self.z0)

    def _box_plane(self, component: int, xi: float) -> np.ndarray:
        """Box plane (ny, nz) at box coordinate xi [m], linear in x, periodic."""
        nxb = self.box.shape[1]
        s = (xi / self.box_dx) % nxb
        i0 = int(np.floor(s))
        f = s - i0
        i1 = (i0 + 1) % nxb
        return (1.0 - f) * self.box[component, i0 % nxb] + f * self.box[component, i1]

    def _fill_columns(
        self, time: float, columns, tu: np.ndarray, tv: np.ndarray, tw: np.ndarray
    ) -> None:
        """Target (or initial) velocities at the x indices ``columns`` at ``time`` [s]."""
        g = self.grid
        shift = self.wind_speed * time
        for i in columns:
            xu = i * g.dx - shift
            xc = (i + 0.5) * g.dx - shift
            tu[i] = self._profile[None, :] + self.scale * self._box_plane(0, xu)
            tv[i] = self.scale * self._box_plane(1, xc)
            tw[i, :, 1:-1] = self.scale * self._box_plane(2, xc)[:, 1:]
            tw[i, :, 0] = 0.0
            tw[i, :, -1] = 0.0

    def initial_field(self, u: np.ndarray, v: np.ndarray, w: np.ndarray) -> None:
        """Fill the whole domain with the t = 0 inflow state (short spin-up) [m/s]."""
        self._fill_columns(0.0, range(self.grid.nx), u, v, w)

    def fill_target(self, time: float, tu: np.ndarray, tv: np.ndarray, tw: np.ndarray) -> None:
        """Fringe target at ``time`` [s], written at the fringe columns only."""
        self._fill_columns(time, self.columns, tu, tv, tw)


def _linear_weights(
    points: np.ndarray, spacing: float, n: int, periodic: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower index, upper index and weight of the upper one, for linear interpolation of a
    lattice (c + 1/2) spacing, c = 0..n-1, at ``points`` [m]."""
    s = np.asarray(points, dtype=np.float64) / spacing - 0.5
    if periodic:
        lo = np.floor(s).astype(np.int64)
        frac = s - lo
        return lo % n, (lo + 1) % n, frac
    s = np.clip(s, 0.0, n - 1.0)
    lo = np.minimum(np.floor(s).astype(np.int64), n - 2)
    return lo, lo + 1, s - lo


def resample_box(box: np.ndarray, spacing_y: float, spacing_z: float, grid: Grid) -> np.ndarray:
    """The box (3, nxb, nyb, nzb) at the grid's cell centres in y and z, (3, nxb, ny, nz).

    Returns ``box`` itself when its points are the cell centres (same count and spacing).
    Linear interpolation, periodic in y, clamped at the lowest/highest box point in z.
    """
    nyb, nzb = box.shape[2], box.shape[3]
    yc, zc = grid.y_centres, grid.z_centres
    same_y = nyb == grid.ny and np.allclose(yc, (np.arange(nyb) + 0.5) * spacing_y)
    same_z = nzb == grid.nz and np.allclose(zc, (np.arange(nzb) + 0.5) * spacing_z)
    if same_y and same_z:
        return box
    if abs(nyb * spacing_y - grid.ly) > 1e-6 * grid.ly:
        raise ValueError(
            f"turbulence box width {nyb * spacing_y} m differs from the domain width {grid.ly} m"
        )
    j0, j1, fy = _linear_weights(yc, spacing_y, nyb, periodic=True)
    k0, k1, fz = _linear_weights(zc, spacing_z, nzb, periodic=False)
    fy = fy.astype(box.dtype)[None, None, :, None]
    fz = fz.astype(box.dtype)[None, None, None, :]
    along_y = (1 - fy) * box[:, :, j0, :] + fy * box[:, :, j1, :]
    return np.ascontiguousarray((1 - fz) * along_y[..., k0] + fz * along_y[..., k1])
