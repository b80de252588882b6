"""The growing cone under a narrow source (bcre_mol.validation.cones): the same rolling
layer and flank in every direction where the exchange is moderate, that sameness
improving with the grid; and, where the exchange is fast, arms whose direction follows
whatever breaks the symmetry, not the grid.

The bounds are the measurements of ``benchmarks/growing_cone.py`` (docs/model.md, "A
growing cone under a narrow source") with room for another machine's round-off and
CVODE's step sequence (the measures are ratios of means over hundreds of cells; they
move in the third digit between solver tolerances):

- ``gamma = 20`` on 32^2 cells: ``|c_4| / c_0`` 8.4e-2 times upwind's with ``eno2``
  (bound 0.15; the fast tier's check, the rest is slow);
- ``gamma = 20``, ``eno2``: ``|c_4| / c_0`` of the radial flux 3.1e-3 / 8e-4 / 1e-4 on
  32^2 / 64^2 / 128^2 cells (order 1.95 and 2.7); bounds 6e-3 and, from one grid to the next,
  a factor 0.5;
- ``gamma = 20``, ``upwind``: 3.7e-2 / 2.9e-2 / 1.7e-2; bounds a factor 0.9 from 32^2 to
  64^2 and 0.75 from 64^2 to 128^2 (order 0.35 and 0.74);
- the flank along the axes and the diagonals: within 3 % of ``tan_theta_r`` of each other
  on every grid (measured at most 2.2 %), 1 % on 128^2 (0.07 % with ``eno2``, 0.5 % with
  ``upwind``);
- ``gamma = 50``, ``upwind``, 64^2: from the centred source the arms lie on the grid's
  axes and diagonals (``m = 4``, amplitude 0.12); from a seed of amplitude 1e-3 with no
  four-fold symmetry the dominant mode is 3 (amplitude 0.11): the direction is not the
  grid's.
"""
from __future__ import annotations

import pytest

from bcre_mol.pipeline.runner import run
from bcre_mol.validation.cones import cone_symmetry, growing_cone


def _symmetry(n, gamma, slope, seed=0.0):
    return cone_symmetry(run(growing_cone(n, gamma=gamma, slope=slope, seed=seed),
                             notify=None))


def test_moderate_exchange_eno2_cone_is_rounder_than_upwind_on_32_cells():
    upwind, eno2 = _symmetry(32, 20.0, "upwind"), _symmetry(32, 20.0, "eno2")
    assert upwind.dominant_mode == 4
    assert eno2.grid_mode < 0.15 * upwind.grid_mode


@pytest.mark.slow
def test_moderate_exchange_eno2_cone_is_round_and_rounder_on_a_finer_grid():
    coarse, fine = _symmetry(32, 20.0, "eno2"), _symmetry(64, 20.0, "eno2")
    assert coarse.grid_mode < 6e-3 and fine.grid_mode < 6e-3
    assert fine.grid_mode < 0.5 * coarse.grid_mode
    for m in (coarse, fine):
        assert m.slope_difference < 0.03


@pytest.mark.slow
def test_moderate_exchange_upwind_grid_mode_shrinks_with_the_grid():
    coarse, fine = _symmetry(32, 20.0, "upwind"), _symmetry(64, 20.0, "upwind")
    assert coarse.dominant_mode == 4 and fine.dominant_mode == 4
    assert fine.grid_mode < 0.9 * coarse.grid_mode
    for m in (coarse, fine):
        assert m.slope_difference < 0.03


@pytest.mark.slow
@pytest.mark.parametrize("slope, factor", [("eno2", 0.5), ("upwind", 0.75)])
def test_moderate_exchange_cone_on_128_cells(slope, factor):
    fine, finest = _symmetry(64, 20.0, slope), _symmetry(128, 20.0, slope)
    assert finest.grid_mode < factor * fine.grid_mode
    assert finest.slope_difference < 0.01


@pytest.mark.slow
def test_fast_exchange_arms_follow_the_seed_not_the_grid():
    centred, seeded = _symmetry(64, 50.0, "upwind"), _symmetry(64, 50.0, "upwind",
                                                             seed=1e-3)
    assert centred.dominant_mode == 4 and centred.dominant > 0.05
    assert seeded.dominant_mode != 4 and seeded.dominant > 0.05
    assert seeded.grid_mode < 0.8 * seeded.dominant
