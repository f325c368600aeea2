"""Staggered (MAC) grid of the compact LES: uniform in x, uniform or stretched in y and z.

Layout (Harlow & Welch 1965 marker-and-cell arrangement), with cell edges ``y_edges`` (ny + 1)
and ``z_edges`` (nz + 1):

* pressure and scalars at cell centres ``((i+1/2) dx, yc_j, zc_k)``, arrays (nx, ny, nz);
* ``u`` on x-faces ``(i dx, yc_j, zc_k)``, shape (nx, ny, nz);
* ``v`` on y-faces ``((i+1/2) dx, y_edges[j], zc_k)``, shape (nx, ny, nz);
* ``w`` on z-faces ``((i+1/2) dx, yc_j, z_edges[k])``, shape (nx, ny, nz + 1);
  ``w[..., 0]`` (ground) and ``w[..., nz]`` (top lid) are walls and stay zero.

x and y are periodic (the fringe turns x into an inflow/outflow direction), z is bounded by
the ground (z = 0) and a rigid free-slip lid. x stays uniform because the pressure solver
uses an FFT there; y may be stretched (the solver then uses an eigen-decomposition of the
periodic 1-D Laplacian instead of the FFT), z may be stretched (tridiagonal solve).

Stretched grids (``Grid.stretched``): a *core* of uniform cells of size ``cell`` holds the
rotors and their wakes (y within the core band, z from the ground to the core top); outside
it the cells grow geometrically by at most ``stretch_ratio`` per cell up to ``max_cell`` and
stay at that size to the domain edge. Why the limit: on a smoothly stretched grid the
central differences stay second order, but their leading error gains a term proportional to
(r - 1) h (Ferziger & Peric, "Computational Methods for Fluid Dynamics", section 3.3.3);
with r <= MAX_STRETCH_RATIO = 1.10 it stays below a tenth of the first derivative's size
per cell, the bound commonly kept in LES of the atmospheric boundary layer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from helix_cosim.config import from_dict
from helix_cosim.turbine.data import turbine_scalar

#: Largest prime factor allowed for the periodic sizes nx (and a uniform ny) so that the
#: FFTs stay fast.
_MAX_FFT_PRIME = 7
#: Largest growth ratio of neighbouring cells accepted on a stretched grid (module docstring).
MAX_STRETCH_RATIO = 1.10
#: Default growth ratio of the stretched part.
DEFAULT_STRETCH_RATIO = 1.06
#: Relative tolerance on "uniform" spacing.
_UNIFORM_RTOL = 1e-9
#: the keys of a uniform grid's table (the edges of a stretched one are built, never given)
UNIFORM_GRID_KEYS = ("nx", "ny", "nz", "dx", "dy", "dz")


def _largest_prime_factor(n: int) -> int:
    """Largest prime factor of ``n`` (n >= 2)."""
    factor, largest = 2, 1
    while n > 1:
        while n % factor == 0:
            largest, n = factor, n // factor
        factor += 1
    return largest


def is_fft_friendly(n: int) -> bool:
    """True if ``n`` only has prime factors 2, 3, 5, 7 (fast pocketfft sizes)."""
    return n >= 2 and _largest_prime_factor(n) <= _MAX_FFT_PRIME


def nearest_fft_friendly(n: float) -> int:
    """The FFT-friendly integer closest to ``n`` (ties: the larger one)."""
    base = max(2, int(round(n)))
    for offset in range(0, base):
        for cand in (base + offset, base - offset):
            if cand >= 2 and is_fft_friendly(cand):
                return cand
    return 2  # unreachable for n >= 2


def _check_edges(edges: np.ndarray, name: str) -> None:
    if edges.ndim != 1 or edges.size < 3:
        raise ValueError(f"grid.{name} must be a 1-D list of at least 3 cell edges [m]")
    if not np.all(np.isfinite(edges)) or abs(edges[0]) > 0.0:
        raise ValueError(f"grid.{name} must start at 0 m and be finite")
    widths = np.diff(edges)
    if np.any(widths <= 0.0):
        raise ValueError(f"grid.{name} must increase strictly (cell widths > 0 m)")


def max_neighbour_ratio(widths: np.ndarray, periodic: bool) -> float:
    """Largest ratio of neighbouring cell widths [-] (>= 1)."""
    w = np.asarray(widths, dtype=float)
    pairs = np.concatenate([w, w[:1]]) if periodic else w
    ratio = pairs[1:] / pairs[:-1]
    return float(np.max(np.maximum(ratio, 1.0 / ratio)))


def _growth(n: int, cell: float, ratio: float, max_cell: float) -> np.ndarray:
    """n cells growing from ``cell`` by ``ratio`` per cell, capped at ``max_cell``."""
    return np.minimum(cell * ratio ** np.arange(1, n + 1), max_cell)


def stretched_widths(
    core_width: float, outer_width: float, cell: float, ratio: float, max_cell: float
) -> tuple[np.ndarray, int]:
    """Cell widths of a core of uniform ``cell`` widths followed by growing outer cells.

    The core is rounded up to whole cells (and grown by whole cells where the outer part
    cannot fit otherwise); the outer cells grow by a common ratio r' <= ``ratio`` (found by
    bisection so that they fill the rest exactly) and never exceed ``max_cell``; so no two
    neighbouring cells differ by more than ``ratio``.

    Returns:
        (widths of the core cells followed by the outer cells [m], number of core cells).
    """
    total = core_width + outer_width
    n_core = max(1, math.ceil(core_width / cell - 1e-9))
    while True:
        rest = total - n_core * cell
        if rest <= 1e-9 * total:
            return np.full(n_core, total / n_core), n_core
        n = 1
        while _growth(n, cell, ratio, max_cell).sum() < rest:
            n += 1
        if n * cell <= rest:  # feasible: some r' in [1, ratio] fills rest exactly
            lo, hi = 1.0, ratio
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if _growth(n, cell, mid, max_cell).sum() < rest else (lo, mid)
            outer = _growth(n, cell, hi, max_cell)
            outer *= rest / outer.sum()  # the last ulp of the bisection
            return np.concatenate([np.full(n_core, cell), outer]), n_core
        n_core += 1


@dataclass(frozen=True, eq=False)
class Grid:
    """Staggered grid, uniform by default.

    Defaults: 20 m cells (D/8.9 for D = 178.3 m) on 160 x 60 x 40 cells, i.e. a domain of
    3200 m x 1200 m x 800 m = 17.9 D x 6.7 D x 4.5 D.

    Attributes:
        nx, ny, nz: number of cells [-]; nx must be FFT friendly (factors 2, 3, 5, 7), ny
            too when y is uniform.
        dx: cell size in x [m]; dy, dz: the uniform cell sizes [m] (ignored where edges are
            given; then they hold the smallest width).
        y_edges, z_edges: optional cell edges [m] (ny + 1, nz + 1 values from 0) of a
            stretched direction; None for uniform spacing.
    """

    nx: int = 160
    ny: int = 60
    nz: int = 40
    dx: float = 20.0
    dy: float = 20.0
    dz: float = 20.0
    y_edges: tuple[float, ...] | None = field(default=None, repr=False)
    z_edges: tuple[float, ...] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ("nx", "ny", "nz"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
                raise ValueError(f"grid.{name} must be an integer, got {value!r}")
        if not is_fft_friendly(int(self.nx)):
            raise ValueError(
                f"grid.nx = {self.nx} must be >= 2 with prime factors 2, 3, 5, 7 only "
                "(periodic FFT direction)"
            )
        for name, edges, n in (("y_edges", self.y_edges, self.ny), ("z_edges", self.z_edges,
                                                                      self.nz)):  # fmt: skip
            if edges is not None:
                arr = np.asarray(edges, dtype=float)
                _check_edges(arr, name)
                if arr.size != n + 1:
                    raise ValueError(
                        f"grid.{name} must have n + 1 = {n + 1} values, got {arr.size}"
                    )
        if self.y_edges is None and not is_fft_friendly(int(self.ny)):
            raise ValueError(
                f"grid.ny = {self.ny} must be >= 2 with prime factors 2, 3, 5, 7 only "
                "(uniform periodic FFT direction)"
            )
        if self.ny < 2:
            raise ValueError(f"grid.ny must be >= 2, got {self.ny}")
        if self.nz < 3:
            raise ValueError(f"grid.nz must be >= 3, got {self.nz}")
        for name in ("dx", "dy", "dz"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"grid.{name} must be a positive cell size in m, got {value!r}")
        for name, edges, periodic in (("y_edges", self.y_edges, True),
                                      ("z_edges", self.z_edges, False)):  # fmt: skip
            if edges is not None:
                ratio = max_neighbour_ratio(np.diff(np.asarray(edges)), periodic)
                if ratio > MAX_STRETCH_RATIO * (1.0 + 1e-6):
                    raise ValueError(
                        f"grid.{name}: neighbouring cells differ by a factor {ratio:.3f}, more "
                        f"than the allowed {MAX_STRETCH_RATIO} (lower stretch_ratio)"
                    )

    @classmethod
    def from_dict(cls, data: dict) -> Grid:
        """Build from a dict with keys among nx, ny, nz, dx, dy, dz (unknown keys: ValueError)."""
        return from_dict(cls, data, "grid", keys=UNIFORM_GRID_KEYS)

    @classmethod
    def stretched(
        cls,
        *,
        lx: float,
        ly: float,
        lz: float,
        cell: float,
        core_y: tuple[float, float],
        core_top: float,
        stretch_ratio: float = DEFAULT_STRETCH_RATIO,
        max_cell: float = 20.0,
    ) -> Grid:
        """Grid with uniform ``cell`` in x and in the core band, stretched outside it.

        Args:
            lx, ly, lz: domain size [m]; nx = the FFT-friendly count nearest to lx / cell
                (so the domain length becomes nx * cell).
            cell: core (and x) cell size [m].
            core_y: (y_min, y_max) [m] the core band must contain; it is centred in the
                domain (the band is widened symmetrically about ly / 2).
            core_top: height [m] up to which z is uniform (from the ground).
            stretch_ratio: growth ratio of the outer cells (1 < r <= MAX_STRETCH_RATIO).
            max_cell: largest outer cell [m] (>= cell).
        """
        for key, value in (("cell", cell), ("lx", lx), ("ly", ly), ("lz", lz),
                           ("max_cell", max_cell)):  # fmt: skip
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"grid {key} must be > 0 m, got {value!r}")
        if not 1.0 < stretch_ratio <= MAX_STRETCH_RATIO:
            raise ValueError(
                f"stretch_ratio must be in (1, {MAX_STRETCH_RATIO}], got {stretch_ratio!r}"
            )
        if max_cell < cell:
            raise ValueError(f"max_cell ({max_cell} m) must be >= the core cell ({cell} m)")
        lo, hi = float(core_y[0]), float(core_y[1])
        if not 0.0 <= lo < hi <= ly:
            raise ValueError(f"core band y = [{lo}, {hi}] m must lie inside [0, {ly}] m")
        if not 0.0 < core_top < lz:
            raise ValueError(f"core top {core_top} m must be inside (0, {lz}) m")
        nx = nearest_fft_friendly(lx / cell)
        half = max(0.5 * ly - lo, hi - 0.5 * ly)
        half_widths, _ = stretched_widths(half, 0.5 * ly - half, cell, stretch_ratio, max_cell)
        wy = np.concatenate([half_widths[::-1], half_widths])
        wz, _ = stretched_widths(core_top, lz - core_top, cell, stretch_ratio, max_cell)
        y_edges = np.concatenate([[0.0], np.cumsum(wy)])
        y_edges *= ly / y_edges[-1]
        z_edges = np.concatenate([[0.0], np.cumsum(wz)])
        z_edges *= lz / z_edges[-1]
        return cls(
            nx=nx, ny=wy.size, nz=wz.size, dx=float(cell), dy=float(wy.min()),
            dz=float(wz.min()), y_edges=tuple(y_edges), z_edges=tuple(z_edges),
        )  # fmt: skip

    # ----------------------------------------------------------------- sizes
    @property
    def shape(self) -> tuple[int, int, int]:
        """Cell-centre array shape (nx, ny, nz)."""
        return (self.nx, self.ny, self.nz)

    @property
    def shape_w(self) -> tuple[int, int, int]:
        """Shape of the w array (nx, ny, nz + 1), walls included."""
        return (self.nx, self.ny, self.nz + 1)

    @property
    def n_cells(self) -> int:
        """Number of cells."""
        return self.nx * self.ny * self.nz

    @property
    def uniform_y(self) -> bool:
        """True if all y cells have the same width (FFT in y)."""
        return self.y_edges is None or bool(
            np.allclose(self.dy_cells, self.dy_cells[0], rtol=_UNIFORM_RTOL, atol=0.0)
        )

    @property
    def uniform(self) -> bool:
        """True if the grid is uniform in every direction."""
        w = self.dz_cells
        return self.uniform_y and bool(np.allclose(w, w[0], rtol=_UNIFORM_RTOL, atol=0.0))

    @property
    def lx(self) -> float:
        """Domain length in x [m]."""
        return self.nx * self.dx

    @property
    def ly(self) -> float:
        """Domain width in y [m]."""
        return float(self.y_edge_array[-1])

    @property
    def lz(self) -> float:
        """Domain height [m]."""
        return float(self.z_edge_array[-1])

    @property
    def cell_volume(self) -> float:
        """Cell volume [m^3] of a uniform grid (ValueError on a stretched one)."""
        if not self.uniform:
            raise ValueError("cell_volume is per cell on a stretched grid: use cell_volumes")
        return self.dx * self.dy * self.dz

    @property
    def cell_volumes(self) -> np.ndarray:
        """Cell volumes dx dy_j dz_k [m^3], shape (ny, nz) (the same for every x)."""
        return self.dx * self.dy_cells[:, None] * self.dz_cells[None, :]

    @property
    def filter_width(self) -> float:
        """LES filter width Delta = (dx dy dz)^(1/3) [m] of the smallest cells."""
        return float((self.dx * self.dy * self.dz) ** (1.0 / 3.0))

    @property
    def filter_widths(self) -> np.ndarray:
        """Local LES filter width (dx dy_j dz_k)^(1/3) [m], shape (ny, nz)."""
        return np.cbrt(self.cell_volumes)

    # ----------------------------------------------------------- coordinates
    @property
    def y_edge_array(self) -> np.ndarray:
        """y of the cell edges (v points plus the periodic end ly) [m], shape (ny + 1,)."""
        if self.y_edges is None:
            return np.arange(self.ny + 1) * self.dy
        return np.asarray(self.y_edges, dtype=float)

    @property
    def z_edge_array(self) -> np.ndarray:
        """z of the cell edges (= x_faces of w, walls included) [m], shape (nz + 1,)."""
        if self.z_edges is None:
            return np.arange(self.nz + 1) * self.dz
        return np.asarray(self.z_edges, dtype=float)

    @property
    def dy_cells(self) -> np.ndarray:
        """Cell widths in y [m], shape (ny,)."""
        return np.diff(self.y_edge_array)

    @property
    def dz_cells(self) -> np.ndarray:
        """Cell heights [m], shape (nz,)."""
        return np.diff(self.z_edge_array)

    @property
    def dy_v(self) -> np.ndarray:
        """Distance between the centres on both sides of each v face [m], shape (ny,)
        (periodic: face 0 lies between the last and the first cell)."""
        w = self.dy_cells
        return 0.5 * (w + np.roll(w, 1))

    @property
    def dz_w(self) -> np.ndarray:
        """Distance between the centres on both sides of each w face [m], shape (nz + 1,);
        the wall faces (0, nz) get half their cell's height."""
        w = self.dz_cells
        out = np.empty(self.nz + 1)
        out[1:-1] = 0.5 * (w[1:] + w[:-1])
        out[0], out[-1] = 0.5 * w[0], 0.5 * w[-1]
        return out

    @property
    def x_faces(self) -> np.ndarray:
        """x of u points (x-faces) [m], shape (nx,)."""
        return np.arange(self.nx) * self.dx

    @property
    def x_centres(self) -> np.ndarray:
        """x of cell centres [m], shape (nx,)."""
        return (np.arange(self.nx) + 0.5) * self.dx

    @property
    def y_faces(self) -> np.ndarray:
        """y of v points (y-faces) [m], shape (ny,)."""
        return self.y_edge_array[:-1]

    @property
    def y_centres(self) -> np.ndarray:
        """y of cell centres [m], shape (ny,)."""
        e = self.y_edge_array
        return 0.5 * (e[1:] + e[:-1])

    @property
    def z_faces(self) -> np.ndarray:
        """z of w points (z-faces, walls included) [m], shape (nz + 1,)."""
        return self.z_edge_array

    @property
    def z_centres(self) -> np.ndarray:
        """z of cell centres [m], shape (nz,)."""
        e = self.z_edge_array
        return 0.5 * (e[1:] + e[:-1])

    def metrics(self, dtype: type = np.float64) -> GridMetrics:
        """The 1-D metric arrays the kernels need, in the field precision."""
        return GridMetrics.of(self, dtype)


