"""NREL ROSCO as a controller FMU (HelixControllerRosco, docs/control.md "ROSCO controller FMU").

Checked against independent references: the region-2 rotor speed against our BEM steady
state for ROSCO's own (toolbox-tuned) torque gain, its AWC blade pitch against our open-loop
helix controller, the isolation of two instances, and ROSCO's own error message for a broken
input file. Skipped where the ``rosco`` package is not installed (the FMU is then not built).
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import bem_scenario
from fmpy import read_model_description
from fmu_helpers import open_fmu

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.fmi.build import rosco_missing

pytestmark = pytest.mark.skipif(bool(rosco_missing()), reason=f"ROSCO: {rosco_missing()}")

ST, U, D = 0.25, 9.0, 178.3
F_E = ST * U / D  # Hz
AMPLITUDE = math.radians(4.0)
START = 2.0  # s, ROSCO's rate-limited start (test_awc_blade_pitch_equals_our_open_loop_helix)


@pytest.fixture(scope="module")
def rosco_files(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``rosco_controller`` resources of the built FMU, unpacked."""
    out = tmp_path_factory.mktemp("rosco_fmu")
    with zipfile.ZipFile(fmu_dir / "HelixControllerRosco.fmu") as zf:
        zf.extractall(out)
    return out / "resources" / "rosco_controller"


def _controller(files: Path, tmp: Path, infile: Path | None = None):
    from helix_cosim.rosco.discon import DisconLibrary, RoscoController

    lib = files / "lib"
    library = DisconLibrary(lib / "libdiscon.so", tuple(sorted((lib / "deps").glob("*"))))
    return RoscoController(library, infile or files / "DISCON.IN", tmp)


def _measurements(rotor_speed: float, azimuth: float, torque: float):
    from helix_cosim.rosco.discon import Measurements

    return Measurements(azimuth=azimuth, rotor_speed=rotor_speed,
                        generator_speed=50.0 * rotor_speed, blade_pitch=(0.0, 0.0, 0.0),
                        root_moment_oop=(1e7, 1e7, 1e7), wind_speed=9.0,
                        generator_torque=torque, generator_efficiency=0.94)


def _torques(ctrls: list, speeds: list[float], n: int = 200, dt: float = 0.05) -> np.ndarray:
    """Step the controllers in turn (interleaved) with constant speeds; torque per step."""
    out = np.zeros((n, len(ctrls)))
    last = [0.0] * len(ctrls)
    for k in range(n):
        for j, (c, w) in enumerate(zip(ctrls, speeds, strict=True)):
            cmd = c.call(0 if k == 0 else 1, k * dt, dt, _measurements(w, w * k * dt, last[j]))
            last[j] = out[k, j] = cmd.generator_torque
    return out


def test_two_instances_in_one_process_are_independent(rosco_files: Path, tmp_path: Path):
    """Two ROSCO instances stepped in turn with different speeds answer exactly what each
    answers alone; a second first call on one library copy is refused by ROSCO (its state is
    global per loaded library, which is why each instance loads its own copy)."""
    speeds = [0.70, 0.85]  # rad/s, region 2 and near rated
    together = _torques([_controller(rosco_files, tmp_path) for _ in speeds], speeds)
    alone = np.column_stack([_torques([_controller(rosco_files, tmp_path)], [w])[:, 0]
                             for w in speeds])
    np.testing.assert_array_equal(together, alone)
    assert abs(together[-1, 1] - together[-1, 0]) > 1e4  # the two really differ (N m)
    from helix_cosim.rosco.discon import RoscoError

    c = _controller(rosco_files, tmp_path)
    c.call(0, 0.0, 0.05, _measurements(0.7, 0.0, 0.0))
    with pytest.raises(RoscoError, match="already been loaded"):
        c.call(0, 0.0, 0.05, _measurements(0.7, 0.0, 0.0))


def test_a_broken_input_file_names_the_file_and_rosco_message(rosco_files: Path,
                                                              tmp_path: Path):
    from helix_cosim.rosco.discon import RoscoError
    from helix_cosim.rosco.infile import replace_entries

    bad = tmp_path / "broken" / "DISCON.IN"
    bad.parent.mkdir()
    bad.write_text(replace_entries((rosco_files / "DISCON.IN").read_text(),
                                   {"PC_RefSpd": -1.0}))
    with pytest.raises(RoscoError) as err:
        _controller(rosco_files, tmp_path, bad).call(0, 0.0, 0.05,
                                                      _measurements(0.7, 0.0, 0.0))
    assert str(bad) in str(err.value)
    assert "PC_RefSpd must be greater than zero" in str(err.value)  # ROSCO's own words


