"""Controller FMU, strategy `rosco`: NREL ROSCO's compiled controller behind our contract.

Each step fills ROSCO's avrSWAP from the contract inputs and returns its pitch and torque
demands (``helix_cosim.rosco.discon``). The FMU's resources hold, from the build
(``helix_cosim.fmi.build.rosco_resources``): ``rosco_controller/DISCON.IN`` and its Cp surface
(written by ROSCO's toolbox from our turbine data, ``helix_cosim.rosco.tuning``),
``rosco_controller/lib/libdiscon.so`` and its run-time libraries (copied from the ``rosco``
wheel), and ``rosco_controller/provenance.json`` (ROSCO version). At initialisation the
instance writes its own DISCON.IN (the build's, with the AWC entries of ``mode``,
``helix_cosim.rosco.awc``; closed-loop modes 3 / 4 with PR gains from the build's moment
sensitivity, ``helix_cosim.rosco.awc_gains``) and loads its own copy of the library into a
temporary folder: ROSCO's state is global per loaded library. See docs/control.md, "ROSCO
controller FMU".
"""

from helix_cosim.fmi.requirements import require

# first: a missing package is named before the imports below would fail unnamed
require("controller", "HelixControllerRosco")

import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, ClassVar  # noqa: E402

from helix_cosim import contracts  # noqa: E402
from helix_cosim.control.helix_closed_loop import (  # noqa: E402
    DEFAULT_MOMENT_AMPLITUDE,
    DEFAULT_MOMENT_PHASE,
)
from helix_cosim.control.mbc import mbc_forward  # noqa: E402
from helix_cosim.control.strategies import (  # noqa: E402
    DEFAULT_REFERENCE_WIND_SPEED,
    DEFAULT_ROTOR_DIAMETER,
    DEFAULT_STROUHAL,
    excitation_frequency,
)
from helix_cosim.fmi.base import VariableSpec  # noqa: E402
from helix_cosim.fmi.controller_base import ContractControllerFmu  # noqa: E402
from helix_cosim.rosco.awc import (  # noqa: E402
    CLOSED_LOOP_MODES,
    awc_entries,
    closed_loop_entries,
    mode_name,
)
from helix_cosim.rosco.awc_gains import pr_gains, scaled_sensitivity  # noqa: E402
from helix_cosim.rosco.discon import (  # noqa: E402
    DisconLibrary,
    Measurements,
    RoscoController,
    RoscoError,
)
from helix_cosim.rosco.infile import replace_entries  # noqa: E402

#: folder of the ROSCO files inside the FMU's resources
RESOURCE_FOLDER = "rosco_controller"
#: closed-loop AWC: normalised proportional gain [-] and envelope time constant [s]
#: (helix_cosim.rosco.awc_gains); kp_n 0.2 as in the trial (docs/control.md), T = 20 s
DEFAULT_AWC_KP = 0.2
DEFAULT_AWC_TIME_CONSTANT = 20.0

