"""The second-order ENO Godunov slope (``numerics.slope = "eno2"``): its order on a smooth
cone, its analytic Jacobian on a surface, the reduction of a surface to the line, the
rounder cone on the disc, and its refusal with a mixture.

Tolerances (each says why):

* Jacobian: as in ``test_surface.py`` (central differences with step 1e-7: ~1e-9 of the
  largest entry; ``atol = 1e-6`` of it leaves three orders of margin to a wrong partial,
  which is off by O(1/dx)).
* Reduction: the surface adds the same fluxes in another order; ``1e-12`` of the largest
  rate, as in ``test_surface.py``.
* The rim's ghosts: a static phase linear along a line is continued exactly by both
  ghost-fluid values (lines through the rim value), so the values two cells beyond the
  rim are the line's own to round-off of a few operations on numbers of size 1:
  ``1e-14``; the table's mirror there is off by ``(2 theta - 1) |dS/dx| dx``, 1.25e-2
  on the grid of the test.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_cutcells import _state as _cutcells_state
from test_surface import (EXCHANGES, RAGGED_EDGES, RAGGED_TABLE, VELOCITIES, _fd_jacobian,
                          _line_config, _state, _surface_config, _system, cone_metrics)

import bcre_mol.models.surface.kernels as K
from bcre_mol import simulate
from bcre_mol.config.schema import ConfigError, load_config
from bcre_mol.discretisation import SurfaceGrid
from bcre_mol.discretisation.stencils import eno2_abs, godunov_abs
from bcre_mol.pipeline.problem import build_system, grid_of
from bcre_mol.laws.parameters import Parameters
from bcre_mol.models.surface.system import SurfaceSystem
from bcre_mol.pipeline.surface import build_surface_problem, surface_grid


def _cone_gradient_error(n, stencil, wide):
    """Mean of ``| |grad S|_h - 1 |`` for the cone ``S = 1 - r`` sampled at the centres
    of ``n^2`` cells on ``[-1, 1]^2``, over the annulus ``0.3 < r < 0.9`` (smooth: the
    stencils, two cells wide, never reach the apex)."""
    h = 2.0 / n
    x = -1.0 + h * (np.arange(-2, n + 2) + 0.5)
    X, Y = np.meshgrid(x, x)
    S = 1.0 - np.hypot(X, Y)
    err = []
    for j in range(2, n + 2):
        for i in range(2, n + 2):
            if not 0.3 < np.hypot(X[j, i], Y[j, i]) < 0.9:
                continue
            if wide:
                gx = stencil(*S[j, i - 2:i + 3], h)[0]
                gy = stencil(*S[j - 2:j + 3, i], h)[0]
            else:
                gx = stencil(*S[j, i - 1:i + 2], h)[0]
                gy = stencil(*S[j - 1:j + 2, i], h)[0]
            err.append(abs(np.hypot(gx, gy) - 1.0))
    return float(np.mean(err))


def test_eno2_grad_norm_is_second_order_on_a_cone_upwind_first():
    """On 40^2, 80^2, 160^2 cells the observed orders of the mean error of ``|grad S|``
    are 1.91, 1.96 for eno2 and 0.98, 0.99 for upwind (measured).  Asserted: eno2 >= 1.8
    on both halvings, upwind between 0.8 and 1.2 (first order: it would fail if the
    upwind form were second order, or eno2 first)."""
    for stencil, wide, lo, hi in ((eno2_abs, True, 1.8, 3.0), (godunov_abs, False, 0.8, 1.2)):
        e = [_cone_gradient_error(n, stencil, wide) for n in (40, 80, 160)]
        orders = [np.log2(e[k] / e[k + 1]) for k in range(2)]
        assert all(lo <= q <= hi for q in orders), (stencil, e, orders)


def _check_jacobian(system, y):
    J = system.jacobian_matrix(0.0, y).toarray()
    Jfd = _fd_jacobian(system, y)
    np.testing.assert_allclose(J, Jfd, rtol=0, atol=1e-6 * np.abs(Jfd).max())
    return J


def _two_away(J, system):
    """The largest partial of a static row by the static phase two cells away along
    ``x`` (cells ``i + 2`` of the same row): zero unless the ENO2 stencil is read."""
    nx, n = system.nx, system.n
    rows = [2 * c + 1 for c in range(n) if c % nx + 2 < nx]
    return max(abs(J[r, r + 4]) for r in rows)


@pytest.mark.parametrize("exchange,velocity", list(itertools.product(EXCHANGES, VELOCITIES)))
def test_eno2_jacobian_matches_finite_differences_on_the_square(exchange, velocity):
    """Every law with eno2 and MUSCL faces (tolerance: module doc); the static rows read
    two cells away (so the test sees the ENO2 partials), but for the thermodynamic law
    with a constant velocity, whose exchange reads no slope."""
    system = _system(exchange, velocity, slope="eno2")
    J = _check_jacobian(system, _state(system))
    reads_S = not (exchange == "thermodynamic" and velocity == "constant")
    assert (_two_away(J, system) > 1e-3) == reads_S


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("advection", ["muscl", "upwind1"])
def test_eno2_jacobian_on_a_ragged_table(periodic, advection):
    """Rims along both axes, runs of one and two cells (beside the rim, at a domain edge,
    across a periodic one): every value an ENO2 window resolved two cells away folds its
    partial onto the cells it is made of (tolerance: module doc)."""
    table, edges = RAGGED_TABLE, RAGGED_EDGES if periodic else None
    for exchange, velocity in (("alamino-prado", "descent"), ("bcre", "constant"),
                               ("thermodynamic", "descent")):
        system = _system(exchange, velocity, advection=advection, table=table, edges=edges,
                         slope="eno2")
        y = _state(system, seed=2)
        on = np.repeat(table.ravel(), 2)
        y[:2 * system.n][~on & (np.arange(2 * system.n) % 2 == 0)] = 0.0
        _check_jacobian(system, y)


def test_eno2_jacobian_on_a_round_table_periodic_in_x():
    """A round table on a grid periodic in ``x`` with first-order faces: the static rows'
    reach of two comes from the slope alone (tolerance: module doc)."""
    X, Y = SurfaceGrid(0.0, 1.0, 0.0, 1.2, 7, 6).mesh()
    table = (X - 0.5) ** 2 + (Y - 0.6) ** 2 < 0.3
    system = _system("alamino-prado", "descent", advection="upwind1", slope="eno2",
                     table=table, edges=dict(left="periodic", right="periodic",
                                             bottom="wall", top="outflow"))
    y = _state(system, seed=1)
    on = np.repeat(table.ravel(), 2)
    y[:2 * system.n][~on & (np.arange(2 * system.n) % 2 == 0)] = 0.0
    _check_jacobian(system, y)


def _rim_system(table, cells, advection="muscl"):
    """The round table's laws on ``[0, 1]^2`` with ``grid.table = table`` (the rim at its
    crossings) and the ENO2 slope."""
    grid = surface_grid(load_config("round-table").with_overrides(
        {"grid.cells": list(cells), "grid.table": table}))
    edges = {e: "outflow" for e in ("left", "right", "bottom", "top")}
    return SurfaceSystem(grid=grid, params=Parameters(mu=1.0, kappa=0.03, tan_theta_r=0.5),
                         rolling="conservative", exchange="bcre", velocity="descent",
                         advection=advection, limiter="vanalbada", slope="eno2",
                         edges=edges, static={e: ("fixed", 0.0) for e in edges})


def _cell_windows(system, y, i, j):
    """The static phase the cell stencils of cell ``(i, j)`` read along ``x``, cells
    ``i-2 .. i+2`` (the kernels' own windows)."""
    K._extend(y, system._Re, system._Se, system._S_ref, system.nx, system.ny,
              system._rules)
    c = j * system.nx + i
    return np.array(K.fill_cell_windows(j, i, c, system._Se, system._runs, system._edge,
                                        system._work, 2)[:5])


@pytest.mark.parametrize("rim", [0.7, 0.75])
def test_eno2_reads_the_static_phase_two_cells_beyond_the_rim_on_its_line(rim):
    """The table ``x < rim`` on 16 cells along ``x`` (``rim = 0.7``: the crossing at
    ``theta = 0.7`` of the last cell's width; 0.75: on the face) and ``S = (rim - x) / 2``,
    zero at the rim: the ghosts one and two cells beyond the rim, read by the last two
    cells' ENO2 windows, are the line's values (tolerance: module doc).  On the face they
    are the mirror ``-S_{end}``, ``-S_{end-1}`` of a fixed edge exactly; off it, that
    mirror would be off by 1.25e-2 (so the check can fail)."""
    system = _rim_system(f"{rim} - x", (16, 8))
    X, _ = system.grid.mesh()
    on = system.grid.on_table
    S = np.where(on, 0.5 * (rim - X), 0.0)
    y = system.pack({"R": np.where(on, 0.1, 0.0), "S": S})
    end = int(on[0].sum()) - 1
    x = (np.arange(end - 3, end + 3) + 0.5) / 16
    for i in (end - 1, end):
        got = _cell_windows(system, y, i, 3)
        np.testing.assert_allclose(got, 0.5 * (rim - x[i - end + 1:i - end + 6]), rtol=0,
                                   atol=1e-14)
    mirror = -S[3, end - 1]
    if rim == 0.75:
        assert got[4] == mirror and got[3] == -S[3, end]
    else:
        assert abs(got[4] - mirror) > 3e-3


@pytest.mark.parametrize("advection", ["muscl", "upwind1"])
def test_eno2_jacobian_with_the_rim_at_its_crossings(advection):
    """The off-centre disc of ``test_cutcells.py`` on 11^2 cells, crossings below the
    bound, on the face and beyond it: the second ghost-fluid values fold their partials
    onto the cell before the run's end (tolerance: module doc)."""
    system = _rim_system("(x - 0.47)**2 + (y - 0.52)**2 < 0.35**2", (11, 11), advection)
    theta = system.grid.rim[np.isfinite(system.grid.rim)]
    assert theta.min() < 0.1 < 0.5 < theta.max()
    y = _cutcells_state(system)
    J = _check_jacobian(system, y)
    assert _two_away(J, system) > 1e-3


@pytest.mark.parametrize("exchange,velocity", [("bcre", "descent"), ("alamino-prado",
                                                                       "descent"),
                                               ("boutreux", "constant"),
                                               ("thermodynamic", "descent")])
@pytest.mark.parametrize("swap", [False, True])
def test_eno2_surface_reduces_to_the_line(exchange, velocity, swap):
    """Data independent of y (x): every row (column) of the surface has the line's
    right-hand side with eno2 on both (tolerance: module doc)."""
    line_cfg = _line_config(exchange, velocity, "conservative").with_overrides(
        {"numerics.slope": "eno2"})
    line = build_system(line_cfg, grid_of(line_cfg))
    x = line.grid.centres
    R = 0.1 + 0.05 * np.cos(5 * x)
    S = 0.8 - 0.5 * x + 0.02 * np.sin(7 * x)
    line.set_reference({"S": S})
    f1 = line(0.0, line.pack({"R": R, "S": S}))
    up = line_cfg.with_overrides({"numerics.slope": "upwind"})
    f0 = build_system(up, grid_of(up))(0.0, line.pack({"R": R, "S": S}))
    assert np.abs(f1 - f0).max() > 1e-4                  # eno2 is not the upwind slope
    for top_bottom in ("periodic", "wall"):
        problem = build_surface_problem(_surface_config(line_cfg, swap, top_bottom))
        f2 = problem.system(0.0, problem.y0)
        for field in (0, 1):
            got = f2[field:2 * problem.system.n:2].reshape(problem.grid.shape)
            for row in (got.T if swap else got):
                np.testing.assert_allclose(row, f1[field:2 * line.n:2], rtol=0,
                                           atol=1e-12 * np.abs(f1).max())


def test_eno2_is_refused_with_a_mixture():
    """One line naming the key: the mixture's exchange has no ENO2 slope."""
    with pytest.raises(ConfigError, match=r"^numerics\.slope = 'eno2'"):
        load_config({"model": {"species": 2, "rolling": "makse"},
                     "numerics": {"slope": "eno2"}})


def _disc(n, slope):
    """``(mean |S - cone|, anisotropy, mean |R - exact|)`` of the round table's late state
    on ``n^2`` cells (``cone_metrics``; the exact rolling layer ``R = f r / (2
    tan_theta_r)``, ``f = 1``, ``tan_theta_r = 0.5``)."""
    ds = simulate(load_config("round-table").with_overrides(
        {"grid.cells": [n, n], "time.outputs": 2, "numerics.slope": slope}))
    X, Y = np.meshgrid(ds.x.values, ds.y.values)
    r = np.hypot(X - 0.5, Y - 0.5)
    on = ds.table.values == 1
    eR = float(np.abs(ds.R.values[-1] - r)[on].mean())
    return cone_metrics(ds) + (eR,)


@pytest.mark.slow
def test_eno2_makes_the_cone_on_the_disc_rounder_than_upwind():
    """The round table's steady cone at 48^2 cells (the rim at its crossings, merged
    cell volumes): anisotropy (``cone_metrics``, the spread of the radial slope over 16
    sectors, relative to the repose slope) measured 1.11e-2 with upwind and 2.1e-3 with
    eno2, mean error of ``S`` 1.11e-3 and 1.65e-4, of ``R`` 2.31e-2 and 8.7e-3.
    Asserted: each of eno2's below half of upwind's (measured 0.19, 0.15, 0.38);
    deterministic runs, so the margins are those of another platform's rounding."""
    e = {slope: _disc(48, slope) for slope in ("upwind", "eno2")}
    for k in range(3):
        assert e["eno2"][k] < 0.5 * e["upwind"][k], (k, e)


@pytest.mark.slow
def test_eno2_on_the_disc_converges_faster_than_upwind():
    """eno2 on the round table at 24^2, 48^2, 96^2 cells: mean error of ``S`` 5.0e-4,
    1.65e-4, 4.4e-5 (3.0x and 3.8x per halving: orders 1.6 and 1.9; upwind 1.9x and
    2.0x), of ``R`` 1.35e-2, 8.7e-3, 4.6e-3 (1.55x and 1.89x; upwind 1.27x and 1.49x).
    Asserted: ``S`` shrinks by 2.6x per halving (order 1.4), ``R`` by 1.4x (order 0.5;
    the rim's first-order ghost-fluid closure and the staircase rolling faces remain)
    and by 1.7x from 48^2 to 96^2 (order 0.75): an upwind cone fails both."""
    e = [_disc(n, "eno2") for n in (24, 48, 96)]
    for k in range(2):
        assert e[k + 1][0] < e[k][0] / 2.6, e
        assert e[k + 1][2] < e[k][2] / 1.4, e
    assert e[2][2] < e[1][2] / 1.7, e