def _run(fmu_dir: Path, out: Path, strategy: str, stop_time: float, **kw) -> dict:
    raw = bem_scenario(fmu_dir, strategy, stop_time=stop_time, base_step=0.05,
                       name=f"rosco_{strategy}_{kw.pop('tag', '')}", **kw)
    raw["wind"]["shear_exponent"] = 0.0  # uniform: the BEM steady state is the reference
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=out)
    assert result.status == "completed"
    ds = open_timeseries(result.folder)
    return {str(k): ds[k].values for k in ds.data_vars} | {"time": ds["time"].values}


def test_region2_rotor_speed_follows_each_torque_law(fmu_dir: Path, rosco_files: Path,
                                                     rotor, props, tmp_path: Path):
    """BEM scenario at 9 m/s, each turbine started at the steady state its torque law gives
    (our BEM, ``steady_operating_point``): over 20 s the ROSCO and our controller's rotor
    speeds stay within 0.3 % of it. ROSCO's toolbox gain (Cp max of the surface at its TSR,
    8.0) is lower than the DTU controller's k_opt (TSR 7.5), so ROSCO turns faster: the
    tolerance stated for 'ROSCO vs ours' is that predicted difference +- 0.5 %."""
    from helix_cosim.rosco.infile import read_entries
    from helix_cosim.turbine.steady import steady_operating_point

    k_rosco = float(read_entries((rosco_files / "DISCON.IN").read_text())["VS_Rgn2K"]) \
        * props.gearbox_ratio ** 3  # LSS
    speeds = {}
    for strategy, k_opt in (("rosco", k_rosco), ("greedy", props.k_opt)):
        steady = steady_operating_point(rotor, U, 0.0, k_opt=k_opt,
                                        min_rotor_speed=props.min_rotor_speed)
        run = _run(fmu_dir, tmp_path, strategy, 20.0,
                   turbine_parameters={"initial_rotor_speed": steady.rotor_speed,
                                       "initial_pitch": 0.0})
        w = run["T1_turbine.rotor_speed"][-40:].mean()
        assert w == pytest.approx(steady.rotor_speed, rel=3e-3), strategy
        assert np.abs(run["T1_controller.pitch_command_1"]).max() < 1e-6  # fine pitch
        speeds[strategy] = (w, steady.rotor_speed)
    predicted = speeds["rosco"][1] / speeds["greedy"][1]
    measured = speeds["rosco"][0] / speeds["greedy"][0]
    assert 1.0 < predicted < 1.15
    assert measured == pytest.approx(predicted, abs=5e-3)


def _drive(fmu: Path, parameters: dict[str, float], n: int = 2400, dt: float = 0.05,
           rotor_speed: float = 0.7566) -> tuple[np.ndarray, np.ndarray]:
    """Run a controller FMU alone with a constant region-2 rotor speed: (t, pitch [n, 3])."""
    opened = open_fmu(fmu, "drive", initialize=False)
    slave, vr = opened.slave, opened.vr
    slave.enterInitializationMode()
    opened.set(parameters)  # by FMI type: ``mode`` is an Integer

    def inputs(t: float) -> None:
        names = ["azimuth", "rotor_speed", "generator_speed", "wind_speed"]
        slave.setReal([vr[k] for k in names],
                      [(rotor_speed * t) % (2 * math.pi), rotor_speed, 50 * rotor_speed, U])

    inputs(0.0)
    slave.exitInitializationMode()
    out = [f"pitch_command_{b}" for b in (1, 2, 3)]
    t = np.arange(n) * dt
    pitch = np.zeros((n, 3))
    for k, tk in enumerate(t):  # pitch[k]: the commands computed at t_k from inputs at t_k
        inputs(tk)
        slave.doStep(currentCommunicationPoint=tk, communicationStepSize=dt)
        pitch[k] = slave.getReal([vr[o] for o in out])
    slave.terminate()
    slave.freeInstance()
    return t, pitch


