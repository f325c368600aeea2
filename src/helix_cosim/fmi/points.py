"""The actuator-point interface as FMI variables (docs/interfaces.md, "Coupled mode").

Shared by the turbine FMU (velocities in, forces out) and the flow FMU (the reverse, one set
per turbine with a ``T<n>_`` prefix), so both sides declare the same names and units. The names,
the prefix and the grid (16 x 32 points, fixed when an FMU is built because it sets the number
of variables) are contracts (:mod:`helix_cosim.contracts`); a test keeps the turbine model's
default grid equal to them. The velocities of one rotor (u, v, w, each in point order) are one
value block of ``HelixFmuBase`` (:func:`velocity_block`), its forces another
(:func:`force_block`): each is one slice of the FMU's float64 store, which the adapters read
and write as a (3, N_POINTS) view and ``getReal``/``setReal`` serve as numpy slices.
"""

from __future__ import annotations

import numpy as np

from helix_cosim.contracts import (
    FORCE_COMPONENTS,
    N_AZIMUTHAL,
    N_POINTS,
    N_RADIAL,
    VELOCITY_COMPONENTS,
    force_block,
    force_names,
    velocity_block,
    velocity_names,
)
from helix_cosim.fmi.base import VariableSpec

__all__ = ["FORCE_COMPONENTS", "N_AZIMUTHAL", "N_POINTS", "N_RADIAL", "VELOCITY_COMPONENTS",
           "force_block", "force_names", "point_rows", "point_specs", "velocity_block",
           "velocity_names"]


def point_specs(prefix: str, velocity_causality: str, force_causality: str,
                where: str) -> list[VariableSpec]:
    """Variable specs of the velocities [m/s] and forces on the fluid [N] at every point, as
    the blocks :func:`velocity_block` and :func:`force_block`; ``where`` completes the
    descriptions (e.g. "of turbine T1")."""
    specs = []
    for names, axis in zip(velocity_names(prefix), FORCE_COMPONENTS, strict=True):
        specs += [VariableSpec(name, velocity_causality, "m/s",
                               f"flow velocity along {axis} at actuator point {k} {where}",
                               block=velocity_block(prefix))
                  for k, name in enumerate(names)]
    for names, axis in zip(force_names(prefix), FORCE_COMPONENTS, strict=True):
        specs += [VariableSpec(name, force_causality, "N",
                               f"force on the fluid along {axis} at actuator point {k} {where}",
                               block=force_block(prefix))
                  for k, name in enumerate(names)]
    return specs


def point_rows(values: np.ndarray) -> np.ndarray:
    """A block's values (3 * N_POINTS,) as a (3, N_POINTS) view: one row per component."""
    return values.reshape(len(FORCE_COMPONENTS), N_POINTS)
