"""Export of the wired system as SSP 1.0 for independent masters (libcosim, ECOS, fmpy).

Two files next to the results (docs/cosim.md, "FMI tooling facts"; the schema: SSP 1.0,
Modelica Association 2019):

* ``SystemStructure.ssd``: runs in place; each component's ``source`` is the FMU's absolute
  path, so renaming or moving the results folder keeps it runnable as long as the FMUs stay
  where they are (a study renames ``runs/.partial/<run>`` to ``runs/<run>``: a path relative
  to the SSD would point one level off after that).
* ``SystemStructure.ssp``: self-contained archive (zip) of the same system with the FMUs in
  ``resources/`` and sources relative inside the archive; runs anywhere.

The form is the one libcosim and ECOS both read: literal ``ssd:``, ``ssc:``, ``ssv:``,
``osp:`` prefixes, components with ``type="application/x-fmu-sharedlibrary"``, connectors
per component, connections between component/connector pairs, no system-level connectors.
Every component carries one inline ``ssv:ParameterSet`` in ``ssd:ParameterBindings`` with
its parameters and constant inputs, and all sets share the one name :data:`PARAMETER_SET`:
SSP readers apply every binding (libcosim by default), and ECOS, which treats set names as
alternatives and applies only the set it is given, applies all of them with that one name.
``ssd:DefaultExperiment`` carries start and stop time and, in the OSP annotation that
libcosim reads, the base step (SSP 1.0 has no step size attribute); a unit with a rate
multiplier gets an ``osp:StepSizeHint`` (libcosim and ECOS step it every ``rate`` steps).

A master that is not a Python program (the ``ecos`` command-line tool, ECOS's ``proxyfmu``)
must be started with :func:`foreign_master_environment`: pythonfmu's FMU library uses the
Python C API without linking libpython, so its ``dlopen`` fails ("undefined symbol:
_Py_NoneStruct") unless libpython is preloaded, and the interpreter it then starts finds the
third-party packages only through ``PYTHONPATH``.
"""

from __future__ import annotations

import os
import sysconfig
import zipfile
from collections.abc import Mapping
from pathlib import Path
from xml.sax.saxutils import quoteattr

from helix_cosim.cosim.farm import FarmSystem, WiredUnit
from helix_cosim.cosim.scenario import SimulationSettings

#: the name of every component's parameter set (ECOS applies it with ``--parameterSet``)
PARAMETER_SET = "initialValues"
SSD_FILE = "SystemStructure.ssd"
SSP_FILE = "SystemStructure.ssp"
#: folder of the FMUs inside the archive
RESOURCES = "resources"
#: annotation type of the Open Simulation Platform (libcosim; ECOS reads the step size hint)
OSP_ANNOTATION = "com.opensimulationplatform"

_NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
)
#: SSV/SSC element of an FMI type (an Enumeration is bound as its Integer value, what
#: fmi2SetInteger sets; ssv:Enumeration would carry the item name, which not every reader maps)
_SSV_TYPES = {"Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
              "String": "String"}


def write_ssd(system: FarmSystem, folder: Path) -> Path:
    """Write ``folder/SystemStructure.ssd`` with the FMUs' absolute paths as sources."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    sources = {w.spec.name: str(Path(w.info.path).resolve()) for w in system.units}
    path = folder / SSD_FILE
    path.write_text(ssd_text(system, sources))
    return path


def write_ssp(system: FarmSystem, folder: Path) -> Path:
    """Write the self-contained archive ``folder/SystemStructure.ssp``: the SSD at its root,
    each FMU once under ``resources/``, sources relative to the archive's root."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    members = archive_members(system)
    sources = {w.spec.name: members[Path(w.info.path).resolve()] for w in system.units}
    path = folder / SSP_FILE
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(SSD_FILE, ssd_text(system, sources), zipfile.ZIP_DEFLATED)
        for fmu, name in members.items():
            archive.write(fmu, name, zipfile.ZIP_STORED)  # an FMU is a zip already
    return path


def archive_members(system: FarmSystem) -> dict[Path, str]:
    """Each distinct FMU of ``system`` (resolved path) -> its name in the archive,
    ``resources/<file name>``, numbered when two different FMUs share a file name."""
    members: dict[Path, str] = {}
    taken: set[str] = set()
    for w in system.units:
        fmu = Path(w.info.path).resolve()
        if fmu in members:
            continue
        name, k = f"{RESOURCES}/{fmu.name}", 2
        while name in taken:
            name, k = f"{RESOURCES}/{fmu.stem}_{k}{fmu.suffix}", k + 1
        members[fmu] = name
        taken.add(name)
    return members


