"""Export of the wired system as SSP 1.0 (``SystemStructure.ssd``) for independent masters.

Written in the form that libcosim, ECOS and fmpy accept (docs/cosim.md, "FMI tooling facts";
the schema: SSP 1.0, Modelica Association 2019): literal ``ssd:``,
``ssc:``, ``ssv:`` prefixes, components with ``source`` relative to the SSD and
``type="application/x-fmu-sharedlibrary"``, connectors per component, connections between
component/connector pairs, inline parameter sets (parameters and constant inputs) in
``ssd:ParameterBindings``, no system-level connectors.
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

from helix_cosim.cosim.wiring import System

_NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)


def write_ssd(system: System, folder: Path, fmu_paths_relative: bool = True) -> Path:
    """Write ``folder/SystemStructure.ssd``; FMU sources are relative to ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    used: dict[str, set[str]] = {w.spec.name: set() for w in system.units}
    for c in system.connections:
        used[c.src_unit].add(c.src_var)
        used[c.dst_unit].add(c.dst_var)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription {_NS} version="1.0" '
        f'name={quoteattr(system.scenario.name)}>',
        f'  <ssd:System name={quoteattr(system.scenario.name)}>',
        "    <ssd:Elements>",
    ]
    for w in system.units:
        fmu = Path(w.info.path).resolve()
        src = os.path.relpath(fmu, folder.resolve()) if fmu_paths_relative else fmu.as_uri()
        lines.append(f'      <ssd:Component name={quoteattr(w.spec.name)} '
                     f'type="application/x-fmu-sharedlibrary" source={quoteattr(src)}>')
        lines.append("        <ssd:Connectors>")
        for var in sorted(used[w.spec.name]):
            v = w.info.variables[var]
            lines.append(f'          <ssd:Connector name={quoteattr(var)} kind="{v.causality}">'
                         "<ssc:Real/></ssd:Connector>")
        lines.append("        </ssd:Connectors>")
        values = {**w.spec.parameters, **w.constants}
        if values:
            lines += [
                "        <ssd:ParameterBindings>",
                "          <ssd:ParameterBinding>",
                "            <ssd:ParameterValues>",
                f'              <ssv:ParameterSet version="1.0" '
                f'name={quoteattr(w.spec.name + "_parameters")}>',
                "                <ssv:Parameters>",
            ]
            for name, value in values.items():
                lines.append(f"                  <ssv:Parameter name={quoteattr(name)}>"
                             f'<ssv:Real value="{float(value)!r}"/></ssv:Parameter>')
            lines += [
                "                </ssv:Parameters>",
                "              </ssv:ParameterSet>",
                "            </ssd:ParameterValues>",
                "          </ssd:ParameterBinding>",
                "        </ssd:ParameterBindings>",
            ]
        lines.append("      </ssd:Component>")
    lines.append("    </ssd:Elements>")
    lines.append("    <ssd:Connections>")
    for c in system.connections:
        lines.append(f"      <ssd:Connection startElement={quoteattr(c.src_unit)} "
                     f"startConnector={quoteattr(c.src_var)} "
                     f"endElement={quoteattr(c.dst_unit)} endConnector={quoteattr(c.dst_var)}/>")
    lines += ["    </ssd:Connections>", "  </ssd:System>",
              f'  <ssd:DefaultExperiment startTime="0.0" '
              f'stopTime="{system.scenario.simulation.stop_time!r}"/>',
              "</ssd:SystemStructureDescription>", ""]
    path = folder / "SystemStructure.ssd"
    path.write_text("\n".join(lines))
    return path
