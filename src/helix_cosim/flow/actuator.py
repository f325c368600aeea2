"""Actuator points of a rotor disk: geometry, Gaussian force spreading, velocity sampling.

Geometry (docs/interfaces.md "Coupled mode"): polar grid fixed to the disk, radial stations
at the centres of ``n_radial`` equal-width annuli between root and tip radius, azimuths
psi_j = 2 pi j / n_azimuthal (0 = up, increasing with the clockwise rotation seen from
upstream), point k = i * n_azimuthal + j at hub + r (0, -sin psi, cos psi). The rotor plane
is normal to x (no yaw, tilt or cone).

Kernel: eta(d) = exp(-(d / eps)^2) / (eps^3 pi^(3/2)), the usual actuator-line/disk
regularisation (Sorensen & Shen 2002). eps = ``kernel_width`` [m]; the default 2 cells keeps
the force field smooth over at least two cells, which the central scheme needs to avoid
grid-scale wiggles; it is a named parameter because its calibration against BEM comes later.
The kernel is separable, so the weights are stored per direction and normalised discretely
(sum of weights = 1 on the staggered lattice): the total force put into the grid equals the
sum of the point forces to round-off, also where the kernel is cut by the ground. Because
all points of a rotor share the same x, the x weights are shared by all points: spreading
costs a 2-D (y, z) accumulation per point plus one outer product, sampling an x-weighted
plane plus a 2-D sum per point. Velocities are sampled with the same normalised kernel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from . import jit
from .grid import Grid

#: Default Gaussian width in cells of max(dx, dy, dz) (see module docstring).
DEFAULT_KERNEL_WIDTH_CELLS = 2.0
#: Narrowest kernel accepted, in cells of the grid around the rotor: below one cell the
#: sampled Gaussian degenerates towards a single cell (the force aliases to the grid scale,
#: what docs/convergence.md's grid-scale index measures) and the filtered-disk correction,
#: which assumes the continuous kernel, no longer describes what the grid carries.
MIN_KERNEL_CELLS = 1.0
#: Kernel truncation radius in units of eps (exp(-9) = 1.2e-4 of the peak).
KERNEL_CUTOFF = 3.0


def polar_points(
    hub: tuple[float, float, float],
    n_radial: int,
    n_azimuthal: int,
    root_radius: float,
    tip_radius: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Actuator points in interface order.

    Returns:
        xyz (n, 3) positions [m], radius (n,) [m], azimuth (n,) [rad], n = n_radial * n_az.
    """
    if int(n_radial) < 1 or int(n_azimuthal) < 1:
        raise ValueError(f"n_radial and n_azimuthal must be >= 1, got {n_radial}, {n_azimuthal}")
    if not 0.0 <= root_radius < tip_radius:
        raise ValueError(f"need 0 <= root_radius < tip_radius, got {root_radius}, {tip_radius}")
    dr = (tip_radius - root_radius) / n_radial
    radius = root_radius + dr * (np.arange(n_radial) + 0.5)
    azimuth = 2.0 * np.pi * np.arange(n_azimuthal) / n_azimuthal
    r = np.repeat(radius, n_azimuthal)
    psi = np.tile(azimuth, n_radial)
    xyz = np.empty((r.size, 3))
    xyz[:, 0] = hub[0]
    xyz[:, 1] = hub[1] - r * np.sin(psi)
    xyz[:, 2] = hub[2] + r * np.cos(psi)
    return xyz, r, psi