@dataclass(frozen=True, eq=False)
class GridMetrics:
    """Inverse spacings and interpolation weights of a grid, as arrays for the kernels.

    Attributes (all in the field precision):
        idx: 1 / dx [1/m] (scalar of the field type).
        idyc, idzc: 1 / (cell width) (ny,), (nz,).
        idyv: 1 / (distance of the centres around each v face) (ny,).
        idzw: 1 / (distance of the centres around each w face) (nz + 1,).
        wym, wyp: weights of the cells below / above a v face in a face-area average,
            dy_{j-1} / (2 dyv_j) and dy_j / (2 dyv_j) (0.5 each on a uniform grid), (ny,).
        wzm, wzp: the same around w faces (nz + 1,); unused at the walls.
    """

    idx: float
    idyc: np.ndarray
    idzc: np.ndarray
    idyv: np.ndarray
    idzw: np.ndarray
    wym: np.ndarray
    wyp: np.ndarray
    wzm: np.ndarray
    wzp: np.ndarray

    @classmethod
    def of(cls, grid: Grid, dtype: type = np.float64) -> GridMetrics:
        dt = np.dtype(dtype)
        dyc, dzc = grid.dy_cells, grid.dz_cells
        dyv, dzw = grid.dy_v, grid.dz_w
        wym = np.roll(dyc, 1) / (2.0 * dyv)
        wyp = dyc / (2.0 * dyv)
        wzm = np.full(grid.nz + 1, 0.5)
        wzp = np.full(grid.nz + 1, 0.5)
        wzm[1:-1] = dzc[:-1] / (2.0 * dzw[1:-1])
        wzp[1:-1] = dzc[1:] / (2.0 * dzw[1:-1])
        return cls(
            idx=dt.type(1.0 / grid.dx),
            idyc=(1.0 / dyc).astype(dt), idzc=(1.0 / dzc).astype(dt),
            idyv=(1.0 / dyv).astype(dt), idzw=(1.0 / dzw).astype(dt),
            wym=wym.astype(dt), wyp=wyp.astype(dt), wzm=wzm.astype(dt), wzp=wzp.astype(dt),
        )  # fmt: skip


