"""Manufactured solutions (bcre_mol.validation.manufactured) and convergence studies
(bcre_mol.validation.convergence): the sympy printer, the derived sources, and the observed
order of every manufactured case."""
import re

import numpy as np
import pytest
import sympy as sp

import bcre_mol
from bcre_mol.validation import manufactured as mf
from bcre_mol.validation.convergence import (FIELDS, NORMS, convergence, error_norms, observed_order,
                                    tolerance_sweep)

x, t = mf.x, mf.t


# ------------------------------------------------------------------ the printer
@pytest.mark.parametrize("expr", [
    sp.Abs(sp.sin(2 * x - t)) * sp.exp(-t),
    sp.Max(x, t, sp.Rational(1, 3)) + sp.Min(x, sp.Float("0.25")),
    sp.Piecewise((x, x < sp.Rational(1, 2)), (1 - x, True)),
    sp.Piecewise((x, sp.Eq(x, 0)), (t, sp.Ne(t, 3)), (2, True)),
    sp.sign(x - sp.Rational(1, 2)) * x + sp.Heaviside(x - sp.Rational(3, 10)),
    sp.Mod(x + t, sp.Rational(1, 3)),
    sp.sinh(x) + sp.cosh(t) + sp.cot(x + 1) + sp.sec(x) + sp.csc(x + 1),
    sp.sqrt(x + 1) ** 3 / (1 + x) ** -2 + sp.E ** x + sp.pi * x + sp.tanh(x) * sp.log(1 + t),
    sp.Float("0.12345678901234567890") * x - x ** 2 + 2 ** (-x),
    sum(sp.sin(k * x) * t ** k for k in range(1, 40)),          # long: balanced, not deep
    sp.prod([x + k for k in range(1, 30)]) / sp.factorial(29),
])
def test_printer_matches_sympy(expr):
    text = mf.to_expression(expr)
    assert mf.check_expression(expr, text) <= 1e-11 * 10


@pytest.mark.parametrize("expr,message", [
    (sp.atan(x), "whitelist"), (sp.Symbol("y") * x, "symbol"), (sp.I * x, "cannot"),
    (sp.oo * x, "cannot"), (sp.Piecewise((x, (x > 0) & (t > 0)), (0, True)), "cannot"),
    (sp.Piecewise((x, x > 0), (t, t > 1)), "final"),
])
def test_printer_refuses_what_the_language_lacks(expr, message):
    with pytest.raises(ValueError, match=message):
        mf.to_expression(expr)


def test_check_expression_catches_a_wrong_print():
    with pytest.raises(AssertionError):
        mf.check_expression(sp.sin(x) + t, "sin(x) + 1.0001 * t")


# ---------------------------------------------------------------- the model
def test_thermodynamic_with_equivalent_velocity_is_alamino_prado():
    """The equivalent velocity makes -beta_e v R equal the Alamino-Prado law (the way the
    paper derives it, end of section 5)."""
    R, S = mf._solution("open")
    _, E_thermo, _ = mf.model_terms(R, S, "thermodynamic", "equivalent", "conservative")
    _, E_ap, _ = mf.model_terms(R, S, "alamino-prado", "constant", "conservative")
    assert sp.simplify(E_thermo - E_ap) == 0


