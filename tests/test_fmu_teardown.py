"""Process exit after FMUs ran is clean (issue 11 part 2, the exit-134 abort).

pythonfmu 0.7 releases its static ``PyState`` twice at exit (``fmi/native.py``): a use after
free that aborted about 1 CLI run in 170 with ``free(): corrupted unsorted chunks`` after
"completed". valgrind shows the invalid access deterministically (``valgrind python -m
helix_cosim.cli run ...``: "Invalid read of size 4 ... finalizePythonInterpreter" before the
fix, none after); these tests check that the release is wired into every Python host and that
many CLI runs in a row all exit 0.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

GUARDED = r"""
import json, sys
import helix_cosim.fmi.native as native
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="exit")
s.instantiate()
s.fmi2FreeInstance(s.component)  # freed, library left loaded: as our master does
print(json.dumps(sorted(native._LIBRARIES)))
"""


def test_every_loaded_fmu_library_is_released_before_exit(fmu_dir: Path) -> None:
    fmu = fmu_dir / "HelixControllerGreedy.fmu"
    proc = subprocess.run([sys.executable, "-c", GUARDED, str(fmu)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    libraries = json.loads(proc.stdout.strip().splitlines()[-1])
    assert [Path(p).name for p in libraries] == ["HelixControllerGreedy.so"]


@pytest.mark.slow
def test_many_cli_runs_all_exit_cleanly(fmu_dir: Path, tmp_path: Path) -> None:
    """Short BEM runs through the CLI, each a fresh process: no abort at exit, ever."""
    scenario = ROOT / "orchestrator" / "scenarios" / "bem_greedy.toml"
    for k in range(12):
        proc = subprocess.run(
            [sys.executable, "-m", "helix_cosim.cli", "run", str(scenario), "--stop-time", "2",
             "--no-plot", "--no-progress", "--fmu-dir", str(fmu_dir), "-o", str(tmp_path / str(k))],
            capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, (f"run {k} exited {proc.returncode}:\n"
                                      f"{proc.stdout[-500:]}\n{proc.stderr[-2000:]}")
        assert "completed" in proc.stdout
