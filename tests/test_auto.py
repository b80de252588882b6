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

The choice before the run is tested through :func:`decide` on the package's own estimate,
which needs no ARKODE, so the table runs on Python 3.11 too.

Where that first choice is wrong (:data:`SWITCHES`), the run itself is tested: a large
exchange rate, ``gamma = 1000`` on 400 cells (bdf 0.39-0.86 s, erk 0.92-2.08 s, ssp
0.65-1.43 s: the fast exchange is an initial transient, which is all the trial sees, so it
predicts BDF's step 10 times too small), and the table pile to its steady state (64^2, t =
20: BDF's and SSP's steps grow once the pile settles, after the trial).  Both start with
erk; a recheck on the way (past a tenth of the run) hands the rest to BDF (the
exchange) or to SSP (the pile), and the reason says when.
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
#: row -> (example, overrides, the measured fastest: any of these): where the first choice
#: is erk and the run gives way to the fastest at a recheck
SWITCHES = {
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


def switched_run(row):
    """The auto run of a row of SWITCHES: ``(result, first choice)``."""
    example, overrides, _ = SWITCHES[row]
    p = problem(example, overrides)
    first = decide(runner.estimate_of(p), explicit_available=True)
    return runner.solve(p, method="auto"), first


def check_switch(row):
    """The first choice is erk, which the measurement puts behind the fastest (what the
    first output interval shows: a fast transient, a pile not yet settled); a recheck
    hands the rest of the run to one of the fastest, and the reason says when."""
    result, first = switched_run(row)
    fastest = SWITCHES[row][2]
    assert first.method == "erk" and first.method not in fastest, first.reason
    assert result.status == "ok", result.message
    ran = result.method.split("+")
    assert ran[0] == "mol-arkode-erk" and len(ran) >= 2, result.method
    assert ran[-1].rsplit("-", 1)[1] in fastest, result.method
    reason = result.stats["auto_reason"]
    assert reason.count("; then at t = ") == len(ran) - 1, reason


@pytest.mark.skipif(not HAVE, reason="the explicit choice needs sundials4py (Python >= 3.12)")
def test_a_fast_exchange_starts_explicit_and_gives_way_to_bdf():
    check_switch("large gamma")


@pytest.mark.slow
@pytest.mark.skipif(not HAVE, reason="the explicit choice needs sundials4py (Python >= 3.12)")
def test_the_pile_to_its_steady_state_leaves_erk_at_a_recheck():
    check_switch("pile to steady")


@pytest.mark.skipif(not HAVE, reason="the explicit choice needs sundials4py (Python >= 3.12)")
def test_a_switched_run_agrees_with_bdf_and_keeps_mass_and_r_nonnegative():
    """The fast exchange run by auto (erk, then BDF from t = 1.5) against BDF alone: the
    same output times, the final R and S within 2e-4 in the mean (each method is within
    6e-5 of a tight reference, benchmarks/methods.py: the bound is their sum with a
    margin of 1.7), the mass balance to 1e-12 of the mass (BDF's own: 2e-9 absolute on a
    mass of 27, i.e. 7e-11 relative; the hand-over clips R by at most a round-off) and
    R >= 0 at every output."""
    overrides = {"grid.cells": 400, "parameters.gamma": 1000.0}
    a = simulate(overrides={**overrides, "solver.method": "auto"})
    b = simulate(overrides={**overrides, "solver.method": "bdf"})
    assert "+" in a.attrs["method"] and a.attrs["steps"] > 0
    np.testing.assert_array_equal(a.t, b.t)
    for name in ("R", "S"):
        assert float(np.abs(a[name].isel(t=-1) - b[name].isel(t=-1)).mean()) < 2e-4
    assert float(np.abs(a.mass_error).max()) < 1e-12 * float(a.mass.max())
    assert float(a.R.min()) >= 0.0


@pytest.mark.skipif(not HAVE, reason="the explicit choice needs sundials4py (Python >= 3.12)")
def test_a_switched_run_stops_and_checkpoints_as_one_run():
    """A monitor that stops the fast exchange after the hand-over to BDF: the snapshot it
    is given holds every output of both parts in order from t = 0, its steps count both,
    and the stopped result says it is auto's, so a checkpoint written from it would."""
    p = problem(None, {"grid.cells": 400, "parameters.gamma": 1000.0})
    seen = {}

    def monitor(t, steps, snapshot):
        if t > 2.0:
            seen["snap"], seen["steps"] = snapshot(), steps
            return True
        return False

    result = runner.solve(p, monitor=monitor, method="auto")
    assert result.status == "interrupted"
    snap = seen["snap"]
    assert snap.method == "mol-arkode-erk+mol-cvode-bdf"
    assert snap.t[0] == p.t_out[0] and np.all(np.diff(snap.t) > 0)
    np.testing.assert_array_equal(snap.t[:-1], p.t_out[:snap.t.size - 1])
    assert snap.steps == seen["steps"] == result.steps
    assert snap.stats["solver_method_requested"] == "auto"
    assert "then at t = " in snap.stats["auto_reason"]


def test_an_explicit_run_is_looked_at_again_past_a_tenth_and_three_tenths():
    assert auto.recheck_indices(np.linspace(0.0, 10.0, 11)) == [1, 3]
    assert auto.recheck_indices(np.linspace(0.0, 10.0, 101)) == [10, 30]
    assert auto.recheck_indices(np.array([0.0, 1.0])) == []          # no output between
    assert auto.recheck_indices(np.array([0.0, 0.5, 10.0])) == []   # both past: the end
    assert auto.recheck_indices(np.array([0.0, 2.0, 4.0, 10.0])) == [1, 2]


def test_a_recheck_needs_stability_held_steps_and_a_rest_worth_ten_estimates():
    """Only where the explicit steps are at the stability limit may BDF's be much
    longer, and only a long enough rest pays for an estimate."""
    rho, limit = 100.0, auto.BETA["erk"] / 100.0
    assert auto.worth_rechecking("erk", rho, 0.9 * limit, 1e4, 100.0)
    assert not auto.worth_rechecking("erk", rho, 0.5 * limit, 1e4, 100.0)   # accuracy-held
    assert not auto.worth_rechecking("erk", rho, 0.9 * limit, 900.0, 100.0)  # short rest
    assert not auto.worth_rechecking("ssp", rho, 0.9 * limit, 1e4, 100.0)   # ssp's beta
    assert not auto.worth_rechecking("erk", 0.0, 1.0, 1e4, 100.0)           # rho = 0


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
    monkeypatch.setattr(runner, "estimate_of", lambda *a: pytest.fail("estimated"))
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


def test_auto_is_the_default_method():
    assert load_config({}).solver.method == "auto"


def test_cvode_only_options_with_auto_apply_to_its_bdf_parts():
    """A stiff run (strong curvature, ``kappa = 2`` on 3000 cells: BDF on either Python)
    with ``linear_solver = "sparse"`` and an order cap of 2: its Newton iteration takes
    the sparse LU and its order stays at 2 or below, bit for bit what ``bdf`` with the
    same keys gives."""
    keys = {"grid.cells": 3000, "time.t_end": 0.1, "parameters.kappa": 2.0,
            "solver.linear_solver": "sparse", "solver.max_order": 2}
    ds = simulate(overrides={**keys, "solver.method": "auto"})
    assert ds.attrs["method"] == "mol-cvode-bdf"
    assert ds.attrs["linear_solver"] == "sparse" and ds.attrs["max_order"] == "2"
    bdf = simulate(overrides={**keys, "solver.method": "bdf"})
    assert np.array_equal(ds.R.values, bdf.R.values)


def test_an_order_cap_above_bdfs_with_auto_is_refused_in_one_line():
    with pytest.raises(ConfigError) as err:
        load_config({}).with_overrides({"solver.method": "auto", "solver.max_order": 6})
    message = str(err.value)
    assert "\n" not in message and "solver.max_order" in message and "'auto'" in message


def test_the_runs_step_budget_bounds_its_trial():
    """``solver.max_steps`` below the trial's 40 steps bounds the trial too: a config whose
    steps cost seconds each (a source of 1e300) must not spend 40 of them before its
    budget of one is looked at."""
    p = problem(None, {"grid.cells": 200, "solver.max_steps": 3})
    assert runner.estimate_of(p).steps <= 3
    assert runner.estimate_of(p, 2).steps <= 2
    assert runner.estimate_of(problem(None, {"grid.cells": 200})).steps > 3


def test_the_trial_covers_the_first_output_interval_at_most_a_twentieth():
    assert list(auto.trial_times(np.linspace(0.0, 5.0, 51))) == [0.0, 0.1]
    assert list(auto.trial_times(np.array([0.0, 5.0]))) == [0.0, 0.25]


@pytest.mark.skipif(not HAVE, reason="the explicit choice needs sundials4py (Python >= 3.12)")
def test_a_switched_run_keeps_to_the_runs_step_budget():
    """solver.max_steps counts the steps of every part: the fast exchange stopped by a
    budget that the hand-over to BDF leaves short fails in BDF, with the config's
    budget in its message."""
    p = problem(None, {"grid.cells": 400, "parameters.gamma": 1000.0})
    whole = runner.solve(p, method="auto")
    budget = whole.steps - 50
    result = runner.solve(p, method="auto", max_steps=budget)
    assert result.status == "failed" and result.steps <= budget
    assert result.method.endswith("mol-cvode-bdf")
    assert f"solver.max_steps = {budget} " in result.message
