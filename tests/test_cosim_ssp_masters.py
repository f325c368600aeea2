"""Independent masters run the exported SSP with all its parameters and match our Jacobi master.

One short BEM helix_ccw run (H = 0.1 s, 30 s) of our master exports ``SystemStructure.ssd``
and the archive ``SystemStructure.ssp``. ECOS (ecospy, in this process), ECOS's command-line
tool (a non-Python host, with libpython preloaded) and libcosim run them; their fixed-step
algorithms exchange values after all units have stepped, which is our Jacobi master, so the
time series must agree up to round-off (1e-6 relative, as in tests/test_cosim_libcosim.py).
The step size and stop time each master uses are read from the SSD.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import bem_scenario
from fmpy import read_model_description

from helix_cosim.cosim.recorder import open_timeseries
from helix_cosim.cosim.runner import run_scenario
from helix_cosim.cosim.scenario import scenario_from_dict
from helix_cosim.cosim.ssp import (
    PARAMETER_SET,
    SSD_FILE,
    SSP_FILE,
    foreign_master_environment,
)

try:
    import ecospy
except (ImportError, OSError) as exc:  # OSError: libecosc.so without libtbb12
    pytest.skip(f"ecospy cannot be imported ({exc}); `make setup` installs it and libtbb12",
                allow_module_level=True)
libcosim = pytest.importorskip("libcosimpy.CosimExecution", reason="libcosimpy not installed")

H = 0.1
T_END = 30.0
SIGNALS = ("rotor_speed", "blade_pitch_1", "thrust", "generator_power")
TOLERANCE = 1e-6
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
#: parameters the scenario sets away from the FMUs' defaults: (component, name)
CHANGED = (("T1_turbine", "initial_rotor_speed_from_curve"), ("T1_controller", "amplitude"))
#: those of CHANGED that are FMI Integers (bound as ssv:Integer, read with get_integer)
INTEGER_CHANGED = {("T1_turbine", "initial_rotor_speed_from_curve")}


def _our_run(fmu_dir: Path, out: Path, name: str, stop_time: float, **turbine_keys) -> Path:
    """The results folder of our Jacobi run of the helix_ccw case (with its SSD and SSP)."""
    raw = bem_scenario(fmu_dir, "helix_ccw", stop_time=stop_time, base_step=H,
                       record_interval=H, algorithm="jacobi",
                       controller_parameters={"amplitude_deg": 4.0}, name=name, **turbine_keys)
    return run_scenario(scenario_from_dict(raw, source="test"), output_dir=out).folder


def _our_series(folder: Path) -> dict[str, np.ndarray]:
    """Our master's series of SIGNALS from t = H on (the masters below record after steps)."""
    ds = open_timeseries(folder)
    return {k: np.asarray(ds[f"T1_turbine.{k}"].values[1:]) for k in SIGNALS}


