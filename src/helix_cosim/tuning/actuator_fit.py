"""Identify the pitch-actuator parameters from a commanded/measured record (casadi + IPOPT).

Model: the project's actuator (:mod:`helix_cosim.turbine.actuator`: second order, dead time
``tau``, rate and acceleration limits, semi-implicit Euler sub-steps), written in casadi by
:mod:`actuator_casadi`. Output error, single shooting from a fitted initial state::

    minimise    (1/N) sum_k (theta_k(w) - y_k)^2                              [deg^2]
    over        w = (f_n, zeta, alpha, [max_rate, max_acceleration], theta_0, theta_dot_0)
    where       theta_k: the model driven by the record's ZOH command delayed by
                tau = (d + alpha) dt (integer part d, fraction alpha in [0, 1])

The result never depends on the clock: every IPOPT solve is bounded by its iteration count
only, and a solve that does not converge is not used; when no start converges the fit raises
:class:`~helix_cosim.tuning.nlp.ConvergenceError` (record, stage and IPOPT's status named).
IPOPT is deterministic, so a loaded machine gives the same numbers, only later.

Why the fit converges to the global optimum rather than to whatever IPOPT starts near:

1. *Global screen over the dead time* (numpy, no optimiser). The cost is not convex in the
   dead time (its integer part is not even differentiable) and, for a fixed dead time, has
   poor local minima in (f_n, zeta) (a fast, overdamped servo imitates a longer delay).
   Without limits the model is linear, and a delay of d samples shifts its response by d
   samples, so one simulation per (f_n, zeta, alpha) gives the cost at *every* integer
   delay. The screen evaluates a coarse grid (``SCREEN_*``: 16 frequencies, 5 dampings, 2
   fractions), then a fine grid around its best point, at all delays 0..max_dead_time: a
   few hundred thousand costs in about 0.1 s.
2. *Multi-start refinement* (IPOPT). The ``STARTS`` best delays of the screen (each with its
   best grid f_n, zeta, alpha) start a linear-model fit; then the neighbours of the best
   delay are refined until it beats both (its alpha may end on a bound with the optimum
   across). The best converged solution wins. The Hessian is Gauss-Newton (J^T J, see
   :func:`nlp.gauss_newton_solver`): an order of magnitude cheaper per iteration than the
   exact one through a long simulation, and positive semi-definite, so no start stalls in
   IPOPT's regularisation.
3. *Limits, only where the record reaches them.* If the linear fit asks for more rate
   (acceleration) than the record ever shows (x ``SATURATION_TEST_FACTOR``, like-for-like
   smoothed derivatives), the actuator saturated. The linear fit's delay is then biased, so
   the full model (smooth limits, corner 1 % of the limit) is screened around the linear
   solution over all delays as in step 1 and refined from the best of that screen, with
   the same neighbour rule; only the flagged limits are free, started just above the
   record's peaks (a slack limit has no gradient, IPOPT cannot find a saturation from one).

A limit counts as *identified* only when the record reaches it (fitted value below
``LIMIT_REACHED_FACTOR`` x the record's peak); otherwise the data only say that it does not
bind, and the prior (``ActuatorParameters`` default or the caller's) is written where it
does not bind either, else a non-binding value (``NON_BINDING_MARGIN`` x the model's peak).

Identifiability: standard errors from the Gauss-Newton covariance of the converged solution,
cov = s^2 (J^T J)^-1 over all free variables (initial state included), s^2 = RSS / (N - n_w).
When f_n, zeta or the dead time is not determined to ``MAX_RELATIVE_STANDARD_ERROR`` (dead
time: that fraction of it or ``MAX_DEAD_TIME_STANDARD_ERROR_SAMPLES`` of a sample, the larger),
or ends on a bound, the record does not excite it and the fit raises :class:`ExcitationError`
instead of returning a confident number. The errors assume white residuals; with model error
the residuals are correlated and these errors are optimistic.

Discretisation: the fitted parameters are those of the *project's* model (what the turbine
FMU simulates). For a continuous-time servo, that model (5 ms semi-implicit Euler sub-steps)
reproduces the response exactly with f_n and zeta about 0.9 % lower and the dead time about
1.8 ms longer (measured, docs/tuning.md); the fit finds those values.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time as timer
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.signal import lfilter, savgol_filter

from helix_cosim.contracts import FIT_TABLE, PITCH_ACTUATOR
from helix_cosim.tuning.actuator_casadi import (
    actuator_interval_function,
    actuator_linear_maps,
    substeps_per_sample,
)
from helix_cosim.tuning.actuator_record import ActuatorRecord, validate_record
from helix_cosim.tuning.nlp import (
    ConvergenceError,
    converged,
    gauss_newton_solver,
    ipopt_options,
    status_of,
)
from helix_cosim.turbine.actuator import ActuatorParameters, simulate_actuator

# The linear model's peak rate (acceleration) above this factor x the record's peak flags a
# saturated record.
SATURATION_TEST_FACTOR = 1.1
# A limit is identified when the fitted limit < this factor x the peak seen in the data.
LIMIT_REACHED_FACTOR = 1.1
# A limit the record never reaches is written at least this factor x the fitted model's own
# peak demand, so that it does not bind when the model is simulated with hard limits.
NON_BINDING_MARGIN = 1.5
# Savitzky-Golay window [s] for the peak rate/acceleration estimates of the record.
DERIVATIVE_WINDOW = 0.15
# Bounds of the decision variables (physical plausibility, keep IPOPT away from nonsense).
NATURAL_FREQUENCY_BOUNDS = (0.05, 20.0)  # Hz; the upper one also <= 0.25 / dt (Nyquist / 2)
DAMPING_BOUNDS = (0.05, 3.0)
LIMIT_BOUNDS_FACTOR = (0.5, 20.0)  # x peak seen in the data
# Screening grid of the linear model (all integer delays are evaluated at each point).
SCREEN_FREQUENCY_RANGE = (0.1, 20.0)  # Hz, log-spaced, capped like the bound above
SCREEN_FREQUENCIES = 16
SCREEN_DAMPINGS = (0.25, 0.5, 0.8, 1.3, 2.0)
SCREEN_ALPHAS = (0.0, 0.5)
# Integer delays refined by IPOPT (the best of the screen), before neighbours of a bound.
STARTS = 3
# Intervals per casadi call in the simulations (see _trajectory).
BLOCK = 32
# Iteration bounds of one IPOPT solve (linear model; full model with limits). Converged
# solves take 8-30; the bound only stops a start that would not converge.
LINEAR_MAX_ITER = 100
LIMITS_MAX_ITER = 150
IPOPT_TOLERANCE = 1e-6  # relative: the objective is scaled to about 1 (see _Problem)
IPOPT_ACCEPTABLE_TOLERANCE = 1e-4
# Identifiability: largest standard error accepted for f_n and zeta (relative) and for the
# dead time (relative, or in samples, the larger).
MAX_RELATIVE_STANDARD_ERROR = 0.01
MAX_DEAD_TIME_STANDARD_ERROR_SAMPLES = 0.1
# A parameter closer than this (relative to its range) to a bound counts as on the bound.
ON_BOUND = 1e-3
# Indices of p in the full model.
_FN, _ZETA, _ALPHA, _RATE, _ACC = range(5)
_NAMES = ("natural_frequency", "damping_ratio", "dead_time", "max_rate", "max_acceleration")
_DYNAMICS = ("natural_frequency", "damping_ratio", "dead_time")


class ExcitationError(ValueError):
    """The record does not determine an actuator parameter: no confident number exists.

    Attributes:
        source: the record.
        parameters: names of the parameters that are not determined.
        relative_errors: their relative standard errors (inf: not determined at all).
    """

    def __init__(self, source: str, parameters: tuple[str, ...],
                 relative_errors: dict[str, float], detail: str) -> None:
        self.source = source
        self.parameters = parameters
        self.relative_errors = relative_errors
        super().__init__(
            f"{source}: the record does not excite the actuator dynamics enough to identify "
            f"{', '.join(parameters)} ({detail}); record steps or a multisine that reach the "
            "actuator's bandwidth (see docs/tuning.md)"
        )


@dataclass(frozen=True)
class ActuatorFit:
    """Result of :func:`fit_actuator` (SI units unless the name says otherwise).

    Attributes:
        parameters: the identified model (ActuatorParameters; stops and max_substep from the
            prior).
        identified: names of the parameters estimated from the data.
        fixed: limits the record never reaches (not identified; prior or non-binding value).
        standard_errors: Gauss-Newton standard error per identified parameter (SI units).
        rms_residual: RMS of measured - simulated pitch [rad], simulated with the real model
            (``simulate_actuator``, hard limits).
        simulated: that simulation [rad], one value per sample.
        peak_rate, peak_acceleration: peaks seen in the record [rad/s, rad/s^2].
        delay_search: (dead time [s], cost [deg^2]) of every converged IPOPT solve.
        solves, iterations: IPOPT solves started and their iterations in total.
        saturated: the limits the record reaches ("max_rate", "max_acceleration").
        solve_time: wall time of the fit [s]; reported only, nothing depends on it.
        source: record name; n_samples, sample_time [s]: the data used.
    """

    parameters: ActuatorParameters
    identified: tuple[str, ...]
    fixed: tuple[str, ...]
    standard_errors: dict[str, float]
    rms_residual: float
    simulated: np.ndarray = field(repr=False)
    peak_rate: float
    peak_acceleration: float
    delay_search: tuple[tuple[float, float], ...]
    solves: int
    iterations: int
    saturated: tuple[str, ...]
    solve_time: float
    source: str
    n_samples: int
    sample_time: float

    def report(self) -> str:
        """Short human-readable summary."""
        p = self.parameters
        se = self.standard_errors

        def line(name: str, value: float, unit: str, scale: float = 1.0) -> str:
            err = f" +- {se[name] * scale:.3g}" if name in se else ""
            tag = "fitted" if name in self.identified else "not identified: limit not reached"
            return f"  {name:18s} = {value * scale:.5g}{err} {unit}  [{tag}]"

        deg = 180.0 / math.pi
        return "\n".join(
            [
                f"pitch actuator fit on {self.source}: {self.n_samples} samples, "
                f"dt = {self.sample_time:.4g} s, {self.solves} IPOPT solves "
                f"({len(self.delay_search)} converged, {self.iterations} iterations), "
                f"{self.solve_time:.2f} s",
                line("natural_frequency", p.natural_frequency, "Hz"),
                line("damping_ratio", p.damping_ratio, "-"),
                line("dead_time", p.dead_time, "s"),
                line("max_rate", p.max_rate, "deg/s", deg),
                line("max_acceleration", p.max_acceleration, "deg/s^2", deg),
                f"  peaks in the record: rate {self.peak_rate * deg:.3g} deg/s, acceleration "
                f"{self.peak_acceleration * deg:.3g} deg/s^2",
                f"  RMS residual (real model, hard limits): {self.rms_residual * deg:.4g} deg",
            ]
        )

    def toml_tables(self) -> dict[str, dict]:
        """``{"pitch_actuator": {...}}`` with a ``fit`` sub-table, as written to TOML."""
        p = self.parameters
        values = {name: getattr(p, name) for name in _NAMES}
        fit = {
            "source": self.source,
            "rms_residual_deg": math.degrees(self.rms_residual),
            "n_samples": self.n_samples,
            "sample_time": self.sample_time,
            "identified": list(self.identified),
            "fixed": list(self.fixed),
            "method": "output error, single shooting, Gauss-Newton IPOPT (casadi); global "
            "dead-time screen, multi-start; iteration-bounded",
        }
        fit.update({f"{name}_std_error": se for name, se in self.standard_errors.items()})
        return {PITCH_ACTUATOR: {**values, FIT_TABLE: fit}}


def record_peaks(record: ActuatorRecord) -> tuple[float, float]:
    """Peak |rate| [rad/s] and |acceleration| [rad/s^2] of the measured pitch.

    Savitzky-Golay derivatives (cubic, ``DERIVATIVE_WINDOW``) so noise and quantisation do not
    dominate; a lower bound for the actuator limits.
    """
    return _smoothed_peaks(record.measured, record.sample_time)


def _smoothed_peaks(position: np.ndarray, dt: float) -> tuple[float, float]:
    """Peaks of the Savitzky-Golay rate and acceleration of ``position`` sampled at dt."""
    window = _derivative_window(dt)
    rate = savgol_filter(position, window, 3, deriv=1, delta=dt)
    acc = savgol_filter(position, window, 3, deriv=2, delta=dt)
    return float(np.max(np.abs(rate))), float(np.max(np.abs(acc)))


def _derivative_window(dt: float) -> int:
    """Odd Savitzky-Golay window [samples] spanning about DERIVATIVE_WINDOW."""
    return max(5, 2 * int(round(0.5 * DERIVATIVE_WINDOW / dt)) + 1)


def _delayed_commands(c_deg: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Commands seen in each interval k through an integer delay d: (c[k-d-1], c[k-d]).

    Before the record the command is taken as c[0] (actuator at rest on its first command).
    """
    n = len(c_deg)
    k = np.arange(n - 1)
    return c_deg[np.clip(k - d - 1, 0, None)], c_deg[np.clip(k - d, 0, None)]