@pytest.mark.parametrize(("direction", "mode", "expected_phase"),
                         [("ccw", 1, -90.0), ("cw", 2, 90.0)])
def test_awc_blade_pitch_equals_our_open_loop_helix(fmu_dir: Path, direction: str, mode: int,
                                                    expected_phase: float) -> None:
    """Same inputs (region 2, constant speed, 120 s) into ROSCO (AWC_Mode 1, phase 0) and our
    helix_<direction> FMU: after fitting only ROSCO's excitation phase c on the first run, a
    second ROSCO run with that c gives our blade pitch to 0.01 deg on every blade and step.
    The fitted c is the one docs/control.md derives (-90 deg CCW, +90 deg CW). The first
    START s are left out: ROSCO rate-limits its commands (PC_MaxRat, 10 deg/s) from the
    measured pitch (0) of the first call, ours jumps to the helix pitch at once."""
    helix = {"amplitude": AMPLITUDE, "strouhal": ST}
    t, ours = _drive(fmu_dir / f"HelixControllerHelix{direction.capitalize()}.fmu", helix)
    _, rosco0 = _drive(fmu_dir / "HelixControllerRosco.fmu", {**helix, "mode": mode})
    # ROSCO with phase c: A cos(x - n c), x = omega_e t - n psi_b (phase 0: A cos x, checked
    # first); fit our pitch as A cos(x + phi) = A (cos phi cos x - sin phi sin x) by least
    # squares over all blades and steps, then c = -n phi
    keep = t >= START
    t, ours, rosco0 = t[keep], ours[keep], rosco0[keep]
    psi = 0.7566 * t[:, None] + np.arange(3) * 2 * np.pi / 3
    n = -1 if direction == "ccw" else 1
    x = 2 * np.pi * F_E * t[:, None] - n * psi
    assert np.abs(rosco0 - AMPLITUDE * np.cos(x)).max() < math.radians(0.01)
    basis = np.column_stack([np.cos(x).ravel(), -np.sin(x).ravel()]) * AMPLITUDE
    (cos_phi, sin_phi), *_ = np.linalg.lstsq(basis, ours.ravel(), rcond=None)
    phase = -n * math.degrees(math.atan2(sin_phi, cos_phi))
    assert (phase - expected_phase + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=0.5)
    _, rosco = _drive(fmu_dir / "HelixControllerRosco.fmu",
                      {**helix, "mode": mode, "excitation_phase": math.radians(phase)})
    assert np.abs(rosco[keep] - ours).max() < math.radians(0.01)


def test_baseline_mode_has_no_excitation_and_a_bad_mode_is_refused(fmu_dir: Path) -> None:
    _, base = _drive(fmu_dir / "HelixControllerRosco.fmu", {"mode": 0}, n=200)
    assert np.abs(base).max() < 1e-6
    with pytest.raises(Exception):  # noqa: B017 - fmpy raises a plain exception on failure
        _drive(fmu_dir / "HelixControllerRosco.fmu", {"mode": 5}, n=10)


def test_mode_is_an_integer_whose_other_values_are_refused_by_name(fmu_dir: Path) -> None:
    """``mode`` is declared an FMI Integer (like the turbine's flags): a Real cannot be set
    on it, and a whole number that is no mode fails the initialisation with a logged error
    that lists the modes."""
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    path = fmu_dir / "HelixControllerRosco.fmu"
    mode = next(v for v in read_model_description(str(path)).modelVariables
                if v.name == "mode")
    assert (mode.type, mode.causality, mode.start) == ("Integer", "parameter", "0")
    messages: list[str] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(
        lambda _env, _inst, _status, _cat, msg: messages.append(msg.decode()))
    fmu = open_fmu(path, "bad_mode", initialize=False, callbacks=callbacks, logging_on=True)
    fmu.slave.enterInitializationMode()
    with pytest.raises(Exception):  # noqa: B017 - fmpy raises a plain exception on failure
        fmu.slave.setReal([fmu.vr["mode"]], [1.0])
    assert any("(mode) is not a Real" in m for m in messages)
    fmu.set({"mode": 7})
    with pytest.raises(Exception):  # noqa: B017
        fmu.slave.exitInitializationMode()
    assert any("mode 7: allowed -1 (as_in_file), 0 (baseline), 1 (helix_ccw)" in m
               for m in messages), messages[-3:]
    fmu.slave.freeInstance()


