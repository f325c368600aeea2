"""Discrete operators on the staggered grid (numba kernels, ``cache=True``).

All kernels work in place on preallocated arrays, accept float32 or float64 fields (numba
compiles one version per precision) and assume periodic x and y. Second-order central
differences; with this placement the discrete divergence of the discrete gradient is exactly
the 7-point Laplacian that ``pressure.PoissonSolver`` inverts, so a projection leaves the
divergence at round-off.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jit


@nb.njit(parallel=True, **jit.EXACT)
def divergence(u, v, w, idx, idyc, idzc, out):
    """Cell-centre divergence of (u, v, w) [1/s] into ``out`` (nx, ny, nz).

    ``idx`` = 1/dx, ``idyc`` (ny,), ``idzc`` (nz,) the inverse cell widths (GridMetrics): the
    finite-volume divergence (net face flux over the cell volume) of a stretched grid.
    """
    nx, ny, nz = out.shape
    for i in nb.prange(nx):
        ip = i + 1 if i < nx - 1 else 0
        for j in range(ny):
            jp = j + 1 if j < ny - 1 else 0
            iy = idyc[j]
            for k in range(nz):
                out[i, j, k] = (
                    (u[ip, j, k] - u[i, j, k]) * idx
                    + (v[i, jp, k] - v[i, j, k]) * iy
                    + (w[i, j, k + 1] - w[i, j, k]) * idzc[k]
                )


@nb.njit(parallel=True, **jit.EXACT)
def subtract_gradient(u, v, w, phi, idx, idyv, idzw):
    """u -= d(phi)/dx etc. on the faces; w at the walls (k = 0, nz) is left untouched.

    The gradient divides by the distance of the two centres around each face (``idyv``,
    ``idzw`` of GridMetrics), so it is minus the adjoint of ``divergence`` in the
    volume-weighted inner product and D G is the symmetric 7-point Laplacian the pressure
    solver inverts.
    """
    nx, ny, nz = phi.shape
    for i in nb.prange(nx):
        im = i - 1 if i > 0 else nx - 1
        for j in range(ny):
            jm = j - 1 if j > 0 else ny - 1
            iy = idyv[j]
            for k in range(nz):
                u[i, j, k] -= (phi[i, j, k] - phi[im, j, k]) * idx
                v[i, j, k] -= (phi[i, j, k] - phi[i, jm, k]) * iy
                if k > 0:
                    w[i, j, k] -= (phi[i, j, k] - phi[i, j, k - 1]) * idzw[k]


@nb.njit(parallel=True, **jit.EXACT)
def cfl_rows(u, v, w, dt, idx, idyc, idzc, row_max, row_arg, row_bad):
    """Per x-index: largest CFL number and where; first cell with a non-finite value.

    CFL per cell = dt (|u|/dx + |v|/dy_j + max(|w_bottom|, |w_top|)/dz_k) from the cell's
    low u, v faces and both w faces (conservative for the explicit central scheme).
    ``row_arg`` holds the flat index j * nz + k of the maximum, ``row_bad`` that of the
    first cell where u, v or one of its w faces is NaN/inf (else -1); one comparison per
    cell finds it because NaN and inf propagate through the sum.
    """
    nx, ny, nz = u.shape
    big = np.inf
    for i in nb.prange(nx):
        best = 0.0
        arg = 0
        bad = -1
        for j in range(ny):
            for k in range(nz):
                au = abs(u[i, j, k])
                av = abs(v[i, j, k])
                wb = abs(w[i, j, k])
                wt = abs(w[i, j, k + 1])
                if not (au + av + wb + wt < big):
                    if bad < 0:
                        bad = j * nz + k
                    continue
                c = dt * (au * idx + av * idyc[j] + max(wb, wt) * idzc[k])
                if c > best:
                    best = c
                    arg = j * nz + k
        row_max[i] = best
        row_arg[i] = arg
        row_bad[i] = bad


@nb.njit(parallel=True, **jit.EXACT)
def face_to_centre(u, v, w, uc, vc, wc):
    """Interpolate the face velocities to the cell centres (linear, second order)."""
    nx, ny, nz = uc.shape
    for i in nb.prange(nx):
        ip = i + 1 if i < nx - 1 else 0
        for j in range(ny):
            jp = j + 1 if j < ny - 1 else 0
            for k in range(nz):
                uc[i, j, k] = 0.5 * (u[i, j, k] + u[ip, j, k])
                vc[i, j, k] = 0.5 * (v[i, j, k] + v[i, jp, k])
                wc[i, j, k] = 0.5 * (w[i, j, k] + w[i, j, k + 1])


@nb.njit(parallel=True, **jit.EXACT)
def add_moments(uc, vc, wc, su, sv, sw, suu, svv, sww, suw):
    """Add one sample of the cell-centre velocities to the running sums of the time means:
    s_u += u, s_v += v, s_w += w, s_uu += u u, s_vv += v v, s_ww += w w, s_uw += u w.

    One pass and no temporaries (the numpy form made four full-size products every flow
    step). Products in the field precision, sums in that of the sum arrays (float64), as
    numpy's ``s += a * b`` does.
    """
    nx, ny, nz = uc.shape
    for i in nb.prange(nx):
        for j in range(ny):
            for k in range(nz):
                u = uc[i, j, k]
                v = vc[i, j, k]
                w = wc[i, j, k]
                su[i, j, k] += u
                sv[i, j, k] += v
                sw[i, j, k] += w
                suu[i, j, k] += u * u
                svv[i, j, k] += v * v
                sww[i, j, k] += w * w
                suw[i, j, k] += u * w