# ------------------------------------------------------------------ linear model in numpy
def _linear_response(maps: np.ndarray, c_dev: np.ndarray) -> np.ndarray:
    """Position of the linear model [deg, deviation] at every sample, delay 0, at rest.

    ``maps`` (8,) from ``actuator_linear_maps``; ``c_dev``: command minus its first value
    [deg]. Interval k sees (c_dev[k-1], c_dev[k]); the state-space map is turned into its
    two transfer functions (same poles), so scipy's lfilter runs the recursion in C.
    """
    m = maps[:4].reshape(2, 2, order="F")
    a = np.array([1.0, -(m[0, 0] + m[1, 1]), m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]])

    def numerator(g: np.ndarray) -> np.ndarray:
        # First row of (zI - M)^-1 g: (g0 z + m01 g1 - m11 g0) / det(zI - M).
        return np.array([0.0, g[0], m[0, 1] * g[1] - m[1, 1] * g[0]])

    prev = np.concatenate([[0.0], c_dev[:-1]])
    return lfilter(numerator(maps[4:6]), a, prev) + lfilter(numerator(maps[6:8]), a, c_dev)


def _screen(
    y_dev: np.ndarray,
    simulate: Callable[[tuple[float, ...]], np.ndarray],
    points: Iterable[tuple[float, ...]],
    d_max: int,
    best: dict[int, tuple[float, int, tuple[float, ...]]],
) -> None:
    """Cost of every grid point at every integer delay; keeps the best point per delay in
    ``best`` {d: (cost [deg^2], d, point)}.

    ``simulate(point)``: the model's position at delay 0 from rest at the first command, as
    a deviation from it [deg]. The response at delay d is that response shifted by d samples
    (the model is time-invariant and rests before the record), so one simulation per point
    gives the cost at all delays.
    """
    n = len(y_dev)
    head = np.concatenate([[0.0], np.cumsum(y_dev**2)])  # sum of y^2 before each sample
    for point in points:
        with np.errstate(all="ignore"):  # unstable grid corners overflow
            theta = simulate(point)
        if not np.max(np.abs(theta)) < 1e6:  # skipped (the data are degrees)
            continue
        for d in range(d_max + 1):
            r = theta[: n - d] - y_dev[d:]
            cost = float((head[d] + r @ r) / n)
            if d not in best or cost < best[d][0]:
                best[d] = (cost, d, tuple(float(v) for v in point))


