"""Call ROSCO's compiled controller (``libdiscon.so``) through its Bladed-style interface.

``DISCON(avrSWAP, aviFAIL, accINFILE, avcOUTNAME, avcMSG)`` (ROSCO ``DISCON.F90``): avrSWAP is a
float32 array exchanged every call, aviFAIL an int (< 0: error, the message in avcMSG).
1-based avrSWAP indices used here (ROSCO ``ReadSetParameters.f90`` ``ReadAvrSWAP`` and
``Controllers.f90``, v2.10; Bladed User's Guide appendix A):

====  ===========================================  =====
in    meaning                                      unit
====  ===========================================  =====
1     status: 0 first call, 1 running, -1 last
2     time                                         s
3     communication interval                       s
4     blade-1 pitch (33, 34: blades 2, 3)          rad
10    pitch actuator type: 0 = position
14    shaft power                                  W
15    electrical power                             W
20    generator speed                              rad/s
21    rotor speed                                  rad/s
23    measured generator torque                    N m
27    hub wind speed                               m/s
28    pitch control: 0 collective, 1 individual
30    blade 1..3 out-of-plane root moments (30-32)  N m
49    max. length of avcMSG (characters)
50    length of accINFILE incl. the NUL
51    length of avcOUTNAME incl. the NUL
60    blade-1 azimuth                              rad
61    number of blades
129   size of avrSWAP
====  ===========================================  =====

Out: 42, 43, 44 pitch demands of blades 1..3 (rad; 45 = blade 1), 47 generator torque
demand (N m, HSS).

ROSCO keeps its whole state in Fortran ``SAVE`` variables of the library, so one loaded
library is one controller: it even refuses a second first call ("This ROSCO dynamic library
has already been loaded"). :class:`DisconLibrary` therefore loads a private copy of the file
per instance (its own path, so ``dlopen`` maps it anew). The run-time libraries it needs
(gfortran, quadmath, mvec of the wheel's ``rosco.libs``) are loaded once, by path, before it:
they hold no controller state.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SWAP_SIZE = 2000  # ROSCO's extended interface reads up to index 1018
MESSAGE_SIZE = 1024
#: 1-based avrSWAP indices (module docstring)
STATUS, TIME, DT, PITCH_1, ACTUATOR_TYPE, SHAFT_POWER, ELECTRICAL_POWER = 1, 2, 3, 4, 10, 14, 15
GENERATOR_SPEED, ROTOR_SPEED, GENERATOR_TORQUE, WIND_SPEED, PITCH_CONTROL = 20, 21, 23, 27, 28
ROOT_MOMENT_1, PITCH_2, PITCH_3, MESSAGE_LENGTH, INFILE_LENGTH, OUTNAME_LENGTH = (
    30, 33, 34, 49, 50, 51)
PITCH_COMMAND_1, GENERATOR_TORQUE_COMMAND, AZIMUTH, N_BLADES, SWAP_LENGTH = 42, 47, 60, 61, 129


class RoscoError(RuntimeError):
    """ROSCO reported a failure (aviFAIL < 0) or could not be loaded."""


@dataclass(frozen=True)
class Measurements:
    """What ROSCO gets each call (SI, rad): azimuth, rotor and generator speed, blade
    pitches, out-of-plane root moments, hub wind speed, last generator torque [N m, HSS],
    generator efficiency [-] for the electrical power."""

    azimuth: float
    rotor_speed: float
    generator_speed: float
    blade_pitch: tuple[float, float, float]
    root_moment_oop: tuple[float, float, float]
    wind_speed: float
    generator_torque: float
    generator_efficiency: float


@dataclass(frozen=True)
class Commands:
    """ROSCO's answer: pitch demands [rad] per blade and generator torque [N m, HSS]."""

    pitch: tuple[float, float, float]
    generator_torque: float