def _weights_1d(
    pos: np.ndarray,
    lattice: np.ndarray,
    widths: np.ndarray,
    eps: float,
    period: float | None,
    valid: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised 1-D Gaussian weights around each position on a (possibly stretched) lattice.

    Args:
        pos: (np,) positions [m].
        lattice: (n,) coordinates of the lattice points [m] (increasing).
        widths: (n,) control-volume widths of the lattice points [m]: the weight of point i
            is exp(-(d/eps)^2) width_i, normalised to sum 1, i.e. the midpoint quadrature
            of the continuous kernel, which a force density F w_i / width_i then conserves.
        eps: kernel width [m].
        period: domain length of a periodic direction [m], None if bounded.
        valid: index range [lo, hi) of lattice points that carry the field (bounded
            directions: the wall faces of w do not).

    Returns:
        start indices (np,) (may be negative or >= n for periodic directions, wrapped by the
        kernels) and weights (np, m) over a window that covers KERNEL_CUTOFF eps each side.
    """
    n = lattice.size
    reach = KERNEL_CUTOFF * eps
    # nearest lattice point (periodic images included), then a window symmetric about it
    # that reaches KERNEL_CUTOFF eps on both sides for every point
    ext = np.concatenate([lattice - period, lattice, lattice + period]) if period else lattice
    offset = n if period else 0
    above = np.clip(np.searchsorted(ext, pos), 1, ext.size - 1)
    nearer_below = (pos - ext[above - 1]) <= (ext[above] - pos)
    centre = np.where(nearer_below, above - 1, above) - offset
    lo = np.searchsorted(ext, pos - reach, side="left") - offset
    hi = np.searchsorted(ext, pos + reach, side="right") - offset
    half = int(max(np.max(centre - lo), np.max(hi - centre), 1))
    m = 2 * half + 1
    if period is not None and m > n:
        raise ValueError(f"kernel_width {eps} m too wide for a periodic direction of {n} cells")
    start = centre - half
    idx = start[:, None] + np.arange(m)[None, :]
    if period is not None:
        wrapped = idx % n
        coord = lattice[wrapped] + period * np.floor_divide(idx, n)
        width = widths[wrapped]
    else:
        inside = (idx >= 0) & (idx < n)
        clipped = np.clip(idx, 0, n - 1)
        coord = lattice[clipped]
        width = np.where(inside, widths[clipped], 0.0)
    d = coord - pos[:, None]
    # every lattice point of the window counts (it reaches at least KERNEL_CUTOFF eps on
    # both sides), so the truncation stays as small and as symmetric as the window allows
    wts = np.exp(-((d / eps) ** 2)) * width
    if period is None:
        lo_v, hi_v = valid
        wts[(idx < lo_v) | (idx >= hi_v)] = 0.0
    total = wts.sum(axis=1)
    if np.any(total <= 0.0):
        raise ValueError("an actuator point lies outside the grid (no kernel weight inside)")
    return start, wts / total[:, None]


@nb.njit(**jit.EXACT)
def _spread_plane(f, jy0, wy, kz0, wz, plane):
    """plane[y, z] += sum_p f_p wy_p(y) wz_p(z) (periodic y, clipped z)."""
    ny, nzp = plane.shape
    npnt, my = wy.shape
    mz = wz.shape[1]
    for p in range(npnt):
        fp = f[p]
        for b in range(my):
            j = (jy0[p] + b) % ny
            fb = fp * wy[p, b]
            for c in range(mz):
                k = kz0[p] + c
                if 0 <= k < nzp:
                    plane[j, k] += fb * wz[p, c]


@nb.njit(**jit.EXACT)
def _sample_plane(plane, jy0, wy, kz0, wz, out):
    """out_p = sum wy_p(y) wz_p(z) plane[y, z]."""
    ny, nzp = plane.shape
    npnt, my = wy.shape
    mz = wz.shape[1]
    for p in range(npnt):
        acc = 0.0
        for b in range(my):
            j = (jy0[p] + b) % ny
            for c in range(mz):
                k = kz0[p] + c
                if 0 <= k < nzp:
                    acc += wy[p, b] * wz[p, c] * plane[j, k]
        out[p] = acc


@dataclass
class _ComponentKernel:
    ix: np.ndarray  # (mx,) wrapped x indices
    wx: np.ndarray  # (mx,) x weights
    jy0: np.ndarray
    wy: np.ndarray
    kz0: np.ndarray
    wz: np.ndarray


class ActuatorDisk:
    """Gaussian coupling between one rotor's actuator points and the staggered grid.

    Args:
        grid: LES grid.
        hub: hub position (x, y, z) [m].
        n_radial, n_azimuthal, root_radius, tip_radius: actuator grid (interfaces.md).
        kernel_width: Gaussian width eps [m].
    """

    def __init__(
        self,
        grid: Grid,
        hub: tuple[float, float, float],
        n_radial: int,
        n_azimuthal: int,
        root_radius: float,
        tip_radius: float,
        kernel_width: float,
    ) -> None:
        if not kernel_width > 0.0:
            raise ValueError(f"kernel_width must be > 0 m, got {kernel_width}")
        self.grid = grid
        self.hub = tuple(float(c) for c in hub)
        self.kernel_width = float(kernel_width)
        self.xyz, self.radius, self.azimuth = polar_points(
            self.hub, n_radial, n_azimuthal, root_radius, tip_radius
        )
        self.n_points = self.xyz.shape[0]
        g = grid
        x, y, z = self.xyz[:, 0], self.xyz[:, 1], self.xyz[:, 2]
        if not (0.0 <= self.hub[0] < g.lx and 0.0 <= self.hub[1] < g.ly):
            raise ValueError(f"hub {self.hub} lies outside the domain {g.lx} x {g.ly} m")
        if z.min() <= 0.0 or z.max() >= g.lz:
            raise ValueError(f"rotor of hub {self.hub} does not fit between ground and lid")
        eps = self.kernel_width
        self._kernels = []
        # lattice (coordinates, control-volume widths) per direction and component u, v, w
        xf, xc, dxs = g.x_faces, g.x_centres, np.full(g.nx, g.dx)
        yf, yc, dyc, dyv = g.y_faces, g.y_centres, g.dy_cells, g.dy_v
        zf, zc, dzc, dzw = g.z_faces, g.z_centres, g.dz_cells, g.dz_w
        layout = (
            ((xf, dxs), (yc, dyc), (zc, dzc), (0, g.nz)),
            ((xc, dxs), (yf, dyv), (zc, dzc), (0, g.nz)),
            ((xc, dxs), (yc, dyc), (zf, dzw), (1, g.nz)),
        )
        self._inv_volumes = []
        for (lx_, wx_), (ly_, wy_), (lz_, wz_), zvalid in layout:
            ix0, wx = _weights_1d(x[:1], lx_, wx_, eps, g.lx, (0, g.nx))
            ix = (ix0[0] + np.arange(wx.shape[1])) % g.nx
            jy0, wy = _weights_1d(y, ly_, wy_, eps, g.ly, (0, g.ny))
            kz0, wz = _weights_1d(z, lz_, wz_, eps, None, zvalid)
            self._kernels.append(_ComponentKernel(ix, wx[0], jy0, wy, kz0, wz))
            # 1 / (control volume) of the component's (y, z) lattice (x is uniform)
            self._inv_volumes.append(1.0 / (g.dx * wy_[:, None] * wz_[None, :]))
        self._rotor_weights = self.radius / self.radius.sum()  # annulus area ~ r dr
        # rotor-plane area each point stands for: its annulus (2 pi r dr) over n_azimuthal
        dr = (tip_radius - root_radius) / n_radial
        self.point_area = 2.0 * np.pi * self.radius * dr / n_azimuthal

    def add_forces(
        self,
        fx: np.ndarray,
        fy: np.ndarray,
        fz: np.ndarray,
        density: float,
        force_u: np.ndarray,
        force_v: np.ndarray,
        force_w: np.ndarray,
    ) -> None:
        """Add point forces on the fluid [N] to the acceleration fields [m/s^2]."""
        g = self.grid
        for f, field, ker, inv_vol in zip(
            (fx, fy, fz), (force_u, force_v, force_w), self._kernels, self._inv_volumes,
            strict=True,
        ):  # fmt: skip
            plane = np.zeros((g.ny, field.shape[2]))
            _spread_plane(
                np.ascontiguousarray(f, dtype=np.float64), ker.jy0, ker.wy, ker.kz0, ker.wz, plane
            )
            plane *= inv_vol / density
            for i, wxi in zip(ker.ix, ker.wx, strict=True):
                field[i] += (wxi * plane).astype(field.dtype)

    def sample(self, u: np.ndarray, v: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, ...]:
        """Kernel-weighted velocities (u, v, w) [m/s] at the points, each (n_points,)."""
        out = []
        for field, ker in zip((u, v, w), self._kernels, strict=True):
            plane = np.tensordot(ker.wx, field[ker.ix].astype(np.float64), axes=(0, 0))
            values = np.empty(self.n_points)
            _sample_plane(plane, ker.jy0, ker.wy, ker.kz0, ker.wz, values)
            out.append(values)
        return tuple(out)

    def rotor_average(self, values: np.ndarray) -> float:
        """Area-weighted disk average of point values (weights ~ r of each annulus)."""
        return float(np.dot(self._rotor_weights, values))
