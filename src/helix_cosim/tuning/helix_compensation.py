"""Helix pitch-tracking compensation (azimuth offset, amplitude gain) computed with casadi.

Chain modelled (constant rotor speed omega_r, blade-1 azimuth psi(t) = omega_r t):

1. Controller, step dt_c: at t_n = n dt_c it sees psi(t_n) and commands
   theta_b,n = g A sin(psi_b(t_n) + phi + omega_e t_n)   (CCW; CW: g A sin(omega_e t_n -
   psi_b(t_n) - phi)), held over [t_n, t_n + dt_c) (zero-order hold: half a step of delay on
   average plus the hold's amplitude loss).
2. Pitch actuator (the tuned model of ``helix_cosim.turbine.actuator``: dead time, second
   order, rate and acceleration limits), written with ``actuator_casadi`` and integrated at
   a recording step dt_c / m (m sub-intervals per controller step, recording step <= 0.05 s).
3. Realised fixed-frame pitch: forward MBC of the realised blade pitch at the *true* azimuth
   psi(t), then demodulated at f_e by least squares on the last ``periods`` excitation
   periods: tilt ~ a_t cos(w_e t) + b_t sin(w_e t) + c_t, likewise yaw.

Intended: tilt = A sin(w_e t), yaw = +-A cos(w_e t), i.e. (a_t, b_t, a_y, b_y) = (0, A, +-A, 0).

NLP (two variables, IPOPT, exact first derivatives through the whole simulation,
Gauss-Newton Hessian)::

    minimise   ||(a_t, b_t, a_y, b_y) - intended||^2 / A^2   over phi [rad], g [-]
    subject to 0.5 <= g <= 3,  -pi <= phi <= pi

Start: the linear answer phi0 = -arg G, g0 = 1 / |G| with
G = H_act(j w_b) exp(-j w_b tau) sinc(w_b dt_c / 2) exp(-j w_b dt_c / 2) at the blade
frequency w_b = omega_r + omega_e (CCW) or |omega_r - omega_e| (CW). The NLP adds what the
linear answer misses: rate/acceleration saturation at large amplitudes and the discrete
sampling of the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from helix_cosim.contracts import FIT_TABLE, HELIX_COMPENSATION
from helix_cosim.control.mbc import blade_azimuths
from helix_cosim.control.strategies import HELIX_DIRECTIONS
from helix_cosim.tuning.actuator_casadi import actuator_interval_function, substeps_per_sample
from helix_cosim.tuning.filter_design import DEFAULT_EXCITATION_FREQUENCY, DEFAULT_ROTOR_FREQUENCY
from helix_cosim.tuning.nlp import gauss_newton_solver, ipopt_options, require_converged
from helix_cosim.turbine.actuator import ActuatorParameters

RECORDING_STEP = 0.05  # s, largest step at which the realised pitch is recorded
SETTLING_TIME = 20.0  # s simulated before the demodulation window (actuator transients die)
GAIN_BOUNDS = (0.5, 3.0)
# Iteration bound of the IPOPT solve (converged solves take about 6 from the linear start; no
# time limit, the result never depends on the machine's speed).
MAX_ITER = 200


@dataclass(frozen=True)
class HelixCase:
    """Operating point and helix to compensate (SI units)."""

    controller_step: float  # s, dt_c
    rotor_speed: float = 2.0 * math.pi * DEFAULT_ROTOR_FREQUENCY  # rad/s (9 m/s)
    excitation_frequency: float = DEFAULT_EXCITATION_FREQUENCY  # Hz (St 0.25, 9 m/s, D)
    amplitude: float = math.radians(2.5)  # rad
    direction: str = "ccw"
    periods: int = 1  # excitation periods in the demodulation window

    def __post_init__(self) -> None:
        if self.direction not in HELIX_DIRECTIONS:
            raise ValueError(f"direction must be one of {HELIX_DIRECTIONS}, got {self.direction!r}")
        for key in ("controller_step", "rotor_speed", "excitation_frequency", "amplitude"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"HelixCase.{key} must be finite and > 0, got {value!r}")
        if self.controller_step > 0.25 / self.blade_frequency:
            raise ValueError(
                f"HelixCase.controller_step = {self.controller_step} s is too long for the blade "
                f"pitch frequency {self.blade_frequency:.4g} Hz (need <= 1/4 period)"
            )
        if int(self.periods) != self.periods or self.periods < 1:
            raise ValueError(f"HelixCase.periods must be a positive integer, got {self.periods!r}")

    @property
    def blade_frequency(self) -> float:
        """Frequency of each blade's pitch swing [Hz]: f_r + f_e (CCW) or |f_r - f_e| (CW)."""
        f_r = self.rotor_speed / (2.0 * math.pi)
        sign = 1.0 if self.direction == "ccw" else -1.0
        return abs(f_r + sign * self.excitation_frequency)

    @property
    def yaw_sign(self) -> float:
        return 1.0 if self.direction == "ccw" else -1.0


