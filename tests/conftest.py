"""Shared fixtures, and the rule that keeps the Dask cluster out of the fast tier."""
import pytest


@pytest.fixture(scope="session")
def dask_client():
    """The study engine's LocalCluster of two worker processes (one thread each), shared by
    every study test: members really run in other processes, as on a user's machine.
    Started by the first test that asks for it, so only by the slow tier (below)."""
    from bcre_mol.studies import cluster

    with cluster(workers=2) as client:
        yield client


def pytest_collection_modifyitems(config, items):
    """Every test that needs ``dask_client`` (directly or through another fixture) is marked
    ``slow``: the cluster's start, its workers' imports and the studies run on it are the
    slow tier's, so ``python -m pytest -q`` never starts a cluster."""
    unmarked = [item.nodeid for item in items
                if "dask_client" in getattr(item, "fixturenames", ())
                and item.get_closest_marker("slow") is None]
    if unmarked:
        raise pytest.UsageError("these tests use the dask_client cluster: mark them "
                                "@pytest.mark.slow: " + ", ".join(unmarked))
