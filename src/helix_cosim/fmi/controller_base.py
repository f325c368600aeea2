"""Controller FMU base: the controller contract as FMI variables around a controller object.

Two ways to make a controller FMU:

* a helix-cosim strategy: an entry of the strategy registry
  (:data:`helix_cosim.contracts.STRATEGIES`); ``fmi/build.py`` generates its uniquely named
  adapter script ``helix_controller_<strategy>.py``, a :class:`StrategyControllerFmu`
  subclass that sets ``strategy``;
* your own controller: subclass :class:`ContractControllerFmu`, list extra parameters in
  ``extra_parameters`` and implement :meth:`ContractControllerFmu.compute`; build it with
  ``helix_cosim.fmi.build.build_fmu``. The turbine and the orchestrator only need the contract
  names (docs/interfaces.md, "Controller FMUs"), so it replaces any of ours by swapping the FMU
  path.
"""

from __future__ import annotations

import math
from typing import ClassVar

from helix_cosim import contracts
from helix_cosim.config import field_docs
from helix_cosim.control.controller import (
    OUTPUT_NAMES,
    ControllerConfig,
    Measurements,
    WindTurbineController,
)
from helix_cosim.control.strategies import STRATEGIES, make_strategy
from helix_cosim.fmi.base import HelixFmuBase, VariableSpec
from helix_cosim.turbine.data import operating_curve_columns, turbine_scalar


def _curve_rotor_speed(wind_speed: float) -> float:
    """Rotor speed [rad/s] of the reference operating curve at one of its wind speeds [m/s]."""
    curve = operating_curve_columns()
    rpm = curve["rotor_speed_rpm_hs2"][curve["wind_speed_mps"].index(wind_speed)]
    return rpm * 2.0 * math.pi / 60.0


# Operating point of the DTU 10 MW at 9 m/s (reference curve: 7.2247 rpm), used as input
# start values so that a controller FMU simulated alone answers a realistic state.
_START_WIND_SPEED = 9.0  # m/s
_ROTOR_SPEED_9MS = _curve_rotor_speed(_START_WIND_SPEED)  # rad/s
_GEARBOX = turbine_scalar("gearbox_ratio")

CONTRACT_INPUTS: tuple[VariableSpec, ...] = (
    VariableSpec("azimuth", "input", "rad", "blade-1 azimuth, 0 = up, in rotation direction"),
    VariableSpec("rotor_speed", "input", "rad/s", "rotor (low-speed shaft) speed",
                 _ROTOR_SPEED_9MS, display_unit="rpm"),
    VariableSpec("generator_speed", "input", "rad/s", "generator (high-speed shaft) speed",
                 _GEARBOX * _ROTOR_SPEED_9MS, display_unit="rpm"),
    *(VariableSpec(f"blade_pitch_{b}", "input", "rad", f"measured pitch of blade {b}")
      for b in (1, 2, 3)),
    *(VariableSpec(f"root_moment_oop_{b}", "input", "N.m",
                   f"out-of-plane root bending moment of blade {b}") for b in (1, 2, 3)),
    VariableSpec("wind_speed", "input", "m/s", "wind speed (information only)",
                 _START_WIND_SPEED),
)

CONTRACT_OUTPUTS: tuple[VariableSpec, ...] = (
    *(VariableSpec(f"pitch_command_{b}", "output", "rad", f"pitch demand of blade {b}")
      for b in (1, 2, 3)),
    VariableSpec("generator_torque_command", "output", "N.m",
                 "generator torque demand (high-speed shaft)"),
)

DIAGNOSTIC_OUTPUTS: tuple[VariableSpec, ...] = (
    VariableSpec("tilt_moment_filtered", "output", "N.m",
                 "MBC tilt moment (2/3 sum cos(psi_b) M_b), low-pass filtered"),
    VariableSpec("yaw_moment_filtered", "output", "N.m",
                 "MBC yaw moment (2/3 sum sin(psi_b) M_b), low-pass filtered"),
    VariableSpec("pitch_collective", "output", "rad", "collective pitch (regulator + offset)"),
    VariableSpec("pitch_tilt", "output", "rad", "fixed-frame tilt pitch into the inverse MBC"),
    VariableSpec("pitch_yaw", "output", "rad", "fixed-frame yaw pitch into the inverse MBC"),
    VariableSpec("generator_speed_filtered", "output", "rad/s", "low-pass generator speed",
                 display_unit="rpm"),
)

