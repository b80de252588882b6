"""Studies on Dask (bcre_mol.studies): sweeps and convergence, with real worker
processes (the two-worker LocalCluster of the test run, ``dask_client``)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

import bcre_mol
from bcre_mol.cli import main
from bcre_mol.config.schema import load_config
from bcre_mol.errors import ConfigError
from bcre_mol.studies import converge, member, parse_vary, plan_sweep, read_sweep, sweep
from bcre_mol.studies import convergence as convergence_module
from bcre_mol.studies.convergence import (
    compare_cells,
    error_norms,
    format_table,
    observed_orders,
    restrict,
    richardson,
)
from bcre_mol.studies.engine import Outcome
from bcre_mol.studies.functionals import FUNCTIONALS, cell_measure
from bcre_mol.studies.sweeps import _tree, split_values, write_sweep

#: a member of ~0.05 s: the default example, coarse and short
SMALL = {"grid": {"cells": 60}, "time": {"t_end": 0.5, "outputs": 3}}
SMALL_TOML = """
[grid]
cells = 60
[time]
t_end = 0.5
outputs = 3
"""
#: a smooth periodic case (the paper's model, MC + FBE2, with curvature); central dS/dx
#: because the default Godunov |dS/dx| is first order by design
SMOOTH = {
    "grid": {"x_max": 1.0},
    "parameters": {"gamma": 1.0, "kappa": 0.01, "xi": 0.2},
    "boundary": {"left": "periodic", "right": "periodic"},
    "initial": {"R": "0.3 + 0.1 * sin(2 * pi * x)", "S": "1 + 0.1 * cos(2 * pi * x)"},
    "time": {"t_end": 0.5, "outputs": 2},
    "numerics": {"slope": "central"},
    "solver": {"rtol": 1e-8, "atol": 1e-10},
}


def _same_data(a: xr.Dataset, b: xr.Dataset) -> bool:
    """Every variable and coordinate bitwise equal (attrs hold wall times: not compared)."""
    return (set(a.variables) == set(b.variables)
            and all(np.array_equal(a[v].values, b[v].values) for v in a.variables))


# ------------------------------------------------------------------ --vary parsing
def test_split_values_keeps_brackets_and_quotes_together():
    assert split_values("1, 2.5,[3, 4],'a,b', \"c\"") == ["1", "2.5", "[3, 4]", "'a,b'",
                                                           '"c"']


def test_parse_vary_reads_toml_values():
    vary = parse_vary(["parameters.gamma=0.5,1,2", "model.exchange=bcre,'boutreux'",
                       "time.outputs=[0.1, 0.2],3"])
    assert vary == {"parameters.gamma": [0.5, 1, 2], "model.exchange": ["bcre", "boutreux"],
                    "time.outputs": [[0.1, 0.2], 3]}


@pytest.mark.parametrize("items,needle", [
    (["parameters.gamma"], "KEY=V1,V2"),
    (["parameters.gamma="], "KEY=V1,V2"),
    (["parameters.gamma=1,,2"], "empty value"),
    (["parameters.gamma=1", "parameters.gamma=2"], "given twice"),
])
def test_parse_vary_rejects(items, needle):
    with pytest.raises(ConfigError, match=needle):
        parse_vary(items)


def test_plan_product_and_zip():
    plan = plan_sweep(SMALL, {"parameters.gamma": [0.5, 1.0, 2.0], "grid.cells": [30, 60]})
    assert plan.shape == (3, 2) and plan.dims == ("parameters.gamma", "grid.cells")
    assert len(plan.members) == 6 and len({m.group for m in plan.members}) == 6
    m = plan.members[3]                              # C order: gamma index 1, cells index 1
    assert m.position == (1, 1) and m.overrides == {"parameters.gamma": 1.0, "grid.cells": 60}
    assert m.config.get("parameters.gamma") == 1.0 and m.config.get("grid.cells") == 60
    zipped = plan_sweep(SMALL, {"parameters.gamma": [0.5, 1.0], "grid.cells": [30, 60]},
                        zip=True)
    assert zipped.shape == (2,) and [m.overrides for m in zipped.members] == [
        {"parameters.gamma": 0.5, "grid.cells": 30}, {"parameters.gamma": 1.0, "grid.cells": 60}]


@pytest.mark.parametrize("vary,zip_,needle", [
    ({"parameters.gama": [1, 2]}, False, "parameters.gama"),
    ({"parameters.gamma": ["a", 1]}, False, "parameters.gamma"),
    ({"parameters.gamma": [-1.0]}, False, "parameters.gamma"),
    ({"grid.cells": [2, 10]}, False, "grid.cells"),
    ({"nosuch.key": [1]}, False, "nosuch"),
    ({"parameters.gamma": [1, 1]}, False, "given twice"),
    ({"parameters.gamma": [1, 2, 1.0]}, False, "given twice"),
    ({"parameters.gamma": [1, 2], "grid.cells": [30]}, True, "--zip"),
    ({}, False, "--vary"),
])
def test_plan_validates_every_member_up_front(vary, zip_, needle):
    with pytest.raises(ConfigError, match=needle.replace(".", r"\.")):
        plan_sweep(SMALL, vary, zip=zip_)


# ---------------------------------------------------------------------- sweeps
@pytest.fixture(scope="module")
def small_sweep(dask_client, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s.nc"
    vary = {"parameters.gamma": [0.5, 2.0], "grid.cells": [40, 60]}
    tree = sweep(SMALL, vary, client=dask_client, output=out, progress=False)
    return out, vary, tree


@pytest.mark.slow
def test_sweep_members_equal_the_same_runs_made_serially(small_sweep):
    out, vary, tree = small_sweep
    summary = tree.dataset
    assert summary["status"].dims == ("parameters.gamma", "grid.cells")
    assert summary["status"].shape == (2, 2) and np.all(summary["status"].values == "ok")
    for gamma in vary["parameters.gamma"]:
        for cells in vary["grid.cells"]:
            serial = bcre_mol.simulate(bcre_mol.load_config(SMALL).with_overrides(
                {"parameters.gamma": gamma, "grid.cells": cells}))
            where = {"parameters.gamma": gamma, "grid.cells": cells}
            got = member(tree, **where)
            # same code, same inputs, one thread per worker: bitwise equal
            assert _same_data(got, serial), where
            assert got.attrs["config"] == serial.attrs["config"]
            assert got.attrs["steps"] == serial.attrs["steps"]
            point = summary.sel(where)
            assert int(point.steps) == serial.attrs["steps"]
            assert float(point.mass_error_final) == float(serial.mass_error[-1])
            assert float(point.t_final) == pytest.approx(0.5)


@pytest.mark.slow
def test_sweep_file_holds_summary_and_every_member(small_sweep):
    out, vary, tree = small_sweep
    summary = xr.load_dataset(out)                          # the root group
    assert list(summary["parameters.gamma"].values) == [0.5, 2.0]
    assert list(summary["grid.cells"].values) == [40, 60]
    for name in ("status", "message", "steps", "rhs_evals", "jac_evals", "wall_time_s",
                 "member_wall_time_s", "mass_error_final", "mass_error_max", "group"):
        assert name in summary, name
    group = str(summary["group"].sel({"parameters.gamma": 2.0, "grid.cells": 40}).item())
    one = xr.load_dataset(out, group=group)                 # members on their own grids
    assert one.sizes["x"] == 40 and "gamma = 2.0" in one.attrs["config"]
    back = read_sweep(out)
    assert _same_data(member(back, **{"parameters.gamma": 2.0, "grid.cells": 40}), one)
    assert not list(out.parent.glob(".*tmp"))               # written atomically


@pytest.mark.slow
def test_adding_a_member_changes_no_other(dask_client, small_sweep):
    _, _, tree = small_sweep
    more = sweep(SMALL, {"parameters.gamma": [0.5, 1.0, 2.0], "grid.cells": [40, 60]},
                 client=dask_client, progress=False)
    for gamma in (0.5, 2.0):
        for cells in (40, 60):
            where = {"parameters.gamma": gamma, "grid.cells": cells}
            assert _same_data(member(more, **where), member(tree, **where)), where


@pytest.mark.slow
def test_zip_sweep_has_one_member_dimension(dask_client):
    tree = sweep(SMALL, {"parameters.gamma": [0.5, 2.0], "grid.cells": [40, 60]}, zip=True,
                 client=dask_client, progress=False)
    s = tree.dataset
    assert s["status"].dims == ("member",) and s.sizes["member"] == 2
    assert list(s["grid.cells"].values) == [40, 60]
    assert member(tree, member=1).sizes["x"] == 60


@pytest.mark.slow
def test_failed_member_is_isolated_and_recorded(dask_client, tmp_path):
    ok_R = "0.3 * exp(-((x - 2) / 0.3)**2)"
    vary = {"solver.max_steps": [5, 100000],            # 5 steps: the integrator stops
            "initial.R": [ok_R, "x - 5"]}               # negative R: refused in the worker
    tree = sweep(SMALL, vary, client=dask_client, output=tmp_path / "f.nc", progress=False)
    s = tree.dataset
    at = {k: dict(zip(["solver.max_steps", "initial.R"], k)) for k in
          [(5, ok_R), (100000, ok_R), (5, "x - 5"), (100000, "x - 5")]}
    assert s.sel(at[(100000, ok_R)]).status.item() == "ok"
    failed = s.sel(at[(5, ok_R)])
    assert failed.status.item() == "failed" and "max_steps" in failed.message.item()
    partial = member(tree, **at[(5, ok_R)])
    assert partial.attrs["status"] == "failed" and float(partial.t[-1]) < 0.5
    for key in ((5, "x - 5"), (100000, "x - 5")):
        bad = s.sel(at[key])
        assert bad.status.item() == "error" and "initial.R" in bad.message.item()
        assert bad.group.item() == "" and bad.steps.item() == -1
    # the ok member is what a serial run gives: the failures did not touch it
    serial = bcre_mol.simulate(bcre_mol.load_config(SMALL))
    assert _same_data(member(tree, **at[(100000, ok_R)]), serial)
    assert s.attrs["members_ok"] == 1 and s.attrs["members_failed"] == 1
    assert s.attrs["members_error"] == 2


@pytest.mark.slow
def test_resume_skips_finished_members(dask_client, tmp_path):
    out = tmp_path / "r.nc"
    first = sweep(SMALL, {"parameters.gamma": [0.5, 2.0]}, client=dask_client, output=out,
                  progress=False)
    logged = []
    again = sweep(SMALL, {"parameters.gamma": [0.5, 1.0, 2.0]}, client=dask_client,
                  output=out, resume=True, progress=False, log=logged.append)
    assert any("2 of 3 members kept" in line for line in logged), logged
    for gamma in (0.5, 2.0):
        old = member(first, **{"parameters.gamma": gamma})
        new = member(again, **{"parameters.gamma": gamma})
        # not run again: even the measured wall time is the stored one
        assert new.attrs["wall_time_s"] == old.attrs["wall_time_s"]
        assert _same_data(new, old)
    assert again.dataset.status.sel({"parameters.gamma": 1.0}).item() == "ok"
    assert list(xr.load_dataset(out)["parameters.gamma"].values) == [0.5, 1.0, 2.0]


@pytest.mark.slow
def test_resume_runs_members_that_did_not_finish(dask_client, tmp_path):
    """An interrupted sweep is written with the unfinished members ``not-run``; a member
    that raised (e.g. lost with its worker) is ``error``: resume runs both."""
    out = tmp_path / "i.nc"
    vary = {"parameters.gamma": [0.5, 1.0, 2.0]}
    plan = plan_sweep(SMALL, vary)
    done = sweep(SMALL, {"parameters.gamma": [0.5]}, client=dask_client, progress=False)
    kept = member(done, **{"parameters.gamma": 0.5})
    outcomes = {0: Outcome("ok", "", kept, 0.1),
                1: Outcome("error", "lost in the cluster: KilledWorker", None, 0.0)}
    write_sweep(_tree(plan, outcomes, None), out)           # member 2: not-run
    assert list(xr.load_dataset(out).status.values) == ["ok", "error", "not-run"]
    logged = []
    tree = sweep(SMALL, vary, client=dask_client, output=out, resume=True, progress=False,
                 log=logged.append)
    assert any("1 of 3 members kept" in line for line in logged), logged
    assert list(tree.dataset.status.values) == ["ok", "ok", "ok"]
    assert member(tree, **{"parameters.gamma": 0.5}).attrs["wall_time_s"] == \
        kept.attrs["wall_time_s"]


# ------------------------------------------------------------------ convergence
def test_measures():
    assert np.array_equal(restrict(np.arange(12.0), 4), [1.5, 5.5, 9.5])
    L1, L2, Linf = error_norms(np.full(50, -0.2), 2.0 / 50)
    assert (L1, Linf) == (pytest.approx(0.4), pytest.approx(0.2))
    assert L2 == pytest.approx(0.2 * math.sqrt(2.0))
    h = np.array([0.1, 0.05, 0.025])
    p = observed_orders(h, np.stack([3 * h ** 2, h]))
    assert np.all(np.isnan(p[:, 0])) and np.allclose(p[:, 1:], [[2, 2], [1, 1]])


def test_line_functionals_read_the_rolling_height():
    """surface_max reads the rolling height, stored as rolling_height (there is no variable
    r): on a line every functional is one finite number, surface_max the top of h + r; a
    line's fine cells repeated twice restrict exactly onto the coarse ones (error 0)."""
    snap = bcre_mol.simulate(SMALL).isel(t=-1)
    values = {name: FUNCTIONALS[name](snap, cell_measure(snap)) for name in FUNCTIONALS}
    assert all(math.isfinite(v) for v in values.values()), values
    assert values["surface_max"] == float((snap.h + snap.rolling_height).max())
    fine = xr.Dataset({"rolling_height": ("x", np.repeat(snap.rolling_height.values, 2))},
                      coords={"x_edges": ("x_face", np.linspace(0, 1, 121))})
    assert compare_cells(snap, fine, "rolling_height") == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("h", [(0.4, 0.2, 0.1), (0.3, 0.2, 0.05)])   # ratio 2; uneven
