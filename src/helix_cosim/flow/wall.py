"""Log-law wall stress at the ground (equilibrium wall model).

At the first u/v level z1 = dz/2 the filtered horizontal velocity is assumed to follow the
rough-wall log law U(z1) = (u_* / kappa) ln(z1 / z0). That gives the local friction velocity
and the kinematic wall stress, aligned with the local velocity (Moeng 1984, J. Atmos. Sci. 41;
here applied with the local rather than the plane-averaged speed, as in Bou-Zeid et al. 2005):

    u_* = kappa |U1| / ln(z1 / z0),   tau_xz(0) = u_*^2 u1 / |U1|,   tau_yz(0) = u_*^2 v1 / |U1|.

The same law gives the vertical gradient at z1, du/dz = u_*/(kappa z1) u1/|U1|, which the
Smagorinsky model uses instead of a difference across the wall.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jit
from .sgs import KAPPA


def log_law_speed(z: np.ndarray | float, u_star: float, z0: float) -> np.ndarray | float:
    """Rough-wall log law U(z) = u_*/kappa ln(z/z0) [m/s]."""
    return u_star / KAPPA * np.log(np.asarray(z) / z0)


def friction_velocity(speed: float, height: float, z0: float) -> float:
    """u_* [m/s] of a log profile that has ``speed`` [m/s] at ``height`` [m]."""
    if z0 <= 0.0 or height <= z0:
        raise ValueError(f"z0 must be in (0, {height}) m, got {z0}")
    return KAPPA * speed / float(np.log(height / z0))


@nb.njit(parallel=True, **jit.EXACT)
def wall_stress(u, v, z1, z0, tau_x, tau_y, dudz, dvdz):
    """Kinematic wall stress [m^2/s^2] and log-law gradients [1/s] at the u and v points.

    ``tau_x``/``dudz`` live at the u points (i, j+1/2) of the first level, ``tau_y``/``dvdz``
    at the v points (i+1/2, j). The other horizontal component is interpolated from its four
    neighbours.
    """
    nx, ny, _ = u.shape
    coef = KAPPA / np.log(z1 / z0)
    grad = 1.0 / (z1 * np.log(z1 / z0))
    for i in nb.prange(nx):
        ip = i + 1 if i < nx - 1 else 0
        im = i - 1 if i > 0 else nx - 1
        for j in range(ny):
            jp = j + 1 if j < ny - 1 else 0
            jm = j - 1 if j > 0 else ny - 1
            u1 = u[i, j, 0]
            v1 = 0.25 * (v[im, j, 0] + v[i, j, 0] + v[im, jp, 0] + v[i, jp, 0])
            speed = np.sqrt(u1 * u1 + v1 * v1)
            tau_x[i, j] = coef * coef * speed * u1
            dudz[i, j] = grad * u1
            v2 = v[i, j, 0]
            u2 = 0.25 * (u[i, jm, 0] + u[i, j, 0] + u[ip, jm, 0] + u[ip, j, 0])
            speed = np.sqrt(u2 * u2 + v2 * v2)
            tau_y[i, j] = coef * coef * speed * v2
            dvdz[i, j] = grad * v2
