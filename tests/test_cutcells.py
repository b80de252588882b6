"""The table's rim where its expression puts it: crossings, volume fractions, the
ghost-fluid static phase at the rim, and what they do to the round table.

Tolerances (each says why):

* Crossings: 60 bisections of a segment of one cell width leave 2^-60 of it; the
  predicate's own round-off near the rim is ~1e-16 of the coordinates: ``1e-12`` of a
  cell width leaves four orders of margin.
* Volume fractions: each cut cell is sampled on 32 x 32 sub-cells, so its fraction is
  off by less than ~1/32 of a cell for a rim straight on the scale of a cell; over the
  ~140 cut cells of a disc on 48^2 the errors partly cancel (measured: 1.0e-4 of the
  disc's area); asserted below 2e-3 of the area, the bound with no cancellation.
* Jacobian: as in ``tests/test_surface.py``: central differences, ``atol = 1e-6``
  relative to the largest entry; the rim's partials are of size ``1 / (theta dx)``, a
  wrong weight is off by O(1) of them.
* A rim on cell faces: the crossings snap to the face (``theta = 1/2``), the ghost-fluid
  weights are then exactly the mirror of a fixed edge, so the right-hand side is equal
  bit for bit to that of the table without crossings.
* Mass balance: the rim changes no flux's form, only the static phase's ghost values
  and the cells' areas (the cut cells off the table merged into a neighbour on it):
  round-off, ``1e-10`` of the rain (sums of ~10^3 terms over ~10^2 steps; measured
  7e-12).  The rain falls on the table's area, the sum of the merged areas: within the
  volume fractions' ``2e-3`` of it.
* The disc, with ``numerics.slope = "upwind"`` (the default; the example takes
  ``eno2``, measured in ``tests/test_eno.py``), as the square's below: errors
  against the exact steady state (the cone ``S = a (rho - r)``, the rolling layer ``R =
  f r / (2 a)``) measured on 24^2 / 48^2 / 96^2: mean error of ``R`` 2.9e-2 / 2.3e-2 /
  1.55e-2, max ``R`` 0.481 / 0.473 / 0.470 (exact 0.45), mean
  error of ``S`` 2.07e-3 / 1.11e-3 / 5.4e-4.  With the rim on the table cells' faces
  (the staircase) they were 7.4e-2 / 8.9e-2 / 6.1e-2, 0.78 / 1.61 / 1.50 and 3.4e-3 /
  2.3e-3 / 1.1e-3.  Asserted: max ``R`` within 10 % of the exact rim value at 96^2, the
  mean error of ``R`` shrinking by 1.3x from 48^2 to 96^2 (measured 1.49x; it is set in
  the interior by the first-order Hamiltonian's cone, not at the rim), the error of
  ``S`` by 1.7x per halving (measured 1.87x and 2.04x: order 1).
* Straight rims: the square of half-side 0.3 turned by 0, 30 and 45 degrees, whose
  steady state is the hip roof ``S = a d`` (``d`` the distance to the nearest side) with
  ``R = f ||u| - |w|| / a`` (``u, w`` the coordinates along the square's axes: the rain
  collected along a descent line from the ridge).  Measured mean errors of ``S`` on 24^2
  / 48^2 / 96^2: 1.13e-3 / 3.06e-4 / 7.4e-5 at 0 degrees, 2.39e-4 / 7.5e-5 / 3.6e-5 at 30,
  round-off at 45 (the ridges lie on the grid's diagonals' cell centres: the discrete
  pile is exact); of ``R``: 3.2e-2 / 1.15e-2 / 2.3e-3, 2.3e-2 / 8.1e-3 / 3.3e-3 and 2.3e-2 /
  7.9e-3 / 2.7e-3.  Asserted on 24^2 and 48^2: the error of ``S`` shrinking by 2.8x
  (order 1.5; measured 3.7x and 3.2x) or below 1e-9 (round-off of ~10^3 steps), that of
  ``R`` by 2.3x (order 1.2; measured 2.8x, 2.9x, 2.8x).
"""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from test_surface import _fd_jacobian

from bcre_mol import simulate
from bcre_mol.cli import main
from bcre_mol.config.schema import ConfigError, load_config
from bcre_mol.discretisation import SurfaceGrid
from bcre_mol.discretisation.cutcells import (THETA_MIN, VOLUME_MIN, cell_volumes,
                                              ghost_fluid_weights, rim_crossings,
                                              volume_fractions)
