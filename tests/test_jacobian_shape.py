"""The shape of the Jacobian pattern (half-bandwidths, non-zeros) computed from the
structure of a variant equals what the built pattern has, for every variant, and the
memory estimate uses it without building any system."""
import itertools

import pytest

import bcre_mol
from bcre_mol.laws.exchange import EXCHANGE_LAWS
from bcre_mol.pipeline.problem import build_system, grid_of
from bcre_mol.pipeline.problem import jacobian_shape_of
from bcre_mol.pipeline.variants import estimate_memory
from bcre_mol.models.line.system import SemiDiscreteSystem, jacobian_shape
from bcre_mol.laws.velocity import VELOCITY_LAWS

ROLLING = [("conservative", 0.0), ("bcre", 0.0), ("bcre", 0.1)]
ADVECTION = ("upwind1", "central", "muscl")
SLOPES = ("upwind", "central", "eno2")
#: every ghost kind on each side: rolling even / constant, static linear / odd, periodic
BOUNDARIES = [{"boundary.left": left, "boundary.right": right,
               "boundary.static_left": sl, "boundary.static_right": sr}
              for left in ("wall", "inflow") for right in ("outflow", "wall")
              for sl, sr in (("free", "fixed"), ("fixed", "free"))]
BOUNDARIES.append({"boundary.left": "periodic", "boundary.right": "periodic"})
#: grids small enough that both ends' rows meet, and one with interior rows
CELLS = (3, 4, 11)


@pytest.mark.parametrize("exchange,velocity",
                         list(itertools.product(EXCHANGE_LAWS, VELOCITY_LAWS)))
def test_shape_from_the_structure_equals_the_built_pattern(exchange, velocity):
    base = bcre_mol.load_config(None).with_overrides(
        {"model.exchange": exchange, "model.velocity": velocity})
    for (rolling, diffusion), advection, slope, bounds, cells in itertools.product(
            ROLLING, ADVECTION, SLOPES, BOUNDARIES, CELLS):
        cfg = base.with_overrides({
            "model.rolling": rolling, "parameters.diffusion": diffusion,
            "numerics.advection": advection, "numerics.slope": slope,
            "grid.cells": cells, **bounds})
        system = build_system(cfg, grid_of(cfg), sources=False)
        built = system.assembler
        expected = (built.lower, built.upper, built.nnz)
        what = (rolling, diffusion, advection, slope, bounds, cells)
        assert jacobian_shape(system.structure, system.ghost_R, system.ghost_S) == \
            expected, what
        assert jacobian_shape_of(cfg) == expected, what
        assert system.bandwidths() == expected[:2], what


def test_bandwidths_of_a_large_system_without_its_pattern(monkeypatch):
    """The band of a large grid comes without building its pattern, and equals the
    pattern's once built."""
    import bcre_mol.models.line.system as system_module

    cfg = bcre_mol.load_config(None).with_overrides({"grid.cells": 2000})
    system = build_system(cfg, grid_of(cfg))
    with monkeypatch.context() as m:
        m.setattr(system_module, "JacobianAssembler", None)     # building it would fail
        band = system.bandwidths()
    assert band == (system.assembler.lower, system.assembler.upper) == (4, 4)


def test_the_memory_estimate_builds_no_system(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("estimate_memory built a SemiDiscreteSystem")

    monkeypatch.setattr(SemiDiscreteSystem, "__init__", refuse)
    base = bcre_mol.load_config(None)
    for over in ({}, {"solver.linear_solver": "sparse", "grid.cells": 10**6},
                 {"boundary.left": "periodic", "boundary.right": "periodic"},
                 {"model.exchange": "thermodynamic", "model.velocity": "slope"}):
        est = estimate_memory(base.with_overrides(over))
        assert est.total > 0


def test_the_estimate_counts_the_exact_pattern():
    """Band storage from the half-bandwidths, the Jacobian's bytes from its non-zeros."""
    base = bcre_mol.load_config(None).with_overrides({"grid.cells": 500})
    band = estimate_memory(base.with_overrides({"solver.linear_solver": "band"}))
    sparse_cfg = base.with_overrides({"solver.linear_solver": "sparse"})
    sparse = estimate_memory(sparse_cfg)
    built = build_system(sparse_cfg, grid_of(sparse_cfg)).assembler
    vector = 8 * (2 * 500 + 3)
    lower, upper = built.lower, built.upper
    assert band.native_parts["band matrices"] == 2 * (2 * lower + upper + 2) * vector + vector
    assert sparse.numpy_parts["Jacobian"] == 40 * built.nnz
