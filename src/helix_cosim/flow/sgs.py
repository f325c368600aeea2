"""Subgrid-scale model: Smagorinsky with Mason-Thomson wall damping.

nu_t = l^2 |S|, |S| = sqrt(2 S_ij S_ij), with the mixing length (Mason & Thomson 1992,
J. Fluid Mech. 242, n = 2)

    1 / l^2 = 1 / (C_s Delta)^2 + 1 / (kappa (z + z0))^2 .

Why this model: it is local, costs one fused stencil pass, and the damping makes the length
scale go to the log-law mixing length kappa z at the ground, which a constant C_s would
overshoot there. C_s = 0.16 is the classical value for isotropic turbulence on a grid with
Delta = (dx dy dz)^(1/3), the local cell volume on a stretched grid (Lilly 1967 gives ~0.17;
0.16 is the value commonly used for atmospheric LES with this filter width). A dynamic
(Germano/Lagrangian) model would reduce the log-layer mismatch further but needs test
filtering and roughly doubles the SGS cost; it is a possible later upgrade.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jit

#: von Karman constant [-].
KAPPA = 0.41

#: Default Smagorinsky constant [-] (see module docstring).
SMAGORINSKY_CONSTANT = 0.16


def mixing_length(
    z_centres: np.ndarray, filter_width: np.ndarray | float, cs: float, z0: float | None
) -> np.ndarray:
    """Smagorinsky length l [m] at the cell centres, shape (ny, nz) (or (nz,) for a scalar
    filter width).

    Args:
        z_centres: heights of the cell centres [m], (nz,).
        filter_width: LES filter width Delta [m]: a scalar, or (ny, nz) local widths
            (dx dy_j dz_k)^(1/3) of a stretched grid.
        cs: Smagorinsky constant [-]; 0 switches the model off.
        z0: roughness length [m] for the Mason-Thomson damping, None for no wall damping
            (free-slip ground).
    """
    if cs < 0.0:
        raise ValueError(f"smagorinsky_constant must be >= 0, got {cs}")
    delta = np.asarray(filter_width, dtype=np.float64)
    z = np.asarray(z_centres, dtype=np.float64)
    length = cs * delta * np.ones_like(z) if delta.ndim == 0 else cs * delta
    if cs == 0.0 or z0 is None:
        return length
    inv2 = 1.0 / length**2 + 1.0 / (KAPPA * (z + z0)) ** 2
    return 1.0 / np.sqrt(inv2)


@nb.njit(parallel=True, **jit.EXACT)
def eddy_viscosity(u, v, w, dudz_wall, dvdz_wall, length, nu_molecular, coef, m, nu):
    """Total viscosity nu = nu_molecular + l^2 |S| at cell centres [m^2/s].

    ``dudz_wall``/``dvdz_wall`` (nx, ny) are du/dz, dv/dz of the wall model at the first
    u/v level (0 for a free-slip ground); they replace the one-sided difference across the
    wall, which the log law makes meaningless. The top lid is free slip (du/dz = 0).
    ``length`` (ny, nz) and ``nu_molecular`` must have the field precision; ``coef`` and
    the metric tuple ``m`` as in ``momentum.momentum_rhs``.
    """
    h, qq, two = coef
    idx, idyc, idzc, idyv, idzw = m[0], m[1], m[2], m[3], m[4]
    eighth = h * qq
    four = two * two
    nx, ny, nz = nu.shape
    for i in nb.prange(nx):
        ip = i + 1 if i < nx - 1 else 0
        im = i - 1 if i > 0 else nx - 1
        for j in range(ny):
            jp = j + 1 if j < ny - 1 else 0
            jm = j - 1 if j > 0 else ny - 1
            iyv = idyv[j]
            iyvp = idyv[jp]
            for k in range(nz):
                l2 = length[j, k] * length[j, k]
                if l2 == 0:
                    nu[i, j, k] = nu_molecular
                    continue
                s11 = (u[ip, j, k] - u[i, j, k]) * idx
                s22 = (v[i, jp, k] - v[i, j, k]) * idyc[j]
                s33 = (w[i, j, k + 1] - w[i, j, k]) * idzc[k]
                # S12 on the four xy-edges around the centre, averaged.
                s12 = (
                    (u[i, j, k] - u[i, jm, k]) * iyv
                    + (v[i, j, k] - v[im, j, k]) * idx
                    + (u[ip, j, k] - u[ip, jm, k]) * iyv
                    + (v[ip, j, k] - v[i, j, k]) * idx
                    + (u[i, jp, k] - u[i, j, k]) * iyvp
                    + (v[i, jp, k] - v[im, jp, k]) * idx
                    + (u[ip, jp, k] - u[ip, j, k]) * iyvp
                    + (v[ip, jp, k] - v[i, jp, k]) * idx
                ) * eighth
                # S13 and S23 on the xz-/yz-edges below (k) and above (k + 1).
                s13 = h - h
                s23 = h - h
                for kk in range(k, k + 2):
                    if kk == 0:
                        s13 += dudz_wall[i, j] + dudz_wall[ip, j]
                        s23 += dvdz_wall[i, j] + dvdz_wall[i, jp]
                    elif kk < nz:
                        izw = idzw[kk]
                        s13 += (u[i, j, kk] - u[i, j, kk - 1]) * izw
                        s13 += (w[i, j, kk] - w[im, j, kk]) * idx
                        s13 += (u[ip, j, kk] - u[ip, j, kk - 1]) * izw
                        s13 += (w[ip, j, kk] - w[i, j, kk]) * idx
                        s23 += (v[i, j, kk] - v[i, j, kk - 1]) * izw
                        s23 += (w[i, j, kk] - w[i, jm, kk]) * iyv
                        s23 += (v[i, jp, kk] - v[i, jp, kk - 1]) * izw
                        s23 += (w[i, jp, kk] - w[i, j, kk]) * iyvp
                s13 *= eighth
                s23 *= eighth
                s2 = two * (s11 * s11 + s22 * s22 + s33 * s33) + four * (
                    s12 * s12 + s13 * s13 + s23 * s23
                )
                nu[i, j, k] = nu_molecular + l2 * np.sqrt(s2)
