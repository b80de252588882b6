"""The studies take ``solver.method`` like any other key: a sweep over the methods, a
tolerance ladder and a cross-check of a config that names one (``bdf`` by default, the
ARKODE methods on Python >= 3.12; ``erk`` where ARKODE is missing is refused before
anything runs, in one line naming the key)."""
from __future__ import annotations

import numpy as np
import pytest

from bcre_mol.config.schema import load_config
from bcre_mol.errors import ConfigError
from bcre_mol.integrators import arkode
from bcre_mol.studies import converge, member, parse_vary, plan_sweep, sweep
from bcre_mol.validation.crosscheck import crosscheck_config

SMALL = {"grid": {"cells": 60}, "time": {"t_end": 0.5, "outputs": 3}}
HAVE = arkode.available()
needs_arkode = pytest.mark.skipif(not HAVE, reason="erk needs sundials4py (Python >= 3.12)")
#: what each method's runs record as their ``method``
RAN = {"bdf": "mol-cvode-bdf", "adams": "mol-cvode-adams", "erk": "mol-arkode-erk",
       "ssp": "mol-arkode-ssp"}


def test_a_sweep_over_the_methods_is_planned_like_any_key():
    vary = parse_vary(["solver.method=bdf,adams,auto" + (",erk,ssp" if HAVE else "")])
    plan = plan_sweep(SMALL, vary)
    assert plan.dims == ("solver.method",)
    assert [m.config.solver.method for m in plan.members] == vary["solver.method"]


@pytest.mark.skipif(HAVE, reason="this Python has ARKODE: erk is a valid member")
def test_a_sweep_over_erk_without_arkode_is_refused_up_front():
    with pytest.raises(ConfigError, match=r"solver\.method = 'erk'") as err:
        plan_sweep(SMALL, {"solver.method": ["bdf", "erk"]})
    assert "\n" not in str(err.value)


@pytest.mark.slow
@needs_arkode
def test_sweep_members_run_with_their_method(dask_client, tmp_path):
    methods = ["bdf", "erk", "ssp", "auto"]
    tree = sweep(SMALL, {"solver.method": methods}, client=dask_client,
                 output=tmp_path / "m.nc", progress=False)
    assert list(tree.dataset["status"].values) == ["ok"] * 4
    finals = {}
    for m in methods:
        ds = member(tree, **{"solver.method": m})
        assert ds.attrs["solver_method_requested"] == m
        if m != "auto":
            assert ds.attrs["method"] == RAN[m]
        finals[m] = ds["R"].values[-1]
    # the same solution: every method at rtol 1e-6 (the differences measured < 1e-5)
    for m in methods[1:]:
        assert np.max(np.abs(finals[m] - finals["bdf"])) < 1e-4, m


@pytest.mark.slow
@needs_arkode
def test_a_tolerance_ladder_of_an_explicit_method(dask_client):
    cfg = load_config(SMALL).with_overrides({"solver.method": "erk"})
    ds = converge(cfg, rtols=[1e-4, 1e-5, 1e-6, 1e-7], client=dask_client, progress=False)
    assert np.all(ds.status.values == "ok")
    e = ds.error.sel(field="R", norm="L2").values[:-1]
    assert np.all(np.diff(e) < 0), e           # the time error falls with rtol


@pytest.mark.slow
@needs_arkode
@pytest.mark.parametrize("method, numerics", [("erk", "auto"), ("ssp", "config")])
def test_a_crosscheck_of_a_config_with_an_explicit_method(dask_client, method, numerics):
    """The MOL run of the cross-check is the config's method.  (``ssp`` with the
    cross-check's central stencils at its rtol 1e-9 stops at t = 0.04 with
    ARK_ERR_FAILURE, measured: its own TVD advection is the one it is for.)"""
    cfg = load_config({"grid": {"cells": 40, "x_max": 1.0},
                       "parameters": {"gamma": 0.5, "xi": 0.2},
                       "initial": {"R": "0.3 + 0.1 * sin(2 * pi * x)",
                                   "S": "2 - x + 0.1 * cos(2 * pi * x)"},
                       "time": {"t_end": 0.2}, "solver": {"method": method}})
    ds = crosscheck_config(cfg, [0.02, 0.01], splittings=["lie"], client=dask_client,
                           numerics=numerics, progress=False)
    assert ds.attrs["mol_status"] == "ok" and np.all(ds.status.values == "ok")
    assert f'method = "{method}"' in ds.attrs["mol_config"]