@dataclass(frozen=True)
class TrackingError:
    """Realised versus intended tilt/yaw pitch at f_e."""

    tilt_amplitude_ratio: float  # realised / intended amplitude [-]
    yaw_amplitude_ratio: float
    tilt_phase_error_deg: float  # realised - intended phase [deg], negative = lag
    yaw_phase_error_deg: float
    relative_error: float  # |realised - intended| / |intended| of the (tilt, yaw) phasors [-]

    def report(self) -> str:
        return (
            f"tilt amplitude x{self.tilt_amplitude_ratio:.4f}, "
            f"phase {self.tilt_phase_error_deg:+.2f} "
            f"deg; yaw amplitude x{self.yaw_amplitude_ratio:.4f}, phase "
            f"{self.yaw_phase_error_deg:+.2f} deg; relative phasor error {self.relative_error:.2e}"
        )


@dataclass(frozen=True)
class HelixCompensation:
    """Result of :func:`compute_helix_compensation`."""

    azimuth_offset: float  # rad
    amplitude_gain: float  # -
    linear_azimuth_offset: float  # rad, the linear start point
    linear_amplitude_gain: float
    model_error_before: TrackingError  # casadi model, no compensation
    model_error_after: TrackingError  # casadi model, compensated
    case: HelixCase

    def toml_tables(self, actuator_source: str = "") -> dict[str, dict]:
        c = self.case
        return {
            HELIX_COMPENSATION: {
                "azimuth_offset": self.azimuth_offset,
                "amplitude_gain": self.amplitude_gain,
                FIT_TABLE: {
                    "direction": c.direction,
                    "controller_step": c.controller_step,
                    "rotor_speed": c.rotor_speed,
                    "excitation_frequency": c.excitation_frequency,
                    "amplitude": c.amplitude,
                    "actuator": actuator_source,
                    "linear_azimuth_offset": self.linear_azimuth_offset,
                    "linear_amplitude_gain": self.linear_amplitude_gain,
                    "relative_error_before": self.model_error_before.relative_error,
                    "relative_error_after": self.model_error_after.relative_error,
                    "method": "casadi single-shooting simulation of controller ZOH + actuator, "
                    "IPOPT on (azimuth_offset, amplitude_gain)",
                },
            }
        }


def linear_compensation(params: ActuatorParameters, case: HelixCase) -> tuple[float, float]:
    """(azimuth_offset [rad], amplitude_gain) from the linear frequency response (no limits)."""
    w = 2.0 * math.pi * case.blade_frequency
    wn = params.omega_n
    h_act = wn**2 / ((1j * w) ** 2 + 2.0 * params.damping_ratio * wn * 1j * w + wn**2)
    half = 0.5 * w * case.controller_step
    g = h_act * np.exp(-1j * w * params.dead_time) * (np.sin(half) / half) * np.exp(-1j * half)
    return float(-np.angle(g)), float(1.0 / abs(g))