def test_rosco_in_a_short_les_run(fmu_dir: Path, tmp_path: Path) -> None:
    """Coupled to the LES (coarse grid, 3.2 s): the ROSCO turbine runs with the helix on, its
    rotor keeps turning near the region-2 speed and its torque stays on ROSCO's K omega^2
    curve."""
    raw = {
        "scenario": {"name": "rosco_les"},
        "simulation": {"stop_time": 3.2, "base_step": 0.2, "record_interval": 0.4,
                       "fmu_dir": str(fmu_dir), "progress": False},
        "flow": {"inflow": "uniform", "rate": 4,
                 "parameters": {"nx": 64, "ny": 32, "nz": 24, "dx": 40.0, "dy": 40.0,
                                "dz": 40.0}},
        "turbines": [{"name": "T1", "strategy": "rosco", "position": [535.0, 640.0, 119.0],
                      "controller_parameters": {"mode": 1, "amplitude_deg": 2.0}}],
    }
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    assert result.status == "completed"
    ds = open_timeseries(result.folder)
    w = ds["T1_turbine.rotor_speed"].values
    assert np.all((w > 0.6) & (w < 0.9))
    pitch = ds["T1_controller.pitch_command_1"].values
    assert np.abs(pitch).max() > math.radians(1.0)  # the helix excitation is on
    from helix_cosim.rosco.infile import read_entries

    # ROSCO's torque follows K omega_f^2 of its low-passed (0.4 Hz) generator speed, so it
    # lies within K omega^2 of the lowest and highest speed of the run
    k = float(read_entries(_discon_text(fmu_dir))["VS_Rgn2K"])
    torque = ds["T1_controller.generator_torque_command"].values
    generator_speed = ds["T1_turbine.generator_speed"].values
    assert np.all(torque >= 0.999 * k * generator_speed.min() ** 2)
    assert np.all(torque <= 1.001 * k * generator_speed.max() ** 2)


def _discon_text(fmu_dir: Path) -> str:
    with zipfile.ZipFile(fmu_dir / "HelixControllerRosco.fmu") as zf:
        return zf.read("resources/rosco_controller/DISCON.IN").decode()


def test_build_without_rosco_names_the_reason(monkeypatch, tmp_path: Path) -> None:
    """Asked for explicitly where ROSCO is missing, the build says why (``make fmus``
    skips the FMU with the same reason and builds the others)."""
    from helix_cosim.fmi import build

    monkeypatch.setattr(build, "rosco_missing", lambda: "the 'rosco' package is not installed")
    with pytest.raises(build.FmuBuildError, match="HelixControllerRosco: the 'rosco' package"):
        build.build_all(tmp_path, only=["HelixControllerRosco"], verbose=False)


def test_mode_and_awc_entries() -> None:
    from helix_cosim.rosco.awc import awc_entries

    ccw = awc_entries(1, math.radians(4.0), F_E, -math.pi / 2)
    assert ccw["AWC_n"] == [-1] and ccw["AWC_clockangle"] == [pytest.approx(270.0)]
    assert ccw["AWC_amp"] == [pytest.approx(4.0)] and ccw["AWC_freq"] == [F_E]
    assert awc_entries(2, 0.1, F_E, 0.0)["AWC_n"] == [1]
    assert awc_entries(0, 0.1, F_E, 0.0) == {"AWC_Mode": 0}
    assert awc_entries(-1, 0.1, F_E, 0.0) == {}
    with pytest.raises(ValueError, match=r"mode 5.*0 \(baseline\), 1 \(helix_ccw\)"):
        awc_entries(5, 0.1, F_E, 0.0)


def test_the_fmu_records_the_rosco_version_and_tuning_inputs(fmu_dir: Path,
                                                             rosco_files: Path) -> None:
    import importlib.metadata

    from helix_cosim.fmi.helix_controller_rosco import provenance
    from helix_cosim.rosco.tuning import tuning_inputs

    record = provenance(rosco_files.parent)
    assert record["rosco_version"] == importlib.metadata.version("rosco")
    assert record["tuning_inputs"]["turbine_params"]["TSR_operational"] == \
        tuning_inputs()["turbine_params"]["TSR_operational"]
    header = _discon_text(fmu_dir).splitlines()[0]
    assert f"ROSCO toolbox {record['rosco_version']}" in header


