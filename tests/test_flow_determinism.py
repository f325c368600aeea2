"""Compiled and cached kernels give the same bits.

A study run that is recomputed must give the run's numbers again, whether its process
compiled the LES kernels or loaded them from numba's on-disk cache. With fastmath on the
stencil kernels the two did not agree (1e-7 relative after one call of
``sgs.eddy_viscosity``; cause and fix in ``flow/jit.py``). The check runs the flow model in
two fresh processes that share an empty numba cache folder: the first compiles every kernel
("cold"), the second loads them ("warm"); the velocity fields must be bit-identical.
"""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import helix_cosim
from helix_cosim.flow import actuator, momentum, operators, pressure, sgs, timestepping, wall

#: the child process: a small turbulent case with one loaded rotor, a few steps, then the
#: fields to .npy and numba's cache statistics of the kernels to stdout
CHILD = """
import json, sys
import numpy as np
from helix_cosim.flow import FlowConfig, FlowModel, momentum, operators, pressure, sgs, \\
    timestepping, wall
out, box, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
cfg = FlowConfig.from_dict({
    "grid": {"nx": 40, "ny": 16, "nz": 12, "dx": 60.0, "dy": 60.0, "dz": 60.0},
    "inflow": "turbulent", "turbines": [{"x": 300.0, "y": 480.0}], "kernel_width": 120.0,
    "cache_dir": box, "threads": 1})
model = FlowModel(cfg)
model.initialize()
n = model.n_points(0)
rng = np.random.default_rng(0)
model.set_point_forces(0, -2000.0 * (1.0 + 0.1 * rng.standard_normal(n)),
                       100.0 * rng.standard_normal(n), 100.0 * rng.standard_normal(n))
for _ in range(steps):
    model.step(cfg.dt)
for name in "uvw":
    np.save(f"{out}/{name}.npy", getattr(model.solver, name))
kernels = (sgs.eddy_viscosity, momentum.momentum_rhs, wall.wall_stress,
           timestepping.stage_update, operators.divergence, operators.subtract_gradient,
           operators.cfl_rows, pressure._thomas_solve)
print(json.dumps({k.__name__: [sum(k.stats.cache_hits.values()),
                               sum(k.stats.cache_misses.values())] for k in kernels}))
"""

STEPS = 5


def _run(out: Path, box: Path, numba_cache: Path) -> dict[str, list[int]]:
    """One fresh process on ``numba_cache``; returns {kernel: [cache hits, cache misses]}."""
    out.mkdir()
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(numba_cache)
    # the child imports the same helix_cosim as this process
    src = str(Path(helix_cosim.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
    res = subprocess.run(
        [sys.executable, "-c", CHILD, str(out), str(box), str(STEPS)],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_cold_and_warm_numba_cache_give_identical_fields(tmp_path: Path) -> None:
    numba_cache = tmp_path / "numba"
    numba_cache.mkdir()
    box = tmp_path / "box"
    cold = _run(tmp_path / "cold", box, numba_cache)
    warm = _run(tmp_path / "warm", box, numba_cache)
    # the first process compiled every kernel, the second loaded every one from the cache
    assert all(hits == 0 and misses > 0 for hits, misses in cold.values()), cold
    assert all(hits > 0 and misses == 0 for hits, misses in warm.values()), warm
    for name in "uvw":
        a = np.load(tmp_path / "cold" / f"{name}.npy")
        b = np.load(tmp_path / "warm" / f"{name}.npy")
        assert a.dtype == np.float32 and np.all(np.isfinite(a))
        assert np.array_equal(a, b), (
            f"{name}: {np.count_nonzero(a != b)} of {a.size} values differ, "
            f"max {np.max(np.abs(a.astype(np.float64) - b))} m/s"
        )


def test_no_kernel_uses_fastmath() -> None:
    """Every numba kernel of the flow package is compiled with IEEE arithmetic (any fastmath
    flag lets the result depend on where LLVM optimises the code; see flow/jit.py)."""
    kernels = [
        obj
        for module in (actuator, momentum, operators, pressure, sgs, timestepping, wall)
        for _, obj in inspect.getmembers(module)
        if isinstance(obj, numba.core.registry.CPUDispatcher)
    ]
    assert len(kernels) >= 11
    for k in kernels:
        assert not k.targetoptions.get("fastmath"), k.__name__
        assert k._cache.__class__.__name__ != "NullCache", f"{k.__name__} is not cached"
