"""Flow FMU base: the compact LES (``helix_cosim.flow.FlowModel``) as an FMI unit.

One FMU per layout (number of turbines fixed when built, ``HelixFlow1T``, ``HelixFlow2T``).
Per turbine ``T<n>`` (the n-th of the layout, named as scenarios name it: ``T1``, ``T2``, ...;
``contracts.flow_prefix``): parameters ``T<n>_x``, ``T<n>_y`` [m], inputs
``T<n>_point_f{x,y,z}_<k>`` [N] (force on the fluid at actuator point k), outputs
``T<n>_point_{u,v,w}_<k>`` [m/s] and ``T<n>_rotor_wind_speed``; per probe (3, 5, 7 D behind
T1, ``contracts.probe_label``): ``T1_probe_<d>D_u``, ``T1_probe_<d>D_u3``,
``T1_probe_<d>D_wake_y``, ``T1_probe_<d>D_wake_z``. Fields (plane snapshots, time means) go to
NetCDF files in the string parameter ``output_dir`` (empty: no files). Variables and the
actuator-point convention: docs/interfaces.md.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import replace
from typing import Any, ClassVar

from pythonfmu import Fmi2Causality

# first: the persistent numba cache must be in place before the flow kernels are compiled
import helix_cosim.fmi.kernel_cache  # noqa: F401
from helix_cosim import contracts
from helix_cosim.contracts import flow_signal
from helix_cosim.flow.config import FlowConfig
from helix_cosim.flow.grid import (
    DEFAULT_CORE_MARGIN,
    DEFAULT_STRETCH_RATIO,
    MAX_STRETCH_RATIO,
    Grid,
)
from helix_cosim.flow.model import FlowModel
from helix_cosim.fmi.base import HelixFmuBase, VariableSpec
from helix_cosim.fmi.points import (
    N_AZIMUTHAL,
    N_RADIAL,
    force_block,
    point_rows,
    point_specs,
    velocity_block,
)
from helix_cosim.resolution import DEFAULT_WAKE_CELL, LES_DT_PER_CELL, WAKE_KERNEL_CELLS
from helix_cosim.turbine.properties import load_turbine

#: folder of the field files when the ``output_dir`` parameter is empty (how our master passes
#: it: fmi2SetString corrupts the heap on pythonfmu 0.7, docs/cosim.md); a contract
FLOW_OUTPUT_ENV = contracts.FLOW_OUTPUT_ENV
INFLOW_KINDS = {0: "uniform", 1: "turbulent"}
PRECISIONS = {0: "float32", 1: "float64"}
#: the items of the InflowKind and Precision enumerations (value = position)
INFLOW_KIND_ITEMS = (("uniform", "uniform laminar inflow (Case I)"),
                     ("turbulent", "turbulent neutral boundary layer (Case II)"))
PRECISION_ITEMS = (("float32", "single-precision fields"),
                   ("float64", "double-precision fields"))
PROBE_DISTANCES = contracts.PROBE_DISTANCES  # rotor diameters behind the first turbine (T1)
PROBE_TURBINE = contracts.PROBE_TURBINE
# The actuator grid must be the turbine FMU's: same point count, annuli from root to tip of the
# turbine data (DTU 10 MW, TipRad 89.2 m).
_ROTOR = load_turbine("dtu10mw")
ROOT_RADIUS, TIP_RADIUS = _ROTOR.root_radius, _ROTOR.tip_radius
ROTOR_DIAMETER = _ROTOR.rotor_diameter
_G = Grid()


def default_layout(n_turbines: int, grid: Grid = _G) -> list[tuple[float, float]]:
    """Hub (x, y) [m]: first rotor 3 D behind the inflow plane, then 5 D apart, centred in y."""
    return [(3.0 * ROTOR_DIAMETER + 5.0 * ROTOR_DIAMETER * i, 0.5 * grid.ly)
            for i in range(n_turbines)]


#: the uniform grid's parameters: all set (non-zero) selects the uniform grid
UNIFORM_KEYS = ("nx", "ny", "nz", "dx", "dy", "dz")
#: the wake grid's parameters, with their defaults
WAKE_KEYS = {"wake_cell": DEFAULT_WAKE_CELL, "domain_length": _G.lx, "domain_width": _G.ly,
             "domain_height": _G.lz, "core_margin": DEFAULT_CORE_MARGIN,
             "stretch_ratio": DEFAULT_STRETCH_RATIO, "max_cell": 20.0}  # fmt: skip


def _grid_from_parameters(val: Callable[[str], Any]) -> dict[str, float]:
    """The grid dict of FlowConfig: the uniform grid when nx..dz are all set (non-zero),
    else the stretched wake grid of wake_cell (the default). A half-given uniform grid, or
    one given next to wake-grid parameters off their defaults, is refused with the keys
    named (which grid was meant is not clear)."""
    given = [k for k in UNIFORM_KEYS if val(k) != 0.0]
    if given and len(given) < len(UNIFORM_KEYS):
        missing = [k for k in UNIFORM_KEYS if k not in given]
        raise ValueError(f"uniform grid: {', '.join(given)} set but {', '.join(missing)} not; "
                         "set all of nx, ny, nz, dx, dy, dz for the uniform grid, or "
                         "none of them for the stretched wake grid of wake_cell")  # fmt: skip
    if given:
        changed = [k for k, d in WAKE_KEYS.items() if abs(val(k) - d) > 1e-9 * max(1.0, d)]
        if changed:
            raise ValueError(f"{', '.join(changed)} only apply to the stretched wake grid, but "
                             "nx, ny, nz, dx, dy, dz select the uniform grid: leave those at "
                             "their defaults, or set nx..dz to 0 for the wake grid")  # fmt: skip
        return {"nx": int(round(val("nx"))), "ny": int(round(val("ny"))),
                "nz": int(round(val("nz"))), "dx": val("dx"), "dy": val("dy"),
                "dz": val("dz")}  # fmt: skip
    if not val("wake_cell") > 0.0:
        raise ValueError(f"wake_cell = {val('wake_cell')}: must be > 0 m (default "
                         f"{DEFAULT_WAKE_CELL:g}), or set nx, ny, nz, dx, dy, dz for the "
                         "uniform grid")  # fmt: skip
    return {"cell": val("wake_cell"), "lx": val("domain_length"), "ly": val("domain_width"),
            "lz": val("domain_height"), "margin": val("core_margin"),
            "stretch_ratio": val("stretch_ratio"), "max_cell": val("max_cell")}  # fmt: skip


def flow_config_from_parameters(
    val: Callable[[str], Any], n_turbines: int, output_dir: str | None = None
) -> FlowConfig:
    """The FlowConfig of a flow FMU from its parameter values (``val(name)``, SI): what the
    FMU builds at initialisation and what ``helix-cosim validate`` checks before a run, so
    both refuse the same input (ValueError naming the key)."""
    kind = int(round(val("inflow_kind")))
    prec = int(round(val("precision")))
    if kind not in INFLOW_KINDS:
        raise ValueError(f"inflow_kind = {val('inflow_kind')}: allowed 0 (uniform), "
                         "1 (turbulent)")
    if prec not in PRECISIONS:
        raise ValueError(f"precision = {val('precision')}: allowed 0 (float32), 1 (float64)")
    grid = _grid_from_parameters(val)
    uniform = "nx" in grid
    dt = val("les_dt") if val("les_dt") > 0.0 else LES_DT_PER_CELL * (
        grid["dx"] if uniform else grid["cell"])
    kernel = val("kernel_width")
    if kernel <= 0.0:  # a wake grid's projection is a length tied to its core cell
        kernel = None if uniform else WAKE_KERNEL_CELLS * grid["cell"]
    return FlowConfig.from_dict({
        "grid": grid,
        "inflow": INFLOW_KINDS[kind], "wind_speed": val("wind_speed"), "ti": val("ti"),
        "z0": val("z0"), "seed": int(round(val("seed"))), "hub_height": val("hub_height"),
        "dt": dt, "kernel_width": kernel,
        "spin_up": val("spin_up"), "air_density": val("air_density"),
        "precision": PRECISIONS[prec],
        "turbines": [{"x": val(flow_signal(i, "x")), "y": val(flow_signal(i, "y")),
                      "n_radial": N_RADIAL,
                      "n_azimuthal": N_AZIMUTHAL, "root_radius": ROOT_RADIUS,
                      "tip_radius": TIP_RADIUS} for i in range(n_turbines)],
        "probes": [{"turbine": PROBE_TURBINE, "distance": d} for d in PROBE_DISTANCES],
        "output": {"directory": output_dir, "snapshot_interval": val("snapshot_interval")},
    })  # fmt: skip


class FlowFmuBase(HelixFmuBase):
    """The LES as an FMU; subclasses set ``n_turbines``."""

    n_turbines: ClassVar[int] = 1
    fmu_description = "helix-cosim compact LES flow field with actuator-disk rotors"

    default_experiment_times = (0.0, 60.0, 0.8)
    #: longest doStep [s] (at most 60 s / les_dt LES steps in one call)
    max_step_size = 60.0

    @classmethod
    def variable_specs(cls) -> list[VariableSpec]:
        v = VariableSpec
        specs = [
            v("nx", "parameter", "", "uniform grid: cells along x (FFT-friendly); 0: the "
              f"stretched wake grid (default); the uniform {_G.nx}x{_G.ny}x{_G.nz} grid of "
              f"{_G.dx:g} m needs all of nx..dz", 0, kind="integer"),
            v("ny", "parameter", "", "uniform grid: cells along y (FFT-friendly)", 0,
              kind="integer"),
            v("nz", "parameter", "", "uniform grid: cells along z", 0, kind="integer"),
            v("dx", "parameter", "m", "uniform grid: cell size along x", 0.0),
            v("dy", "parameter", "m", "uniform grid: cell size along y", 0.0),
            v("dz", "parameter", "m", "uniform grid: cell size along z", 0.0),
            v("wake_cell", "parameter", "m", "stretched wake grid (used unless nx..dz are "
              "set): cell size in x and in the rotor/wake core", DEFAULT_WAKE_CELL),
            v("domain_length", "parameter", "m", "domain length of the wake grid (x)", _G.lx),
            v("domain_width", "parameter", "m", "domain width of the wake grid (y)", _G.ly),
            v("domain_height", "parameter", "m", "domain height of the wake grid (z)", _G.lz),
            v("core_margin", "parameter", "m", "wake grid: uniform core reaches this far "
              "beyond the rotor radius in y and z", WAKE_KEYS["core_margin"]),
            v("stretch_ratio", "parameter", "1", "wake grid: growth of the cells outside the "
              f"core (at most {MAX_STRETCH_RATIO})", WAKE_KEYS["stretch_ratio"]),
            v("max_cell", "parameter", "m", "wake grid: largest cell outside the core",
              WAKE_KEYS["max_cell"]),
            v("inflow_kind", "parameter", "", "0 = uniform laminar (Case I), 1 = turbulent "
              "neutral boundary layer (Case II)", 0, kind="enumeration", type_name="InflowKind",
              items=INFLOW_KIND_ITEMS),
            v("wind_speed", "parameter", "m/s", "hub-height inflow wind speed", 9.0),
            v("ti", "parameter", "1", "target turbulence intensity (turbulent inflow)", 0.05),
            v("z0", "parameter", "m", "roughness length", 2.0e-4),
            v("seed", "parameter", "", "random seed of the turbulent inflow", 1, kind="integer"),
            v("hub_height", "parameter", "m", "hub height", _ROTOR.hub_height),
            v("les_dt", "parameter", "s", "largest LES time step (a communication step is "
              f"split into equal substeps); 0: {LES_DT_PER_CELL:g} s/m x the x cell", 0.0),
            v("kernel_width", "parameter", "m", "Gaussian force-projection width; 0: "
              f"{WAKE_KERNEL_CELLS:g} x wake_cell on the wake grid, 2 cells on the uniform "
              "grid", 0.0),
            v("spin_up", "parameter", "s", "time means start after this time", 0.0),
            v("snapshot_interval", "parameter", "s", "plane snapshots every (0: none)", 0.0),
            v("air_density", "parameter", "kg/m3", "air density", 1.225),
            v("precision", "parameter", "", "0 = float32, 1 = float64", 0, kind="enumeration",
              type_name="Precision", items=PRECISION_ITEMS),
            v("output_dir", "parameter", "1", "folder of the field files ('': the folder in "
              f"${FLOW_OUTPUT_ENV}, else no files)", "", kind="string"),
        ]
        for i, (x, y) in enumerate(default_layout(cls.n_turbines)):
            t = contracts.turbine_label(i)
            specs += [
                v(flow_signal(i, "x"), "parameter", "m", f"hub x of turbine {t}", x),
                v(flow_signal(i, "y"), "parameter", "m", f"hub y of turbine {t}", y),
                v(flow_signal(i, "rotor_wind_speed"), "output", "m/s",
                  f"disk-averaged axial velocity at turbine {t} (filtered-disk corrected)"),
            ]
            specs += point_specs(contracts.flow_prefix(i), "output", "input", f"of turbine {t}")
        behind = contracts.turbine_label(PROBE_TURBINE)
        for d in PROBE_DISTANCES:
            at = f"{d:g}D behind {behind}"
            u, u3, wake_y, wake_z = (contracts.probe_output(d, q)
                                     for q in contracts.PROBE_QUANTITIES)
            specs += [
                v(u, "output", "m/s", f"rotor-disk average of u {at}"),
                v(u3, "output", "m3/s3", f"rotor-disk average of u^3 {at}"),
                v(wake_y, "output", "m", f"wake centre y {at} (deficit centroid; the hub axis "
                  "when there is no deficit)"),
                v(wake_z, "output", "m", f"wake centre z {at} (deficit centroid; the hub axis "
                  "when there is no deficit)"),
            ]
        # at t = 0 the flow is the inflow of the parameters: no output depends on the forces
        parameters = tuple(s.name for s in specs if s.causality == "parameter")
        return [replace(s, initial_depends=parameters) if s.causality == "output" else s
                for s in specs]

    def _config(self) -> FlowConfig:
        out = str(self.value("output_dir")) or os.environ.get(FLOW_OUTPUT_ENV, "")
        return flow_config_from_parameters(self.value, self.n_turbines, out or None)

    def _parameter_key(self) -> tuple:
        """The values the flow is built from: every parameter and the output folder."""
        names = getattr(self, "_parameter_names", None)
        if names is None:
            names = self._parameter_names = tuple(
                var.name for var in self.vars.values()
                if var.causality == Fmi2Causality.parameter)
        return (*(self._values[n] for n in names), os.environ.get(FLOW_OUTPUT_ENV, ""))

    def _initialize(self) -> None:
        # A master's initial-value propagation calls this after every setReal in
        # initialisation mode (fmi.base), but the flow depends on its parameters only: a
        # model built from the same parameters and not yet stepped is kept (building one
        # takes seconds: the grid, the inflow box, the output files).
        key = self._parameter_key()
        built = getattr(self, "_built", None)
        if (built is not None and built[0] == key and built[1] is self._model
                and self._model.time == 0.0):
            self._publish()
            return
        if self._model is not None:
            self._model.close()
        self._model = FlowModel(self._config())
        self._model.initialize()
        self._built = (key, self._model)
        # (3, N_POINTS) views of the FMI values: the model's arrays are copied in and out
        prefixes = [contracts.flow_prefix(i) for i in range(self.n_turbines)]
        self._velocity_rows = [point_rows(self.block(velocity_block(p))) for p in prefixes]
        self._force_rows = [point_rows(self.block(force_block(p))) for p in prefixes]
        self._wind_speed_names = [f"{p}rotor_wind_speed" for p in prefixes]
        # probe outputs: (model key, FMI name, value when the wake centre is undefined: the
        # hub axis of the probes' turbine), built once rather than every step
        hub_y = self.value(flow_signal(PROBE_TURBINE, "y"))
        hub_z = self.value("hub_height")
        self._probe_outputs = []
        for key in self._model.probe_values():
            name = key.replace("_u_disk", "_u").replace("_u3_disk", "_u3")
            if name in self._values:
                fallback = hub_y if name.endswith("_wake_y") else hub_z
                self._probe_outputs.append((key, name, fallback))
        self._publish()

    def _publish(self) -> None:
        vals, model = self._values, self._model
        for i in range(self.n_turbines):
            u, v, w = model.point_velocities(i)
            rows = self._velocity_rows[i]
            rows[0], rows[1], rows[2] = u, v, w  # to float64, exact
            vals[self._wind_speed_names[i]] = model.rotor_averaged_wind_speed(i, u)
        probes = model.probe_values()
        for key, name, fallback in self._probe_outputs:
            x = probes[key]
            vals[name] = float(x) if math.isfinite(x) else fallback

    def _step(self, t: float, h: float) -> None:
        model = self._model
        for i in range(self.n_turbines):
            model.set_point_forces(i, *self._force_rows[i])  # the model copies them
        try:
            model.step(h)
        except Exception:
            model.close()  # flush the fields recorded so far before the run stops
            raise
        self._publish()

    def _terminate(self) -> None:
        if self._model is not None:
            self._model.close()
