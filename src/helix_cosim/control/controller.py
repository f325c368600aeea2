"""The complete wind-turbine controller that the controller FMU adapters wrap.

Per step (commands valid on [t, t + dt), computed from the measurements at t)::

    omega_f          = LP2_speed(generator_speed)                     [rad/s]
    (M_tilt, M_yaw)  = LP2_moment(MBC_forward(root_moment_oop, psi))   [N m], diagnostics
    Q_gen            = torque_law(omega_f)                            [N m, HSS]
    theta_PI         = pitch_regulator(omega_f)                       [rad]
    (c, tilt, yaw)   = strategy.signals(t)                            [rad]
    theta_b          = clip(theta_PI + c + MBC_inverse(0, tilt, yaw, strategy.mbc_azimuth(psi)),
                            min_pitch, max_pitch)

The pitch commands are held over the step (zero-order hold), which delays them by dt/2 on
average: at blade level a phase lag of 2 pi (f_r +- f_e) dt / 2, for the helix the same as an
azimuth error of omega_r dt / 2; the strategy's ``azimuth_offset`` is where a compensation goes.

Feedback strategies (``helix_closed_loop``) also have ``update``: before ``signals`` it gets
the measurements (azimuth, root moments, filtered rotor speed omega_f / G) and the room the
pitch range leaves around the collective command, and after the limits ``realised`` gets the
blade commands that go out (its anti-windup). Such a strategy
may set ``command_rate_limit`` [rad/s]: the blade commands then change by at most that rate
times dt per step (before the position clip), so that the strategy knows what the actuator
can follow.

All state lives in the instance (no module-level state), and the object pickles, so an FMU
adapter can save/restore it and several instances can run in one process.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from helix_cosim.config import described, from_dict
from helix_cosim.control.filters import LowPassSecondOrder
from helix_cosim.control.mbc import N_BLADES, mbc_forward, mbc_inverse
from helix_cosim.control.pitch_regulator import CollectivePitchRegulator
from helix_cosim.control.strategies import PitchStrategy
from helix_cosim.control.torque import GeneratorTorqueLaw
from helix_cosim.turbine.data import turbine_scalar

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm

# DTU 10 MW numbers from the turbine data (data/dtu10mw/turbine.toml, SI; the source keys in
# brackets name the files under its [sources], docs/control.md).
DTU_GEARBOX_RATIO = turbine_scalar("gearbox_ratio")  # [sowfa] GBRatio = 50
DTU_K_OPT_LSS = turbine_scalar("k_opt")  # N m/(rad/s)^2 [hawc2_v9] dtu_we_controller K_opt
DTU_RATED_POWER = turbine_scalar("rated_power")  # W electrical [hawc2_v9], 10 MW
DTU_GENERATOR_EFFICIENCY = turbine_scalar("generator_efficiency")  # [hawc2_v9] 0.94
# rad/s, 50 x 9.6 rpm [sowfa_hist]: not turbine.toml's rated_rotor_speed (1.005 rad/s from
# hawc2_v9, 0.16 % lower); the torque law's rated point since the first controller version
DTU_RATED_GENERATOR_SPEED = 480.0 * RPM
DTU_MIN_ROTOR_SPEED = turbine_scalar("min_rotor_speed")  # rad/s = 6 rpm [hawc2_v9]
# N m on the LSS [hawc2_v9] max_gen_torque 15.6e6 = the HSS maximum x the gear ratio
DTU_MAX_TORQUE_LSS = turbine_scalar("max_generator_torque") * DTU_GEARBOX_RATIO
DTU_PITCH_KP = turbine_scalar("pitch_kp")  # rad/(rad/s) on the LSS speed error [hawc2_v9]
DTU_PITCH_KI = turbine_scalar("pitch_ki")  # rad/rad [hawc2_v9]
DTU_KK1 = turbine_scalar("pitch_gain_schedule_kk1")  # rad (11.4 deg) [hawc2_v9]
DTU_KK2 = turbine_scalar("pitch_gain_schedule_kk2")  # rad^2 (402.9 deg^2) [hawc2_v9]
DTU_TORQUE_KP_LSS = turbine_scalar("torque_kp")  # N m/(rad/s) [hawc2_v9] region 1.5 PI
DTU_TORQUE_KI_LSS = turbine_scalar("torque_ki")  # N m/rad [hawc2_v9] torque_Ki
DTU_SPEED_FILTER_FREQUENCY = turbine_scalar("generator_speed_filter_frequency")  # Hz 0.4
DTU_SPEED_FILTER_DAMPING = turbine_scalar("generator_speed_filter_damping")  # - 0.7
# rad, the actuator's range (-5..90 deg) [hawc2_v9] servo_with_limits
DTU_MIN_PITCH = turbine_scalar("actuator_min_position")
DTU_MAX_PITCH = turbine_scalar("actuator_max_position")

# MBC moment filter (diagnostics and future closed-loop helix): 2nd-order Butterworth at
# 0.08 Hz. At f_e = 0.0126 Hz (St 0.25, 9 m/s) its phase lag is 12.9 deg (a 2.8 s delay) and
# the gain 0.9997; at 3P = 0.36 Hz (f_r = 0.12 Hz at 9 m/s) the gain is 0.049 (-26 dB), at
# the rated 3P of 0.48 Hz 0.028 (-31 dB). A lower corner attenuates more but lags more
# (0.05 Hz: 21 deg); the tuning module may replace this default by an optimised one.
DEFAULT_MOMENT_FILTER_FREQUENCY = 0.08  # Hz
DEFAULT_MOMENT_FILTER_DAMPING = 1.0 / math.sqrt(2.0)  # -

OUTPUT_NAMES: tuple[str, ...] = (
    "pitch_command_1",
    "pitch_command_2",
    "pitch_command_3",
    "generator_torque_command",
    "tilt_moment_filtered",
    "yaw_moment_filtered",
    "pitch_collective",
    "pitch_tilt",
    "pitch_yaw",
    "generator_speed_filtered",
)


@dataclass
class ControllerConfig:
    """Controller parameters, SI units; speeds [rad/s], torques [N m], angles [rad].

    Defaults are the DTU 10 MW values (sources in the module constants above).

    gearbox_ratio [-]; k_opt_lss region-2 gain on the LSS [N m/(rad/s)^2]; rated_power
    electrical [W]; generator_efficiency [-]; rated_generator_speed [rad/s, HSS];
    min_rotor_speed [rad/s, LSS]; fine_pitch, min_pitch, max_pitch [rad]; pitch_kp
    [rad/(rad/s)] and pitch_ki [rad/rad] on the LSS speed error; gain_schedule_kk1 [rad],
    gain_schedule_kk2 [rad^2]; torque_kp [N m/(rad/s)], torque_ki [N m/rad] region-1.5 PI on the
    LSS; moment_filter_frequency, speed_filter_frequency [Hz]; *_damping [-]; max_torque [N m,
    HSS] (15.6e6 N m on the LSS / 50).
    """

    gearbox_ratio: float = described(
        DTU_GEARBOX_RATIO, unit="1",
        description="gearbox ratio")
    k_opt_lss: float = described(
        DTU_K_OPT_LSS, unit="N.m.s2/rad2",
        description="region-2 torque gain K on the low-speed shaft")
    rated_power: float = described(
        DTU_RATED_POWER, unit="W",
        description="rated electrical power")
    generator_efficiency: float = described(
        DTU_GENERATOR_EFFICIENCY, unit="1",
        description="generator efficiency used by the torque law")
    rated_generator_speed: float = described(
        DTU_RATED_GENERATOR_SPEED, unit="rad/s",
        description="rated generator speed")
    min_rotor_speed: float = described(
        DTU_MIN_ROTOR_SPEED, unit="rad/s",
        description="minimum rotor speed (region 1.5)")
    fine_pitch: float = described(
        0.0, unit="rad",
        description="fine pitch (below rated)")
    min_pitch: float = described(
        DTU_MIN_PITCH, unit="rad",
        description="lowest pitch command")
    max_pitch: float = described(
        DTU_MAX_PITCH, unit="rad",
        description="highest pitch command")
    pitch_kp: float = described(
        DTU_PITCH_KP, unit="s",
        description="pitch PI proportional gain, rad per rad/s of LSS speed error")
    pitch_ki: float = described(
        DTU_PITCH_KI, unit="1",
        description="pitch PI integral gain, rad per rad of integrated LSS speed error")
    gain_schedule_kk1: float = described(
        DTU_KK1, unit="rad",
        description="pitch gain schedule KK1")
    gain_schedule_kk2: float = described(
        DTU_KK2, unit="rad2",
        description="pitch gain schedule KK2")
    torque_kp: float = described(
        DTU_TORQUE_KP_LSS, unit="N.m.s/rad",
        description="region-1.5 torque PI proportional gain (LSS)")
    torque_ki: float = described(
        DTU_TORQUE_KI_LSS, unit="N.m/rad",
        description="region-1.5 torque PI integral gain (LSS)")
    moment_filter_frequency: float = described(
        DEFAULT_MOMENT_FILTER_FREQUENCY, unit="Hz",
        description="corner frequency of the MBC moment low-pass")
    moment_filter_damping: float = described(
        DEFAULT_MOMENT_FILTER_DAMPING, unit="1",
        description="damping ratio of the MBC moment low-pass")
    speed_filter_frequency: float = described(
        DTU_SPEED_FILTER_FREQUENCY, unit="Hz",
        description="corner frequency of the generator-speed low-pass")
    speed_filter_damping: float = described(
        DTU_SPEED_FILTER_DAMPING, unit="1",
        description="damping ratio of the generator-speed low-pass")
    max_torque: float = described(
        DTU_MAX_TORQUE_LSS / DTU_GEARBOX_RATIO, unit="N.m",
        description="maximum generator torque (HSS)")

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"ControllerConfig.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"ControllerConfig.{f.name} must be finite, got {value!r}")
            setattr(self, f.name, float(value))
        if not self.min_pitch <= self.fine_pitch < self.max_pitch:
            raise ValueError(
                "ControllerConfig needs min_pitch <= fine_pitch < max_pitch, got "
                f"{self.min_pitch}, {self.fine_pitch}, {self.max_pitch}"
            )
        for name in (
            "moment_filter_frequency",
            "speed_filter_frequency",
            "moment_filter_damping",
            "speed_filter_damping",
        ):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"ControllerConfig.{name} must be > 0")
        if self.rated_generator_speed <= self.gearbox_ratio * self.min_rotor_speed:
            raise ValueError(
                "ControllerConfig.rated_generator_speed must exceed gearbox_ratio x min_rotor_speed"
            )
        # The remaining ranges are checked by the torque law and pitch regulator.
        self.torque_law()
        self.pitch_regulator()

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ControllerConfig:
        """Config from a mapping of field names to SI values; unknown keys raise ValueError."""
        return from_dict(cls, values, "ControllerConfig")

    @classmethod
    def from_turbine(cls, props: Any = None) -> ControllerConfig:
        """Config for a turbine; ``None`` gives the DTU 10 MW defaults.

        ``props`` may be a mapping or an object (e.g. from
        ``helix_cosim.turbine.properties.load_turbine()``); every ControllerConfig field name
        it provides (as key or attribute) overrides the default, other entries are ignored.
        """
        if props is None:
            return cls()
        overrides: dict[str, Any] = {}
        for name in cls.field_names():
            if isinstance(props, Mapping):
                if name in props:
                    overrides[name] = props[name]
            elif hasattr(props, name):
                overrides[name] = getattr(props, name)
        return cls(**overrides)

    def torque_law(self) -> GeneratorTorqueLaw:
        """A fresh generator torque law with these parameters."""
        return GeneratorTorqueLaw(
            gearbox_ratio=self.gearbox_ratio,
            k_opt_lss=self.k_opt_lss,
            rated_power=self.rated_power,
            generator_efficiency=self.generator_efficiency,
            min_rotor_speed=self.min_rotor_speed,
            max_torque=self.max_torque,
            kp_lss=self.torque_kp,
            ki_lss=self.torque_ki,
        )

    def pitch_regulator(self) -> CollectivePitchRegulator:
        """A fresh collective pitch regulator with these parameters."""
        return CollectivePitchRegulator(
            gearbox_ratio=self.gearbox_ratio,
            rated_generator_speed=self.rated_generator_speed,
            kp=self.pitch_kp,
            ki=self.pitch_ki,
            kk1=self.gain_schedule_kk1,
            kk2=self.gain_schedule_kk2,
            fine_pitch=self.fine_pitch,
            max_pitch=self.max_pitch,
        )


@dataclass
class Measurements:
    """Controller inputs at one instant (names and units as the controller FMU inputs).

    azimuth [rad, blade 1, 0 = up], rotor_speed [rad/s, LSS], generator_speed [rad/s, HSS],
    blade_pitch (3,) [rad], root_moment_oop (3,) [N m], wind_speed [m/s, unused by the laws].
    """

    azimuth: float
    rotor_speed: float
    generator_speed: float
    blade_pitch: NDArray[np.float64] = field(default_factory=lambda: np.zeros(N_BLADES))
    root_moment_oop: NDArray[np.float64] = field(default_factory=lambda: np.zeros(N_BLADES))
    wind_speed: float = 0.0

    def __post_init__(self) -> None:
        for name in ("azimuth", "rotor_speed", "generator_speed", "wind_speed"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"Measurements.{name} must be finite, got {value!r}")
            setattr(self, name, value)
        for name in ("blade_pitch", "root_moment_oop"):
            array = np.asarray(getattr(self, name), dtype=float)
            if array.shape != (N_BLADES,) or not np.all(np.isfinite(array)):
                raise ValueError(
                    f"Measurements.{name} must be {N_BLADES} finite values, got {array!r}"
                )
            setattr(self, name, array)

    @classmethod
    def from_fmi(cls, values: Mapping[str, float]) -> Measurements:
        """From FMI input names (``azimuth``, ``blade_pitch_1..3``, ``root_moment_oop_1..3``,
        ...); ``wind_speed`` is optional."""
        try:
            return cls(
                azimuth=values["azimuth"],
                rotor_speed=values["rotor_speed"],
                generator_speed=values["generator_speed"],
                blade_pitch=np.array([values[f"blade_pitch_{b}"] for b in (1, 2, 3)]),
                root_moment_oop=np.array([values[f"root_moment_oop_{b}"] for b in (1, 2, 3)]),
                wind_speed=values.get("wind_speed", 0.0),
            )
        except KeyError as exc:
            raise ValueError(f"Measurements.from_fmi: missing input {exc.args[0]!r}") from exc


class WindTurbineController:
    """Torque law + collective pitch regulator + pitch strategy + MBC filters."""

    def __init__(self, config: ControllerConfig, strategy: PitchStrategy) -> None:
        if not isinstance(config, ControllerConfig):
            raise ValueError("config must be a ControllerConfig")
        if not callable(getattr(strategy, "signals", None)):
            raise ValueError("strategy must provide signals(t) (see PitchStrategy)")
        self.config = config
        self.strategy = strategy
        self._torque_law = config.torque_law()
        self._pitch_regulator = config.pitch_regulator()
        self._dt: float | None = None
        self._speed_filter: LowPassSecondOrder | None = None
        self._moment_filter: LowPassSecondOrder | None = None
        self._initialised = False
        self._t = 0.0
        self._speed_filtered = 0.0
        self._moments_filtered = np.zeros(2)
        self._torque = 0.0
        self._signals = (0.0, 0.0, 0.0)
        self._pitch_pi = config.fine_pitch
        self._pitch_commands = np.full(N_BLADES, config.fine_pitch)

    # ------------------------------------------------------------------ public API
    def reset(self, t: float, m: Measurements) -> None:
        """Initialise at time t [s] to the steady state of the measurements ``m``.

        Filters start at the current values, the torque law on its steady curve, and the pitch
        regulator's integrator at the measured mean pitch minus the strategy's collective
        offset (so a turbine started at its above-rated pitch does not jump). The outputs are
        valid afterwards.
        """
        self._t = float(t)
        self._speed_filtered = m.generator_speed
        _, tilt, yaw = mbc_forward(m.root_moment_oop, m.azimuth)
        self._moments_filtered = np.array([tilt, yaw])
        self._torque = self._torque_law.reset(self._speed_filtered)
        collective_offset = self._strategy_signals(t)[0]
        self._pitch_pi = self._pitch_regulator.reset(
            float(np.mean(m.blade_pitch)) - collective_offset
        )
        if self._feedback:
            self.strategy.reset(t, m.azimuth, m.root_moment_oop, self._rotor_speed_filtered,
                                self._pitch_room(collective_offset))
        self._signals = self._strategy_signals(t)
        if self._dt is not None:
            self._make_filters(self._dt)
        self._update_pitch_commands(m.azimuth)
        self._initialised = True

    def step(self, t: float, dt: float, m: Measurements) -> None:
        """Compute the commands valid on [t, t + dt) from the measurements at t.

        The first call without a prior :meth:`reset` resets at t. The filters are designed for
        the first dt; if dt changes they are re-discretised and restarted at their last
        outputs (an approximation that only matters for a short final step).
        """
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if not self._initialised:
            self.reset(t, m)
        if self._dt is None or abs(dt - self._dt) > 1e-9 * self._dt:
            self._make_filters(dt)
        assert self._speed_filter is not None and self._moment_filter is not None
        self._t = float(t)
        self._speed_filtered = float(self._speed_filter.step(m.generator_speed))
        _, tilt, yaw = mbc_forward(m.root_moment_oop, m.azimuth)
        self._moments_filtered = np.asarray(self._moment_filter.step(np.array([tilt, yaw])))
        self._torque = self._torque_law.step(self._speed_filtered, dt)
        self._pitch_pi = self._pitch_regulator.step(self._speed_filtered, dt)
        if self._feedback:
            self.strategy.update(t, dt, m.azimuth, m.root_moment_oop, self._rotor_speed_filtered,
                                 self._pitch_room(self._signals[0]))
        self._signals = self._strategy_signals(t)
        self._update_pitch_commands(m.azimuth, dt)
        if self._feedback:
            self.strategy.realised(self._pitch_commands, self._mbc_azimuth(m.azimuth), dt)

    def outputs(self) -> dict[str, float]:
        """Controller outputs by FMI name (docs/interfaces.md), SI units; a strategy with
        ``diagnostics()`` adds its own."""
        collective, tilt, yaw = self._signals
        extra = self.strategy.diagnostics() if callable(
            getattr(self.strategy, "diagnostics", None)) else {}
        return {
            "pitch_command_1": float(self._pitch_commands[0]),
            "pitch_command_2": float(self._pitch_commands[1]),
            "pitch_command_3": float(self._pitch_commands[2]),
            "generator_torque_command": float(self._torque),
            "tilt_moment_filtered": float(self._moments_filtered[0]),
            "yaw_moment_filtered": float(self._moments_filtered[1]),
            "pitch_collective": float(self._pitch_pi + collective),
            "pitch_tilt": float(tilt),
            "pitch_yaw": float(yaw),
            "generator_speed_filtered": float(self._speed_filtered),
            **{name: float(value) for name, value in extra.items()},
        }

    @property
    def pitch_commands(self) -> NDArray[np.float64]:
        """Blade pitch commands (3,) [rad], a copy."""
        return self._pitch_commands.copy()

    # ------------------------------------------------------------------ internals
    def _strategy_signals(self, t: float) -> tuple[float, float, float]:
        collective, tilt, yaw = self.strategy.signals(t)
        return float(collective), float(tilt), float(yaw)

    def _mbc_azimuth(self, azimuth: float) -> float:
        shift = getattr(self.strategy, "mbc_azimuth", None)
        return float(shift(azimuth)) if callable(shift) else azimuth

    @property
    def _feedback(self) -> bool:
        return callable(getattr(self.strategy, "update", None))

    def _pitch_room(self, collective_offset: float) -> tuple[float, float]:
        """(theta_c - min_pitch, max_pitch - theta_c) [rad] around the collective command."""
        collective = self._pitch_pi + collective_offset
        return collective - self.config.min_pitch, self.config.max_pitch - collective

    @property
    def _rotor_speed_filtered(self) -> float:
        """Filtered generator speed referred to the rotor [rad/s]."""
        return self._speed_filtered / self.config.gearbox_ratio

    def _update_pitch_commands(self, azimuth: float, dt: float | None = None) -> None:
        """Blade commands from the signals; ``dt`` [s] given: the strategy's rate limit acts
        (relative to the previous commands), then the position limits."""
        collective, tilt, yaw = self._signals
        blades = mbc_inverse(self._pitch_pi + collective, tilt, yaw, self._mbc_azimuth(azimuth))
        rate = getattr(self.strategy, "command_rate_limit", None)
        if rate is not None and dt is not None:
            previous = self._pitch_commands
            blades = np.clip(blades, previous - rate * dt, previous + rate * dt)
        self._pitch_commands = np.clip(blades, self.config.min_pitch, self.config.max_pitch)

    def _make_filters(self, dt: float) -> None:
        cfg = self.config
        self._dt = dt
        self._speed_filter = LowPassSecondOrder(
            dt, cfg.speed_filter_frequency, cfg.speed_filter_damping
        )
        self._speed_filter.reset(self._speed_filtered)
        self._moment_filter = LowPassSecondOrder(
            dt, cfg.moment_filter_frequency, cfg.moment_filter_damping, n_channels=2
        )
        self._moment_filter.reset(self._moments_filtered)