def _linear_screen(
    y_dev: np.ndarray, c_dev: np.ndarray, maps_fn: ca.Function, d_max: int, fn_upper: float
) -> list[tuple[float, int, tuple[float, ...]]]:
    """Best (f_n, zeta, alpha) grid point of the linear model per integer delay, best first.

    A coarse grid over the whole range, then a fine grid around its best point (the coarse
    steps in f_n are large enough to shift the best delay).
    """
    def simulate(point: tuple[float, ...]) -> np.ndarray:
        return _linear_response(np.asarray(maps_fn(point)).ravel(), c_dev)

    best: dict[int, tuple[float, int, tuple[float, ...]]] = {}
    f_lo, f_hi = SCREEN_FREQUENCY_RANGE[0], min(SCREEN_FREQUENCY_RANGE[1], fn_upper)
    _screen(y_dev, simulate, itertools.product(
        np.geomspace(f_lo, f_hi, SCREEN_FREQUENCIES), SCREEN_DAMPINGS, SCREEN_ALPHAS),
        d_max, best)
    fn0, zeta0, _ = min(best.values())[2]
    coarse_step = (f_hi / f_lo) ** (1.0 / (SCREEN_FREQUENCIES - 1))
    _screen(y_dev, simulate, itertools.product(
        np.clip(fn0 * np.geomspace(1 / coarse_step, coarse_step, 9), f_lo, f_hi),
        np.clip(zeta0 * np.geomspace(0.6, 1 / 0.6, 7), *DAMPING_BOUNDS),
        (0.0, 0.25, 0.5, 0.75)), d_max, best)
    return sorted(best.values())


