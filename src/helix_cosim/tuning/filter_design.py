"""Design the controller's second-order low-pass filters by optimisation (casadi + IPOPT).

Filter (as in ``helix_cosim.control.filters.LowPassSecondOrder``)::

    H(s) = w_c^2 / (s^2 + 2 zeta w_c s + w_c^2),   w_c = 2 pi f_c

Problem (one per filter; variables f_c [Hz] (as log f_c), zeta [-])::

    minimise    smooth max over f in the ripple bands of 20 log10 |H(j 2 pi f)|   [dB]
                (3P and 6P bands, each n f_r (1 -+ spread), the rotor speed varies;
                log-sum-exp with SOFTMAX_SHARPNESS)
    subject to  phase lag of H at f_e <= max_phase_lag       (helix signal must not lag)
                20 log10 |H(j 2 pi f_e)| >= -max_gain_loss   (nor be attenuated)
                20 log10 |H(j w)| <= max_peak_gain  on a grid f/f_c = 0.05..1.0 (no resonant
                                               amplification of disturbances / overshoot)
                zeta_min <= zeta <= zeta_max   (poles -zeta w_c +- w_c sqrt(zeta^2 - 1) in the
                                               left half-plane with a margin)
                f_min <= f_c <= f_max          (f_max below Nyquist of the controller step)

Minimising the (smooth) worst band gain, not a weighted sum, makes the result independent
of arbitrary weights; the lowest-frequency end of the 3P band usually sets it. The problem is
small but not convex (IPOPT can end on the damping upper bound from a poor start), so it is
solved from three starts on the phase-lag bound (zeta = 0.707, 0.55, 1.2) and the best
solution is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from helix_cosim.contracts import MOMENT_FILTER, SPEED_FILTER
from helix_cosim.control.strategies import (
    DEFAULT_REFERENCE_WIND_SPEED,
    DEFAULT_ROTOR_DIAMETER,
    DEFAULT_STROUHAL,
    excitation_frequency,
)
from helix_cosim.tuning.nlp import ConvergenceError, converged, ipopt_options, status_of

# Rotor frequency at 9 m/s, 7.22 rpm (HAWCStab2 column of data/dtu10mw/operating_curve.csv):
# 0.1203 Hz.
DEFAULT_ROTOR_FREQUENCY = 7.22 / 60.0  # Hz
# f_e of the study's helix: St 0.25, 9 m/s, D 178.3 m (docs/method.md), 0.0126 Hz.
DEFAULT_EXCITATION_FREQUENCY = excitation_frequency(
    DEFAULT_STROUHAL, DEFAULT_REFERENCE_WIND_SPEED, DEFAULT_ROTOR_DIAMETER
)
# Relative spread of the rotor speed around the design point covered by the ripple bands
# (the rotor speeds up and slows down with the wind; +-10 % is about +-0.7 rpm at 9 m/s).
DEFAULT_ROTOR_SPEED_SPREAD = 0.10
# Resonance allowed at most this much above 0 dB: 1 dB is zeta >= 0.56 for this filter,
# about 12 % step overshoot.
DEFAULT_MAX_PEAK_GAIN_DB = 1.0
DEFAULT_MAX_GAIN_LOSS_DB = 0.5  # at f_e
DEFAULT_MAX_PHASE_LAG_DEG = 15.0  # at f_e
DAMPING_BOUNDS = (0.2, 2.0)
BAND_POINTS = 9  # frequency points per ripple band
PEAK_GRID_POINTS = 200
SOFTMAX_SHARPNESS = 5.0  # 1/dB: the smooth max exceeds the max by at most ln(n)/5 dB
# Iteration bound of one IPOPT start (converged starts take 11-48; no time limit, the result
# never depends on the machine's speed).
MAX_ITER = 500


@dataclass(frozen=True)
class FilterDesignSpec:
    """What the filter must do (frequencies [Hz], gains [dB], phase [deg])."""

    name: str
    excitation_frequency: float = DEFAULT_EXCITATION_FREQUENCY
    rotor_frequency: float = DEFAULT_ROTOR_FREQUENCY
    harmonics: tuple[int, ...] = (3, 6)
    rotor_speed_spread: float = DEFAULT_ROTOR_SPEED_SPREAD
    max_phase_lag_deg: float = DEFAULT_MAX_PHASE_LAG_DEG
    max_gain_loss_db: float = DEFAULT_MAX_GAIN_LOSS_DB
    max_peak_gain_db: float = DEFAULT_MAX_PEAK_GAIN_DB
    controller_step: float = 0.1  # s, sets the highest admissible corner (Nyquist / 4)

    def __post_init__(self) -> None:
        for key in ("excitation_frequency", "rotor_frequency", "controller_step"):
            if not getattr(self, key) > 0.0:
                raise ValueError(f"FilterDesignSpec.{key} must be > 0, got {getattr(self, key)}")
        if not 0.0 < self.max_phase_lag_deg < 90.0:
            raise ValueError(
                "FilterDesignSpec.max_phase_lag_deg must be in (0, 90), "
                f"got {self.max_phase_lag_deg}"
            )
        if not 0.0 <= self.rotor_speed_spread < 0.5:
            raise ValueError(
                "FilterDesignSpec.rotor_speed_spread must be in [0, 0.5), "
                f"got {self.rotor_speed_spread}"
            )
        if not self.harmonics or min(self.harmonics) < 1:
            raise ValueError(
                f"FilterDesignSpec.harmonics must be positive integers, got {self.harmonics}"
            )
        if self.max_gain_loss_db <= 0.0 or self.max_peak_gain_db < 0.0:
            raise ValueError(
                "FilterDesignSpec: max_gain_loss_db must be > 0, max_peak_gain_db >= 0"
            )
        if self.excitation_frequency >= (
            1.0 - self.rotor_speed_spread
        ) * self.rotor_frequency * min(self.harmonics):
            raise ValueError(
                "FilterDesignSpec: excitation_frequency must lie below the ripple bands"
            )

    def ripple_frequencies(self) -> np.ndarray:
        """Frequencies [Hz] where the gain is minimised (all ripple bands)."""
        s = self.rotor_speed_spread
        bands = [
            np.linspace(
                (1.0 - s) * n * self.rotor_frequency,
                (1.0 + s) * n * self.rotor_frequency,
                BAND_POINTS,
            )
            for n in self.harmonics
        ]
        return np.concatenate(bands)

    @property
    def max_corner_frequency(self) -> float:
        """Highest admissible corner [Hz]: a quarter of the controller's Nyquist frequency."""
        return 0.25 * 0.5 / self.controller_step


