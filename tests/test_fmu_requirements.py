"""Each FMU names a missing run-time package (and the pip command) instead of failing with
fmpy's bare "Failed to instantiate model"; the list of what each FMU needs is what its code
imports, with the version floors of pyproject.toml."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from helix_cosim.fmi.requirements import FMU_NEEDS, IMPORTED_WHEN_USED, PACKAGES

ROOT = Path(__file__).resolve().parents[1]
#: an adapter module of each kind of FMU
MODULES = {"controller": "helix_cosim.fmi.controller_base",  # what the generated scripts import
           "turbine": "helix_cosim.fmi.helix_turbine",
           "flow": "helix_cosim.fmi.helix_flow_2t"}


def test_the_floors_are_those_of_pyproject() -> None:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    floors = {re.split(r"[<>=!~ ]", d, maxsplit=1)[0].lower(): d.replace(" ", "") for d in deps}
    for name, pin in PACKAGES.items():
        assert floors.get(name) == pin, f"{name}: pyproject says {floors.get(name)}, not {pin}"


@pytest.mark.parametrize("kind", sorted(MODULES))
def test_each_fmu_needs_exactly_the_listed_packages(kind: str) -> None:
    """Import the adapter in a fresh interpreter and see which of the project's packages it
    pulls in: those must be the listed ones (none forgotten, none listed in vain)."""
    code = (f"import sys, json; import {MODULES[kind]}; "
            f"print(json.dumps(sorted(m for m in {sorted(PACKAGES)!r} if m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)
    imported = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert imported == set(FMU_NEEDS[kind]) - set(IMPORTED_WHEN_USED.get(kind, ()))


def test_a_missing_package_is_named_with_the_pip_command(fmu_dir: Path) -> None:
    """fmpy instantiates the flow FMU in a Python that cannot import numba: the message on
    stderr names the FMU, the package and the command, before fmpy's own error."""
    code = ("import sys; sys.modules['numba'] = None\n"
            "from fmpy import simulate_fmu\n"
            f"simulate_fmu({str(fmu_dir / 'HelixFlow1T.fmu')!r}, stop_time=0.8)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode != 0
    assert "helix-cosim FMU HelixFlow1T" in out.stderr and "lacks numba" in out.stderr
    assert "-m pip install 'numba>=0.60'" in out.stderr, out.stderr
