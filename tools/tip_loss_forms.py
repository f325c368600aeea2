"""The coupled rotor's greedy operating point on an ideal annulus-momentum disk, for its
tip/root-loss forms and several actuator-grid annulus counts, against standalone BEM (the
analysis behind the form the coupled rotor uses, docs/flow.md "Tip and root loss").

* ``momentum`` (the model): the blade sees the axial velocity that BEM's Prandtl-weighted
  momentum balance (4 a F (1 - a), Buhl above a = 0.4) assigns to the annulus load, forces
  without F (turbine/coupled.py).
* ``force`` (the older actuator-disk practice): the blade sees the annulus-average velocity
  and its forces are multiplied by F.

Measured (9 m/s): BEM 5.319 MW / 993.9 kN; momentum +0.45 / +0.61 % at 16 annuli, +0.22 /
+0.25 % at 32, +0.07 / +0.02 % at 64; force +2.2 / -3.7 %, +1.7 / -4.2 %, +1.5 / -4.4 %.
Usage: python tools/tip_loss_forms.py (about 20 s).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from helix_cosim.flow.disk_correction import momentum_disk_velocity
from helix_cosim.turbine.bem import BEMRotor
from helix_cosim.turbine.coupled import CoupledRotor, PointLoads, make_actuator_grid
from helix_cosim.turbine.properties import load_turbine
from helix_cosim.turbine.steady import steady_operating_point

WIND = 9.0  # m/s
PROPS = load_turbine()


def disk_loads(rotor: CoupledRotor, omega: float, form: str) -> PointLoads:
    """Loads [N] at rotor speed omega [rad/s] once the annulus momentum balance (axial and
    swirl, damped fixed point) has settled."""
    r, nb, rho = rotor.grid.radius, PROPS.n_blades, PROPS.air_density
    u, swirl, q = np.full(r.size, 0.75 * WIND), np.zeros(r.size), np.zeros((r.size, 1))
    for _ in range(200):
        ld = rotor.loads(u[:, None], swirl[:, None], np.zeros((r.size, 1)), omega, np.zeros(1),
                         rho, tip_loss=form, annulus_load=q)  # fmt: skip
        q_new = rotor.annulus_load(ld)
        u_new = momentum_disk_velocity(q_new[:, 0], WIND, rho)
        qt = nb * ld.ft[:, 0] / (2 * np.pi * r)
        u = 0.5 * (u + u_new)
        swirl = 0.5 * (swirl + qt / (2 * rho * u_new))
        q = 0.5 * (q + q_new)
    return ld


def greedy_point(n_radial: int, form: str) -> tuple[float, float, float]:
    """(rotor speed [rad/s], aero power [W], thrust [N]) under the k_opt omega^2 law."""
    rotor = CoupledRotor(PROPS, make_actuator_grid(PROPS.root_radius, PROPS.tip_radius,
                                                   n_radial, 1))  # fmt: skip
    omega = brentq(lambda w: disk_loads(rotor, w, form).torque - PROPS.k_opt * w * w, 0.5, 1.0,
                   xtol=1e-6)  # fmt: skip
    ld = disk_loads(rotor, omega, form)
    return omega, ld.torque * omega, ld.thrust


def main() -> None:
    bem = steady_operating_point(BEMRotor(PROPS), WIND)
    print(f"BEM: omega {bem.rotor_speed:.4f} rad/s, P {bem.aero_power / 1e6:.3f} MW, "
          f"T {bem.thrust / 1e3:.1f} kN")  # fmt: skip
    for n_radial in (16, 32, 64):
        for form in ("momentum", "force"):
            omega, power, thrust = greedy_point(n_radial, form)
            dp, dt = 100 * (power / bem.aero_power - 1), 100 * (thrust / bem.thrust - 1)
            print(f"{n_radial:3d} annuli, {form:8s}: omega {omega:.4f} rad/s, "
                  f"P {power / 1e6:.3f} MW ({dp:+.2f} %), T {thrust / 1e3:.1f} kN ({dt:+.2f} %)")


if __name__ == "__main__":
    main()
