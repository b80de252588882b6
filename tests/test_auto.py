"""``solver.method = "auto"``: its choice on stiff and non-stiff runs, the Python without
ARKODE, the options it refuses, and what a run records.

The table's expected choices are the measured fastest methods (wall time of the
pipeline's integration alone, the default tolerances, Python 3.12, kernels compiled, on
the 2 shared cores of the development machine; ``benchmarks/methods.py`` and
``benchmarks/methods.json`` for the benchmark cases):

============================  =========  =========  =========  ============
row                            bdf (s)    erk (s)    ssp (s)    fastest
============================  =========  =========  =========  ============
coarse avalanche, 200 cells    0.084      0.026      0.127      erk
avalanche, 800 cells           0.160      0.079      0.181      erk
fine grid: avalanche, 3200     2.71       2.15       1.34       ssp
kappa = 0.05, 10^4 cells       6.35       71.6       33.2       bdf
table under rain 32^2, t = 2   0.813      0.470      0.784      erk
============================  =========  =========  =========  ============

and the measured misses (recorded as such: the day the rule changes its choice there, the
record fails and the documentation is due): a large exchange rate, ``gamma = 1000`` on 400 cells (bdf 0.864 s, erk 2.08 s,
ssp 1.43 s: the fast exchange is an initial transient, which is all the trial sees, so it
predicts BDF's step 10 times too small), and the table pile to its steady state (64^2, t =
20; three measurements under different loads: bdf 3.93, 11.9, 5.39 s, erk 6.93, 14.9, 6.04
s, ssp 5.13, 8.28, 2.75 s: BDF's and SSP's steps grow once the pile settles, after the
trial, and auto runs erk, never the fastest).  The choice is tested through :func:`decide` on the package's own estimate,
which needs no ARKODE, so the table runs on Python 3.11 too.
"""
from __future__ import annotations

import numpy as np
import pytest

from bcre_mol import ConfigError, load_config, simulate
from bcre_mol.cli import main
from bcre_mol.examples import load_example
from bcre_mol.integrators import arkode
from bcre_mol.pipeline import auto, runner
from bcre_mol.pipeline.auto import Estimate, decide
from bcre_mol.pipeline.variants import variant_of

HAVE = arkode.available()


def problem(example, overrides):
    cfg = (load_example(example) if example else load_config({})).with_overrides(overrides)
    return variant_of(cfg).build_problem(cfg)


ROWS = {
    "coarse avalanche": (None, {"grid.cells": 200}, "erk"),
    "avalanche 800": (None, {"grid.cells": 800}, "erk"),
    "fine grid": (None, {"grid.cells": 3200}, "ssp"),
    "table under rain": ("table-pile", {"grid.cells": [32, 32], "time.t_end": 2.0}, "erk"),
}
SLOW_ROWS = {
    "curvature": (None, {"grid.cells": 10000, "parameters.kappa": 0.05}, "bdf"),
}
#: row -> (example, overrides, the measured fastest: any of these)
MISSES = {
    "large gamma": (None, {"grid.cells": 400, "parameters.gamma": 1000.0}, {"bdf"}),
    "pile to steady": ("table-pile", {"grid.cells": [64, 64], "time.t_end": 20.0},
                       {"bdf", "ssp"}),
}


def choice_of(example, overrides):
    return decide(runner.estimate_of(problem(example, overrides)), explicit_available=True)


@pytest.mark.parametrize("row", list(ROWS))
def test_auto_chooses_the_measured_fastest_method(row):
    example, overrides, fastest = ROWS[row]
    choice = choice_of(example, overrides)
    assert choice.method == fastest, choice.reason
    assert "rho = " in choice.reason and "predicted right-hand sides" in choice.reason


@pytest.mark.slow
@pytest.mark.parametrize("row", list(SLOW_ROWS))
def test_auto_chooses_bdf_where_curvature_makes_the_run_stiff(row):
    example, overrides, fastest = SLOW_ROWS[row]
    choice = choice_of(example, overrides)
    assert choice.method == fastest, choice.reason


@pytest.mark.slow
@pytest.mark.parametrize("row", list(MISSES))
def test_the_measured_misses_of_auto_are_the_documented_ones(row):
    """The rule's known misses (module doc; docs/model.md, "Time integration"): auto runs
    ``erk`` there, which the measurement puts behind the fastest.  Not a success: the
    record of what the documentation says auto does, which fails the day the rule
    changes its choice (then the documentation and this table are due)."""
    example, overrides, fastest = MISSES[row]
    choice = choice_of(example, overrides)
    assert choice.method == "erk", choice.reason
    assert choice.method not in fastest