STRATEGY_PARAMETER_UNITS: dict[str, tuple[str, str]] = {
    "pitch_offset": ("rad", "static collective pitch offset (derating)"),
    "amplitude": ("rad", "excitation amplitude (DIC: collective; helix: tilt/yaw and blade)"),
    "strouhal": ("1", "Strouhal number St = f_e D / U"),
    "reference_wind_speed": ("m/s", "wind speed U in f_e = St U / D"),
    "rotor_diameter": ("m", "rotor diameter D in f_e = St U / D"),
    "azimuth_offset": ("rad", "helix compensation: added to the azimuth in the inverse MBC"),
    "amplitude_gain": ("1", "helix compensation: multiplies the amplitude"),
    # helix_closed_loop (docs/control.md, "Closed-loop helix")
    "direction": ("1", "closed-loop helix: 1 = CCW (blade pitch at f_r + f_e), -1 = CW"),
    "moment_amplitude": ("N.m", "closed-loop helix: reference amplitude of the MBC tilt/yaw "
                         "moments"),
    "moment_phase": ("rad", "closed-loop helix: reference phase (tilt = A sin(w_e t + phase))"),
    "moment_sensitivity": ("N.m.s2/rad3", "closed-loop helix: dM/dtheta / rotor speed^2 "
                           "(gain schedule)"),
    "kp": ("1", "closed-loop helix: proportional gain (normalised by dM/dtheta)"),
    "ki": ("Hz", "closed-loop helix: helix-frame integral gain (normalised)"),
    "kf": ("Hz", "closed-loop helix: fixed-frame integral gain (normalised)"),
    "fixed_phase": ("rad", "closed-loop helix: turn of the fixed-frame integrator gain"),
    "antiwindup_gain": ("Hz", "closed-loop helix: back-calculation anti-windup gain"),
    "filter_frequency": ("Hz", "closed-loop helix: helix-frame moment low-pass corner"),
    "filter_damping": ("1", "closed-loop helix: helix-frame moment low-pass damping"),
    "actuator_frequency": ("Hz", "closed-loop helix: actuator natural frequency assumed by the "
                           "phase compensation"),
    "actuator_damping": ("1", "closed-loop helix: actuator damping assumed by the phase "
                         "compensation"),
    "loop_delay": ("s", "closed-loop helix: delay beyond half a step (dead time, "
                   "communication)"),
    "max_pitch_rate": ("rad/s", "closed-loop helix: blade pitch command rate limit (0: none)"),
    "feedforward": ("1", "closed-loop helix: 1 = add the open-loop pitch of the reference, "
                    "0 = feedback only"),
}

#: extra outputs of a feedback strategy's FMU (its ``diagnostics()``)
CLOSED_LOOP_OUTPUTS: tuple[VariableSpec, ...] = (
    VariableSpec("tilt_moment_reference", "output", "N.m",
                 "closed-loop helix: reference MBC tilt moment"),
    VariableSpec("yaw_moment_reference", "output", "N.m",
                 "closed-loop helix: reference MBC yaw moment"),
    VariableSpec("helix_moment_error", "output", "N.m",
                 "closed-loop helix: |reference - filtered moment| in the helix frame"),
    VariableSpec("helix_integrator", "output", "rad",
                 "closed-loop helix: magnitude of the helix-frame integrator"),
    VariableSpec("fixed_integrator", "output", "rad",
                 "closed-loop helix: magnitude of the fixed-frame integrator"),
    VariableSpec("pitch_shortfall", "output", "rad",
                 "closed-loop helix: |limited - demanded| fixed-frame pitch (anti-windup)"),
)

#: FMU start values of the strategies' required parameters
STRATEGY_PARAMETER_STARTS = {"pitch_offset": math.radians(1.0), "amplitude": math.radians(2.5)}


