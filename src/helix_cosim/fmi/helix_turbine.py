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
from dataclasses import replace  # noqa: E402
from typing import ClassVar  # noqa: E402

import numpy as np  # noqa: E402

from helix_cosim import contracts  # noqa: E402
from helix_cosim.config import field_docs  # noqa: E402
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

#: the items of the InflowMode enumeration (value = position: contracts.INFLOW_MODES)
INFLOW_MODE_ITEMS = (("bem", "standalone: blade elements in the scalar wind_speed"),
                     ("coupled", "actuator-point velocities from the flow unit"))
_ACT = ActuatorParameters()


def _turbine_variables(coupled_interface: bool = True) -> list[VariableSpec]:
    """The turbine FMU's variables; without ``coupled_interface`` (the bem variant) there is
    no ``inflow_mode``, no actuator grid and none of the 3 x 512 point velocities and forces."""
    v = VariableSpec
    specs = [
        *(v(f"pitch_command_{b}", "input", "rad", f"pitch demand of blade {b}") for b in (1, 2, 3)),
        v("generator_torque_command", "input", "N.m", "generator torque demand (high-speed shaft)"),
        v("wind_speed", "input", "m/s", "hub-height free wind speed (bem mode)", 9.0),
        v("azimuth", "output", "rad", "blade-1 azimuth in [0, 2 pi), 0 = up"),
        v("rotor_speed", "output", "rad/s", "rotor (low-speed shaft) speed", display_unit="rpm"),
        v("generator_speed", "output", "rad/s", "generator (high-speed shaft) speed",
          display_unit="rpm"),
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
        *((v(INFLOW_MODE, "parameter", "", "0 = bem (standalone), 1 = coupled (flow unit)",
             0, kind="enumeration", type_name="InflowMode", items=INFLOW_MODE_ITEMS),)
          if coupled_interface else ()),
        v("shear_exponent", "parameter", "1", "power-law shear exponent (bem mode)", 0.0),
        v("air_density", "parameter", "kg/m3", "air density", 1.225),
        v("initial_rotor_speed", "parameter", "rad/s", "rotor speed at t = 0", 0.3,
          display_unit="rpm"),
        v("initial_pitch", "parameter", "rad", "blade pitch at t = 0", 0.0),
        v("initial_azimuth", "parameter", "rad", "blade-1 azimuth at t = 0", 0.0),
        v("aero_max_substep", "parameter", "s", "aerodynamics re-evaluated at least this often",
          0.05),
    ]
    # the actuator's parameters, described once in ActuatorParameters' field metadata
    specs += [v(f"actuator_{name}", "parameter", unit, text, getattr(_ACT, name))
              for name, (unit, text) in field_docs(ActuatorParameters).items()]
    # whole numbers (FMI Integers): 0 or 1, checked at initialisation
    flags = [v(flag, "parameter", "", f"1 = {state} from the operating curve at the "
               f"wind_speed input (data/dtu10mw/operating_curve.csv), 0 = the parameter "
               f"{state}", 0, kind="integer") for state, flag in INITIAL_STATE_FROM_CURVE.items()]
    if not coupled_interface:
        return _with_initial_dependencies([*specs, *flags])
    specs += [
        v("n_radial", "local", "", "coupled mode: radial actuator points (a constant of the "
          "build: the grid sets the number of point variables)", N_RADIAL, kind="integer"),
        v("n_azimuthal", "local", "", "coupled mode: azimuthal actuator points (a constant of "
          "the build)", N_AZIMUTHAL, kind="integer"),
    ]
    specs += point_specs("", "input", "output", "(coupled mode)")
    # last, so that the value references of the variables above stay those of earlier builds
    specs += flags
    return _with_initial_dependencies(specs)


def _with_initial_dependencies(specs: list[VariableSpec]) -> list[VariableSpec]:
    """What the scalar outputs at t = 0 depend on: the parameters, the wind speed and the
    point velocities (the aerodynamic state), and for ``generator_power`` the torque input;
    never the pitch demands (the actuators start at rest at ``initial_pitch``). The point
    forces keep the default (every known): 1536 x 1566 dependencies would be 12 MB of XML."""
    knowns = tuple(s.name for s in specs if s.causality == "parameter"
                   or s.name == "wind_speed" or (s.causality == "input" and s.block))
    out = []
    for s in specs:
        if s.causality == "output" and not s.block:
            deps = knowns + (("generator_torque_command",) if s.name == "generator_power"
                             else ())
            s = replace(s, initial_depends=deps)
        out.append(s)
    return out


class HelixTurbine(HelixFmuBase):
    """DTU 10 MW turbine unit: ``bem`` (standalone) or ``coupled`` (actuator points exchanged
    with the flow unit, docs/interfaces.md)."""

    fmu_description = ("helix-cosim DTU 10 MW turbine: blade-element aerodynamics, "
                       "drivetrain, 2nd-order pitch actuators with limits")

    default_experiment_times = (0.0, 200.0, 0.05)
    #: False: the bem variant (HelixTurbineBem), without inflow_mode and point variables
    coupled_interface: ClassVar[bool] = True

    @classmethod
    def variable_specs(cls) -> list[VariableSpec]:
        return _turbine_variables(cls.coupled_interface)

    def _config(self) -> TurbineConfig:
        # an Enumeration: fmi2SetInteger refuses any other value; the bem variant has none
        mode = self.value(INFLOW_MODE) if self.coupled_interface else contracts.BEM_MODE
        if mode not in INFLOW_MODES:
            raise ValueError(f"{INFLOW_MODE} = {self.value(INFLOW_MODE)}: allowed "
                             f"{', '.join(f'{k} ({n})' for k, n in INFLOW_MODES.items())}")
        actuator = ActuatorParameters.from_dict({
            name: self.value(f"actuator_{name}") for name in field_docs(ActuatorParameters)})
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
