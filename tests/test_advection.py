"""Pure advection (gamma = 0: no exchange) on a periodic domain: the solution is the
initial profile translated by v t, and the error falls at the scheme's order."""
import numpy as np
import pytest

import bcre_mol

L, V, T = 10.0, 1.0, 2.0
PROFILE = "0.2 + 0.5 * exp(-((x - 3) / 0.8)**2)"


def _exact(x, t):
    xs = np.mod(x - V * t, L)
    d = np.minimum(np.abs(xs - 3), L - np.abs(xs - 3))
    return 0.2 + 0.5 * np.exp(-(d / 0.8) ** 2)


def _l1_error(cells, scheme):
    ds = bcre_mol.simulate({
        "grid": {"x_min": 0.0, "x_max": L, "cells": cells},
        "parameters": {"gamma": 0.0, "v": V},
        "boundary": {"left": "periodic", "right": "periodic"},
        "initial": {"R": PROFILE, "S": "1.0"},
        "time": {"t_end": T, "outputs": 2},
        "numerics": {"advection": scheme},
        "solver": {"rtol": 1e-10, "atol": 1e-12},
    })
    x = ds.x.values
    err = np.abs(ds.R.isel(t=-1).values - _exact(x, T)).sum() * (L / cells)
    np.testing.assert_allclose(ds.S.isel(t=-1), 1.0, atol=1e-12)   # gamma = 0: S untouched
    return err


@pytest.mark.parametrize("scheme,formal,cells", [("upwind1", 1.0, [100, 200, 400, 800]),
                                                 ("muscl", 2.0, [50, 100, 200, 400]),
                                                 ("central", 2.0, [50, 100, 200, 400])])
def test_translation_converges_at_formal_order(scheme, formal, cells):
    errs = np.array([_l1_error(n, scheme) for n in cells])
    orders = np.log2(errs[:-1] / errs[1:])
    # time error ~1e-9 (rtol 1e-10) is far below the spatial errors measured here
    assert errs[-1] < errs[0] / 2 ** (formal * 3 - 1)
    assert orders[-1] >= formal - 0.2, (errs, orders)
    assert orders[-1] <= formal + 0.5, (errs, orders)   # not a lucky cancellation
