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
tip). The in-plane Gaussian factorises, exp(-d^2/eps^2) = exp(-dy^2/eps^2) exp(-dz^2/eps^2),
so every convolution between the n points and the n_y x n_z auxiliary grid is two small
matrix products with the factors G_y (n_y, n) and G_z (n_z, n), in float64: spreading
B = G_y diag(c) G_z^T, sampling u_j = sum_y G_y[y, j] (U G_z)[y, j] over the row norms. At
eps = 18.75 m (the wake12.5 grid, 47 x 47 auxiliary points, 512 points) one product is about
2 Mflop on matrices that stay in cache. The dense (n_aux x n) float32 matrices used before
took 10-16x longer at eps = 15-19 m, mostly because 7-9 % of their entries (the far tail of
the Gaussian) were float32 subnormals, which processors multiply tens of times slower
(benchmarks/disk_correction.py); the float64 factors have none (MIN_KERNEL_FACTOR). The
result is the dense float64 operator's to round-off (tests/test_flow_disk_correction_reference.py
builds the dense matrices and compares), and closer to the all-float64 reference than the
float32 products were (6e-8 against 5e-6 m/s).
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
#: Kernel factors below this are set to 0: a product of two of them stays a normal float64
#: (>= 1e-300), never a subnormal, which processors multiply tens of times slower (the
#: dense float32 matrices used before held 7-9 % subnormals at eps = 15-19 m and took 10-16x
#: longer, benchmarks/disk_correction.py); their share of any sum is < 1e-140.
MIN_KERNEL_FACTOR = 1e-150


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
        #: auxiliary grid: (n_y, n_z) lattice, flattened row-major (y index outer)
        self.aux_shape = (offsets.size, offsets.size)
        ya, za = np.meshgrid(yc + offsets, zc + offsets, indexing="ij")
        self.aux_y, self.aux_z = ya.ravel(), za.ravel()
        #: separable factors of the in-plane kernel S1(d) = exp(-d^2/eps^2) / (pi eps^2)
        self._gy = _factor(yc + offsets, y, eps)  # (n_y, n)
        self._gz = _factor(zc + offsets, z, eps)  # (n_z, n)
        self._spread_scale = area / (np.pi * eps**2)  # (S1 * q)(a) = sum_j S1 q_j A_j
        #: sampling (S1 * u)(x_j) = sum_a S1(x_j - a) u_a h^2 with the rows normalised, so a
        #: uniform field is reproduced exactly (the quadrature sums to 1 - O(exp(-9)))
        self._sample_norm = 1.0 / (self._gy.sum(axis=0) * self._gz.sum(axis=0))
        #: aux free speed from the points' estimates: kernel-weighted mean, S1 A weights
        self._free_speed_total = np.maximum(self.spread_to_aux(np.ones_like(y)), 1e-300)
        # area-weighted least-squares plane U = c0 + c1 (y - yc) + c2 (z - zc), scaled by eps
        self._plane_pts = np.column_stack([np.ones_like(y), (y - yc) / eps, (z - zc) / eps])
        self._plane_aux = np.column_stack([np.ones_like(self.aux_y), (self.aux_y - yc) / eps,
                                           (self.aux_z - zc) / eps])  # fmt: skip
        weighted = self._plane_pts * area[:, None]
        self._plane_fit = np.linalg.solve(self._plane_pts.T @ weighted, weighted.T)

    @property
    def n_aux(self) -> int:
        """Number of auxiliary-grid points."""
        return self.aux_shape[0] * self.aux_shape[1]

    def spread_to_aux(self, q: np.ndarray) -> np.ndarray:
        """The point values q (per area, e.g. a load [Pa]) blurred onto the auxiliary grid:
        (S1 * q)(a) = sum_j S1(a - x_j) q_j A_j, (n_aux,)."""
        c = np.asarray(q, dtype=float) * self._spread_scale
        return ((self._gy * c[None, :]) @ self._gz.T).ravel()

    def sample_from_aux(self, values: np.ndarray) -> np.ndarray:
        """An auxiliary-grid field (n_aux,) sampled at the points with the kernel (rows
        normalised), (n,)."""
        field = np.asarray(values, dtype=float).reshape(self.aux_shape)
        return np.einsum("yj,yj->j", self._gy, field @ self._gz) * self._sample_norm

    def free_speed_to_aux(self, values: np.ndarray) -> np.ndarray:
        """Kernel-weighted mean (weights S1 A) of point values on the auxiliary grid."""
        return self.spread_to_aux(values) / self._free_speed_total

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
        q_blurred = self.spread_to_aux(q)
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
            remainder_aux = self.free_speed_to_aux(free_pts - self._plane_pts @ coef)
            free_aux = self._plane_aux @ coef + remainder_aux
            free = self._plane_pts @ coef + self.sample_from_aux(remainder_aux)
            filtered = self.sample_from_aux(momentum_disk_velocity(q_blurred, free_aux, rho))
            ideal = momentum_disk_velocity(q, free, rho)
            u_d = u_f - (filtered - ideal)
        return u_d


def _factor(aux: np.ndarray, points: np.ndarray, eps: float) -> np.ndarray:
    """exp(-(aux_i - point_j)^2 / eps^2) (n_aux_1d, n), entries below MIN_KERNEL_FACTOR zero."""
    g = np.exp(-((aux[:, None] - points[None, :]) ** 2) / eps**2)
    g[g < MIN_KERNEL_FACTOR] = 0.0
    return g
