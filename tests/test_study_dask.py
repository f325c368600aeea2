"""The study's runs on an existing Dask cluster (``scheduler``, as ``--scheduler`` passes it):
a cluster the test starts itself, a tiny sweep on it with one run that fails, the sweep's
table from the records of those runs, and the resume."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

from helix_cosim import cli
from helix_cosim.study.cases import RunSpec, StudySettings
from helix_cosim.study.cluster import open_client, quiet_cluster_options
from helix_cosim.study.records import RUNS_SUBDIR, read_records
from helix_cosim.study.runner import CASE_FILE, run_study
from helix_cosim.study.sweep import SweepGrid, sweep_runs

# what `helix-cosim sweep --resolution tiny --spin-up 2 --averaging 4 --layout 1T` builds
SETTINGS = StudySettings(resolution="tiny", spin_up=2.0, averaging=4.0, layouts=("1T",))
GRID = SweepGrid(("dic",), (2.0,), (0.5,), "1T")  # one point: each run costs test time
SWEEP_ARGS = ["--resolution", "tiny", "--spin-up", "2", "--averaging", "4", "--layout", "1T",
              "--strategies", "dic", "--amplitudes", "2", "--strouhal", "0.5"]


def _failing_run() -> RunSpec:
    """A row of three on the tiny grid (2.4 km): T3 at 13 D lies in the outlet fringe, which
    the flow unit refuses when the run's process sets it up."""
    return RunSpec("caseII", "row3", "greedy", 1, 0.25, 2.0, 6.0, 0.0, SETTINGS)


@pytest.fixture(scope="module")
def swept(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    from distributed import Client, LocalCluster

    root = tmp_path_factory.mktemp("sweep")
    messages: list[str] = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      **quiet_cluster_options()) as cluster, Client(cluster) as client:  # fmt: skip
        worker_pids = set(client.run(os.getpid).values())
        outcomes = run_study([*sweep_runs(SETTINGS, GRID), _failing_run()], root, fmu_dir,
                             scheduler=cluster.scheduler_address, freeze_code=False,
                             log=messages.append)  # fmt: skip
    return {"root": root, "outcomes": outcomes, "messages": messages, "pids": worker_pids}


def test_the_runs_ran_on_the_given_cluster_and_one_failure_stays_alone(swept: dict) -> None:
    root = swept["root"]
    status = {o.run_id: o.status for o in swept["outcomes"]}
    assert status == {"caseII_1T_s1_greedy": "completed", "caseII_1T_s1_dic2_St0.5": "completed",
                      "caseII_row3_s1_greedy": "failed"}, swept["messages"]  # fmt: skip
    assert any("on the dask cluster tcp://" in m for m in swept["messages"])
    (failed,) = [o for o in swept["outcomes"] if o.status == "failed"]
    assert "fringe" in (failed.error or ""), failed.error
    assert (root / "runs" / ".failed" / failed.folder / "worker.log").is_file()
    used = set()
    for out in swept["outcomes"]:
        if out.status == "completed":
            case = json.loads((root / "runs" / out.folder / CASE_FILE).read_text())
            used.add(case["worker"]["worker_pid"])
    assert used <= swept["pids"] and os.getpid() not in used  # the cluster's worker processes


def test_the_sweep_map_from_the_records_of_those_runs(
    swept: dict, capsys: pytest.CaptureFixture[str]
) -> None:
    """``helix-cosim sweep --no-run`` records the finished runs and writes the table and
    figures; for one turbine the farm gain is T1's power change, from the series directly."""
    root = swept["root"]
    assert cli.main(["sweep", "-o", str(root), "--no-run", *SWEEP_ARGS]) == 0
    assert "sweep: 1 points of 1" in capsys.readouterr().out
    with (root / "sweep.csv").open() as f:
        rows = {float(r["strouhal"]): r for r in csv.DictReader(f)}
    runs = {r.meta["run_id"]: r for r in read_records(root / "records" / RUNS_SUBDIR)}
    base = runs["caseII_1T_s1_greedy"].series("T1_turbine.generator_power")
    for st, run_id in ((0.5, "caseII_1T_s1_dic2_St0.5"),):
        power = runs[run_id].series("T1_turbine.generator_power")
        gain = 100.0 * (np.mean(power) / np.mean(base) - 1.0)
        assert float(rows[st]["farm_power_gain_pct"]) == pytest.approx(gain, rel=1e-4, abs=1e-6)
        assert float(rows[st]["T1_power_loss_pct"]) == pytest.approx(-gain, rel=1e-4, abs=1e-6)
    assert (root / "sweep.md").is_file() and (root / "sweep_dic.png").stat().st_size > 10_000


def test_a_second_invocation_resumes(swept: dict, fmu_dir: Path) -> None:
    """Every finished run is reused (no cluster is even started for them)."""
    messages: list[str] = []
    outcomes = run_study(sweep_runs(SETTINGS, GRID), swept["root"], fmu_dir,
                         scheduler="tcp://127.0.0.1:9", freeze_code=False,
                         log=messages.append)  # fmt: skip
    assert {o.status for o in outcomes} == {"skipped"}
    assert "2 already complete, 0 to simulate" in messages[0]


def test_a_scheduler_that_does_not_answer_is_one_error(
    fmu_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from helix_cosim.study import cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 2.0)
    runs = sweep_runs(SETTINGS, GRID)[:1]
    with pytest.raises(ValueError, match="no dask scheduler answers there"):
        run_study(runs, tmp_path, fmu_dir, scheduler="tcp://127.0.0.1:9", freeze_code=False,
                  log=lambda m: None)  # fmt: skip
    with pytest.raises(ValueError, match="expected tcp://HOST:PORT"):
        run_study(runs, tmp_path, fmu_dir, scheduler="127.0.0.1:9")


def test_the_local_cluster_takes_no_fixed_port(recwarn: pytest.WarningsRecorder) -> None:
    """The study's LocalCluster has no dashboard and its scheduler's HTTP server (distributed
    starts one without a dashboard too) listens on a free localhost port, never on 8787:
    another cluster holding 8787 costs no warning, retry or hang."""
    from distributed.node import get_tcp_server_addresses

    with open_client(None, 1, log=lambda _m: None) as client:
        scheduler = client.cluster.scheduler
        addresses = get_tcp_server_addresses(scheduler.http_server)
        assert client.submit(sum, [40, 2]).result() == 42
    assert addresses and all(host == "127.0.0.1" and port != 8787 for host, port in addresses)
    assert not [w for w in recwarn if "8787" in str(w.message)]
