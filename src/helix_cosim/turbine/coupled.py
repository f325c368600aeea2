"""Coupled mode: blade-element forces at the actuator points from velocities sampled by the flow.

No induction model here: the flow supplies the induced velocities. Grid (docs/interfaces.md):
``n_radial x n_azimuthal`` points fixed to the rotor disk, radial stations at the centres of
``n_radial`` annuli of equal width between root and tip radius, azimuths psi_j = 2 pi j / n_az
(psi = 0 up, increasing with the rotation), point k = i * n_azimuthal + j, at
hub + r (0, -sin psi, cos psi).

Per point, with the sampled velocity (u, v, w) in the global frame (x downstream, z up):

    e_t = (0, -cos psi, -sin psi)              direction of the blade motion
    Vx = u_b (below),  Vy = Omega r + v cos psi + w sin psi   (air relative to the blade)
    phi = atan2(Vx, Vy),  W^2 = Vx^2 + Vy^2,  alpha = phi - twist - theta(psi)
    f_n = 1/2 rho W^2 c (cl cos phi + cd sin phi)
    f_t = 1/2 rho W^2 c (cl sin phi - cd cos phi)

(f_n, f_t: force per unit length on one blade, +x and along e_t). The point stands for the
annulus share 1/n_az of all B blades, so the force on the rotor at the point is
(B dr / n_az) (f_n, f_t e_t) and the force on the fluid is its negative:

    fx = -(B dr / n_az) f_n,  (fy, fz) = (B dr / n_az) f_t (cos psi, sin psi).

Tip and root loss (``tip_loss="momentum"``, the default): the flow resolves the annulus, not
the blades, so the sampled (ideal-disk corrected) u is the annulus-average axial velocity; the
blade itself, between its tip and root vortices, sees more induction. Vx is the blade-local
axial velocity that BEM's Prandtl-weighted momentum balance assigns to the load the annulus
carries (:func:`blade_axial_velocity`; the same 4 a F (1 - a) and Buhl branch as
``turbine/bem.py``, Ning 2014), with F = F_tip F_root from the blade's own inflow angle; the
forces carry no further factor. On an ideal momentum disk this reproduces BEM (to the
discretisation of the actuator grid's annuli: +0.45 % power, +0.61 % thrust at 16 annuli, +0.22
% and +0.25 % at 32, tests/test_les_calibration.py, tools/tip_loss_forms.py). The tangential
velocity is used as sampled (mapping it as well changes the ideal-disk power by 0.04 % and
would scale the inflow's own cross-flow near the tip). ``tip_loss="force"`` is the older
actuator-disk practice (sampled u, forces times F; -3.7 % thrust against BEM on an ideal disk),
kept for the comparison in ``tools/tip_loss_forms.py``; ``"none"`` drops the loss.

The pitch a point sees is theta(psi) = theta_0 + theta_c cos psi + theta_s sin psi, from the
forward MBC (Coleman) transform of the blade pitches.

Speed: the inflow angle, its sine and cosine and the tip/root loss stay numpy expressions
(numpy's and the C library's transcendental functions differ in the last bit at times); the
rest of the per-point work (angle of attack, polar lookup, forces) runs in one numba kernel
(:func:`_point_loads`, IEEE arithmetic, cached on disk: ``helix_cosim.jit.EXACT``) that
mirrors the numpy expressions it replaced operation for operation, and the two sums (thrust,
torque) stay numpy's pairwise sums, so the loads are bit-identical to the all-numpy code
(tests/test_turbine_reference.py). The momentum form's blade velocity (a secant iteration per
point, six evaluations of arccos(exp(.)) and the momentum inversion) runs in
:func:`_blade_velocity_kernel`; it equals the numpy iteration it replaced
(:meth:`CoupledRotor._blade_velocity_numpy`) to 1e-12 relative, not bit for bit (|sin phi| is
taken as |Vx| / W, and numba's libm calls may differ from numpy's in the last bit), and is
3x faster (16 x 32 points: 0.17 ms against 0.52 ms; benchmarks/coupled_profile.py times the
whole run).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from helix_cosim.jit import EXACT
from helix_cosim.turbine.bem import MIN_LOSS_FACTOR, _prandtl_loss
from helix_cosim.turbine.blade import BladeElements, BlendedPolars, interpolate_blade
from helix_cosim.turbine.properties import TurbineProperties

#: tip/root loss formulations of :meth:`CoupledRotor.loads` (module docstring)
TIP_LOSS_FORMS = ("momentum", "force", "none")
#: secant iterations of the blade velocity and its Prandtl factor (CoupledRotor._blade_velocity):
#: 4 settle the tip annulus's load to < 1e-6 of the converged map (tests/test_turbine_coupled.py)
BLADE_VELOCITY_ITERATIONS = 4
#: Buhl's branch replaces 4 a F (1 - a) above this blade induction (turbine/bem.py)
_BUHL_INDUCTION = 0.4


def blade_axial_velocity(
    u: np.ndarray, load: np.ndarray, loss: np.ndarray, air_density: float
) -> np.ndarray:
    """Blade-local axial velocity [m/s] for the annulus-average velocity u [m/s] that the load
    per disk area ``load`` [Pa] produces, with Prandtl factor ``loss`` F [-].

    Annulus momentum gives the free speed U = u + q / (2 rho u) and the annulus thrust
    coefficient C = 2 q / (rho U^2) = 4 ab (1 - ab), ab = 1 - u / U. BEM carries the same
    load with the blade-local induction a of C = 4 a F (1 - a) (a <= 0.4) or, above, Buhl's
    C = 8/9 + (4 F - 40/9) a + (50/9 - 4 F) a^2 (continuous at a = 0.4; M.L. Buhl,
    NREL/TP-500-36834, 2005); the blade sees U (1 - a). Annulus loads beyond momentum
    theory's windmill branch (q > 2 rho u^2, ab > 1/2) are taken at ab = 1/2 (C = 1), so the
    blade velocity stays between 0.35 u and 1.11 u there. Where there is no windmill load
    (q <= 0) or no through-flow (u <= 0) the blade sees u.
    """
    u, q, f = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u, load, loss)))
    if not np.all((f > 0.0) & (f <= 1.0)):
        raise ValueError("loss (Prandtl's factor F) must lie in (0, 1]")
    out = np.empty(u.shape)
    _blade_axial_velocity_map(u.ravel(), q.ravel(), f.ravel(), float(air_density),
                              out.reshape(-1))
    return out


@njit(**EXACT)
def _blade_axial_velocity_map(u: np.ndarray, q: np.ndarray, loss: np.ndarray,
                              air_density: float, out: np.ndarray) -> None:
    """:func:`blade_axial_velocity` over flat arrays into ``out``."""
    for k in range(u.size):
        if q[k] > 0.0 and u[k] > 0.0:
            out[k] = _blade_axial_velocity_scalar(u[k], q[k], loss[k], air_density)
        else:
            out[k] = u[k]


@njit(**EXACT)
def _blade_axial_velocity_scalar(u: float, q: float, loss: float, air_density: float) -> float:
    """:func:`blade_axial_velocity` for one point (the caller has checked q > 0, u > 0)."""
    # momentum theory's windmill branch holds up to ab = 1/2 (q = 2 rho u^2); past it the
    # inversion would run to the other root (ab > 1/2, C falling, U and the blade velocity
    # growing without bound with the load), so U stays at most 2 u there
    free = min(u + q / (2.0 * air_density * u), 2.0 * u)
    ab = 1.0 - u / free
    c = 4.0 * ab * (1.0 - ab)
    if c <= 4.0 * loss * _BUHL_INDUCTION * (1.0 - _BUHL_INDUCTION):
        a = 0.5 * (1.0 - np.sqrt(max(1.0 - c / loss, 0.0)))
    else:
        c2 = 50.0 / 9.0 - 4.0 * loss
        c1 = 4.0 * loss - 40.0 / 9.0
        c0 = 8.0 / 9.0 - c
        a = (-c1 + np.sqrt(max(c1 * c1 - 4.0 * c2 * c0, 0.0))) / (2.0 * c2)
    return free * (1.0 - a)


@dataclass(frozen=True)
class ActuatorGrid:
    """Polar actuator grid fixed to the rotor disk.

    Attributes:
        radius: radial stations [m], (n_radial,), centres of equal-width annuli.
        azimuth: azimuths [rad], (n_azimuthal,), 2 pi j / n_azimuthal.
        width: annulus width dr [m].
    """

    radius: np.ndarray
    azimuth: np.ndarray
    width: float

    @property
    def n_radial(self) -> int:
        return int(self.radius.size)

    @property
    def n_azimuthal(self) -> int:
        return int(self.azimuth.size)

    @property
    def n_points(self) -> int:
        return self.n_radial * self.n_azimuthal

    def point_radius_azimuth(self) -> tuple[np.ndarray, np.ndarray]:
        """Radius and azimuth of every point in point order k = i * n_azimuthal + j."""
        r = np.repeat(self.radius, self.n_azimuthal)
        psi = np.tile(self.azimuth, self.n_radial)
        return r, psi


def make_actuator_grid(
    root_radius: float, tip_radius: float, n_radial: int, n_azimuthal: int
) -> ActuatorGrid:
    """The grid of docs/interfaces.md (equal-width annuli between root and tip)."""
    if n_radial < 1 or n_azimuthal < 1:
        raise ValueError(
            f"n_radial and n_azimuthal must be >= 1, got {n_radial!r}, {n_azimuthal!r}"
        )
    if not 0.0 <= root_radius < tip_radius:
        raise ValueError(f"need 0 <= root_radius < tip_radius, got {root_radius}, {tip_radius}")
    dr = (tip_radius - root_radius) / n_radial
    radius = root_radius + dr * (np.arange(n_radial) + 0.5)
    azimuth = 2.0 * np.pi * np.arange(n_azimuthal) / n_azimuthal
    return ActuatorGrid(radius=radius, azimuth=azimuth, width=dr)


def mbc_pitch_at_azimuth(
    blade_pitch: np.ndarray, blade_azimuth: np.ndarray, azimuth: np.ndarray
) -> np.ndarray:
    """Pitch seen at ``azimuth`` [rad] from the blade pitches by the forward MBC transform.

    theta_0 = mean, theta_c = (2/B) sum theta_b cos psi_b, theta_s = (2/B) sum theta_b sin psi_b;
    theta(psi) = theta_0 + theta_c cos psi + theta_s sin psi (exact at the blades for B = 3).
    """
    th = np.asarray(blade_pitch, dtype=float)
    psi_b = np.asarray(blade_azimuth, dtype=float)
    n = th.size
    theta0 = th.mean()
    theta_c = 2.0 / n * np.sum(th * np.cos(psi_b))
    theta_s = 2.0 / n * np.sum(th * np.sin(psi_b))
    return theta0 + theta_c * np.cos(azimuth) + theta_s * np.sin(azimuth)


@dataclass(frozen=True)
class PointLoads:
    """Loads on the actuator grid, arrays (n_radial, n_azimuthal) unless noted.

    fx, fy, fz: force on the fluid at each point [N]; fn, ft: force per unit length on one
    blade [N/m] (+x, along the rotation); thrust [N]; torque [N m]; phi [rad]; loss [-].
    """

    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    phi: np.ndarray
    loss: np.ndarray
    thrust: float
    torque: float


class CoupledRotor:
    """Blade-element forces on the actuator grid from sampled velocities (no induction model)."""

    def __init__(self, props: TurbineProperties, grid: ActuatorGrid) -> None:
        self.props = props
        self.grid = grid
        self.sections: BladeElements = interpolate_blade(
            props.blade, grid.radius, np.full(grid.n_radial, grid.width)
        )
        self.polars = BlendedPolars(props.polars, self.sections.rel_thickness)
        self._cos = np.cos(grid.azimuth)
        self._sin = np.sin(grid.azimuth)

    def loads(
        self,
        u: np.ndarray,
        v: np.ndarray,
        w: np.ndarray,
        rotor_speed: float,
        point_pitch: np.ndarray,
        air_density: float,
        tip_loss: str = "momentum",
        annulus_load: np.ndarray | None = None,
    ) -> PointLoads:
        """Point loads for velocities u, v, w [m/s] (n_radial, n_azimuthal), rotor speed
        [rad/s] and the pitch [rad] seen at each azimuth (n_azimuthal,).

        tip_loss: "momentum" (module docstring), "force" or "none". annulus_load: axial load
        per disk area [Pa] (n_radial, n_azimuthal) that produced the sampled u (the loads the
        flow carries, :meth:`annulus_load`); None for none (then the blade sees u)."""
        if tip_loss not in TIP_LOSS_FORMS:
            raise ValueError(f"tip_loss must be one of {TIP_LOSS_FORMS}, got {tip_loss!r}")
        g, s, pol = self.grid, self.sections, self.polars
        r = g.radius[:, None]
        shape = (g.n_radial, g.n_azimuthal)
        u_disk = np.broadcast_to(np.asarray(u, dtype=float), shape)
        vy = rotor_speed * r + np.asarray(v) * self._cos + np.asarray(w) * self._sin
        vx = np.ascontiguousarray(u_disk)
        if tip_loss == "momentum" and annulus_load is not None:
            q = np.broadcast_to(np.asarray(annulus_load, dtype=float), shape)
            vx = self._blade_velocity(u_disk, q, vy, air_density)
        phi = np.arctan2(vx, vy)
        loss = np.ones_like(phi)
        if tip_loss != "none":
            nb, root, tip = self.props.n_blades, self.props.root_radius, self.props.tip_radius
            with np.errstate(all="ignore"):
                loss = _prandtl_loss(r, phi, nb, root, tip)
        force_loss = loss if tip_loss == "force" else np.ones_like(phi)
        pitch = np.ascontiguousarray(np.broadcast_to(np.asarray(point_pitch, dtype=float),
                                                     (g.n_azimuthal,)))
        share = self.props.n_blades * g.width / g.n_azimuthal
        out = np.empty((5, *phi.shape))
        _point_loads(vx, vy, phi, np.sin(phi), np.cos(phi), force_loss, pitch, s.twist, s.chord,
                     self._cos, self._sin, pol.alpha_grid, pol._flat_cl, pol._flat_cd,
                     pol._dalpha, float(air_density), float(share), out)
        fx, fy, fz, fn, ft = out
        thrust = float(share * fn.sum())
        torque = float(share * np.sum(ft * r))
        return PointLoads(fx=fx, fy=fy, fz=fz, fn=fn, ft=ft, phi=phi, loss=loss,
                          thrust=thrust, torque=torque)

    def _blade_velocity(self, u: np.ndarray, q: np.ndarray, vy: np.ndarray,
                        air_density: float) -> np.ndarray:
        """The blade-local axial velocity x [m/s] with x = blade_axial_velocity(u, q,
        F(atan2(x, vy))): F depends on the blade's own inflow angle. Secant iterations per
        point from the map's value at F(u) (a plain fixed point oscillates at the tip), in
        the compiled :func:`_blade_velocity_kernel`; :meth:`_blade_velocity_numpy` is the
        same iteration in numpy, the reference it is tested against."""
        out = np.empty(u.shape)
        _blade_velocity_kernel(np.ascontiguousarray(u, dtype=float),
                               np.ascontiguousarray(q, dtype=float),
                               np.ascontiguousarray(vy, dtype=float), self.grid.radius,
                               float(self.props.n_blades), float(self.props.root_radius),
                               float(self.props.tip_radius), float(air_density),
                               BLADE_VELOCITY_ITERATIONS, out)
        return out

    def _blade_velocity_numpy(self, u: np.ndarray, q: np.ndarray, vy: np.ndarray,
                              air_density: float) -> np.ndarray:
        """:meth:`_blade_velocity` in numpy expressions (the model's definition; the kernel
        differs from it by round-off, tests/test_turbine_coupled.py)."""
        r = self.grid.radius[:, None]
        nb, root, tip = self.props.n_blades, self.props.root_radius, self.props.tip_radius

        def mapped(x: np.ndarray) -> np.ndarray:
            loss = _prandtl_loss(r, np.arctan2(x, vy), nb, root, tip)
            return blade_axial_velocity(u, q, loss, air_density)

        with np.errstate(all="ignore"):  # converged points: 0/0, masked by the where
            x0 = mapped(u)
            x1 = mapped(x0)
            res0 = x1 - x0
            for _ in range(BLADE_VELOCITY_ITERATIONS):
                res1 = mapped(x1) - x1
                slope = res1 - res0
                step = np.where(slope != 0.0, res1 * (x1 - x0) / slope, 0.0)
                x0, res0 = x1, res1
                x1 = x1 - step
        return x1

    def annulus_load(self, loads: PointLoads) -> np.ndarray:
        """Axial load per disk area [Pa] of each point's annulus share, (n_radial,
        n_azimuthal): B f_n / (2 pi r), the thrust the flow receives from the point over the
        area 2 pi r dr / n_az it stands for."""
        return self.props.n_blades * loads.fn / (2.0 * np.pi * self.grid.radius[:, None])

    def blade_values(self, field: np.ndarray, blade_azimuth: np.ndarray) -> np.ndarray:
        """A grid field (n_radial, n_azimuthal) at each blade's azimuth, (n_blades, n_radial).

        Periodic linear interpolation between the two neighbouring azimuth columns.
        """
        n_az = self.grid.n_azimuthal
        pos = (np.asarray(blade_azimuth) % (2.0 * np.pi)) / (2.0 * np.pi) * n_az
        j0 = np.floor(pos).astype(int) % n_az
        j1 = (j0 + 1) % n_az
        t = (pos - np.floor(pos))[:, None]
        return (1.0 - t) * field[:, j0].T + t * field[:, j1].T

    def root_moments(self, loads: PointLoads, blade_azimuth: np.ndarray) -> np.ndarray:
        """Out-of-plane moment about the rotor centre of each blade [N m], (n_blades,)."""
        fn_b = self.blade_values(loads.fn, blade_azimuth)
        return fn_b @ (self.grid.radius * self.grid.width)


@njit(**EXACT)
def _point_loads(vx: np.ndarray, vy: np.ndarray, phi: np.ndarray, sin_phi: np.ndarray,
                 cos_phi: np.ndarray, loss: np.ndarray, pitch: np.ndarray, twist: np.ndarray,
                 chord: np.ndarray, cos_psi: np.ndarray, sin_psi: np.ndarray,
                 alpha_grid: np.ndarray, flat_cl: np.ndarray, flat_cd: np.ndarray,
                 dalpha: np.ndarray, air_density: float, share: float,
                 out: np.ndarray) -> None:
    """Blade-element forces at every point (module docstring), into ``out`` (5, n_r, n_az):
    fx, fy, fz [N] on the fluid, fn, ft [N/m] per blade.

    vx, vy [m/s], phi [rad], its sine and cosine, the tip/root loss [-]: (n_r, n_az); pitch
    [rad] (n_az,); twist [rad], chord [m] (n_r,); cos_psi, sin_psi (n_az,); the blended polar
    tables of :class:`~helix_cosim.turbine.blade.BlendedPolars` (alpha grid [rad], row-major
    cl/cd per element, grid steps [rad]); air_density [kg/m^3]; share = B dr / n_az [m].
    """
    n_r, n_az = phi.shape
    n_alpha = alpha_grid.size
    two_pi = 2.0 * np.pi
    half_rho = 0.5 * air_density
    for i in range(n_r):
        base = n_alpha * i
        for j in range(n_az):
            alpha = phi[i, j] - twist[i] - pitch[j]
            # BlendedPolars.coefficients: wrap into [-pi, pi), linear interpolation
            a = (alpha + np.pi) % two_pi - np.pi
            idx = np.searchsorted(alpha_grid, a, side="right") - 1
            idx = min(max(idx, 0), n_alpha - 2)
            f = (a - alpha_grid[idx]) / dalpha[idx]
            k = idx + base
            cl = flat_cl[k] + f * (flat_cl[k + 1] - flat_cl[k])
            cd = flat_cd[k] + f * (flat_cd[k + 1] - flat_cd[k])
            x, y = vx[i, j], vy[i, j]
            q = half_rho * (x * x + y * y) * chord[i] * loss[i, j]
            sphi, cphi = sin_phi[i, j], cos_phi[i, j]
            fn = q * (cl * cphi + cd * sphi)
            ft = q * (cl * sphi - cd * cphi)
            out[0, i, j] = -share * fn
            out[1, i, j] = share * ft * cos_psi[j]
            out[2, i, j] = share * ft * sin_psi[j]
            out[3, i, j] = fn
            out[4, i, j] = ft


#: Prandtl exponents f above which exp(-f) < 1e-17 and arccos(exp(-f)) rounds to arccos(0):
#: the kernel skips both transcendental calls there (the same value, bit for bit)
_LOSS_EXPONENT_SATURATED = 40.0
_HALF_PI = float(np.arccos(0.0))
_LOSS_SCALE = (2.0 / np.pi) ** 2


@njit(**EXACT)
def _blade_loss(x: float, vy: float, radius: float, n_blades: float, root_radius: float,
                tip_radius: float) -> float:
    """Prandtl tip x root factor F [-] (turbine/bem.py, _prandtl_loss) for the blade-relative
    axial and tangential velocities x, vy [m/s] at radius [m]; |sin(atan2(x, vy))| is taken
    as |x| / sqrt(x^2 + vy^2) (the same value to round-off, two transcendental calls fewer).
    Where that is 0 the exponents are infinite and F = 1, as numpy's division gives (numba's
    would raise instead)."""
    w = np.sqrt(x * x + vy * vy)
    s = abs(x) / w if w > 0.0 else 0.0
    if s > 0.0:
        f_tip = n_blades / 2.0 * (tip_radius - radius) / (radius * s)
        f_root = n_blades / 2.0 * (radius - root_radius) / (root_radius * s)
    else:
        f_tip = f_root = np.inf
    a_tip = _HALF_PI if f_tip > _LOSS_EXPONENT_SATURATED else np.arccos(np.exp(-f_tip))
    a_root = _HALF_PI if f_root > _LOSS_EXPONENT_SATURATED else np.arccos(np.exp(-f_root))
    return max(_LOSS_SCALE * a_tip * a_root, MIN_LOSS_FACTOR)


@njit(**EXACT)
def _blade_velocity_kernel(u: np.ndarray, q: np.ndarray, vy: np.ndarray, radius: np.ndarray,
                           n_blades: float, root_radius: float, tip_radius: float,
                           air_density: float, iterations: int, out: np.ndarray) -> None:
    """CoupledRotor._blade_velocity into ``out`` (n_r, n_az) [m/s]: per point, the secant
    iteration of CoupledRotor._blade_velocity_numpy on x -> blade_axial_velocity(u, q,
    F(x, vy)); u, q, vy: (n_r, n_az) [m/s, Pa, m/s], radius (n_r,) [m]."""
    n_r, n_az = u.shape
    for i in range(n_r):
        r = radius[i]
        for j in range(n_az):
            ui, qi, vi = u[i, j], q[i, j], vy[i, j]
            if not (qi > 0.0 and ui > 0.0):  # the map returns u: no iteration needed
                out[i, j] = ui
                continue
            loss = _blade_loss(ui, vi, r, n_blades, root_radius, tip_radius)
            x0 = _blade_axial_velocity_scalar(ui, qi, loss, air_density)
            loss = _blade_loss(x0, vi, r, n_blades, root_radius, tip_radius)
            x1 = _blade_axial_velocity_scalar(ui, qi, loss, air_density)
            res0 = x1 - x0
            for _ in range(iterations):
                loss = _blade_loss(x1, vi, r, n_blades, root_radius, tip_radius)
                res1 = _blade_axial_velocity_scalar(ui, qi, loss, air_density) - x1
                if res1 == 0.0:  # a fixed point: every further step is 0 (numpy's too)
                    break
                slope = res1 - res0
                step = res1 * (x1 - x0) / slope if slope != 0.0 else 0.0
                x0, res0 = x1, res1
                x1 = x1 - step
            out[i, j] = x1
