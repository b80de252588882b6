"""The model on a surface (x, y): analytic Jacobian, reduction to the line, mass balance,
the Hadeler-Kuttler pile, bad input.

Tolerances (each says why):

* Jacobian: central differences with step 1e-7 on data of size 1 have a truncation error
  ~1e-14 |f'''| and a round-off error ~1e-16 |f| / 1e-7 ~ 1e-9 |f|: ``atol = 1e-6``
  relative to the largest entry (~50 here) leaves three orders of margin to the first
  wrong partial (a wrong partial is off by O(1/dx)).
* Reduction (right-hand side): the surface adds the same face fluxes in another order
  (scatter instead of a face loop) and a zero ``y`` flux: only rounding differs, so
  ``1e-12`` relative to the largest rate.
* Reduction (runs): both runs are integrated by CVODE to ``rtol = 1e-8``; the surface's
  steps are chosen on other norms (more unknowns), so the rows agree to the solver's
  tolerance, checked at ``1e-5`` relative to the field's size.
* Mass balance: the cumulative outflow is an ODE state whose right-hand side is the sum
  of the boundary fluxes, exactly what the flux divergence removes, and its Jacobian row
  is exact: the balance holds to round-off, ``1e-11`` of the mass (sums of ~10^3 terms
  of size 1 over ~10^2 steps).
* Hadeler-Kuttler: the errors must shrink from 16^2 to 32^2 cells (observed orders of the
  mean errors near 2, of the max errors near 1: the kinks of the pyramid); asserted as
  the mean errors at 32^2 below 0.4 of those at 16^2, and the 32^2 errors below
  measured bounds with a factor-2 margin.
* Steps of the pile (counts, not times): the pile is at rest long before ``t = 10``, so
  a step set by accuracy grows to ~1 in the second half (measured: the largest step 3.4
  and 9 steps after ``t = 10`` on 32^2 at ``rtol = 1e-7``); asserted as at most 30 steps
  there and a largest step above 0.5 (a step frozen at its transient size: 0.032 and
  316).  Between two tolerances a step set by accuracy scales like ``rtol^(1 / (q + 1))``,
  so one decade tighter costs at most ``10^(1/3) = 2.15`` times the steps at the lowest
  order the automatic cap uses (BDF2) and less at higher orders (measured on 64^2, the
  default ``1e-6`` against ``1e-5``: 1.18; frozen: 4.3).
"""
from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
import xarray as xr
from test_cf import ERROR, WARNING, cf_findings

from bcre_mol import simulate
from bcre_mol.cli import main
from bcre_mol.io.dataset import write_netcdf
from bcre_mol.pipeline.runner import IntegrationError, run
from bcre_mol.plotting.figures import animate_dataset, plot_dataset
from bcre_mol.studies import member, sweep
from bcre_mol.config.schema import ConfigError, load_config
from bcre_mol.laws.parameters import Parameters
from bcre_mol.pipeline.problem import build_system, grid_of
from bcre_mol.models.surface.system import SurfaceSystem
from bcre_mol.pipeline.surface import build_surface_problem, surface_grid
from bcre_mol.discretisation import SurfaceGrid
import bcre_mol.integrators.cvode as cvode

EXCHANGES = ("bcre", "boutreux", "alamino-prado", "thermodynamic")
VELOCITIES = ("constant", "descent")
ROLLINGS = ("conservative", "bcre")


def _system(exchange="bcre", velocity="descent", advection="muscl", rolling="conservative",
            edges=None, static=None, nx=7, ny=6, table=None, slope="upwind", **params):
    grid = SurfaceGrid(0.0, 1.0, 0.0, 1.2, nx, ny, table=table)
    edges = edges or dict(left="outflow", right="wall", bottom="inflow", top="outflow")
    static = static or {e: ("fixed", 0.1) if e in ("left", "top") else ("free", 0.0)
                        for e in edges}
    base = dict(v=0.7, v_y=0.4, mu=1.3, kappa=0.05, diffusion=0.02 if rolling == "bcre"
                else 0.0, rho_s=1.4)
    base.update(params)
    return SurfaceSystem(grid=grid, params=Parameters(**base), rolling=rolling,
                         exchange=exchange, velocity=velocity, advection=advection,
                         limiter="vanalbada", slope=slope, edges=edges, static=static,
                         inflow_flux=0.3)


