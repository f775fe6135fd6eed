"""Dask for the long jobs (dataset generation, grid searches): an existing cluster or a local one.

``travmap dataset --scheduler tcp://HOST:8786`` and ``travmap train --scheduler ...`` run on a cluster
started with ``dask scheduler`` and ``dask worker`` (see the README); without an address, a
LocalCluster of spawned worker processes (one thread each) lives for the job.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager

from travmap.errors import TravmapError


@contextmanager
def dask_client(scheduler: str | None = None, workers: int = 1) -> Iterator:
    """A ``dask.distributed.Client``: on ``scheduler`` when given, else on a LocalCluster of
    ``workers`` processes, closed afterwards. An unreachable scheduler is a :class:`TravmapError`."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise TravmapError(
                f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})"
            ) from None
    else:
        cluster = LocalCluster(
            n_workers=max(workers, 1),
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    try:
        with client:
            yield client
    finally:
        if cluster is not None:
            cluster.close()


@contextmanager
def joblib_on_dask(scheduler: str | None) -> Iterator:
    """Run joblib work (scikit-learn's ``n_jobs``) on the Dask cluster at ``scheduler``; a no-op for None."""
    if scheduler is None:
        yield None
        return
    import joblib

    with dask_client(scheduler) as client, joblib.parallel_backend("dask"):
        yield client
