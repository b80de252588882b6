"""Shared fixtures."""
import pytest


@pytest.fixture(scope="session")
def dask_client():
    """The study engine's LocalCluster of two worker processes (one thread each), shared by
    every study test: members really run in other processes, as on a user's machine."""
    from bcre_mol.studies import cluster

    with cluster(workers=2) as client:
        yield client
