"""Fused momentum right-hand side: advection + viscous/SGS stress divergence.

Advection is the second-order divergence form on the staggered grid, with fluxes built from
arithmetic averages (Morinishi et al. 1998, J. Comput. Phys. 143, scheme "Div.-S2"). For a
discretely divergence-free field it conserves momentum and kinetic energy to round-off (no
numerical dissipation), which is verified in tests/test_flow_energy.py; all dissipation then
comes from the SGS model, which is what an LES wants.

On a stretched grid (y, z) the scheme is the finite-volume form of Verstappen & Veldman
(2003, J. Comput. Phys. 187, "symmetry-preserving discretization"): every momentum control
volume (the half cells around a face) gets the mass flux through each of its faces as the
average of the fluxes through the two pressure-cell faces it cuts (so its own continuity
holds when the pressure cells' does), and the transported velocity as the plain mean of the
two neighbours. The convective operator is then skew-symmetric in the volume-weighted
inner product and the kinetic energy sum(Omega u^2) is conserved to round-off on any
stretching (tests/test_flow_energy.py); on a uniform grid it is Div.-S2 again.

Diffusion is d/dx_j (2 nu S_ij) with nu (molecular + eddy viscosity) at cell centres and
averaged to the cell edges where the off-diagonal stresses live. Boundaries: periodic x, y;
ground stress from the wall model (zero for free slip); free-slip rigid lid at the top.
One loop computes all three components so that each field is read once per RK stage.
"""

from __future__ import annotations

import numba as nb

from . import jit