def demodulation_matrix(t: np.ndarray, f_e: float) -> np.ndarray:
    """Least-squares projector P (3, n): P @ x = (a, b, c) of x ~ a cos + b sin + c at f_e."""
    w = 2.0 * math.pi * f_e
    basis = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    return np.linalg.pinv(basis)


def tracking_error(coefficients: np.ndarray, case: HelixCase) -> TrackingError:
    """Errors from demodulated (a_t, b_t, a_y, b_y) against the intended helix."""
    a_t, b_t, a_y, b_y = (float(v) for v in coefficients)
    amp = case.amplitude
    # a cos + b sin = R sin(w t + phase), R = |b + j a|, phase = arg(b + j a).
    tilt = complex(b_t, a_t)
    yaw = complex(b_y, a_y)
    tilt_ref = complex(amp, 0.0)  # A sin(w t)
    yaw_ref = complex(0.0, case.yaw_sign * amp)  # +-A cos(w t)
    diff = math.sqrt(abs(tilt - tilt_ref) ** 2 + abs(yaw - yaw_ref) ** 2)
    return TrackingError(
        tilt_amplitude_ratio=abs(tilt) / amp,
        yaw_amplitude_ratio=abs(yaw) / amp,
        tilt_phase_error_deg=math.degrees(np.angle(tilt / tilt_ref)),
        yaw_phase_error_deg=math.degrees(np.angle(yaw / yaw_ref)),
        relative_error=diff / (math.sqrt(2.0) * amp),
    )


class _HelixModel:
    """casadi simulation: (phi, g) -> demodulated (a_t, b_t, a_y, b_y)."""

    def __init__(self, params: ActuatorParameters, case: HelixCase) -> None:
        dt_c = case.controller_step
        m = max(1, math.ceil(dt_c / RECORDING_STEP - 1e-9))
        h = dt_c / m  # recording step
        window = case.periods / case.excitation_frequency
        n_steps = int(math.ceil((SETTLING_TIME + window) / dt_c))
        n_rec = n_steps * m
        t_ctrl = dt_c * np.arange(n_steps)
        t_rec = h * np.arange(1, n_rec + 1)  # state after each recording interval
        psi_ctrl = case.rotor_speed * t_ctrl
        psi_rec = case.rotor_speed * t_rec

        phi = ca.MX.sym("phi")
        gain = ca.MX.sym("gain")
        w_e = 2.0 * math.pi * case.excitation_frequency
        # Commands (3 blades x n_steps): the controller's view at t_n.
        blade_psi = blade_azimuths(psi_ctrl).T  # (3, n_steps)
        arg_e = ca.DM(np.tile(w_e * t_ctrl, (3, 1)))
        if case.direction == "ccw":
            cmd = gain * case.amplitude * ca.sin(ca.DM(blade_psi) + phi + arg_e)
        else:
            cmd = gain * case.amplitude * ca.sin(arg_e - ca.DM(blade_psi) - phi)
        cmd_deg = cmd * (180.0 / math.pi)
        # ZOH upsampling to the recording grid, then the dead time in recording intervals.
        rec_index = np.repeat(np.arange(n_steps), m)
        delay = params.dead_time / h
        d = int(math.floor(delay))
        alpha = delay - d
        k = np.arange(n_rec)
        prev_idx = rec_index[np.clip(k - d - 1, 0, None)]
        now_idx = rec_index[np.clip(k - d, 0, None)]
        before_prev = (k - d - 1) < 0  # command before the start: actuator at rest at 0
        before_now = (k - d) < 0
        select_prev = _selection(prev_idx, before_prev, n_steps)
        select_now = _selection(now_idx, before_now, n_steps)
        u_prev = ca.mtimes(cmd_deg, select_prev)  # (3, n_rec)
        u_now = ca.mtimes(cmd_deg, select_now)
        n_sub = substeps_per_sample(h, params.max_substep)
        interval = actuator_interval_function(h, n_sub)
        p = ca.DM(
            [
                params.natural_frequency,
                params.damping_ratio,
                alpha,
                math.degrees(params.max_rate),
                math.degrees(params.max_acceleration),
            ]
        )
        sim = interval.mapaccum(n_rec)
        theta = []
        for b in range(3):
            traj = sim(ca.DM([0.0, 0.0]), u_prev[b, :], u_now[b, :], ca.repmat(p, 1, n_rec))
            theta.append(traj[0, :])
        theta_deg = ca.vertcat(*theta)  # (3, n_rec)
        cos_b = np.cos(blade_azimuths(psi_rec).T)
        sin_b = np.sin(blade_azimuths(psi_rec).T)
        tilt = (2.0 / 3.0) * ca.sum1(theta_deg * ca.DM(cos_b))
        yaw = (2.0 / 3.0) * ca.sum1(theta_deg * ca.DM(sin_b))
        in_window = t_rec > t_rec[-1] - window
        proj = demodulation_matrix(t_rec[in_window], case.excitation_frequency)
        cols = np.flatnonzero(in_window)
        coef_t = ca.mtimes(ca.DM(proj), tilt[cols].T)
        coef_y = ca.mtimes(ca.DM(proj), yaw[cols].T)
        coefficients = ca.vertcat(coef_t[0], coef_t[1], coef_y[0], coef_y[1]) * (math.pi / 180.0)
        amp = case.amplitude
        ref = ca.DM([0.0, amp, case.yaw_sign * amp, 0.0])
        residuals = (coefficients - ref) / amp
        self.coefficients = ca.Function("helix_coefficients", [phi, gain], [coefficients])
        self.phi, self.gain, self.residuals = phi, gain, residuals