CL_STOP, CL_WINDOW = 140.0, 80.0  # s: run, fit over the last ~one helix period (79 s)


@pytest.mark.parametrize(("mode", "sigma"), [(3, 1), (4, -1)])
def test_closed_loop_awc_tracks_the_moment_reference(fmu_dir: Path, rosco_files: Path,
                                                     tmp_path: Path, mode: int,
                                                     sigma: int) -> None:
    """ROSCO's closed-loop PR AWC (modes 3 CCW, 4 CW; gains from the build's BEM moment
    sensitivity) in a BEM scenario at 9 m/s with shear 0.1, base step 0.2 s: over the last 80 s
    of 140 s the MBC tilt/yaw root moments (ROSCO's own Coleman transform = our
    ``mbc_forward``), fitted at f_e, have the reference amplitude (default 4.33e6 N m) to 5 %
    and its phase (tilt 180 deg, yaw 180 + sigma 90 deg) to 5 deg (found: 0.1 ... 1.0 %,
    0.1 ... 0.8 deg; the loop's envelope time constant is 20 s); the blade pitch stays inside
    ROSCO's pitch limits and the tilt/yaw pitch is that of a helix (1 ... 5 deg)."""
    from helix_cosim.control.helix_closed_loop import DEFAULT_MOMENT_AMPLITUDE
    from helix_cosim.control.mbc import mbc_forward
    from helix_cosim.rosco.infile import read_entries

    raw = bem_scenario(fmu_dir, "rosco", stop_time=CL_STOP, base_step=0.2,
                       name=f"rosco_cl{mode}", controller_parameters={"mode": mode},
                       turbine_parameters={"initial_rotor_speed": 0.807,
                                           "initial_pitch": 0.0})
    raw["wind"]["shear_exponent"] = 0.1
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    assert result.status == "completed"
    ds = open_timeseries(result.folder)
    t = ds["time"].values
    keep = t >= t[-1] - CL_WINDOW
    moments = np.column_stack([ds[f"T1_turbine.root_moment_oop_{b}"].values for b in (1, 2, 3)])
    _, tilt, yaw = mbc_forward(moments, ds["T1_turbine.azimuth"].values)
    w = 2 * math.pi * F_E
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())])
    for name, x, phase in (("tilt", tilt, 180.0), ("yaw", yaw, 180.0 + sigma * 90.0)):
        (s, c, _), *_ = np.linalg.lstsq(basis, x[keep], rcond=None)
        assert np.hypot(s, c) == pytest.approx(DEFAULT_MOMENT_AMPLITUDE, rel=0.05), name
        error = (math.degrees(math.atan2(c, s)) - phase + 180.0) % 360.0 - 180.0
        assert abs(error) < 5.0, (name, error)
    limits = read_entries((rosco_files / "DISCON.IN").read_text())
    low, high = float(limits["PC_MinPit"]), float(limits["PC_MaxPit"])
    pitch = np.column_stack([ds[f"T1_controller.pitch_command_{b}"].values for b in (1, 2, 3)])
    assert np.all((pitch >= low - 1e-6) & (pitch <= high + 1e-6))
    for name in ("pitch_tilt", "pitch_yaw"):
        peak = math.degrees(np.abs(ds[f"T1_controller.{name}"].values[keep]).max())
        assert 1.0 < peak < 5.0, (name, peak)


