"""Try ROSCO's closed-loop active wake control (AWC_Mode 3 PI or 4 PR) with our signals.

Takes the built HelixControllerRosco.fmu, writes a copy whose DISCON.IN asks for closed-loop
AWC on the MBC tilt/yaw root moments (two modes, harmonic 1, reference amplitude 4.33e6 N m,
clock angles 0 / 90 deg), runs it in a BEM scenario (9 m/s, shear 0.1, St 0.25) with
``mode = -1`` (the file's AWC entries) and prints the fitted tilt/yaw moment amplitude and
phase. Gains are given normalised by our moment sensitivity dM/dtheta = 1.16e8 omega^2 N m/rad
(docs/control.md, "ROSCO controller FMU").

    python tools/rosco_closed_loop_trial.py --fmu-dir fmus --mode 4 --kp 0.2 --ki 0.05
"""

from __future__ import annotations

import argparse
import math
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from helix_cosim.control.helix_closed_loop import (
    DEFAULT_MOMENT_AMPLITUDE,
    DEFAULT_MOMENT_SENSITIVITY,
)
from helix_cosim.control.mbc import mbc_forward
from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.rosco.infile import replace_entries

DISCON = "resources/rosco_controller/DISCON.IN"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", type=Path, default=Path("fmus"))
    ap.add_argument("--mode", type=int, choices=(3, 4), default=4, help="3 PI, 4 PR")
    ap.add_argument("--kp", type=float, default=0.2, help="Kp x dM/dtheta [-]")
    ap.add_argument("--ki", type=float, default=0.05, help="Ki (or Kr) x dM/dtheta [1/s]")
    ap.add_argument("--stop-time", type=float, default=240.0)
    args = ap.parse_args()
    f_e, rotor_speed = 0.25 * 9.0 / 178.3, 0.757
    sensitivity = abs(DEFAULT_MOMENT_SENSITIVITY) * rotor_speed**2  # N m / rad
    src = zipfile.ZipFile(args.fmu_dir / "HelixControllerRosco.fmu")
    text = replace_entries(src.read(DISCON).decode(), {
        "AWC_Mode": args.mode, "AWC_NumModes": 2, "AWC_harmonic": [1, 1],
        "AWC_freq": [f_e, f_e], "AWC_amp": [DEFAULT_MOMENT_AMPLITUDE] * 2,
        "AWC_clockangle": [0.0, 90.0],
        "AWC_CntrGains": [args.kp / sensitivity, args.ki / sensitivity]})
    with tempfile.TemporaryDirectory(prefix="rosco_trial_") as tmp:
        fmu = Path(tmp) / "HelixControllerRosco.fmu"
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as out:
            for name in src.namelist():
                out.writestr(name, text if name == DISCON else src.read(name))
        raw = {
            "scenario": {"name": f"rosco_awc{args.mode}"},
            "simulation": {"stop_time": args.stop_time, "base_step": 0.05,
                           "record_interval": 0.5, "fmu_dir": str(args.fmu_dir),
                           "progress": False},
            "wind": {"speed": 9.0, "shear_exponent": 0.1},
            "turbines": [{"name": "T1", "controller_fmu": str(fmu),
                          "controller_parameters": {"mode": -1}}],
        }
        result = run_scenario(scenario_from_dict(raw, source="trial"),
                              output_dir=Path(tmp) / "out")
        ds = open_timeseries(result.folder)
        t = ds["time"].values
        moments = np.column_stack([ds[f"T1_turbine.root_moment_oop_{b}"].values
                                   for b in (1, 2, 3)])
        _, tilt, yaw = mbc_forward(moments, ds["T1_turbine.azimuth"].values)
        keep = t > t[-1] - 160.0
        w = 2 * math.pi * f_e
        basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]),
                                 np.ones(keep.sum())])
        print(f"{result.status}; reference: amplitude {DEFAULT_MOMENT_AMPLITUDE:.3g} N m, "
              "tilt phase 180 deg, yaw phase -90 deg")
        for name, x in (("tilt", tilt), ("yaw", yaw)):
            (s, c, mean), *_ = np.linalg.lstsq(basis, x[keep], rcond=None)
            print(f"{name}: amplitude {np.hypot(s, c):.3g} N m, phase "
                  f"{math.degrees(math.atan2(c, s)):.1f} deg, mean {mean:.3g} N m")
        for name in ("pitch_tilt", "pitch_yaw"):
            peak = math.degrees(np.abs(ds[f"T1_controller.{name}"].values[keep]).max())
            print(f"{name}: peak {peak:.2f} deg")


if __name__ == "__main__":
    main()
