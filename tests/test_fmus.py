"""Every FMU is real: valid, self-describing, useful alone in fmpy, exact state rollback."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from fmu_helpers import open_fmu

from helix_cosim.fmi.build import RECIPES, ROSCO_MODEL, rosco_missing

MODELS = [pytest.param(r.model, marks=pytest.mark.skipif(
    r.model == ROSCO_MODEL and bool(rosco_missing()), reason=f"ROSCO: {rosco_missing()}"))
    for r in RECIPES]


@pytest.mark.parametrize("model", MODELS)
def test_fmu_validates_and_carries_units(fmu_dir: Path, model: str) -> None:
    path = fmu_dir / f"{model}.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.defaultExperiment is not None and float(md.defaultExperiment.stepSize) > 0
    unit_names = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, v.name
            assert v.unit in unit_names
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        # self-contained: the package travels in resources/
        assert "resources/helix_cosim/__init__.py" in names
        assert "resources/helix_cosim/data/dtu10mw/blade.csv" in names
        root = ET.fromstring(zf.read("modelDescription.xml"))
    # ROSCO keeps its state inside the compiled library: no FMU state save/restore
    saves = "false" if model == ROSCO_MODEL else "true"
    assert root.find("CoSimulation").get("canGetAndSetFMUstate") == saves


def test_turbine_fmu_alone_spins_up(fmu_dir: Path) -> None:
    res = simulate_fmu(str(fmu_dir / "HelixTurbine.fmu"), stop_time=60.0,
                       output=["rotor_speed", "aero_torque", "thrust", "azimuth"])
    w = res["rotor_speed"]
    assert w[0] == pytest.approx(0.3)
    assert np.all(np.diff(w) > -1e-9)  # no generator torque: it only accelerates
    assert w[-1] > 2 * w[0]
    assert np.all(res["thrust"] > 0)
    assert np.all((res["azimuth"] >= 0) & (res["azimuth"] < 2 * math.pi))


def test_turbine_outputs_at_t0_follow_its_inputs(fmu_dir: Path) -> None:
    """After initialisation the outputs are those of the state and the inputs: with the
    default zero torque input the generator gives no power at t = 0 (and at every later
    sample), while the rotor already turns and the aerodynamic power is there."""
    res = simulate_fmu(str(fmu_dir / "HelixTurbine.fmu"), stop_time=1.0,
                       output=["generator_power", "aero_power", "rotor_speed"])
    assert np.all(res["generator_power"] == 0.0)
    assert res["aero_power"][0] > 0.0 and res["rotor_speed"][0] == pytest.approx(0.3)


def test_controller_fmu_alone_answers_sensibly(fmu_dir: Path) -> None:
    res = simulate_fmu(str(fmu_dir / "HelixControllerHelixCcw.fmu"), stop_time=160.0,
                       output=["pitch_command_1", "pitch_command_2", "pitch_tilt", "pitch_yaw",
                               "generator_torque_command"])
    # inputs at their start values: 9 m/s operating point, azimuth 0
    k_hss = 13013100.0 / 50**3
    omega_g = 50 * 7.224695 * 2 * math.pi / 60
    assert res["generator_torque_command"][-1] == pytest.approx(k_hss * omega_g**2, rel=0.02)
    amp = math.radians(2.5)
    assert np.max(np.hypot(res["pitch_tilt"], res["pitch_yaw"])) == pytest.approx(amp, rel=1e-6)
    # psi_1 = 0 held: theta_1 = A sin(omega_e t) (the CCW helix at a fixed rotor)
    t = res["time"]
    f_e = 0.25 * 9.0 / 178.3
    assert np.allclose(res["pitch_command_1"], amp * np.sin(2 * math.pi * f_e * t), atol=1e-3)


def test_state_save_and_restore_is_exact(fmu_dir: Path) -> None:
    fmu = open_fmu(fmu_dir / "HelixTurbine.fmu", "state",
                   parameters={"initial_rotor_speed": 0.75})
    slave, vr = fmu.slave, fmu.vr
    slave.setReal([vr["pitch_command_1"], vr["generator_torque_command"]], [0.05, 1.0e5])
    for k in range(20):
        slave.doStep(k * 0.1, 0.1)
    state = slave.getFMUstate()
    blob = slave.serializeFMUstate(state)
    outs = [vr[n] for n in ("rotor_speed", "azimuth", "blade_pitch_1", "thrust")]
    run = []
    for k in range(20, 40):
        slave.doStep(k * 0.1, 0.1)
        run.append(slave.getReal(outs))
    slave.setFMUstate(slave.deSerializeFMUstate(blob))
    rerun = []
    for k in range(20, 40):
        slave.doStep(k * 0.1, 0.1)
        rerun.append(slave.getReal(outs))
    assert np.array_equal(np.array(run), np.array(rerun))
    slave.terminate()
    slave.freeInstance()


def test_turbine_fmu_coupled_mode_point_interface(fmu_dir: Path) -> None:
    """Coupled mode: velocities in, forces out at 16 x 32 actuator points; the forces on the
    fluid sum to minus the rotor thrust."""
    n = 16 * 32
    # inflow_mode, an Enumeration, is set as an Integer; a uniform 6 m/s axial velocity at
    # every point (as if induced from 9 m/s)
    fmu = open_fmu(fmu_dir / "HelixTurbine.fmu", "coupled", parameters={
        "inflow_mode": 1, "initial_rotor_speed": 0.75,
        **{f"point_u_{k}": 6.0 for k in range(n)}})
    slave, vr = fmu.slave, fmu.vr
    assert all(f"point_{c}_{k}" in vr for c in "uvw" for k in (0, n - 1))
    assert f"point_u_{n}" not in vr
    slave.setReal([vr["generator_torque_command"]], [5.0e4])
    slave.doStep(0.0, 0.5)
    fx = np.array(slave.getReal([vr[f"point_fx_{k}"] for k in range(n)]))
    thrust = slave.getReal([vr["thrust"]])[0]
    assert thrust > 1e5
    assert np.all(fx <= 0.0)  # the rotor pushes the air upstream
    assert -fx.sum() == pytest.approx(thrust, rel=1e-9)
    slave.terminate()
