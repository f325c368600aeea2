"""The coupled rotor's greedy operating point on an ideal annulus-momentum disk, for two
tip-loss forms, against standalone BEM (the greedy LES power/thrust gap to BEM, docs/flow.md).

A: the coupled model as it is (annulus-average velocity, blade forces x Prandtl F).
B: blade-local velocity u_b = U - (U - u) / F (and swirl / F), forces without F: the form
   that matches BEM's Prandtl factor in the momentum balance (the annulus-average induction
   is F times the induction at the blade; Glauert/Prandtl, e.g. Burton et al., Wind Energy
   Handbook, 2nd ed., sec. 3.8).

Measured (9 m/s, 16 annuli): BEM 5.319 MW / 993.9 kN; A +2.2 % power, -3.7 % thrust;
B +3.1 % power, +2.1 % thrust. Usage: python tools/tip_loss_forms.py (a few seconds).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from helix_cosim.flow.disk_correction import momentum_disk_velocity
from helix_cosim.turbine.bem import BEMRotor, _prandtl_loss
from helix_cosim.turbine.coupled import CoupledRotor, PointLoads, make_actuator_grid
from helix_cosim.turbine.properties import load_turbine
from helix_cosim.turbine.steady import steady_operating_point

WIND = 9.0  # m/s
PROPS = load_turbine()
GRID = make_actuator_grid(PROPS.root_radius, PROPS.tip_radius, 16, 1)
ROTOR = CoupledRotor(PROPS, GRID)


def disk_loads(omega: float, form: str) -> PointLoads:
    """Loads [N] at rotor speed omega [rad/s] once the annulus momentum balance (axial and
    swirl, damped fixed point) has settled, for tip-loss form "A" or "B"."""
    r, nb, rho = GRID.radius, PROPS.n_blades, PROPS.air_density
    u, swirl = np.full(r.size, 0.75 * WIND), np.zeros(r.size)
    for _ in range(300):
        if form == "A":
            u_blade, swirl_blade, apply_loss = u, swirl, True
        else:
            phi = np.arctan2(u, omega * r)
            for _k in range(3):  # F depends on the blade's own inflow angle
                loss = _prandtl_loss(r, phi, nb, PROPS.root_radius, PROPS.tip_radius)
                u_blade = WIND - (WIND - u) / loss
                swirl_blade = swirl / loss
                phi = np.arctan2(u_blade, omega * r - swirl_blade)
            apply_loss = False
        ld = ROTOR.loads(u_blade[:, None], swirl_blade[:, None], np.zeros((r.size, 1)), omega,
                         np.zeros(1), rho, tip_root_loss=apply_loss)  # fmt: skip
        q = nb * ld.fn[:, 0] / (2 * np.pi * r)
        qt = nb * ld.ft[:, 0] / (2 * np.pi * r)
        u_new = momentum_disk_velocity(q, WIND, rho)
        u = 0.7 * u + 0.3 * u_new
        swirl = 0.7 * swirl + 0.3 * qt / (2 * rho * u_new)
    return ld


def greedy_point(form: str) -> tuple[float, float, float]:
    """(rotor speed [rad/s], aero power [W], thrust [N]) under the k_opt omega^2 law."""
    omega = brentq(lambda w: disk_loads(w, form).torque - PROPS.k_opt * w * w, 0.5, 1.0,
                   xtol=1e-6)  # fmt: skip
    ld = disk_loads(omega, form)
    return omega, ld.torque * omega, ld.thrust


def main() -> None:
    bem = steady_operating_point(BEMRotor(PROPS), WIND)
    print(f"BEM: omega {bem.rotor_speed:.4f} rad/s, P {bem.aero_power / 1e6:.3f} MW, "
          f"T {bem.thrust / 1e3:.1f} kN")  # fmt: skip
    for form in "AB":
        omega, power, thrust = greedy_point(form)
        print(f"{form}: omega {omega:.4f} rad/s, P {power / 1e6:.3f} MW "
              f"({100 * (power / bem.aero_power - 1):+.1f} %), T {thrust / 1e3:.1f} kN "
              f"({100 * (thrust / bem.thrust - 1):+.1f} %)")  # fmt: skip


if __name__ == "__main__":
    main()
