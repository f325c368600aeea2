"""Persistent, per-user numba kernel cache for the package copy inside an FMU.

A flow FMU carries ``helix_cosim`` in its ``resources/`` folder, and every master extracts the
FMU into a new temporary folder. numba's default cache lives next to the source
(``__pycache__``), i.e. in that temporary folder, and even with ``NUMBA_CACHE_DIR`` set numba
keys its cache sub-folder by the *absolute folder of the source file* (a SHA-1 of the path), so
each extraction compiled every LES kernel again (about 18 s per FMU load, issue 10).

:func:`install` (called by ``fmi/flow_base.py`` before the flow kernels are imported) puts a
cache locator in front of numba's own ones, for the package copy of an FMU only. It stores the
kernels under::

    $HELIX_COSIM_CACHE/numba/<package version>-<source hash>/<sub-package>/
    (default ~/.cache/helix-cosim, or $XDG_CACHE_HOME/helix-cosim)

The folder does not depend on where the FMU was extracted; the source hash (SHA-256 over every
``.py`` file of the package) changes with any code change, so a rebuilt FMU never loads
kernels of other code (numba checks each file's content hash as well). Sharing is safe: numba
writes each index and data file to a temporary name and renames it (atomic on POSIX), so
concurrent processes at worst compile the same kernel twice. A cache folder that cannot be
created or written leaves numba's default behaviour.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import helix_cosim
from helix_cosim import contracts

#: environment variable for the root folder of helix-cosim's caches (a contract)
CACHE_ENV = contracts.CACHE_ENV
PACKAGE_DIR = Path(helix_cosim.__file__).resolve().parent

_installed: list[type] = []


def cache_root() -> Path:
    """Root of helix-cosim's per-user caches ($HELIX_COSIM_CACHE, else the XDG cache)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "helix-cosim"


def source_hash(package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-256 (first 16 hex digits) over the relative path and content of every ``.py`` file
    of the package, in sorted order."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        digest.update(path.relative_to(package_dir).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()[:16]


def kernel_cache_dir(package_dir: Path = PACKAGE_DIR) -> Path:
    """The numba cache folder of this package version and source."""
    return cache_root() / "numba" / f"{helix_cosim.__version__}-{source_hash(package_dir)}"


def running_from_fmu(package_dir: Path = PACKAGE_DIR) -> bool:
    """True when the package is the copy inside an extracted FMU
    (``<fmu>/resources/helix_cosim`` next to ``<fmu>/modelDescription.xml``)."""
    resources = package_dir.parent
    return resources.name == "resources" and (resources.parent / "modelDescription.xml").is_file()


def _locator_class(root: Path, package_dir: Path) -> type:
    """A numba cache locator that maps a source file of ``package_dir`` to
    ``root/<its sub-package path>`` (independent of the extraction folder)."""
    from numba.core.caching import _CacheLocator, _SourceFileBackedLocatorMixin

    class HelixKernelCacheLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
        """Kernels of the FMU's package copy in the persistent per-user folder."""

        def __init__(self, py_func: object, py_file: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno  # type: ignore[attr-defined]
            rel = Path(py_file).resolve().parent.relative_to(package_dir)
            self._cache_path = str(root.joinpath(*rel.parts) if rel.parts else root)

        def get_cache_path(self) -> str:
            return self._cache_path

        @classmethod
        def from_function(cls, py_func: object, py_file: str) -> object | None:
            try:
                Path(py_file).resolve().relative_to(package_dir)
            except ValueError:
                return None  # not our package: numba's own locators decide
            return super().from_function(py_func, py_file)

    return HelixKernelCacheLocator


def install(package_dir: Path = PACKAGE_DIR, *, force: bool = False) -> Path | None:
    """Put the persistent kernel cache in front of numba's locators when the package runs from
    an FMU (or always with ``force``). Returns the cache folder, or None when not installed.
    Must run before the modules with ``cache=True`` kernels are imported."""
    if _installed:
        return Path(_installed[0].root)
    if not (force or running_from_fmu(package_dir)):
        return None
    try:
        root = kernel_cache_dir(package_dir)
        root.mkdir(parents=True, exist_ok=True)
        from numba.core import caching

        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # numba < 0.62
        locator = _locator_class(root, package_dir)
    except (OSError, ImportError, AttributeError):
        return None  # numba's default cache: slower start-up, same results
    locator.root = str(root)
    impl._locator_classes.insert(0, locator)
    _installed.append(locator)
    return root


# Importing this module installs the cache (flow_base.py imports it before the flow kernels).
install()