# ------------------------------------------------------------------ the two NLPs
def _padded_length(n: int) -> int:
    """Intervals of an n-sample record, rounded up to whole blocks of BLOCK."""
    return BLOCK * math.ceil((n - 1) / BLOCK)


def _trajectory(step: ca.Function, n_param: int, n: int, x0: ca.MX, param: ca.MX,
                commands: ca.MX) -> ca.MX:
    """Positions theta_1..theta_{n-1} (column) of x_{k+1} = step(x_k, u_prev_k, u_now_k, param).

    BLOCK intervals are inlined into one SX function and the blocks chained by mapaccum:
    one casadi call per block instead of per sample (the per-call overhead, not the
    arithmetic, dominated the cost of a long record).
    """
    x_in = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 2, BLOCK)
    q = ca.SX.sym("q", n_param)
    x, thetas = x_in, []
    for j in range(BLOCK):
        x = step(x, u[0, j], u[1, j], q)
        thetas.append(x[0])
    block = ca.Function(f"{step.name()}_block", [x_in, u, q], [x, ca.horzcat(*thetas)])
    n_blocks = _padded_length(n) // BLOCK
    _, theta = block.mapaccum(n_blocks)(x0, commands, ca.repmat(param, 1, n_blocks))
    return theta[0, : n - 1].T


class _Problem:
    """One single-shooting output-error NLP (Gauss-Newton IPOPT) for a record.

    ``w`` = model parameters (the first ``n_p``, scaled) + initial state [deg, deg/s];
    ``P`` = the delayed commands (u_prev, u_now per interval, padded to whole blocks) and the
    measured pitch [deg].
    """

    def __init__(self, name: str, n: int, n_p: int, step: ca.Function, n_param: int,
                 param: ca.Function, max_iter: int, cost_scale: float) -> None:
        padded = _padded_length(n)
        w = ca.MX.sym("w", n_p + 2)
        big_p = ca.MX.sym("P", 2 * padded + n)
        commands = ca.reshape(big_p[: 2 * padded], 2, padded)
        theta = _trajectory(step, n_param, n, w[n_p:], param(w[:n_p]), commands)
        residuals = ca.vertcat(w[n_p], theta) - big_p[2 * padded:]
        options = ipopt_options(max_iter, tol=IPOPT_TOLERANCE,
                                acceptable_tol=IPOPT_ACCEPTABLE_TOLERANCE)
        # IPOPT's tolerances are absolute: the objective is scaled to about 1 at the optimum
        # (``cost_scale`` [deg^2] ~ the screen's best mean square) so they are relative.
        self.solver, self.residual_fn, self.jacobian_fn = gauss_newton_solver(
            name, w, big_p, residuals, options, scale=1.0 / (n * cost_scale)
        )
        self.n, self.n_p, self.cost_scale = n, n_p, cost_scale

    def solve(self, w0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              big_p: np.ndarray) -> tuple[bool, np.ndarray, float, str, int]:
        """(converged, w, cost [deg^2], IPOPT status, iterations)."""
        sol = self.solver(x0=np.clip(w0, lower, upper), lbx=lower, ubx=upper, p=big_p)
        stats = self.solver.stats()
        status, iterations = status_of(stats)
        cost = float(sol["f"]) * self.cost_scale
        return converged(stats), np.asarray(sol["x"]).ravel(), cost, status, iterations


