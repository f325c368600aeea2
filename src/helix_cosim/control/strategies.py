"""Open-loop pitch strategies: fixed-frame pitch signals as functions of time.

Every strategy returns (collective offset, tilt, yaw) [rad] at time t [s]; the controller adds
the collective offset to the speed regulator's pitch and maps tilt and yaw to the blades with
the inverse MBC (see ``mbc.py``) at the azimuth returned by ``mbc_azimuth``.

Signals (docs/method.md; Frederik et al. 2020, Wind Energy 23:1739), omega_e = 2 pi f_e,
f_e = St U / D:

* greedy: (0, 0, 0)
* sic (static induction control, derating): (pitch_offset, 0, 0)
* dic (dynamic induction control): (A sin(omega_e t), 0, 0)
* helix_ccw: (0, A sin(omega_e t), A cos(omega_e t)), so theta_b = A sin(psi_b + omega_e t):
  blade pitch at f_r + f_e
* helix_cw: (0, A sin(omega_e t), -A cos(omega_e t)), so theta_b = A sin(omega_e t - psi_b):
  blade pitch at |f_r - f_e|

For the helix, ``amplitude_gain`` multiplies A and ``azimuth_offset`` is added to the measured
azimuth before the inverse MBC: the compensation for actuator lag and communication delay that
``helix_cosim.tuning`` computes (defaults 1 and 0 = none).

``helix_closed_loop`` is a feedback strategy (``helix_closed_loop.py``): its tilt/yaw pitch
makes the measured tilt/yaw moments track a reference rotating at f_e.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

from helix_cosim import contracts
from helix_cosim.control import helix_closed_loop as _cl
from helix_cosim.turbine.data import turbine_scalar

DEFAULT_STROUHAL = 0.25  # baseline St of the helix study (docs/method.md)
DEFAULT_REFERENCE_WIND_SPEED = 9.0  # m/s, Case I/II hub-height wind (docs/method.md)
DEFAULT_ROTOR_DIAMETER = turbine_scalar("rotor_diameter")  # m, DTU 10 MW (turbine.toml)
HELIX_DIRECTIONS = ("ccw", "cw")


@runtime_checkable
class PitchStrategy(Protocol):
    """What the controller needs from a pitch strategy."""

    name: str

    def signals(self, t: float) -> tuple[float, float, float]:
        """(collective offset, tilt, yaw) [rad] at time t [s]."""
        ...

    def mbc_azimuth(self, azimuth: float) -> float:
        """Azimuth [rad] to use in the inverse MBC for a measured blade-1 azimuth [rad]."""
        ...


def excitation_frequency(strouhal: float, wind_speed: float, rotor_diameter: float) -> float:
    """Excitation frequency f_e = St U / D [Hz] (St [-], U [m/s], D [m])."""
    _check_positive("strouhal", strouhal)
    _check_positive("wind_speed", wind_speed)
    _check_positive("rotor_diameter", rotor_diameter)
    return strouhal * wind_speed / rotor_diameter


@dataclass(frozen=True)
class Greedy:
    """Baseline: no pitch offset, no excitation."""

    name: ClassVar[str] = "greedy"

    def signals(self, t: float) -> tuple[float, float, float]:
        return 0.0, 0.0, 0.0

    def mbc_azimuth(self, azimuth: float) -> float:
        return azimuth


@dataclass(frozen=True)
class StaticDerating:
    """Static induction control: constant collective pitch offset ``pitch_offset`` [rad]."""

    pitch_offset: float
    name: ClassVar[str] = "sic"

    def __post_init__(self) -> None:
        _check_finite("pitch_offset", self.pitch_offset)

    def signals(self, t: float) -> tuple[float, float, float]:
        return self.pitch_offset, 0.0, 0.0

    def mbc_azimuth(self, azimuth: float) -> float:
        return azimuth


@dataclass(frozen=True)
class DynamicInduction:
    """Dynamic induction control: collective A sin(2 pi f t), A = ``amplitude`` [rad],
    f = ``frequency`` [Hz]."""

    amplitude: float
    frequency: float
    name: ClassVar[str] = "dic"

    def __post_init__(self) -> None:
        _check_non_negative("amplitude", self.amplitude)
        _check_non_negative("frequency", self.frequency)

    def signals(self, t: float) -> tuple[float, float, float]:
        return self.amplitude * math.sin(2.0 * math.pi * self.frequency * t), 0.0, 0.0

    def mbc_azimuth(self, azimuth: float) -> float:
        return azimuth


@dataclass(frozen=True)
class Helix:
    """Helix (dynamic individual pitch): tilt/yaw pitch rotating at f = ``frequency`` [Hz].

    ``amplitude`` A [rad] is each blade's pitch amplitude; ``direction`` "ccw" (blade pitch at
    f_r + f_e) or "cw" (at f_r - f_e); ``azimuth_offset`` [rad] and ``amplitude_gain`` [-] are
    the lag/delay compensation.
    """

    amplitude: float
    frequency: float
    direction: str = "ccw"
    azimuth_offset: float = 0.0
    amplitude_gain: float = 1.0

    def __post_init__(self) -> None:
        _check_non_negative("amplitude", self.amplitude)
        _check_non_negative("frequency", self.frequency)
        if self.direction not in HELIX_DIRECTIONS:
            raise ValueError(f"direction must be one of {HELIX_DIRECTIONS}, got {self.direction!r}")
        _check_finite("azimuth_offset", self.azimuth_offset)
        _check_non_negative("amplitude_gain", self.amplitude_gain)

    @property
    def name(self) -> str:  # type: ignore[override]
        return f"helix_{self.direction}"

    @property
    def effective_amplitude(self) -> float:
        """Commanded tilt/yaw amplitude amplitude_gain x A [rad]."""
        return self.amplitude_gain * self.amplitude

    def signals(self, t: float) -> tuple[float, float, float]:
        phase = 2.0 * math.pi * self.frequency * t
        a = self.effective_amplitude
        yaw_sign = 1.0 if self.direction == "ccw" else -1.0
        return 0.0, a * math.sin(phase), yaw_sign * a * math.cos(phase)

    def mbc_azimuth(self, azimuth: float) -> float:
        """Measured azimuth plus the compensation offset [rad]."""
        return azimuth + self.azimuth_offset


# ---------------------------------------------------------------------- registry
@dataclass(frozen=True)
class StrategySpec:
    """How ``make_strategy`` builds a strategy: required keys, optional keys with defaults."""

    build: Callable[[dict[str, float]], PitchStrategy]
    required: tuple[str, ...]
    optional: Mapping[str, float]

    @property
    def allowed(self) -> tuple[str, ...]:
        return self.required + tuple(self.optional)


def _excitation_from(p: Mapping[str, float]) -> float:
    return excitation_frequency(p["strouhal"], p["reference_wind_speed"], p["rotor_diameter"])


_EXCITATION_DEFAULTS = {
    "strouhal": DEFAULT_STROUHAL,
    "reference_wind_speed": DEFAULT_REFERENCE_WIND_SPEED,
    "rotor_diameter": DEFAULT_ROTOR_DIAMETER,
}
_HELIX_DEFAULTS = {**_EXCITATION_DEFAULTS, "azimuth_offset": 0.0, "amplitude_gain": 1.0}


def _helix_builder(direction: str) -> Callable[[dict[str, float]], PitchStrategy]:
    def build(p: dict[str, float]) -> PitchStrategy:
        return Helix(
            amplitude=p["amplitude"],
            frequency=_excitation_from(p),
            direction=direction,
            azimuth_offset=p["azimuth_offset"],
            amplitude_gain=p["amplitude_gain"],
        )

    return build


def _closed_loop_builder(p: dict[str, float]) -> PitchStrategy:
    values = {k: v for k, v in p.items() if k not in _EXCITATION_DEFAULTS}
    return _cl.HelixClosedLoop(_cl.HelixLoopParameters(frequency=_excitation_from(p), **values))


#: parameters of helix_closed_loop and their defaults (SI; docs/control.md)
_CLOSED_LOOP_DEFAULTS = {
    **_EXCITATION_DEFAULTS,
    "direction": 1.0,
    "moment_amplitude": _cl.DEFAULT_MOMENT_AMPLITUDE,
    "moment_phase": _cl.DEFAULT_MOMENT_PHASE,
    "moment_sensitivity": _cl.DEFAULT_MOMENT_SENSITIVITY,
    "kp": _cl.DEFAULT_KP,
    "ki": _cl.DEFAULT_KI,
    "kf": _cl.DEFAULT_KF,
    "fixed_phase": _cl.DEFAULT_FIXED_PHASE,
    "antiwindup_gain": _cl.DEFAULT_ANTIWINDUP_GAIN,
    "filter_frequency": _cl.DEFAULT_FILTER_FREQUENCY,
    "filter_damping": _cl.DEFAULT_FILTER_DAMPING,
    "actuator_frequency": _cl.DEFAULT_ACTUATOR_FREQUENCY,
    "actuator_damping": _cl.DEFAULT_ACTUATOR_DAMPING,
    "loop_delay": 0.0,
    "max_pitch_rate": _cl.DEFAULT_MAX_PITCH_RATE,
    "feedforward": 1.0,
}

#: how each strategy of the registry (:data:`helix_cosim.contracts.STRATEGIES`) is built; the
#: keys and parameters are the registry's (checked below; ROSCO, with its own FMU adapter, has
#: no builder here)
STRATEGIES: dict[str, StrategySpec] = {
    "greedy": StrategySpec(lambda p: Greedy(), (), {}),
    "sic": StrategySpec(lambda p: StaticDerating(p["pitch_offset"]), ("pitch_offset",), {}),
    "dic": StrategySpec(
        lambda p: DynamicInduction(p["amplitude"], _excitation_from(p)),
        ("amplitude",),
        _EXCITATION_DEFAULTS,
    ),
    "helix_ccw": StrategySpec(_helix_builder("ccw"), ("amplitude",), _HELIX_DEFAULTS),
    "helix_cw": StrategySpec(_helix_builder("cw"), ("amplitude",), _HELIX_DEFAULTS),
    "helix_closed_loop": StrategySpec(_closed_loop_builder, (), _CLOSED_LOOP_DEFAULTS),
}


if set(STRATEGIES) != set(contracts.CONTROL_STRATEGIES) or any(
        spec.allowed != contracts.STRATEGIES[name].parameters for name, spec in STRATEGIES.items()):
    raise RuntimeError("control.strategies.STRATEGIES and contracts.STRATEGIES disagree: give "
                      "every strategy a builder here and an entry there, with the same "
                      "parameters in the same order")


def make_strategy(name: str, params: Mapping[str, float] | None = None) -> PitchStrategy:
    """Build the strategy ``name`` from SI parameters (see ``STRATEGIES`` for the keys).

    Raises ValueError for an unknown name, an unknown or missing key, or a bad value.
    """
    if name not in STRATEGIES:
        raise ValueError(f"unknown strategy {name!r}; allowed: {sorted(STRATEGIES)}")
    spec = STRATEGIES[name]
    given = dict(params or {})
    unknown = sorted(set(given) - set(spec.allowed))
    if unknown:
        raise ValueError(
            f"strategy {name!r}: unknown parameter(s) {unknown}; allowed: {list(spec.allowed)}"
        )
    missing = [key for key in spec.required if key not in given]
    if missing:
        raise ValueError(f"strategy {name!r}: missing required parameter(s) {missing}")
    values: dict[str, float] = {**spec.optional}
    for key, value in given.items():
        try:
            values[key] = float(value)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"strategy {name!r}: parameter {key!r} must be a number") from exc
    return spec.build(values)


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")


def _check_non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
