"""WindTurbineController: outputs contract, strategies in the loop, spectra, filters, state."""

from __future__ import annotations

import copy
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from helix_cosim.control import (
    OUTPUT_NAMES,
    ControllerConfig,
    Greedy,
    Measurements,
    WindTurbineController,
    excitation_frequency,
    make_strategy,
)

INTERFACES = Path(__file__).resolve().parents[1] / "docs" / "interfaces.md"
A = math.radians(4.0)
FE = excitation_frequency(0.25, 9.0, 178.3)
F_ROTOR = 0.12  # Hz, about the rotor frequency at 9 m/s
DT = 0.1


def _constant_speed_run(strategy, duration: float, f_rotor: float = F_ROTOR, moments=None):
    """Rotor at constant speed below rated fed to the controller; returns (t, outputs)."""
    cfg = ControllerConfig()
    ctrl = WindTurbineController(cfg, strategy)
    omega = 2.0 * math.pi * f_rotor
    n = int(round(duration / DT))
    t = np.arange(n) * DT
    rows = []
    for k, tk in enumerate(t):
        azimuth = (omega * tk) % (2.0 * math.pi)
        m = Measurements(
            azimuth=azimuth,
            rotor_speed=omega,
            generator_speed=cfg.gearbox_ratio * omega,
            blade_pitch=np.zeros(3),
            root_moment_oop=np.zeros(3) if moments is None else moments(tk, azimuth),
        )
        if k == 0:
            ctrl.reset(tk, m)
        ctrl.step(tk, DT, m)
        rows.append(ctrl.outputs())
    return t, {name: np.array([r[name] for r in rows]) for name in rows[0]}


def _peak_frequency(x: np.ndarray, fmin: float = 0.02) -> float:
    window = np.hanning(x.size)
    spectrum = np.abs(np.fft.rfft((x - x.mean()) * window))
    freqs = np.fft.rfftfreq(x.size, DT)
    spectrum[freqs < fmin] = 0.0
    return float(freqs[np.argmax(spectrum)])


def test_outputs_are_exactly_the_contract_names():
    """Every controller output named in docs/interfaces.md, and nothing else."""
    text = INTERFACES.read_text()
    section = text.split("## Controller FMUs", 1)[1].split("Strategies and their", 1)[0]
    outputs = section.split("Outputs:", 1)[1]
    names: set[str] = set()
    for token in re.findall(r"`([a-z_0-9.]+)`", outputs):
        if token.endswith("1..3"):
            names |= {token.replace("1..3", str(b)) for b in (1, 2, 3)}
        else:
            names.add(token)
    ctrl = WindTurbineController(ControllerConfig(), Greedy())
    assert set(ctrl.outputs()) == names == set(OUTPUT_NAMES)


@pytest.mark.parametrize(("direction", "sign"), [("ccw", 1.0), ("cw", -1.0)])
def test_helix_blade_pitch_spectrum_peaks_at_rotor_plus_minus_excitation(direction, sign):
    duration = 1200.0  # frequency resolution 0.83 mHz, f_e = 12.6 mHz
    strategy = make_strategy(f"helix_{direction}", {"amplitude": A, "strouhal": 0.25})
    _, out = _constant_speed_run(strategy, duration)
    resolution = 1.0 / duration
    for b in (1, 2, 3):
        peak = _peak_frequency(out[f"pitch_command_{b}"])
        assert abs(peak - (F_ROTOR + sign * FE)) <= resolution
    # The amplitude of every blade's swing is A (the helix does not clip at -5 deg).
    assert np.max(out["pitch_command_1"]) == pytest.approx(A, rel=2e-3)
    assert np.min(out["pitch_command_1"]) == pytest.approx(-A, rel=2e-3)
    np.testing.assert_allclose(out["pitch_collective"], 0.0)


def test_helix_exact_blade_pitch_with_compensation():
    """theta_b = g A sin(psi_b + offset + w t) in the loop (CCW, gain g, azimuth offset)."""
    strategy = make_strategy(
        "helix_ccw", {"amplitude": A, "azimuth_offset": 0.3, "amplitude_gain": 1.2}
    )
    t, out = _constant_speed_run(strategy, 100.0)
    psi1 = (2.0 * math.pi * F_ROTOR * t) % (2.0 * math.pi)
    for b in (1, 2, 3):
        psi_b = psi1 + (b - 1) * 2.0 * math.pi / 3.0
        expected = 1.2 * A * np.sin(psi_b + 0.3 + 2.0 * math.pi * FE * t)
        np.testing.assert_allclose(out[f"pitch_command_{b}"], expected, atol=1e-12)


