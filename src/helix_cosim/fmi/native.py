"""Work-arounds for pythonfmu 0.7's native wrapper (``libpythonfmu-export``) that must run in
Python.

**Use after free at process exit.** The wrapper keeps its interpreter helper in a static
``std::shared_ptr<PyState>``. At ``exit()`` the C++ static destructors run first and free the
``PyState`` block; then the library's ``__attribute__((destructor))`` runs
``finalizePythonInterpreter()``, which assigns ``nullptr`` to the destroyed ``shared_ptr`` and
so decrements a reference count inside the freed 128-byte block. When that block sits in
glibc's unsorted bin, the decrement corrupts its ``bk`` pointer and the next allocation aborts
with ``free(): corrupted unsorted chunks`` (exit 134) -- after the run printed "completed".
valgrind shows it on every run ("Invalid read of size 4 ... finalizePythonInterpreter ...
block of size 128 free'd ... by exit"); it aborts only when the heap is in that state (about
1 run in 170). It happens whenever the library is still loaded at exit, i.e. with every master
that frees its instances but does not ``dlclose`` the FMU's library (ours; fmpy's
``simulate_fmu`` unloads it and is not affected).

:func:`guard_library_exit` (called when an instance is created) takes its own handle on the
FMU's already loaded library and, at interpreter exit (before any C++ static destructor),
calls ``finalizePythonInterpreter()`` itself: the ``shared_ptr`` is then empty when the
destructors run, and the late call at unload finds nothing to release. The handle also keeps
the library loaded until exit, so a master's ``dlclose`` cannot unload it under a later call.
Done only when the host is a Python program (``sys.orig_argv`` set): when pythonfmu started
the interpreter itself (a C/C++ master), Python's exit hooks run from inside that very
``PyState`` destructor and must not touch it.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import sys
from pathlib import Path

_LIBRARIES: dict[str, ctypes.CDLL] = {}


def fmu_library_path(resources: str | os.PathLike[str], model_identifier: str) -> Path:
    """The FMU's shared library for this platform (Linux: ``binaries/linux64/<id>.so``)."""
    return Path(resources).parent / "binaries" / "linux64" / f"{model_identifier}.so"


def python_is_host() -> bool:
    """True when this interpreter was started as a program (not by pythonfmu's wrapper)."""
    return bool(getattr(sys, "orig_argv", None))


def guard_library_exit(resources: str | None, model_identifier: str) -> bool:
    """Register the exit-time release of the FMU's wrapper state (see the module docstring).
    Returns True when the library is guarded (now or before)."""
    if not resources or not sys.platform.startswith("linux") or not python_is_host():
        return False
    path = str(fmu_library_path(resources, model_identifier))
    if path in _LIBRARIES:
        return True
    try:  # RTLD_NOLOAD: only a library the master has already loaded, never a second copy
        lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        release = lib.finalizePythonInterpreter
    except (OSError, AttributeError):
        return False
    release.argtypes = []
    release.restype = None
    if not _LIBRARIES:
        atexit.register(release_wrapper_states)
    _LIBRARIES[path] = lib
    return True


def release_wrapper_states() -> None:
    """Release every guarded library's ``PyState`` now (idempotent; the wrapper re-creates it
    if an FMU is instantiated afterwards)."""
    for lib in _LIBRARIES.values():
        lib.finalizePythonInterpreter()