def test_richardson_recovers_a_power_law(h):
    f = [1.5 - 0.7 * x ** 1.7 for x in h]
    f0, p, err = richardson(h, f)
    # exact data: only round-off (and brentq's xtol ~1e-12 for the uneven ratios)
    assert f0 == pytest.approx(1.5, abs=1e-9) and p == pytest.approx(1.7, abs=1e-8)
    assert err == pytest.approx(0.7 * h[-1] ** 1.7, rel=1e-6)
    assert all(math.isnan(v) for v in richardson(h, [1.0, 1.2, 1.1]))  # not monotone
    # a conserved functional: differences of round-off that happen to shrink
    x = 0.58226377140886
    assert all(math.isnan(v) for v in richardson(h, [x, x + 4e-15, x + 5e-15]))
    assert not math.isnan(richardson(h, [x, x + 4e-10, x + 5e-10])[0])   # 1e-9: real


@pytest.fixture(scope="module")
def smooth_ladder(dask_client):
    return converge(SMOOTH, cells=[25, 50, 100, 200], client=dask_client, progress=False)


@pytest.mark.slow
def test_converge_reports_second_order_on_a_smooth_case(smooth_ladder):
    ds = smooth_ladder
    assert list(ds.cells.values) == [25, 50, 100, 200] and np.all(ds.status.values == "ok")
    assert np.all(np.isnan(ds.error.values[..., -1]))           # the finest is the reference
    for f in ("R", "S"):
        e = ds.error.sel(field=f, norm="L1").values[:-1]
        assert np.all(np.diff(e) < 0), e
        # muscl (van Leer) is second order; the limiter clips at the extrema of sin/cos,
        # so the observed order from successive differences is 1.7-2.0 here
        p = ds.order_difference.sel(field=f, norm="L2").values[2]
        assert 1.6 <= p <= 2.4, (f, p)
        # against the finest grid the last order is biased up by log2(5/4) = 0.32
        q = ds.order.sel(field=f, norm="L1").values[2]
        assert 1.7 <= q <= 2.8, (f, q)
    # rolling mass converges at about second order, and its Richardson value lies beyond
    # the finest grid's value by the error estimate
    v = ds.value.sel(functional="rolling_mass").values
    r = ds.richardson.sel(functional="rolling_mass").item()
    assert 1.5 <= ds.richardson_order.sel(functional="rolling_mass").item() <= 2.5
    assert abs(r - v[-1]) == pytest.approx(ds.richardson_error.sel(
        functional="rolling_mass").item())
    assert abs(r - v[-1]) < abs(v[-1] - v[-2])