def test_dic_collective_is_a_sinusoid_at_fe():
    strategy = make_strategy("dic", {"amplitude": A, "strouhal": 0.25})
    t, out = _constant_speed_run(strategy, 400.0)
    expected = A * np.sin(2.0 * math.pi * FE * t)
    for b in (1, 2, 3):
        np.testing.assert_allclose(out[f"pitch_command_{b}"], expected, atol=1e-12)
    np.testing.assert_allclose(out["pitch_collective"], expected, atol=1e-12)
    np.testing.assert_allclose([out["pitch_tilt"], out["pitch_yaw"]], 0.0)


def test_sic_adds_the_offset():
    _, out = _constant_speed_run(make_strategy("sic", {"pitch_offset": math.radians(2.0)}), 20.0)
    for b in (1, 2, 3):
        np.testing.assert_allclose(out[f"pitch_command_{b}"], math.radians(2.0))


def test_pitch_commands_are_clipped_to_the_actuator_range():
    cfg = ControllerConfig(min_pitch=math.radians(-2.0))
    strategy = make_strategy("helix_ccw", {"amplitude": A})
    ctrl = WindTurbineController(cfg, strategy)
    m = Measurements(0.0, 0.8, 40.0, np.zeros(3), np.zeros(3))
    lows = []
    for k in range(2000):
        m.azimuth = (0.75 * k * DT) % (2.0 * math.pi)
        ctrl.step(k * DT, DT, m)
        lows.append(ctrl.pitch_commands.min())
    assert min(lows) == pytest.approx(math.radians(-2.0))


def test_filtered_mbc_moments_steady_and_3p_ripple():
    """Root moments with a constant tilt/yaw pattern plus a 2P blade harmonic (a 3P ripple in
    the fixed frame): the filtered moments hold the constant and damp the ripple by the
    analog filter gain at 3P."""
    mt, my, ripple = 2.0e6, -1.0e6, 0.5e6

    def moments(t, azimuth):
        psi = azimuth + np.arange(3) * 2.0 * math.pi / 3.0
        return 5.0e6 + mt * np.cos(psi) + my * np.sin(psi) + ripple * np.cos(2.0 * psi)

    t, out = _constant_speed_run(Greedy(), 300.0, moments=moments)
    cfg = ControllerConfig()
    w3p = 2.0 * math.pi * 3.0 * F_ROTOR
    wc = 2.0 * math.pi * cfg.moment_filter_frequency
    zeta = cfg.moment_filter_damping
    gain_3p = wc**2 / abs(complex(wc**2 - w3p**2, 2.0 * zeta * wc * w3p))
    # Fixed-frame ripple amplitude of a blade 2P harmonic: (2/3)(3/2) ripple = ripple.
    tail = t > 100.0
    assert np.mean(out["tilt_moment_filtered"][tail]) == pytest.approx(mt, rel=1e-3)
    assert np.mean(out["yaw_moment_filtered"][tail]) == pytest.approx(my, rel=1e-3)
    amplitude = 0.5 * np.ptp(out["tilt_moment_filtered"][tail])
    assert amplitude == pytest.approx(ripple * gain_3p, rel=0.05)
    assert gain_3p < 0.06  # documented: -26 dB at 3P of 9 m/s


def test_moment_filter_default_lag_at_fe_is_small():
    cfg = ControllerConfig()
    wc = 2.0 * math.pi * cfg.moment_filter_frequency
    num, den = [wc**2], [1.0, 2.0 * cfg.moment_filter_damping * wc, wc**2]
    _, h = signal.freqs(num, den, worN=[2.0 * math.pi * FE])
    assert -math.degrees(np.angle(h[0])) < 15.0
    assert abs(h[0]) == pytest.approx(1.0, abs=1e-3)