class DisconLibrary:
    """A private copy of ``libdiscon.so`` in a temporary folder of its own, loaded with ctypes.

    ``library``: the ``libdiscon.so`` to copy; ``dependencies``: shared libraries it needs
    that the loader would not find next to the copy (loaded first, once per process).
    """

    _loaded_dependencies: dict[str, ctypes.CDLL] = {}

    def __init__(self, library: Path, dependencies: tuple[Path, ...] = ()) -> None:
        library = Path(library)
        if not library.is_file():
            raise RoscoError(f"ROSCO library {library} not found")
        for dep in _dependency_order(dependencies):
            if str(dep) not in self._loaded_dependencies:
                self._loaded_dependencies[str(dep)] = ctypes.CDLL(str(dep),
                                                                  mode=ctypes.RTLD_GLOBAL)
        self.folder = Path(tempfile.mkdtemp(prefix="helix_rosco_"))
        self.path = self.folder / library.name
        shutil.copy2(library, self.path)
        try:
            self._cdll = ctypes.CDLL(str(self.path), mode=ctypes.RTLD_LOCAL)
        except OSError as exc:
            raise RoscoError(f"cannot load ROSCO library {library}: {exc}") from exc
        self.discon = self._cdll.DISCON
        self.discon.restype = None
        self.discon.argtypes = [ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_int),
                                ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p]

    def close(self) -> None:
        """Remove the private copy (the mapping stays until the process ends: unloading a
        Fortran library is not safe)."""
        shutil.rmtree(self.folder, ignore_errors=True)


def _dependency_order(paths: tuple[Path, ...]) -> list[Path]:
    """quadmath and mvec before gfortran (which needs quadmath), others after."""
    def rank(p: Path) -> int:
        name = p.name
        return 0 if "quadmath" in name or "mvec" in name else 1 if "gfortran" in name else 2
    return sorted((Path(p) for p in paths), key=lambda p: (rank(p), p.name))


class RoscoController:
    """One ROSCO controller: its library copy, its input file, its swap array.

    ``infile``: the DISCON.IN to read (its folder is where ROSCO looks for relative files);
    ``workdir``: folder of ROSCO's output root name (debug files, if LoggingLevel > 0).
    """

    def __init__(self, library: DisconLibrary, infile: Path, workdir: Path) -> None:
        self.library = library
        self.infile = Path(infile)
        self.swap = np.zeros(SWAP_SIZE, dtype=np.float32)
        self._infile_c = str(self.infile).encode() + b"\0"
        self._outname_c = str(Path(workdir) / "rosco").encode() + b"\0"
        self._message = ctypes.create_string_buffer(MESSAGE_SIZE)
        self._fail = ctypes.c_int(0)
        self.started = False
        self.finished = False

    def call(self, status: int, t: float, dt: float, m: Measurements) -> Commands:
        """One DISCON call with ``status`` (0 first, 1 running, -1 last) at time ``t`` [s]
        with communication interval ``dt`` [s]; raises :class:`RoscoError` naming the input
        file and ROSCO's message when ROSCO fails."""
        s = self.swap
        s[STATUS - 1] = status
        s[TIME - 1] = t
        s[DT - 1] = dt
        s[PITCH_1 - 1], s[PITCH_2 - 1], s[PITCH_3 - 1] = m.blade_pitch
        s[ACTUATOR_TYPE - 1] = 0.0  # position demand
        power = m.generator_torque * m.generator_speed
        s[SHAFT_POWER - 1] = power
        s[ELECTRICAL_POWER - 1] = m.generator_efficiency * power
        s[GENERATOR_SPEED - 1] = m.generator_speed
        s[ROTOR_SPEED - 1] = m.rotor_speed
        s[GENERATOR_TORQUE - 1] = m.generator_torque
        s[WIND_SPEED - 1] = m.wind_speed
        s[PITCH_CONTROL - 1] = 1.0  # individual pitch (ROSCO refuses AWC otherwise)
        s[ROOT_MOMENT_1 - 1:ROOT_MOMENT_1 + 2] = m.root_moment_oop
        s[MESSAGE_LENGTH - 1] = MESSAGE_SIZE
        s[INFILE_LENGTH - 1] = len(self._infile_c)
        s[OUTNAME_LENGTH - 1] = len(self._outname_c)
        s[AZIMUTH - 1] = m.azimuth
        s[N_BLADES - 1] = 3
        s[SWAP_LENGTH - 1] = SWAP_SIZE
        self._fail.value = 0
        self.library.discon(s.ctypes.data_as(ctypes.POINTER(ctypes.c_float)),
                            ctypes.byref(self._fail), self._infile_c, self._outname_c,
                            self._message)
        if self._fail.value < 0:
            message = self._message.value.decode(errors="replace").strip()
            raise RoscoError(f"ROSCO failed on {self.infile} (status {status}, t = {t:g} s): "
                             f"{message}")
        if status == 0:
            self.started = True
        if status == -1:
            self.finished = True
        return Commands(tuple(float(v) for v in s[PITCH_COMMAND_1 - 1:PITCH_COMMAND_1 + 2]),
                        float(s[GENERATOR_TORQUE_COMMAND - 1]))