def test_the_decision_compares_predicted_work():
    """Pure numbers: a stiff estimate (rho * h = 100) gives bdf, an advection-held one at
    rho * h ~ 1 an explicit method, ssp once Dormand-Prince is held by stability and
    SSP(4,3)'s fewer stages per step outweigh its smaller accuracy-held step."""
    stiff = Estimate(rho=1e4, h_bdf=5e-3, h_acc=1e-2, T=5.0)
    assert decide(stiff, True).method == "bdf"
    coarse = Estimate(rho=100.0, h_bdf=6e-3, h_acc=7e-3, T=5.0)
    assert decide(coarse, True).method == "erk"
    fine = Estimate(rho=800.0, h_bdf=3e-3, h_acc=7e-3, T=5.0)
    assert decide(fine, True).method == "ssp"
    assert fine.work("ssp") < fine.work("erk") < fine.work("bdf")
    # no stiffness at all (rho = 0): the explicit steps are the accuracy-held ones
    still = Estimate(rho=0.0, h_bdf=1e-2, h_acc=1e-2, T=1.0)
    assert still.step("erk") == pytest.approx(auto.ACCURACY["erk"] * 1e-2)
    assert still.work("ssp") == pytest.approx(auto.WORK_PER_STEP["ssp"] / (
        auto.ACCURACY["ssp"] * 1e-2))


def test_without_arkode_auto_is_bdf_and_estimates_nothing(monkeypatch):
    assert decide(None, explicit_available=False).method == "bdf"
    monkeypatch.setattr(runner, "arkode_available", lambda: False)
    monkeypatch.setattr(runner, "estimate_of", lambda p: pytest.fail("estimated"))
    ds = simulate(overrides={"grid.cells": 50, "time.t_end": 0.2, "solver.method": "auto"})
    assert ds.attrs["method"] == "mol-cvode-bdf"
    assert ds.attrs["solver_method_requested"] == "auto"
    assert "no ARKODE" in ds.attrs["auto_reason"]


@pytest.mark.skipif(not HAVE, reason="the explicit choice needs sundials4py (Python >= 3.12)")
def test_a_run_records_the_choice_and_its_reason():
    ds = simulate(overrides={"grid.cells": 200, "time.t_end": 0.5, "solver.method": "auto"})
    assert ds.attrs["status"] == "ok"
    assert ds.attrs["method"] == "mol-arkode-erk"        # the coarse avalanche: erk
    assert ds.attrs["solver_method_requested"] == "auto"
    assert "rho*h = " in ds.attrs["auto_reason"]


def test_the_run_line_says_what_auto_ran_and_why(tmp_path, capsys):
    out = tmp_path / "a.nc"
    assert main(["run", "--set", "grid.cells=80", "--set", "time.t_end=0.5", "--set",
                 "solver.method='auto'", "-o", str(out)]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    ran = "mol-arkode-erk" if HAVE else "mol-cvode-bdf"
    assert line.startswith("wrote ") and f"solver.method = 'auto' ran {ran}: " in line
    assert ("rho*h = " if HAVE else "no ARKODE") in line


def test_another_method_records_itself_as_requested():
    ds = simulate(overrides={"grid.cells": 50, "time.t_end": 0.2, "solver.method": "bdf"})
    assert ds.attrs["solver_method_requested"] == "bdf"
    assert "auto_reason" not in ds.attrs


@pytest.mark.parametrize("key, value", [("solver.max_order", 3),
                                        ("solver.linear_solver", "band"),
                                        ("solver.jacobian", "fd"),
                                        ("solver.preconditioner", "lu")])
def test_cvode_only_options_with_auto_are_refused_in_one_line(key, value):
    with pytest.raises(ConfigError) as err:
        load_config({}).with_overrides({"solver.method": "auto", key: value})
    message = str(err.value)
    assert "\n" not in message and key in message and "'auto'" in message


def test_the_trial_covers_the_first_output_interval_at_most_a_twentieth():
    assert list(auto.trial_times(np.linspace(0.0, 5.0, 51))) == [0.0, 0.1]
    assert list(auto.trial_times(np.array([0.0, 5.0]))) == [0.0, 0.25]
