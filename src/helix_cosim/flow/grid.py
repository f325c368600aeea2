"""Uniform staggered (MAC) grid of the compact LES.

Layout (Harlow & Welch 1965 marker-and-cell arrangement):

* pressure and scalars at cell centres ``((i+1/2) dx, (j+1/2) dy, (k+1/2) dz)``,
  arrays of shape ``(nx, ny, nz)``;
* ``u`` on x-faces ``(i dx, (j+1/2) dy, (k+1/2) dz)``, shape ``(nx, ny, nz)``;
* ``v`` on y-faces ``((i+1/2) dx, j dy, (k+1/2) dz)``, shape ``(nx, ny, nz)``;
* ``w`` on z-faces ``((i+1/2) dx, (j+1/2) dy, k dz)``, shape ``(nx, ny, nz + 1)``;
  ``w[..., 0]`` (ground) and ``w[..., nz]`` (top lid) are walls and stay zero.

x and y are periodic (the fringe region turns x into an inflow/outflow direction), z is
bounded by the ground (z = 0) and a rigid, free-slip lid (z = nz dz).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Largest prime factor allowed for the periodic sizes nx, ny so that the FFTs stay fast.
_MAX_FFT_PRIME = 7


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


@dataclass(frozen=True)
class Grid:
    """Uniform staggered grid.

    Defaults: 20 m cells (D/8.9 for D = 178.3 m) on 160 x 60 x 40 cells, i.e. a domain of
    3200 m x 1200 m x 800 m = 17.9 D x 6.7 D x 4.5 D, the size DESIGN.md recommends.

    Attributes:
        nx, ny, nz: number of cells [-]; nx and ny must be FFT friendly (factors 2, 3, 5, 7).
        dx, dy, dz: cell sizes [m].
    """

    nx: int = 160
    ny: int = 60
    nz: int = 40
    dx: float = 20.0
    dy: float = 20.0
    dz: float = 20.0

    def __post_init__(self) -> None:
        for name in ("nx", "ny", "nz"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
                raise ValueError(f"grid.{name} must be an integer, got {value!r}")
        for name in ("nx", "ny"):
            value = getattr(self, name)
            if not is_fft_friendly(int(value)):
                raise ValueError(
                    f"grid.{name} = {value} must be >= 2 with prime factors 2, 3, 5, 7 only "
                    "(periodic FFT direction)"
                )
        if self.nz < 3:
            raise ValueError(f"grid.nz must be >= 3, got {self.nz}")
        for name in ("dx", "dy", "dz"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"grid.{name} must be a positive cell size in m, got {value!r}")

    @classmethod
    def from_dict(cls, data: dict) -> Grid:
        """Build from a dict with keys among nx, ny, nz, dx, dy, dz (unknown keys: ValueError)."""
        allowed = ("nx", "ny", "nz", "dx", "dy", "dz")
        for key in data:
            if key not in allowed:
                raise ValueError(f"unknown grid key {key!r}; allowed keys: {', '.join(allowed)}")
        return cls(**data)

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
    def lx(self) -> float:
        """Domain length in x [m]."""
        return self.nx * self.dx

    @property
    def ly(self) -> float:
        """Domain width in y [m]."""
        return self.ny * self.dy

    @property
    def lz(self) -> float:
        """Domain height [m]."""
        return self.nz * self.dz

    @property
    def cell_volume(self) -> float:
        """Cell volume [m^3]."""
        return self.dx * self.dy * self.dz

    @property
    def filter_width(self) -> float:
        """LES filter width Delta = (dx dy dz)^(1/3) [m]."""
        return float(self.cell_volume ** (1.0 / 3.0))

    # ----------------------------------------------------------- coordinates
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
        return np.arange(self.ny) * self.dy

    @property
    def y_centres(self) -> np.ndarray:
        """y of cell centres [m], shape (ny,)."""
        return (np.arange(self.ny) + 0.5) * self.dy

    @property
    def z_faces(self) -> np.ndarray:
        """z of w points (z-faces, walls included) [m], shape (nz + 1,)."""
        return np.arange(self.nz + 1) * self.dz

    @property
    def z_centres(self) -> np.ndarray:
        """z of cell centres [m], shape (nz,)."""
        return (np.arange(self.nz) + 0.5) * self.dz