def test_reset_at_steady_state_above_rated_gives_constant_outputs():
    cfg = ControllerConfig()
    pitch = math.radians(9.0)
    m = Measurements(
        azimuth=0.0,
        rotor_speed=cfg.rated_generator_speed / cfg.gearbox_ratio,
        generator_speed=cfg.rated_generator_speed,
        blade_pitch=np.full(3, pitch),
        root_moment_oop=np.full(3, 1.0e7),
        wind_speed=14.0,
    )
    ctrl = WindTurbineController(cfg, Greedy())
    ctrl.reset(0.0, m)
    first = ctrl.outputs()
    for k in range(100):
        ctrl.step(k * DT, DT, m)
    last = ctrl.outputs()
    for name in OUTPUT_NAMES:
        assert last[name] == pytest.approx(first[name], rel=1e-9, abs=1e-9), name
    assert last["pitch_command_1"] == pytest.approx(pitch)
    assert last["generator_torque_command"] == pytest.approx(
        cfg.rated_power / (cfg.generator_efficiency * cfg.rated_generator_speed)
    )


def test_state_pickles_and_instances_are_independent():
    strategy = make_strategy("helix_cw", {"amplitude": A})
    one = WindTurbineController(ControllerConfig(), strategy)
    two = WindTurbineController(ControllerConfig(), strategy)
    rng = np.random.default_rng(3)

    def meas(k):
        return Measurements(
            (0.7 * k * DT) % (2 * math.pi),
            0.9,
            45.0 + rng.normal(),
            np.zeros(3),
            rng.normal(size=3) * 1e6,
        )

    for k in range(50):
        one.step(k * DT, DT, meas(k))
    saved = pickle.dumps(one)
    clone = pickle.loads(saved)
    deep = copy.deepcopy(one)
    for k in range(50, 80):
        m = meas(k)
        one.step(k * DT, DT, m)
        clone.step(k * DT, DT, m)
        deep.step(k * DT, DT, m)
    assert clone.outputs() == one.outputs() == deep.outputs()
    assert two.outputs()["generator_speed_filtered"] == 0.0  # untouched instance


def test_changing_dt_keeps_running():
    ctrl = WindTurbineController(ControllerConfig(), Greedy())
    m = Measurements(0.0, 0.8, 40.0, np.zeros(3), np.zeros(3))
    ctrl.step(0.0, 0.1, m)
    ctrl.step(0.1, 0.1, m)
    ctrl.step(0.2, 0.03, m)
    assert ctrl.outputs()["generator_speed_filtered"] == pytest.approx(40.0)
    with pytest.raises(ValueError, match="dt"):
        ctrl.step(0.23, 0.0, m)


def test_config_from_dict_and_turbine():
    cfg = ControllerConfig.from_dict({"gearbox_ratio": 1, "max_torque": 15.6e6})
    assert cfg.gearbox_ratio == 1.0 and isinstance(cfg.gearbox_ratio, float)
    with pytest.raises(ValueError,
                       match=r"unknown ControllerConfig key 'gain'; allowed keys: gearbox_ratio"):
        ControllerConfig.from_dict({"gain": 1.0})
    assert ControllerConfig.from_turbine(None) == ControllerConfig()
    assert ControllerConfig.from_turbine({"rated_power": 5e6, "hub_height": 90}).rated_power == 5e6
    with pytest.raises(ValueError, match="fine_pitch"):
        ControllerConfig(fine_pitch=math.radians(-10.0))
    with pytest.raises(ValueError, match="generator_efficiency"):
        ControllerConfig(generator_efficiency=1.5)
    with pytest.raises(ValueError, match="pitch_kp"):
        ControllerConfig(pitch_kp=float("nan"))


def test_measurements_validation_and_fmi_names():
    values = {"azimuth": 1.0, "rotor_speed": 0.8, "generator_speed": 40.0, "wind_speed": 9.0}
    values |= {f"blade_pitch_{b}": 0.01 * b for b in (1, 2, 3)}
    values |= {f"root_moment_oop_{b}": 1e6 * b for b in (1, 2, 3)}
    m = Measurements.from_fmi(values)
    np.testing.assert_allclose(m.root_moment_oop, [1e6, 2e6, 3e6])
    del values["blade_pitch_2"]
    with pytest.raises(ValueError, match="blade_pitch_2"):
        Measurements.from_fmi(values)
    with pytest.raises(ValueError, match="root_moment_oop"):
        Measurements(0.0, 0.8, 40.0, np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="generator_speed"):
        Measurements(0.0, 0.8, float("nan"))
