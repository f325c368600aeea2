"""FMI 2.0 robustness of our FMUs through fmpy's low-level API (issue 11 part 6).

Each scenario drives a fresh instance of a real FMU in a child process (a crash there must
fail a test, not end the test session): wrong calls are refused with an error status and a
logged reason, and the same instance keeps working, or (after a failure in the physics)
answers getters and is freed without crashing the host. The child then exits normally.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from pathlib import Path

import pytest
from fmu_helpers import HELPERS_DIR

CHILD = r'''
import json, math, sys, time
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

sys.path.insert(0, sys.argv[3])
from fmu_helpers import open_fmu

path = sys.argv[1]
md = read_model_description(path)
VR = {v.name: v.valueReference for v in md.modelVariables}
UNZIP = extract(path)
MESSAGES = []


def log(_env, instance, status, _category, message):
    MESSAGES.append([instance.decode(), status, message.decode("utf-8", "replace")])


CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = fmi2CallbackLoggerTYPE(log)


def new(name, init=True):
    return open_fmu(path, name, initialize=init, md=md, unzip=UNZIP, callbacks=CALLBACKS,
                    logging_on=True).slave


def call(rec, label, f, *args):
    t0 = time.perf_counter()
    try:
        out = f(*args)
        status = 0
    except FMICallException as exc:
        out, status = None, exc.status
    rec[label] = {"status": status, "wall": time.perf_counter() - t0,
                  "value": out if isinstance(out, (int, float, list)) else None}


OUT = {}
speed = [VR["rotor_speed"]] if "rotor_speed" in VR and md.modelName == "HelixTurbine" else [
    VR["generator_torque_command"]]
wind = VR["wind_speed"]
scenarios = sys.argv[2].split(",")

for name in scenarios:
    rec = OUT[name] = {}
    s = new(name, init=name != "before_init")
    if name == "before_init":
        call(rec, "refused", s.doStep, 0.0, 0.05)
        call(rec, "get", s.getReal, speed)
        s.enterInitializationMode(); s.exitInitializationMode()
        call(rec, "after", s.doStep, 0.0, 0.05)
    elif name in ("zero_step", "nan_step", "negative_step", "huge_step", "nan_time"):
        t, h = {"zero_step": (0.0, 0.0), "nan_step": (0.0, math.nan),
                "negative_step": (0.0, -0.05), "huge_step": (0.0, 1.0e6),
                "nan_time": (math.nan, 0.05)}[name]
        call(rec, "refused", s.doStep, t, h)
        call(rec, "get", s.getReal, speed)
        call(rec, "after", s.doStep, 0.0, 0.05)
    elif name == "nan_input":
        call(rec, "refused", s.setReal, [wind], [math.nan])
        call(rec, "refused_inf", s.setReal, [wind], [math.inf])
        call(rec, "after", s.doStep, 0.0, 0.05)
        call(rec, "get", s.getReal, speed)
    elif name == "bad_reference":
        call(rec, "refused", s.getReal, [10 ** 6])
        call(rec, "refused_set", s.setReal, [10 ** 6], [1.0])
        call(rec, "refused_int", s.getInteger, [0])
        call(rec, "refused_output", s.setReal, speed, [1.0]) if md.modelName == "HelixTurbine" \
            else None
        call(rec, "after", s.doStep, 0.0, 0.05)
        call(rec, "get", s.getReal, speed)
    elif name == "backwards":
        call(rec, "first", s.doStep, 0.0, 0.05)
        call(rec, "refused", s.doStep, 0.0, 0.05)
        call(rec, "refused_gap", s.doStep, 1.0, 0.05)
        call(rec, "after", s.doStep, 0.05, 0.05)
    elif name == "after_terminate":
        call(rec, "first", s.doStep, 0.0, 0.05)
        s.terminate()
        call(rec, "refused", s.doStep, 0.05, 0.05)
        call(rec, "get", s.getReal, speed)
    elif name == "physics_failure":  # a parameter the physics rejects at initialisation
        s.freeInstance()
        s = new(name, init=False)
        s.enterInitializationMode()
        # a negative wind (turbine) or gear ratio (controller) fails in the physics
        s.setReal([VR["gearbox_ratio" if "gearbox_ratio" in VR else "wind_speed"]], [0.0 if
                  "gearbox_ratio" in VR else -5.0])
        call(rec, "failed", s.exitInitializationMode)
        call(rec, "refused", s.doStep, 0.0, 0.05)
        call(rec, "get", s.getReal, speed)
        call(rec, "terminate", s.terminate)
    elif name == "enumeration" and "inflow_mode" in VR:
        mode = VR["inflow_mode"]
        call(rec, "refused", s.setInteger, [mode], [7])
        call(rec, "refused_real", s.setReal, [mode], [0.5])
        call(rec, "refused_constant", s.setInteger, [VR["n_radial"]], [8])
        call(rec, "constant", s.getInteger, [VR["n_radial"], VR["n_azimuthal"]])
        call(rec, "mode", s.getInteger, [mode])
        call(rec, "after", s.doStep, 0.0, 0.05)
        call(rec, "get", s.getReal, speed)
    elif name == "freed_state":
        call(rec, "first", s.doStep, 0.0, 0.05)
        state = s.getFMUstate()
        call(rec, "restore_live", s.setFMUstate, state)
        s.freeFMUstate(state)
        call(rec, "refused", s.setFMUstate, state)
        call(rec, "refused_serialize", s.serializeFMUstate, state)
        s.freeFMUstate(state)  # a second free of the same state
        call(rec, "refused_again", s.setFMUstate, state)
        call(rec, "after", s.doStep, 0.05, 0.05)
    s.freeInstance()

# a new instance of the same FMU in the same process still works
s = new("afterwards")
call(OUT.setdefault("afterwards", {}), "after", s.doStep, 0.0, 0.05)
s.freeInstance()
print(json.dumps({"results": OUT, "messages": MESSAGES}))
'''

SCENARIOS = ("before_init", "zero_step", "nan_step", "negative_step", "huge_step", "nan_time",
             "nan_input", "bad_reference", "backwards", "after_terminate", "physics_failure",
             "freed_state", "enumeration")
FMI_OK, FMI_ERROR, FMI_FATAL = 0, 3, 4


@functools.cache
def _run(fmu: Path) -> dict:
    """Every scenario on ``fmu`` in one child process (once per FMU and session)."""
    proc = subprocess.run([sys.executable, "-c", CHILD, str(fmu), ",".join(SCENARIOS),
                           str(HELPERS_DIR)],
                          capture_output=True, text=True, timeout=300, cwd=fmu.parent)
    assert proc.returncode == 0, (f"the host process died (exit {proc.returncode}):\n"
                                  f"{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module", params=["HelixTurbine", "HelixControllerGreedy"])
def probe(request: pytest.FixtureRequest, fmu_dir: Path) -> tuple[str, dict]:
    return request.param, _run(fmu_dir / f"{request.param}.fmu")


def _reasons(out: dict, instance: str) -> str:
    return "\n".join(m[2] for m in out["messages"] if m[0] == instance and m[1] >= FMI_ERROR)


def _refused(rec: dict) -> bool:
    return rec["status"] in (FMI_ERROR, FMI_FATAL)


@pytest.mark.parametrize(("scenario", "reason"), [
    ("before_init", "before initialisation"),
    ("zero_step", "step size 0.0 s must be > 0"),
    ("nan_step", "must be finite"),
    ("negative_step", "step size -0.05 s must be > 0"),
    ("nan_time", "must be finite"),
    ("huge_step", "limit of 10 s per doStep"),
    ("nan_input", "wind_speed = nan is not a finite number"),
    ("bad_reference", "value reference 1000000 does not exist"),
    ("backwards", "goes backwards"),
    ("after_terminate", "after fmi2Terminate"),
])
def test_wrong_call_is_refused_with_a_reason_and_the_instance_goes_on(
        probe: tuple[str, dict], scenario: str, reason: str) -> None:
    _model, out = probe
    rec = out["results"][scenario]
    assert _refused(rec["refused"]), rec
    assert reason in _reasons(out, scenario)
    if "after" in rec:
        assert rec["after"]["status"] == FMI_OK, rec
    if "get" in rec:
        assert rec["get"]["status"] == FMI_OK and rec["get"]["value"], rec


def test_every_wrong_reference_and_value_is_refused(probe: tuple[str, dict]) -> None:
    model, out = probe
    bad_ref = out["results"]["bad_reference"]
    assert _refused(bad_ref["refused_set"]) and _refused(bad_ref["refused_int"])
    if model == "HelixTurbine":
        assert _refused(bad_ref["refused_output"])
        assert "rotor_speed is an output" in _reasons(out, "bad_reference")
    assert _refused(out["results"]["nan_input"]["refused_inf"])
    assert _refused(out["results"]["backwards"]["refused_gap"])
    assert "skips an interval" in _reasons(out, "backwards")


def test_huge_step_is_refused_at_once(probe: tuple[str, dict]) -> None:
    _model, out = probe
    assert out["results"]["huge_step"]["refused"]["wall"] < 1.0


def test_failure_in_the_physics_leaves_a_safe_instance(probe: tuple[str, dict]) -> None:
    """After the physics raised, doStep is refused (naming the failure), getters answer, and
    terminate and free do not crash; a later instance of the same FMU works."""
    _model, out = probe
    rec = out["results"]["physics_failure"]
    assert _refused(rec["failed"])
    assert _refused(rec["refused"])
    assert "after a failure" in _reasons(out, "physics_failure")
    assert rec["get"]["status"] == FMI_OK
    assert rec["terminate"]["status"] == FMI_OK
    assert out["results"]["afterwards"]["after"]["status"] == FMI_OK


def test_freed_state_is_refused_not_read(probe: tuple[str, dict]) -> None:
    _model, out = probe
    rec = out["results"]["freed_state"]
    assert rec["restore_live"]["status"] == FMI_OK
    assert _refused(rec["refused"]) and _refused(rec["refused_serialize"])
    assert _refused(rec["refused_again"])  # freed twice: still refused, no crash
    assert "this FMU state was freed" in _reasons(out, "freed_state")
    assert rec["after"]["status"] == FMI_OK


def test_messages_are_printf_safe() -> None:
    """FMI log messages are printf formats (fmpy's proxy formats them): a '%s' in an
    exception text must not make the master read a missing argument."""
    from helix_cosim.fmi.build import adapter_class, controller_recipe

    fmu = adapter_class(controller_recipe("greedy"))(instance_name="fmt", resources=None)
    fmu.log("rated at 100 % of %s")
    assert fmu.log_queue[-1].msg == "rated at 100 %% of %%s"


def test_enumeration_and_constants_take_only_their_values(fmu_dir: Path) -> None:
    """The turbine's inflow_mode is an Enumeration: an item value outside {0, 1} is refused
    with a logged error naming the items, a Real (0.5) cannot be set at all; the
    actuator-grid size is a constant of the build: readable, never set. The instance goes on
    in bem mode. (The ROSCO controller's Integer ``mode``: tests/test_rosco.py.)"""
    out = _run(fmu_dir / "HelixTurbine.fmu")  # the same child run as the probe's
    rec = out["results"]["enumeration"]
    reasons = _reasons(out, "enumeration")
    assert _refused(rec["refused"]) and "allowed 0 (bem), 1 (coupled)" in reasons
    assert _refused(rec["refused_real"]) and "(inflow_mode) is not a Real" in reasons
    assert _refused(rec["refused_constant"]) and "n_radial is a constant" in reasons
    assert rec["constant"]["value"] == [16, 32] and rec["mode"]["value"] == [0]
    assert rec["after"]["status"] == FMI_OK and rec["get"]["value"]
