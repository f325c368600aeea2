"""Batched FMI value traffic in the FMU base (``fmi/base.py``): the actuator-point blocks are
served as numpy slices of the value store, with the same values, refusals and state
behaviour as pythonfmu's per-variable path.

The adapters are used directly as Python objects (what pythonfmu's C wrapper calls: lists of
int value references, lists of Python floats); the FMI path through fmpy is covered by
tests/test_fmus.py, tests/test_fmu_robustness.py and tests/test_cosim_exchange_reference.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pythonfmu import Fmi2Slave

from helix_cosim.fmi.base import MIN_BATCH, FmiCallRefused, VariableSpec, block_layout
from helix_cosim.fmi.helix_flow_2t import HelixFlow2T
from helix_cosim.fmi.helix_turbine import HelixTurbine
from helix_cosim.fmi.points import N_POINTS, force_block, point_rows, velocity_block


def _vrs(fmu: Fmi2Slave) -> dict[str, int]:
    return {v.name: vr for vr, v in fmu.vars.items()}


@pytest.fixture()
def turbine() -> HelixTurbine:
    return HelixTurbine(instance_name="exchange")


def test_block_variables_are_consecutive_slices_of_the_store(turbine: HelixTurbine) -> None:
    vr = _vrs(turbine)
    layout = turbine._layout
    vel = layout.blocks[velocity_block()]
    assert (vel.start, vel.stop) == (vr["point_u_0"], vr["point_w_511"] + 1)
    force = layout.blocks[force_block()]
    assert force.stop - force.start == 3 * N_POINTS
    assert turbine.block(force_block()).base is turbine._store  # a view, not a copy


def test_batched_get_equals_the_per_variable_path(turbine: HelixTurbine) -> None:
    vr = _vrs(turbine)
    rng = np.random.default_rng(3)
    turbine.block(velocity_block())[:] = rng.standard_normal(3 * N_POINTS)
    turbine.block(force_block())[:] = rng.standard_normal(3 * N_POINTS) * 1e4
    forces = [vr[f"point_f{c}_{k}"] for c in "xyz" for k in range(N_POINTS)]
    for vrs in (forces,  # one ascending run: a slice
                forces[::-1],  # reversed: an index array
                forces[5:40] + forces[:3] + forces[5:9],  # repeats
                [vr["thrust"], *forces[:20], vr["rotor_speed"]]):  # with scalars
        got = turbine.get_real(list(vrs))
        assert got == Fmi2Slave.get_real(turbine, list(vrs))
        assert all(type(x) is float for x in got)


def test_batched_set_round_trips_exactly(turbine: HelixTurbine) -> None:
    vr = _vrs(turbine)
    vel = [vr[f"point_{c}_{k}"] for c in "uvw" for k in range(N_POINTS)]
    values = (np.random.default_rng(4).standard_normal(len(vel)) * 9.0).tolist()
    turbine.set_real(vel, values)
    np.testing.assert_array_equal(turbine.block(velocity_block()), values)
    assert Fmi2Slave.get_real(turbine, vel) == values
    # the adapters' (3, N_POINTS) rows are u, v, w in point order
    rows = point_rows(turbine.block(velocity_block()))
    assert rows[1, 7] == values[N_POINTS + 7]
    # non-contiguous ascending references (the flow's two rotors' forces) and ints
    flow = HelixFlow2T(instance_name="exchange")
    fvr = _vrs(flow)
    fx = [fvr[f"T{i}_point_fx_{k}"] for i in (1, 2) for k in range(0, N_POINTS, 7)]
    flow.set_real(fx, list(range(len(fx))))
    assert flow.get_real(fx) == [float(k) for k in range(len(fx))]


def test_refusals_name_the_variable_as_before(turbine: HelixTurbine) -> None:
    vr = _vrs(turbine)
    vel = [vr[f"point_u_{k}"] for k in range(N_POINTS)]
    values = [1.0] * N_POINTS
    values[7] = math.nan
    with pytest.raises(FmiCallRefused, match=r"point_u_7 = nan is not a finite number"):
        turbine.set_real(vel, values)
    values[7] = "1.0"
    with pytest.raises(FmiCallRefused, match=r"point_u_7 = '1.0' is not a finite number"):
        turbine.set_real(vel, values)
    forces = [vr[f"point_fx_{k}"] for k in range(N_POINTS)]
    with pytest.raises(FmiCallRefused, match="point_fx_0 is an output and cannot be set"):
        turbine.set_real(forces, [0.0] * N_POINTS)
    n = len(turbine.vars)
    with pytest.raises(FmiCallRefused, match=f"value reference {n} does not exist"):
        turbine.get_real([*forces, n])
    with pytest.raises(FmiCallRefused, match="value reference 3.0 does not exist"):
        turbine.get_real([*forces[:MIN_BATCH], 3.0])  # a float is no value reference


def test_state_snapshot_restores_the_store_in_place(turbine: HelixTurbine) -> None:
    vr = _vrs(turbine)
    vel = [vr[f"point_v_{k}"] for k in range(N_POINTS)]
    turbine.set_real(vel, [2.5] * N_POINTS)
    saved = turbine._snapshot()
    store = turbine._store
    turbine.set_real(vel, [-1.0] * N_POINTS)
    turbine._restore(saved)
    assert turbine._store is store  # the variables' getters hold this array
    assert turbine.get_real(vel) == [2.5] * N_POINTS
    # the serialised form names every variable, block members included
    named = HelixTurbine._named_values(saved)
    assert list(named) == [s.name for s in HelixTurbine.variable_specs()]
    assert named["point_v_3"] == 2.5 and type(named["point_v_3"]) is float
    fresh = HelixTurbine(instance_name="exchange-2")
    fresh._assign_values(named)
    assert fresh.value("point_v_3") == 2.5 and fresh.get_real(vel) == [2.5] * N_POINTS


def test_a_block_must_be_declared_consecutively() -> None:
    specs = [VariableSpec("a", "input", "1", "", block="b"),
             VariableSpec("x", "input", "1", ""),
             VariableSpec("c", "input", "1", "", block="b")]
    with pytest.raises(ValueError, match="not declared consecutively"):
        block_layout(specs)
    with pytest.raises(ValueError, match="only Real inputs and outputs"):
        VariableSpec("p", "parameter", "1", "", block="b")