def _linear_problem(n: int, dt: float, n_sub: int, cost_scale: float) -> _Problem:
    """The linear model NLP, w = (f_n, zeta, alpha, theta_0, theta_dot_0)."""
    maps_fn = actuator_linear_maps(dt, n_sub)
    x = ca.SX.sym("x", 2)
    u_prev, u_now = ca.SX.sym("u_prev"), ca.SX.sym("u_now")
    m = ca.SX.sym("m", 8)
    step = ca.Function("linear_step", [x, u_prev, u_now, m],
                       [ca.reshape(m[:4], 2, 2) @ x + m[4:6] * u_prev + m[6:8] * u_now])
    return _Problem("actuator_linear_fit", n, 3, step, 8, maps_fn, LINEAR_MAX_ITER, cost_scale)


def _limits_problem(n: int, dt: float, n_sub: int, scale: np.ndarray,
                    cost_scale: float) -> _Problem:
    """The full model NLP: w = (f_n, zeta, alpha, rate/peak, acc/peak, theta_0, rate_0)."""
    interval = actuator_interval_function(dt, n_sub)
    q = ca.MX.sym("q", 5)
    physical = ca.Function("physical", [q], [q * ca.DM(scale)])
    return _Problem("actuator_limits_fit", n, 5, interval, 5, physical, LIMITS_MAX_ITER,
                    cost_scale)


