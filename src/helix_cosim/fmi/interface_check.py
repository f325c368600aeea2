"""Check at instantiation that the code an FMU runs declares the variables of its
modelDescription.xml.

All pythonfmu FMUs loaded by one process share one interpreter, and the first copy of
``helix_cosim`` imported is the one every FMU runs (docs/cosim.md, "One interpreter per
process"). In a master that is not Python (the ``ecos`` command-line tool, ``proxyfmu``) that
copy is the ``resources/`` of the FMU instantiated first. If the FMUs of one run were built
from different versions of the package, an FMU can thus run code whose variables sit at other
value references than its modelDescription says: the master then sets parameters and reads
outputs at the wrong places, and the run produces plausible-looking garbage without any error.
The variables are compared here by value reference and name, before any call acts on them:
with the unpacked ``modelDescription.xml`` where the master unpacked it (ECOS, libcosim), else
with ``resources/<Model>.variables.json``, the same list written by ``build-fmus`` (fmpy
unpacks only ``binaries/`` and ``resources/``).
"""

from __future__ import annotations

import json
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

#: the unpacked FMU's modelDescription, relative to its resources folder
MODEL_DESCRIPTION = Path("..") / "modelDescription.xml"


def interface_file(model: str) -> str:
    """Name of the file in an FMU's resources listing its variables by value reference."""
    return f"{model}.variables.json"


def declared_variables(model_description: Path) -> dict[int, str]:
    """valueReference -> name of every ScalarVariable in ``model_description``."""
    root = ET.parse(model_description).getroot()
    return {int(v.get("valueReference", "-1")): v.get("name", "")
            for v in root.iter("ScalarVariable")}


def interface_mismatch(declared: dict[int, str], registered: Sequence[str],
                       limit: int = 3) -> str:
    """Text naming up to ``limit`` differences between the modelDescription's variables
    (``declared``) and the code's (``registered``, indexed by value reference); "" if none."""
    problems = []
    for vr in sorted(set(declared) | set(range(len(registered)))):
        ours = registered[vr] if 0 <= vr < len(registered) else None
        theirs = declared.get(vr)
        if ours != theirs:
            problems.append(f"valueReference {vr}: modelDescription {theirs!r}, code {ours!r}")
    if not problems:
        return ""
    more = f" (and {len(problems) - limit} more)" if len(problems) > limit else ""
    return "; ".join(problems[:limit]) + more


def check_interface(resources: str | None, model: str, registered: Sequence[str],
                    package_file: str) -> None:
    """Raise RuntimeError (and say so on stderr, the only channel before the FMU instance and
    its logger exist) when the unpacked FMU's modelDescription next to ``resources`` (or,
    without it, the build's variable list in ``resources``) lists other variables than the
    code (``registered`` names by value reference, from the package at ``package_file``).
    Nothing to check without either file (e.g. while pythonfmu builds the FMU)."""
    if not resources:
        return
    path = Path(resources) / MODEL_DESCRIPTION
    listing = Path(resources) / interface_file(model)
    if path.is_file():
        declared = declared_variables(path)
    elif listing.is_file():
        declared = dict(enumerate(json.loads(listing.read_text())))
    else:
        return
    mismatch = interface_mismatch(declared, registered)
    if not mismatch:
        return
    message = (f"{model}: the helix_cosim code this process runs ({package_file}) declares "
               f"other variables than the FMU's modelDescription.xml ({mismatch}). The FMUs "
               "loaded by one process share one interpreter and run the first helix_cosim "
               "imported, so all FMUs of a run must be built from the same package version: "
               "rebuild all of them (helix-cosim build-fmus) without editing src/ meanwhile.")
    print(message, file=sys.stderr, flush=True)
    raise RuntimeError(message)
