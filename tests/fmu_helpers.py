"""One FMU instance through fmpy's low-level API, set up the way every test needs it.

``open_fmu`` does what the tests used to repeat: read the modelDescription, extract the
archive, create the ``FMU2Slave``, instantiate, ``setupExperiment`` and (unless told not to)
enter initialisation, set the given start values by their FMI type and exit initialisation.
Importable from the tests (pytest puts this folder on ``sys.path``) and from the child
scripts some tests run in a fresh interpreter (``sys.path.insert(0, <this folder>)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

#: this folder, for child processes that import the helper
HELPERS_DIR = Path(__file__).resolve().parent


@dataclass
class OpenFmu:
    """An instantiated FMU: the fmpy slave, its model description, name -> value reference
    and the folder the archive was extracted to."""

    slave: FMU2Slave
    md: Any
    vr: dict[str, int]
    unzip: str

    def set(self, values: Mapping[str, Any]) -> None:
        """Set variables by name, each through the setter of its FMI type (Integer and
        Enumeration: ``setInteger``, Boolean, String, else ``setReal``)."""
        types = {v.name: v.type for v in self.md.modelVariables}
        for name, value in values.items():
            kind = types[name]
            if kind in ("Integer", "Enumeration"):
                self.slave.setInteger([self.vr[name]], [int(value)])
            elif kind == "Boolean":
                self.slave.setBoolean([self.vr[name]], [bool(value)])
            elif kind == "String":
                self.slave.setString([self.vr[name]], [str(value)])
            else:
                self.slave.setReal([self.vr[name]], [float(value)])

    def get(self, names: list[str]) -> list[float]:
        """Real values of ``names``."""
        return self.slave.getReal([self.vr[n] for n in names])

    def close(self) -> None:
        """Terminate and free the instance."""
        self.slave.terminate()
        self.slave.freeInstance()


def open_fmu(fmu: str | Path, instance_name: str = "test", *,
             parameters: Mapping[str, Any] | None = None, initialize: bool = True,
             md: Any = None, unzip: str | None = None, callbacks: Any = None,
             logging_on: bool = False) -> OpenFmu:
    """Instantiate ``fmu`` at t = 0; with ``initialize`` (default) ``parameters`` are set in
    initialisation mode and initialisation is exited, else the instance is left just after
    ``setupExperiment`` (``parameters`` then set there). ``md`` and ``unzip`` reuse an
    already read description and extracted folder (many instances of one FMU);
    ``callbacks`` and ``logging_on`` go to ``instantiate`` (a logger that keeps the
    messages); with ``logging_on`` every log category of the FMU is switched on."""
    path = str(fmu)
    md = md if md is not None else read_model_description(path)
    unzip = unzip if unzip is not None else extract(path)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=instance_name)
    slave.instantiate(callbacks=callbacks, loggingOn=logging_on)
    if logging_on:
        slave.setDebugLogging(True, [c.name for c in md.logCategories])
    slave.setupExperiment(startTime=0.0)
    opened = OpenFmu(slave, md, {v.name: v.valueReference for v in md.modelVariables}, unzip)
    if initialize:
        slave.enterInitializationMode()
    opened.set(parameters or {})
    if initialize:
        slave.exitInitializationMode()
    return opened
