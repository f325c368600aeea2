"""Low-storage third-order Runge-Kutta with a projection after every stage.

Williamson (1980, J. Comput. Phys. 35) 2N-storage RK3:

    q_s = A_s q_{s-1} + dt F(u_{s-1}, t + C_s dt),   u_s = P(u_{s-1} + B_s q_s),   s = 1, 2, 3

with A = (0, -5/9, -153/128), B = (1/3, 15/16, 8/15), C = (0, 1/3, 3/4) and P the discrete
projection onto divergence-free fields. Because u_{s-1} is already divergence free and P is
linear, this is exactly RK3 applied to du/dt = P F(u): third order in time for the velocity
(measured in tests/test_flow_taylor_green.py). Its stability region reaches |lambda dt| =
sqrt(3) on the imaginary axis (central advection) and 2.51 on the negative real axis
(diffusion, fringe damping). Why RK3 and not AB2: AB2 is unstable for purely imaginary
eigenvalues (it relies on viscosity), needs a start-up step and mixes stale pressure with
the force coupling, while RK3 takes three cheap projections per step and allows twice the
CFL number.
"""

from __future__ import annotations

import numba as nb

from . import jit

#: Williamson RK3 coefficients.
RK3_A = (0.0, -5.0 / 9.0, -153.0 / 128.0)
RK3_B = (1.0 / 3.0, 15.0 / 16.0, 8.0 / 15.0)
#: Stage times as fractions of dt.
RK3_C = (0.0, 1.0 / 3.0, 3.0 / 4.0)

#: Default CFL limit: below the linear stability limit sqrt(3) of RK3 with central
#: advection, with margin for the SGS diffusion and the fringe term.
DEFAULT_CFL_LIMIT = 1.2


@nb.njit(parallel=True, **jit.EXACT)
def stage_update(
    u, v, w, qu, qv, qw, ru, rv, rw, fu, fv, fw, body, lam_u, lam_c, tu, tv, tw, a, b, dt
):
    """One low-storage stage for all three components, in place.

    q = a q + dt (rhs + force + body - lam(x) (vel - target));  vel += b q.
    ``w`` is updated only at the interior faces 1 <= k < nz (the walls stay zero).

    Args:
        u, v, w: velocities; qu, qv, qw: RK registers; ru, rv, rw: momentum_rhs output;
            fu, fv, fw: body-force fields [m/s^2]; tu, tv, tw: fringe targets [m/s].
        body: (3,) uniform body force [m/s^2] (e.g. the driving pressure gradient).
        lam_u, lam_c: (nx,) fringe damping rates at the u faces and at the cell centres
            (used for v, w) [1/s], 0 outside the fringe.
        a, b, dt: stage coefficients and time step [s].
    """
    nx, ny, nz = u.shape
    bx, by, bz = body[0], body[1], body[2]
    for i in nb.prange(nx):
        lu = lam_u[i]
        lc = lam_c[i]
        for j in range(ny):
            for k in range(nz):
                f = ru[i, j, k] + fu[i, j, k] + bx - lu * (u[i, j, k] - tu[i, j, k])
                qq = a * qu[i, j, k] + dt * f
                qu[i, j, k] = qq
                u[i, j, k] += b * qq
                f = rv[i, j, k] + fv[i, j, k] + by - lc * (v[i, j, k] - tv[i, j, k])
                qq = a * qv[i, j, k] + dt * f
                qv[i, j, k] = qq
                v[i, j, k] += b * qq
            for k in range(1, nz):
                f = rw[i, j, k] + fw[i, j, k] + bz - lc * (w[i, j, k] - tw[i, j, k])
                qq = a * qw[i, j, k] + dt * f
                qw[i, j, k] = qq
                w[i, j, k] += b * qq
