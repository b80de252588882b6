"""Scale is part of correctness: memory linear in the number of cells.

scikit-sundae allocates an N x N array whenever ``band``/``dense`` is combined with
a ``jacfn`` or a ``sparsity`` argument (``bcre_mol.integrators.cvode``); at 10^5 cells that is
320 GB.
numpy reports its allocations to tracemalloc, so the peak traced memory of a whole
run catches such an allocation (and any other quadratic one).
"""
import tracemalloc

import numpy as np
import pytest

import bcre_mol
from bcre_mol.pipeline.problem import build_problem

CELLS = 100_000


@pytest.mark.parametrize("linear_solver", [
    "band", pytest.param("sparse", marks=pytest.mark.slow)])
def test_default_example_at_1e5_cells_runs_in_linear_memory(linear_solver):
    cfg = bcre_mol.load_config(None).with_overrides({
        "grid.cells": CELLS, "time.t_end": 0.002, "time.outputs": 2,
        "solver.linear_solver": linear_solver})
    tracemalloc.start()
    try:
        ds = bcre_mol.simulate(cfg)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert ds.attrs["status"] == "ok" and ds.sizes["x"] == CELLS
    assert np.all(np.isfinite(ds.R.values))
    # ~25 Jacobian entries per state for the sparse solver (values, indices, the
    # assembler's maps: ~60 bytes each) plus a few dozen state-sized work arrays:
    # well under 4 KB per cell; an N x N array would be 1.6 MB per cell.
    assert peak < 4096 * CELLS, f"peak traced memory {peak / CELLS:.0f} bytes per cell"


def test_jacobian_storage_is_linear_in_cells():
    sizes = [1_000, 10_000, 100_000]
    nnz = []
    for n in sizes:
        pb = build_problem(bcre_mol.load_config(None).with_overrides({"grid.cells": n}))
        a = pb.system.assembler
        nnz.append(a.nnz)
        assert a.lower <= 5 and a.upper <= 5
    per_state = [z / (2 * n + 3) for z, n in zip(nnz, sizes)]
    assert max(per_state) <= 11                       # at most the band of width 11
    assert per_state[-1] == pytest.approx(per_state[0], rel=0.01)
