"""Mass balance (docs/model.md): exact for the conservative rolling equation, visibly
violated by the original BCRE one when rho_s != 1."""
import numpy as np
import pytest

import bcre_mol

BASE = {
    "grid": {"x_min": 0.0, "x_max": 4.0, "cells": 80},
    "time": {"t_end": 2.0, "outputs": 5},
    "initial": {"S": "0.6 * (4 - x)", "R": "0.2 * exp(-((x - 1) / 0.3)**2)"},
    "solver": {"rtol": 1e-8, "atol": 1e-11},
}


def _run(**sections):
    cfg = {k: dict(v) for k, v in BASE.items()}
    for k, v in sections.items():
        cfg.setdefault(k, {}).update(v)
    return bcre_mol.simulate(cfg)


def test_conservative_with_inflow_outflow_and_sources():
    """Every flux through the faces and every source is an ODE state, and the finite
    volume form telescopes: the balance closes to round-off plus the solver's error on
    the three mass states (atol 1e-11 each, rtol 1e-8 of a cumulative mass ~1), so
    1e-7 * mass(0) is a safe bound (it is ~1e-12 in practice)."""
    ds = _run(boundary={"left": "inflow", "inflow_flux": 0.3, "right": "outflow"},
              source={"R": "0.2 * exp(-((x - 2) / 0.2)**2) * (1 + sin(t))",
                      "S": "0.05 * where(x > 3, 1, 0)"})
    assert float(ds.inflow[-1]) == pytest.approx(0.6, rel=1e-6)           # 0.3 * t_end
    assert float(ds.outflow[-1]) > 1e-3                                    # grains left
    assert float(ds.source[-1]) > 0.1
    assert float(abs(ds.mass_error).max()) <= 1e-7 * float(ds.mass[0])
    assert ds.attrs["status"] == "ok"


def test_conservative_periodic_and_wall():
    for left, right in (("periodic", "periodic"), ("wall", "wall")):
        init = {"S": "2 + 0.3 * sin(2 * pi * x / 4)" if left == "periodic" else "0.6 * (4 - x)"}
        ds = _run(boundary={"left": left, "right": right}, initial=init)
        assert float(ds.inflow[-1]) == 0.0 and float(ds.outflow[-1]) == 0.0
        assert float(abs(ds.mass_error).max()) <= 1e-9 * float(ds.mass[0])


def test_bcre_rolling_loses_mass_when_rho_s_is_not_one():
    """B1 gains E / rho_s while S loses E: d(R + S)/dt = (1 - 1/rho_s) E, so with
    rho_s = 2 half of every eroded mass disappears. The error must be far above the
    conservative run's and have the sign of the net exchange."""
    kw = dict(parameters={"rho_s": 2.0}, initial={"S": "1.2 * (4 - x)"})  # h slope 0.6 > 0.5
    cons = _run(**kw)
    orig = _run(model={"rolling": "bcre"}, **kw)
    err = float(orig.mass_error[-1])
    rolling0 = float(orig.R.isel(t=0).sum() * (orig.x[1] - orig.x[0]))
    assert abs(err) > 0.02 * rolling0          # a few % of the rolling mass is lost
    assert abs(err) > 1e6 * float(abs(cons.mass_error).max())
    # the integrated exchange predicts the error: (1 - 1/rho_s) * int sum E dx dt
    rate = (orig.exchange.sum("x") * float(orig.x[1] - orig.x[0])).values
    t = orig.t.values
    predicted = 0.5 * np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))
    assert np.sign(err) == np.sign(predicted)
    assert err == pytest.approx(predicted, rel=0.2)   # trapezoid on 5 output times
