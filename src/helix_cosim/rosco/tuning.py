"""Write ROSCO's DISCON.IN for our turbine with ROSCO's own tuning toolbox (build time).

Inputs (all from the package data, ``data/<turbine>/``):

* ``turbine.toml``: rotor radius, hub radius and height, blade count, air density, gearbox
  ratio and efficiency, generator efficiency, drivetrain inertia (LSS), rated power
  (electrical), rated rotor speed, cut-in / rated / cut-out wind, optimal TSR, fine pitch
  (``[controller] min_pitch``), pitch-rate limit, actuator position range;
* ``cp_ct_cq_surface.csv``: the Cp/Ct/Cq surface over (TSR, pitch), written back here in
  ROSCO's text format (``rosco.toolbox.utilities.write_rotor_performance``) as
  ``Cp_Ct_Cq.<turbine>.txt``.

The toolbox (``rosco.toolbox.turbine.Turbine``, ``controller.Controller.tune_controller``,
``utilities.write_DISCON``) then designs the region-2 gain VS_Rgn2K from the Cp surface at the
operational TSR and fine pitch, and the gain-scheduled pitch PI from the surface's
sensitivities with ROSCO's default bandwidth and damping (schema defaults of the installed
version). Choices (``CONTROLLER_CHOICES``): K omega^2 torque in region 2 with PI transitions
(VS_ControlMode 1), constant power above rated (VS_ConstPower 1), no peak shaving, no setpoint
smoother, no wind-speed estimator, no floating / tower / flap / start-up features: the
"baseline" of docs/control.md. Pass-through entries (``controller_params["DISCON"]``): the
actuator's position range as ROSCO's hardware pitch limits (the helix needs pitch below fine
pitch), the DTU controller's generator-speed filter (0.4 Hz, damping 0.7), no echo file.

The toolbox has no entry point without an OpenFAST deck, so :func:`rosco_turbine` sets the
attributes that ``Turbine.load_from_fast`` would read from the deck from our data instead.
"""

from __future__ import annotations

import contextlib
import csv
import importlib.metadata
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from helix_cosim.turbine.data import turbine_dir
from helix_cosim.turbine.properties import load_turbine

#: ROSCO toolbox controller flags of the baseline controller (schema names)
CONTROLLER_CHOICES: dict[str, Any] = {
    "LoggingLevel": 0,
    "VS_ControlMode": 1,  # K omega^2 below rated, PI transitions to rated / minimum speed
    "VS_ConstPower": 1,  # constant power above rated
    "PC_ControlMode": 1,  # gain-scheduled pitch PI
    "PS_Mode": 0,  # no peak shaving: fine pitch in region 2
    "SS_Mode": 0,  # no setpoint smoother
    "WE_Mode": 0,  # no wind-speed estimator (not needed with VS_ControlMode 1)
    "SD_Mode": 0,
    "Fl_Mode": 0,
    "TD_Mode": 0,
    "Flp_Mode": 0,
    "SU_Mode": 0,
    "PA_Mode": 0,  # the turbine FMU has the pitch actuator
    "F_NotchType": 0,
    "AWC_Mode": 0,  # set per instance (helix_cosim.rosco.discon.awc_entries)
}
#: the torque-rate limit is not in our data: ROSCO's schema suggests about VS_RtTq / 4 per s
TORQUE_RATE_FRACTION = 0.25  # 1/s


@dataclass(frozen=True)
class DisconFiles:
    """The files written by :func:`write_discon` (same folder) and the ROSCO version."""

    discon: Path
    performance: Path
    rosco_version: str


def rosco_version() -> str:
    """Version of the installed ``rosco`` package (PackageNotFoundError when missing)."""
    return importlib.metadata.version("rosco")