def _state(system, seed=0):
    rng = np.random.default_rng(seed)
    X, Y = system.grid.mesh()
    R = 0.2 + 0.1 * rng.random(X.shape)
    S = 0.6 - 0.4 * X - 0.2 * Y + 0.05 * rng.random(X.shape)
    system.set_reference({"S": 0.9 * S})
    return system.pack({"R": R, "S": S}, {"Q_in": 0.1, "Q_out": 0.2, "Q_src": 0.3})


def _fd_jacobian(system, y, eps=1e-7):
    J = np.empty((y.size, y.size))
    for k in range(y.size):
        yp, ym = y.copy(), y.copy()
        yp[k] += eps
        ym[k] -= eps
        J[:, k] = (system(0.0, yp) - system(0.0, ym)) / (2 * eps)
    return J


@pytest.mark.parametrize("exchange,velocity,rolling",
                         list(itertools.product(EXCHANGES, VELOCITIES, ROLLINGS)))
def test_jacobian_matches_finite_differences(exchange, velocity, rolling):
    system = _system(exchange, velocity, rolling=rolling)
    y = _state(system)
    J = system.jacobian_matrix(0.0, y).toarray()
    Jfd = _fd_jacobian(system, y)
    assert np.abs(Jfd).max() > 1.0                      # the test sees real couplings
    np.testing.assert_allclose(J, Jfd, rtol=0, atol=1e-6 * np.abs(Jfd).max())


@pytest.mark.parametrize("advection,slope", [("upwind1", "upwind"), ("central", "central")])
def test_jacobian_other_schemes_and_table_and_periodic(advection, slope):
    X, Y = SurfaceGrid(0.0, 1.0, 0.0, 1.2, 7, 6).mesh()
    table = (X - 0.5) ** 2 + (Y - 0.6) ** 2 < 0.3
    system = _system("alamino-prado", "descent", advection=advection, slope=slope,
                     table=table, edges=dict(left="periodic", right="periodic",
                                             bottom="wall", top="outflow"))
    y = _state(system, seed=1)
    on = np.repeat(table.ravel(), 2)
    y[:2 * system.n][~on & (np.arange(2 * system.n) % 2 == 0)] = 0.0
    J = system.jacobian_matrix(0.0, y).toarray()
    Jfd = _fd_jacobian(system, y)
    np.testing.assert_allclose(J, Jfd, rtol=0, atol=1e-6 * np.abs(Jfd).max())


#: a table with rims along both axes and runs of one and two cells (beside the rim, at a
#: domain edge, across a periodic one), row j = 0 (y = 0) first; RAGGED_EDGES: the edges
#: that make its x edges periodic
RAGGED_TABLE = np.array([[1, 0, 0, 0, 1, 1, 0],
                         [1, 1, 1, 1, 1, 1, 1],
                         [0, 1, 0, 1, 1, 1, 1],
                         [0, 1, 1, 1, 1, 0, 0],
                         [1, 1, 0, 1, 1, 0, 0],
                         [1, 1, 1, 1, 1, 1, 1]], dtype=bool)
RAGGED_EDGES = dict(left="periodic", right="periodic", bottom="wall", top="outflow")


@pytest.mark.parametrize("periodic", [False, True])
def test_jacobian_on_a_ragged_table_with_muscl(periodic):
    """A table with rims along both axes, runs of one cell (beside the rim, at a domain
    edge and across a periodic one) and MUSCL faces: every mirrored value's partials
    reach the cells it is made of (tolerance as above)."""
    table, edges = RAGGED_TABLE, RAGGED_EDGES if periodic else None
    for exchange, velocity in (("alamino-prado", "descent"), ("bcre", "constant"),
                               ("thermodynamic", "descent")):
        system = _system(exchange, velocity, table=table, edges=edges)
        y = _state(system, seed=2)
        on = np.repeat(table.ravel(), 2)
        y[:2 * system.n][~on & (np.arange(2 * system.n) % 2 == 0)] = 0.0
        J = system.jacobian_matrix(0.0, y).toarray()
        Jfd = _fd_jacobian(system, y)
        np.testing.assert_allclose(J, Jfd, rtol=0, atol=1e-6 * np.abs(Jfd).max())


