"""Wake probes: rotor-disk averages of u and u^3 and the wake centre in a cross-plane.

A probe sits at a distance downstream of a turbine (default 3, 5, 7 D behind turbine 0).
u is taken on the cross-plane x = x_probe by linear interpolation between the two nearest
u-face planes (u lives at the y and z cell centres, so no interpolation in y, z is needed).

* ``u_disk`` and ``u3_disk``: averages over a disk of the rotor radius, coaxial with the
  turbine, by bilinear interpolation at an equal-width polar grid with area weights r dr
  (u3_disk is proportional to the available wind power there).
* ``wake_y``, ``wake_z``: centroid of the positive velocity deficit U_ref(z) - u(y, z) over
  a window of +-``window_radii`` rotor radii around the hub axis, with U_ref the mean
  inflow profile (for uniform inflow the wind speed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .grid import Grid

#: Polar quadrature of the disk averages (radial x azimuthal points).
_DISK_NR, _DISK_NAZ = 12, 36
#: Half-width of the wake-centre window in rotor radii.
DEFAULT_WINDOW_RADII = 2.0


@dataclass(frozen=True)
class Probe:
    """One cross-plane probe.

    Attributes:
        name: label used as the key prefix of ``FlowModel.probe_values``.
        x: streamwise position [m].
        y, z: disk centre [m] (the turbine's hub axis).
        radius: disk radius [m].
    """

    name: str
    x: float
    y: float
    z: float
    radius: float


class ProbeSampler:
    """Evaluates ``Probe`` objects on the u field."""

    def __init__(
        self,
        grid: Grid,
        probes: list[Probe],
        reference_profile: Callable[[np.ndarray], np.ndarray],
        window_radii: float = DEFAULT_WINDOW_RADII,
    ) -> None:
        self.grid = grid
        self.probes = list(probes)
        names = [p.name for p in self.probes]
        if len(set(names)) != len(names):
            raise ValueError(f"probe names must be unique, got {names}")
        g = grid
        self._yc, self._zc = g.y_centres, g.z_centres
        #: cell areas in the cross-plane (ny, nz) [m^2]: the centroid is an area integral
        self._area = g.dy_cells[:, None] * g.dz_cells[None, :]
        self._uref = np.asarray(reference_profile(self._zc), dtype=np.float64)
        dr = 1.0 / _DISK_NR
        rr = (np.arange(_DISK_NR) + 0.5) * dr
        psi = 2 * np.pi * np.arange(_DISK_NAZ) / _DISK_NAZ
        self._unit_r = np.repeat(rr, _DISK_NAZ)
        self._unit_psi = np.tile(psi, _DISK_NR)
        self._w = self._unit_r / self._unit_r.sum()
        self._setup = []
        for p in self.probes:
            if not 0.0 <= p.x < g.lx:
                raise ValueError(f"probe {p.name!r} at x = {p.x} m lies outside [0, {g.lx}) m")
            s = p.x / g.dx
            i0 = int(np.floor(s))
            frac = s - i0
            ys = p.y - p.radius * self._unit_r * np.sin(self._unit_psi)
            zs = p.z + p.radius * self._unit_r * np.cos(self._unit_psi)
            if zs.min() < g.z_centres[0] or zs.max() > g.z_centres[-1]:
                raise ValueError(f"probe {p.name!r} disk does not fit in the domain height")
            half = window_radii * p.radius
            dy = (self._yc - p.y + 0.5 * g.ly) % g.ly - 0.5 * g.ly  # periodic offset
            jmask = np.abs(dy) <= half
            kmask = np.abs(self._zc - p.z) <= half
            self._setup.append((i0 % g.nx, (i0 + 1) % g.nx, frac, ys, zs, dy, jmask, kmask))

    def _bilinear(self, plane: np.ndarray, ys: np.ndarray, zs: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of a cell-centre plane (ny, nz) at (ys, zs) [m] (periodic
        in y, clamped to the first/last centre in z)."""
        g = self.grid
        yc, zc = self._yc, self._zc
        ext = np.concatenate([[yc[-1] - g.ly], yc, [yc[0] + g.ly]])
        yy = np.mod(ys, g.ly)
        s = np.clip(np.searchsorted(ext, yy, side="right") - 1, 0, ext.size - 2)
        fy = (yy - ext[s]) / (ext[s + 1] - ext[s])
        j0 = (s - 1) % g.ny
        j1 = s % g.ny
        k0 = np.clip(np.searchsorted(zc, zs, side="right") - 1, 0, g.nz - 2)
        fz = np.clip((zs - zc[k0]) / (zc[k0 + 1] - zc[k0]), 0.0, 1.0)
        return (
            (1 - fy) * (1 - fz) * plane[j0, k0]
            + fy * (1 - fz) * plane[j1, k0]
            + (1 - fy) * fz * plane[j0, k0 + 1]
            + fy * fz * plane[j1, k0 + 1]
        )

    def evaluate(self, u: np.ndarray) -> dict[str, float]:
        """Probe outputs ``<name>_u_disk`` [m/s], ``<name>_u3_disk`` [m^3/s^3],
        ``<name>_wake_y`` and ``<name>_wake_z`` [m] (NaN if there is no deficit)."""
        out: dict[str, float] = {}
        for p, (i0, i1, frac, ys, zs, dy, jmask, kmask) in zip(
            self.probes, self._setup, strict=True
        ):
            plane = (1.0 - frac) * u[i0].astype(np.float64) + frac * u[i1].astype(np.float64)
            samples = self._bilinear(plane, ys, zs)
            out[f"{p.name}_u_disk"] = float(np.dot(self._w, samples))
            out[f"{p.name}_u3_disk"] = float(np.dot(self._w, samples**3))
            window = plane[np.ix_(jmask, kmask)]
            deficit = np.maximum(self._uref[kmask][None, :] - window, 0.0)
            deficit = deficit * self._area[np.ix_(jmask, kmask)]
            total = deficit.sum()
            if total > 0.0:
                out[f"{p.name}_wake_y"] = float(p.y + np.sum(dy[jmask][:, None] * deficit) / total)
                out[f"{p.name}_wake_z"] = float(np.sum(self._zc[kmask][None, :] * deficit) / total)
            else:
                out[f"{p.name}_wake_y"] = float("nan")
                out[f"{p.name}_wake_z"] = float("nan")
        return out