def read_surface(turbine: str = "dtu10mw") -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The Cp/Ct/Cq surface of ``turbine``: (pitch [rad], TSR [-], {"cp","ct","cq": [TSR,
    pitch] tables})."""
    text = turbine_dir(turbine).joinpath("cp_ct_cq_surface.csv").read_text()
    rows = list(csv.DictReader(io.StringIO(text)))
    tsr = np.unique([float(r["tsr"]) for r in rows])
    pitch_deg = np.unique([float(r["pitch_deg"]) for r in rows])
    tables = {k: np.full((tsr.size, pitch_deg.size), np.nan) for k in ("cp", "ct", "cq")}
    for r in rows:
        i = np.searchsorted(tsr, float(r["tsr"]))
        j = np.searchsorted(pitch_deg, float(r["pitch_deg"]))
        for k in tables:
            tables[k][i, j] = float(r[k])
    if any(np.isnan(t).any() for t in tables.values()):
        raise ValueError(f"data/{turbine}/cp_ct_cq_surface.csv: not a full TSR x pitch grid")
    return np.radians(pitch_deg), tsr, tables


def tuning_inputs(turbine: str = "dtu10mw") -> dict[str, dict[str, Any]]:
    """The toolbox's ``turbine_params`` and ``controller_params`` (before schema defaults)
    from our data: SI units as the toolbox wants them."""
    p = load_turbine(turbine)
    rated_torque = p.rated_power / (p.generator_efficiency * p.rated_rotor_speed
                                    * p.gearbox_ratio)
    turbine_params = {
        "rotor_inertia": p.rotor_inertia,
        "rated_rotor_speed": p.rated_rotor_speed,
        "v_min": p.cut_in_wind_speed,
        "v_rated": p.rated_wind_speed,
        "v_max": p.cut_out_wind_speed,
        "max_pitch_rate": p.max_pitch_rate,
        "max_torque_rate": TORQUE_RATE_FRACTION * rated_torque,
        "rated_power": p.rated_power,
        # unused with Flp_Mode 0 and F_NotchType 0 (not in our data)
        "bld_edgewise_freq": 0.0,
        "bld_flapwise_freq": 0.0,
        "TSR_operational": p.optimal_tsr,
    }
    controller_params = {
        **CONTROLLER_CHOICES,
        "min_pitch": p.min_pitch,
        "max_pitch": p.max_pitch,
        "vs_minspd": p.min_rotor_speed,
        "DISCON": {
            "PC_MinPit": p.actuator_min_position,  # hardware limit, below fine pitch
            "PC_MaxPit": p.max_pitch,
            # generator-speed low-pass of the DTU controller (the toolbox would take a
            # quarter of the blade edgewise frequency, which is not in our data)
            "F_LPFType": 2,
            "F_LPFCornerFreq": 2.0 * math.pi * p.generator_speed_filter_frequency,  # rad/s
            "F_LPFDamping": p.generator_speed_filter_damping,
            "Echo": 0,
        },
    }
    return {"turbine_params": turbine_params, "controller_params": controller_params}


def rosco_turbine(turbine: str, performance_file: Path) -> Any:
    """A ``rosco.toolbox.turbine.Turbine`` with our data (what ``load_from_fast`` reads from an
    OpenFAST deck) and the Cp surface of ``performance_file``."""
    from rosco.toolbox.turbine import RotorPerformance, Turbine
    from rosco.toolbox.utilities import load_from_txt

    inputs = _validated(turbine)
    p = load_turbine(turbine)
    t = Turbine(inputs["turbine_params"])
    t.TurbineName = turbine
    t.TipRad = t.rotor_radius = p.tip_radius
    t.Rhub = p.root_radius
    t.hubHt = p.hub_height
    t.NumBl = p.n_blades
    t.rho = p.air_density
    t.Ng = p.gearbox_ratio
    t.GenEff = 100.0 * p.generator_efficiency  # the toolbox takes per cent
    t.GBoxEff = 100.0 * p.gearbox_efficiency
    t.generator_inertia = p.generator_inertia
    t.J = p.drivetrain_inertia  # LSS, rotor + generator
    t.rated_torque = p.rated_power / (p.generator_efficiency * p.rated_rotor_speed * t.Ng)
    t.shearExp, t.tilt, t.precone, t.yaw = 0.0, 0.0, 0.0, 0.0  # as our model (rigid, no tilt)
    t.pitch_initial_rad, t.TSR_initial, t.Cp_table, t.Ct_table, t.Cq_table = \
        load_from_txt(str(performance_file))
    t.Cp = RotorPerformance(t.Cp_table, t.pitch_initial_rad, t.TSR_initial)
    t.Ct = RotorPerformance(t.Ct_table, t.pitch_initial_rad, t.TSR_initial)
    t.Cq = RotorPerformance(t.Cq_table, t.pitch_initial_rad, t.TSR_initial)
    t.Cp_operational = t.Cp.interp_surface(p.min_pitch, t.TSR_operational)
    t.rotor_performance_filename = performance_file.name
    return t


def _validated(turbine: str) -> dict[str, dict[str, Any]]:
    """:func:`tuning_inputs` with the toolbox schema's defaults filled in."""
    from rosco.toolbox.inputs.validation import load_rosco_yaml

    inputs = tuning_inputs(turbine)
    inputs["path_params"] = {"FAST_InputFile": "none", "FAST_directory": ".",
                             "rotor_performance_filename": f"Cp_Ct_Cq.{turbine}.txt"}
    with contextlib.redirect_stdout(io.StringIO()):
        return load_rosco_yaml(inputs)