def _rim_or_edge(rim, swap, exchange, velocity, advection, slope="upwind", n=16, m=8):
    """The system on ``[0, 1] x [0, 1]`` with the table ``x < 0.75`` (``rim``: the rim on
    the face after 3/4 of the ``n`` cells), or on ``[0, 0.75] x [0, 1]`` with no table and
    that edge an outflow with the static phase fixed at the rim value; ``swap``: the same
    along ``y``."""
    k = 3 * n // 4
    cells, length = (n, m), (1.0 if rim else 0.75, 1.0)
    cells = cells if rim else (k, m)
    edges = dict(left="inflow", right="outflow", bottom="wall", top="outflow")
    static = dict(left=("free", 0.0), right=("free", 0.0) if rim else ("fixed", 0.0),
                  bottom=("free", 0.0), top=("fixed", 0.1))
    if swap:
        cells, length = cells[::-1], length[::-1]
        edges = dict(bottom="inflow", top="outflow", left="wall", right="outflow")
        static = dict(bottom=static["left"], top=static["right"], left=static["bottom"],
                      right=static["top"])
    grid = SurfaceGrid(0.0, length[0], 0.0, length[1], *cells)
    if rim:
        X, Y = grid.mesh()
        grid = SurfaceGrid(0.0, length[0], 0.0, length[1], *cells,
                           table=(Y if swap else X) < 0.75)
    p = Parameters(v=0.3 if swap else 0.7, v_y=0.7 if swap else 0.3, mu=1.3, kappa=0.05,
                   rho_s=1.4)
    return SurfaceSystem(grid=grid, params=p, rolling="conservative", exchange=exchange,
                         velocity=velocity, advection=advection, limiter="vanalbada",
                         slope=slope, edges=edges, static=static, inflow_flux=0.3)


@pytest.mark.parametrize("exchange,velocity", [("alamino-prado", "descent"),
                                               ("bcre", "constant"),
                                               ("thermodynamic", "descent")])
@pytest.mark.parametrize("advection", ["muscl", "upwind1", "central"])
@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("slope", ["upwind", "eno2"])
def test_a_rim_on_a_cell_face_is_a_domain_edge(exchange, velocity, advection, swap, slope):
    """The table ``x < 0.75`` (``y < 0.75``) has its rim on a cell face: on the table,
    the right-hand side, ``Q_out`` and the Jacobian equal those of the domain cut at the
    rim with an outflow edge fixed at the rim value there, exactly (the same operations
    on the same numbers: the rim's ghosts are the domain edge's, two of them with the
    ENO2 slope)."""
    a = _rim_or_edge(True, swap, exchange, velocity, advection, slope)
    b = _rim_or_edge(False, swap, exchange, velocity, advection, slope)
    on = a.grid.on_table
    rng = np.random.default_rng(5)
    Xb, Yb = b.grid.mesh()
    R = 0.2 + 0.1 * rng.random(Xb.shape)
    S = 0.6 - 0.4 * Xb - 0.2 * Yb + 0.05 * rng.random(Xb.shape)
    Ra, Sa = np.zeros(on.shape), np.zeros(on.shape)
    Ra[on], Sa[on] = R.ravel(), S.ravel()
    a.set_reference({"S": 0.9 * Sa})
    b.set_reference({"S": 0.9 * S})
    ya, yb = a.pack({"R": Ra, "S": Sa}), b.pack({"R": R, "S": S})
    cells = np.flatnonzero(on.ravel())
    rows = np.concatenate([np.stack([2 * cells, 2 * cells + 1], axis=1).ravel(),
                           2 * a.n + np.arange(3)])
    np.testing.assert_array_equal(a(0.0, ya)[rows], b(0.0, yb))
    Ja = a.jacobian_matrix(0.0, ya).toarray()
    np.testing.assert_array_equal(Ja[np.ix_(rows, rows)], b.jacobian_matrix(0.0, yb).toarray())
    assert not Ja[rows][:, np.setdiff1d(np.arange(a.size), rows)].any()
    da, db = a.diagnostics(ya), b.diagnostics(yb)
    assert list(da) == list(db) == ["v_x", "v_y", "E"]
    for name in da:
        np.testing.assert_array_equal(da[name].ravel()[cells], db[name].ravel())