def _selection(index: np.ndarray, before: np.ndarray, n_steps: int) -> ca.DM:
    """Sparse (n_steps, n) 0/1 matrix picking command ``index[k]`` into column k (an empty
    column where ``before``): one entry per column, so memory grows with n, not n_steps n."""
    valid = ~before
    rows = [int(i) for i in index[valid]]
    cols = [int(k) for k in np.flatnonzero(valid)]
    return ca.DM(ca.Sparsity.triplet(n_steps, len(index), rows, cols), 1.0)


def compute_helix_compensation(params: ActuatorParameters, case: HelixCase) -> HelixCompensation:
    """Azimuth offset and amplitude gain that make the realised tilt/yaw match the intent."""
    phi0, g0 = linear_compensation(params, case)
    model = _HelixModel(params, case)
    # Gauss-Newton Hessian: the residuals (4 demodulated coefficients) vanish at the
    # optimum, so J^T J is the exact Hessian there (quadratic convergence), and it costs two
    # forward sweeps through the simulation instead of the exact Hessian's second-order
    # sweeps (10 s -> 1 s for a 100 s helix).
    solver, _, _ = gauss_newton_solver(
        "helix_compensation", ca.vertcat(model.phi, model.gain), ca.MX.sym("none", 0),
        model.residuals, ipopt_options(MAX_ITER, tol=1e-12),
    )
    sol = solver(
        x0=[phi0, float(np.clip(g0, *GAIN_BOUNDS))],
        lbx=[-math.pi, GAIN_BOUNDS[0]],
        ubx=[math.pi, GAIN_BOUNDS[1]],
    )
    require_converged(
        solver.stats(),
        f"helix compensation ({case.direction}, controller step {case.controller_step:g} s, "
        f"A = {math.degrees(case.amplitude):g} deg)",
        hint="no compensation is returned from an unconverged solve",
    )
    phi, gain = (float(v) for v in np.asarray(sol["x"]).ravel())
    before = tracking_error(np.asarray(model.coefficients(0.0, 1.0)).ravel(), case)
    after = tracking_error(np.asarray(model.coefficients(phi, gain)).ravel(), case)
    return HelixCompensation(
        azimuth_offset=phi,
        amplitude_gain=gain,
        linear_azimuth_offset=phi0,
        linear_amplitude_gain=g0,
        model_error_before=before,
        model_error_after=after,
        case=case,
    )