from bcre_mol.laws.parameters import Parameters
from bcre_mol.models.surface.system import SurfaceSystem
from bcre_mol.pipeline.surface import surface_grid

RHO, A, F = 0.45, 0.5, 1.0
DISC = "(x - 0.5)**2 + (y - 0.5)**2 < 0.2025"
DISC_NUMERIC = "0.45 - sqrt((x - 0.5)**2 + (y - 0.5)**2)"


def _disc(x, y):
    return (x - 0.5) ** 2 + (y - 0.5) ** 2 < RHO ** 2


def _grid(n):
    return SurfaceGrid(0.0, 1.0, 0.0, 1.0, n, n)


def test_crossings_of_a_disc_are_where_the_circle_crosses_the_lines_between_centres():
    g = _grid(20)
    x, y = g.axes[0].centres, g.axes[1].centres
    X, Y = g.mesh()
    on = _disc(X, Y)
    theta = rim_crossings(x, y, on, _disc)
    dx = g.dx
    found = 0
    for axis in range(2):
        for side, sgn in ((0, -1), (1, 1)):
            t = theta[axis, side]
            cut = np.isfinite(t)
            found += cut.sum()
            # the exact crossing of the circle on the segment from the centre outward
            u, w = (X[cut] - 0.5, Y[cut] - 0.5) if axis == 0 else (Y[cut] - 0.5, X[cut] - 0.5)
            s = (-sgn * u + np.sqrt(RHO ** 2 - w ** 2)) / dx      # the root with s > 0
            np.testing.assert_allclose(t[cut], s, rtol=0, atol=1e-12)
            assert np.all((t[cut] > 0) & (t[cut] <= 1))
    assert found > 40                              # the test sees the whole rim
    assert np.all(np.isnan(theta[:, :, ~on]))      # nothing off the table


def test_the_numeric_and_the_boolean_disc_give_the_same_table_and_crossings():
    cfgs = [load_config("round-table").with_overrides({"grid.table": t, "grid.cells": [30, 30]})
            for t in (DISC, DISC_NUMERIC)]
    a, b = (surface_grid(c) for c in cfgs)
    np.testing.assert_array_equal(a.on_table, b.on_table)
    np.testing.assert_allclose(np.nan_to_num(a.rim, nan=-1), np.nan_to_num(b.rim, nan=-1),
                               rtol=0, atol=1e-12)


def test_volume_fractions_of_a_disc_give_its_area():
    g = _grid(48)
    X, Y = g.mesh()
    kappa = volume_fractions(g.axes[0].edges, g.axes[1].edges, _disc(X, Y), _disc)
    assert np.all((kappa >= 0) & (kappa <= 1))
    cut = (kappa > 0) & (kappa < 1)
    assert cut.sum() > 100
    area = kappa.sum() * g.area
    assert abs(area - np.pi * RHO ** 2) < 2e-3 * np.pi * RHO ** 2


def test_cell_volumes_merge_the_cut_cells_off_the_table_into_a_neighbour():
    on = np.array([[0, 0, 0, 0], [0, 1, 1, 0], [0, 1, 0, 0], [0, 0, 0, 0]], bool)
    kappa = np.zeros(on.shape)
    kappa[on] = (1.0, 0.6, 0.05)
    kappa[0, 1], kappa[1, 3], kappa[3, 3] = 0.2, 0.3, 0.4   # cut, off the table
    kappa[2, 2] = 0.1                                        # beside two table cells
    vol = cell_volumes(kappa, on)
    assert vol[1, 1] == 1.0 + 0.2                   # (0, 1) goes to its neighbour below
    assert vol[1, 2] == pytest.approx(0.6 + 0.3 + 0.1)   # the larger of two neighbours
    assert vol[2, 1] == VOLUME_MIN                  # bounded below
    assert vol[3, 3] == 0.0 and np.all(vol[~on] == 0.0)   # no table neighbour: not held
    assert vol.sum() == pytest.approx(kappa.sum() - 0.4 + VOLUME_MIN - 0.05)


