"""An FMU refuses to instantiate when the helix_cosim code the process runs declares other
variables than its modelDescription (FMUs of different package versions in one interpreter:
the master would set parameters and read outputs at the wrong value references)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from helix_cosim.fmi.interface_check import interface_file, interface_mismatch

FMU = "HelixControllerGreedy.fmu"


def test_identical_interfaces_give_no_mismatch() -> None:
    assert interface_mismatch({0: "a", 1: "b"}, ["a", "b"]) == ""


def test_shifted_and_missing_variables_are_named() -> None:
    # the code has one more variable in front: every value reference moves by one
    text = interface_mismatch({0: "a", 1: "b"}, ["x", "a", "b"])
    assert "valueReference 0: modelDescription 'a', code 'x'" in text
    assert "valueReference 2: modelDescription None, code 'b'" in text
    many = interface_mismatch({i: f"v{i}" for i in range(10)}, [f"w{i}" for i in range(10)])
    assert many.count("valueReference") == 3 and "(and 7 more)" in many


def _swapped_copy(fmu: Path, target: Path) -> tuple[str, str]:
    """``fmu`` copied to ``target`` with the names of its first two Real parameters swapped in
    modelDescription.xml and in the build's variable list (as if it had been built from code
    declaring them the other way round); returns the two names."""
    with zipfile.ZipFile(fmu) as z:
        items = [(info, z.read(info.filename)) for info in z.infolist()]
    md = dict((i.filename, d) for i, d in items)["modelDescription.xml"]
    root = ET.fromstring(md)
    first, second = [sv for sv in root.iter("ScalarVariable")
                     if sv.get("causality") == "parameter" and sv.find("Real") is not None][:2]
    a, b = first.get("name", ""), second.get("name", "")
    first.set("name", b)
    second.set("name", a)
    listing = f"resources/{interface_file(root.get('modelName', ''))}"
    names = json.loads(dict((i.filename, d) for i, d in items)[listing])
    i, j = names.index(a), names.index(b)
    names[i], names[j] = b, a
    edited = {"modelDescription.xml": ET.tostring(root, xml_declaration=True, encoding="UTF-8"),
              listing: json.dumps(names).encode()}
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in items:
            z.writestr(info, edited.get(info.filename, data))
    return a, b


def _simulate(fmu: Path) -> subprocess.CompletedProcess[str]:
    """fmpy simulates ``fmu`` for 0.2 s in a fresh interpreter (pythonfmu FMUs share one)."""
    code = f"from fmpy import simulate_fmu\nsimulate_fmu({str(fmu)!r}, stop_time=0.2)\n"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)


def test_an_fmu_whose_code_declares_other_variables_refuses_to_instantiate(
    fmu_dir: Path, tmp_path: Path
) -> None:
    intact = tmp_path / FMU
    shutil.copyfile(fmu_dir / FMU, intact)
    assert _simulate(intact).returncode == 0
    swapped = tmp_path / "swapped" / FMU
    swapped.parent.mkdir()
    a, b = _swapped_copy(fmu_dir / FMU, swapped)
    out = _simulate(swapped)
    assert out.returncode != 0
    assert "HelixControllerGreedy: the helix_cosim code this process runs" in out.stderr
    assert f"modelDescription {b!r}, code {a!r}" in out.stderr, out.stderr
    assert "rebuild all of them" in out.stderr
