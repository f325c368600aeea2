"""The turbine model against a reference saved from the pure-numpy code (before the compiled
coupled loads and pitch actuator, benchmarks/coupled_profile.py).

``tests/data/turbine_reference.npz`` holds, from commit 6cf5494 (the code before the
change): a coupled-mode run (16 x 32 points, a sheared, turbulent-looking velocity field that
changes every 0.8 s, helix-like pitch commands that drive the actuators into their rate
limit, generator torque, steps of 0.2 s over 24 s) with every output at every step and the
point forces at four instants; a bem-mode run; and the pitch actuator alone (large steps into
the rate/acceleration limits and the stops, a dead time, uneven caller steps).

Tolerance: 1e-12 relative to each signal's largest magnitude; measured 0 (bit-identical) on
the development machine. The compiled kernels do the same IEEE operations in the same order
and leave the transcendental functions (atan2, sin, cos, exp, arccos) and the sums to numpy,
so the only room left is numpy's own implementation of those functions on another CPU
(SIMD loops can differ by an ulp), which the tolerance allows for.

The coupled run uses the tip/root-loss form of that code (``tip_loss="force"``: sampled u,
forces times F), which `CoupledRotor.loads` still offers operation for operation; the
default form since (``"momentum"``, the blade-local velocity of BEM's momentum balance) is a
deliberate model change, checked against BEM in tests/test_turbine_coupled.py and
tests/test_les_calibration.py, and it only adds numpy expressions in front of the same kernel.

Regenerate (only from code known to be right): ``python tests/test_turbine_reference.py``.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from helix_cosim.turbine.actuator import ActuatorParameters, simulate_actuator
from helix_cosim.turbine.model import TurbineConfig, TurbineModel
from helix_cosim.turbine.properties import load_turbine

REFERENCE = Path(__file__).resolve().parent / "data" / "turbine_reference.npz"
RTOL = 1e-12
H = 0.2  # s, the default scenario's macro step
N_STEPS = 120
FORCE_STEPS = (0, 39, 80, 119)


def _velocity_field(k: int, shape: tuple[int, int]) -> tuple[np.ndarray, ...]:
    """Point velocities [m/s] of flow step k: shear + a smooth pseudo-turbulent pattern."""
    n_r, n_az = shape
    r = np.linspace(0.1, 1.0, n_r)[:, None]
    psi = 2.0 * np.pi * np.arange(n_az)[None, :] / n_az
    z = r * np.cos(psi)
    u = 9.0 * (1.0 + 0.08 * z) * (1.0 - 0.25 * np.exp(-2.0 * r**2))
    u = u + 0.4 * np.sin(3.0 * psi + 0.7 * k) * r + 0.2 * np.cos(5.0 * r * 6 + 0.3 * k)
    v = 0.3 * np.sin(psi + 0.2 * k) * np.ones_like(r)
    w = 0.2 * np.cos(2.0 * psi - 0.1 * k) * r
    return u, v, w


def coupled_run() -> dict[str, np.ndarray]:
    """Outputs at every step and point forces at FORCE_STEPS of the coupled reference run
    (the reference's tip-loss form, module docstring)."""
    model = TurbineModel(load_turbine(), TurbineConfig(inflow_mode="coupled"))
    model.initialize(wind_speed=9.0, rotor_speed=0.75, pitch=0.01, azimuth=0.3)
    model._coupled.loads = functools.partial(model._coupled.loads, tip_loss="force")
    model._cache = None  # the initial loads again, in the reference's form
    shape = (model.config.n_radial, model.config.n_azimuthal)
    names = sorted(model.outputs())
    out = np.empty((N_STEPS, len(names)))
    forces = []
    for n in range(N_STEPS):
        t = n * H
        if n % 4 == 0:  # the flow's 0.8 s exchange
            model.set_point_velocities(*_velocity_field(n // 4, shape))
        psi = model.outputs()["azimuth"] + 2.0 * np.pi * np.arange(3) / 3
        # helix-like: collective + 1P tilt/yaw of 4 deg (rate-limited), a 3 deg jump at 10 s
        cmd = (0.02 + math.radians(4.0) * np.cos(psi - 0.08 * t)
               + (math.radians(3.0) if t >= 10.0 else 0.0))
        model.step(H, cmd, 3.0e4 + 1.0e3 * math.sin(0.3 * t), 9.0)
        o = model.outputs()
        out[n] = [o[k] for k in names]
        if n in FORCE_STEPS:
            forces.append(np.stack(model.point_forces()))
    return {"coupled_names": np.array(names), "coupled_outputs": out,
            "coupled_forces": np.array(forces)}


def bem_run() -> dict[str, np.ndarray]:
    """Outputs at every step of a bem-mode run with a pitch jump and changing wind."""
    model = TurbineModel(load_turbine(), TurbineConfig(inflow_mode="bem", shear_exponent=0.1))
    model.initialize(wind_speed=11.0, rotor_speed=0.9, pitch=0.05)
    names = sorted(model.outputs())
    out = np.empty((60, len(names)))
    for n in range(60):
        t = n * H
        cmd = np.array([0.05, 0.06, 0.07]) + (0.1 if t >= 4.0 else 0.0)
        model.step(H, cmd, 8.0e4, 11.0 + 0.5 * math.sin(0.5 * t))
        o = model.outputs()
        out[n] = [o[k] for k in names]
    return {"bem_names": np.array(names), "bem_outputs": out}


def actuator_runs() -> dict[str, np.ndarray]:
    """Positions of the actuator alone: limits, stops, dead time, uneven caller steps."""
    rng = np.random.default_rng(7)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.003, 0.3, 400))])
    cmd = np.where((t % 8.0) < 4.0, math.radians(30.0), math.radians(-10.0))
    cmd = np.stack([cmd, 0.5 * cmd + math.radians(2.0) * np.sin(t), -cmd], axis=1)
    limits = simulate_actuator(ActuatorParameters(), t, cmd, theta0=0.0)
    delayed = simulate_actuator(ActuatorParameters(dead_time=0.13), t, cmd, theta0=0.01)
    stop = simulate_actuator(ActuatorParameters(max_rate=math.radians(30.0),
                                                max_acceleration=math.radians(90.0)),
                             t, cmd[:, 0] + math.radians(70.0), theta0=math.radians(85.0))
    return {"actuator_time": t, "actuator_limits": limits, "actuator_delayed": delayed,
            "actuator_stop": stop}


def compute() -> dict[str, np.ndarray]:
    """Every array of the reference file, from the current code."""
    return {**coupled_run(), **bem_run(), **actuator_runs()}


def _check(key: str, new: np.ndarray, ref: np.ndarray) -> float:
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    err = float(np.max(np.abs(new - ref) / scale))
    assert err <= RTOL, f"{key}: largest error {err:.3g} of the signal's range > {RTOL}"
    return err


def test_turbine_matches_reference() -> None:
    ref = np.load(REFERENCE)
    new = compute()
    assert list(new["coupled_names"]) == list(ref["coupled_names"])
    assert list(new["bem_names"]) == list(ref["bem_names"])
    errors = {}
    for key, arr in new.items():
        if key.endswith("_names"):
            continue
        a, b = arr, ref[key]
        if key == "coupled_forces":  # (instant, component, point): per instant and component
            a, b = a.reshape(-1, a.shape[-1]).T, b.reshape(-1, b.shape[-1]).T
        errors[key] = _check(key, a, b)
    # the azimuth wraps at 2 pi: a round-off there would show as a jump (caught above)
    print("largest relative errors:", {k: f"{v:.2g}" for k, v in errors.items()})


if __name__ == "__main__":
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **compute())
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes)")