def test_ghost_fluid_weights_are_the_mirror_on_the_face_and_bounded_near_the_centre():
    w, c = ghost_fluid_weights(np.array([0.5, 1.0, 0.25, 1e-6]), 0.3)
    assert (w[0], c[0]) == (-1.0, 0.6)             # the mirror of a fixed edge, exactly
    assert (w[1], c[1]) == (0.0, 0.3)              # the rim at the next centre
    np.testing.assert_allclose((w[2], c[2]), (-3.0, 1.2))
    np.testing.assert_allclose((w[3], c[3]), (1 - 1 / THETA_MIN, 0.3 / THETA_MIN))


def _system(grid, advection="muscl"):
    edges = {e: "outflow" for e in ("left", "right", "bottom", "top")}
    return SurfaceSystem(grid=grid, params=Parameters(mu=1.0, kappa=0.03, tan_theta_r=0.5),
                         rolling="conservative", exchange="bcre", velocity="descent",
                         advection=advection, limiter="vanalbada", slope="upwind",
                         edges=edges, static={e: ("fixed", 0.0) for e in edges})


def _state(system, seed=1):
    rng = np.random.default_rng(seed)
    X, Y = system.grid.mesh()
    r = np.hypot(X - 0.5, Y - 0.5)
    on = system.grid.on_table
    R = np.where(on, 0.2 + 0.1 * rng.random(X.shape), 0.0)
    S = np.where(on, 0.5 * (RHO - r) + 0.02 * rng.random(X.shape), 0.0)
    return system.pack({"R": R, "S": S}, {"Q_in": 0.0, "Q_out": 0.1, "Q_src": 0.2})


@pytest.mark.parametrize("advection", ["muscl", "upwind1"])
def test_jacobian_with_the_rim_at_its_crossings_matches_finite_differences(advection):
    cfg = load_config("round-table").with_overrides(
        {"grid.cells": [11, 11], "grid.table": "(x - 0.47)**2 + (y - 0.52)**2 < 0.35**2"})
    grid = surface_grid(cfg)
    theta = grid.rim[np.isfinite(grid.rim)]
    assert theta.min() < THETA_MIN < 0.5 < theta.max()     # bounded, and off the face
    system = _system(grid, advection)
    y = _state(system)
    J = system.jacobian_matrix(0.0, y).toarray()
    Jfd = _fd_jacobian(system, y)
    assert np.abs(Jfd).max() > 1.0
    np.testing.assert_allclose(J, Jfd, rtol=0, atol=1e-6 * np.abs(Jfd).max())


def test_a_rim_on_cell_faces_gives_the_table_without_crossings_bit_for_bit():
    cfg = load_config("round-table").with_overrides({"grid.cells": [16, 12],
                                                     "grid.table": "x < 0.75"})
    grid = surface_grid(cfg)
    theta = grid.rim[np.isfinite(grid.rim)]
    assert theta.size == 12 and np.all(theta == 0.5)
    bare = SurfaceGrid(grid.x_min, grid.x_max, grid.y_min, grid.y_max, grid.nx, grid.ny,
                       table=grid.table)
    a, b = _system(grid), _system(bare)
    y = _state(a)
    np.testing.assert_array_equal(a(0.0, y), b(0.0, y))
    # and a crossing off the face changes the numbers (the check above can fail)
    moved = grid.rim.copy()
    moved[np.isfinite(moved)] = 0.3
    c = _system(SurfaceGrid(grid.x_min, grid.x_max, grid.y_min, grid.y_max, grid.nx,
                            grid.ny, table=grid.table, rim=moved))
    assert np.abs(c(0.0, y) - a(0.0, y)).max() > 1e-3


def _disc_errors(n):
    ds = simulate(load_config("round-table").with_overrides(
        {"grid.cells": [n, n], "time.outputs": 2, "numerics.slope": "upwind"}))
    X, Y = np.meshgrid(ds.x.values, ds.y.values)
    r = np.hypot(X - 0.5, Y - 0.5)
    on = ds.table.values == 1
    R, S = ds.R.values[-1], ds.S.values[-1]
    return dict(R=float(np.abs(R - F * r / (2 * A))[on].mean()), maxR=float(R[on].max()),
                S=float(np.abs(S - A * (RHO - r))[on].mean()),
                balance=float(np.abs(ds.mass_error).max() / ds.source.values[-1]),
                kappa=ds.table_fraction.values,
                rained=float(ds.source.values[-1] / (ds.t.values[-1] - ds.t.values[0])))


