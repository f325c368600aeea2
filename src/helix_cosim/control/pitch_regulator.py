"""Region-3 collective pitch regulator: gain-scheduled PI on the generator-speed error.

Control law (structure and gains of the DTU Wind Energy controller, official HAWC2 model v9
of the DTU 10 MW; the gains are in ``[controller]`` of data/dtu10mw/turbine.toml, ``hawc2_v9``)::

    e      = (omega_gen - omega_gen,rated) / G              [rad/s, referred to the LSS]
    GK     = 1 / (1 + theta / KK1 + theta^2 / KK2)          [-], theta = last pitch command
    I     += GK Ki e dt,  clamped to [theta_fine, theta_max]
    theta  = clip(GK Kp e + I, theta_fine, theta_max)

DTU values: Kp = 1.06713 rad/(rad/s), Ki = 0.242445 rad/rad (on the LSS speed error),
KK1 = 11.4 deg, KK2 = 402.9 deg^2. The gain schedule compensates the growth of the
aerodynamic sensitivity dQ/dtheta with pitch. Clamping the integrator at fine pitch is the
anti-windup: below rated speed the error is negative, the integrator rests at fine pitch and
the regulator outputs fine pitch; it leaves fine pitch as soon as the speed exceeds rated.
The DTU controller's extra power-error term (its constants 0.4e-8 rad/W) is not included: with
the constant-power torque law the generator power error vanishes in region 3 unless the torque
limit is reached.
"""

from __future__ import annotations

import numpy as np


class CollectivePitchRegulator:
    """Stateful gain-scheduled PI (state: the integrator and the last command).

    Parameters
    ----------
    gearbox_ratio:
        G [-]; the gains act on the LSS-equivalent speed error.
    rated_generator_speed:
        Set point [rad/s, HSS].
    kp:
        Proportional gain [rad/(rad/s)] on the LSS speed error.
    ki:
        Integral gain [rad/rad] on the LSS speed error.
    kk1:
        Linear gain-schedule constant [rad] (DTU: 11.4 deg).
    kk2:
        Quadratic gain-schedule constant [rad^2] (DTU: 402.9 deg^2).
    fine_pitch, max_pitch:
        Output range [rad].
    """

    def __init__(
        self,
        gearbox_ratio: float,
        rated_generator_speed: float,
        kp: float,
        ki: float,
        kk1: float,
        kk2: float,
        fine_pitch: float,
        max_pitch: float,
    ) -> None:
        for name, value in (
            ("gearbox_ratio", gearbox_ratio),
            ("rated_generator_speed", rated_generator_speed),
            ("gain_schedule_kk1", kk1),
            ("gain_schedule_kk2", kk2),
        ):
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name, value in (("pitch_kp", kp), ("pitch_ki", ki)):
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not fine_pitch < max_pitch:
            raise ValueError(f"fine_pitch ({fine_pitch}) must be below max_pitch ({max_pitch})")
        self.gearbox_ratio = float(gearbox_ratio)
        self.rated_generator_speed = float(rated_generator_speed)
        self.kp = float(kp)
        self.ki = float(ki)
        self.kk1 = float(kk1)
        self.kk2 = float(kk2)
        self.fine_pitch = float(fine_pitch)
        self.max_pitch = float(max_pitch)
        self._integrator = self.fine_pitch
        self.pitch = self.fine_pitch

    def gain_schedule(self, pitch: float) -> float:
        """GK(theta) = 1 / (1 + theta / KK1 + theta^2 / KK2) [-]; theta [rad], floored at 0."""
        theta = max(pitch, 0.0)
        return 1.0 / (1.0 + theta / self.kk1 + theta**2 / self.kk2)

    def speed_error(self, generator_speed: float) -> float:
        """LSS-equivalent speed error (omega_gen - omega_gen,rated) / G [rad/s]."""
        return (generator_speed - self.rated_generator_speed) / self.gearbox_ratio

    def reset(self, pitch: float) -> float:
        """Steady state at a collective pitch [rad] (clipped to the range); returns it."""
        self._integrator = float(np.clip(pitch, self.fine_pitch, self.max_pitch))
        self.pitch = self._integrator
        return self.pitch

    def step(self, generator_speed: float, dt: float) -> float:
        """Pitch command [rad] for the (filtered) generator speed [rad/s] over dt [s]."""
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        error = self.speed_error(generator_speed)
        gk = self.gain_schedule(self.pitch)
        integrator = self._integrator + gk * self.ki * error * dt
        self._integrator = float(np.clip(integrator, self.fine_pitch, self.max_pitch))
        self.pitch = float(
            np.clip(gk * self.kp * error + self._integrator, self.fine_pitch, self.max_pitch)
        )
        return self.pitch
