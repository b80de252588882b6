"""The work-precision machinery of ``benchmarks/work_precision.py``: frontier, time to a
target error, error measure, and one tiny grid ladder of the solver.  No timing is
asserted: wall times enter only through synthetic points."""
from __future__ import annotations

import importlib.util
import math
import os

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))


def _benchmark(name: str):
    """A script of ``benchmarks/`` (not a package) imported as a module."""
    spec = importlib.util.spec_from_file_location(
        name, os.path.join(HERE, "..", "benchmarks", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


wp = _benchmark("work_precision")


def _pt(wall, error, method="a", family="bcre-mol", cells=100, tol=1e-6):
    return {"method": method, "family": family, "wall_s": wall, "error": error,
            "cells": cells, "tol": tol}


def test_frontier_drops_dominated_points_and_orders_by_time():
    pts = [_pt(0.020, 1e-3), _pt(0.001, 1e-2), _pt(0.010, 1e-4), _pt(0.005, 1e-3),
           _pt(0.030, 2e-4), {"method": "a", "family": "bcre-mol", "wall_s": 0.002,
                              "error": None, "cells": 50, "tol": 1e-3}]
    f = wp.frontier(pts)
    assert [(p["wall_s"], p["error"]) for p in f] == [(0.001, 1e-2), (0.005, 1e-3),
                                                       (0.010, 1e-4)]


def test_time_to_reach_interpolates_log_log_along_the_frontier():
    pts = [_pt(0.001, 1e-2), _pt(0.005, 1e-3), _pt(0.010, 1e-4), _pt(0.020, 1e-3)]
    # between (5 ms, 1e-3) and (10 ms, 1e-4): log t linear in log E
    s = math.log(0.3) / math.log(0.1)
    assert wp.time_to_reach(pts, 3e-4) == pytest.approx(0.005 * 2 ** s, rel=1e-12)
    assert wp.time_to_reach(pts, 3e-4, "cheapest") == 0.010
    assert wp.time_to_reach(pts, 1e-4) == pytest.approx(0.010, rel=1e-12)
    assert wp.time_to_reach(pts, 0.1) == 0.001          # the cheapest run meets it
    assert wp.time_to_reach(pts, 1e-5) is None           # no run does
    assert wp.time_to_reach(pts, 1e-5, "cheapest") is None
    with pytest.raises(ValueError):
        wp.time_to_reach(pts, 1e-4, "guess")


def test_interpolation_is_exact_on_a_power_law():
    # t = 1e-6 E^-1.5 exactly: log-log interpolation must return the law's value
    # (to round-off) anywhere between the sampled errors
    errors = [1e-2, 3e-3, 1e-3, 2e-4, 1e-5]
    pts = [_pt(1e-6 * e ** -1.5, e) for e in errors]
    for target in (5e-3, 1e-3, 7e-4, 3e-5):
        assert wp.time_to_reach(pts, target) == pytest.approx(1e-6 * target ** -1.5,
                                                              rel=1e-10)


def test_summary_speedups_are_time_ratios_of_each_familys_fastest():
    pts = ([_pt(0.010, 1e-3, "mol a"), _pt(0.040, 1e-5, "mol a"),
            _pt(0.020, 1e-5, "mol b")]
           + [_pt(0.100, 1e-5, "pde x", "py-pde"), _pt(0.300, 1e-6, "pde y", "py-pde")]
           + [_pt(0.500, 1e-5, "split", "splitting")])
    s = wp.summary(pts, 1e-5)
    assert s["interpolate"]["bcre-mol"] == {"method": "mol b", "wall_s": 0.020}
    assert s["interpolate"]["py-pde"]["method"] == "pde x"
    assert s["interpolate"]["speedup_vs_pde"] == pytest.approx(5.0)
    assert s["interpolate"]["speedup_vs_split"] == pytest.approx(25.0)
    assert wp.summary(pts, 1e-7)["interpolate"]["speedup_vs_pde"] is None


def test_coarsen_and_mean_abs_error():
    fine = np.arange(12.0)
    assert np.array_equal(wp.coarsen(fine, 3), [1.5, 5.5, 9.5])
    with pytest.raises(ValueError):
        wp.coarsen(fine, 5)
    R, S = np.array([1.0, 2.0, 3.0]), np.zeros(3)
    e, eR, eS = wp.mean_abs_error(R, S, fine, np.full(12, 0.5))
    assert (eR, eS) == (pytest.approx((0.5 + 3.5 + 6.5) / 3), 0.5)
    assert e == pytest.approx(0.5 * (eR + eS))


def test_tiny_ladder_error_falls_under_refinement_and_unknown_schemes_are_skipped():
    ref = wp.reference("default", 1600)
    # its own estimate: the 800-cell run differs from it by far less than the coarse runs
    assert 0 < ref["half_grid_error"] < 1e-4
    ladder = {"grids": [100, 200, 400], "rtols": [1e-7], "repeats": 0}
    schemes = [("muscl vanleer", {"numerics.advection": "muscl",
                                  "numerics.limiter": "vanleer"}),
               ("no such limiter", {"numerics.limiter": "no-such-limiter"})]
    points, skipped = wp.mol_points("default", ref, ladder, schemes=schemes)
    assert list(skipped) == ["no such limiter"] and "numerics.limiter" in skipped[
        "no such limiter"]
    errors = [p["error"] for p in sorted(points, key=lambda p: p["cells"])]
    assert len(errors) == 3 and all(p["success"] for p in points)
    # the bump (width 0.3) spans 3, 6 and 12 cells: the limited second-order scheme must
    # cut the error at every doubling, and by well over 2 from 100 to 400 cells (first
    # order alone would give about 4; the limiter clips the peak on the coarsest grid)
    assert errors[0] > errors[1] > errors[2]
    assert errors[0] / errors[2] > 2.0
    assert errors[2] > 2 * ref["half_grid_error"]   # the reference is finer than the runs


def test_solver_setup_measures_both_solvers_and_refuses_bad_sizes(capsys):
    ss = _benchmark("solver_setup")
    m = ss.measure(16, repeats=1, run=True)
    assert m["cells"] == 16 and set(m) == {"cells", "driver_s", "plain_s", "run_s"}
    assert all(m[k] > 0 for k in ("driver_s", "plain_s", "run_s"))
    assert "run_s" not in ss.measure(16, repeats=1, run=False)
    assert ss.main(["--sizes", "16,x"]) == 2
    assert ss.main(["--sizes", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("--sizes") for line in err), err


def test_surface_equal_error_ratios_pick_the_matching_rows():
    """Synthetic rows: equal error in S pairs the same grid (the fastest bcre-mol
    tolerance within 1 % of the explicit error); equal error in R interpolates the
    explicit times log-log between the grids that bracket bcre-mol's error."""
    sf = _benchmark("surfaces")
    res = {"kappa": 0.0,
           "explicit": [dict(n=64, wall_s=1.0, err_S=1e-4, err_R=1e-2, steps=1),
                        dict(n=128, wall_s=8.0, err_S=2.5e-5, err_R=5e-3, steps=1)],
           "bcre_mol": [dict(n=64, rtol=1e-3, wall_s=0.5, err_S=1.001e-4, err_R=7.07e-3,
                             steps=1),
                        dict(n=64, rtol=1e-5, wall_s=0.8, err_S=1e-4, err_R=7.07e-3,
                             steps=1),
                        dict(n=128, rtol=1e-3, wall_s=4.0, err_S=3e-5, err_R=1e-3,
                             steps=1)]}
    lines = sf.equal_error_ratios([res])
    assert any("64^2, equal error in S" in s and "= 2x" in s and "rtol 0.001" in s
               for s in lines)
    assert not any("128^2, equal error in S" in s for s in lines)      # 20 % apart
    # 7.07e-3 is the geometric mean of 1e-2 and 5e-3: explicit time sqrt(1 * 8)
    r = [s for s in lines if "equal error in R (7.07e-3)" in s and "rtol 0.001" in s]
    assert r and f"~{math.sqrt(8.0):.3g} s" in r[0]
    assert not any("equal error in R (1.00e-3)" in s for s in lines)   # beyond 128^2
    bound = [s for s in lines if "error in R 1.00e-3" in s]
    assert bound and "below the explicit scheme's finest" in bound[0] and "> 2x" in bound[0]


@pytest.mark.parametrize("script", sorted(p[:-3] for p in os.listdir(os.path.join(
    HERE, "..", "benchmarks")) if p.endswith(".py")))
def test_every_benchmark_script_imports_against_the_current_api(script, monkeypatch):
    """A script that names a function the package no longer has fails here, not the day
    someone runs it (the scripts import their siblings, as when run from the folder)."""
    monkeypatch.syspath_prepend(os.path.join(HERE, "..", "benchmarks"))
    mod = _benchmark(script)
    assert mod.__doc__, f"benchmarks/{script}.py says nothing of what it measures"
