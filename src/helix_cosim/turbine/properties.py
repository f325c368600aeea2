"""Turbine data: scalars, blade planform, airfoil polars and the reference operating curve.

Data live in the package (``helix_cosim/data/<name>/``) in the project's own format, read with
importlib.resources; see ``data/dtu10mw/PROVENANCE.md``. Everything returned is in SI units with
angles in radians. The scalars come through :mod:`helix_cosim.turbine.data` (the light reader of
the same files, which the master uses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from helix_cosim.turbine.data import (
    DEFAULT_TURBINE,
    SCALARS,
    available_turbines,
    operating_curve_columns,
    read_csv,
    read_turbine_toml,
    si_value,
    turbine_dir,
    turbine_scalars,
)

__all__ = ["DEFAULT_TURBINE", "SCALARS", "available_turbines", "load_operating_curve",
           "load_turbine", "operating_point"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Polar:
    """Static 2-D airfoil polar.

    Attributes:
        name: airfoil name.
        relative_thickness: t/c [-].
        alpha: angle of attack [rad], increasing, -pi..pi.
        cl, cd: lift and drag coefficients [-] at ``alpha``.
    """

    name: str
    relative_thickness: float
    alpha: np.ndarray
    cl: np.ndarray
    cd: np.ndarray


@dataclass(frozen=True)
class BladeGeometry:
    """Blade planform at the data stations (radius from the rotor centre).

    Attributes:
        radius: station radius from the rotor centre [m].
        chord: chord [m].
        twist: aerodynamic twist [rad] (alpha = phi - twist - pitch).
        rel_thickness: relative thickness t/c [-].
        airfoil: name of the airfoil assigned at the station in the source (informational; the
            aerodynamics blend polars by ``rel_thickness``).
    """

    radius: np.ndarray
    chord: np.ndarray
    twist: np.ndarray
    rel_thickness: np.ndarray
    airfoil: tuple[str, ...]


@dataclass(frozen=True)
class TurbineProperties:
    """Turbine scalars (SI, radians), blade geometry and polars. See data/<name>/turbine.toml.

    Geometry: n_blades [-], tip_radius, root_radius, rotor_diameter, hub_height, overhang [m];
    shaft_tilt, precone [rad] (informational: the models ignore tilt and cone).
    Inertia: drivetrain_inertia (total incl. generator, on the LSS), rotor_inertia,
    generator_inertia (HSS) [kg m^2]. Drivetrain: gearbox_ratio, gearbox_efficiency,
    generator_efficiency [-]. Operation: rated_power (electrical), rated_aero_power [W];
    rated_rotor_speed, min_rotor_speed [rad/s]; rated/cut-in/cut-out wind speed [m/s];
    rated_generator_torque, max_generator_torque [N m, HSS]; optimal_tsr [-]; air_density
    [kg/m^3]. Controller (DTU Wind Energy Controller, LSS): k_opt [N m/(rad/s)^2], min_pitch,
    max_pitch [rad], max_pitch_rate [rad/s], pitch_kp [rad/(rad/s)], pitch_ki [rad/rad],
    pitch_gain_schedule_kk1 [rad], pitch_gain_schedule_kk2 [rad^2], power_error_kp [rad/W],
    power_error_ki [rad/(W s)], torque_kp [N m/(rad/s)], torque_ki [N m/rad],
    generator_speed_filter_frequency [Hz], generator_speed_filter_damping [-],
    drivetrain_torsion_frequency [Hz]. Pitch actuator: actuator_natural_frequency [Hz],
    actuator_damping_ratio [-], actuator_max_rate [rad/s], actuator_max_acceleration
    [rad/s^2], actuator_min_position, actuator_max_position [rad].
    """

    name: str
    n_blades: int
    tip_radius: float
    root_radius: float
    rotor_diameter: float
    hub_height: float
    shaft_tilt: float
    precone: float
    overhang: float
    drivetrain_inertia: float
    rotor_inertia: float
    generator_inertia: float
    gearbox_ratio: float
    gearbox_efficiency: float
    generator_efficiency: float
    rated_power: float
    rated_aero_power: float
    rated_rotor_speed: float
    min_rotor_speed: float
    rated_wind_speed: float
    cut_in_wind_speed: float
    cut_out_wind_speed: float
    rated_generator_torque: float
    max_generator_torque: float
    optimal_tsr: float
    air_density: float
    k_opt: float
    min_pitch: float
    max_pitch: float
    max_pitch_rate: float
    pitch_kp: float
    pitch_ki: float
    pitch_gain_schedule_kk1: float
    pitch_gain_schedule_kk2: float
    power_error_kp: float
    power_error_ki: float
    torque_kp: float
    torque_ki: float
    generator_speed_filter_frequency: float
    generator_speed_filter_damping: float
    drivetrain_torsion_frequency: float
    actuator_natural_frequency: float
    actuator_damping_ratio: float
    actuator_max_rate: float
    actuator_max_acceleration: float
    actuator_min_position: float
    actuator_max_position: float
    blade: BladeGeometry
    polars: tuple[Polar, ...]
    sources: dict[str, str]

    @property
    def k_opt_hss(self) -> float:
        """Optimal-mode gain on the HSS [N m/(rad/s)^2]: Q_gen = K_HSS omega_gen^2.

        Q_gen = Q_LSS / G and omega_gen = G omega, so K_HSS = k_opt / G^3.
        """
        return self.k_opt / self.gearbox_ratio**3

    @property
    def rotor_area(self) -> float:
        """Swept area pi R_tip^2 [m^2]."""
        return math.pi * self.tip_radius**2

    def polar(self, name: str) -> Polar:
        """The polar called ``name`` (ValueError listing the available names otherwise)."""
        for p in self.polars:
            if p.name == name:
                return p
        raise ValueError(f"unknown polar {name!r}; available: {[p.name for p in self.polars]}")


def load_turbine(name: str = "dtu10mw") -> TurbineProperties:
    """Load the packaged turbine ``name`` (SI units, radians).

    Raises:
        ValueError: unknown name (the message lists the available ones) or malformed data.
    """
    folder = turbine_dir(name)
    data = read_turbine_toml(name)
    sources = dict(data.get("sources", {}))
    values = dict(turbine_scalars(name))

    cols = read_csv(folder.joinpath("blade.csv"))
    blade = BladeGeometry(
        radius=_frozen([float(x) for x in cols["radius_m"]]),
        chord=_frozen([float(x) for x in cols["chord_m"]]),
        twist=_frozen(np.radians([float(x) for x in cols["twist_deg"]])),
        rel_thickness=_frozen([float(x) for x in cols["rel_thickness"]]),
        airfoil=tuple(cols["airfoil"]),
    )

    polars = []
    for af_name, entry in data["airfoils"].items():
        pc = read_csv(folder.joinpath("polars", f"{af_name}.csv"))
        alpha = np.radians([float(x) for x in pc["alpha_deg"]])
        if np.any(np.diff(alpha) <= 0):
            raise ValueError(f"polar {af_name!r}: alpha_deg must increase strictly")
        polars.append(
            Polar(
                name=af_name,
                relative_thickness=si_value(entry, f"[airfoils] {af_name}", "-"),
                alpha=_frozen(alpha),
                cl=_frozen([float(x) for x in pc["cl"]]),
                cd=_frozen([float(x) for x in pc["cd"]]),
            )
        )
    polars.sort(key=lambda p: p.relative_thickness)

    n_blades = int(values.pop("n_blades"))
    return TurbineProperties(
        name=name,
        n_blades=n_blades,
        blade=blade,
        polars=tuple(polars),
        sources=sources,
        **values,
    )


def load_operating_curve(name: str = "dtu10mw") -> dict[str, np.ndarray]:
    """Reference steady operating curve (for tests): column name -> values, units as named.

    Columns (DTU 10 MW): wind_speed_mps, pitch_deg_hs2, rotor_speed_rpm_hs2,
    aero_power_kW_hs2, aero_thrust_kN_hs2 (HAWCStab2), power_kW_report, cp_report,
    thrust_kN_report, ct_report (DTU report). See PROVENANCE.md.
    """
    return {k: np.array(v) for k, v in operating_curve_columns(name).items()}


def operating_point(wind_speed: float, name: str = DEFAULT_TURBINE) -> tuple[float, float]:
    """(rotor speed [rad/s], blade pitch [rad]) of the reference operating curve (HAWCStab2
    columns of ``operating_curve.csv``) at ``wind_speed`` [m/s], interpolated linearly: the
    turbine FMU's initial state when the scenario gives none, so a run starts near its steady
    state instead of spinning up for minutes."""
    curve = load_operating_curve(name)
    u = curve["wind_speed_mps"]
    rpm = float(np.interp(wind_speed, u, curve["rotor_speed_rpm_hs2"]))
    pitch = float(np.interp(wind_speed, u, curve["pitch_deg_hs2"]))
    return rpm * 2.0 * math.pi / 60.0, math.radians(pitch)
