"""Filtered-disk velocity correction: remove the kernel's self-induction from sampled velocities.

Why: the rotor force is spread with a Gaussian of width eps and the velocity is sampled with the
same kernel, so the flow "sees" a blurred disk: part of the load lies outside the rotor radius,
the edge annuli are loaded less, the wake carries less deficit for the same thrust, and the
sampled disk velocity is too high. The rotor then sees too little induction and over-produces
(docs/flow.md: +15 % sampled disk velocity at eps = 40 m for C_T = 0.75). Shapiro, Gayme &
Meneveau (2019, Wind Energy 22, "Filtered actuator disks") quantify this with a vortex-cylinder
model; the actuator-line analogue is the filtered lifting-line correction of Martinez-Tossas &
Meneveau (2019) and Meyer Forsting et al. (2019): predict the velocity the *filtered* load
gives and the velocity the *ideal* load would give, both from the loads actually applied, and
correct the sampled velocity by their difference.

Model (streamtube momentum theory, no free constants; every constant below is numerical):

* Momentum theory per streamtube (annulus): a load per area q [Pa] on the rotor in a stream of
  free speed U gives the disk velocity u = MT_U(q) = (U + sqrt(U^2 - 2 q / rho)) / 2
  (q = 2 rho u (U - u), i.e. C_T = 4 a (1 - a) locally).
* Ideal disk: u_d = MT_U(q) at each actuator point (q = -f_x / A, A the point's share of the
  annulus area 2 pi r dr / n_azimuthal).
* Filtered disk: the load the flow feels is q blurred in the rotor plane by the in-plane
  marginal of the 3-D kernel, S1(d) = exp(-d^2/eps^2) / (pi eps^2); each streamtube of the
  blurred disk obeys momentum theory, u_loc = MT_U(S1 * q), also outside the rotor radius;
  the turbine then samples u_loc with the same kernel: u_f = S1 * u_loc. (The kernel's
  streamwise extent does not matter: the kernel-weighted velocity of a force distribution is
  its power over its thrust, which inviscid momentum theory fixes to (U + u_wake) / 2 however
  thick the disk is.)
* Correction: u_d = u_f - (S1 * MT_U(S1 * q) - MT_U(q)), the difference between what the
  filtered and the ideal disk give in the same stream. The free speed U is estimated from
  the corrected velocity by momentum theory, U = u_d + q / (2 rho u_d), regularised as a
  least-squares plane over the disk (mean and linear shear) plus its kernel-smoothed
  remainder (the LES resolves the free stream only at the kernel scale), so the correction also
  holds in a wake or in shear; it enters only through a difference of two momentum-theory
  velocities, so an error in U largely cancels. Fixed-point iteration.

Checks (tests/test_les_calibration.py): in the linear limit the correction reduces to
Shapiro et al.'s factor, disk-averaged u_f - u_d = (1 - kappa) (U - u_d) with
1 - kappa = 4 eps / (sqrt(2 pi) D) (their M = (1 + C_T' Delta / (2 sqrt(3 pi) D))^-1 with
Delta = sqrt(6) eps); and the LES of a uniformly loaded disk, sampled and corrected, matches
1-D momentum theory (docs/flow.md). Only the axial component is corrected: the tangential
induction is small at the tip speed ratios of interest and is left as sampled.

Numerics: the blurred load and the local velocity live on an auxiliary Cartesian grid in the
rotor plane (spacing eps / AUX_POINTS_PER_WIDTH, reaching AUX_EXTENT_WIDTHS eps beyond the
tip), the convolutions are dense matrices built once per rotor (float64); the fixed-point
iteration multiplies float32 copies of the three large ones (aux x points), which halves the
memory it streams (the products are memory-bound: 3 x 4.5 MB per iteration in float64 at 512
points and 1089 auxiliary points). The result differs from the all-float64 products by
< 1e-4 m/s (float32 round-off of products of ~10 m/s; measured max 5e-6 m/s,
tests/test_flow_disk_correction_reference.py); the corrections themselves are ~0.1-3 m/s.
"""

from __future__ import annotations

import numpy as np

#: Fixed-point iterations (the error shrinks ~5x per iteration for rotor loads, see tests).
CORRECTION_ITERATIONS = 6
#: Auxiliary-grid spacing: eps / this (the Gaussian is sampled with 3 points per width).
AUX_POINTS_PER_WIDTH = 3.0
#: Auxiliary grid reaches this many kernel widths beyond the tip (exp(-9) of the peak).
AUX_EXTENT_WIDTHS = 3.0
#: Largest local thrust coefficient q / (rho U^2 / 2) fed to momentum theory: at 1 the
#: momentum solution u = U / 2 ends (turbulent-wake state); higher loads are clipped, for the
#: ideal and the filtered term alike, so their difference stays finite.
MAX_LOCAL_THRUST_COEFFICIENT = 1.0
#: Smallest speed [fraction of the sampled one] in U = u_d + q / (2 rho u_d).
MIN_VELOCITY_FRACTION = 0.3


def momentum_disk_velocity(q: np.ndarray, free_speed: np.ndarray, density: float) -> np.ndarray:
    """Disk velocity [m/s] of a streamtube of free speed U [m/s] under a load q [Pa]:
    (U + sqrt(U^2 - 2 q / rho)) / 2, with q / (rho U^2 / 2) clipped at
    MAX_LOCAL_THRUST_COEFFICIENT."""
    u = np.asarray(free_speed, dtype=float)
    q_max = MAX_LOCAL_THRUST_COEFFICIENT * 0.5 * density * u * u
    q = np.minimum(np.asarray(q, dtype=float), q_max)
    return 0.5 * (u + np.sqrt(np.maximum(u * u - 2.0 * q / density, 0.0)))


