"""Where the study's runs execute: a Dask ``LocalCluster`` of single-threaded worker processes
on this machine (the default), or an existing ``dask.distributed`` cluster by its scheduler's
address (``--scheduler tcp://host:port``).

Each worker thread runs one study run at a time (each run is its own process,
:mod:`helix_cosim.study.run_task`), so the cluster's thread count is the number of runs in
parallel. A cluster's workers need this package (the same version: the task function is
imported there) and the study folder on a shared file system; the runs themselves import the
frozen code of the study folder, so their results do not depend on the workers' copy.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

#: accepted scheduler addresses: protocol, host, port
SCHEDULER_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:]+\]|[A-Za-z0-9._-]+):(\d{1,5})$")
#: how long to wait for a cluster's scheduler to answer [s]
CONNECT_TIMEOUT_S = 30.0


def quiet_cluster_options() -> dict[str, Any]:
    """``LocalCluster`` keywords that take no fixed port: no dashboard
    (``dashboard_address=None``), and the scheduler's HTTP server, which distributed starts
    even without a dashboard (its health and metrics routes) and would put on port 8787 (a
    busy 8787, e.g. another study's cluster, means warnings and retries; once a hung test),
    on a free port of localhost. Every LocalCluster of the package and its tests takes
    these."""
    return {"dashboard_address": None, "scheduler_kwargs": {"dashboard_address": "127.0.0.1:0"}}


def scheduler_address_problem(address: str) -> str | None:
    """What is wrong with a ``--scheduler`` address (None: nothing): it must be
    ``tcp://host:port`` or ``tls://host:port`` with a port in 1..65535."""
    m = SCHEDULER_ADDRESS.match(address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        return (f"--scheduler {address!r}: expected tcp://HOST:PORT or tls://HOST:PORT "
                "(the address a dask scheduler prints, port 1..65535)")  # fmt: skip
    return None


def worker_threads(client: Any) -> int:
    """Threads of the cluster's workers, i.e. runs at the same time (at least 1)."""
    workers = client.scheduler_info(n_workers=-1).get("workers", {})
    return max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))


@contextmanager
def open_client(
    scheduler: str | None, workers: int, log: Callable[[str], None] = print
) -> Iterator[Any]:
    """A ``distributed.Client``: of the cluster at ``scheduler`` (ValueError naming the address
    when it is malformed or does not answer), else of a new LocalCluster with ``workers``
    single-threaded worker processes (closed, its workers and their runs ended, on exit)."""
    from distributed import Client, LocalCluster

    from helix_cosim.study import cluster as this  # CONNECT_TIMEOUT_S as set now (tests)

    if scheduler is not None:
        problem = scheduler_address_problem(scheduler)
        if problem is not None:
            raise ValueError(problem)
        try:
            client = Client(scheduler, timeout=this.CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            why = f"{type(exc).__name__}: {exc}".splitlines()[0]
            raise ValueError(f"--scheduler {scheduler}: no dask scheduler answers there "
                             f"({why})") from None  # fmt: skip
        try:
            log(f"study: dask cluster {scheduler}, {worker_threads(client)} worker thread(s)")
            yield client
        finally:
            client.close()
        return
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    # one thread per worker process: one run at a time; no dashboard and no fixed HTTP port
    # (no port to collide); no memory limit: a run's memory is its own process's, which the
    # worker does not see
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           memory_limit=0, **quiet_cluster_options())  # fmt: skip
    try:
        client = Client(cluster)
        try:
            log(f"study: local dask cluster, {workers} single-threaded worker process(es)")
            yield client
        finally:
            client.close()
    finally:
        cluster.close()
