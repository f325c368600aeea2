"""Turbine FMU: DTU 10 MW rotor aerodynamics, drivetrain and pitch actuators.

Wraps :class:`helix_cosim.turbine.model.TurbineModel`. Variables and conventions:
docs/interfaces.md. Simulated alone (``fmpy simulate HelixTurbine.fmu``) with its default
inputs (9 m/s, zero generator torque, zero pitch) the rotor spins up from its initial speed.
With ``initial_rotor_speed_from_curve`` / ``initial_pitch_from_curve`` = 1 (what a scenario
sets for a state it does not give) the initial rotor speed / pitch are those of the turbine's
operating curve at the ``wind_speed`` input instead of the parameters' values.
"""

from __future__ import annotations

from helix_cosim.fmi.requirements import require

# first: a missing package is named before the imports below would fail unnamed
require("turbine", "HelixTurbine")  # contracts.TURBINE_MODEL (not imported before this)

import math  # noqa: E402

import numpy as np  # noqa: E402

from helix_cosim.contracts import (  # noqa: E402
    INFLOW_MODE,
    INFLOW_MODES,
    INITIAL_STATE_FROM_CURVE,
)
from helix_cosim.fmi.base import HelixFmuBase, VariableSpec  # noqa: E402
from helix_cosim.fmi.points import (  # noqa: E402
    N_AZIMUTHAL,
    N_RADIAL,
    force_block,
    point_rows,
    point_specs,
    velocity_block,
)
from helix_cosim.turbine.actuator import ActuatorParameters  # noqa: E402
from helix_cosim.turbine.model import TurbineConfig, TurbineModel  # noqa: E402
from helix_cosim.turbine.properties import load_turbine, operating_point  # noqa: E402

_ACT = ActuatorParameters()


def _turbine_variables() -> list[VariableSpec]:
    v = VariableSpec
    specs = [
        *(v(f"pitch_command_{b}", "input", "rad", f"pitch demand of blade {b}") for b in (1, 2, 3)),
        v("generator_torque_command", "input", "N.m", "generator torque demand (high-speed shaft)"),
        v("wind_speed", "input", "m/s", "hub-height free wind speed (bem mode)", 9.0),
        v("azimuth", "output", "rad", "blade-1 azimuth in [0, 2 pi), 0 = up"),
        v("rotor_speed", "output", "rad/s", "rotor (low-speed shaft) speed"),
        v("generator_speed", "output", "rad/s", "generator (high-speed shaft) speed"),
        *(v(f"blade_pitch_{b}", "output", "rad", f"pitch of blade {b}") for b in (1, 2, 3)),
        *(v(f"blade_pitch_rate_{b}", "output", "rad/s", f"pitch rate of blade {b}")
          for b in (1, 2, 3)),
        *(v(f"root_moment_oop_{b}", "output", "N.m",
            f"aerodynamic out-of-plane moment of blade {b} about the rotor centre")
          for b in (1, 2, 3)),
        v("aero_torque", "output", "N.m", "aerodynamic rotor torque (low-speed shaft)"),
        v("aero_power", "output", "W", "aerodynamic power"),
        v("generator_power", "output", "W", "electrical power"),
        v("thrust", "output", "N", "rotor thrust along +x (downwind)"),
        v("tilt_moment", "output", "N.m", "fixed-frame hub moment about +y: sum_b M_b cos psi_b"),
        v("yaw_moment", "output", "N.m", "fixed-frame hub moment about +z: sum_b M_b sin psi_b"),
        v("rotor_wind_speed", "output", "m/s", "rotor-averaged free wind speed"),
        v(INFLOW_MODE, "parameter", "1", "0 = bem (standalone), 1 = coupled (flow unit)", 0.0),
        v("shear_exponent", "parameter", "1", "power-law shear exponent (bem mode)", 0.0),
        v("air_density", "parameter", "kg/m3", "air density", 1.225),
        v("initial_rotor_speed", "parameter", "rad/s", "rotor speed at t = 0", 0.3),
        v("initial_pitch", "parameter", "rad", "blade pitch at t = 0", 0.0),
        v("initial_azimuth", "parameter", "rad", "blade-1 azimuth at t = 0", 0.0),
        v("aero_max_substep", "parameter", "s", "aerodynamics re-evaluated at least this often",
          0.05),
    ]
    actuator_units = {
        "natural_frequency": ("Hz", "pitch actuator natural frequency"),
        "damping_ratio": ("1", "pitch actuator damping ratio"),
        "max_rate": ("rad/s", "pitch rate limit"),
        "max_acceleration": ("rad/s2", "pitch acceleration limit"),
        "min_position": ("rad", "lower pitch stop"),
        "max_position": ("rad", "upper pitch stop"),
        "dead_time": ("s", "pitch actuator dead time"),
        "max_substep": ("s", "largest internal actuator integration step"),
    }
    for name, (unit, desc) in actuator_units.items():
        specs.append(v(f"actuator_{name}", "parameter", unit, desc, getattr(_ACT, name)))
    specs += [
        v("n_radial", "parameter", "1", "coupled mode: radial actuator points (fixed by the "
          "build)", float(N_RADIAL)),
        v("n_azimuthal", "parameter", "1", "coupled mode: azimuthal actuator points (fixed by "
          "the build)", float(N_AZIMUTHAL)),
    ]
    specs += point_specs("", "input", "output", "(coupled mode)")
    # last, so that the value references of the variables above stay those of earlier builds
    specs += [v(flag, "parameter", "1", f"1 = {state} from the operating curve at the "
                f"wind_speed input (data/dtu10mw/operating_curve.csv), 0 = the parameter "
                f"{state}", 0.0) for state, flag in INITIAL_STATE_FROM_CURVE.items()]
    return specs


