"""FlowModel: the public API of the compact LES for the flow FMU.

Typical use (one macro step of the co-simulation)::

    model = FlowModel(FlowConfig.from_dict({...}))
    model.initialize()
    for each macro step h:
        for t in turbines: model.set_point_forces(t, fx, fy, fz)   # N, on the fluid
        model.step(h)
        for t in turbines: u, v, w = model.point_velocities(t)      # m/s at the points
        probes = model.probe_values()
    model.close()
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import operators
from .actuator import ActuatorDisk
from .config import FlowConfig, ProbeSpec, TurbineSpec
from .disk_correction import FilteredDiskCorrection
from .errors import FlowBlowUpError
from .inflow import TurbulentInflow, UniformInflow
from .output import FlowOutput
from .probes import Probe, ProbeSampler
from .solver import LesSolver, SolverSettings
from .turbulence_box import MannBoxSpec, load_or_generate
from .wall import friction_velocity

__all__ = ["FlowBlowUpError", "FlowConfig", "FlowModel", "ProbeSpec", "TurbineSpec"]


#: Spacing of the Mann box on a stretched grid [m]: the default uniform grid's cells, so the
#: inflow realisation of a seed is the same on every grid of a convergence ladder (what
#: differs between the levels is then the resolution of the rotor and wake only).
DEFAULT_INFLOW_SPACING = 20.0


def inflow_box_spec(cfg: FlowConfig) -> MannBoxSpec:
    """The Mann box of a turbulent config: on the LES cells of a uniform grid (unless
    ``mann_box_spacing`` is set), else on a uniform box lattice spanning the domain."""
    g = cfg.grid
    common = {"length_scale": cfg.mann_length_scale, "gamma": cfg.mann_gamma,
              "seed": int(cfg.seed), "nx": int(cfg.mann_box_cells)}  # fmt: skip
    if cfg.mann_box_spacing is None and g.uniform:
        return MannBoxSpec(ny=g.ny, nz=g.nz, dx=g.dx, dy=g.dy, dz=g.dz, **common)
    s = float(cfg.mann_box_spacing or DEFAULT_INFLOW_SPACING)
    ny, nz = max(4, round(g.ly / s)), max(4, round(g.lz / s))
    return MannBoxSpec(ny=ny, nz=nz, dx=s, dy=g.ly / ny, dz=g.lz / nz, **common)


class FlowModel:
    """Compact LES around N actuator-disk rotors.

    ``__init__`` only stores the configuration; ``initialize`` allocates the fields,
    generates (or loads from the cache) the inflow turbulence and sets the initial state.
    """

    def __init__(self, config: FlowConfig) -> None:
        if not isinstance(config, FlowConfig):
            raise ValueError(f"config must be a FlowConfig, got {type(config).__name__}")
        self.config = config
        self.solver: LesSolver | None = None
        self.turbulence_box_path: Path | None = None
        self._disks: list[ActuatorDisk] = []
        self._corrections: list[FilteredDiskCorrection | None] = []
        self._forces: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._forces_dirty = False
        self._probes: ProbeSampler | None = None
        self._output: FlowOutput | None = None
        self._centres: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.last_cfl = 0.0

    # ------------------------------------------------------------ lifecycle
    def initialize(self) -> None:
        """Allocate, build inflow/fringe/actuators/probes/output, set the initial field."""
        cfg, g = self.config, self.config.grid
        ground = cfg.ground_kind
        body = (0.0, 0.0, 0.0)
        if ground == "wall" and cfg.driving_pressure_gradient:
            u_star = friction_velocity(cfg.wind_speed, cfg.hub_height, cfg.z0)
            body = (u_star**2 / g.lz, 0.0, 0.0)
        settings = SolverSettings(
            smagorinsky_constant=cfg.smagorinsky_constant,
            ground=ground,
            z0=cfg.z0,
            body_force=body,
            cfl_limit=cfg.cfl_limit,
            precision=cfg.precision,
            fft_workers=cfg.fft_workers,
            threads=cfg.threads,
        )
        solver = LesSolver(g, settings)
        lam_u, lam_c = cfg.fringe.rates(g)
        columns = np.flatnonzero((lam_u > 0.0) | (lam_c > 0.0))
        if cfg.inflow == "uniform":
            inflow = UniformInflow(g, cfg.wind_speed)
        else:
            spec = inflow_box_spec(cfg)
            box, self.turbulence_box_path = load_or_generate(spec, cfg.cache_dir)
            inflow = TurbulentInflow(
                g, cfg.wind_speed, cfg.hub_height, cfg.z0, cfg.ti, box, columns,
                box_spacing=(spec.dx, spec.dy, spec.dz),
            )
        inflow.initial_field(solver.u, solver.v, solver.w)
        solver.w[:, :, 0] = 0.0
        solver.w[:, :, -1] = 0.0
        solver.set_fringe(lam_u, lam_c, inflow.fill_target)
        solver.project()
        self.solver = solver

        eps = cfg.effective_kernel_width
        self._disks, self._forces, self._corrections = [], [], []
        for t in cfg.turbines:
            hub = (t.x, t.y, cfg.hub_height if t.z is None else t.z)
            disk = ActuatorDisk(g, hub, t.n_radial, t.n_azimuthal, t.root_radius, t.tip_radius, eps)
            self._disks.append(disk)
            self._corrections.append(
                FilteredDiskCorrection(
                    disk.xyz[:, 1], disk.xyz[:, 2], disk.point_area, eps, cfg.air_density
                )
                if cfg.disk_correction
                else None
            )
            zeros = np.zeros(disk.n_points)
            self._forces.append((zeros, zeros.copy(), zeros.copy()))
        probes = []
        for p in cfg.effective_probes:
            disk, t = self._disks[p.turbine], cfg.turbines[p.turbine]
            x = (disk.hub[0] + p.distance * t.diameter) % g.lx
            probes.append(Probe(p.label, x, disk.hub[1], disk.hub[2], t.tip_radius))
        self._probes = ProbeSampler(g, probes, inflow.mean_profile)
        side_y = self._disks[0].hub[1] if self._disks else 0.5 * g.ly
        self._output = FlowOutput(
            g,
            cfg.output,
            cfg.hub_height,
            side_y,
            {p.name: p.x for p in probes},
            attrs={"inflow": cfg.inflow, "wind_speed": cfg.wind_speed, "ti": cfg.ti,
                   "z0": cfg.z0, "seed": cfg.seed, "dt": cfg.dt, "ground": ground,
                   "turbulence_box": str(self.turbulence_box_path or "none")},
        )  # fmt: skip
        self._centres = (np.zeros(g.shape), np.zeros(g.shape), np.zeros(g.shape))
        self._record()

    def _require(self) -> LesSolver:
        if self.solver is None:
            raise RuntimeError("FlowModel.initialize() must be called first")
        return self.solver

    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return 0.0 if self.solver is None else self.solver.time

    # ----------------------------------------------------------------- step
    def step(self, dt: float) -> None:
        """Advance by dt [s] in ceil(dt / config.dt) equal substeps.

        Raises:
            FlowBlowUpError: non-finite velocity or CFL number above config.cfl_limit.
        """
        solver = self._require()
        if not dt > 0.0 or not math.isfinite(dt):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}")
        if self._forces_dirty:
            self._apply_forces()
        n_sub = max(1, math.ceil(dt / self.config.dt - 1e-9))
        h = dt / n_sub
        for _ in range(n_sub):
            self.last_cfl = solver.advance(h)
            self._record()
        solver.check(h)  # catches a NaN produced by the last substep now, not next call

    def _record(self) -> None:
        out, solver = self._output, self.solver
        due_snapshot = out.snapshot_due(solver.time)
        due_mean = (
            out.directory is not None
            and out.settings.means
            and solver.time >= self.config.spin_up - 1e-9
        )
        if not (due_snapshot or due_mean):
            return
        uc, vc, wc = self._centres
        operators.face_to_centre(solver.u, solver.v, solver.w, uc, vc, wc)
        if due_mean:
            out.accumulate(solver.time, uc, vc, wc)
        if due_snapshot:
            out.write_snapshot(solver.time, uc, vc, wc)

    # ------------------------------------------------------------- coupling
    def _check_turbine(self, turbine: int) -> ActuatorDisk:
        self._require()
        if not isinstance(turbine, (int, np.integer)) or not 0 <= turbine < len(self._disks):
            raise ValueError(
                f"turbine must be an index in [0, {len(self._disks)}), got {turbine!r}"
            )
        return self._disks[turbine]

    def n_points(self, turbine: int) -> int:
        """Number of actuator points of ``turbine``."""
        return self._check_turbine(turbine).n_points

    def set_point_forces(self, turbine: int, fx, fy, fz) -> None:
        """Forces ON THE FLUID [N] at the actuator points (point order of interfaces.md)."""
        disk = self._check_turbine(turbine)
        arrays = []
        for name, f in (("fx", fx), ("fy", fy), ("fz", fz)):
            a = np.asarray(f, dtype=np.float64).reshape(-1)
            if a.shape != (disk.n_points,):
                raise ValueError(f"{name} must have {disk.n_points} values, got {a.size}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} of turbine {turbine} contains non-finite values")
            arrays.append(a.copy())
        self._forces[turbine] = tuple(arrays)
        self._forces_dirty = True

    def _apply_forces(self) -> None:
        solver = self._require()
        solver.force_u[:] = 0.0
        solver.force_v[:] = 0.0
        solver.force_w[:] = 0.0
        for disk, (fx, fy, fz) in zip(self._disks, self._forces, strict=True):
            disk.add_forces(fx, fy, fz, self.config.air_density,
                            solver.force_u, solver.force_v, solver.force_w)  # fmt: skip
        self._forces_dirty = False

    def point_velocities(self, turbine: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, v, w) [m/s] at the actuator points of ``turbine``: kernel-sampled, with u
        corrected for the kernel's self-induction (disk_correction.py) unless
        ``config.disk_correction`` is False. The correction uses the forces set last."""
        u, v, w = self.sampled_velocities(turbine)
        correction = self._corrections[turbine]
        if correction is not None:
            u = correction.correct(u, self._forces[turbine][0])
        return u, v, w

    def sampled_velocities(self, turbine: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Kernel-filtered (u, v, w) [m/s] at the actuator points, without correction."""
        disk = self._check_turbine(turbine)
        s = self.solver
        return disk.sample(s.u, s.v, s.w)

    def point_positions(self, turbine: int) -> np.ndarray:
        """(n_points, 3) actuator point positions [m]."""
        return self._check_turbine(turbine).xyz.copy()

    def rotor_averaged_wind_speed(self, turbine: int, u: np.ndarray | None = None) -> float:
        """Area-weighted disk average of u at the points (as point_velocities) [m/s].

        ``u``: the turbine's point u from :meth:`point_velocities` when the caller already
        has it (the FMU does, every step: sampling and correcting again costs ms).
        """
        disk = self._check_turbine(turbine)
        if u is None:
            u, _, _ = self.point_velocities(turbine)
        return disk.rotor_average(u)

    def probe_values(self) -> dict[str, float]:
        """Per probe: ``<name>_u_disk`` [m/s], ``<name>_u3_disk`` [m^3/s^3],
        ``<name>_wake_y``, ``<name>_wake_z`` [m]."""
        self._require()
        return self._probes.evaluate(self.solver.u)

    @property
    def probe_names(self) -> list[str]:
        return [] if self._probes is None else [p.name for p in self._probes.probes]

    # --------------------------------------------------------------- output
    def write_means(self) -> Path | None:
        """Write the time means so far to flow_means.nc (returns the path or None)."""
        return None if self._output is None else self._output.write_means()

    def close(self) -> None:
        """Write the means and close the output files."""
        if self._output is not None:
            self._output.close()
