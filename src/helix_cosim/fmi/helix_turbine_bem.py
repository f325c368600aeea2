"""Turbine FMU without the actuator-point interface: the DTU 10 MW in ``bem`` mode only.

The same model as ``HelixTurbine`` (``helix_turbine.py``) with the variables a standalone or
bem-coupled turbine uses: no ``inflow_mode``, no actuator grid and none of the 3 x 512 point
velocity inputs and force outputs, which in bem mode are always zero. The master uses it for
scenarios without a ``[flow]`` table; ``fmpy simulate HelixTurbineBem.fmu`` records 25 outputs
instead of 1561 (docs/interfaces.md).
"""

from __future__ import annotations

from helix_cosim.fmi.requirements import require

# first: a missing package is named before the imports below would fail unnamed
require("turbine", "HelixTurbineBem")

from helix_cosim.fmi.helix_turbine import HelixTurbine  # noqa: E402


class HelixTurbineBem(HelixTurbine):
    """DTU 10 MW turbine unit in ``bem`` mode (blade elements in the scalar wind speed)."""

    fmu_description = ("helix-cosim DTU 10 MW turbine, bem mode: blade-element aerodynamics, "
                       "drivetrain, 2nd-order pitch actuators with limits")
    coupled_interface = False
