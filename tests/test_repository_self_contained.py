"""The repository stands on its own: nothing a user gets points to developer-only material.

Users get this repository and nothing else. The developers' background notes and their
collection of reference data live outside it, so no tracked file under the user-facing
folders may point there; what a user needs is in docs/ (the method in docs/method.md, the
turbine data's sources in src/helix_cosim/data/dtu10mw/PROVENANCE.md). Developer tools live in
tools/, outside the runtime package and the FMUs.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what `git ls-files` searches, relative to the repository root
SCOPE = ("src", "tests", "docs", "README.md", "orchestrator", "benchmarks", "tools")
#: names of material outside the repository (split so that this file does not match itself)
FORBIDDEN = (
    "HELIX_" + "METHOD",
    "DESIGN" + ".md",
    "FMI_" + "NOTES",
    "../" + "shared",
    "shared/" + "reference",
)
PATTERN = re.compile("|".join(re.escape(name) for name in FORBIDDEN))

def _tracked_files() -> list[str]:
    """Tracked files under SCOPE (paths relative to ROOT); skips outside a git checkout."""
    git = shutil.which("git")
    if git is None:
        pytest.skip("git is not installed")
    try:
        out = subprocess.run(
            [git, "-C", str(ROOT), "ls-files", "-z", "--", *SCOPE],
            capture_output=True,
            check=True,
            timeout=60,
        ).stdout
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired):
        pytest.skip(f"{ROOT} is not a git checkout")
    files = [name for name in out.decode("utf-8").split("\0") if name]
    if not files:
        pytest.skip(f"git lists no files under {ROOT}")
    return files


def _references(relpath: str) -> list[str]:
    """'line: text' of every forbidden reference in one file (binary and deleted files: none)."""
    path = ROOT / relpath
    if not path.is_file():
        return []  # tracked, but deleted in the working tree
    data = path.read_bytes()
    if b"\0" in data:
        return []
    text = data.decode("utf-8", errors="replace")
    return [
        f"{number}: {line.strip()[:120]}"
        for number, line in enumerate(text.splitlines(), start=1)
        if PATTERN.search(line)
    ]


def test_no_references_to_material_outside_the_repository():
    found = {
        name: refs
        for name in _tracked_files()
        if (refs := _references(name))
    }
    listing = "\n".join(f"{name}:{ref}" for name, refs in sorted(found.items()) for ref in refs)
    assert not found, (
        "these lines point to files that users do not get; state the fact with its real "
        "source, or point to the project's own docs (docs/method.md, docs/flow.md, "
        "docs/cosim.md, docs/interfaces.md, src/helix_cosim/data/dtu10mw/PROVENANCE.md):\n"
        + listing
    )


def test_developer_tools_stay_out_of_the_runtime_package():
    assert importlib.util.find_spec("helix_cosim.turbine.convert_reference") is None
    assert not (ROOT / "src" / "helix_cosim" / "turbine" / "convert_reference.py").exists()
    offenders = [
        name
        for name in _tracked_files()
        if name.startswith("src/") and name.endswith(".py")
        and "convert_reference" in (ROOT / name).read_text(encoding="utf-8", errors="replace")
    ]  # fmt: skip
    assert not offenders, f"the runtime package refers to the developer tool: {offenders}"


def _load_tool():
    path = ROOT / "tools" / "convert_reference.py"
    spec = importlib.util.spec_from_file_location("convert_reference_tool", path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_conversion_tool_runs_from_tools(tmp_path):
    """tools/convert_reference.py converts a miniature reference folder (no package import)."""
    tool = _load_tool()
    ref = tmp_path / "ref"
    ref.mkdir()
    (ref / "blade.csv").write_text(
        "radius_m,chord_m,twist_deg,airfoil_name,airfoil_index,rel_thickness,userDef\n"
        "4.8,5.38,14.5,Cylinder,0,1.0,0\n"
        "88.5,1.14,-3.4,FFA_W3_241,5,0.241,0\n"
    )
    for name in tool.POLAR_NAMES:
        (ref / f"polar_{name}.csv").write_text(
            "alpha_deg,cl,cd\n-1.8000E+02,0.0,0.6\n180,0.0,0.6\n"
        )
    (ref / "operating_curve.csv").write_text("wind_speed_mps,pitch_deg_hs2\n9.0,0.0\n")
    axis = tmp_path / "blade_axis.dat"
    # axis_x axis_y axis_z [m] rot_x rot_y rot_z [deg] chord [m] rthick [%] x_c y_c
    axis.write_text("# header\n0 0 2.8 0 0 -14.5 5.38 100.0 0 0\n0 0 89.166 0 0 3.4 0.6 24.1 0 0\n")

    out = tmp_path / "out"
    tool.convert(ref, out, axis)

    blade = (out / "blade.csv").read_text().splitlines()
    assert blade[0] == ",".join(tool.BLADE_HEADER)
    assert blade[1].split(",") == ["2.800000", "5.380000", "14.500000", "1.000000", "Cylinder"]
    assert blade[2].split(",")[2] == "-3.400000" and blade[2].endswith("FFA_W3_241")
    polar = (out / "polars" / "FFA_W3_241.csv").read_text().splitlines()
    assert polar[1].split(",")[0] == "-180.0"
    assert (out / "operating_curve.csv").read_text() == (ref / "operating_curve.csv").read_text()
