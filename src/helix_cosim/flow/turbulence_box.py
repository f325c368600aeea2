"""Synthetic Mann turbulence boxes (hipersim) with an on-disk cache.

The box is generated once per set of defining parameters and stored as ``.npy`` (float32,
shape (3, nx_box, ny, nz), u/v/w fluctuations normalised to unit u standard deviation) plus
a ``.json`` with the parameters. The cache key is a hash of every parameter that defines the
field (generator and its version, Mann L, Gamma, sizes, spacings, seed, doubling), so a
changed parameter never reuses a stale box. Cache folder: ``cache_dir`` argument, else the
environment variable HELIX_COSIM_CACHE, else ``~/.cache/helix-cosim``.

Mann (1994, J. Fluid Mech. 273; 1998, Prob. Eng. Mech. 13) spectral tensor of sheared,
rapidly distorted turbulence, as implemented by DTU's hipersim package (PyPI ``hipersim``).
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

#: Default Mann length scale [m]. Larger than the IEC value (33.6 m at hub heights > 60 m)
#: on purpose: on a 20 m grid the IEC spectrum puts 30-40 % of the u variance at wavelengths
#: the LES cannot carry (docs/flow.md "Inflow"; IEC 61400-1 ed. 3 Annex B for L = 33.6 m),
#: L = 150 m keeps about 90 % resolved.
DEFAULT_MANN_LENGTH = 150.0
#: Default Mann anisotropy (shear distortion) parameter [-], IEC 61400-1 value.
DEFAULT_MANN_GAMMA = 3.9
#: Default box length in cells (x); 1024 x 20 m = 20.5 km, i.e. ~38 min at 9 m/s before the
#: frozen field repeats.
DEFAULT_BOX_CELLS = 1024


@dataclass(frozen=True)
class MannBoxSpec:
    """Everything that defines a Mann box (the cache key).

    Attributes:
        nx, ny, nz: box points [-] (ny, nz equal the LES grid so no interpolation is needed).
        dx, dy, dz: spacings [m].
        length_scale: Mann L [m].
        gamma: Mann Gamma [-].
        seed: random seed [-].
    """

    nx: int
    ny: int
    nz: int
    dx: float
    dy: float
    dz: float
    length_scale: float = DEFAULT_MANN_LENGTH
    gamma: float = DEFAULT_MANN_GAMMA
    seed: int = 1

    def __post_init__(self) -> None:
        for key in ("nx", "ny", "nz"):
            if int(getattr(self, key)) < 4:
                raise ValueError(f"mann box {key} must be >= 4, got {getattr(self, key)}")
        for key in ("dx", "dy", "dz", "length_scale"):
            if not float(getattr(self, key)) > 0.0:
                raise ValueError(f"mann box {key} must be > 0, got {getattr(self, key)}")
        if self.gamma < 0.0:
            raise ValueError(f"mann box gamma must be >= 0, got {self.gamma}")

    def key(self) -> str:
        """Hex digest of the parameters, the generator and its version."""
        import hipersim.version

        payload = {
            **asdict(self),
            "generator": "hipersim.MannTurbulenceField.generate",
            "hipersim_version": getattr(hipersim.version, "__version__", "unknown"),
            "double_xyz": [False, False, True],
            "normalisation": "unit u std",
            "format": 1,
        }
        text = json.dumps(payload, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]


def default_cache_dir() -> Path:
    """HELIX_COSIM_CACHE if set, else ~/.cache/helix-cosim."""
    env = os.environ.get("HELIX_COSIM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "helix-cosim"


def generate_mann_box(spec: MannBoxSpec) -> np.ndarray:
    """Generate the box (3, nx, ny, nz) float32, normalised to unit u standard deviation.

    Periodic in x and y (no doubling: the LES is periodic in y and the frozen field is
    recycled in x); doubled in z, so the ground and lid are not periodic images.
    """
    try:
        from hipersim import MannTurbulenceField
    except ImportError as exc:  # pragma: no cover - dependency missing
        raise ImportError(
            "turbulent inflow needs the 'hipersim' package (pip install hipersim)"
        ) from exc
    field = MannTurbulenceField.generate(
        alphaepsilon=1.0,
        L=spec.length_scale,
        Gamma=spec.gamma,
        Nxyz=(spec.nx, spec.ny, spec.nz),
        dxyz=(spec.dx, spec.dy, spec.dz),
        seed=int(spec.seed),
        double_xyz=(False, False, True),
        n_cpu=1,
    )
    uvw = np.asarray(field.uvw, dtype=np.float64)
    uvw -= uvw.mean(axis=(1, 2, 3), keepdims=True)
    uvw /= uvw[0].std()
    return uvw.astype(np.float32)


def box_checksum(box: np.ndarray) -> str:
    """SHA-256 of the box's float32 bytes (hex)."""
    return hashlib.sha256(np.ascontiguousarray(box, dtype=np.float32).tobytes()).hexdigest()


def _cached_box(path: Path, spec: MannBoxSpec) -> tuple[np.ndarray | None, str]:
    """The cached box if it is whole and the one its metadata describes, else (None, why)."""
    meta_path = path.with_suffix(".json")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError):
        return None, f"its metadata {meta_path.name} is missing or unreadable"
    try:
        box = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        return None, f"it cannot be read ({type(exc).__name__}: {exc})"
    if box.shape != (3, spec.nx, spec.ny, spec.nz) or box.dtype != np.float32:
        want = (3, spec.nx, spec.ny, spec.nz)
        return None, f"it has shape {box.shape} {box.dtype}, expected {want} float32"
    if "sha256" not in meta:
        return None, "its metadata has no checksum (written by an older version)"
    if meta.get("key") != spec.key() or meta["sha256"] != box_checksum(box):
        return None, "its checksum does not match its metadata (damaged or replaced)"
    return box, ""


def load_or_generate(
    spec: MannBoxSpec, cache_dir: str | Path | None = None
) -> tuple[np.ndarray, Path]:
    """The box for ``spec`` from the cache, generating and storing it on a miss.

    A cached box is used only when its shape, its key (every generation parameter) and the
    SHA-256 of its bytes match the metadata written with it; a damaged or replaced box (a
    truncated file, a box of zeros) is regenerated with a warning that names the file.

    Returns:
        (box, path of the cached .npy file).
    """
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"mann_{spec.key()}.npy"
    if path.exists():
        box, why = _cached_box(path, spec)
        if box is not None:
            return box, path
        warnings.warn(f"turbulence box cache {path}: {why}; regenerating it", stacklevel=2)
    box = generate_mann_box(spec)
    meta = {**asdict(spec), "key": spec.key(), "shape": list(box.shape),
            "sha256": box_checksum(box)}  # fmt: skip
    tmp_meta = path.with_suffix(f".tmp{os.getpid()}.json")
    tmp_meta.write_text(json.dumps(meta, indent=2))
    os.replace(tmp_meta, path.with_suffix(".json"))
    tmp = path.with_suffix(f".tmp{os.getpid()}.npy")
    np.save(tmp, box)
    os.replace(tmp, path)  # atomic: a concurrent reader never sees a half-written file
    return box, path
