"""The turbine model: aerodynamics (BEM or coupled), pitch actuators and drivetrain.

Used directly and by the turbine FMU adapter: all state lives in instance attributes (no
module-level mutable state), ``__init__`` is cheap and the rotor models are built in
:meth:`TurbineModel.initialize`.

Time stepping (:meth:`TurbineModel.step`, any dt > 0): the step is split into n equal
sub-steps h <= ``aero_max_substep``. In each sub-step the aerodynamic loads are evaluated at
the state at its start and held; the pitch actuators (their own sub-steps) and the drivetrain
are advanced by h with the commands held over the whole call. The loads at the final state are
evaluated lazily (for :meth:`outputs` or the next step) and cached until the state or an input
changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from helix_cosim.contracts import N_AZIMUTHAL, N_RADIAL
from helix_cosim.turbine.actuator import ActuatorParameters, PitchActuator
from helix_cosim.turbine.bem import DEFAULT_ELEMENTS, BEMRotor
from helix_cosim.turbine.coupled import CoupledRotor, make_actuator_grid, mbc_pitch_at_azimuth
from helix_cosim.turbine.drivetrain import Drivetrain
from helix_cosim.turbine.properties import TurbineProperties, load_turbine

INFLOW_MODES = ("bem", "coupled")

# Polar quadrature for the disk average of the shear profile (rotor_wind_speed in bem mode):
# 64 x 64 midpoint cells reproduce the exact average of a linear profile to round-off and of
# alpha = 0.2 to < 1e-6.
_DISK_QUADRATURE_N = 64


@dataclass
class TurbineConfig:
    """Model options.

    Attributes:
        inflow_mode: "bem" (standalone BEM driven by ``wind_speed``) or "coupled" (forces from
            the point velocities sampled by the flow).
        shear_exponent: power-law exponent alpha of U(z) = U_hub (z / z_hub)^alpha [-]
            (bem mode).
        air_density: [kg/m^3] (0 gives a rotor in vacuum: no aerodynamic loads).
        actuator: pitch actuator parameters.
        n_radial, n_azimuthal: actuator grid of the coupled mode.
        aero_max_substep: the loads are re-evaluated at least this often [s].
        n_elements: BEM elements per blade (bem mode).
    """

    inflow_mode: str = "bem"
    shear_exponent: float = 0.0
    air_density: float = 1.225
    actuator: ActuatorParameters = field(default_factory=ActuatorParameters)
    n_radial: int = N_RADIAL
    n_azimuthal: int = N_AZIMUTHAL
    aero_max_substep: float = 0.05
    n_elements: int = DEFAULT_ELEMENTS

    def __post_init__(self) -> None:
        if self.inflow_mode not in INFLOW_MODES:
            raise ValueError(f"inflow_mode must be one of {INFLOW_MODES}, got {self.inflow_mode!r}")
        if not math.isfinite(self.shear_exponent):
            raise ValueError(f"shear_exponent must be finite, got {self.shear_exponent!r}")
        if not (math.isfinite(self.air_density) and self.air_density >= 0.0):
            raise ValueError(f"air_density must be finite and >= 0, got {self.air_density!r}")
        if not isinstance(self.actuator, ActuatorParameters):
            raise ValueError(f"actuator must be ActuatorParameters, got {type(self.actuator)}")
        for name in ("n_radial", "n_azimuthal", "n_elements"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if not (math.isfinite(self.aero_max_substep) and self.aero_max_substep > 0.0):
            raise ValueError(f"aero_max_substep must be > 0, got {self.aero_max_substep!r}")


def disk_average_shear_factor(
    shear_exponent: float, tip_radius: float, hub_height: float, n: int = _DISK_QUADRATURE_N
) -> float:
    """Area average of (z / z_hub)^alpha over the rotor disk of radius tip_radius [-]."""
    if shear_exponent == 0.0:
        return 1.0
    dr = tip_radius / n
    r = (np.arange(n) + 0.5) * dr
    psi = 2.0 * np.pi * (np.arange(n) + 0.5) / n
    z = np.maximum(hub_height + r[:, None] * np.cos(psi)[None, :], 0.0)
    weights = np.broadcast_to(r[:, None], z.shape)
    return float(np.sum(weights * (z / hub_height) ** shear_exponent) / np.sum(weights))


class TurbineModel:
    """DTU 10 MW (or other packaged turbine) with pitch actuators and a rigid drivetrain.

    Usage: ``initialize`` once, then ``step`` repeatedly; read ``outputs``. In coupled mode,
    call ``set_point_velocities`` before a step and read ``point_forces`` after it.
    """

    def __init__(
        self, properties: TurbineProperties | None = None, config: TurbineConfig | None = None
    ) -> None:
        self.properties = properties if properties is not None else load_turbine()
        self.config = config if config is not None else TurbineConfig()
        self.time = 0.0
        self.n_blades = self.properties.n_blades
        self._initialized = False

    # ------------------------------------------------------------------ set-up
    def initialize(
        self, wind_speed: float, rotor_speed: float, pitch: float, azimuth: float = 0.0,
        generator_torque: float | None = None,
    ) -> None:
        """Build the rotor model and set the state at t = 0.

        Pitch actuators at rest at ``pitch`` [rad]; rotor at ``rotor_speed`` [rad/s] and blade-1
        ``azimuth`` [rad]. The generator torque [N m, HSS] until the first step sets it:
        ``generator_torque`` (the FMU passes its torque input, so the outputs at t = 0 are
        those of the state and inputs it has), else the one that balances the aerodynamic
        torque (steady state). Coupled mode: the point velocities start as the uniform
        ``wind_speed`` along +x (no induction) until the flow sets them.
        """
        _check_finite_nonneg("wind_speed", wind_speed)
        cfg, props = self.config, self.properties
        self._actuator = PitchActuator(cfg.actuator, n_blades=self.n_blades)
        self._actuator.reset(pitch)
        self._drivetrain = Drivetrain(
            props.drivetrain_inertia, props.gearbox_ratio, props.generator_efficiency
        )
        self._drivetrain.reset(rotor_speed, azimuth)
        self._wind_speed = float(wind_speed)
        if cfg.inflow_mode == "bem":
            self._bem = BEMRotor(props, n_elements=cfg.n_elements)
            self._shear_factor = disk_average_shear_factor(
                cfg.shear_exponent, props.tip_radius, props.hub_height
            )
        else:
            grid = make_actuator_grid(
                props.root_radius, props.tip_radius, cfg.n_radial, cfg.n_azimuthal
            )
            self._coupled = CoupledRotor(props, grid)
            shape = (grid.n_radial, grid.n_azimuthal)
            self._u = np.full(shape, float(wind_speed))
            self._v = np.zeros(shape)
            self._w = np.zeros(shape)
            # load per disk area [Pa] of the last loads: what the flow's u was induced by
            # (the blade-local velocity of the tip/root loss, turbine/coupled.py); none yet
            self._annulus_load = np.zeros(shape)
            self._area_weights = np.broadcast_to(grid.radius[:, None], shape) / (
                grid.radius.sum() * grid.n_azimuthal
            )
        self.time = 0.0
        self._cache: dict | None = None
        self._initialized = True
        if generator_torque is None:
            self._generator_torque = self._loads()["aero_torque"] / props.gearbox_ratio
        else:
            if not math.isfinite(generator_torque):
                raise ValueError(f"generator_torque must be finite, got {generator_torque!r}")
            self._generator_torque = float(generator_torque)

    # ------------------------------------------------------------------ time stepping
    def step(
        self,
        dt: float,
        pitch_command: np.ndarray,
        generator_torque_command: float,
        wind_speed: float,
    ) -> None:
        """Advance by dt [s] with pitch commands [rad] (n_blades,), generator torque [N m, HSS]
        and hub-height wind speed [m/s] (bem mode; ignored in coupled mode), all held."""
        self._require_initialized()
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        if not math.isfinite(generator_torque_command):
            raise ValueError(
                f"generator_torque_command must be finite, got {generator_torque_command!r}"
            )
        cmd = np.broadcast_to(np.asarray(pitch_command, dtype=float), (self.n_blades,))
        if self.config.inflow_mode == "bem":
            _check_finite_nonneg("wind_speed", wind_speed)
            if wind_speed != self._wind_speed:
                self._wind_speed = float(wind_speed)
                self._cache = None
        self._generator_torque = float(generator_torque_command)
        n_sub = max(1, math.ceil(dt / self.config.aero_max_substep - 1e-9))
        h = dt / n_sub
        for _ in range(n_sub):
            aero_torque = self._loads()["aero_torque"]
            self._actuator.step(h, cmd)
            self._drivetrain.step(h, aero_torque, self._generator_torque)
            self._cache = None
        self.time += dt

    # ------------------------------------------------------------------ aerodynamics
    def _blade_azimuths(self) -> np.ndarray:
        psi1 = self._drivetrain.azimuth
        return psi1 + 2.0 * np.pi * np.arange(self.n_blades) / self.n_blades

    def _loads(self) -> dict:
        """Aerodynamic loads at the current state (cached)."""
        if self._cache is not None:
            return self._cache
        rho = self.config.air_density
        omega = self._drivetrain.rotor_speed
        psi_b = self._blade_azimuths()
        if self.config.inflow_mode == "bem":
            ld = self._bem.loads(
                self._wind_speed,
                omega,
                self._actuator.position,
                azimuth=self._drivetrain.azimuth,
                shear_exponent=self.config.shear_exponent,
                air_density=rho,
            )
            cache = {
                "aero_torque": ld.torque,
                "thrust": ld.thrust,
                "root_moment": ld.root_moment,
                "rotor_wind_speed": self._wind_speed * self._shear_factor,
            }
        else:
            rotor = self._coupled
            point_pitch = mbc_pitch_at_azimuth(self._actuator.position, psi_b, rotor.grid.azimuth)
            pl = rotor.loads(self._u, self._v, self._w, omega, point_pitch, rho,
                             annulus_load=self._annulus_load)
            # the next evaluation (an aero sub-step, <= aero_max_substep later) maps the
            # sampled velocity with these loads: one sub-step of lag, exact in steady state
            self._annulus_load = rotor.annulus_load(pl)
            cache = {
                "aero_torque": pl.torque,
                "thrust": pl.thrust,
                "root_moment": rotor.root_moments(pl, psi_b),
                "rotor_wind_speed": float(np.sum(self._area_weights * self._u)),
                "point_loads": pl,
            }
        m = cache["root_moment"]
        cache["tilt_moment"] = float(np.sum(m * np.cos(psi_b)))
        cache["yaw_moment"] = float(np.sum(m * np.sin(psi_b)))
        self._cache = cache
        return cache

    # ------------------------------------------------------------------ outputs
    def outputs(self) -> dict[str, float]:
        """The turbine FMU outputs of docs/interfaces.md (SI units)."""
        self._require_initialized()
        ld = self._loads()
        dtr = self._drivetrain
        out = {"azimuth": dtr.azimuth, "rotor_speed": dtr.rotor_speed}
        out["generator_speed"] = dtr.generator_speed
        for b in range(self.n_blades):
            out[f"blade_pitch_{b + 1}"] = float(self._actuator.position[b])
        for b in range(self.n_blades):
            out[f"blade_pitch_rate_{b + 1}"] = float(self._actuator.rate[b])
        for b in range(self.n_blades):
            out[f"root_moment_oop_{b + 1}"] = float(ld["root_moment"][b])
        out["aero_torque"] = float(ld["aero_torque"])
        out["aero_power"] = float(ld["aero_torque"]) * dtr.rotor_speed
        out["generator_power"] = dtr.generator_power(self._generator_torque)
        out["thrust"] = float(ld["thrust"])
        out["tilt_moment"] = ld["tilt_moment"]
        out["yaw_moment"] = ld["yaw_moment"]
        out["rotor_wind_speed"] = float(ld["rotor_wind_speed"])
        return out

    @property
    def generator_torque(self) -> float:
        """Generator torque applied in the last step [N m, HSS]."""
        return self._generator_torque

    # ------------------------------------------------------------------ coupled mode
    def actuator_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Radius [m] and azimuth [rad] of the actuator points, point order k = i n_az + j."""
        self._require_coupled()
        return self._coupled.grid.point_radius_azimuth()

    def set_point_velocities(self, u: np.ndarray, v: np.ndarray, w: np.ndarray) -> None:
        """Velocities [m/s] sampled by the flow at the points ((n_points,) or (n_r, n_az))."""
        self._require_coupled()
        shape = self._u.shape
        arrays = []
        for name, val in (("u", u), ("v", v), ("w", w)):
            a = np.asarray(val, dtype=float)
            if a.size != shape[0] * shape[1]:
                raise ValueError(
                    f"{name} must have {shape[0] * shape[1]} values (n_radial x n_azimuthal "
                    f"= {shape}), got shape {a.shape}"
                )
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite")
            arrays.append(a.reshape(shape).copy())
        self._u, self._v, self._w = arrays
        self._cache = None

    def point_forces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Force on the fluid at each point [N], (fx, fy, fz), each (n_points,)."""
        self._require_coupled()
        pl = self._loads()["point_loads"]
        return pl.fx.ravel(), pl.fy.ravel(), pl.fz.ravel()

    # ------------------------------------------------------------------ checks
    def _require_initialized(self) -> None:
        if not self._initialized:
            raise RuntimeError("TurbineModel.initialize() must be called first")

    def _require_coupled(self) -> None:
        self._require_initialized()
        if self.config.inflow_mode != "coupled":
            raise ValueError(
                f"point interface needs inflow_mode='coupled', got {self.config.inflow_mode!r}"
            )


def _check_finite_nonneg(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