def fit_actuator(
    record: ActuatorRecord,
    prior: ActuatorParameters | None = None,
    max_dead_time: float = 0.5,
) -> ActuatorFit:
    """Fit natural frequency, damping, dead time and the reached limits to ``record``.

    Args:
        record: validated uniformly sampled record (see ``actuator_record``).
        prior: values for parameters the data cannot identify (limits never reached) and the
            stops / max_substep of the result; default ``ActuatorParameters()``.
        max_dead_time: upper end of the dead-time search [s].

    Raises:
        ValueError: bad record, or a record outside the prior's position stops, or
            ``max_dead_time`` out of range.
        ExcitationError: the record does not determine f_n, zeta or the dead time.
        ConvergenceError: no IPOPT start converged (stage and statuses named).
    """
    validate_record(record)
    prior = prior or ActuatorParameters()
    dt = record.sample_time
    if not 0.0 <= max_dead_time <= 0.2 * (record.time[-1] - record.time[0]):
        raise ValueError(
            f"max_dead_time must be in [0, 0.2 x record length], got {max_dead_time!r} s"
        )
    lo, hi = (
        min(record.measured.min(), record.command.min()),
        max(record.measured.max(), record.command.max()),
    )
    if lo <= prior.min_position or hi >= prior.max_position:
        raise ValueError(
            f"{record.source}: the record reaches the position stops "
            f"[{math.degrees(prior.min_position):g}, {math.degrees(prior.max_position):g}] deg; "
            "the fit does not model the stops, cut those parts out"
        )
    started = timer.perf_counter()
    n = len(record)
    y = np.degrees(record.measured)
    c = np.degrees(record.command)
    peak_rate, peak_acc = record_peaks(record)
    peaks_deg = np.degrees([peak_rate, peak_acc])
    # Sub-steps per command piece: the real model splits each sample at the delayed switch and
    # uses ceil(piece / max_substep) sub-steps per piece. A count that depends on alpha is not
    # smooth, so each piece gets the whole sample's count: sub-steps never exceed
    # max_substep (half as many biased f_n by 1 %).
    n_sub = substeps_per_sample(dt, prior.max_substep)
    fn_upper = min(NATURAL_FREQUENCY_BOUNDS[1], 0.25 / dt)  # well below Nyquist
    d_max = int(math.floor(max_dead_time / dt + 1e-9))
    initial_rate = float(savgol_filter(y, _derivative_window(dt), 3, 1, delta=dt)[0])
    log: list[tuple[float, float]] = []
    counts = {"solves": 0, "iterations": 0}
    failures: list[str] = []

    def data(d: int) -> np.ndarray:
        """NLP parameters at delay d: padded (u_prev, u_now) per interval, then y."""
        u_prev, u_now = _delayed_commands(c, d)
        pad = _padded_length(n) - (n - 1)
        commands = np.column_stack([u_prev, u_now])
        commands = np.vstack([commands, np.repeat(commands[-1:], pad, axis=0)])
        return np.concatenate([commands.ravel(), y])

    def attempt(problem: _Problem, d: int, w0: np.ndarray, lower: np.ndarray,
                upper: np.ndarray, stage: str) -> tuple[float, int, np.ndarray] | None:
        ok, w, cost, status, iterations = problem.solve(w0, lower, upper, data(d))
        counts["solves"] += 1
        counts["iterations"] += iterations
        if not ok:
            failures.append(f"{stage}, delay {d} samples: {status} after {iterations} iterations")
            return None
        log.append(((d + w[_ALPHA]) * dt, cost))
        return cost, d, w

    def search(problem: _Problem, lower: np.ndarray, upper: np.ndarray, stage: str,
               starts: list[tuple[int, np.ndarray]]) -> tuple[float, int, np.ndarray]:
        """Best converged solution: the starts [(d, w0)] first, then the neighbours of the
        best delay until it beats both (its alpha may end on a bound with the optimum
        across), each started from the best so far at the same dead time where possible.
        Bounded: every delay is solved at most once."""
        solutions: dict[int, tuple[float, int, np.ndarray] | None] = {}
        for d, w0 in starts:
            if 0 <= d <= d_max and d not in solutions:
                solutions[d] = attempt(problem, d, w0, lower, upper, stage)
        while True:
            found = [s for s in solutions.values() if s is not None]
            if not found:
                raise ConvergenceError(
                    f"actuator fit of {record.source} ({stage})", "no start converged",
                    counts["iterations"], hint="; ".join(failures),
                )
            best = min(found, key=lambda s: s[0])
            _, d_best, w_best = best
            pending = [d for d in (d_best - 1, d_best + 1)
                       if 0 <= d <= d_max and d not in solutions]
            if not pending:
                return best
            for d in pending:
                solutions[d] = attempt(problem, d, _shifted(w_best, d_best, d), lower, upper,
                                       stage)

    # 1. Global screen of the linear model over every integer delay.
    maps_fn = actuator_linear_maps(dt, n_sub)
    screen = _linear_screen(y - c[0], c - c[0], maps_fn, d_max, fn_upper)
    cost_scale = max(screen[0][0], 1e-12)
    linear = _linear_problem(n, dt, n_sub, cost_scale)
    lin_lower = np.array([NATURAL_FREQUENCY_BOUNDS[0], DAMPING_BOUNDS[0], 0.0, -np.inf, -np.inf])
    lin_upper = np.array([fn_upper, DAMPING_BOUNDS[1], 1.0, np.inf, np.inf])

    # 2. Multi-start IPOPT refinement from the best delays of the screen.
    starts = [(d, np.array([*point, y[0], initial_rate])) for _, d, point in screen[:STARTS]]
    _, d_best, w_best = search(linear, lin_lower, lin_upper, "linear model", starts)

    # 3. Saturation test: does the linear model ask for more than the record ever shows?
    maps = np.asarray(maps_fn(w_best[:3])).ravel()
    linear_theta = _linear_model_trajectory(maps, c, d_best, w_best[3:5])
    model_peaks = np.degrees(_smoothed_peaks(np.radians(linear_theta), dt))
    saturating = [i for i in range(2) if model_peaks[i] > SATURATION_TEST_FACTOR * peaks_deg[i]]
    scale = np.array([1.0, 1.0, 1.0, peaks_deg[0], peaks_deg[1]])
    problem, w_final, free = linear, w_best, [0, 1, 2, 3, 4]
    p_fit = np.concatenate([w_best[:3], [math.inf, math.inf]])
    if saturating:
        full = _limits_problem(n, dt, n_sub, scale, cost_scale)
        # Only the limits the test flags are free; the others stay far out (fixed): they
        # cannot be identified from this record, and a free one only adds local minima
        # (a barely binding acceleration limit trading off against f_n).
        lower = np.array([NATURAL_FREQUENCY_BOUNDS[0], DAMPING_BOUNDS[0], 0.0,
                          *(LIMIT_BOUNDS_FACTOR[0 if i in saturating else 1] for i in range(2)),
                          -np.inf, -np.inf])
        upper = np.array([fn_upper, DAMPING_BOUNDS[1], 1.0, *LIMIT_BOUNDS_FACTOR[1:] * 2,
                          np.inf, np.inf])
        # Saturating limits start just above the record's peak (a slack limit has no
        # gradient), the others far out. The linear fit's delay and f_n are biased by the
        # saturation it does not model: screen the full model around it over all delays
        # (as in step 1) and start from the best delays of that screen.
        limits0 = tuple(1.05 if i in saturating else LIMIT_BOUNDS_FACTOR[1] for i in range(2))
        simulate_full = _full_simulation(n, dt, n_sub, scale, c)
        full_screen: dict[int, tuple[float, int, tuple[float, ...]]] = {}
        _screen(y - c[0], simulate_full, (
            (fn0, zeta0, alpha0, *limits0) for fn0, zeta0, alpha0 in itertools.product(
                np.clip(w_best[_FN] * np.geomspace(0.8, 1.25, 5), NATURAL_FREQUENCY_BOUNDS[0],
                        fn_upper),
                np.clip(w_best[_ZETA] * np.array([0.8, 1.0, 1.25]), *DAMPING_BOUNDS),
                (0.0, 0.5))), d_max, full_screen)
        starts = [(d, np.array([*point, *w_best[3:5]]))
                  for _, d, point in sorted(full_screen.values())[:STARTS - 1]]
        stage = "model with rate/acceleration limits (the record saturates)"
        _, d_best, w_final = search(full, lower, upper, stage, starts)
        p_fit = w_final[:5] * scale
        problem, free = full, [0, 1, 2, 3, 4, 5, 6]

    # 4. Limits: identified only where the record reaches them. Any value that does not
    # bind fits equally well: write the prior where it does not bind either, else a value
    # NON_BINDING_MARGIN above the fitted model's own peak demand.
    deg = math.pi / 180.0
    dead_time = float((d_best + p_fit[_ALPHA]) * dt)
    fixed = [name for i, name in ((_RATE, "max_rate"), (_ACC, "max_acceleration"))
             if not p_fit[i] < LIMIT_REACHED_FACTOR * peaks_deg[i - _RATE]]
    if problem is not linear:  # the fixed limits leave the covariance (linear: no limits)
        free = [i for i in free if not (i in (_RATE, _ACC) and _NAMES[i] in fixed)]
    limits = {
        name: (prior_value if name in fixed else float(p_fit[index] * deg))
        for index, name, prior_value in ((_RATE, "max_rate", prior.max_rate),
                                         (_ACC, "max_acceleration", prior.max_acceleration))
    }
    parameters = dataclasses.replace(
        prior,
        natural_frequency=float(p_fit[_FN]),
        damping_ratio=float(p_fit[_ZETA]),
        dead_time=dead_time,
        **{name: (1e6 if name in fixed else value) for name, value in limits.items()},
    )
    if fixed:
        theta_demand = linear_theta if not saturating else np.degrees(simulate_actuator(
            parameters, record.time, record.command, theta0=math.radians(w_final[-2])))
        demand = _peak_demand(theta_demand, dt)
        parameters = dataclasses.replace(parameters, **{
            name: max(limits[name], NON_BINDING_MARGIN * demand[name]) for name in fixed})

    # 5. Standard errors (converged solution only) and identifiability.
    big_p = data(d_best)
    jacobian = np.asarray(problem.jacobian_fn(w_final, big_p))
    residuals = np.asarray(problem.residual_fn(w_final, big_p)).ravel()
    covariance = _covariance(jacobian[:, free], residuals)
    position = {index: k for k, index in enumerate(free)}
    si_scale = {_FN: 1.0, _ZETA: 1.0, _ALPHA: dt, _RATE: scale[3] * deg, _ACC: scale[4] * deg}
    standard_errors = {
        _NAMES[i]: float(math.sqrt(covariance[position[i], position[i]]) * si_scale[i])
        for i in free if i < problem.n_p
    }
    _check_identified(record.source, parameters, standard_errors, covariance[:3, :3], dt,
                      on_bound={
                          "natural_frequency": _on_bound(p_fit[_FN], lin_lower[_FN], fn_upper),
                          "damping_ratio": _on_bound(p_fit[_ZETA], *DAMPING_BOUNDS),
                          "dead_time": d_best + p_fit[_ALPHA] > d_max + 1.0 - ON_BOUND,
                      })

    simulated = simulate_actuator(
        parameters, record.time, record.command, theta0=record.measured[0]
    )
    rms = float(np.sqrt(np.mean((simulated - record.measured) ** 2)))
    return ActuatorFit(
        parameters=parameters,
        identified=tuple(name for name in _NAMES if name not in fixed),
        fixed=tuple(fixed),
        standard_errors=standard_errors,
        rms_residual=rms,
        simulated=simulated,
        peak_rate=peak_rate,
        peak_acceleration=peak_acc,
        delay_search=tuple(sorted(log)),
        solves=counts["solves"],
        iterations=counts["iterations"],
        saturated=tuple(name for name in ("max_rate", "max_acceleration") if name not in fixed),
        solve_time=timer.perf_counter() - started,
        source=record.source,
        n_samples=n,
        sample_time=dt,
    )