def test_converge_rejects_bad_ladders():
    with pytest.raises(ConfigError, match="nested"):
        converge(SMOOTH, cells=[25, 60, 120])
    with pytest.raises(ConfigError, match="at least three"):
        converge(SMOOTH, cells=[25, 50])
    with pytest.raises(ConfigError, match="not both"):
        converge(SMOOTH, cells=[25, 50, 100], rtols=[1e-4, 1e-5, 1e-6])
    with pytest.raises(ConfigError, match="--fields"):
        converge(SMOOTH, cells=[25, 50, 100], fields=["Q"])
    with pytest.raises(ConfigError, match="--time"):
        converge(SMOOTH, cells=[25, 50, 100], time=0.3)
    with pytest.raises(ConfigError, match="--rtol"):
        converge(SMOOTH, rtols=[1e-4, 1e-5, 2.0])


@pytest.mark.slow
def test_tolerance_ladder(dask_client):
    ds = converge(SMALL, rtols=[1e-4, 1e-6, 1e-5, 1e-7], client=dask_client, progress=False)
    assert list(ds.rtol.values) == [1e-4, 1e-5, 1e-6, 1e-7]          # loosest first
    assert np.allclose(ds.atol.values, 1e-3 * ds.rtol.values)         # config ratio kept
    e = ds.error.sel(field="R", norm="L2").values[:-1]
    # the time error falls with rtol; CVODE's global error is not proportional to rtol
    # (the step controller and the BDF order change with it): slopes 0.3-0.9 measured
    assert np.all(np.diff(e) < 0), e
    assert np.all(ds.order.sel(field="R", norm="L2").values[1:-1] > 0.1)
    assert np.all(np.diff(ds.steps.values) > 0)    # tighter tolerance, more steps


