"""Wake-control mechanisms in the coupled LES (Case I, uniform laminar 9 m/s), coarse grid.

40 m cells (64 x 32 x 24) and a few hundred simulated seconds keep the three runs near a
minute in total. No wake-recovery test here: on this grid the greedy wake does not recover
monotonically between 3 and 7 D within a test's time, in laminar or turbulent inflow
(docs/flow.md, "Mechanisms"). The helix runs at the baseline St = 0.25 (period 79 s; at
St = 0.5 the 40 s period's wake circle shrinks below a metre on this grid); DIC uses
St = 0.5 (period 40 s) to fit 2.5 periods into 140 s.

Viewpoint of the turning direction (docs/flow.md): an observer upstream of the rotor looking
downstream (+x), z up; their right is -y. On that observer's picture the wake centre is
zeta = -(y - y_mean) + i (z - z_mean); zeta ~ c+ exp(+i w t) + c- exp(-i w t), and
|c+| > |c-| means the centre circles counter-clockwise for that observer. The rotor itself
turns clockwise for the same observer (docs/interfaces.md).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict

pytestmark = pytest.mark.slow

WIND, D, HUB = 9.0, 178.3, 119.0
COARSE = {"nx": 64, "ny": 32, "nz": 24, "dx": 40.0, "dy": 40.0, "dz": 40.0}
Y_HUB = 0.5 * COARSE["ny"] * COARSE["dy"]


def run(fmu_dir: Path, out: Path, strategy: str, stop: float, strouhal: float = 0.25):
    params = {} if strategy == "greedy" else {"amplitude_deg": 4.0, "strouhal": strouhal}
    raw = {
        "scenario": {"name": f"mechanism_{strategy}"},
        "simulation": {"stop_time": stop, "base_step": 0.2, "record_interval": 1.0,
                       "fmu_dir": str(fmu_dir), "progress": False},
        "wind": {"speed": WIND},
        "flow": {"inflow": "uniform", "rate": 4, "parameters": dict(COARSE)},
        "turbines": [{"name": "T1", "strategy": strategy, "position": [535.0, Y_HUB, HUB],
                      "controller_parameters": params}],
    }  # fmt: skip
    result = run_scenario(scenario_from_dict(raw, source="test"), output_dir=out)
    assert result.status == "completed"
    return open_timeseries(result.folder)


def circulation(t: np.ndarray, y: np.ndarray, z: np.ndarray, omega: float):
    """(|c+|, |c-|) [m] of the wake centre seen from upstream (module docstring), and the
    mean angular velocity [rad/s] of the centre about its mean position."""
    zeta = -(y - y.mean()) + 1j * (z - z.mean())
    c_plus = abs(np.mean(zeta * np.exp(-1j * omega * t)))
    c_minus = abs(np.mean(zeta * np.exp(1j * omega * t)))
    angle = np.unwrap(np.angle(zeta))
    return c_plus, c_minus, np.polyfit(t, angle, 1)[0]


@pytest.mark.parametrize("strategy, sign", [("helix_ccw", 1.0), ("helix_cw", -1.0)])
def test_helix_wake_centre_circles_at_the_excitation_period(fmu_dir, tmp_path, strategy, sign):
    ds = run(fmu_dir, tmp_path, strategy, stop=280.0)
    t = ds["time"].values
    late = t >= 130.0  # the wake reached 3 D (535 m at ~7 m/s) after ~80 s
    omega = 2.0 * math.pi * 0.25 * WIND / D
    y = ds["flow.T1_probe_3D_wake_y"].values[late]
    z = ds["flow.T1_probe_3D_wake_z"].values[late]
    c_plus, c_minus, rate = circulation(t[late], y, z, omega)
    turning, other = (c_plus, c_minus) if sign > 0 else (c_minus, c_plus)
    assert turning > 1.0  # m: a real circle (4 m measured), not grid noise
    assert turning > 5.0 * other  # one sense of rotation, at the excitation frequency
    # the centre goes round once per excitation period, in that sense
    assert sign * rate == pytest.approx(omega, rel=0.2)


def test_dic_thrust_oscillates_at_the_excitation_frequency(fmu_dir, tmp_path):
    strouhal = 0.5
    ds = run(fmu_dir, tmp_path, "dic", stop=140.0, strouhal=strouhal)
    t = ds["time"].values
    m = t >= 40.0
    thrust = ds["T1_turbine.thrust"].values[m]
    tt = t[m]
    omega = 2.0 * math.pi * strouhal * WIND / D
    basis = np.column_stack([np.ones_like(tt), tt, np.sin(omega * tt), np.cos(omega * tt)])
    coef, *_ = np.linalg.lstsq(basis, thrust, rcond=None)
    amplitude = math.hypot(coef[2], coef[3])
    residual = thrust - basis @ coef
    assert amplitude > 5e4  # N: 4 deg collective pitch moves the thrust by ~15 %
    assert residual.std() < 0.3 * amplitude  # the oscillation is at f_e
    # and the spectral peak (one bin = 1/100 s) is the excitation frequency
    freq = np.fft.rfftfreq(tt.size, 1.0)
    spectrum = np.abs(np.fft.rfft(thrust - thrust.mean()))
    assert abs(freq[np.argmax(spectrum)] - omega / (2 * math.pi)) <= 1.0 / tt.size
