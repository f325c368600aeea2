"""Closed-loop helix through the FMUs: HelixControllerHelixClosedLoop with the BEM turbine.

One DTU 10 MW turbine in ``bem`` mode at the study's base step (0.2 s). Moments are the MBC
tilt/yaw of the recorded root moments (unfiltered); the reference is computed here from its
definition (A_M sin(w_e t + pi), A_M cos(w_e t + pi), CCW), not read from the controller.
Amplitude and phase errors are those of the least-squares phasor at f_e over whole
excitation periods (79.2 s).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import bem_scenario
from fmu_helpers import open_fmu

from helix_cosim.control import helix_closed_loop as cl
from helix_cosim.control.mbc import mbc_forward
from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.fmi.build import build_user_fmu

F_E = 0.25 * 9.0 / 178.3  # Hz
W_E = 2 * math.pi * F_E
PERIOD = 1.0 / F_E
H = 0.2
A_M = cl.DEFAULT_MOMENT_AMPLITUDE
#: bounds of the tests (the measured errors are 10-50 x smaller, docs/control.md)
AMPLITUDE_TOLERANCE = 0.03  # relative
PHASE_TOLERANCE_DEG = 3.0
DIAGNOSTICS = ["tilt_moment_reference", "yaw_moment_reference", "helix_integrator",
               "fixed_integrator", "pitch_shortfall"]

WIND_STEP = '''
"""Hub-height wind speed with one step at step_time (a source unit for the turbine)."""
from helix_cosim.fmi.base import HelixFmuBase, VariableSpec


class WindStepSource(HelixFmuBase):
    fmu_description = "wind speed with one step"

    @classmethod
    def variable_specs(cls):
        return [VariableSpec("wind_speed", "output", "m/s", "hub-height wind speed", 9.0),
                VariableSpec("wind_before", "parameter", "m/s", "before the step", 9.0),
                VariableSpec("wind_after", "parameter", "m/s", "after the step", 10.5),
                VariableSpec("step_time", "parameter", "s", "time of the step", 100.0)]

    def _wind(self, t):
        return self.value("wind_after" if t >= self.value("step_time") else "wind_before")

    def _initialize(self):
        self._model = True
        self.write_outputs({"wind_speed": self._wind(0.0)})

    def _step(self, t, h):
        self.write_outputs({"wind_speed": self._wind(t + h)})
'''


def _run(fmu_dir: Path, out: Path, name: str, strategy: str, stop: float,
         params: dict | None = None, shear: float = 0.0, extra: dict | None = None) -> dict:
    stop = round(math.ceil(stop / H - 1e-9) * H, 6)  # a whole number of steps
    raw = bem_scenario(fmu_dir, strategy, stop_time=stop, base_step=H, record_interval=H,
                       name=name, controller_parameters=params or {},
                       turbine_parameters={"shear_exponent": shear})
    if strategy == "helix_closed_loop":
        raw["turbines"][0]["record"] = DIAGNOSTICS
    raw.update(extra or {})
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=out)
    assert result.status == "completed"
    ds = open_timeseries(result.folder)
    data = {str(k): ds[k].values for k in ds.data_vars} | {"time": ds["time"].values}
    moments = np.stack([data[f"T1_turbine.root_moment_oop_{b}"] for b in (1, 2, 3)], -1)
    _, data["tilt"], data["yaw"] = mbc_forward(moments, data["T1_turbine.azimuth"])
    return data


def _phasor(run: dict, key: str, lo: float, hi: float) -> tuple[complex, float]:
    """(s + j c, mean) of run[key] ~ s sin(w_e t) + c cos(w_e t) + mean on [lo, hi)."""
    k = (run["time"] >= lo) & (run["time"] < hi)
    t = run["time"][k]
    a = np.column_stack([np.sin(W_E * t), np.cos(W_E * t), np.ones_like(t)])
    (s, c, mean), *_ = np.linalg.lstsq(a, run[key][k], rcond=None)
    return complex(s, c), float(mean)


def _tracking(run: dict, lo: float, hi: float, amplitude: float = A_M) -> dict[str, float]:
    """Amplitude ratio and phase error [deg] of tilt and yaw against the reference."""
    ref = {"tilt": amplitude * np.exp(1j * math.pi) * 1.0,  # sin(w t + pi): phasor -1
           "yaw": amplitude * np.exp(1j * math.pi) * 1j}  # cos(w t + pi): phasor -j
    out = {}
    for axis in ("tilt", "yaw"):
        z, mean = _phasor(run, axis, lo, hi)
        out[f"{axis}_ratio"] = abs(z) / amplitude
        out[f"{axis}_phase"] = math.degrees(np.angle(z / ref[axis]))
        out[f"{axis}_mean"] = mean
    return out


def _assert_tracks(err: dict[str, float], tol: float = AMPLITUDE_TOLERANCE,
                   tol_deg: float = PHASE_TOLERANCE_DEG) -> None:
    for axis in ("tilt", "yaw"):
        assert err[f"{axis}_ratio"] == pytest.approx(1.0, abs=tol), err
        assert abs(err[f"{axis}_phase"]) < tol_deg, err


@pytest.fixture(scope="module")
def runs(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    out = tmp_path_factory.mktemp("closed_loop")
    source = build_user_fmu_cached(tmp_path_factory)
    step = {"units": [{"name": "wind", "fmu": str(source),
                       "parameters": {"wind_after": 10.5, "step_time": 100.0}}],
            "connections": [{"from": "wind.wind_speed", "to": "T1_turbine.wind_speed"}]}
    half = {"moment_amplitude": 0.5 * A_M}
    return {
        "uniform": _run(fmu_dir, out, "cl_uniform", "helix_closed_loop", 3 * PERIOD + 2.6),
        "ccw4": _run(fmu_dir, out, "ol_ccw4", "helix_ccw", 3 * PERIOD + 2.6,
                     {"amplitude_deg": 4.0}),
        "shear": _run(fmu_dir, out, "cl_shear", "helix_closed_loop", 3 * PERIOD + 2.6, half,
                      shear=0.2),
        "shear_open": _run(fmu_dir, out, "ol_shear", "helix_ccw", 3 * PERIOD + 2.6,
                           {"amplitude_deg": 2.0}, shear=0.2),
        "step": _run(fmu_dir, out, "cl_step", "helix_closed_loop", 100.0 + 3 * PERIOD, None,
                     extra=step),
        "step_open": _run(fmu_dir, out, "ol_step", "helix_ccw", 100.0 + 3 * PERIOD,
                          {"amplitude_deg": 4.0}, extra=step),
        "too_large": _run(fmu_dir, out, "cl_large", "helix_closed_loop", 2 * PERIOD + 2.6,
                          {"moment_amplitude": 2.5 * A_M}),
    }


def build_user_fmu_cached(factory: pytest.TempPathFactory) -> Path:
    folder = factory.mktemp("wind_source")
    script = folder / "wind_step_source.py"
    script.write_text(WIND_STEP)
    return build_user_fmu(script, folder / "fmus")


def test_moments_track_the_rotating_reference(runs: dict) -> None:
    """Uniform 9 m/s: after one period, amplitude and phase at f_e match over two periods."""
    err = _tracking(runs["uniform"], PERIOD, 3 * PERIOD)
    _assert_tracks(err, tol=0.005, tol_deg=0.5)
    assert abs(err["tilt_mean"]) < 0.01 * A_M and abs(err["yaw_mean"]) < 0.01 * A_M


def test_default_reference_is_the_moment_of_open_loop_ccw4(runs: dict) -> None:
    """ccw_cl's default amplitude is what the open-loop ccw4 (4 deg) realises in uniform
    9 m/s; the open loop lags the ideal phase by the actuator and the hold (15 deg), which
    the closed loop removes."""
    ol = _tracking(runs["ccw4"], PERIOD, 3 * PERIOD)
    for axis in ("tilt", "yaw"):
        assert ol[f"{axis}_ratio"] == pytest.approx(1.0, abs=0.002), ol
        assert ol[f"{axis}_phase"] == pytest.approx(-15.0, abs=0.5), ol


def test_shear_tilt_moment_is_removed(runs: dict) -> None:
    """Shear 0.2: a static tilt moment of 2.47 MN m (MBC) that the open-loop helix keeps; the
    closed loop tracks the rotating reference around zero mean."""
    open_loop = _tracking(runs["shear_open"], PERIOD, 3 * PERIOD, 0.5 * A_M)
    assert open_loop["tilt_mean"] == pytest.approx(2.47e6, rel=0.02)
    closed = _tracking(runs["shear"], PERIOD, 3 * PERIOD, 0.5 * A_M)
    _assert_tracks(closed)
    assert abs(closed["tilt_mean"]) < 0.01 * open_loop["tilt_mean"], closed
    assert abs(closed["yaw_mean"]) < 0.01 * open_loop["tilt_mean"], closed


def test_tracking_is_kept_through_a_wind_step(runs: dict) -> None:
    """9 -> 10.5 m/s at 100 s: the rotor speeds up by 17 %, which changes the moment per
    degree by 38 % and the blade frequency; the scheduled loop keeps the reference (the open
    loop's moment grows with the sensitivity)."""
    run, t = runs["step"], runs["step"]["time"]
    speed = run["T1_turbine.rotor_speed"]
    assert np.mean(speed[t > 200.0]) > 1.15 * np.mean(speed[t < 100.0])
    _assert_tracks(_tracking(run, 100.0, 100.0 + PERIOD))  # during the speed change
    _assert_tracks(_tracking(run, 100.0 + PERIOD, 100.0 + 3 * PERIOD), tol=0.005,
                   tol_deg=0.5)
    open_loop = _tracking(runs["step_open"], 100.0 + PERIOD, 100.0 + 3 * PERIOD)
    assert open_loop["tilt_ratio"] > 1.3


def test_pitch_stays_within_the_actuator_limits(runs: dict) -> None:
    """Every run, including a reference 2.5 x too large: commands inside -5..90 deg and
    moving at most 10 deg/s; the actuator reaches no stop."""
    low, high, rate = math.radians(-5.0), math.radians(90.0), math.radians(10.0)
    for name, run in runs.items():
        if "open" in name or name == "ccw4":
            continue
        for b in (1, 2, 3):
            cmd = run[f"T1_controller.pitch_command_{b}"]
            assert cmd.min() >= low - 1e-12 and cmd.max() <= high, name
            assert np.max(np.abs(np.diff(cmd))) <= rate * H + 1e-12, name
            assert np.max(np.abs(run[f"T1_turbine.blade_pitch_rate_{b}"])) <= rate + 1e-9


def test_too_large_reference_saturates_without_windup(runs: dict) -> None:
    """2.5 x the reference needs 10 deg of cyclic pitch, 5 deg are left above the -5 deg stop
    at fine pitch: the moment settles at 5/4 of ccw4's, the integrators stay bounded."""
    run = runs["too_large"]
    err = _tracking(run, PERIOD, 2 * PERIOD, A_M)
    assert err["tilt_ratio"] == pytest.approx(1.25, abs=0.05)
    assert run["T1_controller.pitch_shortfall"].max() > math.radians(1.0)  # it saturated
    late = run["time"] > PERIOD
    for key in ("helix_integrator", "fixed_integrator"):
        x = run[f"T1_controller.{key}"][late]
        assert x.max() < 0.08  # rad
        assert x[-1] < 1.2 * x[: len(x) // 2].max()  # no growth in the second half


def test_fmu_state_round_trip_is_exact(fmu_dir: Path) -> None:
    """Serialised state (data only) restored into the running FMU: the closed loop's filter,
    integrators and rate-limit memory continue bit for bit."""
    fmu = open_fmu(fmu_dir / "HelixControllerHelixClosedLoop.fmu", "state")
    slave, vr = fmu.slave, fmu.vr
    names = ["azimuth", *(f"root_moment_oop_{b}" for b in (1, 2, 3))]

    def step(k: int) -> list[float]:
        psi = (0.75 * H * k) % (2 * math.pi)
        moments = [2e7 + 3e6 * math.cos(psi + 2 * math.pi * b / 3 + 0.01 * k) for b in range(3)]
        slave.setReal([vr[n] for n in names], [psi, *moments])
        slave.doStep(k * H, H)
        return slave.getReal([vr[n] for n in ("pitch_command_1", "pitch_command_2",
                                              "helix_integrator", "fixed_integrator")])

    for k in range(60):
        step(k)
    blob = slave.serializeFMUstate(slave.getFMUstate())
    run = [step(k) for k in range(60, 90)]
    slave.setFMUstate(slave.deSerializeFMUstate(blob))
    rerun = [step(k) for k in range(60, 90)]
    assert np.array_equal(np.array(run), np.array(rerun))
    assert np.max(np.abs(np.array(run)[:, 2])) > 0.0  # the integrators were in play
    slave.terminate()
    slave.freeInstance()


def test_scenario_refuses_a_negative_or_huge_reference(fmu_dir: Path) -> None:
    from helix_cosim.cosim.errors import ScenarioError

    for value in (-1.0, 5e7):
        raw = bem_scenario(fmu_dir, "helix_closed_loop",
                           controller_parameters={"moment_amplitude": value})
        with pytest.raises(ScenarioError, match="moment_amplitude"):
            scenario_from_dict(raw, source="test")
    assert scenario_from_dict(bem_scenario(fmu_dir, "helix_closed_loop"), source="test")