class HelixTurbine(HelixFmuBase):
    """DTU 10 MW turbine unit: ``bem`` (standalone) or ``coupled`` (actuator points exchanged
    with the flow unit, docs/interfaces.md)."""

    fmu_description = ("helix-cosim DTU 10 MW turbine: blade-element aerodynamics, "
                       "drivetrain, 2nd-order pitch actuators with limits")

    default_experiment_times = (0.0, 200.0, 0.05)

    @classmethod
    def variable_specs(cls) -> list[VariableSpec]:
        return _turbine_variables()

    def _config(self) -> TurbineConfig:
        mode = int(round(self.value(INFLOW_MODE)))
        if mode not in INFLOW_MODES:
            raise ValueError(f"{INFLOW_MODE} = {self.value(INFLOW_MODE)}: allowed "
                             f"{', '.join(f'{k} ({n})' for k, n in INFLOW_MODES.items())}")
        actuator = ActuatorParameters(**{
            name: self.value(f"actuator_{name}")
            for name in ("natural_frequency", "damping_ratio", "max_rate", "max_acceleration",
                         "min_position", "max_position", "dead_time", "max_substep")
        })
        for name, fixed in (("n_radial", N_RADIAL), ("n_azimuthal", N_AZIMUTHAL)):
            if int(round(self.value(name))) != fixed:
                raise ValueError(f"{name} = {self.value(name)}: this FMU was built for "
                                 f"{fixed} (the grid sets the number of point variables)")
        return TurbineConfig(
            inflow_mode=INFLOW_MODES[mode],
            shear_exponent=self.value("shear_exponent"),
            air_density=self.value("air_density"),
            actuator=actuator,
            aero_max_substep=self.value("aero_max_substep"),
        )

    def _pitch_command(self) -> np.ndarray:
        return np.array([self.value(f"pitch_command_{b}") for b in (1, 2, 3)])

    def _initial_state(self) -> dict[str, float]:
        """Initial rotor speed [rad/s] and pitch [rad]: each the parameter's value, or with its
        ``*_from_curve`` flag 1 the operating curve's at the ``wind_speed`` input."""
        state = {name: self.value(name) for name in INITIAL_STATE_FROM_CURVE}
        flags = {name: self.value(flag) for name, flag in INITIAL_STATE_FROM_CURVE.items()}
        for name, flag in flags.items():
            if flag not in (0.0, 1.0):
                raise ValueError(f"{INITIAL_STATE_FROM_CURVE[name]} = {flag}: allowed 0 (the "
                                 f"parameter {name}), 1 (the operating curve)")
        if any(flags.values()):
            curve = dict(zip(("initial_rotor_speed", "initial_pitch"),
                             operating_point(self.value("wind_speed")), strict=True))
            state.update({name: curve[name] for name, flag in flags.items() if flag})
        return state

    def _initialize(self) -> None:
        model = TurbineModel(load_turbine("dtu10mw"), self._config())
        initial = self._initial_state()
        model.initialize(
            wind_speed=self.value("wind_speed"),
            rotor_speed=initial["initial_rotor_speed"],
            pitch=initial["initial_pitch"],
            azimuth=self.value("initial_azimuth") % (2.0 * math.pi),
            # the torque input the master set during initialisation: outputs at t = 0 are
            # those of the state and inputs the FMU has (0 standalone: no torque, no power)
            generator_torque=self.value("generator_torque_command"),
        )
        self._model = model
        self._coupled = model.config.inflow_mode == "coupled"
        if self._coupled:
            self._take_point_velocities()
        self._publish()

    def _take_point_velocities(self) -> None:
        # the model copies them (the FMI values change with the next setReal)
        self._model.set_point_velocities(*point_rows(self.block(velocity_block())))

    def _publish(self) -> None:
        self.write_outputs(self._model.outputs())
        if self._coupled:
            rows = point_rows(self.block(force_block()))
            for row, f in zip(rows, self._model.point_forces(), strict=True):
                row[:] = f  # to float64, exact

    def _step(self, t: float, h: float) -> None:
        if self._coupled:
            self._take_point_velocities()
        self._model.step(h, self._pitch_command(), self.value("generator_torque_command"),
                         self.value("wind_speed"))
        self._publish()
