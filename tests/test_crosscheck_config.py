"""The cross-check of any config (bcre_mol.validation.crosscheck.crosscheck_config and
``bcre-mol crosscheck``) and the MOL's central advection against the split's own
semi-discretisation."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import xarray as xr

from bcre_mol.cli import main
from bcre_mol.config.schema import load_config
from bcre_mol.errors import ConfigError
from bcre_mol.pipeline.problem import build_problem
from bcre_mol.validation.crosscheck import (CENTRAL, choose_mol_numerics, crosscheck_config,
                                   format_crosscheck, same_semidiscretisation)
from bcre_mol.validation.splitting import SplitScheme

BASE = {"grid": {"cells": 40, "x_max": 1.0},
        "parameters": {"gamma": 0.5, "kappa": 0.05, "xi": 0.2},
        "initial": {"R": "0.3 + 0.1 * sin(2 * pi * x)", "S": "2 - x + 0.1 * cos(2 * pi * x)"}}


def _config(**keys):
    data = copy.deepcopy(BASE)
    for dotted, value in keys.items():
        section, key = dotted.split("__")
        data.setdefault(section, {})[key] = value
    return load_config(data)


def _split_rate_gap(cfg, h):
    """max |(one Lie step of size h - y) / h - f_MOL(y)| / max |f_MOL(y)| at the initial
    state, the MOL with central advection and slope (the split's stencils)."""
    mol = build_problem(cfg.with_overrides(CENTRAL))
    f = mol.system(0.0, mol.y0)
    n = mol.system.n
    R, S = (np.array(mol.system.fields(mol.y0)[name]) for name in ("R", "S"))
    scheme = SplitScheme(build_problem(cfg.with_overrides({"numerics.slope": "central"})))
    R1, S1 = scheme.step(R.copy(), S.copy(), 0.0, h)
    rate = np.concatenate([(R1 - R) / h, (S1 - S) / h])
    fm = np.concatenate([f[0:2 * n:2], f[1:2 * n:2]])
    return float(np.max(np.abs(rate - fm)) / np.max(np.abs(fm)))


CASES = []
for left, right in [("periodic", "periodic"), ("wall", "outflow"), ("inflow", "outflow"),
                    ("wall", "wall"), ("inflow", "wall")]:
    for v in (1.0, -1.0, 0.0):
        for rolling in ("conservative", "bcre"):
            keys = dict(boundary__left=left, boundary__right=right, parameters__v=v,
                        model__rolling=rolling)
            if left == "inflow":
                keys["boundary__inflow_flux"] = 0.2
            if rolling == "bcre":
                keys.update(parameters__rho_s=1.5, parameters__diffusion=0.05)
            CASES.append(keys)
for exchange in ("bcre", "boutreux", "thermodynamic"):
    CASES.append(dict(model__exchange=exchange))
    CASES.append(dict(model__exchange=exchange, boundary__left="periodic",
                      boundary__right="periodic"))
CASES += [dict(model__velocity="gradient", parameters__alpha=0.0, parameters__beta=0.0,
               parameters__delta=0.7),
          dict(model__velocity="gradient", parameters__alpha=-0.1, parameters__beta=0.3),
          dict(model__velocity="equivalent"),
          dict(source__R="0.1 * x", source__S="0.05"),
          dict(boundary__static_left="fixed", boundary__static_right="fixed",
               boundary__static_right_value=0.5),
          dict(boundary__inflow_flux=0.0, boundary__left="inflow", parameters__v=0.0)]


@pytest.mark.parametrize("keys", CASES, ids=lambda k: ",".join(f"{a.split('__')[1]}={b}"
                                                               for a, b in k.items()))
def test_rule_says_when_the_mol_has_the_split_semidiscretisation(keys):
    """One Lie step of size h equals y + h f(y) + O(h^2) for the split's own semi-discrete
    f, so the gap to the MOL's f is O(h) where they coincide (measured ~1e-5 at h = 1e-6,
    halving with h) and O(1) where they do not (0.4 - 5 measured)."""
    cfg = _config(**keys)
    same, reason = same_semidiscretisation(cfg)
    gap, gap_half = _split_rate_gap(cfg, 1e-6), _split_rate_gap(cfg, 5e-7)
    if same:
        assert gap < 1e-3 and gap_half < 0.7 * gap, (reason, gap, gap_half)
    else:
        assert gap > 0.05 and gap_half > 0.05, (reason, gap)


MATCHED = """
title = "matched, advection on"
[grid]
x_max = 1.0
cells = 50
[model]
rolling = "bcre"
exchange = "boutreux"
[parameters]
gamma = 0.25
kappa = 0.1
xi = 0.2
rho_s = 1.5
diffusion = 0.02
v = 0.5
[boundary]
left = "periodic"
right = "periodic"
[initial]
R = "0.3 + 0.1 * sin(2 * pi * x)"
S = "1 + 0.1 * cos(2 * pi * x)"
[time]
t_end = 0.5
outputs = 2
"""


@pytest.mark.slow
def test_crosscheck_of_a_matched_config_shows_the_splitting_orders(dask_client):
    ds = crosscheck_config(MATCHED, [0.1, 0.05, 0.025, 0.0125], client=dask_client,
                           progress=False)
    assert ds.attrs["matched"] == 1 and "central" in ds.attrs["mol_numerics"]
    assert np.all(ds.status.values == "ok") and ds.attrs["mol_status"] == "ok"
    assert list(ds.dt.values) == [0.1, 0.05, 0.025, 0.0125]
    p = ds.order.sel(norm="L2").values               # (splitting, dt, field)
    # same semi-discretisation: the difference is the splitting error alone, order 1
    # (Lie) and 2 (Strang); MOL at rtol 1e-9 is far below these differences (>= 1e-7)
    assert np.all(p[0, 1:] >= 0.75) and np.all(p[0, 1:] <= 1.3), p[0]
    assert np.all(p[1, 1:] >= 1.8) and np.all(p[1, 1:] <= 2.3), p[1]
    assert "expected order 1 (lie) and 2 (strang)" in format_crosscheck(ds)


@pytest.mark.slow
def test_crosscheck_with_the_configs_muscl_levels_off(dask_client):
    ds = crosscheck_config(MATCHED, [0.1, 0.05, 0.025, 0.0125], splittings=["strang"],
                           numerics="config", client=dask_client, progress=False)
    assert ds.attrs["matched"] == 0 and "muscl" in ds.attrs["mol_numerics"]
    d = ds.difference.sel(splitting="strang", field="S", norm="L2").values
    # muscl + upwind slope against the split's central stencils: an O(dx) gap in S
    # that no dt removes (measured 2.5e-4 at every dt)
    assert d[-1] > 0.5 * d[0]


@pytest.mark.parametrize("kwargs,needle", [
    (dict(dt=[0.1], config_keys={"model.velocity": "slope"}), "model.velocity = 'slope'"),
    (dict(dt=[0.1, -0.05]), "--dt"),
    (dict(dt=[0.1, 0.1]), "repeated"),
    (dict(dt=[0.1], splittings=["euler"]), "--splitting euler"),
    (dict(dt=[0.1], numerics="upwind"), "--numerics"),
])
def test_crosscheck_refuses_before_running(kwargs, needle):
    keys = kwargs.pop("config_keys", {})
    cfg = load_config(MATCHED).with_overrides(keys)
    with pytest.raises(ConfigError, match=needle):
        crosscheck_config(cfg, client=object(), **kwargs)   # a client that cannot run


@pytest.mark.slow
def test_cli_crosscheck(dask_client, tmp_path, capsys):
    cfg = tmp_path / "m.toml"
    cfg.write_text(MATCHED)
    out = tmp_path / "cc"
    code = main(["crosscheck", str(cfg), "--dt", "0.1,0.05", "--splitting", "strang",
                 "--set", "time.outputs=51",       # output interval 0.01 < dt
                 "-o", str(out), "--scheduler", dask_client.scheduler.address])
    io = capsys.readouterr()
    assert code == 0, io.err
    assert "same semi-discretisation" in io.out and "strang" in io.out
    assert sorted(p.name for p in out.iterdir()) == ["crosscheck.csv", "crosscheck.nc",
                                                     "crosscheck.png"]
    ds = xr.load_dataset(out / "crosscheck.nc")
    assert ds.difference.dims == ("splitting", "dt", "field", "norm")
    # compared at t_end only, so the output interval does not cap the split's step
    assert ds.dt_used.sel(splitting="strang").values.tolist() == [0.1, 0.05]
    assert len((out / "crosscheck.csv").read_text().splitlines()) == 1 + 2 * 2 * 3


@pytest.mark.parametrize("argv,needle", [
    (["crosscheck", "fig5-barrier", "--dt", "0.1"], "model.velocity = 'slope'"),
    (["crosscheck", "--dt", "0.1,abc"], "--dt"),
    (["crosscheck", "--dt", "0.1", "--splitting", "lie,euler"], "euler"),
    (["crosscheck"], "--dt"),
    pytest.param(["crosscheck", "--dt", "0.1", "--scheduler", "tcp://127.0.0.1:9"],
                 "--scheduler", marks=pytest.mark.slow),                      # a 2 s connect
])
def test_bad_crosscheck_arguments_exit_2(tmp_path, monkeypatch, capsys, argv, needle):
    import distributed
    started = []
    monkeypatch.setattr(distributed, "LocalCluster", lambda *a, **k: started.append(1))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(argv))
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and len(err) == 1 and needle in err[0], err
    assert started == [] and list(tmp_path.iterdir()) == []


def test_bad_numerics_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["crosscheck", "--dt", "0.1", "--numerics", "upwind"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--numerics upwind" in err[0]


def test_auto_keeps_the_configs_numerics_where_R_comes_near_zero():
    """The default avalanche has the split's semi-discretisation, but its rolling heap is
    a Gaussian on a bare pile: central advection would undershoot (the MOL then stalls at
    max_steps), so ``auto`` keeps muscl and says why."""
    central, same, reason = choose_mol_numerics(load_config(None))
    assert same and not central and "near 0" in reason
    assert choose_mol_numerics(load_config(None), "central")[0] is True
    assert choose_mol_numerics(load_config(MATCHED))[:2] == (True, True)
    gradient = load_config(MATCHED).with_overrides({"model.velocity": "gradient",
                                                    "parameters.beta": 0.3})
    assert choose_mol_numerics(gradient)[:2] == (False, False)