class ContractControllerFmu(HelixFmuBase):
    """The controller contract as FMI variables; subclasses implement :meth:`compute`."""

    fmu_description = "helix-cosim controller (controller contract of docs/interfaces.md)"
    extra_parameters: ClassVar[tuple[VariableSpec, ...]] = ()
    extra_outputs: ClassVar[tuple[VariableSpec, ...]] = ()

    default_experiment_times = (0.0, 200.0, 0.05)

    @classmethod
    def variable_specs(cls) -> list[VariableSpec]:
        return [*CONTRACT_INPUTS, *CONTRACT_OUTPUTS, *cls.extra_outputs, *cls.extra_parameters]

    def measurements(self) -> dict[str, float]:
        """Current inputs by contract name."""
        return {s.name: self.value(s.name) for s in CONTRACT_INPUTS}

    def parameters(self) -> dict[str, float]:
        return {s.name: self.value(s.name) for s in self.variable_specs()
                if s.causality == "parameter"}

    def compute(self, t: float, dt: float, inputs: dict[str, float]) -> dict[str, float]:
        """Return the outputs (at least the contract outputs) for [t, t + dt). ``dt`` is 0 at
        initialisation."""
        raise NotImplementedError

    def _initialize(self) -> None:
        self._model = True
        self.write_outputs(self.compute(self.initial_time(), 0.0, self.measurements()))

    def initial_time(self) -> float:
        """The time the controller starts at [s]: fmi2SetupExperiment's start time (0 for a
        cold start; the fork time when a run forks from a restart file, docs/cosim.md)."""
        return self._start_time if self._start_time is not None else 0.0

    def _step(self, t: float, h: float) -> None:
        self.write_outputs(self.compute(t, h, self.measurements()))


#: every strategy's extra output by name (the registry lists the names per strategy)
STRATEGY_OUTPUTS: dict[str, VariableSpec] = {s.name: s for s in CLOSED_LOOP_OUTPUTS}


class StrategyControllerFmu(ContractControllerFmu):
    """Our controller (``helix_cosim.control``) with one pitch strategy; its extra outputs
    are those the strategy's registry entry names."""

    strategy: ClassVar[str] = contracts.DEFAULT_STRATEGY

    @classmethod
    def strategy_outputs(cls) -> tuple[VariableSpec, ...]:
        """The extra outputs of the strategy (its ``diagnostics()``)."""
        return tuple(STRATEGY_OUTPUTS[name]
                     for name in contracts.strategy_entry(cls.strategy).extra_outputs)

    @classmethod
    def variable_specs(cls) -> list[VariableSpec]:
        defaults = ControllerConfig()
        config = [VariableSpec(name, "parameter", unit, text, start=getattr(defaults, name))
                  for name, (unit, text) in field_docs(ControllerConfig).items()]
        spec = STRATEGIES[cls.strategy]
        starts = {**STRATEGY_PARAMETER_STARTS, **spec.optional}
        strategy = [VariableSpec(name, "parameter", *STRATEGY_PARAMETER_UNITS[name],
                                 start=starts[name], tunable=False)
                    for name in spec.allowed]
        return [*CONTRACT_INPUTS, *CONTRACT_OUTPUTS, *DIAGNOSTIC_OUTPUTS,
                *cls.strategy_outputs(), *cls.extra_outputs, *config, *strategy]

    def _initialize(self) -> None:
        config = ControllerConfig.from_dict(
            {name: self.value(name) for name in ControllerConfig.field_names()})
        strategy = make_strategy(
            self.strategy, {name: self.value(name) for name in STRATEGIES[self.strategy].allowed})
        self._model = WindTurbineController(config, strategy)
        self._model.reset(self.initial_time(), Measurements.from_fmi(self.measurements()))
        self.write_outputs(self._model.outputs())

    def _step(self, t: float, h: float) -> None:
        self._model.step(t, h, Measurements.from_fmi(self.measurements()))
        self.write_outputs(self._model.outputs())


assert set(OUTPUT_NAMES) == {s.name for s in (*CONTRACT_OUTPUTS, *DIAGNOSTIC_OUTPUTS)}
assert tuple(s.name for s in CONTRACT_INPUTS) == contracts.CONTROLLER_INPUTS
assert tuple(s.name for s in CONTRACT_OUTPUTS) == contracts.CONTROLLER_OUTPUTS