@pytest.mark.slow
def test_a_shaped_table_grows_the_pile_of_the_domain_cut_at_its_rim():
    """``table-pile`` on the table ``x < 0.75`` of the unit square (16^2 cells, the rim on
    a face; to t = 2): mirror-symmetric about x = 0.375 and equal, row by row, to the
    pile on ``[0, 0.75] x [0, 1]`` with four outflow edges.  Both runs take CVODE's
    ``rtol = 1e-8`` on other norms (more unknowns on the table), so they agree to the
    solver's tolerance: asserted at 1e-6 of the field's size (measured 5e-8 for R, 2e-9
    for S; the mirror to round-off, 1e-15).  Before the rim was a face, R differed by
    0.1 of its size between mirrored cells."""
    base = load_config("table-pile").with_overrides({
        "grid.cells": [16, 16], "time.t_end": 2.0, "time.outputs": 2, "solver.rtol": 1e-8,
        "solver.atol": 1e-10})
    a = simulate(base.with_overrides({"grid.table": "x < 0.75"}))
    b = simulate(base.with_overrides({"grid.x_max": 0.75, "grid.cells": [12, 16]}))
    for name in ("R", "S"):
        A, B = a[name].values[-1], b[name].values[-1]
        scale = np.abs(B).max()
        assert scale > 0.1                                   # the pile has grown
        np.testing.assert_allclose(A[:, :12], A[:, 11::-1], rtol=0, atol=1e-6 * scale)
        np.testing.assert_allclose(A[:, :12], B, rtol=0, atol=1e-6 * scale)
        assert not A[:, 12:].any()
    assert float(np.abs(a.mass_error).max()) < 1e-11 * float(a.mass.max())


def _line_config(exchange, velocity, rolling, n=12):
    return load_config({
        "grid": {"x_min": 0.0, "x_max": 1.0, "cells": n},
        "model": {"exchange": exchange, "velocity": velocity, "rolling": rolling},
        "parameters": {"v": 0.8, "mu": 1.2, "kappa": 0.03, "rho_s": 1.3,
                       "diffusion": 0.02 if rolling == "bcre" else 0.0},
        "boundary": {"left": "inflow", "inflow_flux": 0.2, "right": "outflow",
                     "static_left": "free", "static_right": "fixed",
                     "static_right_value": 0.05},
        "initial": {"S": "0.8 - 0.5 * x + 0.02 * sin(7 * x)",
                    "R": "0.1 + 0.05 * cos(5 * x)"},
        "source": {"R": "0.1 * x"},
    })


def _surface_config(line_cfg, swap, top_bottom, ny=4):
    """The line's config on a strip ``ny`` cells (and 0.5) wide: along ``x`` with
    ``top_bottom`` edges at ``y``, or (``swap``) along ``y`` with them at ``x``."""
    d = line_cfg.to_dict()
    n = d["grid"]["cells"]
    b = d["boundary"]
    if not swap:
        d["grid"].update(cells=[n, ny], y_min=0.0, y_max=0.5)
        b.update(bottom=top_bottom, top=top_bottom)
        return load_config(d)
    d["grid"].update(cells=[ny, n], x_min=0.0, x_max=0.5, y_min=0.0, y_max=1.0)
    for lo, hi in (("left", "bottom"), ("right", "top")):
        for name in ("{}", "static_{}", "static_{}_value"):
            b[name.format(hi)] = b.pop(name.format(lo))
    b.update(left=top_bottom, right=top_bottom)
    d["parameters"]["v_y"], d["parameters"]["v"] = d["parameters"]["v"], 0.0
    for section in ("initial", "source"):
        for key, text in d[section].items():
            d[section][key] = re.sub(r"\bx\b", "y", text)
    return load_config(d)


@pytest.mark.parametrize("exchange,velocity,rolling",
                         list(itertools.product(EXCHANGES, VELOCITIES, ROLLINGS)))
@pytest.mark.parametrize("swap", [False, True])
def test_reduction_to_the_line_rhs(exchange, velocity, rolling, swap):
    """Data independent of y (x): every row (column) has the right-hand side of the line."""
    line_cfg = _line_config(exchange, velocity, rolling)
    line = build_system(line_cfg, grid_of(line_cfg))
    x = line.grid.centres
    R = 0.1 + 0.05 * np.cos(5 * x)
    S = 0.8 - 0.5 * x + 0.02 * np.sin(7 * x)
    line.set_reference({"S": S})
    f1 = line(0.0, line.pack({"R": R, "S": S}))
    for top_bottom in ("periodic", "wall"):
        surf_cfg = _surface_config(line_cfg, swap, top_bottom)
        problem = build_surface_problem(surf_cfg)
        system = problem.system
        f2 = system(0.0, problem.y0)
        shape = problem.grid.shape
        for field in (0, 1):
            got = f2[field:2 * system.n:2].reshape(shape)
            got = got.T if swap else got
            for row in got:
                np.testing.assert_allclose(row, f1[field:2 * line.n:2], rtol=0,
                                           atol=1e-12 * np.abs(f1).max())
        width = 0.5
        Q1 = f1[2 * line.n:]                 # Q_out, Q_in, Q_src per unit width
        np.testing.assert_allclose(f2[2 * system.n:], Q1 * width, rtol=1e-12, atol=1e-14)


