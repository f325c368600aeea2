"""Blade pitch actuator: second-order servo with dead time and position/rate/acceleration limits.

The model (identical for every blade; the tuning package fits its parameters, so keep it exactly
as written here):

    theta_ddot = wn^2 (theta_cmd(t - dead_time) - theta) - 2 zeta wn theta_dot,  wn = 2 pi f_n

then, in this order,

1. theta_ddot is clipped to +-max_acceleration;
2. at a position limit, an acceleration that pushes further past the limit is set to zero;
3. theta_dot (after the semi-implicit Euler update theta_dot += theta_ddot h) is clipped to
   +-max_rate;
4. theta (after theta += theta_dot h, with the *new* rate) is clipped to
   [min_position, max_position]; where it is clipped the rate is set to zero.

Integration: semi-implicit (symplectic) Euler with equal sub-steps h <= max_substep inside each
call of :meth:`PitchActuator.step`, so any caller step dt is stable. The command given to a call
is held constant over that call (zero-order hold); the dead time reads a history of those held
commands. Sub-steps are split at the instants where the delayed command switches, so the delay
is honoured exactly and not rounded to the sub-step grid. Before the first command (and while
t - dead_time < 0) the delayed command is the position given to :meth:`PitchActuator.reset`.

The sub-step loop runs in a numba kernel (:func:`_integrate_kernel`, IEEE arithmetic, cached
on disk like the LES kernels, ``helix_cosim.jit.EXACT``): the same operations in the same
order as the numpy expressions it replaced, so the trajectories are bit-identical
(tests/test_turbine_reference.py).

Default parameters: the DTU HAWC2 ``servo_with_limits`` pitch servo of the DTU 10 MW model
(1 Hz, zeta 0.7, 10 deg/s, 15 deg/s^2, -5..90 deg); see ``data/dtu10mw/turbine.toml``.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from helix_cosim.config import check_keys, described
from helix_cosim.jit import EXACT

if TYPE_CHECKING:  # pragma: no cover
    from helix_cosim.turbine.properties import TurbineProperties

# Relative tolerance (of the call's dt) below which a piece of a split call is dropped: such a
# piece comes only from round-off where a delayed switch coincides with a call boundary.
_TINY_PIECE = 1e-12


@dataclass(frozen=True)
class ActuatorParameters:
    """Parameters of the pitch actuator model (SI units, angles in rad).

    Attributes:
        natural_frequency: undamped natural frequency f_n [Hz] (wn = 2 pi f_n).
        damping_ratio: damping ratio zeta [-].
        max_rate: pitch rate limit [rad/s].
        max_acceleration: pitch acceleration limit [rad/s^2].
        min_position: lower pitch stop [rad].
        max_position: upper pitch stop [rad].
        dead_time: pure delay of the command [s].
        max_substep: largest internal integration step [s].
    """

    # (DTU HAWC2 servo_with_limits); unit and description: the FMU parameters actuator_<name>
    natural_frequency: float = described(1.0, unit="Hz",
                                         description="pitch actuator natural frequency")
    damping_ratio: float = described(0.7, unit="1", description="pitch actuator damping ratio")
    max_rate: float = described(math.radians(10), unit="rad/s", description="pitch rate limit")
    max_acceleration: float = described(math.radians(15), unit="rad/s2",
                                        description="pitch acceleration limit")
    min_position: float = described(math.radians(-5), unit="rad",
                                    description="lower pitch stop")
    max_position: float = described(math.radians(90), unit="rad",
                                    description="upper pitch stop")
    dead_time: float = described(0.0, unit="s", description="pitch actuator dead time")
    max_substep: float = described(0.005, unit="s",
                                   description="largest internal actuator integration step")

    def __post_init__(self) -> None:
        positive = ("natural_frequency", "max_rate", "max_acceleration", "max_substep")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ActuatorParameters.{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio >= 0.0):
            raise ValueError(
                f"ActuatorParameters.damping_ratio must be finite and >= 0, "
                f"got {self.damping_ratio!r}"
            )
        if not (math.isfinite(self.dead_time) and self.dead_time >= 0.0):
            raise ValueError(
                f"ActuatorParameters.dead_time must be finite and >= 0, got {self.dead_time!r}"
            )
        if not (self.min_position < self.max_position):
            raise ValueError(
                "ActuatorParameters.min_position must be < max_position, got "
                f"{self.min_position!r} >= {self.max_position!r}"
            )

    @property
    def omega_n(self) -> float:
        """Natural angular frequency wn = 2 pi f_n [rad/s]."""
        return 2.0 * math.pi * self.natural_frequency

    @classmethod
    def allowed_keys(cls) -> tuple[str, ...]:
        """Names accepted by :meth:`from_dict`."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ActuatorParameters:
        """Build from a mapping of field names to values (missing keys keep their defaults).

        Raises:
            ValueError: for an unknown key (the message names it and lists the allowed keys).
        """
        values = check_keys(cls, d, "actuator parameter")
        for k, v in values.items():
            try:
                values[k] = float(v)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"actuator parameter {k!r} must be a number, got {v!r}") from exc
        return cls(**values)

    def to_dict(self) -> dict[str, float]:
        """All parameters as a plain dict (inverse of :meth:`from_dict`)."""
        return {k: float(v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_turbine(cls, props: TurbineProperties) -> ActuatorParameters:
        """Defaults from the turbine data (the ``[pitch_actuator]`` table of turbine.toml)."""
        return cls(
            natural_frequency=props.actuator_natural_frequency,
            damping_ratio=props.actuator_damping_ratio,
            max_rate=props.actuator_max_rate,
            max_acceleration=props.actuator_max_acceleration,
            min_position=props.actuator_min_position,
            max_position=props.actuator_max_position,
        )


class PitchActuator:
    """Pitch actuators of all blades (independent, same parameters).

    State (all arrays of shape (n_blades,)): ``position`` [rad], ``rate`` [rad/s],
    ``acceleration`` [rad/s^2] (the acceleration applied in the last sub-step, after the
    limits: (rate_new - rate_old) / h), and ``time`` [s] since the last :meth:`reset`.
    """

    def __init__(self, params: ActuatorParameters | None = None, n_blades: int = 3) -> None:
        if n_blades < 1:
            raise ValueError(f"n_blades must be >= 1, got {n_blades!r}")
        self.params = params if params is not None else ActuatorParameters()
        self.n_blades = int(n_blades)
        self.reset(np.zeros(self.n_blades))

    def reset(self, position: float | np.ndarray, rate: float | np.ndarray = 0.0) -> None:
        """Set the state, clear the command history and restart the actuator clock at 0 s.

        The delayed command seen before the first :meth:`step` (for t < dead_time) is
        ``position`` (clipped to the stops).
        """
        p = self.params
        pos = np.broadcast_to(np.asarray(position, dtype=float), (self.n_blades,)).copy()
        self.position = np.clip(pos, p.min_position, p.max_position)
        self.rate = np.broadcast_to(np.asarray(rate, dtype=float), (self.n_blades,)).copy()
        self.acceleration = np.zeros(self.n_blades)
        self.time = 0.0
        # History of held commands: (start time, command). The first entry covers t < 0.
        self._history: deque[tuple[float, np.ndarray]] = deque([(-math.inf, self.position.copy())])

    def _command_at(self, t: float) -> np.ndarray:
        """Held command that was active at time t (zero-order hold over the call history)."""
        cmd = self._history[0][1]
        for start, value in self._history:
            if start <= t:
                cmd = value
            else:
                break
        return cmd

    def _prune_history(self) -> None:
        """Drop commands that can no longer be seen through the dead time."""
        horizon = self.time - self.params.dead_time
        while len(self._history) > 1 and self._history[1][0] <= horizon:
            self._history.popleft()

    def step(self, dt: float, command: np.ndarray) -> None:
        """Advance by dt [s] with ``command`` [rad] (shape (n_blades,) or scalar) held."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        cmd = np.broadcast_to(np.asarray(command, dtype=float), (self.n_blades,)).copy()
        if not np.all(np.isfinite(cmd)):
            raise ValueError(f"command must be finite, got {cmd!r}")
        p = self.params
        t0 = self.time
        self._history.append((t0, cmd))

        # Split the call where the delayed command switches: at start + dead_time of commands
        # in the history that fall inside (t0, t0 + dt).
        breaks = [t0]
        for start, _ in self._history:
            ts = start + p.dead_time
            if t0 + _TINY_PIECE * dt < ts < t0 + dt * (1.0 - _TINY_PIECE):
                breaks.append(ts)
        breaks.append(t0 + dt)

        for a, b in zip(breaks[:-1], breaks[1:], strict=True):
            delayed = self._command_at(a - p.dead_time + _TINY_PIECE * dt)
            self._integrate(b - a, delayed)
        self.time = t0 + dt
        self._prune_history()

    def _integrate(self, duration: float, cmd: np.ndarray) -> None:
        """Semi-implicit Euler over ``duration`` [s] with constant delayed command ``cmd``
        [rad] (n_blades,)."""
        p = self.params
        n_sub = max(1, math.ceil(duration / p.max_substep - 1e-9))
        h = duration / n_sub
        wn = p.omega_n
        theta, rate, acc = self.position.copy(), self.rate.copy(), self.acceleration.copy()
        _integrate_kernel(theta, rate, acc, np.asarray(cmd, dtype=float), n_sub, h, wn * wn,
                          2.0 * p.damping_ratio * wn, p.max_acceleration, p.max_rate,
                          p.min_position, p.max_position)
        self.position, self.rate, self.acceleration = theta, rate, acc


@njit(**EXACT)
def _integrate_kernel(theta: np.ndarray, rate: np.ndarray, acc_eff: np.ndarray,
                      cmd: np.ndarray, n_sub: int, h: float, wn2: float, two_zeta_wn: float,
                      max_acc: float, max_rate: float, lo: float, hi: float) -> None:
    """``n_sub`` semi-implicit Euler sub-steps of h [s] for every blade, in place.

    theta [rad], rate [rad/s], acc_eff [rad/s^2] (the applied acceleration of the last
    sub-step), cmd [rad]: (n_blades,); wn2 = wn^2 [1/s^2], two_zeta_wn = 2 zeta wn [1/s];
    max_acc [rad/s^2], max_rate [rad/s], lo/hi: the stops [rad]. The module docstring gives
    the limit order; each line mirrors the former numpy expression (np.clip, np.where).
    """
    for b in range(theta.size):
        th, r, a_eff, c = theta[b], rate[b], acc_eff[b], cmd[b]
        for _ in range(n_sub):
            acc = wn2 * (c - th) - two_zeta_wn * r
            acc = min(max(acc, -max_acc), max_acc)
            # At a stop, do not accelerate further into it.
            if th <= lo and acc < 0.0:
                acc = 0.0
            if th >= hi and acc > 0.0:
                acc = 0.0
            new_rate = min(max(r + acc * h, -max_rate), max_rate)
            a_eff = (new_rate - r) / h
            new_theta = th + new_rate * h
            at_stop = new_theta < lo or new_theta > hi
            th = min(max(new_theta, lo), hi)
            r = 0.0 if at_stop else new_rate
        theta[b], rate[b], acc_eff[b] = th, r, a_eff


def simulate_actuator(
    params: ActuatorParameters,
    time: np.ndarray,
    command: np.ndarray,
    theta0: float | np.ndarray | None = None,
) -> np.ndarray:
    """Measured pitch position at each sample time for a zero-order-hold command series.

    Args:
        params: actuator parameters.
        time: strictly increasing sample times [s], shape (N,).
        command: command [rad] held over [time[k], time[k+1]), shape (N,) or (N, n_blades).
        theta0: initial position [rad] at time[0], actuator at rest (default: command[0]).

    Returns:
        Position [rad] at every sample time, same shape as ``command``; element 0 is theta0.
    """
    t = np.asarray(time, dtype=float)
    u = np.asarray(command, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"time must be a non-empty 1-D array, got shape {t.shape}")
    if u.shape[0] != t.size or u.ndim not in (1, 2):
        raise ValueError(
            f"command must have shape (N,) or (N, n_blades) with N = len(time) = {t.size}, "
            f"got {u.shape}"
        )
    dts = np.diff(t)
    if np.any(dts <= 0.0):
        raise ValueError("time must be strictly increasing")
    u2 = u.reshape(t.size, -1)
    act = PitchActuator(params, n_blades=u2.shape[1])
    act.reset(u2[0] if theta0 is None else theta0)
    out = np.empty_like(u2)
    out[0] = act.position
    for k, dt in enumerate(dts):
        act.step(float(dt), u2[k])
        out[k + 1] = act.position
    return out.reshape(u.shape)
