"""Core incompressible LES solver: state arrays and one RK3 time step.

This class knows nothing about turbines, inflow generators or files: it advances the
filtered Navier-Stokes equations (density-normalised, rho = const) with

* ``force_u/v/w``: a body-force field [m/s^2] set by the caller (actuator forces),
* ``body_force``: a uniform body force [m/s^2] (driving pressure gradient),
* a fringe term -lambda(x) (u - target) with a caller-supplied target update.

``FlowModel`` (model.py) builds on it. Kernels: operators.py, sgs.py, wall.py, momentum.py,
pressure.py, timestepping.py.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from . import operators
from .errors import FlowBlowUpError
from .grid import Grid
from .momentum import momentum_rhs
from .pressure import PoissonSolver
from .sgs import SMAGORINSKY_CONSTANT, eddy_viscosity, mixing_length
from .timestepping import DEFAULT_CFL_LIMIT, RK3_A, RK3_B, RK3_C, stage_update
from .wall import wall_stress

GROUND_KINDS = ("wall", "free_slip")
DTYPES = {"float32": np.float32, "float64": np.float64}

#: Target update callback: (time [s], target_u, target_v, target_w) -> None, in place.
TargetUpdate = Callable[[float, np.ndarray, np.ndarray, np.ndarray], None]


@dataclass(frozen=True)
class SolverSettings:
    """Numerical and physical settings of the core solver.

    Attributes:
        smagorinsky_constant: C_s [-]; 0 disables the SGS model (DNS/inviscid tests).
        nu_molecular: molecular kinematic viscosity [m^2/s]; 0 for atmospheric LES (the
            air value 1.5e-5 is ~1e-6 of the eddy viscosity at 20 m cells).
        ground: "wall" (log-law wall stress with roughness z0, Mason-Thomson damping) or
            "free_slip".
        z0: roughness length [m], used when ground == "wall".
        body_force: uniform body force (fx, fy, fz) [m/s^2].
        cfl_limit: largest CFL number accepted by the blow-up check [-].
        precision: "float32" or "float64" for the fields.
        fft_workers: threads for scipy.fft.
        threads: numba threads of the parallel kernels. Default 1: 2 threads may help on
            an idle 2-core machine, but were 3-10x *slower* when another process held one
            of the cores (each kernel launch then waits for a descheduled worker; measured
            4.4 vs 38 ms per step on 30k cells).
    """

    smagorinsky_constant: float = SMAGORINSKY_CONSTANT
    nu_molecular: float = 0.0
    ground: str = "wall"
    z0: float = 2.0e-4
    body_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cfl_limit: float = DEFAULT_CFL_LIMIT
    precision: str = "float32"
    fft_workers: int = 1
    threads: int = 1

    def __post_init__(self) -> None:
        if self.ground not in GROUND_KINDS:
            raise ValueError(f"ground must be one of {GROUND_KINDS}, got {self.ground!r}")
        if self.precision not in DTYPES:
            raise ValueError(f"precision must be one of {tuple(DTYPES)}, got {self.precision!r}")
        if self.smagorinsky_constant < 0.0:
            raise ValueError(f"smagorinsky_constant must be >= 0, got {self.smagorinsky_constant}")
        if self.nu_molecular < 0.0:
            raise ValueError(f"nu_molecular must be >= 0, got {self.nu_molecular}")
        if self.ground == "wall" and not self.z0 > 0.0:
            raise ValueError(f"z0 must be > 0 m for a wall ground, got {self.z0}")
        if not self.cfl_limit > 0.0:
            raise ValueError(f"cfl_limit must be > 0, got {self.cfl_limit}")
        if len(self.body_force) != 3:
            raise ValueError(f"body_force must have 3 components, got {self.body_force!r}")
        if int(self.threads) < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")
        if int(self.fft_workers) < 1:
            raise ValueError(f"fft_workers must be >= 1, got {self.fft_workers}")


class LesSolver:
    """State and time stepping of the compact LES on a ``Grid``."""

    def __init__(self, grid: Grid, settings: SolverSettings | None = None) -> None:
        self.grid = grid
        self.settings = settings or SolverSettings()
        s = self.settings
        self.dtype = np.dtype(DTYPES[s.precision])
        self.time = 0.0
        shape, shape_w, dt_ = grid.shape, grid.shape_w, self.dtype
        self.u = np.zeros(shape, dt_)
        self.v = np.zeros(shape, dt_)
        self.w = np.zeros(shape_w, dt_)
        self._qu, self._qv, self._qw = (
            np.zeros(shape, dt_),
            np.zeros(shape, dt_),
            np.zeros(shape_w, dt_),
        )
        self._ru, self._rv, self._rw = (
            np.zeros(shape, dt_),
            np.zeros(shape, dt_),
            np.zeros(shape_w, dt_),
        )
        self.nu = np.zeros(shape, dt_)
        self._div = np.zeros(shape, dt_)
        self._phi = np.zeros(shape, dt_)
        plane = (grid.nx, grid.ny)
        self.tau_x, self.tau_y = np.zeros(plane, dt_), np.zeros(plane, dt_)
        self._dudz, self._dvdz = np.zeros(plane, dt_), np.zeros(plane, dt_)
        self.force_u = np.zeros(shape, dt_)
        self.force_v = np.zeros(shape, dt_)
        self.force_w = np.zeros(shape_w, dt_)
        self.lam_u = np.zeros(grid.nx)
        self.lam_c = np.zeros(grid.nx)
        self.target_u = np.zeros(shape, dt_)
        self.target_v = np.zeros(shape, dt_)
        self.target_w = np.zeros(shape_w, dt_)
        self._target_update: TargetUpdate | None = None
        z0 = s.z0 if s.ground == "wall" else None
        self.length = mixing_length(
            grid.z_centres, grid.filter_widths, s.smagorinsky_constant, z0
        ).astype(self.dtype)
        # Stencil constants and grid metrics in the field precision (momentum.momentum_rhs).
        typed = self.dtype.type
        self._coef = tuple(typed(c) for c in (0.5, 0.25, 2.0))
        self.metrics = grid.metrics(self.dtype)
        mt = self.metrics
        self._m = (mt.idx, mt.idyc, mt.idzc, mt.idyv, mt.idzw, mt.wym, mt.wyp, mt.wzm, mt.wzp)
        # the exact-arithmetic kernels (projection, CFL) take float64 metrics
        self._m64 = grid.metrics(np.float64)
        #: face volumes of u, v, w [m^3] for the kinetic energy (ny, nz) / (ny, nz + 1)
        self._vol_u = grid.dx * grid.dy_cells[:, None] * grid.dz_cells[None, :]
        self._vol_v = grid.dx * grid.dy_v[:, None] * grid.dz_cells[None, :]
        self._vol_w = grid.dx * grid.dy_cells[:, None] * grid.dz_w[None, :]
        self._nu_molecular = typed(s.nu_molecular)
        self._threads = min(int(s.threads), numba.config.NUMBA_NUM_THREADS)
        self.poisson = PoissonSolver(grid, self.dtype, workers=s.fft_workers)
        self._rows = (np.zeros(grid.nx), np.zeros(grid.nx, np.int64), np.zeros(grid.nx, np.int64))

    # --------------------------------------------------------------- set-up
    def set_fringe(self, lam_u: np.ndarray, lam_c: np.ndarray, update: TargetUpdate) -> None:
        """Fringe damping rates [1/s] at u-faces and cell centres, and the target update."""
        if lam_u.shape != (self.grid.nx,) or lam_c.shape != (self.grid.nx,):
            raise ValueError(f"fringe rates must have shape ({self.grid.nx},)")
        self.lam_u[:] = lam_u
        self.lam_c[:] = lam_c
        self._target_update = update
        update(self.time, self.target_u, self.target_v, self.target_w)

    # ------------------------------------------------------------- operators
    def project(self) -> None:
        """Make (u, v, w) discretely divergence free (in place)."""
        numba.set_num_threads(self._threads)
        m = self._m64
        operators.divergence(self.u, self.v, self.w, m.idx, m.idyc, m.idzc, self._div)
        self.poisson.solve(self._div, out=self._phi)
        operators.subtract_gradient(self.u, self.v, self.w, self._phi, m.idx, m.idyv, m.idzw)

    def divergence(self) -> np.ndarray:
        """Cell-centre divergence of the current field [1/s] (a new array)."""
        m = self._m64
        out = np.zeros(self.grid.shape, self.dtype)
        operators.divergence(self.u, self.v, self.w, m.idx, m.idyc, m.idzc, out)
        return out

    def compute_rhs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advection + stress divergence of the current field (internal buffers) [m/s^2]."""
        numba.set_num_threads(self._threads)
        g, s = self.grid, self.settings
        if s.ground == "wall":
            z1 = 0.5 * float(g.dz_cells[0])
            wall_stress(self.u, self.v, z1, s.z0, self.tau_x, self.tau_y, self._dudz, self._dvdz)
        eddy_viscosity(
            self.u, self.v, self.w, self._dudz, self._dvdz, self.length, self._nu_molecular,
            self._coef, self._m, self.nu,
        )  # fmt: skip
        momentum_rhs(
            self.u, self.v, self.w, self.nu, self.tau_x, self.tau_y, self._coef, self._m,
            self._ru, self._rv, self._rw,
        )  # fmt: skip
        return self._ru, self._rv, self._rw

    # ----------------------------------------------------------------- check
    def check(self, dt: float) -> float:
        """Largest CFL number for ``dt``; raises FlowBlowUpError on NaN/inf or CFL > limit."""
        g, m = self.grid, self._m64
        row_max, row_arg, row_bad = self._rows
        operators.cfl_rows(
            self.u, self.v, self.w, dt, m.idx, m.idyc, m.idzc, row_max, row_arg, row_bad
        )
        bad_rows = np.flatnonzero(row_bad >= 0)
        if bad_rows.size:
            i = int(bad_rows[0])
            j, k = divmod(int(row_bad[i]), g.nz)
            for name, arr, kk in (("u", self.u, k), ("v", self.v, k), ("w", self.w, k),
                                  ("w", self.w, k + 1)):  # fmt: skip
                if not np.isfinite(arr[i, j, kk]):
                    raise FlowBlowUpError(
                        self.time, self._position(name, i, j, kk), arr[i, j, kk], name
                    )
        i = int(np.argmax(row_max))
        cfl = float(row_max[i])
        if not cfl <= self.settings.cfl_limit:
            j, k = divmod(int(row_arg[i]), g.nz)
            raise FlowBlowUpError(self.time, self._position("c", i, j, k), cfl, "cfl")
        return cfl

    def _position(self, where: str, i: int, j: int, k: int) -> tuple[float, float, float]:
        g = self.grid
        x = g.x_faces[i] if where == "u" else g.x_centres[i]
        y = g.y_faces[j] if where == "v" else g.y_centres[j]
        z = g.z_faces[k] if where == "w" else g.z_centres[k]
        return (float(x), float(y), float(z))

    # ------------------------------------------------------------------ step
    def advance(self, dt: float) -> float:
        """One RK3 step of length dt [s]; returns the CFL number at the start of the step."""
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        numba.set_num_threads(self._threads)
        cfl = self.check(dt)
        s = self.settings
        body = np.asarray(s.body_force, dtype=np.float64)
        for a, b, c in zip(RK3_A, RK3_B, RK3_C, strict=True):
            if self._target_update is not None and c > 0.0:
                self._target_update(self.time + c * dt, self.target_u, self.target_v, self.target_w)
            ru, rv, rw = self.compute_rhs()
            stage_update(
                self.u, self.v, self.w, self._qu, self._qv, self._qw, ru, rv, rw,
                self.force_u, self.force_v, self.force_w, body, self.lam_u, self.lam_c,
                self.target_u, self.target_v, self.target_w, a, b, dt,
            )  # fmt: skip
            self.project()
        self.time += dt
        if self._target_update is not None:
            self._target_update(self.time, self.target_u, self.target_v, self.target_w)
        return cfl

    def kinetic_energy(self) -> float:
        """Domain-integrated kinetic energy per unit density, 0.5 sum(Omega u_i^2) [m^5/s^2],
        each velocity weighted with the volume of its own control volume (the energy the
        advection scheme conserves on a stretched grid)."""
        e = (
            np.sum(self._vol_u[None] * self.u.astype(np.float64) ** 2)
            + np.sum(self._vol_v[None] * self.v.astype(np.float64) ** 2)
            + np.sum(self._vol_w[None, :, 1:-1] * self.w[:, :, 1:-1].astype(np.float64) ** 2)
        )
        return 0.5 * float(e)
