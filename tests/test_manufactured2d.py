"""Manufactured solutions on a surface (bcre_mol.validation.manufactured2d): the observed orders of
the 2-D discretisation on 16^2, 32^2, 64^2 cells (three refinements: four grids with the
8^2 one for the first order).

Tolerances: the orders of the mean errors of R and S between the two finest grids must be
within [1.8, 2.3] for MUSCL (formal order 2; measured 1.99-2.11) and [0.85, 1.3] for
upwind1 (formal order 1; measured 0.96-1.07); the solver's tolerance (rtol 1e-9) is far
below the errors (>= 1e-5), so the orders are the discretisation's.
"""
from __future__ import annotations

import pytest

from bcre_mol.validation.manufactured2d import LAWS, observed_orders, run_ladder

BANDS = {"muscl": (1.8, 2.3), "upwind1": (0.85, 1.3)}


@pytest.mark.slow
@pytest.mark.parametrize("advection", list(BANDS))
@pytest.mark.parametrize("exchange", LAWS)
def test_observed_orders_on_a_surface(exchange, advection):
    errors = run_ladder(exchange, (8, 16, 32, 64), advection)
    orders = observed_orders(errors)
    lo, hi = BANDS[advection]
    assert (errors[-1] < errors[0] / 4).all()               # each field's error shrinks
    assert all(lo <= q <= hi for q in orders[-1]), (errors.tolist(), orders.tolist())