@pytest.fixture(scope="module")
def run_folder(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Our 30-s run, every unit at the base step."""
    return _our_run(fmu_dir, tmp_path_factory.mktemp("ours"), "ssp_masters", T_END)


@pytest.fixture(scope="module")
def ours(run_folder: Path) -> dict[str, np.ndarray]:
    """The series of :func:`run_folder`."""
    return _our_series(run_folder)


@pytest.fixture
def moved_archive(run_folder: Path, tmp_path: Path) -> Path:
    """The SSP archive copied into another folder, nothing else with it."""
    target = tmp_path / "elsewhere" / SSP_FILE
    target.parent.mkdir()
    shutil.copyfile(run_folder / SSP_FILE, target)
    return target


@pytest.fixture
def ecos_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """ECOS extracts FMUs and archives under TMPDIR and leaves the archive's copy there."""
    folder = tmp_path / "ecos_tmp"
    folder.mkdir()
    monkeypatch.setenv("TMPDIR", str(folder))
    return folder


def _ssd_root(path: Path) -> ET.Element:
    """The root element of an SSD file, or of the SSD inside an archive."""
    if path.suffix == ".ssp":
        with zipfile.ZipFile(path) as archive:
            return ET.fromstring(archive.read(SSD_FILE))
    return ET.parse(path / SSD_FILE if path.is_dir() else path).getroot()


def _experiment(path: Path) -> tuple[float, float]:
    """(step size, stop time) as the SSD names them."""
    root = _ssd_root(path)
    experiment = root.find("ssd:DefaultExperiment", NS)
    assert experiment is not None
    algorithm = experiment.find(
        "ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
        "/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert algorithm is not None
    return float(algorithm.get("baseStepSize", "nan")), float(experiment.get("stopTime", "nan"))


def _parameter_value(path: Path, component: str, name: str) -> float:
    """The value the SSD binds to ``component.name``."""
    root = _ssd_root(path)
    found = root.findall(f"ssd:System/ssd:Elements/ssd:Component[@name='{component}']"
                         f"//ssv:Parameter[@name='{name}']/"
                         f"ssv:{'Integer' if (component, name) in INTEGER_CHANGED else 'Real'}",
                         NS)
    assert len(found) == 1, (component, name)
    return float(found[0].get("value", "nan"))


def _fmu_default(run_folder: Path, component: str, name: str) -> float:
    """The start value of ``name`` in the FMU that ``component`` instantiates."""
    element = _ssd_root(run_folder).find(
        f"ssd:System/ssd:Elements/ssd:Component[@name='{component}']", NS)
    assert element is not None
    md = read_model_description(element.get("source", ""))
    return float(next(v.start for v in md.modelVariables if v.name == name))


def _assert_matches(ours: dict[str, np.ndarray], theirs: dict[str, np.ndarray],
                    printed_decimals: int | None = None) -> None:
    """Every signal within TOLERANCE relative to its largest magnitude; for values that went
    through text with ``printed_decimals`` decimals, each sample within the rounding of that
    print instead (half a unit of the last decimal)."""
    errors = {}
    for k in SIGNALS:
        assert theirs[k].shape == ours[k].shape, k
        diff = np.abs(ours[k] - theirs[k])
        errors[k] = float(np.max(diff) / (np.max(np.abs(ours[k])) + 1e-12))
        if printed_decimals is not None:
            bound = 0.5 * 10.0 ** -printed_decimals * (1 + 1e-6) + 1e-12 * np.abs(ours[k])
            assert np.all(diff <= bound), (k, float(np.max(diff)))
    print("relative max differences:", errors)
    if printed_decimals is None:
        assert all(e < TOLERANCE for e in errors.values()), errors


def _run_ecos(path: Path) -> tuple[dict[str, np.ndarray], dict[tuple[str, str], float]]:
    """ECOS on an SSD folder or archive, with our one parameter set: SIGNALS after each
    step and the values of CHANGED after initialisation."""
    step, stop = _experiment(path)
    out: dict[str, list[float]] = {k: [] for k in SIGNALS}
    with ecospy.EcosSimulation(ssp_path=str(path), step_size=step) as sim:
        assert sim.init(parameter_set=PARAMETER_SET)
        applied = {(c, n): (sim.get_integer if (c, n) in INTEGER_CHANGED else sim.get_real)(
            f"{c}::{n}") for c, n in CHANGED}
        for _ in range(int(round(stop / step))):
            sim.step()
            for k in SIGNALS:
                out[k].append(sim.get_real(f"T1_turbine::{k}"))
        sim.terminate()
    return {k: np.asarray(v) for k, v in out.items()}, applied


def _run_libcosim(path: Path) -> dict[str, np.ndarray]:
    """libcosim on an SSD folder or archive with the algorithm the SSD names (its default
    parameter set: every component's binding)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    step, stop = _experiment(path)
    execution = CosimExecution.from_ssp_file(ssp_path=str(path))  # step size from the SSD
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    slaves = {s.name.decode(): s.index for s in execution.slave_infos()}
    turbine = slaves["T1_turbine"]
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(turbine)}
    out: dict[str, list[float]] = {k: [] for k in SIGNALS}
    for _ in range(int(round(stop / step))):
        assert execution.step()
        values = observer.last_real_values(turbine, [refs[k] for k in SIGNALS])
        for k, v in zip(SIGNALS, values, strict=True):
            out[k].append(v)
    assert execution.status().current_time == pytest.approx(stop * 1e9, abs=1.0)
    return {k: np.asarray(v) for k, v in out.items()}


def test_the_ssd_names_one_parameter_set_step_and_stop_time(run_folder: Path) -> None:
    for path in (run_folder, run_folder / SSP_FILE):
        root = _ssd_root(path)
        sets = root.findall(".//ssd:Component/ssd:ParameterBindings/ssd:ParameterBinding"
                            "/ssd:ParameterValues/ssv:ParameterSet", NS)
        components = root.findall("ssd:System/ssd:Elements/ssd:Component", NS)
        assert len(sets) == len(components) == 2
        assert {s.get("name") for s in sets} == {PARAMETER_SET}
        assert _experiment(path) == (H, T_END)
    for component in _ssd_root(run_folder).iter(f"{{{NS['ssd']}}}Component"):
        assert Path(component.get("source", "")).is_absolute()
    with zipfile.ZipFile(run_folder / SSP_FILE) as archive:
        names = set(archive.namelist())
        sources = {c.get("source") for c in _ssd_root(run_folder / SSP_FILE).iter(
            f"{{{NS['ssd']}}}Component")}
    assert sources <= names and all(s.startswith("resources/") for s in sources)
    for component, name in CHANGED:  # the check below is only meaningful if so
        assert _parameter_value(run_folder, component, name) != pytest.approx(
            _fmu_default(run_folder, component, name))


def test_ecos_applies_every_parameter_and_matches_jacobi(
    run_folder: Path, ours: dict[str, np.ndarray], ecos_tmp: Path
) -> None:
    theirs, applied = _run_ecos(run_folder)
    for (component, name), value in applied.items():
        assert value == _parameter_value(run_folder, component, name), (component, name)
    _assert_matches(ours, theirs)


def test_ecos_runs_the_archive_copied_elsewhere(
    moved_archive: Path, ours: dict[str, np.ndarray], ecos_tmp: Path
) -> None:
    theirs, _ = _run_ecos(moved_archive)
    _assert_matches(ours, theirs)


def test_libcosim_runs_the_archive_copied_elsewhere(
    moved_archive: Path, ours: dict[str, np.ndarray]
) -> None:
    _assert_matches(ours, _run_libcosim(moved_archive))


def test_ecos_steps_a_slower_controller_as_our_master_does(
    fmu_dir: Path, tmp_path: Path, ecos_tmp: Path
) -> None:
    # controller_rate 2 -> osp:StepSizeHint 2 H, which ECOS turns into our rate multiplier
    # (libcosim does not match here: it passes a connection on only every lcm of the rates)
    folder = _our_run(fmu_dir, tmp_path / "ours", "ssp_rate2", 10.0, controller_rate=2)
    theirs, _ = _run_ecos(folder)
    _assert_matches(_our_series(folder), theirs)


def _ecos_cli(tmp_path: Path) -> Path:
    """ECOS's command-line tool from the ecospy wheel, made executable in ``tmp_path`` (the
    wheel installs it without the execute bit), with ``proxyfmu`` next to it."""
    binaries = Path(ecospy.__file__).parent / "binaries"
    if not (binaries / "ecos").is_file():
        pytest.skip(f"ecospy ships no ecos command-line tool in {binaries}")
    folder = tmp_path / "bin"
    folder.mkdir()
    for name in ("ecos", "proxyfmu"):
        if (binaries / name).is_file():
            shutil.copyfile(binaries / name, folder / name)
            (folder / name).chmod(0o755)
    return folder / "ecos"


def _read_ecos_csv(path: Path) -> dict[str, np.ndarray]:
    """SIGNALS of T1_turbine from ECOS's CSV (first row: after initialisation, t = 0)."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    header = [h.split("[")[0] for h in rows[0]]
    columns = {k: header.index(f"T1_turbine::{k}") for k in SIGNALS}
    data = np.asarray([[float(v) for v in row] for row in rows[1:] if row])
    return {k: data[:, i] for k, i in columns.items()}


def test_the_ecos_command_line_tool_runs_the_archive_with_libpython_preloaded(
    run_folder: Path, moved_archive: Path, tmp_path: Path
) -> None:
    ecos = _ecos_cli(tmp_path)
    step, stop = _experiment(moved_archive)
    env = foreign_master_environment()
    env["TMPDIR"] = str(tmp_path)
    env["PATH"] = f"{ecos.parent}{os.pathsep}{env.get('PATH', '')}"
    proc = subprocess.run(
        [str(ecos), "simulate", "--path", moved_archive.name, "--stepSize", repr(step),
         "--stopTime", repr(stop), "--parameterSet", PARAMETER_SET],
        cwd=moved_archive.parent, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    theirs = _read_ecos_csv(moved_archive.parent / f"{moved_archive.stem}.csv")
    ds = open_timeseries(run_folder)
    mine = {k: np.asarray(ds[f"T1_turbine.{k}"].values) for k in SIGNALS}  # from t = 0
    n = len(mine[SIGNALS[0]])
    # the tool steps while t + step <= stop in floating point: the last step may be missing
    assert n - 1 <= len(theirs[SIGNALS[0]]) <= n
    # the tool's CSV prints fixed-point numbers with 6 decimals
    _assert_matches({k: v[: len(theirs[k])] for k, v in mine.items()}, theirs, printed_decimals=6)