@pytest.mark.slow
@pytest.mark.parametrize("swap", [False, True])
def test_reduction_to_the_line_run(swap):
    line_cfg = _line_config("alamino-prado", "descent", "conservative").with_overrides(
        {"time.t_end": 0.5, "time.outputs": 3, "solver.rtol": 1e-8, "solver.atol": 1e-10})
    ds1 = simulate(line_cfg)
    ds2 = simulate(_surface_config(line_cfg, swap, "periodic"))
    for name in ("R", "S"):
        a = ds2[name].values[-1]
        a = a.T if swap else a
        ref = ds1[name].values[-1]
        for row in a:
            np.testing.assert_allclose(row, ref, rtol=0, atol=1e-5 * np.abs(ref).max())


def _mass_config(edges, table=None, rolling="conservative"):
    grid = {"x_min": 0.0, "x_max": 1.0, "y_min": 0.0, "y_max": 1.0, "cells": [10, 9]}
    if table:
        grid["table"] = table
    return {
        "grid": grid,
        "model": {"exchange": "alamino-prado", "velocity": "constant", "rolling": rolling},
        "parameters": {"v": 0.6, "v_y": -0.5, "rho_s": 1.5 if rolling == "bcre" else 1.0},
        "boundary": {**edges, "inflow_flux": 0.2 if "inflow" in edges.values() else 0.0,
                     "static_left": "fixed", "static_bottom": "fixed"},
        "initial": {"S": "0.4 - 0.2 * x + 0.1 * y", "R": "0.2 * exp(-10 * ((x - 0.5)**2 + "
                    "(y - 0.5)**2))"},
        "source": {"R": "0.05 * (1 + x)"},
        "time": {"t_end": 1.0, "outputs": 3},
    }


@pytest.mark.parametrize("edges,table", [
    (dict(left="outflow", right="outflow", bottom="outflow", top="outflow"), None),
    (dict(left="inflow", right="wall", bottom="periodic", top="periodic"), None),
    (dict(left="periodic", right="periodic", bottom="inflow", top="outflow"), None),
    (dict(left="wall", right="inflow", bottom="wall", top="inflow"), None),
    (dict(left="wall", right="wall", bottom="wall", top="wall"),
     "(x - 0.5)**2 + (y - 0.5)**2 < 0.16"),
    (dict(left="periodic", right="periodic", bottom="periodic", top="periodic"),
     "abs(x - 0.5) + abs(y - 0.5) < 0.45"),
])
def test_mass_balance_at_round_off(edges, table):
    ds = simulate(_mass_config(edges, table))
    assert ds["R"].dims == ("t", "y", "x")
    moved = float(np.abs(ds.outflow).max() + np.abs(ds.inflow).max() + ds.source.max())
    assert moved > 1e-3                                # something crossed the balance
    assert float(np.abs(ds.mass_error).max()) < 1e-11 * float(ds.mass.max())


@pytest.mark.parametrize("edges,table", [
    (dict(left="outflow", right="outflow", bottom="outflow", top="outflow"), None),
    (dict(left="periodic", right="periodic", bottom="inflow", top="outflow"), None),
    (dict(left="wall", right="wall", bottom="wall", top="wall"),
     "(x - 0.5)**2 + (y - 0.5)**2 < 0.16"),
])
def test_line_relaxation_and_sparse_lu_precondition_the_same_run(edges, table):
    """Only GMRES' preconditioner differs, so both runs meet the same tolerances: the
    fields agree to ~10 rtol of their size (rtol = 1e-7 here), the steps within a
    quarter.  The line relaxation is what ``auto`` picks on a surface (BDF's runs)."""
    base = load_config(_mass_config(edges, table)).with_overrides(
        {"solver.rtol": 1e-7, "solver.atol": 1e-10, "solver.method": "bdf"})
    runs = {kind: simulate(base.with_overrides({"solver.preconditioner": kind}))
            for kind in ("lines", "lu")}
    auto = simulate(base)
    assert auto.attrs["preconditioner"] == "lines"
    assert runs["lu"].attrs["preconditioner"] == "lu"
    assert runs["lines"].attrs["preconditioner_solves"] > runs["lines"].attrs["steps"]
    for name in ("R", "S"):
        a, b = runs["lines"][name].values, runs["lu"][name].values
        assert np.abs(a - b).max() <= 1e-6 * max(np.abs(b).max(), 1.0)
        assert np.array_equal(auto[name].values, a)
    s1, s2 = runs["lines"].attrs["steps"], runs["lu"].attrs["steps"]
    assert abs(s1 - s2) <= 0.25 * s2
    assert float(np.abs(runs["lines"].mass_error).max()) < 1e-11 * float(
        runs["lines"].mass.max())