ROSCO_PARAMETERS: tuple[VariableSpec, ...] = (
    # an Integer, not an Enumeration: FMI 2.0 enumerations of our build count from 0 and the
    # modes start at -1; any other whole number is refused at initialisation, naming these
    VariableSpec("mode", "parameter", "", "0 = baseline (greedy region 2, PI above rated), "
                 "1 = helix CCW, 2 = helix CW (open loop, ROSCO AWC_Mode 1), 3 = helix CCW, "
                 "4 = helix CW (closed loop on the tilt/yaw moments, ROSCO AWC_Mode 4 PR), "
                 "-1 = AWC entries as in the DISCON.IN", 0, kind="integer"),
    VariableSpec("amplitude", "parameter", "rad", "helix blade pitch amplitude (AWC_amp)",
                 math.radians(2.5)),
    VariableSpec("strouhal", "parameter", "1", "Strouhal number St = f_e D / U",
                 DEFAULT_STROUHAL),
    VariableSpec("reference_wind_speed", "parameter", "m/s", "wind speed U in f_e = St U / D",
                 DEFAULT_REFERENCE_WIND_SPEED),
    VariableSpec("rotor_diameter", "parameter", "m", "rotor diameter D in f_e = St U / D",
                 DEFAULT_ROTOR_DIAMETER),
    VariableSpec("excitation_phase", "parameter", "rad", "helix phase c (AWC_clockangle): "
                 "-pi/2 (CCW) or pi/2 (CW) gives our helix strategies' phase", 0.0),
    VariableSpec("moment_amplitude", "parameter", "N.m", "modes 3 / 4: reference amplitude "
                 "of the MBC tilt/yaw root moments (AWC_amp)", DEFAULT_MOMENT_AMPLITUDE),
    VariableSpec("moment_phase", "parameter", "rad", "modes 3 / 4: reference phase, tilt = "
                 "A sin(w_e t + phase), yaw 90 deg ahead (CCW) or behind (CW)",
                 DEFAULT_MOMENT_PHASE),
    VariableSpec("awc_kp", "parameter", "1", "modes 3 / 4: PR proportional gain x |dM/dtheta|",
                 DEFAULT_AWC_KP),
    VariableSpec("awc_time_constant", "parameter", "s", "modes 3 / 4: envelope time constant "
                 "T of the PR loop, Kr = 2 (1 + awc_kp) / (T |dM/dtheta|)",
                 DEFAULT_AWC_TIME_CONSTANT),
    VariableSpec("generator_efficiency", "parameter", "1",
                 "efficiency of the electrical power signal sent to ROSCO (avrSWAP 15)", 0.94),
    VariableSpec("discon_file", "parameter", "", "DISCON.IN to use instead of the FMU's "
                 "(empty: the one generated at build time)", "", kind="string"),
)

ROSCO_OUTPUTS: tuple[VariableSpec, ...] = (
    VariableSpec("pitch_collective", "output", "rad", "collective of the pitch commands"),
    VariableSpec("pitch_tilt", "output", "rad", "MBC tilt of the pitch commands"),
    VariableSpec("pitch_yaw", "output", "rad", "MBC yaw of the pitch commands"),
)


class _RoscoInstance:
    """The ROSCO controller of one FMU instance, with the files it owns."""

    def __init__(self, controller: RoscoController, folder: Path) -> None:
        self.controller = controller
        self.folder = folder
        self.torque = 0.0

    def __deepcopy__(self, memo: dict[int, Any]) -> Any:
        raise RoscoError("HelixControllerRosco cannot save or restore its state: ROSCO keeps "
                         "it inside the compiled library")

    def close(self) -> None:
        self.controller.library.close()
        shutil.rmtree(self.folder, ignore_errors=True)