@dataclass(frozen=True)
class FilterDesign:
    """Designed filter and its figures (continuous-time prototype)."""

    spec: FilterDesignSpec
    frequency: float  # Hz, corner f_c
    damping: float  # -
    worst_ripple_gain_db: float
    phase_lag_deg: float  # at f_e
    gain_at_excitation_db: float
    peak_gain_db: float
    active_constraints: tuple[str, ...]

    def report(self) -> str:
        s = self.spec
        return (
            f"[{s.name}] f_c = {self.frequency:.5g} Hz, zeta = {self.damping:.4g}: worst gain in "
            f"the {'/'.join(f'{n}P' for n in s.harmonics)} bands "
            f"{self.worst_ripple_gain_db:.2f} dB, "
            f"phase lag at f_e = {s.excitation_frequency:.4g} Hz {self.phase_lag_deg:.2f} deg "
            f"(bound {s.max_phase_lag_deg:g}), gain there {self.gain_at_excitation_db:.3f} dB, "
            f"peak {self.peak_gain_db:.2f} dB (bound {s.max_peak_gain_db:g}); active: "
            f"{', '.join(self.active_constraints) or 'none'}"
        )


def low_pass_response(frequency: float, damping: float, f: np.ndarray) -> np.ndarray:
    """Complex H(j 2 pi f) of the second-order low-pass (numpy, for reports and checks)."""
    wc = 2.0 * math.pi * frequency
    s = 2j * math.pi * np.asarray(f, dtype=float)
    return wc**2 / (s**2 + 2.0 * damping * wc * s + wc**2)


def _gain_db(fc: ca.MX, zeta: ca.MX, f: float | ca.DM) -> ca.MX:
    """20 log10 |H(j 2 pi f)| as a casadi expression (elementwise for a vector of f)."""
    r = f / fc
    return -10.0 * ca.log10((1.0 - r**2) ** 2 + (2.0 * zeta * r) ** 2)


