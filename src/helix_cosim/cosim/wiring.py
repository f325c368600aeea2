"""Former home of the farm template, kept so that existing imports work: see
:mod:`helix_cosim.cosim.farm` (the template) and :mod:`helix_cosim.cosim.system` (the
generic system)."""

from helix_cosim.cosim.farm import (
    CONTROLLER_INPUT_ALIASES,
    FarmSystem,
    WiredUnit,
    build_system,
    is_field_signal,
    optional_inputs,
)

#: the system a scenario expands into (the farm template's)
System = FarmSystem

__all__ = ["CONTROLLER_INPUT_ALIASES", "FarmSystem", "System", "WiredUnit", "build_system",
           "is_field_signal", "optional_inputs"]