def test_bcre_rolling_breaks_the_balance_on_a_surface():
    ds = simulate(_mass_config(dict(left="wall", right="wall", bottom="wall", top="wall"),
                               rolling="bcre"))
    assert float(np.abs(ds.mass_error).max()) > 1e-4


HK = {
    "grid": {"x_min": 0.0, "x_max": 1.0, "y_min": 0.0, "y_max": 1.0, "cells": [16, 16]},
    "model": {"exchange": "bcre", "velocity": "descent"},
    "parameters": {"gamma": 1.0, "mu": 1.0, "rho_s": 1.0, "rho_r": 1.0, "kappa": 0.0,
                   "tan_theta_r": 0.5},
    "boundary": {e: "outflow" for e in ("left", "right", "bottom", "top")}
    | {f"static_{e}": "fixed" for e in ("left", "right", "bottom", "top")},
    "initial": {"S": "0", "R": "0"},
    "source": {"R": "1.0"},
    "time": {"t_end": 20.0, "outputs": 2},
}


def hk_errors(ds, a=0.5, f=1.0):
    """Mean and max errors of the late-time pile against the exact Hadeler-Kuttler
    steady state on the unit square (docs/model.md, "Surfaces")."""
    X, Y = np.meshgrid(ds.x.values, ds.y.values)
    ex, ey = np.minimum(X, 1 - X), np.minimum(Y, 1 - Y)
    d = np.minimum(ex, ey)
    m = np.where(ey <= ex, ex, ey)
    S_exact, R_exact = a * d, f * (m - d) / a
    eS = np.abs(ds.S.values[-1] - S_exact)
    eR = np.abs(ds.R.values[-1] - R_exact)
    return eS.mean(), eS.max(), eR.mean(), eR.max()


@pytest.mark.slow
def test_hadeler_kuttler_pile_converges_to_the_exact_steady_state():
    e16 = hk_errors(simulate(HK))
    cfg32 = load_config(HK).with_overrides({"grid.cells": [32, 32]})
    e32 = hk_errors(simulate(cfg32))
    assert e32[0] < 0.4 * e16[0] and e32[2] < 0.4 * e16[2]      # mean errors: order ~2
    assert e32[1] < 0.7 * e16[1] and e32[3] < 0.7 * e16[3]      # max errors: order ~1
    assert e32[0] < 2 * 4e-4 and e32[2] < 2 * 1.5e-2            # measured, margin 2


def hk_steps(cells: int, **solver) -> tuple[int, int, float]:
    """Steps of the Hadeler-Kuttler pile on ``cells^2`` cells with BDF: all of them, those
    taken after ``t = 10`` (the pile at rest) and the largest step."""
    cfg = load_config(HK).with_overrides(
        {"grid.cells": [cells, cells], "solver.method": "bdf"}
        | {f"solver.{k}": v for k, v in solver.items()})
    times = []
    ds = run(cfg, notify=None, progress=lambda t, steps: times.append(t))
    t = np.array(times)
    return int(ds.attrs["steps"]), int(np.count_nonzero(t > 10.0)), float(np.diff(t).max())


def test_the_step_of_a_pile_at_rest_grows():
    """GMRES solving only to CVODE's default tolerance left an error in every Newton
    correction that kept the local-error estimate above the level at which BDF5 lengthens
    its step: the step froze at its transient size (``cvode.LINEAR_TOLERANCE``)."""
    steps, late, h_max = hk_steps(32, rtol=1e-7)
    assert late <= 30 and h_max > 0.5, (steps, late, h_max)


@pytest.mark.slow
def test_a_tighter_tolerance_costs_the_steps_accuracy_asks_for():
    default, late, _ = hk_steps(64)                         # rtol 1e-6: the default
    loose, _, _ = hk_steps(64, rtol=1e-5)
    assert default <= 10 ** (1 / 3) * loose and late <= 30, (default, loose, late)


@pytest.mark.slow
def test_at_cvodes_own_linear_tolerance_the_step_freezes(monkeypatch):
    """The defect the two tests above guard against, reproduced: they would fail."""
    monkeypatch.setattr(cvode, "LINEAR_TOLERANCE", cvode.CVLS_EPLIN)
    steps, late, h_max = hk_steps(32, rtol=1e-7)
    assert late > 30 and h_max < 0.5, (steps, late, h_max)


