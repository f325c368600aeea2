"""FMU state serialisation is data only (issue 11 part 5) and stays exact.

The FMU tests run in a child process through fmpy's low-level API (the old pickle format ran
the caller's bytes; a crash must fail a test, not end the session)."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import HELPERS_DIR

from helix_cosim.fmi import fmu_state
from helix_cosim.turbine.model import TurbineConfig, TurbineModel
from helix_cosim.turbine.properties import load_turbine

CHILD = r'''
import json, os, pickle, struct, sys
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

sys.path.insert(0, sys.argv[3])
from fmu_helpers import open_fmu

path, marker = sys.argv[1], sys.argv[2]
md = read_model_description(path)
VR = {v.name: v.valueReference for v in md.modelVariables}
UNZIP = extract(path)
MESSAGES = []
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = fmi2CallbackLoggerTYPE(
    lambda _e, inst, status, _c, msg: MESSAGES.append([status, msg.decode()]))
OUTS = [v.valueReference for v in md.modelVariables if v.causality == "output"][:12]
INPUT = VR["generator_torque_command" if md.modelName == "HelixTurbine" else "rotor_speed"]


def new(name):
    return open_fmu(path, name, md=md, unzip=UNZIP, callbacks=CALLBACKS, logging_on=True).slave


def run(s, k0, n):
    rows = []
    for k in range(k0, k0 + n):
        s.setReal([INPUT], [1.0e5 + 10.0 * k if md.modelName == "HelixTurbine" else 0.8])
        s.doStep(k * 0.05, 0.05)
        rows.append(s.getReal(OUTS))
    return rows


def attempt(f, *args):
    try:
        f(*args)
        return 0
    except FMICallException as exc:
        return exc.status


out = {}
a = new("a")
run(a, 0, 30)
blob = bytes(a.serializeFMUstate(a.getFMUstate()))
out["magic"] = blob[:8].decode("latin-1")
reference = run(a, 30, 30)

# restored into a fresh instance (same parameters): the same 30 steps, bit for bit
b = new("b")
b.setFMUstate(b.deSerializeFMUstate(blob))
out["exact"] = run(b, 30, 30) == reference


class Evil:
    def __reduce__(self):
        return (os.system, (f"touch {marker}",))


(hlen,) = struct.unpack_from("<Q", blob, 12)
header = json.loads(blob[20:20 + hlen])


def with_header(doc):
    text = json.dumps(doc).encode()
    return blob[:12] + struct.pack("<Q", len(text)) + text + blob[20 + hlen:]


def first_array(node):
    if isinstance(node, dict):
        if node.get("t") == "a":
            return node
        for v in node.values():
            found = first_array(v)
            if found:
                return found
    if isinstance(node, list):
        for v in node:
            found = first_array(v)
            if found:
                return found
    return None


bad_shape = json.loads(json.dumps(header))
first_array(bad_shape["model"])["shape"] = [10 ** 6]
bad_dtype = json.loads(json.dumps(header))
first_array(bad_dtype["model"])["dtype"] = "|O"
bad_class = json.loads(json.dumps(header))
bad_class["model"]["cls"] = "os.system"
other_fmu = json.loads(json.dumps(header))
other_fmu["fmu"] = "SomeOtherFmu"
crafted = {
    "pickle": pickle.dumps(Evil()),
    "empty": b"",
    "truncated": blob[:len(blob) // 2],
    "version": blob[:8] + struct.pack("<I", 99) + blob[12:],
    "shape": with_header(bad_shape),
    "dtype": with_header(bad_dtype),
    "other_fmu": with_header(other_fmu),
}
out["refused"] = {}
for name, payload in crafted.items():
    MESSAGES.clear()
    status = attempt(b.deSerializeFMUstate, payload)
    out["refused"][name] = [status, "\n".join(m[1] for m in MESSAGES if m[0] >= 3)]
# a state that decodes but does not fit the FMU's objects is refused when it is set
MESSAGES.clear()
state = b.deSerializeFMUstate(with_header(bad_class))
out["refused"]["class"] = [attempt(b.setFMUstate, state),
                           "\n".join(m[1] for m in MESSAGES if m[0] >= 3)]
out["marker_created"] = os.path.exists(marker)
out["still_exact"] = run(b, 60, 5) == run(a, 60, 5)
for s in (a, b):
    s.terminate()
    s.freeInstance()
print(json.dumps(out))
'''


@pytest.fixture(scope="module", params=["HelixTurbine", "HelixControllerHelixCcw"])
def states(request: pytest.FixtureRequest, fmu_dir: Path, tmp_path_factory) -> dict:
    marker = tmp_path_factory.mktemp("marker") / "code_ran"
    fmu = fmu_dir / f"{request.param}.fmu"
    proc = subprocess.run([sys.executable, "-c", CHILD, str(fmu), str(marker), str(HELPERS_DIR)],
                          capture_output=True, text=True, timeout=300, cwd=fmu.parent)
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_state_is_a_versioned_data_container_and_exact_in_a_fresh_instance(
        states: dict) -> None:
    assert states["magic"] == "HELIXST\x00"
    assert states["exact"]
    assert states["still_exact"]  # the refusals left the instance as it was


@pytest.mark.parametrize(("payload", "reason"), [
    ("pickle", "not a helix-cosim FMU state"),
    ("empty", "too short"),
    ("truncated", ""),
    ("version", "format version 99"),
    ("shape", "bytes for shape [1000000]"),
    ("dtype", "dtype '|O' not allowed"),
    ("other_fmu", "SomeOtherFmu"),
    ("class", "saved class os.system"),
])
def test_crafted_state_is_refused_with_a_reason_and_never_run(
        states: dict, payload: str, reason: str) -> None:
    status, messages = states["refused"][payload]
    assert status in (3, 4), f"{payload}: accepted"
    assert "refused" in messages and reason in messages
    assert not states["marker_created"]


# -- the codec itself, on the turbine's physics object ------------------------------------------
def _turbine() -> TurbineModel:
    model = TurbineModel(load_turbine("dtu10mw"), TurbineConfig())
    model.initialize(wind_speed=9.0, rotor_speed=0.8, pitch=0.0, azimuth=0.0)
    return model


def _advance(model: TurbineModel, n: int) -> list:
    out = []
    for k in range(n):
        model.step(0.05, np.array([0.01 * k, 0.0, 0.02]), 2.0e4, 9.0)
        out.append(sorted(model.outputs().items()))
    return out


def _decoded(model: TurbineModel) -> dict:
    return fmu_state.decode(fmu_state.encode({"fmu": "test"}, model))


def test_codec_round_trip_onto_a_fresh_object_is_exact() -> None:
    model = _turbine()
    _advance(model, 40)  # the actuator's command history has grown
    doc = _decoded(model)
    fresh = fmu_state.restore_tree(_turbine(), doc["model"])
    assert _advance(fresh, 20) == _advance(model, 20)


def test_codec_refuses_a_tree_that_does_not_fit() -> None:
    doc = _decoded(_turbine())
    doc["model"]["attrs"]["config"]["cls"] = "model.Other"
    with pytest.raises(fmu_state.StateError, match="saved class model.Other"):
        fmu_state.restore_tree(_turbine(), doc["model"])
    doc = _decoded(_turbine())
    doc["model"]["attrs"]["injected"] = {"t": "f", "v": 1.0}
    with pytest.raises(fmu_state.StateError, match="attributes differ.*injected"):
        fmu_state.restore_tree(_turbine(), doc["model"])


def test_codec_checks_every_length() -> None:
    blob = fmu_state.encode({"fmu": "test"}, _turbine())
    with pytest.raises(fmu_state.StateError, match="exceeds"):
        fmu_state.decode(blob[:8] + blob[8:12] + struct.pack("<Q", 10 ** 9) + blob[20:])
    with pytest.raises(fmu_state.StateError, match="beyond"):
        fmu_state.decode(blob[:-8])
    with pytest.raises(fmu_state.StateError, match="bad magic"):
        fmu_state.decode(b"\x80\x04" + blob[2:])