# ------------------------------------------------------------ convergence on surfaces
#: a smooth, genuinely 2-D periodic surface of one wavelength along x and y (the rolling
#: layer advected by (v, v_y), the thermodynamic exchange: no |grad S| kink), on a
#: rectangle of aspect ratio 1/2: the ladder 8,16,32,64 runs [8, 4] ... [64, 32] cells,
#: 0.2 s for all four grids
SMOOTH_SURFACE = {
    "title": "smooth surface",
    "grid": {"x_max": 1.0, "y_min": 0.0, "y_max": 0.5, "cells": [16, 8]},
    "model": {"exchange": "thermodynamic", "velocity": "constant"},
    "parameters": {"kappa": 0.0, "v": 0.7, "v_y": 0.3},
    "boundary": {e: "periodic" for e in ("left", "right", "bottom", "top")},
    "initial": {"R": "1 + 0.3 * sin(2 * pi * x) * (1 + 0.3 * cos(4 * pi * y))",
                "S": "0.2 * cos(2 * pi * x)"},
    "time": {"t_end": 0.2, "outputs": 2},
    "numerics": {"slope": "central"},
    "solver": {"rtol": 1e-9, "atol": 1e-11},
}


def _bilinear(x, y):
    return 0.3 + 1.7 * x - 0.9 * y + 2.3 * x * y


