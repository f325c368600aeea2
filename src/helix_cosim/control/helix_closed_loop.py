"""Closed-loop helix: the tilt/yaw moments track a reference that rotates at f_e.

Phasors: a fixed-frame pair (tilt, yaw) is the complex number z = tilt - j yaw, so that the
inverse MBC is theta_b = Re(z e^{j psi_b}) and a blade-frame system B(s) acts on z as
B(s + j Omega) (Omega the rotor speed). The helix frame turns with the excitation:
z_h = z e^{-j sigma w_e t}, w_e = 2 pi f_e, sigma = +1 for CCW (blade pitch at f_r + f_e) and
-1 for CW, matching the open-loop ``Helix`` strategy (tilt = A sin w_e t, yaw = sigma A cos).

Reference (MBC moments, i.e. (2/3) sum cos/sin psi_b M_b, the controller's
``tilt_moment_filtered``)::

    M_tilt,ref = A_M sin(w_e t + phi_r),   M_yaw,ref = sigma A_M cos(w_e t + phi_r)
    r_h        = -j sigma A_M e^{j sigma phi_r}                   (constant in the helix frame)

Per step (commands on [t, t + dt) from the measurements at t)::

    y_h   = LP2((M_tilt - j M_yaw) e^{-j sigma w_e t})            helix-frame moment, filtered
    e_h   = r_h - y_h
    k     = kappa Omega_f^2                                        scheduled dM/dtheta [N m/rad]
    c_h   = e^{j phi_h(Omega_f)} / k,  c_f = e^{j (phi_f(Omega_f) + sigma delta_f)} / k
    A_max = min(theta_c - theta_min, theta_max - theta_c, rate_max / (Omega_f + w_e))
    v     = sat(ff c_h r_h e^{j sigma w_e t}) + (kp c_h e_h + X_h) e^{j sigma w_e t} + X_f
    u     = sat(v),   sat(z) = z min(1, A_max / |z|)               fixed-frame pitch [rad]
    (tilt, yaw) = (Re u, -Im u) -> inverse MBC -> blade commands (rate- and position-limited)
    X_h  += dt (ki c_h e_h + k_aw (u_real - v) e^{-j sigma w_e t})
    X_f  += dt (kf c_f e_h e^{j sigma w_e t} + k_aw (u_real - v))

Why each piece:

* X_h, the helix-frame integrator, tracks the rotating reference; X_f, a fixed-frame
  integrator, removes a static tilt/yaw moment error (shear), which the helix frame sees at
  -sigma f_e.
* phi_h and phi_f cancel the phase of actuator and delay (tau = dt / 2 + loop_delay) at the
  two integrator frequencies (the blade frequency Omega + sigma w_e for X_h; Omega, and the
  filter at -sigma w_e, for X_f), recomputed every step from the filtered rotor speed, so the
  loop does not rotate out of phase when the rotor speed changes. delta_f, a design variable,
  turns the fixed-frame integrator further: it moves the controller zero between the two
  integrators into the left half-plane and so removes a slow closed-loop dipole.
* kappa = dM/dtheta / Omega^2 is constant in region 2 (constant tip-speed ratio: the loads
  scale with U^2 ~ Omega^2; BEM finite differences in ``helix_cosim.tuning.helix_loop``).
* sat keeps every blade inside the pitch range around the collective command theta_c (no
  one-sided clipping, which would shift the collective and add harmonics) and the cyclic rate
  below the actuator's. The feedforward (the open-loop pitch of the reference) is limited on
  its own first, so that a reference too large to reach does not wind the integrators
  against it.
* u_real is the forward MBC of the blade commands that go out: back-calculation anti-windup
  (Astrom & Hagglund) on the shortfall u_real - v, so a saturated loop bleeds its
  integrators instead of letting them run away.

The gains are normalised (kp [-], ki, kf, k_aw [1/s]); their defaults come from the casadi
design of ``helix_cosim.tuning.helix_loop`` (docs/control.md, "Closed-loop helix").
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from helix_cosim.control.filters import LowPassSecondOrder
from helix_cosim.control.mbc import mbc_forward
from helix_cosim.turbine.data import turbine_scalar

#: dM/dtheta / Omega^2 of the BEM rotor in region 2 [N m s^2/rad^3]: -6.3858e7 N m/rad at
#: 9 m/s (0.7421 rad/s); the same to 0.01 % from 8 to 11 m/s (tuning.helix_loop)
DEFAULT_MOMENT_SENSITIVITY = -1.1595e8
#: MBC tilt/yaw moment amplitude [N m] of the open-loop helix ccw4 (4 deg, St 0.25) in
#: uniform 9 m/s, BEM turbine, base step 0.2 s (docs/control.md): ccw_cl's reference
DEFAULT_MOMENT_AMPLITUDE = 4.33e6
#: reference phase [rad]: the moment of an ideal, lag-free open-loop helix of the same
#: direction (pitch to feather lowers the moment: antiphase to the pitch signal)
DEFAULT_MOMENT_PHASE = math.pi
#: helix-frame moment low-pass (the controller's MBC filter default, 0.08 Hz Butterworth)
DEFAULT_FILTER_FREQUENCY = 0.08  # Hz
DEFAULT_FILTER_DAMPING = 1.0 / math.sqrt(2.0)
#: casadi design (tuning.helix_loop.design_helix_loop: least ISE, M_s <= 1.3) at 9 m/s,
#: dt = 0.2 s, CCW; the CW design differs by < 2 % (docs/control.md)
DEFAULT_KP = 0.5435  # -
DEFAULT_KI = 0.07706  # 1/s
DEFAULT_KF = 0.08018  # 1/s
DEFAULT_FIXED_PHASE = 0.7827  # rad (44.8 deg), turn of the fixed-frame integrator
#: back-calculation gain [1/s]: 1 / T_i = ki / kp of the helix-frame PI
DEFAULT_ANTIWINDUP_GAIN = 0.14
#: DTU 10 MW pitch actuator (turbine/actuator.py): 1 Hz, 0.7, 10 deg/s
DEFAULT_ACTUATOR_FREQUENCY = 1.0  # Hz
DEFAULT_ACTUATOR_DAMPING = 0.7
DEFAULT_MAX_PITCH_RATE = math.radians(10.0)  # rad/s
#: the sensitivity schedule uses at least this rotor speed [rad/s] (start-up, no division by 0)
SCHEDULE_MIN_ROTOR_SPEED = 0.3


def to_phasor(tilt: float, yaw: float) -> complex:
    """Fixed-frame pair (tilt, yaw) -> z = tilt - j yaw."""
    return complex(tilt, -yaw)


def from_phasor(z: complex) -> tuple[float, float]:
    """z = tilt - j yaw -> (tilt, yaw)."""
    return z.real, -z.imag


def _second_order(w: float, natural_frequency: float, damping: float) -> complex:
    """w_n^2 / (s^2 + 2 zeta w_n s + w_n^2) at s = j w (w [rad/s], natural_frequency [Hz])."""
    wn = 2.0 * math.pi * natural_frequency
    s = 1j * w
    return wn**2 / (s**2 + 2.0 * damping * wn * s + wn**2)


def compensation_phases(
    rotor_speed: float,
    excitation_frequency: float,
    direction: float,
    delay: float,
    actuator_frequency: float = DEFAULT_ACTUATOR_FREQUENCY,
    actuator_damping: float = DEFAULT_ACTUATOR_DAMPING,
    filter_frequency: float = DEFAULT_FILTER_FREQUENCY,
    filter_damping: float = DEFAULT_FILTER_DAMPING,
) -> tuple[float, float]:
    """(phi_h, phi_f) [rad]: minus the loop phase at the two integrator frequencies.

    phi_h = -arg[P_a(j Omega_h) e^{-j Omega_h tau}], Omega_h = Omega + sigma w_e (the helix
    frame's DC is the blade frequency); phi_f = -arg[P_a(j Omega) e^{-j Omega tau}
    F(-j sigma w_e)] (the fixed frame's DC is -sigma w_e in the helix frame, where the
    helix-frame filter F acts). rotor_speed [rad/s], excitation_frequency [Hz], delay tau [s].
    """
    w_e = 2.0 * math.pi * excitation_frequency
    omega_h = rotor_speed + direction * w_e
    lag_h = _second_order(omega_h, actuator_frequency, actuator_damping) * cmath.exp(
        -1j * omega_h * delay)
    lag_f = (_second_order(rotor_speed, actuator_frequency, actuator_damping)
             * cmath.exp(-1j * rotor_speed * delay)
             * _second_order(-direction * w_e, filter_frequency, filter_damping))
    return -cmath.phase(lag_h), -cmath.phase(lag_f)


@dataclass(frozen=True)
class HelixLoopParameters:
    """Parameters of :class:`HelixClosedLoop` (SI units; defaults: module constants).

    moment_amplitude A_M [N m] (MBC tilt/yaw moment), moment_phase phi_r [rad]; frequency
    f_e [Hz]; direction sigma (+1 CCW, -1 CW); moment_sensitivity kappa [N m s^2/rad^3];
    kp [-], ki, kf, antiwindup_gain [1/s]; fixed_phase delta_f [rad] (the fixed-frame
    integrator's gain turned by sigma delta_f); filter_frequency [Hz], filter_damping [-];
    actuator_frequency [Hz], actuator_damping [-] (the phase compensation's actuator model);
    loop_delay [s] (delay beyond the half step of the zero-order hold: actuator dead time,
    communication); max_pitch_rate [rad/s] (command rate limit; 0 = none); feedforward
    (1: the open-loop pitch c_h r_h is added, 0: feedback only).
    """

    moment_amplitude: float = DEFAULT_MOMENT_AMPLITUDE
    moment_phase: float = DEFAULT_MOMENT_PHASE
    frequency: float = 0.25 * 9.0 / turbine_scalar("rotor_diameter")  # St U / D, the study's
    direction: float = 1.0
    moment_sensitivity: float = DEFAULT_MOMENT_SENSITIVITY
    kp: float = DEFAULT_KP
    ki: float = DEFAULT_KI
    kf: float = DEFAULT_KF
    fixed_phase: float = DEFAULT_FIXED_PHASE
    antiwindup_gain: float = DEFAULT_ANTIWINDUP_GAIN
    filter_frequency: float = DEFAULT_FILTER_FREQUENCY
    filter_damping: float = DEFAULT_FILTER_DAMPING
    actuator_frequency: float = DEFAULT_ACTUATOR_FREQUENCY
    actuator_damping: float = DEFAULT_ACTUATOR_DAMPING
    loop_delay: float = 0.0
    max_pitch_rate: float = DEFAULT_MAX_PITCH_RATE
    feedforward: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = float(getattr(self, f.name))
            if not math.isfinite(value):
                raise ValueError(f"{f.name} must be finite, got {value!r}")
            object.__setattr__(self, f.name, value)
        if self.direction not in (1.0, -1.0):
            raise ValueError(f"direction must be 1 (CCW) or -1 (CW), got {self.direction!r}")
        if self.feedforward not in (0.0, 1.0):
            raise ValueError(f"feedforward must be 0 or 1, got {self.feedforward!r}")
        if self.moment_sensitivity == 0.0:
            raise ValueError("moment_sensitivity must be non-zero")
        for name in ("moment_amplitude", "kp", "ki", "kf", "antiwindup_gain", "loop_delay",
                     "max_pitch_rate"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("frequency", "filter_frequency", "filter_damping", "actuator_frequency",
                     "actuator_damping"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")


def _saturate(z: complex, limit: float) -> complex:
    """z scaled down to magnitude ``limit`` if larger (direction kept)."""
    size = abs(z)
    return z * (limit / size) if size > limit else z


class HelixClosedLoop:
    """Feedback pitch strategy ``helix_closed_loop`` (see the module docstring).

    Besides ``signals`` and ``mbc_azimuth`` of a pitch strategy it has the feedback hooks
    that :class:`~helix_cosim.control.controller.WindTurbineController` calls: ``reset``,
    ``update`` (measurements in), ``realised`` (limited blade commands back, anti-windup),
    ``command_rate_limit`` and ``diagnostics``. All state is in the instance (pickles).
    """

    name = "helix_closed_loop"

    def __init__(self, params: HelixLoopParameters | None = None) -> None:
        self.params = params or HelixLoopParameters()
        p = self.params
        self._reference = -1j * p.direction * p.moment_amplitude * cmath.exp(
            1j * p.direction * p.moment_phase)
        self._filter: LowPassSecondOrder | None = None
        self._dt: float | None = None
        self._x_h = 0j  # helix-frame integrator [rad]
        self._x_f = 0j  # fixed-frame integrator [rad]
        self._y_h = 0j  # filtered helix-frame moment [N m]
        self._error = 0j
        self._rotation = 1 + 0j  # e^{j sigma w_e t}
        self._c_h = 0j
        self._c_f = 0j
        self._demanded = 0j  # fixed-frame pitch demand before the amplitude limit [rad]
        self._command = 0j  # fixed-frame pitch demand after it [rad]
        self._shortfall = 0.0  # |u_real - u| of the last step [rad]

    # -- pitch-strategy interface ----------------------------------------------------------
    @property
    def frequency(self) -> float:
        """Excitation frequency f_e [Hz]."""
        return self.params.frequency

    @property
    def command_rate_limit(self) -> float | None:
        """Largest blade pitch command rate [rad/s] (None: no limit)."""
        rate = self.params.max_pitch_rate
        return rate if rate > 0.0 else None

    def signals(self, t: float) -> tuple[float, float, float]:
        """(0, tilt, yaw) [rad] of the last :meth:`update` (the demand before the limits)."""
        tilt, yaw = from_phasor(self._command)
        return 0.0, tilt, yaw

    def mbc_azimuth(self, azimuth: float) -> float:
        return azimuth

    def set_reference(self, moment_amplitude: float, moment_phase: float | None = None) -> None:
        """Change the reference amplitude [N m] (and phase [rad]); for supervisory use."""
        if not (math.isfinite(moment_amplitude) and moment_amplitude >= 0.0):
            raise ValueError(f"moment_amplitude must be >= 0, got {moment_amplitude!r}")
        phase = self.params.moment_phase if moment_phase is None else float(moment_phase)
        sigma = self.params.direction
        self._reference = -1j * sigma * moment_amplitude * cmath.exp(1j * sigma * phase)

    def reference(self, t: float) -> tuple[float, float]:
        """Fixed-frame reference (M_tilt, M_yaw) [N m] at time t [s]."""
        return from_phasor(self._reference * self._rotation_at(t))

    # -- feedback hooks --------------------------------------------------------------------
    def reset(self, t: float, azimuth: float, root_moments: NDArray[np.float64],
              rotor_speed: float, pitch_room: tuple[float, float]) -> None:
        """Integrators to zero, the filter at the current moment, the demand computed
        (arguments as :meth:`update`)."""
        self._x_h = 0j
        self._x_f = 0j
        self._y_h = self._helix_moment(t, azimuth, root_moments)
        if self._filter is not None:
            self._filter.reset([self._y_h.real, self._y_h.imag])
        self._demand(rotor_speed, self._dt or 0.0, pitch_room)

    def update(self, t: float, dt: float, azimuth: float, root_moments: NDArray[np.float64],
               rotor_speed: float, pitch_room: tuple[float, float]) -> None:
        """New demand from the measurements at t [s] for the step dt [s]: azimuth [rad], root
        moments (3,) [N m], filtered rotor speed [rad/s], pitch_room = (theta_c - theta_min,
        theta_max - theta_c) [rad] around the collective command theta_c."""
        if self._filter is None or self._dt is None or abs(dt - self._dt) > 1e-9 * self._dt:
            self._make_filter(dt)
        assert self._filter is not None
        raw = self._helix_moment(t, azimuth, root_moments)
        filtered = self._filter.step([raw.real, raw.imag])
        self._y_h = complex(filtered[0], filtered[1])
        self._demand(rotor_speed, dt, pitch_room)

    def realised(self, blade_commands: NDArray[np.float64], azimuth: float, dt: float) -> None:
        """Advance the integrators by dt [s], with the limited blade commands [rad] at the
        azimuth [rad] they were made for (back-calculation of the shortfall)."""
        _, tilt, yaw = mbc_forward(blade_commands, azimuth)
        shortfall = to_phasor(float(tilt), float(yaw)) - self._demanded
        self._shortfall = abs(shortfall)
        p = self.params
        back = p.antiwindup_gain * shortfall
        self._x_h += dt * (p.ki * self._c_h * self._error + back * self._rotation.conjugate())
        self._x_f += dt * (p.kf * self._c_f * self._error * self._rotation + back)

    def diagnostics(self) -> dict[str, float]:
        """Extra outputs: fixed-frame reference [N m], helix-frame error [N m], integrator
        magnitudes [rad], anti-windup shortfall [rad]."""
        ref_tilt, ref_yaw = from_phasor(self._reference * self._rotation)
        return {
            "tilt_moment_reference": ref_tilt,
            "yaw_moment_reference": ref_yaw,
            "helix_moment_error": abs(self._error),
            "helix_integrator": abs(self._x_h),
            "fixed_integrator": abs(self._x_f),
            "pitch_shortfall": self._shortfall,
        }

    # -- internals -------------------------------------------------------------------------
    def _rotation_at(self, t: float) -> complex:
        return cmath.exp(1j * self.params.direction * 2.0 * math.pi * self.params.frequency * t)

    def _helix_moment(self, t: float, azimuth: float,
                      root_moments: NDArray[np.float64]) -> complex:
        _, tilt, yaw = mbc_forward(root_moments, azimuth)
        self._rotation = self._rotation_at(t)
        return to_phasor(float(tilt), float(yaw)) * self._rotation.conjugate()

    def sensitivity(self, rotor_speed: float) -> float:
        """Scheduled dM/dtheta = kappa Omega^2 [N m/rad] at a rotor speed [rad/s]."""
        omega = max(rotor_speed, SCHEDULE_MIN_ROTOR_SPEED)
        return self.params.moment_sensitivity * omega**2

    def amplitude_limit(self, rotor_speed: float, pitch_room: tuple[float, float]) -> float:
        """A_max [rad]: the cyclic amplitude that keeps every blade inside the pitch range and
        its cyclic rate below max_pitch_rate (at the blade frequency Omega + w_e, an upper
        bound for both integrators' content)."""
        room = max(min(pitch_room), 0.0)
        rate = self.params.max_pitch_rate
        if rate > 0.0:
            w_blade = max(rotor_speed, 0.0) + 2.0 * math.pi * self.params.frequency
            room = min(room, rate / w_blade)
        return room

    def _demand(self, rotor_speed: float, dt: float, pitch_room: tuple[float, float]) -> None:
        p = self.params
        k = self.sensitivity(rotor_speed)
        phi_h, phi_f = compensation_phases(
            max(rotor_speed, 0.0), p.frequency, p.direction, 0.5 * dt + p.loop_delay,
            p.actuator_frequency, p.actuator_damping, p.filter_frequency, p.filter_damping)
        self._c_h = cmath.exp(1j * phi_h) / k
        self._c_f = cmath.exp(1j * (phi_f + p.direction * p.fixed_phase)) / k
        self._error = self._reference - self._y_h
        limit = self.amplitude_limit(rotor_speed, pitch_room)
        feedforward = _saturate(p.feedforward * self._reference * self._c_h * self._rotation,
                                limit)
        feedback = (p.kp * self._error * self._c_h + self._x_h) * self._rotation + self._x_f
        self._demanded = feedforward + feedback
        self._command = _saturate(self._demanded, limit)

    def _make_filter(self, dt: float) -> None:
        self._dt = float(dt)
        self._filter = LowPassSecondOrder(dt, self.params.filter_frequency,
                                          self.params.filter_damping, n_channels=2)
        self._filter.reset([self._y_h.real, self._y_h.imag])