@pytest.mark.parametrize("override,key", [
    ({"grid.cells": [2, 8]}, "grid.cells"),
    ({"grid.cells": [8, 8.5]}, "grid.cells"),
    ({"grid.cells": [8, 8, 8]}, "grid.cells"),
    ({"grid.y_min": 1.0, "grid.y_max": 0.0}, "grid.y_max"),
    ({"grid.table": "x - 5"}, "grid.table"),
    ({"grid.table": "sqrt(x - 0.5)"}, "grid.table"),
    ({"grid.table": "__import__('os') < 1"}, "grid.table"),
    ({"grid.table": "x > 5"}, "grid.table"),
    ({"model.velocity": "gradient"}, "model.velocity"),
    ({"boundary.bottom": "periodic"}, "boundary.bottom"),
    ({"solver.linear_solver": "band"}, "solver.linear_solver"),
    ({"solver.linear_solver": "sparse", "solver.preconditioner": "lines"},
     "solver.preconditioner"),
    ({"grid.cells": [100000, 100000]}, "grid.cells"),
])
def test_bad_surface_input_is_one_line(override, key):
    with pytest.raises(ConfigError) as info:
        cfg = load_config(HK).with_overrides(override)
        simulate(cfg)
    text = str(info.value)
    assert key in text and "\n" not in text


def test_surface_keys_are_refused_on_a_line():
    for override in ({"grid.y_min": 0.0}, {"boundary.top": "wall"},
                     {"grid.table": "x < 1"}, {"solver.preconditioner": "lines"}):
        with pytest.raises(ConfigError, match="only on a surface"):
            load_config({}).with_overrides(override)


@pytest.mark.slow
def test_restart_across_dimensions_is_refused(tmp_path):
    line = tmp_path / "line.nc"
    surface = tmp_path / "surface.nc"
    run(load_config({"grid": {"cells": 20}, "time": {"t_end": 0.1, "outputs": 2}}),
        output=line, notify=None)
    cfg = load_config(HK).with_overrides({"grid.cells": [6, 5], "time.t_end": 0.1})
    run(cfg, output=surface, notify=None)
    with pytest.raises(ConfigError, match="made on a line"):
        simulate(cfg.with_overrides({"initial.from": str(line)}))
    with pytest.raises(ConfigError, match="made on a surface"):
        simulate(load_config({"grid": {"cells": 20}, "initial": {"from": str(surface)},
                              "time": {"t_end": 0.2}}))
    again = simulate(cfg.with_overrides({"initial.from": str(surface), "time.t_end": 0.2}))
    assert float(again.t[0]) == pytest.approx(0.1)


def test_table_mask_from_the_expression():
    cfg = load_config(HK).with_overrides({"grid.cells": [20, 20],
                                          "grid.table": "(x - 0.5)**2 + (y - 0.5)**2 < 0.16"})
    grid = surface_grid(cfg)
    X, Y = grid.mesh()
    np.testing.assert_array_equal(grid.on_table, (X - 0.5) ** 2 + (Y - 0.5) ** 2 < 0.16)


def test_surface_output_is_cf_clean(tmp_path):
    """The IOOS compliance checker (CF 1.10) finds no error or warning in a surface file,
    written by the command line, whose fields are on (t, y, x) with both edges."""
    out = tmp_path / "table.nc"
    assert main(["run", "table-pile", "-o", str(out), "--quiet", "--set",
                 "grid.cells=[6, 5]", "--set", "time.t_end=0.2", "--set",
                 "time.outputs=3"]) == 0
    ds = xr.load_dataset(out)
    assert ds["R"].dims == ("t", "y", "x") and ds["v_y"].dims == ("t", "y", "x")
    assert ds["x_edges"].size == 7 and ds["y_edges"].size == 6
    bad = [f for f in cf_findings(out) if f[0] in (ERROR, WARNING)]
    assert bad == []