def test_restrict_of_a_surface_averages_blocks():
    """The cell averages of a bilinear function are its values at the cell centres, so
    restricting the fine averages must give the coarse ones exactly (1e-14: a sum of 4 or
    16 values of size ~3)."""
    for factor in (2, 4):
        ny, nx = 3 * factor, 5 * factor                 # not square: the axes differ
        xf, yf = (np.arange(nx) + 0.5) / nx, (np.arange(ny) + 0.5) * 0.6 / ny
        xc, yc = (np.arange(5) + 0.5) / 5, (np.arange(3) + 0.5) * 0.6 / 3
        fine = _bilinear(*np.meshgrid(xf, yf))
        coarse = restrict(fine, factor)
        assert coarse.shape == (3, 5)
        np.testing.assert_allclose(coarse, _bilinear(*np.meshgrid(xc, yc)), rtol=0,
                                   atol=1e-14)
    with pytest.raises(ValueError, match="restrict"):
        restrict(np.zeros((4, 6)), 4)                   # 6 is not a multiple of 4


def test_restrict_of_a_table_averages_only_the_cells_on_it():
    """Fine cells off the table never enter a mean (they are filled with 1e9 here); a
    coarse block with none on the table is NaN; the means are those of the cells on the
    table (exact: 1e-14)."""
    u = np.arange(24.0).reshape(4, 6)
    on = np.ones((4, 6), bool)
    on[0, 0] = False                    # one cell off in the first block
    on[2:, 4:] = False                  # the whole last block off
    got = restrict(np.where(on, u, 1e9), 2, on)
    want = np.array([[(1 + 6 + 7) / 3, (2 + 3 + 8 + 9) / 4, (4 + 5 + 10 + 11) / 4],
                     [(12 + 13 + 18 + 19) / 4, (14 + 15 + 20 + 21) / 4, np.nan]])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)


def test_error_norms_of_a_surface():
    """L1 = sum |e| dx dy, L2 = sqrt(sum e^2 dx dy), Linf = max |e| over the cells that
    count; the others (NaN, huge) are left out.  Exact sums of 24 equal terms: approx's
    default relative 1e-6 is far above their round-off."""
    e = np.full((4, 6), -0.5)
    L1, L2, Linf = error_norms(e, 0.25, 0.125)
    area = 24 * 0.25 * 0.125                            # the rectangle's area, 0.75
    assert L1 == pytest.approx(0.5 * area) and Linf == pytest.approx(0.5)
    assert L2 == pytest.approx(0.5 * math.sqrt(area))
    on = np.zeros((4, 6), bool)
    on[1:3, 2:5] = True                                 # 6 cells count
    e = np.where(on, e, np.nan)
    e[0, 0] = 1e9
    assert error_norms(e, 0.25, 0.125, on=on) == pytest.approx(
        (0.5 * 6 * 0.25 * 0.125, 0.5 * math.sqrt(6 * 0.25 * 0.125), 0.5))
    with pytest.raises(ValueError, match="dy"):
        error_norms(np.ones((4, 6)), 0.25)              # a surface's field needs dy
    with pytest.raises(ValueError, match="no dy"):
        error_norms(np.ones(6), 0.25, 0.125)


def _snapshot(field, table, width=1.0, height=0.5):
    ny, nx = field.shape
    return xr.Dataset({"R": (("y", "x"), field), "table": (("y", "x"), table.astype(np.int8))},
                      coords={"x": (np.arange(nx) + 0.5) * width / nx,
                              "y": (np.arange(ny) + 0.5) * height / ny,
                              "x_edges": ("x_face", np.linspace(0, width, nx + 1)),
                              "y_edges": ("y_face", np.linspace(0, height, ny + 1))})


def test_compare_cells_on_shaped_tables():
    """A coarse cell counts when it is on its own table and holds at least one fine cell
    on the fine table; its fine value is the mean of those.  Fine cells off the fine table
    (1e9 here) and coarse cells off the coarse table (-1e9) must not enter the norms: the
    expected error is computed cell by cell (exact to 1e-14 relative)."""
    coarse_on = np.array([[1, 1, 0], [1, 1, 1]], bool)
    fine_on = np.kron(coarse_on, np.ones((2, 2), bool))
    fine_on[0, 0] = False                    # a rim cell the fine table lost
    fine_on[2:, 4:] = False                  # a coarse cell with no fine cell on the table
    fine = np.where(fine_on, 1.0 + np.arange(24.0).reshape(4, 6) / 10, 1e9)
    coarse = np.where(coarse_on, 2.0, -1e9)
    got = compare_cells(_snapshot(coarse, coarse_on), _snapshot(fine, fine_on), "R")
    means = restrict(np.where(fine_on, fine, 0), 2, fine_on)
    counted = [(0, 0), (0, 1), (1, 0), (1, 1)]          # (1, 2): no fine cell on the table
    e = np.array([2.0 - means[j, i] for j, i in counted])
    area = (1.0 / 3) * (0.5 / 2)
    want = (np.abs(e).sum() * area, math.sqrt((e * e).sum() * area), np.abs(e).max())
    assert got == pytest.approx(want, rel=1e-14)
    assert means[0, 0] == pytest.approx((1.1 + 1.6 + 1.7) / 3, rel=1e-14)


