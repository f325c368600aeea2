"""Results folders: a run writes a fresh folder (an existing one only with overwrite, replaced
whole), under a lock, and only directly inside the output folder."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import bem_scenario

from helix_cosim import cli
from helix_cosim.cosim import runner as cosim_runner
from helix_cosim.cosim.errors import ResultsFolderError, ScenarioError
from helix_cosim.cosim.runner import run_scenario, staging_folder
from helix_cosim.cosim.scenario import scenario_from_dict

REPO = Path(__file__).resolve().parents[1]


def _run(fmu_dir: Path, out: Path, name: str = "fresh", **kw: object):  # type: ignore[no-untyped-def]
    raw = bem_scenario(fmu_dir, stop_time=2.0, name=name)
    return run_scenario(scenario_from_dict(raw, source="test"), output_dir=out, **kw)


def test_a_rerun_refuses_the_folder_and_overwrite_replaces_it_whole(
    fmu_dir: Path, tmp_path: Path
) -> None:
    first = _run(fmu_dir, tmp_path)
    assert first.folder == tmp_path / "fresh" and first.status == "completed"
    stale = first.folder / "flow" / "flow_means.nc"  # e.g. an LES run's files under the name
    stale.parent.mkdir()
    stale.write_text("old")
    mtime = (first.folder / "timeseries.nc").stat().st_mtime_ns
    with pytest.raises(ResultsFolderError, match="exists .*--overwrite"):
        _run(fmu_dir, tmp_path)
    assert (first.folder / "timeseries.nc").stat().st_mtime_ns == mtime
    assert not staging_folder(tmp_path, "fresh").exists()
    second = _run(fmu_dir, tmp_path, overwrite=True)
    assert second.folder == first.folder
    assert (second.folder / "timeseries.nc").stat().st_mtime_ns != mtime
    assert not stale.exists() and not stale.parent.exists()  # nothing of the old run is left
    assert json.loads((second.folder / "run.json").read_text())["status"] == "completed"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".fresh.lock", "fresh"]


def test_a_rerun_that_fails_before_it_starts_leaves_the_old_results_alone(
    fmu_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    first = _run(fmu_dir, tmp_path)
    before = {p.name: p.stat().st_mtime_ns for p in first.folder.iterdir()}

    def broken(*args: object) -> None:
        raise RuntimeError("disk gone")

    monkeypatch.setattr(cosim_runner, "write_ssd", broken)
    with pytest.raises(RuntimeError, match="disk gone"):
        _run(fmu_dir, tmp_path, overwrite=True)
    assert {p.name: p.stat().st_mtime_ns for p in first.folder.iterdir()} == before
    assert not staging_folder(tmp_path, "fresh").exists()


def test_a_second_run_of_the_same_name_refuses_while_the_first_runs(
    fmu_dir: Path, tmp_path: Path
) -> None:
    scenario = REPO / "orchestrator" / "scenarios" / "bem_greedy.toml"
    proc = subprocess.Popen(
        [sys.executable, "-m", "helix_cosim.cli", "run", str(scenario), "-o", str(tmp_path),
         "--fmu-dir", str(fmu_dir), "--stop-time", "600", "--no-plot", "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t_end = time.monotonic() + 60.0
        while not (staging_folder(tmp_path, "bem_greedy") / "run.json").is_file():
            assert proc.poll() is None and time.monotonic() < t_end, proc.communicate()
            time.sleep(0.05)
        raw = bem_scenario(fmu_dir, stop_time=2.0, name="bem_greedy")
        for overwrite in (False, True):  # not even overwrite takes a live run's folder
            with pytest.raises(ResultsFolderError, match=f"another run \\(pid {proc.pid}\\)"):
                run_scenario(scenario_from_dict(raw, source="test"), output_dir=tmp_path,
                             overwrite=overwrite)
    finally:
        proc.terminate()
        proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert json.loads((tmp_path / "bem_greedy" / "run.json").read_text())["status"] == \
        "interrupted"


@pytest.mark.parametrize("name", ["..", ".", "a/b", ".hidden", "../escape"])
def test_names_that_are_not_plain_are_refused(fmu_dir: Path, tmp_path: Path, name: str) -> None:
    out = tmp_path / "out"
    with pytest.raises(ScenarioError, match="name"):
        _run(fmu_dir, out, name=name)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_validate_refuses_a_name_that_is_not_plain(
    fmu_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (REPO / "orchestrator" / "scenarios" / "bem_greedy.toml").read_text()
    path = tmp_path / "dots.toml"
    path.write_text(text.replace('name = "bem_greedy"', 'name = ".."'))
    assert cli.main(["validate", str(path), "--fmu-dir", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    assert "dots.toml" in err and "plain folder name" in err


@pytest.mark.parametrize("exchange", [True, False])
def test_publish_replaces_the_old_folder_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, exchange: bool
) -> None:
    """With renameat2 (Linux) the old and new folder swap in one step; the fallback renames
    twice. Either way only the new run's files are left."""
    staging, final = tmp_path / ".r.running", tmp_path / "r"
    for folder, text in ((staging, "new"), (final, "old")):
        (folder / "flow").mkdir(parents=True)
        (folder / "run.json").write_text(text)
    (final / "flow" / "flow_means.nc").write_text("old")
    used: list[bool] = []
    real = cosim_runner._exchange

    def spy(a: Path, b: Path) -> bool:
        used.append(real(a, b) if exchange else False)
        return used[-1]

    monkeypatch.setattr(cosim_runner, "_exchange", spy)
    cosim_runner._publish(staging, final)
    assert used == [exchange]
    assert (final / "run.json").read_text() == "new"
    assert list((final / "flow").iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]
