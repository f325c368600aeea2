"""The flow FMU's numba kernels live in a persistent per-user cache (issue 10 item 5), keyed by
package version and source, shared safely by processes; not in the temporary extraction."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from fmu_helpers import HELPERS_DIR

from helix_cosim.fmi import kernel_cache

CHILD = r"""
import json, sys, tempfile
from fmpy import extract
sys.path.insert(0, sys.argv[2])
from fmu_helpers import open_fmu
path = sys.argv[1]
unzip = extract(path, unzipdir=tempfile.mkdtemp(prefix="kernel_cache_test_"))
s = open_fmu(path, "cache", unzip=unzip).slave
s.doStep(0.0, 0.8)
s.terminate()
s.freeInstance()
import pathlib
print(json.dumps(sorted(str(p) for p in pathlib.Path(unzip).rglob("*.nbi"))))
"""


def test_cache_only_for_the_package_copy_of_an_fmu(tmp_path: Path) -> None:
    assert not kernel_cache.running_from_fmu()  # the source tree keeps numba's default
    pkg = tmp_path / "resources" / "helix_cosim"
    pkg.mkdir(parents=True)
    assert not kernel_cache.running_from_fmu(pkg)
    (tmp_path / "modelDescription.xml").write_text("<fmiModelDescription/>")
    assert kernel_cache.running_from_fmu(pkg)


def test_cache_folder_follows_version_and_source(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    pkg = tmp_path / "helix_cosim"
    (pkg / "flow").mkdir(parents=True)
    (pkg / "flow" / "ops.py").write_text("x = 1\n")
    monkeypatch.setenv(kernel_cache.CACHE_ENV, str(tmp_path / "cache"))
    first = kernel_cache.kernel_cache_dir(pkg)
    assert first.parent == tmp_path / "cache" / "numba"
    assert first == kernel_cache.kernel_cache_dir(pkg)  # stable
    (pkg / "flow" / "ops.py").write_text("x = 2\n")
    assert kernel_cache.kernel_cache_dir(pkg) != first  # any source change: a new folder
    monkeypatch.delenv(kernel_cache.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert kernel_cache.cache_root() == tmp_path / "xdg" / "helix-cosim"


def _start(fmu: Path, cache: Path) -> subprocess.Popen:
    env = {**os.environ, kernel_cache.CACHE_ENV: str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("HELIX_COSIM_FLOW_OUTPUT_DIR", None)  # left by earlier runs in this process: no files
    return subprocess.Popen([sys.executable, "-c", CHILD, str(fmu), str(HELPERS_DIR)], env=env,
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=fmu.parent)


def _finish(proc: subprocess.Popen) -> list[str]:
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{err[-3000:]}"
    return json.loads(out.strip().splitlines()[-1])


def _cache_files(cache: Path) -> dict[str, int]:
    return {str(p.relative_to(cache)): p.stat().st_mtime_ns
            for p in cache.rglob("*") if p.suffix in (".nbi", ".nbc")}


@pytest.mark.slow
def test_two_processes_share_the_cache_and_a_third_compiles_nothing(fmu_dir: Path,
                                                                    tmp_path: Path) -> None:
    """Two cold flow FMUs at once on one empty cache both run; the kernels land in the
    per-user folder (none in the extraction folders); a third process from a new extraction
    loads them all (no cache file written or rewritten)."""
    fmu, cache = fmu_dir / "HelixFlow1T.fmu", tmp_path / "cache"
    procs = [_start(fmu, cache), _start(fmu, cache)]
    for proc in procs:
        assert _finish(proc) == []  # nothing cached inside the extraction
    before = _cache_files(cache)
    assert before, "no kernel was cached"
    assert all(Path(name).parts[0] == "numba" for name in before)
    assert _finish(_start(fmu, cache)) == []
    assert _cache_files(cache) == before
