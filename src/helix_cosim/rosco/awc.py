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
"""

from __future__ import annotations

import math

#: FMU parameter ``mode`` -> (name, ROSCO azimuthal mode number n; None: no AWC); -1 keeps
#: the AWC entries of the DISCON.IN as they are (e.g. a user's closed-loop AWC tuning)
MODES: dict[int, tuple[str, int | None]] = {-1: ("as_in_file", None), 0: ("baseline", None),
                                            1: ("helix_ccw", -1), 2: ("helix_cw", 1)}


def mode_name(mode: float) -> str:
    """The name of FMU mode ``mode``; ValueError listing the allowed values otherwise."""
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: allowed " + ", ".join(
            f"{k} ({name})" for k, (name, _) in MODES.items()))
    return MODES[int(mode)][0]


def awc_entries(mode: float, amplitude: float, frequency: float,
                phase: float) -> dict[str, float | int | list[float]]:
    """DISCON.IN entries for ``mode`` (-1, 0, 1, 2), blade amplitude [rad], excitation
    frequency f_e [Hz] and phase c [rad]."""
    mode_name(mode)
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
