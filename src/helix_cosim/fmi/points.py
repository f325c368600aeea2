"""The actuator-point interface as FMI variables (docs/interfaces.md, "Coupled mode").

Shared by the turbine FMU (velocities in, forces out) and the flow FMU (the reverse, one set
per turbine with a ``t<i>_`` prefix), so both sides declare the same names and units. The
grid size is the turbine model's default (16 x 32 points), fixed when an FMU is built because
it sets the number of variables. Names are built once; the per-step copies between the FMI
values and numpy arrays go through :class:`PointBlock`, which reads all of a component's
values with one C-level ``operator.itemgetter`` call (no Python loop per point) and writes
them with one ``dict.update``. (The values live in ``HelixFmuBase``'s name-keyed dict, which
pythonfmu's per-variable getters read; numpy slices by value-reference range would need that
storage to change, docs/cosim.md "Speed".)
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
from operator import itemgetter
from typing import Any

import numpy as np

from helix_cosim.fmi.base import VariableSpec
from helix_cosim.turbine.model import TurbineConfig

_GRID = TurbineConfig()
N_RADIAL, N_AZIMUTHAL = _GRID.n_radial, _GRID.n_azimuthal
N_POINTS = N_RADIAL * N_AZIMUTHAL
VELOCITY_COMPONENTS = ("u", "v", "w")  # along x, y, z
FORCE_COMPONENTS = ("x", "y", "z")


def velocity_names(prefix: str = "") -> tuple[tuple[str, ...], ...]:
    """(u names, v names, w names) of ``<prefix>point_<c>_<k>``."""
    return tuple(tuple(f"{prefix}point_{c}_{k}" for k in range(N_POINTS))
                 for c in VELOCITY_COMPONENTS)


def force_names(prefix: str = "") -> tuple[tuple[str, ...], ...]:
    """(fx names, fy names, fz names) of ``<prefix>point_f<c>_<k>``."""
    return tuple(tuple(f"{prefix}point_f{c}_{k}" for k in range(N_POINTS))
                 for c in FORCE_COMPONENTS)


def point_specs(prefix: str, velocity_causality: str, force_causality: str,
                where: str) -> list[VariableSpec]:
    """Variable specs of the velocities [m/s] and forces on the fluid [N] at every point;
    ``where`` completes the descriptions (e.g. "of turbine 0")."""
    specs = []
    for names, axis in zip(velocity_names(prefix), FORCE_COMPONENTS, strict=True):
        specs += [VariableSpec(name, velocity_causality, "m/s",
                               f"flow velocity along {axis} at actuator point {k} {where}")
                  for k, name in enumerate(names)]
    for names, axis in zip(force_names(prefix), FORCE_COMPONENTS, strict=True):
        specs += [VariableSpec(name, force_causality, "N",
                               f"force on the fluid along {axis} at actuator point {k} {where}")
                  for k, name in enumerate(names)]
    return specs


class PointBlock:
    """One component's point variables (``names``, in point order): fast copies between the
    FMI value dict and float arrays."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = tuple(names)
        self._get = itemgetter(*self.names)
        self._single = len(self.names) == 1

    def read(self, values: Mapping[str, Any]) -> np.ndarray:
        """The values of the names, float64 array (n_points,)."""
        got = self._get(values)
        return np.array([got] if self._single else got, dtype=float)

    def write(self, values: MutableMapping[str, Any], array: np.ndarray) -> None:
        """Store ``array`` (n_points,) under the names, as Python floats."""
        values.update(zip(self.names, np.asarray(array, dtype=float).tolist(), strict=True))


def read_points(values: Mapping[str, Any], names: tuple[str, ...]) -> np.ndarray:
    """The values of ``names`` as a float array."""
    return np.fromiter((values[n] for n in names), float, len(names))


def write_points(values: MutableMapping[str, Any], names: tuple[str, ...],
                 array: np.ndarray) -> None:
    """Store ``array`` under ``names``."""
    values.update(zip(names, np.asarray(array, dtype=float).tolist(), strict=True))