def ssd_text(system: FarmSystem, sources: Mapping[str, str]) -> str:
    """The SSD of ``system``; ``sources`` maps each unit name to its component ``source``."""
    name = quoteattr(system.scenario.name)
    connectors = connected_variables(system)
    base_step = system.scenario.simulation.base_step
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<ssd:SystemStructureDescription {_NS} version=\"1.0\" name={name}>",
        f"  <ssd:System name={name}>",
        "    <ssd:Elements>",
    ]
    for w in system.units:
        lines += _component(w, sources[w.spec.name], connectors[w.spec.name], base_step)
    lines += ["    </ssd:Elements>", *_connections(system), "  </ssd:System>",
              *_default_experiment(system.scenario.simulation),
              "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


def connected_variables(system: FarmSystem) -> dict[str, list[str]]:
    """Per unit, the sorted names of its variables that take part in a connection."""
    used: dict[str, set[str]] = {w.spec.name: set() for w in system.units}
    for c in system.connections:
        used[c.src_unit].add(c.src_var)
        used[c.dst_unit].add(c.dst_var)
    return {unit: sorted(names) for unit, names in used.items()}


def _component(w: WiredUnit, source: str, connectors: list[str],
               base_step: float) -> list[str]:
    """The ``ssd:Component`` of one unit: connectors, parameter binding, step size hint."""
    lines = [f"      <ssd:Component name={quoteattr(w.spec.name)} "
             f'type="application/x-fmu-sharedlibrary" source={quoteattr(source)}>',
             "        <ssd:Connectors>"]
    for var in connectors:
        v = w.info.variables[var]
        lines.append(f'          <ssd:Connector name={quoteattr(var)} kind="{v.causality}">'
                     f"<ssc:{_SSV_TYPES.get(v.type, 'Real')}/></ssd:Connector>")
    lines.append("        </ssd:Connectors>")
    values = {**w.spec.parameters, **w.constants}
    if values:
        lines += _parameter_binding(w, values)
    if w.spec.rate != 1:
        lines += ["        <ssd:Annotations>",
                  f'          <ssc:Annotation type="{OSP_ANNOTATION}">'
                  f'<osp:StepSizeHint value="{w.spec.rate * base_step!r}"/></ssc:Annotation>',
                  "        </ssd:Annotations>"]
    lines.append("      </ssd:Component>")
    return lines


def _parameter_binding(w: WiredUnit, values: Mapping[str, object]) -> list[str]:
    """One inline binding: the set :data:`PARAMETER_SET` with ``values``."""
    lines = ["        <ssd:ParameterBindings>",
             "          <ssd:ParameterBinding>",
             "            <ssd:ParameterValues>",
             f'              <ssv:ParameterSet version="1.0" name="{PARAMETER_SET}">',
             "                <ssv:Parameters>"]
    for name, value in values.items():
        lines.append(f"                  <ssv:Parameter name={quoteattr(name)}>"
                     f"{_ssv_value(w.info.variables[name].type, value)}</ssv:Parameter>")
    return lines + ["                </ssv:Parameters>",
                    "              </ssv:ParameterSet>",
                    "            </ssd:ParameterValues>",
                    "          </ssd:ParameterBinding>",
                    "        </ssd:ParameterBindings>"]


def _ssv_value(fmi_type: str, value: object) -> str:
    """``<ssv:Real value=.../>`` (or Integer, Boolean, String) for an FMI variable type."""
    kind = _SSV_TYPES.get(fmi_type, "Real")
    if kind == "Integer":
        text = str(int(round(float(value))))  # type: ignore[arg-type]
    elif kind == "Boolean":
        text = "true" if bool(value) else "false"
    elif kind == "String":
        text = str(value)
    else:
        text = repr(float(value))  # type: ignore[arg-type]
    return f"<ssv:{kind} value={quoteattr(text)}/>"


def _connections(system: FarmSystem) -> list[str]:
    """The ``ssd:Connections`` element."""
    lines = ["    <ssd:Connections>"]
    for c in system.connections:
        lines.append(f"      <ssd:Connection startElement={quoteattr(c.src_unit)} "
                     f"startConnector={quoteattr(c.src_var)} "
                     f"endElement={quoteattr(c.dst_unit)} endConnector={quoteattr(c.dst_var)}/>")
    return lines + ["    </ssd:Connections>"]


def _default_experiment(settings: SimulationSettings) -> list[str]:
    """``ssd:DefaultExperiment``: start and stop time, the base step in the OSP annotation."""
    return [f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{float(settings.stop_time)!r}">',
            "    <ssd:Annotations>",
            f'      <ssc:Annotation type="{OSP_ANNOTATION}">',
            "        <osp:Algorithm>"
            f'<osp:FixedStepAlgorithm baseStepSize="{float(settings.base_step)!r}"/>'
            "</osp:Algorithm>",
            "      </ssc:Annotation>",
            "    </ssd:Annotations>",
            "  </ssd:DefaultExperiment>"]


def libpython_path() -> Path:
    """The shared libpython of the running interpreter (``LIBDIR/INSTSONAME``)."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or ""
    path = Path(libdir) / soname
    if not soname or not path.is_file():
        raise FileNotFoundError(
            f"no shared libpython at {str(path)!r}: a non-Python master needs a Python built "
            "with --enable-shared (or the distribution's libpython package)")
    return path


def foreign_master_environment(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """``environ`` (default: this process's) plus what a non-Python master needs to run our
    FMUs: ``LD_PRELOAD`` with this interpreter's libpython, and ``PYTHONPATH`` with its
    site-packages (the embedded interpreter does not know this virtual environment)."""
    env = dict(os.environ if environ is None else environ)
    site = [sysconfig.get_path("purelib"), sysconfig.get_path("platlib")]
    env["LD_PRELOAD"] = _prepend(str(libpython_path()), env.get("LD_PRELOAD", ""), " ")
    for entry in reversed(dict.fromkeys(site)):
        env["PYTHONPATH"] = _prepend(entry, env.get("PYTHONPATH", ""), os.pathsep)
    return env


def _prepend(entry: str, value: str, sep: str) -> str:
    """``entry`` in front of the ``sep``-separated list ``value``, unless already in it."""
    parts = [p for p in value.split(sep) if p]
    return sep.join(parts if entry in parts else [entry, *parts])
