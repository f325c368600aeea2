"""TurbineModel: drivetrain analytics, energy balance, spin-up to the steady state, outputs."""

import math

import numpy as np
import pytest

from helix_cosim.turbine.actuator import ActuatorParameters
from helix_cosim.turbine.bem import BEMRotor
from helix_cosim.turbine.model import TurbineConfig, TurbineModel, disk_average_shear_factor
from helix_cosim.turbine.steady import steady_operating_point

OUTPUT_NAMES = {
    "azimuth", "rotor_speed", "generator_speed",
    "blade_pitch_1", "blade_pitch_2", "blade_pitch_3",
    "blade_pitch_rate_1", "blade_pitch_rate_2", "blade_pitch_rate_3",
    "root_moment_oop_1", "root_moment_oop_2", "root_moment_oop_3",
    "aero_torque", "aero_power", "generator_power", "thrust",
    "tilt_moment", "yaw_moment", "rotor_wind_speed",
}  # fmt: skip




def test_outputs_have_exact_interface_names(props):
    m = TurbineModel(props)
    m.initialize(9.0, 0.74, 0.0)
    out = m.outputs()
    assert set(out) == OUTPUT_NAMES
    assert all(isinstance(v, float) for v in out.values())
    # Initial generator torque balances the aero torque.
    assert out["generator_power"] == pytest.approx(
        out["aero_power"] * props.generator_efficiency, rel=1e-12
    )


def test_vacuum_rotor_keeps_speed_and_decelerates_analytically(props):
    cfg = TurbineConfig(air_density=0.0)
    m = TurbineModel(props, cfg)
    w0 = 0.9
    m.initialize(9.0, w0, 0.0, azimuth=0.3)
    for dt in (0.05, 0.7, 1.3):
        m.step(dt, np.zeros(3), 0.0, 9.0)
    t = m.time
    out = m.outputs()
    assert out["rotor_speed"] == w0
    assert out["azimuth"] == pytest.approx((0.3 + w0 * t) % (2 * math.pi), abs=1e-12)
    assert out["aero_torque"] == 0.0 and out["thrust"] == 0.0

    # Generator torque only: d(omega)/dt = -G Q / J, omega and azimuth exact.
    q_gen = 1.2e5
    m.initialize(9.0, w0, 0.0)
    times = [0.3, 0.05, 2.0, 0.65]
    for dt in times:
        m.step(dt, np.zeros(3), q_gen, 9.0)
    t = sum(times)
    decel = props.gearbox_ratio * q_gen / props.drivetrain_inertia
    out = m.outputs()
    assert out["rotor_speed"] == pytest.approx(w0 - decel * t, rel=1e-13)
    assert out["azimuth"] == pytest.approx((w0 * t - 0.5 * decel * t**2) % (2 * math.pi), abs=1e-12)
    assert out["generator_power"] == pytest.approx(
        q_gen * props.gearbox_ratio * out["rotor_speed"] * props.generator_efficiency
    )


def test_energy_balance_in_wind(props):
    """0.5 J (w1^2 - w0^2) = integral of (Q_aero - G Q_gen) omega dt."""
    cfg = TurbineConfig(aero_max_substep=0.1)
    m = TurbineModel(props, cfg)
    m.initialize(8.0, 0.5, 0.0)
    q_gen = 0.5e5
    dt = 0.1
    e0 = 0.5 * props.drivetrain_inertia * 0.5**2
    work = 0.0
    prev = m.outputs()
    for _ in range(300):
        m.step(dt, np.zeros(3), q_gen, 8.0)
        out = m.outputs()
        # Loads held over the step at their start value; omega linear -> exact per step.
        p_net = (
            (prev["aero_torque"] - props.gearbox_ratio * q_gen)
            * 0.5
            * (prev["rotor_speed"] + out["rotor_speed"])
        )
        work += p_net * dt
        prev = out
    e1 = 0.5 * props.drivetrain_inertia * out["rotor_speed"] ** 2
    assert out["rotor_speed"] > 0.6  # the wind did spin it up
    assert e1 - e0 == pytest.approx(work, rel=1e-9)


def test_spin_up_to_torque_law_steady_state(props):
    cfg = TurbineConfig(aero_max_substep=0.25)
    m = TurbineModel(props, cfg)
    u = 9.0
    m.initialize(u, 0.45, 0.0)
    k_hss = props.k_opt_hss
    for _ in range(150):
        out = m.outputs()
        m.step(1.0, np.zeros(3), k_hss * out["generator_speed"] ** 2, u)
    steady = steady_operating_point(BEMRotor(props), u, 0.0)
    out = m.outputs()
    assert out["rotor_speed"] == pytest.approx(steady.rotor_speed, rel=1e-4)
    assert out["aero_power"] == pytest.approx(steady.aero_power, rel=1e-3)
    assert out["generator_power"] == pytest.approx(
        steady.aero_power * props.generator_efficiency, rel=2e-3
    )


