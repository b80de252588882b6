"""Shared fixtures."""
import os

import pytest

# A kernel compiled for the first time says so on stderr, in whichever test first runs its
# variant: with a fresh cache (CI) that would be an extra line in the tests that count the
# lines of an error.  The tests of the notice itself turn it on.
os.environ["BCRE_MOL_COMPILE_NOTICE"] = "0"


@pytest.fixture(scope="session")
def dask_client():
    """The study engine's LocalCluster of two worker processes (one thread each), shared by
    every study test: members really run in other processes, as on a user's machine."""
    from bcre_mol.studies import cluster

    with cluster(workers=2) as client:
        yield client
