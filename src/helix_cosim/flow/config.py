"""Configuration of the flow model (``FlowConfig``), built from a plain dict.

Every dict level rejects unknown keys with a ValueError that names the key and lists the
allowed ones (:func:`helix_cosim.config.from_dict`). Units: SI (m, s, m/s, kg/m^3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from helix_cosim.config import check_keys, described, from_dict
from helix_cosim.contracts import N_AZIMUTHAL, N_RADIAL, probe_label
from helix_cosim.turbine.data import turbine_scalar

from .fringe import FringeSettings
from .grid import Grid, WakeGridSpec
from .output import OutputSettings
from .sgs import SMAGORINSKY_CONSTANT
from .solver import DTYPES, GROUND_KINDS
from .timestepping import DEFAULT_CFL_LIMIT
from .turbulence_box import DEFAULT_BOX_CELLS, DEFAULT_MANN_GAMMA, DEFAULT_MANN_LENGTH

INFLOW_KINDS = ("uniform", "turbulent")
#: Largest flow speed expected in the first steps, in wind speeds (gusts of a 5-10 % TI
#: inflow, the speed-up beside a loaded rotor): the time-step check uses it.
EXPECTED_SPEED_FACTOR = 1.5


#: Tip radius [m] of a flow configuration's rotor that gives none: half the DTU 10 MW's
#: nominal diameter (178.3 m / 2 = 89.15 m), not the turbine data's TipRad of 89.2 m (the data
#: note the 0.05 m between the two sources). The flow FMU does not use it: it passes the turbine
#: data's 89.2 m, the radius of the turbine FMU's actuator points. Flow configurations used
#: alone (the flow tests) and the convergence analysis keep it until the study running on the
#: present model is complete, because 89.2 m changes their results (docs/flow.md, "Rotor
#: radius").
DEFAULT_TIP_RADIUS = 0.5 * turbine_scalar("rotor_diameter")
#: hub height [m] of a configuration that gives none: the turbine data's
DEFAULT_HUB_HEIGHT = turbine_scalar("hub_height")


@dataclass(frozen=True)
class TurbineSpec:
    """Rotor placement and actuator grid of one turbine (DTU 10 MW defaults).

    Attributes:
        x, y: hub position [m]; z: hub height [m] (None: FlowConfig.hub_height).
        n_radial, n_azimuthal: actuator grid (docs/interfaces.md).
        root_radius, tip_radius: annuli span [m].
    """

    x: float = described(unit="m", description="hub position x")
    y: float = described(unit="m", description="hub position y")
    z: float | None = None
    n_radial: int = N_RADIAL
    n_azimuthal: int = N_AZIMUTHAL
    root_radius: float = turbine_scalar("root_radius")
    tip_radius: float = DEFAULT_TIP_RADIUS

    @classmethod
    def from_dict(cls, data: dict) -> TurbineSpec:
        return from_dict(cls, data, "turbine")

    @property
    def diameter(self) -> float:
        return 2.0 * self.tip_radius


@dataclass(frozen=True)
class ProbeSpec:
    """A wake probe ``distance`` rotor diameters behind ``turbine``.

    Attributes:
        turbine: index of the turbine (0-based) [-].
        distance: streamwise distance in rotor diameters [-].
        name: key prefix (default ``T<turbine + 1>_probe_<distance>D``, the scenario's
            turbine name: ``T1_probe_3D``).
    """

    turbine: int = 0
    distance: float = 3.0
    name: str | None = None

    @classmethod
    def from_dict(cls, data: dict) -> ProbeSpec:
        return from_dict(cls, data, "probe")

    @property
    def label(self) -> str:
        return self.name or probe_label(self.turbine, self.distance)


@dataclass(frozen=True)
class FlowConfig:
    """Everything that defines a flow-model run.

    Attributes:
        grid: the LES grid. ``from_dict`` takes either the uniform keys (nx, ny, nz, dx, dy,
            dz) or a stretched wake grid (key ``cell``, grid.WakeGridSpec), whose core is
            placed around the turbines.
        inflow: "uniform" (Case I, laminar) or "turbulent" (Case II: log law + Mann box).
        wind_speed: hub-height inflow speed [m/s].
        ti: turbulence intensity of the inflow target (turbulent only) [-].
        z0: roughness length of the ground and of the log profile [m].
        seed: random seed of the Mann box [-].
        hub_height: default hub height and height of the log-law reference [m].
        dt: solver time step [s]; ``FlowModel.step(h)`` takes ceil(h / dt) equal substeps.
            Default 0.8 s: CFL ~0.55 in the turbulent default case (RK3 limit ~1.7).
        ground: "wall" or "free_slip"; None: free slip for uniform, wall for turbulent.
        turbines: rotors (may be empty).
        kernel_width: Gaussian width eps [m]; None: 2 cells of max(dx, dy, dz).
        disk_correction: remove the kernel's self-induction from the sampled axial velocity
            (filtered-disk correction, disk_correction.py); True by default because without
            it the smeared rotor sees too little induction and over-produces.
        probes: wake probes; None: 3, 5 and 7 D behind turbine 0 (none without turbines).
        spin_up: time after which means are accumulated [s].
        output: file output settings.
        fringe: fringe settings.
        smagorinsky_constant: C_s [-].
        air_density: rho [kg/m^3] converting point forces [N] to accelerations.
        precision: "float32" (default: half the memory traffic, 1.3-2x faster; round-off
            ~1e-7 relative is far below the LES modelling error) or "float64".
        cfl_limit: CFL number above which step() raises FlowBlowUpError [-].
        driving_pressure_gradient: for a wall ground, apply the uniform body force
            u_*^2 / H that balances the mean wall stress of the inflow log profile, so the
            mean profile does not decay between fringe passes.
        mann_length_scale, mann_gamma, mann_box_cells: Mann box (turbulence_box.py).
        mann_box_spacing: spacing of the Mann box [m] in x, y, z; None: the grid's cells
            on a uniform grid, DEFAULT_INFLOW_SPACING on a stretched one (then the box is
            interpolated to the cell centres: every grid of a convergence ladder sees the
            same inflow realisation).
        cache_dir: Mann box cache folder; None: $HELIX_COSIM_CACHE or ~/.cache/helix-cosim.
        threads: numba threads of the kernels (default 1, see solver.SolverSettings.threads);
            fft_workers: scipy.fft threads.
    """

    grid: Grid = field(default_factory=Grid)
    inflow: str = "uniform"
    wind_speed: float = 9.0
    ti: float = 0.05
    z0: float = 2.0e-4
    seed: int = 1
    hub_height: float = DEFAULT_HUB_HEIGHT
    dt: float = 0.8
    ground: str | None = None
    turbines: tuple[TurbineSpec, ...] = ()
    kernel_width: float | None = None
    disk_correction: bool = True
    probes: tuple[ProbeSpec, ...] | None = None
    spin_up: float = 0.0
    output: OutputSettings = field(default_factory=OutputSettings)
    fringe: FringeSettings = field(default_factory=FringeSettings)
    smagorinsky_constant: float = SMAGORINSKY_CONSTANT
    air_density: float = 1.225
    precision: str = "float32"
    cfl_limit: float = DEFAULT_CFL_LIMIT
    driving_pressure_gradient: bool = True
    mann_length_scale: float = DEFAULT_MANN_LENGTH
    mann_gamma: float = DEFAULT_MANN_GAMMA
    mann_box_cells: int = DEFAULT_BOX_CELLS
    mann_box_spacing: float | None = None
    cache_dir: str | None = None
    threads: int = 1
    fft_workers: int = 1

    def __post_init__(self) -> None:
        if self.inflow not in INFLOW_KINDS:
            raise ValueError(f"inflow must be one of {INFLOW_KINDS}, got {self.inflow!r}")
        if self.ground is not None and self.ground not in GROUND_KINDS:
            raise ValueError(f"ground must be one of {GROUND_KINDS} or None, got {self.ground!r}")
        if self.precision not in DTYPES:
            raise ValueError(f"precision must be one of {tuple(DTYPES)}, got {self.precision!r}")
        positive = ("wind_speed", "hub_height", "dt", "air_density", "z0", "cfl_limit")
        for key in positive:
            if not float(getattr(self, key)) > 0.0:
                raise ValueError(f"{key} must be > 0, got {getattr(self, key)}")
        if not 0.0 <= self.ti < 0.5:
            raise ValueError(f"ti must be in [0, 0.5), got {self.ti}")
        if self.spin_up < 0.0:
            raise ValueError(f"spin_up must be >= 0 s, got {self.spin_up}")
        if self.kernel_width is not None and not self.kernel_width > 0.0:
            raise ValueError(f"kernel_width must be > 0 m or None, got {self.kernel_width}")
        if int(self.threads) < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")
        if int(self.mann_box_cells) < 16:
            raise ValueError(f"mann_box_cells must be >= 16, got {self.mann_box_cells}")
        first_level = 0.5 * float(self.grid.dz_cells[0])
        if not 0.0 < self.z0 < first_level:
            raise ValueError(
                f"z0 must be below the first grid level dz/2 = {first_level} m, got {self.z0}"
            )
        if self.mann_box_spacing is not None and not self.mann_box_spacing > 0.0:
            raise ValueError(f"mann_box_spacing must be > 0 m or None, got {self.mann_box_spacing}")
        if self.probes is not None:
            for p in self.probes:
                if not 0 <= p.turbine < len(self.turbines):
                    raise ValueError(
                        f"probe turbine index {p.turbine} out of range (have {len(self.turbines)})"
                    )
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        self._check_time_step()
        self.fringe.validate(self.grid, self.dt)
        self._check_turbines()
        self._check_kernel_resolution()

    def _check_time_step(self) -> None:
        """Refuse a dt that would break the CFL limit in the first steps: the flow carries up
        to EXPECTED_SPEED_FACTOR x the wind speed (gusts, the speed-up beside a rotor)."""
        g = self.grid
        speed = EXPECTED_SPEED_FACTOR * self.wind_speed
        cfl = self.dt * speed / g.dx
        if cfl > self.cfl_limit:
            raise ValueError(
                f"dt (the flow FMU's les_dt) = {self.dt:g} s is too long for a wind of "
                f"{self.wind_speed:g} m/s on {g.dx:g} m cells: the CFL number would reach "
                f"{cfl:.2f} > cfl_limit {self.cfl_limit:g}; use les_dt <= "
                f"{self.cfl_limit * g.dx / speed:.3g} s"
            )

    def _check_turbines(self) -> None:
        """Every rotor inside the domain, above the ground, below the lid, upstream of the
        fringe (its wake must develop in the domain, not be damped at the rotor)."""
        g, fringe_start = self.grid, self.grid.lx - self.fringe.length
        for n, t in enumerate(self.turbines):
            zh = self.hub_height if t.z is None else t.z
            if g.ly < 2.0 * t.tip_radius or g.lz < 2.0 * t.tip_radius:
                raise ValueError(
                    f"the domain ({g.ly:g} m wide, {g.lz:g} m high) is smaller than the rotor "
                    f"diameter {2 * t.tip_radius:g} m of turbine {n}: enlarge the grid"
                )
            if not 0.0 <= t.x < fringe_start:
                raise ValueError(
                    f"turbine {n}: x = {t.x:g} m must be in [0, {fringe_start:g}) m, upstream "
                    f"of the fringe that starts at {fringe_start:g} m (domain length {g.lx:g} m)"
                    + (f"; a domain_length above {t.x + self.fringe.length:g} m fits it (leave "
                       "room for its wake too: the study keeps 7 D before the fringe)"
                       if t.x >= fringe_start else "")
                )
            if not 0.0 <= t.y < g.ly:
                raise ValueError(f"turbine {n}: y = {t.y:g} m must be in [0, {g.ly:g}) m")
            if not (zh - t.tip_radius > 0.0 and zh + t.tip_radius < g.lz):
                raise ValueError(
                    f"turbine {n}: the rotor (hub {zh:g} m, radius {t.tip_radius:g} m) must lie "
                    f"between the ground and the lid at {g.lz:g} m"
                )

    def _check_kernel_resolution(self) -> None:
        """Refuse a kernel narrower than MIN_KERNEL_CELLS of the cells around a rotor: the
        grid could not carry the projected force (it would alias to grid-scale wiggles)."""
        from .actuator import MIN_KERNEL_CELLS

        g, eps = self.grid, self.effective_kernel_width
        for n, t in enumerate(self.turbines):
            zh = self.hub_height if t.z is None else t.z
            r = t.tip_radius + eps
            yc, zc = g.y_centres, g.z_centres
            near_y = np.abs((yc - t.y + 0.5 * g.ly) % g.ly - 0.5 * g.ly) <= r
            near_z = np.abs(zc - zh) <= r
            cell = max(g.dx, float(np.max(g.dy_cells[near_y], initial=0.0)),
                       float(np.max(g.dz_cells[near_z], initial=0.0)))  # fmt: skip
            if eps < MIN_KERNEL_CELLS * cell * (1.0 - 1e-9):
                raise ValueError(
                    f"kernel_width = {eps:g} m is narrower than {MIN_KERNEL_CELLS:g} cell of "
                    f"{cell:g} m around turbine {n}: refine the grid there (grid.cell of a "
                    "stretched grid) or widen kernel_width"
                )

    @property
    def ground_kind(self) -> str:
        """The effective ground boundary condition."""
        if self.ground is not None:
            return self.ground
        return "free_slip" if self.inflow == "uniform" else "wall"

    @property
    def effective_kernel_width(self) -> float:
        """Gaussian width eps [m]."""
        if self.kernel_width is not None:
            return float(self.kernel_width)
        from .actuator import DEFAULT_KERNEL_WIDTH_CELLS

        g = self.grid
        return DEFAULT_KERNEL_WIDTH_CELLS * max(g.dx, g.dy, g.dz)

    @property
    def effective_probes(self) -> tuple[ProbeSpec, ...]:
        if self.probes is not None:
            return self.probes
        if not self.turbines:
            return ()
        return tuple(ProbeSpec(turbine=0, distance=d) for d in (3.0, 5.0, 7.0))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FlowConfig:
        """Build from a (possibly nested) dict; unknown keys raise ValueError."""
        kwargs = check_keys(cls, data, "flow config")
        if "turbines" in kwargs:
            kwargs["turbines"] = tuple(
                t if isinstance(t, TurbineSpec) else TurbineSpec.from_dict(t)
                for t in kwargs["turbines"]
            )
        if "grid" in kwargs and isinstance(kwargs["grid"], dict):
            if "cell" in kwargs["grid"]:
                hub = float(kwargs.get("hub_height", cls.hub_height))
                rotors = [(t.y, hub if t.z is None else t.z, t.tip_radius)
                          for t in kwargs.get("turbines", ())]  # fmt: skip
                kwargs["grid"] = WakeGridSpec.from_dict(kwargs["grid"]).build(rotors)
            else:
                kwargs["grid"] = Grid.from_dict(kwargs["grid"])
        if kwargs.get("probes") is not None:
            kwargs["probes"] = tuple(
                p if isinstance(p, ProbeSpec) else ProbeSpec.from_dict(p) for p in kwargs["probes"]
            )
        if "output" in kwargs and not isinstance(kwargs["output"], OutputSettings):
            kwargs["output"] = from_dict(OutputSettings, kwargs["output"], "output")
        if "fringe" in kwargs and not isinstance(kwargs["fringe"], FringeSettings):
            kwargs["fringe"] = from_dict(FringeSettings, kwargs["fringe"], "fringe")
        return cls(**kwargs)

