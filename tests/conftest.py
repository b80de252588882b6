"""Shared fixtures, and the rule that keeps the Dask cluster out of the fast tier."""
import os

import pytest

# A kernel compiled for the first time says so on stderr, in whichever test first runs its
# variant: with a fresh cache (CI) that would be an extra line in the tests that count the
# lines of an error.  The tests of the notice itself turn it on.
os.environ["BCRE_MOL_COMPILE_NOTICE"] = "0"
# The tests run every combination of laws and stencils of a line and a mixture: with the
# generic right-hand side (laws and stencils read at run time) each compiles once instead
# of once per combination.  test_kernels.py checks that it is the specialised one bit for
# bit over a table that covers every law and stencil; ``BCRE_MOL_KERNELS=specialised``
# in the environment runs the whole suite on the specialised ones instead.
os.environ.setdefault("BCRE_MOL_KERNELS", "generic")


#: the line the test command starts with (the compile notice of a run is turned off above)
COMPILE_LINE = ("bcre-mol: the numba kernels compile on first use and are then cached on "
                "disk: the first run after an install or a change to a kernel takes about "
                "10 minutes on two cores (mostly compiling), a rerun about 4 minutes")


@pytest.hookimpl(trylast=True)          # after pytest's terminal reporter is set up
def pytest_configure(config):
    """Say once, before the dots, that a first run compiles kernels (shown with ``-q`` too,
    unlike a report header)."""
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(COMPILE_LINE)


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