def test_zero_wind_rotor_slows_down(props):
    m = TurbineModel(props)
    m.initialize(0.0, 0.8, 0.0)
    speeds = []
    for _ in range(20):
        m.step(0.5, np.zeros(3), 0.0, 0.0)
        speeds.append(m.outputs()["rotor_speed"])
    assert np.all(np.diff(speeds) < 0.0) and speeds[-1] > 0.7


def test_pitch_follows_command_and_reduces_power(props):
    m = TurbineModel(props)
    m.initialize(10.0, 0.85, 0.0)
    p0 = m.outputs()["aero_power"]
    cmd = np.radians([3.0, 3.0, 3.0])
    for _ in range(100):
        m.step(0.1, cmd, 0.0, 10.0)
    out = m.outputs()
    assert out["blade_pitch_1"] == pytest.approx(cmd[0], abs=math.radians(0.01))
    assert abs(out["blade_pitch_rate_1"]) < math.radians(0.01)
    assert out["aero_power"] < p0 * (out["rotor_speed"] / 0.85) ** 3


def test_step_is_independent_of_caller_dt(props):
    def run(dt, n):
        m = TurbineModel(props, TurbineConfig(shear_exponent=0.15))
        m.initialize(9.0, 0.7, 0.0)
        for _ in range(n):
            m.step(dt, np.radians([1.0, 2.0, 0.5]), 5e4, 9.0)
        return m.outputs()

    a, b = run(0.05, 40), run(2.0, 1)
    for k in a:
        assert a[k] == pytest.approx(b[k], rel=1e-9, abs=1e-9), k


def test_shear_in_model_tilt_and_rotor_wind(props):
    m = TurbineModel(props, TurbineConfig(shear_exponent=0.2))
    m.initialize(9.0, 0.74, 0.0)
    out = m.outputs()
    assert out["tilt_moment"] > 0.0
    # Disk average of (z/z_hub)^0.2 over a 89 m rotor at 119 m: slightly below 1 (concave).
    factor = disk_average_shear_factor(0.2, props.tip_radius, props.hub_height)
    assert 0.98 < factor < 1.0
    assert out["rotor_wind_speed"] == pytest.approx(9.0 * factor)
    # Linear profile (alpha = 1): the disk average is exactly the hub value.
    assert disk_average_shear_factor(1.0, 89.2, 119.0) == pytest.approx(1.0, abs=1e-12)


def test_config_and_call_errors(props):
    with pytest.raises(ValueError, match="inflow_mode"):
        TurbineConfig(inflow_mode="les")
    with pytest.raises(ValueError, match="air_density"):
        TurbineConfig(air_density=-1.0)
    m = TurbineModel(props)
    with pytest.raises(RuntimeError, match="initialize"):
        m.outputs()
    m.initialize(9.0, 0.7, 0.0)
    with pytest.raises(ValueError, match="dt"):
        m.step(-0.1, np.zeros(3), 0.0, 9.0)
    with pytest.raises(ValueError, match="wind_speed"):
        m.step(0.1, np.zeros(3), 0.0, float("nan"))
    with pytest.raises(ValueError, match="coupled"):
        m.actuator_points()


def test_actuator_parameters_reach_the_model(props):
    slow = ActuatorParameters(natural_frequency=0.2, max_rate=math.radians(1.0))
    m = TurbineModel(props, TurbineConfig(actuator=slow))
    m.initialize(9.0, 0.7, 0.0)
    m.step(1.0, np.radians([5.0, 5.0, 5.0]), 0.0, 9.0)
    assert m.outputs()["blade_pitch_1"] <= math.radians(1.0) * 1.0 + 1e-12


def test_state_copy_and_pickle_give_identical_continuation(props):
    """FMU get/set state deep-copies or pickles the model: rollback must be exact."""
    import copy
    import pickle

    m = TurbineModel(
        props, TurbineConfig(shear_exponent=0.1, actuator=ActuatorParameters(dead_time=0.2))
    )
    m.initialize(9.0, 0.7, 0.0)
    m.step(0.35, np.radians([1.0, 0.0, 2.0]), 5e4, 9.0)
    saved, blob = copy.deepcopy(m), pickle.dumps(m)
    m.step(0.5, np.radians([2.0, 1.0, 0.0]), 6e4, 9.5)
    for clone in (saved, pickle.loads(blob)):
        clone.step(0.5, np.radians([2.0, 1.0, 0.0]), 6e4, 9.5)
        assert clone.outputs() == m.outputs()


def test_azimuth_wraps_into_half_open_interval():
    from helix_cosim.turbine.drivetrain import Drivetrain

    d = Drivetrain(1.0, 1.0, 1.0)
    d.reset(0.0, -1e-17)
    assert 0.0 <= d.azimuth < 2 * math.pi
    d.reset(1.0, 2 * math.pi - 1e-3)
    d.step(0.002, 0.0, 0.0)
    assert d.azimuth == pytest.approx(1e-3)
