"""Shared fixtures: the FMUs (built once per session unless ``make fmus`` already did)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from helix_cosim.fmi.build import RECIPES, ROSCO_MODEL, build_all, rosco_missing
from helix_cosim.turbine.bem import BEMRotor
from helix_cosim.turbine.properties import load_turbine


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder with every helix-cosim FMU. ``make test`` passes the freshly built ``fmus/``
    through HELIX_COSIM_FMU_DIR; a bare ``pytest`` builds them into a temporary folder."""
    env = os.environ.get("HELIX_COSIM_FMU_DIR")
    # the ROSCO FMU is built only where the rosco package is installed (tests/test_rosco.py)
    expected = [r for r in RECIPES if r.model != ROSCO_MODEL or not rosco_missing()]
    if env and all((Path(env) / f"{r.model}.fmu").is_file() for r in expected):
        return Path(env)
    out = tmp_path_factory.mktemp("fmus")
    build_all(out, verbose=False)
    return out


def bem_scenario(fmu_dir: Path, strategy: str = "greedy", *, stop_time: float = 20.0,
                 base_step: float = 0.05, wind_speed: float = 9.0, algorithm: str =
                 "gauss-seidel", controller_parameters: dict | None = None,
                 turbine_parameters: dict | None = None, record_interval: float | None = None,
                 name: str | None = None, **turbine_keys) -> dict:
    """A one-turbine ``bem`` scenario as a dict (same schema as the TOML files)."""
    turbine = {"name": "T1", "strategy": strategy,
               "controller_parameters": controller_parameters or {},
               "turbine_parameters": turbine_parameters or {}, **turbine_keys}
    return {
        "scenario": {"name": name or f"test_{strategy}"},
        "simulation": {"stop_time": stop_time, "base_step": base_step, "algorithm": algorithm,
                       "record_interval": record_interval or base_step,
                       "fmu_dir": str(fmu_dir), "progress": False},
        "wind": {"speed": wind_speed},
        "template": {"controller": {"record": ["tilt_moment_filtered", "yaw_moment_filtered",
                                               "pitch_tilt", "pitch_yaw", "pitch_collective"]},
                     "turbine": {"record": ["aero_power", "generator_power", "thrust",
                                            "tilt_moment", "yaw_moment", "aero_torque",
                                            "blade_pitch_rate_1", "blade_pitch_rate_2",
                                            "blade_pitch_rate_3"]}},
        "turbines": [turbine],
    }


@pytest.fixture(scope="session")
def props():
    """The DTU 10 MW turbine data of the package (shared by the turbine tests)."""
    return load_turbine()


@pytest.fixture(scope="session")
def rotor(props):
    """The BEM rotor of the DTU 10 MW."""
    return BEMRotor(props)