def corner_for_phase_lag(spec: FilterDesignSpec, damping: float = 1.0 / math.sqrt(2.0)) -> float:
    """Corner [Hz] of the filter with ``damping`` whose lag at f_e equals the bound
    (default: the Butterworth, zeta = 1/sqrt 2, the textbook reference)."""
    t = math.tan(math.radians(spec.max_phase_lag_deg))
    # tan(phi) = 2 zeta r / (1 - r^2)  ->  t r^2 + 2 zeta r - t = 0
    r = (-2.0 * damping + math.sqrt(4.0 * damping**2 + 4.0 * t**2)) / (2.0 * t)
    return spec.excitation_frequency / r


def describe_problem(spec: FilterDesignSpec) -> str:
    """The optimisation problem in words and numbers (printed by the CLI)."""
    bands = ", ".join(
        f"{n}P: {(1 - spec.rotor_speed_spread) * n * spec.rotor_frequency:.4g}-"
        f"{(1 + spec.rotor_speed_spread) * n * spec.rotor_frequency:.4g} Hz"
        for n in spec.harmonics
    )
    return "\n".join(
        [
            f"[{spec.name}] minimise the worst gain [dB] in the ripple bands over f_c [Hz], zeta",
            f"  (smooth max of 20 log10|H(j2pi f)|, {BAND_POINTS} points per band: {bands})",
            f"       phase lag at f_e = {spec.excitation_frequency:.4g} Hz <= "
            f"{spec.max_phase_lag_deg:g} deg",
            f"       gain at f_e >= -{spec.max_gain_loss_db:g} dB",
            f"       peak gain <= {spec.max_peak_gain_db:g} dB ({PEAK_GRID_POINTS} points, "
            "f / f_c = 0.05..1.0)",
            f"       {DAMPING_BOUNDS[0]} <= zeta <= {DAMPING_BOUNDS[1]} (poles in the LHP), "
            f"f_c <= {spec.max_corner_frequency:.4g} Hz",
        ]
    )


def design_low_pass(spec: FilterDesignSpec) -> FilterDesign:
    """Solve the design problem of the module docstring for ``spec``.

    The best of the converged starts wins; starts that do not converge are not used.

    Raises:
        ValueError: IPOPT found the constraints infeasible from every start.
        ConvergenceError: no start converged (statuses of all starts named).
    """
    ripple = spec.ripple_frequencies()
    fe = spec.excitation_frequency
    best: tuple[float, float, float] | None = None
    statuses: list[tuple[str, int]] = []
    # Starts on the phase-lag bound at three dampings (the problem is small but not convex).
    for zeta0 in (1.0 / math.sqrt(2.0), 0.55, 1.2):
        fc0 = min(corner_for_phase_lag(spec, zeta0), spec.max_corner_frequency)
        opti = ca.Opti()
        log_fc = opti.variable()  # log of f_c: scale-free and keeps f_c > 0
        zeta = opti.variable()
        fc = ca.exp(log_fc)
        gains = _gain_db(fc, zeta, ca.DM(ripple))  # one vector expression: fast to build
        # Phase lag <= phi_max as a polynomial inequality (valid because f_c > f_e, lag < 90
        # deg): tan(lag) = 2 zeta r / (1 - r^2) <= tan(phi_max), r = f_e / f_c. The atan2
        # form sent IPOPT's first steps far away to a poor local minimum.
        ratio = fe / fc
        tan_max = math.tan(math.radians(spec.max_phase_lag_deg))
        opti.subject_to(2.0 * zeta * ratio <= tan_max * (1.0 - ratio**2))
        opti.subject_to(_gain_db(fc, zeta, fe) >= -spec.max_gain_loss_db)
        # Peak-gain grid in r = f / f_c (the peak lies at r = sqrt(1 - 2 zeta^2) < 1).
        peak_grid = ca.DM(np.linspace(0.05, 1.0, PEAK_GRID_POINTS))
        opti.subject_to(_gain_db(1.0, zeta, peak_grid) <= spec.max_peak_gain_db)
        opti.subject_to(opti.bounded(DAMPING_BOUNDS[0], zeta, DAMPING_BOUNDS[1]))
        opti.subject_to(log_fc <= math.log(spec.max_corner_frequency))
        opti.subject_to(log_fc >= math.log(1.01 * fe))
        # Smooth maximum (log-sum-exp, sharpness SOFTMAX_SHARPNESS per dB) of the band gains.
        # An epigraph variable (minimise r s.t. gain <= r) has a zero objective Hessian, and
        # IPOPT's first Newton steps then jump far away onto a flat ridge of overdamped filters.
        k = SOFTMAX_SHARPNESS
        g_max = ca.mmax(gains)
        opti.minimize(g_max + ca.log(ca.sum1(ca.exp(k * (gains - g_max)))) / k)
        opti.set_initial(log_fc, math.log(fc0))
        opti.set_initial(zeta, zeta0)
        # A small initial barrier parameter: the start lies on the phase bound, and with the
        # default (0.1) the first barrier steps push far into the interior, past the ridge
        # into the basin of the overdamped local minimum (zeta at its upper bound).
        options = ipopt_options(MAX_ITER, tol=1e-10, mu_init=1e-4)
        opti.solver("ipopt", {"print_time": False}, options)
        try:
            sol = opti.solve()
        except RuntimeError:  # not converged: Opti raises; the status is in opti.stats()
            statuses.append(status_of(opti.stats()))
            continue
        stats = sol.stats()
        statuses.append(status_of(stats))
        if not converged(stats):
            continue
        fc_sol, zeta_sol = float(math.exp(sol.value(log_fc))), float(sol.value(zeta))
        worst = evaluate_design(spec, fc_sol, zeta_sol).worst_ripple_gain_db
        candidate = (worst, fc_sol, zeta_sol)
        if best is None or candidate[0] < best[0]:
            best = candidate
    if best is None:
        described = ", ".join(f"{status} after {iterations} iterations"
                              for status, iterations in statuses)
        if all(status == "Infeasible_Problem_Detected" for status, _ in statuses):
            raise ValueError(f"[{spec.name}] filter design is infeasible for these bounds "
                             f"({described}): {spec}")
        raise ConvergenceError(f"[{spec.name}] filter design, {len(statuses)} starts",
                               "no start converged", sum(i for _, i in statuses),
                               hint=described)
    _, frequency, damping = best
    return evaluate_design(spec, frequency, damping)


