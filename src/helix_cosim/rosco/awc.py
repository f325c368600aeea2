"""ROSCO's active wake control (AWC) entries for our modes (baseline, helix CCW / CW).

ROSCO's open-loop "complex number" AWC (``AWC_Mode = 1``, ``Controllers.f90``
``ActiveWakeControl``) adds to blade b (psi_b = psi + (b - 1) 2 pi / 3)

    theta_b += A cos(omega_e t - n (psi_b + c)),   A = AWC_amp, omega_e = 2 pi AWC_freq,
                                                   n = AWC_n, c = AWC_clockangle.

With n = -1 this is A cos(omega_e t + psi_b + c): blade pitch at f_r + f_e, our counter-
clockwise helix theta_b = A sin(psi_b + omega_e t) for c = -90 deg; with n = +1 it is
A cos(omega_e t - psi_b - c), our clockwise helix A sin(omega_e t - psi_b) for c = +90 deg
(docs/control.md). The excitation phase c is a parameter of the FMU (ROSCO's default 0; any
angle, written to the file in [0, 360) deg as ROSCO requires).

Modes 3 and 4 are ROSCO's closed-loop proportional-resonant (PR) AWC (``AWC_Mode = 4``,
``Controllers.f90`` ``ActiveWakeControl``, ROSCO 2.10): the blade-root out-of-plane moments
M_b (``avrSWAP`` 30-32) go through ROSCO's Coleman transform (``Functions.f90``
``ColemanTransform``, harmonic 1: M_tilt = 2/3 sum_b cos(psi_b) M_b, M_yaw = 2/3 sum_b
sin(psi_b) M_b, the same as our ``mbc_forward``), and for k = tilt (mode 1), yaw (mode 2)

    e_k = AWC_amp_k sin(omega_e t + AWC_clockangle_k) + M_k,
    theta_k = C(s) e_k,   C(s) = Kp + Kr s / (s^2 + omega_e^2)    (``ResController``, Tustin),

saturated to [PC_MinPit, PC_MaxPit] and returned to the blades by the inverse Coleman
transform. The resonant term has infinite gain at omega_e, so in steady state
M_k = -AWC_amp_k sin(omega_e t + clock_k) = AWC_amp_k sin(omega_e t + clock_k + pi).
For our reference tilt = M_a sin(omega_e t + phi), yaw = M_a sin(omega_e t + phi + sigma pi/2)
(the moment pattern of our helix of direction sigma = +1 CCW, -1 CW; phi = pi: the moment of
a lag-free open-loop helix, ``helix_cosim.control.helix_closed_loop``) the entries are
AWC_amp = [M_a, M_a], clock_tilt = phi - pi, clock_yaw = clock_tilt + sigma 90 deg.
Gains: :mod:`helix_cosim.rosco.awc_gains`.
"""

from __future__ import annotations

import math

#: FMU parameter ``mode`` -> (name, ROSCO azimuthal mode number n; None: no AWC); -1 keeps
#: the AWC entries of the DISCON.IN as they are (e.g. a user's closed-loop AWC tuning)
MODES: dict[int, tuple[str, int | None]] = {-1: ("as_in_file", None), 0: ("baseline", None),
                                            1: ("helix_ccw", -1), 2: ("helix_cw", 1),
                                            3: ("helix_ccw_closed_loop", -1),
                                            4: ("helix_cw_closed_loop", 1)}
#: modes with ROSCO's closed-loop PR AWC (AWC_Mode 4)
CLOSED_LOOP_MODES = (3, 4)


def mode_name(mode: float) -> str:
    """The name of FMU mode ``mode``; ValueError listing the allowed values otherwise."""
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: allowed " + ", ".join(
            f"{k} ({name})" for k, (name, _) in MODES.items()))
    return MODES[int(mode)][0]


def awc_entries(mode: float, amplitude: float, frequency: float,
                phase: float) -> dict[str, float | int | list[float]]:
    """DISCON.IN entries for ``mode`` (-1, 0, 1, 2), blade amplitude [rad], excitation
    frequency f_e [Hz] and phase c [rad] (closed-loop modes: :func:`closed_loop_entries`)."""
    mode_name(mode)
    if mode in CLOSED_LOOP_MODES:
        raise ValueError(f"mode {mode!r} is closed-loop: use closed_loop_entries")
    n = MODES[int(mode)][1]
    if mode == -1:
        return {}
    if n is None:
        return {"AWC_Mode": 0}
    for name, value in (("amplitude", amplitude), ("frequency", frequency)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if not math.isfinite(phase):
        raise ValueError(f"excitation_phase must be finite, got {phase!r}")
    clock = math.degrees(phase) % 360.0  # ROSCO wants [0, 360)
    return {"AWC_Mode": 1, "AWC_NumModes": 1, "AWC_n": [n], "AWC_freq": [frequency],
            "AWC_amp": [math.degrees(amplitude)], "AWC_clockangle": [clock]}


def closed_loop_entries(mode: float, moment_amplitude: float, moment_phase: float,
                        frequency: float, kp: float,
                        kr: float) -> dict[str, float | int | list[float]]:
    """DISCON.IN entries of closed-loop mode 3 (CCW) or 4 (CW): reference MBC tilt/yaw moment
    amplitude M_a [N m] and tilt phase phi [rad] at f_e [Hz], ROSCO's PR gains Kp [rad/(N m)]
    and Kr [rad/(N m s)] (module docstring)."""
    mode_name(mode)
    if mode not in CLOSED_LOOP_MODES:
        raise ValueError(f"mode {mode!r} is not a closed-loop mode {CLOSED_LOOP_MODES}")
    for name, value in (("moment_amplitude", moment_amplitude), ("frequency", frequency),
                        ("kp", kp), ("kr", kr)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if not math.isfinite(moment_phase):
        raise ValueError(f"moment_phase must be finite, got {moment_phase!r}")
    sigma = -MODES[int(mode)][1]  # +1 CCW, -1 CW (ROSCO's n = -sigma)
    tilt = math.degrees(moment_phase - math.pi) % 360.0
    yaw = (tilt + sigma * 90.0) % 360.0
    return {"AWC_Mode": 4, "AWC_NumModes": 2, "AWC_n": [-sigma, -sigma],  # unused by mode 4
            "AWC_harmonic": [1, 1], "AWC_freq": [frequency, frequency],
            "AWC_amp": [moment_amplitude] * 2, "AWC_clockangle": [tilt, yaw],
            "AWC_phaseoffset": 0.0, "AWC_CntrGains": [kp, kr]}