def test_functionals_of_a_surface_run_over_the_table():
    """The functionals' 2-D forms on a shaped table (rain on the strip |x - 0.5| < 0.375 of
    the unit square, 6 of 8 columns): rolling_mass + static_mass is the Dataset's own mass
    (sum over the table of R + S, dx dy), to round-off (1e-12 relative); table, rain and
    stencils are mirror-symmetric about x = 0.5, so R_centroid is 0.5 up to rounding
    (1e-12; measured 6e-17); R_max, surface_max are the maxima on the table."""
    cfg = load_config("table-pile").with_overrides({
        "grid.cells": [8, 8], "grid.table": "(x - 0.5)**2 < 0.140625", "time.t_end": 0.3,
        "time.outputs": 2})
    snap = bcre_mol.simulate(cfg).isel(t=-1)
    measure = cell_measure(snap)
    assert measure == pytest.approx(1 / 64, rel=1e-14)
    f = {name: FUNCTIONALS[name](snap, measure) for name in FUNCTIONALS}
    assert f["rolling_mass"] + f["static_mass"] == pytest.approx(float(snap.mass), rel=1e-12)
    assert f["rolling_mass"] > 0 and f["static_mass"] > 0
    assert f["R_centroid"] == pytest.approx(0.5, abs=1e-12)
    assert 0 < np.count_nonzero(snap.table.values) < 64
    on = snap.table.values == 1
    assert f["R_max"] == float(snap.R.values[on].max())
    assert f["surface_max"] == float((snap.h + snap.rolling_height).values[on].max())
    assert f["outflow"] == float(snap.outflow)


@pytest.mark.parametrize("cfg,cells,needle", [
    # aspect ratio 2/3: 8 cells along x would need 5.33 along y
    ({"grid": {"cells": [48, 32]}}, [6, 12, 24], None),
    ({"grid": {"cells": [48, 32]}}, [8, 16, 32], "multiple of 3"),
    ({"grid": {"cells": [48, 32]}}, [6, 12, 30], "nested"),
    ({"grid": {"cells": [48, 24]}}, [4, 8, 16], "at least 3 cells along y"),
])
def test_surface_ladders_are_checked_before_anything_runs(cfg, cells, needle, monkeypatch):
    """A surface's ladder keeps the aspect ratio of grid.cells: each grid's cells along y
    must be an integer (nested in both directions follows from nesting along x)."""
    base = load_config("table-pile").with_overrides({"grid.cells": cfg["grid"]["cells"]})

    def stop(*args, **kwargs):
        stop.vary = args[1]
        raise RuntimeError("planned")
    monkeypatch.setattr(convergence_module, "sweep", stop)
    if needle is None:
        with pytest.raises(RuntimeError, match="planned"):
            converge(base, cells=cells)
        assert stop.vary == {"grid.cells": [[6, 4], [12, 8], [24, 16]]}
    else:
        with pytest.raises(ConfigError, match=needle) as info:
            converge(base, cells=cells)
        assert str(info.value).startswith("--cells") and "\n" not in str(info.value)


def test_fields_of_the_other_kind_of_grid_are_refused():
    with pytest.raises(ConfigError, match="--fields v: a field of a line only"):
        converge("table-pile", cells=[8, 16, 32], fields=["R", "v"])
    with pytest.raises(ConfigError, match="--fields v_x: a field of a surface only"):
        converge(SMOOTH, cells=[25, 50, 100], fields=["v_x"])


@pytest.fixture(scope="module")
def surface_ladders(dask_client):
    return {adv: converge(SMOOTH_SURFACE | {"numerics": {"slope": "central",
                                                          "advection": adv}},
                          cells=[8, 16, 32, 64], fields=["R", "S", "r", "v_x"],
                          client=dask_client, progress=False)
            for adv in ("upwind1", "muscl")}


