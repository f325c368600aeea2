"""Co-simulation against a monolithic reference: the error shrinks with the macro step H.

The reference steps the same physics objects (TurbineModel + WindTurbineController) directly
in Python with a small step h = 0.005 s, sample-and-hold at every step. The co-simulation runs
the FMUs at H = 0.4, 0.2, 0.1 s with Gauss-Seidel and with Jacobi. DIC (4 deg, St 0.25)
keeps the system moving so that the coupling error is visible.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import bem_scenario

from helix_cosim.control.controller import ControllerConfig, Measurements, WindTurbineController
from helix_cosim.control.strategies import make_strategy
from helix_cosim.cosim.fmu_unit import FmuUnit
from helix_cosim.cosim.master import Master
from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.cosim.wiring import build_system
from helix_cosim.turbine.model import TurbineConfig, TurbineModel
from helix_cosim.turbine.properties import load_turbine, operating_point

T_END = 40.0
WIND = 9.0
PARAMS = {"amplitude": math.radians(4.0), "strouhal": 0.25}
SAMPLE = np.arange(0.0, T_END + 1e-9, 0.4)  # common comparison instants [s]


def monolithic(h: float) -> dict[str, np.ndarray]:
    rotor_speed, pitch = operating_point(WIND)  # the scenario's initial state (turbine FMU)
    turbine = TurbineModel(load_turbine(), TurbineConfig())
    turbine.initialize(wind_speed=WIND, rotor_speed=rotor_speed, pitch=pitch, azimuth=0.0)
    controller = WindTurbineController(ControllerConfig(), make_strategy("dic", PARAMS))
    n = int(round(T_END / h))
    every = int(round(0.4 / h))
    out: dict[str, list[float]] = {"rotor_speed": [], "blade_pitch_1": [], "thrust": []}

    def measure() -> Measurements:
        o = turbine.outputs()
        return Measurements.from_fmi({**o, "wind_speed": o["rotor_wind_speed"]})

    controller.reset(0.0, measure())
    for k in range(n + 1):
        if k % every == 0:
            o = turbine.outputs()
            for key in out:
                out[key].append(o[key])
        if k == n:
            break
        controller.step(k * h, h, measure())
        c = controller.outputs()
        turbine.step(h, np.array([c[f"pitch_command_{b}"] for b in (1, 2, 3)]),
                     c["generator_torque_command"], WIND)
    return {k: np.asarray(v) for k, v in out.items()}


def cosim(fmu_dir: Path, out: Path, h: float, algorithm: str) -> dict[str, np.ndarray]:
    raw = bem_scenario(fmu_dir, "dic", stop_time=T_END, base_step=h, record_interval=h,
                       algorithm=algorithm, controller_parameters={"amplitude_deg": 4.0,
                                                                    "strouhal": 0.25},
                       turbine_parameters={"initial_azimuth": 0.0},
                       name=f"conv_{algorithm}_{h}")
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=out)
    ds = open_timeseries(result.folder)
    t = ds["time"].values
    idx = [int(np.argmin(np.abs(t - s))) for s in SAMPLE]
    return {k: ds[f"T1_turbine.{k}"].values[idx] for k in ("rotor_speed", "blade_pitch_1",
                                                             "thrust")}


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    return monolithic(0.005)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_error_shrinks_with_macro_step(fmu_dir: Path, tmp_path: Path, reference: dict,
                                       algorithm: str) -> None:
    errors = []
    for h in (0.4, 0.2, 0.1):
        sim = cosim(fmu_dir, tmp_path, h, algorithm)
        err = max(np.max(np.abs(sim[k] - reference[k])) / np.max(np.abs(reference[k]))
                  for k in ("rotor_speed", "blade_pitch_1"))
        errors.append(err)
    # monotone and roughly first order (sample-and-hold coupling)
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[0] / errors[2] > 2.5, errors
    assert errors[2] < 0.02, errors


def test_rate_multiplier_holds_a_slow_unit_between_its_steps(fmu_dir: Path,
                                                              tmp_path: Path) -> None:
    """controller_rate = 4 at H = 0.05 s: the controller steps every 0.2 s, so its commands
    change only at multiples of 0.2 s while the turbine is recorded every 0.05 s."""
    raw = bem_scenario(fmu_dir, "dic", stop_time=4.0, base_step=0.05, record_interval=0.05,
                       controller_parameters={"amplitude_deg": 4.0}, controller_rate=4,
                       name="multirate")
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    ds = open_timeseries(result.folder)
    t = ds["time"].values
    cmd = ds["T1_controller.pitch_command_1"].values
    # a sample at t holds the outputs after the base step that ends at t; the controller's
    # steps start at 0, 0.2, 0.4, ... so its new commands appear at 0.05, 0.25, 0.45, ...
    changes = t[1:][np.abs(np.diff(cmd)) > 1e-12] - 0.05
    assert len(changes) >= 15
    assert np.allclose(np.round(changes / 0.2) * 0.2, changes, atol=1e-9)
    # the turbine, stepping every 0.05 s, moves in between
    pitch = ds["T1_turbine.blade_pitch_1"].values
    assert np.count_nonzero(np.abs(np.diff(pitch)) > 1e-12) > 3 * len(changes)
    info = json.loads((result.folder / "run.json").read_text())
    assert info["units"]["T1_controller"]["rate"] == 4


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_inputs_are_sent_only_when_their_source_has_new_outputs(
    fmu_dir: Path, monkeypatch: pytest.MonkeyPatch, algorithm: str
) -> None:
    """controller_rate = 4: over 40 base steps the controller has new commands 10 times, so
    the turbine gets them 10 times, not 40 (Jacobi: 11, the outputs read after the
    initialisation come at step 0, each controller step's one step later), and the
    controller gets the turbine's measurements only at its own 10 steps."""
    raw = bem_scenario(fmu_dir, "dic", stop_time=2.0, base_step=0.05, algorithm=algorithm,
                       controller_rate=4, name="sends")  # fmt: skip
    master = Master(build_system(scenario_from_dict(raw, source="test")))
    master.instantiate(2.0)
    master.initialize()
    sent: list[str] = []
    real_set = FmuUnit.set_batch
    monkeypatch.setattr(
        FmuUnit, "set_batch", lambda self, batch: (sent.append(self.name),
                                                   real_set(self, batch))[1]
    )  # fmt: skip
    for _ in range(40):
        master.step()
    master.free()
    assert sent.count("T1_turbine") == (10 if algorithm == "gauss-seidel" else 11)
    assert sent.count("T1_controller") == 10
