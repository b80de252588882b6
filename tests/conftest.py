"""Shared fixtures."""
import logging

import pytest


@pytest.fixture(scope="session")
def dask_client():
    """A LocalCluster of two worker processes (one thread each), shared by every study
    test: members really run in other processes, as on a user's machine."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.CRITICAL)
    client = Client(cluster, set_as_default=False)
    yield client
    client.close()
    cluster.close()