@pytest.mark.slow
def test_converge_on_a_surface_orders(surface_ladders):
    """Grids [8, 4] ... [64, 32] of the smooth surface, compared at t = 0.2.

    Measured: upwind1, R: order against the finest in L1 1.00 (16 cells) and 1.48 (32:
    biased up, by log2(3/2) = 0.58 for order 1), successive-difference orders in L2 0.67
    (16) and 0.82 (32), rising towards 1 (the second-order part of upwind's error is not
    negligible on 8-32 cells per wavelength); muscl, R: 1.96 (L1), 2.15 and 1.86 (L2);
    S, muscl: 1.94, 1.82 and 1.91.  The bands [0.6, 1.3] (upwind1) and [1.6, 2.5] (muscl)
    keep the two schemes apart; an error measured as on a line (no dy: L1 orders one
    lower) or a wrong block average (errors that do not shrink) fails them.
    """
    up, mu = surface_ladders["upwind1"], surface_ladders["muscl"]
    for ds in (up, mu):
        assert list(ds.cells.values) == [8, 16, 32, 64]
        assert list(ds.attrs["cells_y"]) == [4, 8, 16, 32] and np.all(ds.status == "ok")
        assert np.all(np.isnan(ds.error.values[..., -1]))
        for f in ("R", "S"):
            e = ds.error.sel(field=f, norm="L1").values[:-1]
            assert np.all(np.diff(e) < 0), (f, e)
        # r = R / rho_r (rho_r = 1): the same errors as R; v_x is constant: no error
        np.testing.assert_allclose(ds.error.sel(field="r").values,
                                   ds.error.sel(field="R").values, rtol=1e-12)
        assert np.all(ds.error.sel(field="v_x").values[..., :-1] < 1e-13)
        assert np.all(np.isnan(ds.order.sel(field="v_x").values))      # round-off
    q = up.order.sel(field="R", norm="L1").values[1]
    assert 0.8 <= q <= 1.3, q
    p = up.order_difference.sel(field="R", norm="L2").values[1:3]
    assert np.all((0.6 <= p) & (p <= 1.2)) and p[1] > p[0], p
    for f in ("R", "S"):
        q = mu.order.sel(field=f, norm="L1").values[1]
        assert 1.7 <= q <= 2.5, (f, q)
        p = mu.order_difference.sel(field=f, norm="L2").values[1:3]
        assert np.all((1.6 <= p) & (p <= 2.5)), (f, p)
    # functionals: the thermodynamic exchange is pointwise and the periodic flux sums to
    # zero, so the rolling mass is the same on every grid (the cell sums of a trigonometric
    # polynomial's samples are exact) up to the solver's tolerance (rtol 1e-9: 1e-9
    # relative); differences that do not shrink give no Richardson value.  Measured
    # Richardson orders: R_centroid 2.33 (muscl), R_max 0.94 (upwind1)
    for ds in (up, mu):
        m = ds.value.sel(functional="rolling_mass").values
        assert np.ptp(m) < 1e-9 * m[-1] and np.isnan(ds.richardson.sel(
            functional="rolling_mass").item())
    assert 1.8 <= mu.richardson_order.sel(functional="R_centroid").item() <= 2.8
    assert 0.7 <= up.richardson_order.sel(functional="R_max").item() <= 1.3
    assert "64x32" in format_table(mu) and "8x4" in format_table(mu)