@nb.njit(parallel=True, **jit.EXACT)
def momentum_rhs(u, v, w, nu, tau_x, tau_y, coef, m, ru, rv, rw):
    """ru, rv, rw = -div(u_j u_i) + div(2 nu S_ij)  [m/s^2]; rw[..., 0] = rw[..., nz] = 0.

    Args:
        u, v: (nx, ny, nz) face velocities; w: (nx, ny, nz + 1) [m/s].
        nu: (nx, ny, nz) total kinematic viscosity at cell centres [m^2/s].
        tau_x, tau_y: (nx, ny) kinematic ground stress at the u and v points [m^2/s^2].
        coef: (0.5, 0.25, 2.0) as scalars of the field precision, so that float32 fields
            are computed in float32 (mixing in float64 constants costs ~1.7x).
        m: (idx, idyc, idzc, idyv, idzw, wym, wyp, wzm, wzp), the arrays of
            ``grid.GridMetrics`` in the field precision.
    """
    h, qq, two = coef
    idx, idyc, idzc, idyv, idzw, wym, wyp, wzm, wzp = m
    nx, ny, nz = u.shape
    for i in nb.prange(nx):
        ip = i + 1 if i < nx - 1 else 0
        im = i - 1 if i > 0 else nx - 1
        for j in range(ny):
            jp = j + 1 if j < ny - 1 else 0
            jm = j - 1 if j > 0 else ny - 1
            iyc = idyc[j]
            iyv = idyv[j]
            iyvp = idyv[jp]
            iycm = idyc[jm]
            aym = wym[j]
            ayp = wyp[j]
            for k in range(nz):
                izc = idzc[k]
                # ---------------------------------------------- u at (i, j+1/2, k+1/2)
                ue = h * (u[i, j, k] + u[ip, j, k])
                uw = h * (u[im, j, k] + u[i, j, k])
                adv = (ue * ue - uw * uw) * idx
                vn = h * (v[im, jp, k] + v[i, jp, k])
                vs = h * (v[im, j, k] + v[i, j, k])
                adv += (
                    vn * h * (u[i, j, k] + u[i, jp, k]) - vs * h * (u[i, jm, k] + u[i, j, k])
                ) * iyc
                flux_t = h - h
                stress_t = h - h
                if k < nz - 1:
                    wt = h * (w[im, j, k + 1] + w[i, j, k + 1])
                    flux_t = wt * h * (u[i, j, k] + u[i, j, k + 1])
                    nut = qq * (nu[im, j, k] + nu[i, j, k] + nu[im, j, k + 1] + nu[i, j, k + 1])
                    stress_t = nut * (
                        (u[i, j, k + 1] - u[i, j, k]) * idzw[k + 1]
                        + (w[i, j, k + 1] - w[im, j, k + 1]) * idx
                    )
                flux_b = h - h
                if k > 0:
                    wb = h * (w[im, j, k] + w[i, j, k])
                    flux_b = wb * h * (u[i, j, k - 1] + u[i, j, k])
                    nub = qq * (nu[im, j, k - 1] + nu[i, j, k - 1] + nu[im, j, k] + nu[i, j, k])
                    stress_b = nub * (
                        (u[i, j, k] - u[i, j, k - 1]) * idzw[k]
                        + (w[i, j, k] - w[im, j, k]) * idx
                    )
                else:
                    stress_b = tau_x[i, j]
                adv += (flux_t - flux_b) * izc
                sxx_e = two * nu[i, j, k] * (u[ip, j, k] - u[i, j, k]) * idx
                sxx_w = two * nu[im, j, k] * (u[i, j, k] - u[im, j, k]) * idx
                nun = qq * (nu[im, j, k] + nu[i, j, k] + nu[im, jp, k] + nu[i, jp, k])
                sxy_n = nun * (
                    (u[i, jp, k] - u[i, j, k]) * iyvp + (v[i, jp, k] - v[im, jp, k]) * idx
                )
                nus = qq * (nu[im, jm, k] + nu[i, jm, k] + nu[im, j, k] + nu[i, j, k])
                sxy_s = nus * ((u[i, j, k] - u[i, jm, k]) * iyv + (v[i, j, k] - v[im, j, k]) * idx)
                ru[i, j, k] = (
                    -adv
                    + (sxx_e - sxx_w) * idx
                    + (sxy_n - sxy_s) * iyc
                    + (stress_t - stress_b) * izc
                )

                # ---------------------------------------------- v at (i+1/2, j, k+1/2)
                ue = aym * u[ip, jm, k] + ayp * u[ip, j, k]
                uw = aym * u[i, jm, k] + ayp * u[i, j, k]
                adv = (
                    ue * h * (v[i, j, k] + v[ip, j, k]) - uw * h * (v[im, j, k] + v[i, j, k])
                ) * idx
                vn = h * (v[i, j, k] + v[i, jp, k])
                vs = h * (v[i, jm, k] + v[i, j, k])
                adv += (vn * vn - vs * vs) * iyv
                flux_t = h - h
                stress_t = h - h
                if k < nz - 1:
                    wt = aym * w[i, jm, k + 1] + ayp * w[i, j, k + 1]
                    flux_t = wt * h * (v[i, j, k] + v[i, j, k + 1])
                    nut = qq * (nu[i, jm, k] + nu[i, j, k] + nu[i, jm, k + 1] + nu[i, j, k + 1])
                    stress_t = nut * (
                        (v[i, j, k + 1] - v[i, j, k]) * idzw[k + 1]
                        + (w[i, j, k + 1] - w[i, jm, k + 1]) * iyv
                    )
                flux_b = h - h
                if k > 0:
                    wb = aym * w[i, jm, k] + ayp * w[i, j, k]
                    flux_b = wb * h * (v[i, j, k - 1] + v[i, j, k])
                    nub = qq * (nu[i, jm, k - 1] + nu[i, j, k - 1] + nu[i, jm, k] + nu[i, j, k])
                    stress_b = nub * (
                        (v[i, j, k] - v[i, j, k - 1]) * idzw[k]
                        + (w[i, j, k] - w[i, jm, k]) * iyv
                    )
                else:
                    stress_b = tau_y[i, j]
                adv += (flux_t - flux_b) * izc
                nue = qq * (nu[i, jm, k] + nu[i, j, k] + nu[ip, jm, k] + nu[ip, j, k])
                sxy_e = nue * (
                    (u[ip, j, k] - u[ip, jm, k]) * iyv + (v[ip, j, k] - v[i, j, k]) * idx
                )
                nuw = qq * (nu[im, jm, k] + nu[im, j, k] + nu[i, jm, k] + nu[i, j, k])
                sxy_w = nuw * ((u[i, j, k] - u[i, jm, k]) * iyv + (v[i, j, k] - v[im, j, k]) * idx)
                syy_n = two * nu[i, j, k] * (v[i, jp, k] - v[i, j, k]) * iyc
                syy_s = two * nu[i, jm, k] * (v[i, j, k] - v[i, jm, k]) * iycm
                rv[i, j, k] = (
                    -adv
                    + (sxy_e - sxy_w) * idx
                    + (syy_n - syy_s) * iyv
                    + (stress_t - stress_b) * izc
                )

            rw[i, j, 0] = 0
            rw[i, j, nz] = 0
            for k in range(1, nz):
                # ---------------------------------------------- w at (i+1/2, j+1/2, k)
                azm = wzm[k]
                azp = wzp[k]
                izw = idzw[k]
                ue = azm * u[ip, j, k - 1] + azp * u[ip, j, k]
                uw = azm * u[i, j, k - 1] + azp * u[i, j, k]
                adv = (
                    ue * h * (w[i, j, k] + w[ip, j, k]) - uw * h * (w[im, j, k] + w[i, j, k])
                ) * idx
                vn = azm * v[i, jp, k - 1] + azp * v[i, jp, k]
                vs = azm * v[i, j, k - 1] + azp * v[i, j, k]
                adv += (
                    vn * h * (w[i, j, k] + w[i, jp, k]) - vs * h * (w[i, jm, k] + w[i, j, k])
                ) * iyc
                wt = h * (w[i, j, k] + w[i, j, k + 1])
                wb = h * (w[i, j, k - 1] + w[i, j, k])
                adv += (wt * wt - wb * wb) * izw
                nue = qq * (nu[i, j, k - 1] + nu[i, j, k] + nu[ip, j, k - 1] + nu[ip, j, k])
                sxz_e = nue * (
                    (u[ip, j, k] - u[ip, j, k - 1]) * izw + (w[ip, j, k] - w[i, j, k]) * idx
                )
                nuw = qq * (nu[im, j, k - 1] + nu[im, j, k] + nu[i, j, k - 1] + nu[i, j, k])
                sxz_w = nuw * (
                    (u[i, j, k] - u[i, j, k - 1]) * izw + (w[i, j, k] - w[im, j, k]) * idx
                )
                nun = qq * (nu[i, j, k - 1] + nu[i, j, k] + nu[i, jp, k - 1] + nu[i, jp, k])
                syz_n = nun * (
                    (v[i, jp, k] - v[i, jp, k - 1]) * izw + (w[i, jp, k] - w[i, j, k]) * iyvp
                )
                nus = qq * (nu[i, jm, k - 1] + nu[i, jm, k] + nu[i, j, k - 1] + nu[i, j, k])
                syz_s = nus * (
                    (v[i, j, k] - v[i, j, k - 1]) * izw + (w[i, j, k] - w[i, jm, k]) * iyv
                )
                szz_t = two * nu[i, j, k] * (w[i, j, k + 1] - w[i, j, k]) * idzc[k]
                szz_b = two * nu[i, j, k - 1] * (w[i, j, k] - w[i, j, k - 1]) * idzc[k - 1]
                rw[i, j, k] = (
                    -adv + (sxz_e - sxz_w) * idx + (syz_n - syz_s) * iyc + (szz_t - szz_b) * izw
                )