def _peak_demand(theta_deg: np.ndarray, dt: float) -> dict[str, float]:
    """Peak |rate| [rad/s] and |acceleration| [rad/s^2] of a noise-free model trajectory
    [deg] (differences between samples; the margin covers what falls between them)."""
    rate = np.diff(np.radians(theta_deg)) / dt
    acc = np.diff(rate) / dt
    return {"max_rate": float(np.max(np.abs(rate))), "max_acceleration": float(np.max(np.abs(acc)))}


def _covariance(jacobian: np.ndarray, residuals: np.ndarray) -> np.ndarray:
    """Gauss-Newton covariance s^2 (J^T J)^-1 of the columns of ``jacobian`` (inf where the
    columns are (nearly) dependent: the data do not separate those variables).

    Columns are scaled to unit norm first, so the conditioning test is about the data, not
    the units.
    """
    m = jacobian.shape[1]
    norms = np.linalg.norm(jacobian, axis=0)
    if np.any(norms == 0.0):
        return np.full((m, m), math.inf)
    scaled = jacobian / norms
    normal = scaled.T @ scaled
    if np.linalg.cond(normal) > 1e12:
        return np.full((m, m), math.inf)
    s2 = float(residuals @ residuals) / max(1, jacobian.shape[0] - m)
    return s2 * np.linalg.inv(normal) / np.outer(norms, norms)


