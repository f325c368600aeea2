"""Gains of ROSCO's closed-loop PR active wake control (FMU modes 3 / 4) from our BEM rotor.

ROSCO's PR controller (``helix_cosim.rosco.awc``) acts on e = r + M with
C(s) = Kp + Kr s / (s^2 + omega_e^2) and has no gain schedule, so its gains are set once, per
instance, from the moment sensitivity k = dM_tilt/dtheta_tilt = dM_yaw/dtheta_yaw [N m/rad]
of the rotor at the operating point:

* k: computed at build time (:func:`moment_sensitivity`) from our steady BEM rotor
  (``turbine/bem.py``, ``turbine/steady.py``) at ROSCO's own region-2 operating point (its
  toolbox gain VS_Rgn2K x G^3 on the LSS, the reference wind speed 9 m/s, uniform inflow):
  central differences of +-0.5 deg MBC tilt / yaw pitch, averaged over four azimuths in one
  third of a turn, recorded in the FMU's ``provenance.json``. In region 2 k is proportional
  to the rotor speed squared, which is proportional to the wind speed (constant TSR), so an
  instance with another ``reference_wind_speed`` U scales it by (U / U_build)^2
  (:func:`scaled_sensitivity`).
* Kp = kp_n / |k| and Kr = kr_n / |k| (:func:`pr_gains`) with the normalised gains kp_n [-]
  and kr_n [1/s]. With the plant taken as the static gain k (actuator and inflow lags small
  at the blade frequencies Omega +- omega_e), the loop gain is L = |k| C; near omega_e
  (s = j omega_e + delta) C ~ Kp + Kr / (2 delta), so the tracking error's envelope decays
  as exp(-t / T) with T = 2 (1 + kp_n) / kr_n. kr_n follows from the chosen time constant
  T (FMU parameter ``awc_time_constant``): kr_n = 2 (1 + kp_n) / T.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

#: pitch step of the central differences [rad] and number of azimuths (one third of a turn)
SENSITIVITY_STEP = math.radians(0.5)
SENSITIVITY_AZIMUTHS = 4


@dataclass(frozen=True)
class AwcSensitivity:
    """dM/dtheta [N m/rad] (mean of tilt and yaw) at wind_speed [m/s], rotor_speed [rad/s],
    collective pitch [rad]; tilt, yaw: the two direct sensitivities [N m/rad]."""

    wind_speed: float
    rotor_speed: float
    pitch: float
    tilt: float
    yaw: float

    @property
    def mean(self) -> float:
        return 0.5 * (self.tilt + self.yaw)

    def as_dict(self) -> dict[str, float]:
        return asdict(self) | {"mean": self.mean}


def moment_sensitivity(k_lss: float, wind_speed: float) -> AwcSensitivity:
    """dM/dtheta of our BEM rotor at its steady point under Q = k_lss omega^2 [N m (s/rad)^2,
    LSS] in uniform ``wind_speed`` [m/s] (module docstring)."""
    from helix_cosim.control.mbc import mbc_forward, mbc_inverse
    from helix_cosim.turbine.bem import BEMRotor
    from helix_cosim.turbine.properties import load_turbine
    from helix_cosim.turbine.steady import steady_operating_point

    props = load_turbine()
    rotor = BEMRotor(props)
    op = steady_operating_point(rotor, wind_speed, k_opt=k_lss,
                                min_rotor_speed=props.min_rotor_speed)
    direct: dict[str, list[float]] = {"tilt": [], "yaw": []}
    h = SENSITIVITY_STEP
    for psi in np.linspace(0.0, 2.0 * math.pi / 3.0, SENSITIVITY_AZIMUTHS, endpoint=False):
        for axis, (d_tilt, d_yaw) in (("tilt", (h, 0.0)), ("yaw", (0.0, h))):
            moments = [rotor.loads(wind_speed, op.rotor_speed,
                                   mbc_inverse(op.pitch, s * d_tilt, s * d_yaw, psi),
                                   azimuth=psi).root_moment for s in (1.0, -1.0)]
            _, m_tilt, m_yaw = mbc_forward((moments[0] - moments[1]) / (2.0 * h), psi)
            direct[axis].append(float(m_tilt if axis == "tilt" else m_yaw))
    return AwcSensitivity(wind_speed, op.rotor_speed, op.pitch,
                          float(np.mean(direct["tilt"])), float(np.mean(direct["yaw"])))


def scaled_sensitivity(sensitivity: float, build_wind_speed: float,
                       wind_speed: float) -> float:
    """dM/dtheta [N m/rad] at ``wind_speed`` from the build's value (region 2: k ~ U^2)."""
    if not (math.isfinite(wind_speed) and wind_speed > 0.0):
        raise ValueError(f"reference_wind_speed must be > 0, got {wind_speed!r}")
    return sensitivity * (wind_speed / build_wind_speed) ** 2


def pr_gains(sensitivity: float, kp_normalised: float,
             time_constant: float) -> tuple[float, float]:
    """ROSCO's (Kp [rad/(N m)], Kr [rad/(N m s)]) for dM/dtheta ``sensitivity`` [N m/rad],
    normalised proportional gain kp_n [-] and envelope time constant T [s]."""
    if not (math.isfinite(sensitivity) and sensitivity != 0.0):
        raise ValueError(f"moment sensitivity must be finite and non-zero, got {sensitivity!r}")
    if not (math.isfinite(kp_normalised) and kp_normalised >= 0.0):
        raise ValueError(f"awc_kp must be a finite number >= 0, got {kp_normalised!r}")
    if not (math.isfinite(time_constant) and time_constant > 0.0):
        raise ValueError(f"awc_time_constant must be > 0 s, got {time_constant!r}")
    kr_normalised = 2.0 * (1.0 + kp_normalised) / time_constant
    return kp_normalised / abs(sensitivity), kr_normalised / abs(sensitivity)