class HelixControllerRosco(ContractControllerFmu):
    """NREL ROSCO (libdiscon) as a helix-cosim controller: baseline, open- or closed-loop
    helix."""

    #: its entry of the strategy registry (helix_cosim.contracts.STRATEGIES)
    strategy: ClassVar[str] = "rosco"
    fmu_description = contracts.strategy_entry("rosco").description
    extra_parameters: ClassVar[tuple[VariableSpec, ...]] = ROSCO_PARAMETERS
    extra_outputs: ClassVar[tuple[VariableSpec, ...]] = ROSCO_OUTPUTS
    #: FMU state save/restore: ROSCO's state is in the library, not in Python
    can_save_state: ClassVar[bool] = False

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._resources = Path(kwargs.get("resources") or ".") / RESOURCE_FOLDER

    def _infile_text(self) -> tuple[Path, str]:
        given = str(self.value("discon_file"))
        path = Path(given) if given else self._resources / "DISCON.IN"
        if not path.is_file():
            raise RoscoError(f"HelixControllerRosco: DISCON.IN {path} not found")
        return path, path.read_text()

    def _initialize(self) -> None:
        self._close()
        mode = self.value("mode")
        try:
            mode_name(mode)
        except ValueError as exc:
            raise ValueError(f"HelixControllerRosco parameter {exc}") from exc
        frequency = excitation_frequency(self.value("strouhal"),
                                         self.value("reference_wind_speed"),
                                         self.value("rotor_diameter"))
        source, text = self._infile_text()
        if mode in CLOSED_LOOP_MODES:
            kp, kr = pr_gains(self._sensitivity(), self.value("awc_kp"),
                              self.value("awc_time_constant"))
            entries = closed_loop_entries(mode, self.value("moment_amplitude"),
                                          self.value("moment_phase"), frequency, kp, kr)
        else:
            entries = awc_entries(mode, self.value("amplitude"), frequency,
                                  self.value("excitation_phase"))
        folder = Path(tempfile.mkdtemp(prefix="helix_rosco_in_"))
        # the instance's file sits next to copies of the files it names (relative paths)
        for other in source.parent.iterdir():
            if other.is_file() and other.name != source.name and other.suffix != ".so":
                shutil.copy2(other, folder / other.name)
        infile = folder / "DISCON.IN"
        infile.write_text(replace_entries(text, entries, str(source)))
        lib = self._resources / "lib"
        library = DisconLibrary(lib / "libdiscon.so", tuple(sorted((lib / "deps").glob("*"))))
        controller = RoscoController(library, infile, folder)
        self._model = _RoscoInstance(controller, folder)
        self._source = source
        self._call(0, 0.0, 0.0)

    def _sensitivity(self) -> float:
        """dM/dtheta [N m/rad] at ``reference_wind_speed`` from the build's record."""
        record = provenance(self._resources.parent)["awc_moment_sensitivity"]
        return scaled_sensitivity(record["mean"], record["wind_speed"],
                                  self.value("reference_wind_speed"))

    def _step(self, t: float, h: float) -> None:
        # ROSCO's time is that of the measurements (t); its commands hold over [t, t + h)
        self._call(1, t, h)

    def _call(self, status: int, t: float, h: float) -> None:
        inst: _RoscoInstance = self._model
        m = self.measurements()
        dt = h if h > 0.0 else self.default_experiment_times[2]
        measured = Measurements(
            azimuth=m["azimuth"], rotor_speed=m["rotor_speed"],
            generator_speed=m["generator_speed"],
            blade_pitch=(m["blade_pitch_1"], m["blade_pitch_2"], m["blade_pitch_3"]),
            root_moment_oop=(m["root_moment_oop_1"], m["root_moment_oop_2"],
                             m["root_moment_oop_3"]),
            wind_speed=m["wind_speed"], generator_torque=inst.torque,
            generator_efficiency=self.value("generator_efficiency"))
        try:
            out = inst.controller.call(status, t, dt, measured)
        except RoscoError as exc:
            given = self.value("discon_file")
            raise RoscoError(f"{exc} (made from {given or self._source})") from exc
        inst.torque = out.generator_torque
        collective, tilt, yaw = mbc_forward(list(out.pitch), m["azimuth"])
        self.write_outputs({
            "pitch_command_1": out.pitch[0], "pitch_command_2": out.pitch[1],
            "pitch_command_3": out.pitch[2], "generator_torque_command": out.generator_torque,
            "pitch_collective": collective, "pitch_tilt": tilt, "pitch_yaw": yaw})

    def _terminate(self) -> None:
        inst = self._model
        if isinstance(inst, _RoscoInstance) and inst.controller.started:
            try:
                self._call(-1, self._time or 0.0, 0.0)
            finally:
                self._close()

    def _close(self) -> None:
        if isinstance(self._model, _RoscoInstance):
            self._model.close()
        self._model = None


def provenance(resources: Path) -> dict[str, Any]:
    """The build's record of the ROSCO files (version, inputs) in ``resources``."""
    return json.loads((Path(resources) / RESOURCE_FOLDER / "provenance.json").read_text())