def write_discon(out_dir: str | Path, turbine: str = "dtu10mw") -> DisconFiles:
    """Tune ROSCO for ``turbine`` and write ``DISCON.IN`` and ``Cp_Ct_Cq.<turbine>.txt`` into
    ``out_dir``; the DISCON.IN header names the ROSCO version and the inputs."""
    from rosco.toolbox import utilities
    from rosco.toolbox.controller import Controller

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    performance = out / f"Cp_Ct_Cq.{turbine}.txt"
    discon = out / "DISCON.IN"
    pitch, tsr, tables = read_surface(turbine)
    surface = _SurfaceHolder(turbine, pitch, tsr, tables)
    with contextlib.redirect_stdout(io.StringIO()):
        utilities.write_rotor_performance(surface, txt_filename=str(performance))
        t = rosco_turbine(turbine, performance)
        controller = Controller(_validated(turbine)["controller_params"])
        controller.tune_controller(t)
        utilities.write_DISCON(t, controller, param_file=str(discon),
                               txt_filename=performance.name)
    version = rosco_version()
    inputs = tuning_inputs(turbine)
    header = [
        f"! helix-cosim: written at FMU build time by helix_cosim.rosco.tuning with the ROSCO "
        f"toolbox {version}",
        f"! from data/{turbine}/turbine.toml and data/{turbine}/cp_ct_cq_surface.csv "
        f"(-> {performance.name}).",
        "! turbine_params: " + _compact(inputs["turbine_params"]),
        "! controller_params: " + _compact(inputs["controller_params"]),
        f"! result: VS_Rgn2K = {controller.vs_rgn2K:.6g} N m/(rad/s)^2 (HSS), "
        f"PC_FinePit = {controller.min_pitch:.6g} rad",
    ]
    discon.write_text("\n".join(header) + "\n" + discon.read_text())
    return DisconFiles(discon, performance, version)


def _compact(values: dict[str, Any]) -> str:
    def fmt(v: Any) -> str:
        if isinstance(v, dict):
            return "{" + _compact(v) + "}"
        if isinstance(v, float) and not math.isnan(v):
            return f"{v:.6g}"
        return str(v)
    return ", ".join(f"{k}={fmt(v)}" for k, v in values.items())


@dataclass
class _SurfaceHolder:
    """What ``write_rotor_performance`` reads from a turbine: name, surface, rated wind."""

    TurbineName: str
    pitch: np.ndarray
    TSR_initial: np.ndarray
    tables: dict[str, np.ndarray]
    v_rated: float = float("nan")

    def __post_init__(self) -> None:
        from rosco.toolbox.turbine import RotorPerformance

        self.v_rated = load_turbine(self.TurbineName).rated_wind_speed
        self.Cp_table, self.Ct_table, self.Cq_table = (self.tables[k] for k in ("cp", "ct", "cq"))
        self.Cp = RotorPerformance(self.Cp_table, self.pitch, self.TSR_initial)
        self.Ct = RotorPerformance(self.Ct_table, self.pitch, self.TSR_initial)
        self.Cq = RotorPerformance(self.Cq_table, self.pitch, self.TSR_initial)