#: Default margin of the core around the rotors [m]: half a DTU 10 MW diameter (89.15 m) on
#: every side of the rotor-swept tube, for the helix's wake meander (a few tenths of D at 5 D,
#: Case I in docs/flow.md) and the wake's spreading.
DEFAULT_CORE_MARGIN = 0.5 * turbine_scalar("rotor_diameter")


@dataclass(frozen=True)
class WakeGridSpec:
    """A stretched grid that resolves the rotors and their wakes: what ``grid`` of a flow
    config holds when it has the key ``cell``.

    The core (uniform ``cell`` in x, y, z) is the rotor-swept tube of every turbine plus
    ``margin`` in y and z, from the ground up; x is uniform everywhere (FFT direction), so
    the tube runs the whole domain length, from upstream of the first rotor to the fringe.

    Attributes:
        cell: cell size in the core and in x [m].
        lx, ly, lz: domain size [m] (lx is rounded to an FFT-friendly number of cells).
        margin: core margin beyond the rotor radius [m].
        stretch_ratio: growth of the outer cells per cell [-], at most MAX_STRETCH_RATIO.
        max_cell: largest outer cell [m].
    """

    cell: float
    lx: float = 3200.0
    ly: float = 1200.0
    lz: float = 800.0
    margin: float = DEFAULT_CORE_MARGIN
    stretch_ratio: float = DEFAULT_STRETCH_RATIO
    max_cell: float = 20.0

    @classmethod
    def from_dict(cls, data: dict) -> WakeGridSpec:
        """From a dict with ``cell`` and optional other attributes (unknown keys refused)."""
        spec = from_dict(cls, data, "grid", qualifier=" of a stretched grid",
                         hint=f" (or {', '.join(UNIFORM_GRID_KEYS)} for a uniform grid)")
        for key in ("cell", "lx", "ly", "lz", "max_cell"):
            value = getattr(spec, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"grid.{key} must be a positive length in m, got {value!r}")
        if not (math.isfinite(spec.margin) and spec.margin >= 0.0):
            raise ValueError(f"grid.margin must be >= 0 m, got {spec.margin!r}")
        if not 1.0 < spec.stretch_ratio <= MAX_STRETCH_RATIO:
            raise ValueError(
                f"grid.stretch_ratio must be in (1, {MAX_STRETCH_RATIO}], got "
                f"{spec.stretch_ratio!r}"
            )
        if spec.max_cell < spec.cell:
            raise ValueError(
                f"grid.max_cell = {spec.max_cell} m must be >= grid.cell = {spec.cell} m"
            )
        return spec

    def build(self, rotors: list[tuple[float, float, float]]) -> Grid:
        """The grid for rotors given as (hub y, hub z, radius) [m] (at least one)."""
        if not rotors:
            raise ValueError("a stretched grid (grid.cell) needs at least one turbine")
        lo = min(y - r for y, _, r in rotors) - self.margin
        hi = max(y + r for y, _, r in rotors) + self.margin
        top = max(z + r for _, z, r in rotors) + self.margin
        if lo < 0.0 or hi > self.ly:
            raise ValueError(
                f"the rotors plus grid.margin = {self.margin} m span y = [{lo:.1f}, {hi:.1f}] m, "
                f"outside the domain width [0, {self.ly}] m (move the turbines, lower the "
                "margin or widen grid.ly)"
            )
        if top >= self.lz:
            raise ValueError(
                f"the rotors plus grid.margin reach z = {top:.1f} m, above the domain height "
                f"grid.lz = {self.lz} m"
            )
        return Grid.stretched(
            lx=self.lx, ly=self.ly, lz=self.lz, cell=self.cell, core_y=(lo, hi), core_top=top,
            stretch_ratio=self.stretch_ratio, max_cell=self.max_cell,
        )  # fmt: skip