def cone_metrics(ds, a=0.5, r0=0.45, xc=0.5, yc=0.5):
    """Mean error against the cone ``a (r0 - r)`` on the table, and the anisotropy: the
    spread (max - min) over 16 angular sectors of the fitted slope ``-dS/dr`` (for
    ``0.05 < r < 0.38``), relative to ``a``."""
    X, Y = np.meshgrid(ds.x.values, ds.y.values)
    r, th = np.hypot(X - xc, Y - yc), np.arctan2(Y - yc, X - xc)
    on = ds.table.values == 1
    S = ds.S.values[-1]
    sel = on & (r > 0.05) & (r < 0.38)
    slopes = []
    for k in range(16):
        lo = -np.pi + k * np.pi / 8
        m = sel & (th >= lo) & (th < lo + np.pi / 8)
        slopes.append(-np.polyfit(r[m], S[m], 1)[0])
    return float(np.abs(S - a * (r0 - r))[on].mean()), (max(slopes) - min(slopes)) / a


@pytest.mark.slow
def test_round_table_grows_a_cone_whose_error_shrinks_with_the_grid():
    """Measured with the rim at its crossings of the lines between centres (the
    ghost-fluid static phase): 24^2 cells error 2.07e-3, anisotropy 6.7e-3; 48^2 cells
    1.11e-3, 1.11e-2 (96^2: 5.4e-4, 7.6e-3).  With the rim on the table cells' faces
    (the staircase) they were 3.4e-3, 1.4e-2; 2.3e-3, 8.6e-3 (96^2: 1.1e-3, 6.9e-3).
    The anisotropy (the spread of the fitted flank slopes over 16 sectors) is that of
    the first-order Hamiltonian, ~1 % on these grids and not monotone in the grid.
    Asserted: the error shrinks by at least 1.7x when dx halves (order 1), the 48^2
    error stays below twice its measured value, the anisotropy below 1.5e-2 on both."""
    e = [cone_metrics(simulate(load_config("round-table").with_overrides(
        {"grid.cells": [n, n], "time.outputs": 2, "numerics.slope": "upwind"})))
         for n in (24, 48)]
    assert e[1][0] < e[0][0] / 1.7 and e[1][0] < 2 * 1.11e-3
    assert e[0][1] < 1.5e-2 and e[1][1] < 1.5e-2


@pytest.mark.slow
def test_sweep_of_a_surface_equals_the_runs_made_serially(dask_client, tmp_path):
    """A sweep's members on a surface are the ordinary runs (bitwise: same code, same
    inputs, one thread per worker)."""
    cfg = load_config(HK).with_overrides({"grid.cells": [6, 5], "time.t_end": 0.5,
                                          "time.outputs": 3})
    tree = sweep(cfg, {"parameters.tan_theta_r": [0.4, 0.6]}, client=dask_client,
                 output=tmp_path / "s.nc", progress=False)
    assert np.all(tree.dataset["status"].values == "ok")
    for a in (0.4, 0.6):
        got = member(tree, **{"parameters.tan_theta_r": a})
        serial = simulate(cfg.with_overrides({"parameters.tan_theta_r": a}))
        assert got["R"].dims == ("t", "y", "x")
        np.testing.assert_array_equal(got["S"].values, serial["S"].values)


def test_a_stopped_surface_run_keeps_its_fields(tmp_path):
    """A monitor that stops the run after a few steps (as a signal does): the partial
    result, on (t, y, x), is returned with the error and written to the output."""
    cfg = load_config(HK).with_overrides({"grid.cells": [6, 5], "time.t_end": 5.0})
    out = tmp_path / "stopped.nc"
    with pytest.raises(IntegrationError) as info:
        run(cfg, output=out, notify=None, monitor=lambda t, steps, snapshot: steps >= 5)
    ds = info.value.dataset
    assert ds.attrs["status"] == "interrupted" and ds["S"].dims == ("t", "y", "x")
    assert 0.0 < float(ds.t[-1]) < 5.0
    back = xr.load_dataset(out)
    assert back.attrs["status"] == "interrupted" and back["R"].shape == ds["R"].shape


@pytest.mark.slow
def test_plot_and_animate_a_surface(tmp_path):
    """bcre-mol plot draws maps and a 3-D view of a surface; animate plays the maps."""
    ds = simulate(load_config(HK).with_overrides({"grid.cells": [6, 5], "time.t_end": 0.5,
                                                  "time.outputs": 3,
                                                  "grid.table": "x < 0.8"}))
    png = plot_dataset(ds, tmp_path / "s.png")
    gif = animate_dataset(ds, tmp_path / "s.gif", frames=2)
    assert png.stat().st_size > 10_000 and gif.stat().st_size > 1_000
    assert main(["plot", str(_written(ds, tmp_path)), "-o", str(tmp_path / "c.png")]) == 0


def _written(ds, folder):
    return write_netcdf(ds, folder / "s.nc")