def test_every_case_is_a_valid_config_with_exact_initial_state():
    seen = set()
    for case in mf.all_cases():
        key = (case.name, case.boundary)
        if key in seen:
            continue
        seen.add(key)
        cfg = bcre_mol.load_config(case.config(16))
        for name in ("R", "S"):
            assert len(cfg["source"][name]) <= 1000
        from bcre_mol.pipeline.problem import build_problem
        pb = build_problem(cfg)
        R0, S0 = case.exact(pb.grid.centres, 0.0)
        n = pb.grid.cells
        np.testing.assert_allclose(pb.y0[0:2 * n:2], R0, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(pb.system.fields(pb.y0)["S"], S0, rtol=1e-14, atol=1e-14)


def test_case_matrix_covers_every_law_and_boundary():
    cases = mf.all_cases()
    combos = {(c.exchange, c.velocity, c.rolling, c.scheme) for c in cases
              if c.boundary == "inflow-outflow"}
    assert len(combos) == 4 * 4 * 2 * 2
    assert {c.boundary for c in cases} == set(mf.BOUNDARIES)
    with pytest.raises(ValueError, match="periodic"):
        mf.manufactured_case("alamino-prado", "constant", boundary="periodic")


# ------------------------------------------------------------- convergence
def test_error_norms_and_observed_order():
    n = error_norms(np.array([1.0, -2.0, 0.0, 1.0]), 0.5)
    assert n == {"L1": 2.0, "L2": pytest.approx(np.sqrt(3.0)), "Linf": 2.0}
    order = observed_order([4e-2, 1e-2, 2.5e-3, 0.0], [10, 20, 40, 80])
    np.testing.assert_allclose(order[:2], [2.0, 2.0])
    assert np.isnan(order[2])                          # round-off: no order


def test_convergence_dataset_layout():
    case = mf.manufactured_case("bcre", "constant", "conservative", scheme="first")
    ds = convergence(case.config(), [10, 20], case.exact, formal_order=1, name=case.label)
    assert ds.error.dims == ("field", "norm", "cells")
    assert list(ds.field.values) == list(FIELDS) and list(ds.norm.values) == list(NORMS)
    assert list(ds.cells.values) == [10, 20]
    np.testing.assert_allclose(ds.dx.values, [0.1, 0.05])
    assert np.isnan(ds.order.isel(cells=0)).all() and np.isfinite(ds.order.isel(cells=1)).all()
    assert ds.attrs["formal_order"] == 1 and ds.attrs["time"] == pytest.approx(mf.T_END)
    assert (ds.error > 0).all() and (ds.steps > 0).all()
    with pytest.raises(ValueError):
        convergence(case.config(), [20, 10], case.exact)


def test_tolerance_sweep_layout_and_trend():
    case = mf.manufactured_case("boutreux", "gradient", "bcre", scheme="second")
    ds = tolerance_sweep(case.config(20), [1e-4, 1e-6, 1e-8], exact=case.exact)
    assert list(ds.rtol.values) == [1e-4, 1e-6, 1e-8]
    terr = ds.time_error.sel(norm="L1").max("field").values
    assert terr[-1] < terr[0] / 100                      # the time error follows rtol
    assert (ds.steps.diff("rtol") > 0).all()
    assert np.isfinite(ds.error).all()


def test_a_wrong_source_is_caught():
    """The study can fail: an O(1) inconsistency in the source stops convergence."""
    case = mf.manufactured_case("boutreux", "gradient", "conservative", scheme="second")
    cfg = case.config()
    cfg["source"]["R"] = f"({cfg['source']['R']}) + 0.01 * sin(pi * x)"
    ds = convergence(cfg, [40, 80], case.exact)
    assert float(ds.order.sel(field="R", norm="L1").isel(cells=-1)) < 0.5


# -------------------------------------------------- every case at its order
CASES = mf.all_cases()


def _id(case):
    return re.sub(r"[^A-Za-z0-9]+", "-", case.label).strip("-")


@pytest.mark.parametrize("case", CASES, ids=[_id(c) for c in CASES])
def test_observed_order_reaches_formal_order(case):
    """Observed L1 order on the two finest grids of the study >= formal - 0.2."""
    ds = convergence(case.config(), case.cells[-2:], case.exact,
                     formal_order=case.formal_order)
    orders = ds.order.sel(norm="L1").isel(cells=-1)
    for f in FIELDS:
        assert float(orders.sel(field=f)) >= case.formal_order - 0.2, (
            f"{case.label}: L1 order of {f} = {float(orders.sel(field=f)):.2f}")