def _on_bound(value: float, lower: float, upper: float) -> bool:
    """True when ``value`` sits on a bound of [lower, upper] (up to ON_BOUND of the range)."""
    width = ON_BOUND * (upper - lower)
    return bool(value <= lower + width or value >= upper - width)


def _check_identified(source: str, parameters: ActuatorParameters, se: dict[str, float],
                      covariance: np.ndarray, dt: float, on_bound: dict[str, bool]) -> None:
    """Raise ExcitationError unless f_n, zeta and the dead time are determined.

    ``covariance``: of (f_n, zeta, alpha) [Hz, -, samples]. Limits: MAX_RELATIVE_STANDARD_ERROR
    of the value (dead time: or MAX_DEAD_TIME_STANDARD_ERROR_SAMPLES x dt, the larger).
    """
    values = {name: getattr(parameters, name) for name in _DYNAMICS}
    allowed = {name: MAX_RELATIVE_STANDARD_ERROR * abs(values[name]) for name in _DYNAMICS}
    allowed["dead_time"] = max(allowed["dead_time"], MAX_DEAD_TIME_STANDARD_ERROR_SAMPLES * dt)
    bad = tuple(name for name in _DYNAMICS if on_bound[name] or not se[name] <= allowed[name])
    if not bad:
        return
    relative = {name: se[name] / max(abs(values[name]), dt) for name in _DYNAMICS}
    parts = [
        f"{name} = {values[name]:.4g}" + (" on its bound" if on_bound[name] else
                                          f" +- {100 * relative[name]:.3g} %")
        for name in bad
    ]
    # What a slow command does determine: the low-frequency lag, dead time + 2 zeta / wn.
    fn, zeta = values["natural_frequency"], values["damping_ratio"]
    lag = values["dead_time"] + zeta / (math.pi * fn)
    gradient = np.array([-zeta / (math.pi * fn**2), 1.0 / (math.pi * fn), dt])
    lag_se = math.sqrt(max(float(gradient @ covariance @ gradient), 0.0))
    if math.isfinite(lag_se) and lag_se < MAX_RELATIVE_STANDARD_ERROR * lag:
        parts.append(f"only the low-frequency lag dead_time + 2 zeta / (2 pi f_n) = "
                     f"{lag:.4g} +- {lag_se:.2g} s is determined")
    raise ExcitationError(source, bad, relative, "; ".join(parts))


def _full_simulation(n: int, dt: float, n_sub: int, scale: np.ndarray,
                     c_deg: np.ndarray) -> Callable[[tuple[float, ...]], np.ndarray]:
    """simulate(point) for :func:`_screen`: the model with limits, ``point`` = (f_n, zeta,
    alpha, rate/peak, acc/peak), delay 0, from rest at c[0]; deviation from c[0] [deg]."""
    interval = actuator_interval_function(dt, n_sub)
    q = ca.MX.sym("q", 5)
    padded = _padded_length(n)
    commands = ca.MX.sym("commands", 2, padded)
    theta = _trajectory(interval, 5, n, ca.DM([c_deg[0], 0.0]), q * ca.DM(scale), commands)
    simulate = ca.Function("actuator_full_simulation", [q, commands], [theta])
    u_prev, u_now = _delayed_commands(c_deg, 0)
    pad = padded - (n - 1)
    u = np.vstack([np.concatenate([u_prev, np.repeat(u_prev[-1:], pad)]),
                   np.concatenate([u_now, np.repeat(u_now[-1:], pad)])])

    def run(point: tuple[float, ...]) -> np.ndarray:
        return np.concatenate([[0.0], np.asarray(simulate(point, u)).ravel() - c_deg[0]])

    return run


def _shifted(w: np.ndarray, d_from: int, d_to: int) -> np.ndarray:
    """``w`` with alpha moved from delay d_from to d_to at the same dead time (clipped)."""
    shifted = w.copy()
    shifted[_ALPHA] = float(np.clip(d_from + w[_ALPHA] - d_to, 0.0, 1.0))
    return shifted


def _linear_model_trajectory(maps: np.ndarray, c_deg: np.ndarray, d: int,
                             x0: np.ndarray) -> np.ndarray:
    """Position [deg] of the linear model at delay d from the initial state x0 [deg, deg/s]."""
    m = maps[:4].reshape(2, 2, order="F")
    u_prev, u_now = _delayed_commands(c_deg, d)
    x = np.asarray(x0, dtype=float).copy()
    out = np.empty(len(c_deg))
    out[0] = x[0]
    for k in range(len(c_deg) - 1):
        x = m @ x + maps[4:6] * u_prev[k] + maps[6:8] * u_now[k]
        out[k + 1] = x[0]
    return out