# ---------------------------------------------------------------------- the CLI
def _files(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.slow
def test_cli_sweep(dask_client, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL_TOML)
    out = tmp_path / "s.nc"
    code = main(["sweep", str(cfg), "--vary", "parameters.gamma=0.5,2", "--vary",
                 "solver.max_steps=5,100000", "-o", str(out),
                 "--scheduler", dask_client.scheduler.address, "--functionals",
                 "rolling_mass,R_max"])
    io = capsys.readouterr()
    assert code == 1                       # two members failed (max_steps = 5)
    assert "4 members (2 ok, 2 failed)" in io.out
    assert io.err.count("failed") == 2 and "max_steps" in io.err
    s = xr.load_dataset(out)
    assert s.status.sel({"solver.max_steps": 100000}).values.tolist() == ["ok", "ok"]
    assert np.all(np.isfinite(s.rolling_mass.values)) and "R_max" in s
    assert _files(tmp_path) == ["c.toml", "s.nc"]


@pytest.mark.slow
def test_cli_converge(dask_client, tmp_path, capsys):
    outdir = tmp_path / "conv"
    code = main(["converge", "--set", "grid.cells=40", "--set", "time.t_end=0.5",
                 "--set", "time.outputs=2", "--cells", "40,80,160", "--fields", "R",
                 "-o", str(outdir), "--scheduler", dask_client.scheduler.address])
    io = capsys.readouterr()
    assert code == 0, io.err
    assert "field R" in io.out and "Richardson" in io.out
    assert _files(outdir) == ["convergence.csv", "convergence.nc", "convergence.png"]
    assert (outdir / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = (outdir / "convergence.csv").read_text().splitlines()
    assert rows[0].startswith("cells,dx,field,norm,error,order")
    assert len(rows) == 1 + 3 * 1 * 3                 # 3 grids x 1 field x 3 norms
    ds = xr.load_dataset(outdir / "convergence.nc")
    assert ds.error.sel(field="R", norm="L2").values[0] > ds.error.sel(
        field="R", norm="L2").values[1] > 0


@pytest.mark.slow
def test_cli_converge_on_a_surface(dask_client, tmp_path, capsys):
    """A surface ladder on a shaped table writes the same files, table and CSV as a line's
    (the rain pile on the table x < 0.75: the table's edge lies on cell edges of every
    grid, so the tables nest)."""
    outdir = tmp_path / "conv"
    code = main(["converge", "table-pile", "--set", "grid.cells=[8, 8]",
                 "--set", 'grid.table="x < 0.75"', "--set", "time.t_end=0.5",
                 "--set", "time.outputs=2", "--cells", "8,16,32",
                 "--functionals", "rolling_mass,static_mass,outflow",
                 "-o", str(outdir), "--scheduler", dask_client.scheduler.address])
    io = capsys.readouterr()
    assert code == 0, io.err
    assert "against 32 x 32 cells" in io.out and "   16x16 " in io.out
    assert _files(outdir) == ["convergence.csv", "convergence.nc", "convergence.png"]
    rows = (outdir / "convergence.csv").read_text().splitlines()
    assert rows[0].startswith("cells,dx,field,norm,error,order")
    assert len(rows) == 1 + 3 * 2 * 3                 # 3 grids x 2 fields x 3 norms
    ds = xr.load_dataset(outdir / "convergence.nc")
    assert list(ds.cells.values) == [8, 16, 32] and list(ds.attrs["cells_y"]) == [8, 16, 32]
    assert ds.attrs["grid"] == "surface"
    e = ds.error.sel(field="R", norm="L2").values
    assert e[0] > e[1] > 0
    # measured: errors against the finest fall by 1.8x (R) and 1.5x (S) from 8 to 16
    assert ds.order.sel(field="S", norm="L1").values[1] > 0.3


@pytest.fixture
def no_cluster(monkeypatch):
    """Records any attempt to start a LocalCluster (a bad argument must start nothing)."""
    import distributed
    started = []

    def refuse(*args, **kwargs):
        started.append(1)
        raise AssertionError("a cluster was started")
    monkeypatch.setattr(distributed, "LocalCluster", refuse)
    return started


@pytest.mark.parametrize("argv,needle", [
    (["sweep", "--vary", "parameters.gamma=1", "--vary", "parameters.gamm=1,2"],
     "parameters.gamm"),
    (["sweep", "--vary", "parameters.gamma=1,abc"], "parameters.gamma"),
    (["sweep", "--vary", "grid.cells=100,1.5"], "grid.cells"),
    (["sweep", "--vary", "model.exchange=bcre,magic"], "model.exchange"),
    (["sweep", "--vary", "parameters.gamma=1,2", "--vary", "grid.cells=10", "--zip"], "--zip"),
    pytest.param(["sweep", "--vary", "parameters.gamma=1,2", "--scheduler", "tcp://127.0.0.1:9"],
                 "--scheduler tcp://127.0.0.1:9", marks=pytest.mark.slow),   # a 2 s connect
    (["sweep", "--vary", "parameters.gamma=1,2", "--workers", "0"], "--workers"),
    (["sweep", "--vary", "parameters.gamma=1,2", "--resume", "-o", "missing.toml",
      "--functionals", "mass"], "--functionals"),
    (["sweep"], "--vary"),
    (["converge", "--cells", "100,150,300"], "nested"),
    (["converge", "--cells", "100,2x0,400"], "--cells"),
    (["converge", "--cells", "100,200,400", "--fields", "R,Q"], "--fields"),
    (["converge", "--rtol", "1e-4,1e-5,1e-6", "--cells", "100,200,400"], "not both"),
    (["converge"], "--cells"),
    (["converge", "surface-avalanche", "--cells", "9,18,36"], "multiple of 2"),
    (["converge", "table-pile", "--cells", "8,16,30"], "nested"),
    (["converge", "table-pile", "--cells", "8,16,32", "--fields", "R,v"], "--fields v"),
    pytest.param(["converge", "--cells", "100,200,400", "--scheduler", "tcp://127.0.0.1:9"],
                 "--scheduler", marks=pytest.mark.slow),                      # a 2 s connect
])
def test_bad_study_arguments_exit_2_start_nothing(tmp_path, monkeypatch, capsys, no_cluster,
                                                   argv, needle):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(argv))
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and len(err) == 1 and needle in err[0], err
    assert "Traceback" not in err[0]
    assert no_cluster == [] and _files(tmp_path) == []


def test_resume_of_a_file_that_is_not_a_sweep_is_exit_2(tmp_path, capsys, no_cluster):
    out = tmp_path / "run.nc"
    assert main(["run", "-o", str(out), "--quiet", "--set", "grid.cells=40",
                 "--set", "time.t_end=0.2"]) == 0
    code = main(["sweep", "--vary", "parameters.gamma=1,2", "-o", str(out), "--resume"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "not a bcre-mol sweep file" in err[0]
    assert no_cluster == []


def test_interrupt_writes_the_finished_members(tmp_path, monkeypatch):
    """Ctrl-C during a sweep: what finished is written, the rest is ``not-run``."""
    from bcre_mol.studies import sweeps as sweep_module
    from bcre_mol.studies.engine import run_member

    def one_then_interrupt(client, tasks, **kwargs):
        yield 1, run_member(*tasks[1][1])           # the second member finishes first
        raise KeyboardInterrupt
    monkeypatch.setattr(sweep_module, "run_tasks", one_then_interrupt)
    out = tmp_path / "i.nc"
    with pytest.raises(sweep_module.SweepInterrupted) as info:
        sweep(SMALL, {"parameters.gamma": [0.5, 1.0, 2.0]}, client=object(), output=out,
              progress=False)
    assert isinstance(info.value, KeyboardInterrupt)
    s = xr.load_dataset(out)
    assert list(s.status.values) == ["not-run", "ok", "not-run"]
    assert s.attrs["members_not_run"] == 2 and info.value.path == out
