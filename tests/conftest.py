"""Fixtures shared by the tests (this folder is on ``sys.path``, so ``helpers`` imports)."""

import pytest


@pytest.fixture(scope="session")
def client():
    """One in-process dask cluster (a worker with two threads) for every sweep test."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                      dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as c:
        yield c