class FilteredDiskCorrection:
    """Kernel self-induction correction of the axial velocity sampled at one rotor's points.

    Args:
        y, z: point coordinates in the rotor plane [m], (n,).
        area: rotor-plane area each point represents [m^2], (n,).
        kernel_width: Gaussian width eps of the force/sampling kernel [m].
        density: air density rho [kg/m^3].
    """

    def __init__(
        self,
        y: np.ndarray,
        z: np.ndarray,
        area: np.ndarray,
        kernel_width: float,
        density: float,
    ) -> None:
        y, z, area = (np.asarray(a, dtype=float).reshape(-1) for a in (y, z, area))
        if not (y.shape == z.shape == area.shape):
            raise ValueError("y, z and area must have the same length")
        if not kernel_width > 0.0:
            raise ValueError(f"kernel_width must be > 0 m, got {kernel_width}")
        if not density > 0.0:
            raise ValueError(f"density must be > 0 kg/m^3, got {density}")
        if np.any(area <= 0.0):
            raise ValueError("every point area must be > 0 m^2")
        self.area = area
        self.density = float(density)
        eps = float(kernel_width)
        yc, zc = 0.5 * (y.min() + y.max()), 0.5 * (z.min() + z.max())
        reach = max(np.abs(y - yc).max(), np.abs(z - zc).max()) + AUX_EXTENT_WIDTHS * eps
        h = eps / AUX_POINTS_PER_WIDTH
        n_side = int(np.ceil(reach / h))
        offsets = h * np.arange(-n_side, n_side + 1)
        ya, za = np.meshgrid(yc + offsets, zc + offsets, indexing="ij")
        ya, za = ya.ravel(), za.ravel()
        d2 = (ya[:, None] - y[None, :]) ** 2 + (za[:, None] - z[None, :]) ** 2
        s1 = np.exp(-d2 / eps**2) / (np.pi * eps**2)  # (n_aux, n) in-plane kernel density
        #: points -> aux: (S1 * q)(a) = sum_j S1(a - x_j) q_j A_j
        self.spread = s1 * area[None, :]
        #: aux -> points: (S1 * u)(x_j) = sum_a S1(x_j - a) u_a h^2, rows normalised so a
        #: uniform field is reproduced exactly (the quadrature sums to 1 - O(exp(-9)))
        sample = s1.T * h * h
        self.sample = sample / sample.sum(axis=1, keepdims=True)
        #: aux free speed from the points' estimates: kernel-weighted mean
        weight = s1 * area[None, :]
        total = weight.sum(axis=1, keepdims=True)
        self._free_speed_weights = weight / np.maximum(total, 1e-300)
        self.n_aux = ya.size
        # area-weighted least-squares plane U = c0 + c1 (y - yc) + c2 (z - zc), scaled by eps
        self._plane_pts = np.column_stack([np.ones_like(y), (y - yc) / eps, (z - zc) / eps])
        self._plane_aux = np.column_stack([np.ones_like(ya), (ya - yc) / eps, (za - zc) / eps])
        weighted = self._plane_pts * area[:, None]
        self._plane_fit = np.linalg.solve(self._plane_pts.T @ weighted, weighted.T)
        # float32 copies for the iteration (module docstring, "Numerics")
        self._spread32 = self.spread.astype(np.float32)
        self._sample32 = self.sample.astype(np.float32)
        self._free_speed_weights32 = self._free_speed_weights.astype(np.float32)

    def load_per_area(self, fx: np.ndarray) -> np.ndarray:
        """Load on the rotor per area q = -f_x / A [Pa] from forces on the fluid fx [N]."""
        return -np.asarray(fx, dtype=float) / self.area

    def correct(self, u_sampled: np.ndarray, fx: np.ndarray) -> np.ndarray:
        """Disk velocity u_d [m/s] of an ideal (unfiltered) disk with the same loads.

        Args:
            u_sampled: kernel-sampled axial velocity at the points [m/s], (n,).
            fx: axial force on the fluid applied at the points [N], (n,).
        """
        u_f = np.asarray(u_sampled, dtype=float)
        q = self.load_per_area(fx)
        if not np.any(q):
            return u_f.copy()
        rho = self.density
        q_blurred = _matvec32(self._spread32, q)
        floor = MIN_VELOCITY_FRACTION * np.abs(u_f) + 1e-6
        u_d = u_f.copy()
        for _ in range(CORRECTION_ITERATIONS):
            u_safe = np.maximum(u_d, floor)
            # U = u_d + q / (2 rho u_d) from momentum theory at each point, regularised on the
            # kernel scale (the LES resolves the free stream only at that scale, and a
            # pointwise U would feed point noise back): a least-squares plane (mean speed and
            # linear shear, kept exactly) plus the kernel-smoothed remainder.
            free_pts = u_safe + q / (2.0 * rho * u_safe)
            coef = self._plane_fit @ free_pts
            remainder_aux = _matvec32(self._free_speed_weights32,
                                      free_pts - self._plane_pts @ coef)
            free_aux = self._plane_aux @ coef + remainder_aux
            free = self._plane_pts @ coef + _matvec32(self._sample32, remainder_aux)
            filtered = _matvec32(self._sample32, momentum_disk_velocity(q_blurred, free_aux, rho))
            ideal = momentum_disk_velocity(q, free, rho)
            u_d = u_f - (filtered - ideal)
        return u_d


def _matvec32(matrix: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``matrix @ x`` with a float32 matrix and x rounded to float32; float64 result."""
    return (matrix @ x.astype(np.float32)).astype(np.float64)