def test_the_round_table_converges_to_the_cone_and_its_rolling_layer():
    e24, e48, e96 = (_disc_errors(n) for n in (24, 48, 96))
    exact = F * RHO / (2 * A)
    assert abs(e96["maxR"] - exact) < 0.1 * exact
    assert e96["R"] < e48["R"] / 1.3
    assert e48["S"] < e24["S"] / 1.7 and e96["S"] < e48["S"] / 1.7
    assert max(e["balance"] for e in (e24, e48, e96)) < 1e-10
    kappa = e48["kappa"]                            # the output's fractions
    assert abs(kappa.sum() / 48 ** 2 - np.pi * RHO ** 2) < 2e-3 * np.pi * RHO ** 2
    for e in (e24, e48, e96):                       # the rain falls on the disc's area
        assert abs(e["rained"] / F - np.pi * RHO ** 2) < 2e-3 * np.pi * RHO ** 2


def _square_errors(n, degrees):
    c, s = float(np.cos(np.radians(degrees))), float(np.sin(np.radians(degrees)))
    u, w = f"((x - 0.5) * {c!r} + (y - 0.5) * {s!r})", f"((y - 0.5) * {c!r} - (x - 0.5) * {s!r})"
    ds = simulate(load_config("round-table").with_overrides(
        {"grid.cells": [n, n], "grid.table": f"0.3 - maximum(abs({u}), abs({w}))",
         "time.outputs": 2, "numerics.slope": "upwind"}))
    X, Y = np.meshgrid(ds.x.values - 0.5, ds.y.values - 0.5)
    U, W = np.abs(X * c + Y * s), np.abs(Y * c - X * s)
    on = ds.table.values == 1
    R, S = ds.R.values[-1], ds.S.values[-1]
    return (float(np.abs(S - A * (0.3 - np.maximum(U, W)))[on].mean()),
            float(np.abs(R - F * np.abs(U - W) / A)[on].mean()))


@pytest.mark.parametrize("degrees", [0.0, 30.0, 45.0])
def test_a_straight_rim_at_any_angle_gives_the_planar_faces_of_the_hip_roof(degrees):
    (s24, r24), (s48, r48) = (_square_errors(n, degrees) for n in (24, 48))
    assert s48 < s24 / 2.8 or max(s24, s48) < 1e-9, (s24, s48)
    assert r48 < r24 / 2.3, (r24, r48)


@pytest.mark.parametrize("table", [
    "minimum(0.45 - sqrt((x - 0.5)**2 + (y - 0.5)**2), sqrt((x - 0.5)**2 + (y - 0.5)**2) - 0.2)",
    "minimum(maximum(0.2 - sqrt((x - 0.25)**2 + (y - 0.5)**2), 0.2 - sqrt((x - 0.75)**2 + "
    "(y - 0.5)**2)), 1) + where(abs(y - 0.5) < 0.03, 1, 0)",
    "0.02 - abs(y - 0.51)",
], ids=["annulus", "neck", "sliver"])
def test_odd_tables_run_with_the_balance_at_round_off(table):
    ds = simulate(load_config("round-table").with_overrides(
        {"grid.cells": [24, 24], "grid.table": table, "time.t_end": 2.0,
         "time.outputs": 3}))
    on = ds.table.values == 1
    assert 0 < on.sum() < on.size
    assert np.all(np.isfinite(ds.R.values)) and ds.R.values.min() > -1e-8
    assert float(np.abs(ds.mass_error).max()) < 1e-10 * float(ds.source.values[-1])


@pytest.mark.parametrize("table,says", [
    ("x - 5", "no cell"),
    ("log(x - 0.5)", "not finite"),
])
def test_a_bad_table_is_one_line_exit_2_and_nothing_written(table, says, tmp_path, capsys):
    out = tmp_path / "out.nc"
    code = main(["run", "round-table", "-o", str(out), "--set", f"grid.table={table!r}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    assert len(err) == 1 and "grid.table" in err[0] and says in err[0]
    with pytest.raises(ConfigError, match="grid.table"):
        surface_grid(load_config("round-table").with_overrides({"grid.table": table}))