def evaluate_design(spec: FilterDesignSpec, frequency: float, damping: float) -> FilterDesign:
    """Figures of a given (f_c, zeta) against ``spec`` (numpy; also used for references)."""
    fe = spec.excitation_frequency
    h_ripple = low_pass_response(frequency, damping, spec.ripple_frequencies())
    h_e = low_pass_response(frequency, damping, np.array([fe]))[0]
    grid = np.geomspace(1e-3 * frequency, 10.0 * frequency, 2000)
    peak = float(np.max(20.0 * np.log10(np.abs(low_pass_response(frequency, damping, grid)))))
    lag = float(-np.degrees(np.angle(h_e)))
    gain_e = float(20.0 * np.log10(abs(h_e)))
    tol = 1e-3
    active = []
    if lag > spec.max_phase_lag_deg - tol:
        active.append("phase lag at f_e")
    if gain_e < -spec.max_gain_loss_db + tol:
        active.append("gain at f_e")
    if peak > spec.max_peak_gain_db - tol:
        active.append("peak gain")
    if damping < DAMPING_BOUNDS[0] + tol or damping > DAMPING_BOUNDS[1] - tol:
        active.append("damping bound")
    if frequency > spec.max_corner_frequency * (1.0 - tol):
        active.append("corner below Nyquist/4")
    return FilterDesign(
        spec=spec,
        frequency=frequency,
        damping=damping,
        worst_ripple_gain_db=float(np.max(20.0 * np.log10(np.abs(h_ripple)))),
        phase_lag_deg=lag,
        gain_at_excitation_db=gain_e,
        peak_gain_db=peak,
        active_constraints=tuple(active),
    )


def filter_toml_tables(moment: FilterDesign, speed: FilterDesign) -> dict[str, dict]:
    """``[moment_filter]`` / ``[speed_filter]`` tables (keys map to ControllerConfig's
    ``moment_filter_frequency`` etc.) with a ``design`` sub-table of figures."""

    def table(d: FilterDesign) -> dict:
        return {
            "frequency": d.frequency,
            "damping": d.damping,
            "design": {
                "worst_ripple_gain_db": d.worst_ripple_gain_db,
                "phase_lag_deg_at_excitation": d.phase_lag_deg,
                "max_phase_lag_deg": d.spec.max_phase_lag_deg,
                "excitation_frequency": d.spec.excitation_frequency,
                "rotor_frequency": d.spec.rotor_frequency,
                "harmonics": list(d.spec.harmonics),
                "peak_gain_db": d.peak_gain_db,
                "active_constraints": list(d.active_constraints),
            },
        }

    return {MOMENT_FILTER: table(moment), SPEED_FILTER: table(speed)}