def test_closed_loop_entries_and_gains() -> None:
    """The DISCON.IN entries of modes 3 / 4 and the PR gains of ``awc_gains``."""
    from helix_cosim.rosco.awc import awc_entries, closed_loop_entries
    from helix_cosim.rosco.awc_gains import pr_gains, scaled_sensitivity

    ccw = closed_loop_entries(3, 4e6, math.pi, F_E, 1e-9, 2e-9)
    assert ccw["AWC_Mode"] == 4 and ccw["AWC_NumModes"] == 2
    assert ccw["AWC_clockangle"] == [pytest.approx(0.0), pytest.approx(90.0)]
    assert ccw["AWC_amp"] == [4e6, 4e6] and ccw["AWC_CntrGains"] == [1e-9, 2e-9]
    cw = closed_loop_entries(4, 4e6, math.pi / 2, F_E, 1e-9, 2e-9)
    assert cw["AWC_clockangle"] == [pytest.approx(270.0), pytest.approx(180.0)]
    kp, kr = pr_gains(-5e7, 0.2, 20.0)
    assert kp == pytest.approx(0.2 / 5e7) and kr == pytest.approx(2 * 1.2 / 20.0 / 5e7)
    assert scaled_sensitivity(-5e7, 9.0, 10.0) == pytest.approx(-5e7 * (10 / 9) ** 2)
    with pytest.raises(ValueError, match="closed-loop"):
        awc_entries(3, 0.1, F_E, 0.0)
    with pytest.raises(ValueError, match="awc_time_constant"):
        pr_gains(-5e7, 0.2, 0.0)
    with pytest.raises(ValueError, match="moment_amplitude"):
        closed_loop_entries(4, -1.0, math.pi, F_E, 1e-9, 2e-9)


def test_the_build_records_the_bem_moment_sensitivity(rosco_files: Path, props) -> None:
    """The build's dM/dtheta is that of our BEM rotor at ROSCO's region-2 point: the rotor
    speed is the BEM steady state under ROSCO's VS_Rgn2K (TSR about 8, 0.807 rad/s), and the
    sensitivity equals an independent finite difference of the BEM loads (+-1 deg of pure
    tilt pitch, one azimuth) to 2 %."""
    from helix_cosim.control.mbc import mbc_forward, mbc_inverse
    from helix_cosim.fmi.helix_controller_rosco import provenance
    from helix_cosim.turbine.bem import BEMRotor

    record = provenance(rosco_files.parent)["awc_moment_sensitivity"]
    assert record["rotor_speed"] == pytest.approx(0.807, rel=5e-3)
    rotor, h, psi = BEMRotor(props), math.radians(1.0), 0.3
    loads = [rotor.loads(U, record["rotor_speed"], mbc_inverse(0.0, s * h, 0.0, psi),
                         azimuth=psi).root_moment for s in (1.0, -1.0)]
    _, k_tilt, _ = mbc_forward((loads[0] - loads[1]) / (2 * h), psi)
    assert record["mean"] < 0.0  # pitch to feather lowers the moment
    assert record["mean"] == pytest.approx(k_tilt, rel=0.02)


def test_closed_loop_awc_converges_with_the_designed_time_constant(fmu_dir: Path,
                                                                   tmp_path: Path) -> None:
    """The PR gains' derivation (``awc_gains``: |k| from our BEM, Kr = 2 (1 + kp_n) / (T |k|))
    predicts the tracking error's envelope time constant T; a wrong moment sensitivity by a
    factor g would give about T / g. Mode 4 with T = 40 s, uniform 9 m/s (no static moment):
    the envelope |e_tilt + j e_yaw| of the error to the reference decays, fitted as an
    exponential over 10 ... 50 s, with T to 25 % (found: 43 s)."""
    from helix_cosim.control.helix_closed_loop import DEFAULT_MOMENT_AMPLITUDE
    from helix_cosim.control.mbc import mbc_forward

    time_constant = 40.0
    raw = bem_scenario(fmu_dir, "rosco", stop_time=50.0, base_step=0.2, name="rosco_cl_tau",
                       controller_parameters={"mode": 4, "awc_time_constant": time_constant},
                       turbine_parameters={"initial_rotor_speed": 0.807,
                                           "initial_pitch": 0.0})
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path)
    assert result.status == "completed"
    ds = open_timeseries(result.folder)
    t = ds["time"].values
    moments = np.column_stack([ds[f"T1_turbine.root_moment_oop_{b}"].values for b in (1, 2, 3)])
    _, tilt, yaw = mbc_forward(moments, ds["T1_turbine.azimuth"].values)
    x = 2 * math.pi * F_E * t + math.pi  # reference tilt phase; CW: yaw 90 deg behind
    envelope = np.hypot(tilt - DEFAULT_MOMENT_AMPLITUDE * np.sin(x),
                        yaw - DEFAULT_MOMENT_AMPLITUDE * np.sin(x - math.pi / 2))
    keep = t >= 10.0
    slope = np.polyfit(t[keep], np.log(envelope[keep]), 1)[0]
    assert -1.0 / slope == pytest.approx(time_constant, rel=0.25)
