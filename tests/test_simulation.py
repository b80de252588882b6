"""simulate(): the Dataset layout (docs/model.md, "Output"), rerun from attrs["config"],
restart."""
import time

import numba.core.event
import numpy as np
import pytest

import bcre_mol
from bcre_mol.models.line.system import SemiDiscreteSystem
from bcre_mol.io.dataset import open_dataset, write_netcdf

SMALL = """
title = "small avalanche"
[grid]
cells = 60
[time]
t_end = 1.0
outputs = 6
"""


@pytest.fixture(scope="module")
def ds():
    return bcre_mol.simulate(SMALL)


def test_layout(ds):
    assert set(ds.coords) >= {"t", "x", "x_edges"}
    assert ds.sizes["t"] == 6 and ds.sizes["x"] == 60 and ds.sizes["x_face"] == 61
    for name in ("R", "S", "h", "rolling_height", "v", "exchange"):
        assert ds[name].dims == ("t", "x")
    for name in ("mass", "inflow", "outflow", "source", "mass_error"):
        assert ds[name].dims == ("t",)
    for name in list(ds.data_vars) + ["t", "x", "x_edges"]:
        assert "units" in ds[name].attrs and "long_name" in ds[name].attrs, name
    np.testing.assert_allclose(ds.t, np.linspace(0, 1, 6))
    np.testing.assert_allclose(ds.x_edges[[0, -1]], [0.0, 10.0])
    for key in ("title", "config", "status", "steps", "rhs_evals", "jac_evals", "wall_time_s",
                "bcre_mol", "sksundae", "numpy", "Conventions"):
        assert key in ds.attrs, key
    assert ds.attrs["title"] == "small avalanche"
    assert ds.attrs["status"] == "ok" and ds.attrs["steps"] > 0
    assert ds.attrs["Conventions"] == "CF-1.10"


def test_fields_are_consistent(ds):
    np.testing.assert_allclose(ds.h, ds.S / 1.0)
    assert float(ds.R.min()) >= -1e-9                 # the R >= 0 constraint
    # constant velocity law: v = 1 everywhere
    np.testing.assert_allclose(ds.v, 1.0)
    # the exchange output is dS/dt: compare with the finite difference of S in time
    dSdt = ds.S.differentiate("t")
    mid = ds.exchange.isel(t=slice(1, -1))
    scale = float(abs(mid).max())
    assert float(abs(dSdt.isel(t=slice(1, -1)) - mid).max()) < 0.2 * scale


def test_rerun_from_config_attribute_is_identical(ds, tmp_path):
    path = write_netcdf(ds, tmp_path / "a.nc")
    again = bcre_mol.simulate(open_dataset(path).attrs["config"])
    np.testing.assert_array_equal(again.R.values, ds.R.values)
    np.testing.assert_array_equal(again.S.values, ds.S.values)


def test_restart_equals_one_run(tmp_path):
    """Stop at t = 0.5, restart from the file to t = 1: equal to the uninterrupted run
    to the solver's tolerance (rtol 1e-8, atol 1e-10: a restart resets the BDF history,
    so the two runs take different steps; 1e-6 absolute on O(1) fields is ~100x the
    local tolerance accumulated over the run)."""
    base = bcre_mol.load_config(SMALL).with_overrides({"solver.rtol": 1e-8, "solver.atol": 1e-10})
    full = bcre_mol.simulate(base)
    first = bcre_mol.simulate(base.with_overrides({"time.t_end": 0.5, "time.outputs": 3}))
    path = write_netcdf(first, tmp_path / "first.nc")
    second = bcre_mol.simulate(base.with_overrides({"initial.from": str(path), "time.outputs": 3}))
    assert float(second.t[0]) == pytest.approx(0.5) and float(second.t[-1]) == pytest.approx(1.0)
    np.testing.assert_allclose(second.R.isel(t=-1), full.R.isel(t=-1), atol=1e-6)
    np.testing.assert_allclose(second.S.isel(t=-1), full.S.isel(t=-1), atol=1e-6)


@pytest.mark.parametrize("undershoot, runs", [(-2.3e-10, True), (-1e-3, False)])
def test_restart_clips_an_explicit_methods_undershoot_and_refuses_a_deeper_one(
        ds, tmp_path, undershoot, runs):
    """An explicit method keeps R >= 0 only to within its tolerance (erk left -2.3e-10 in
    the default example's tail): a restart clips undershoots of at most 100 atol (1e-7
    at the default atol) at 0 and starts there; -1e-3 is refused in one line."""
    low = ds.copy(deep=True)
    low["R"].values[-1, -3] = undershoot
    path = write_netcdf(low, tmp_path / "low.nc")
    cfg = bcre_mol.load_config(SMALL).with_overrides(
        {"initial.from": str(path), "time.t_end": float(ds.t[-1]) + 0.1, "time.outputs": 2})
    if runs:
        again = bcre_mol.simulate(cfg)
        assert again.R.values[0, -3] == 0.0 and again.attrs["status"] == "ok"
    else:
        with pytest.raises(bcre_mol.ConfigError, match=r"initial\.from: the rolling phase "
                                                         r"must be >= 0, but is -0\.001"):
            bcre_mol.simulate(cfg)


def test_restart_on_another_grid_is_a_config_error(ds, tmp_path):
    path = write_netcdf(ds, tmp_path / "a.nc")
    cfg = bcre_mol.load_config(SMALL).with_overrides({"initial.from": str(path), "grid.cells": 61})
    with pytest.raises(bcre_mol.ConfigError, match="initial.from"):
        bcre_mol.simulate(cfg)


def test_restart_t_end_before_file_time(ds, tmp_path):
    path = write_netcdf(ds, tmp_path / "a.nc")
    cfg = bcre_mol.load_config(SMALL).with_overrides({"initial.from": str(path)})
    with pytest.raises(bcre_mol.ConfigError, match="time.t_end"):
        bcre_mol.simulate(cfg)


def test_failed_integration_carries_partial_result():
    cfg = bcre_mol.load_config(SMALL).with_overrides({"solver.max_steps": 15})
    with pytest.raises(bcre_mol.IntegrationError) as info:
        bcre_mol.simulate(cfg)
    part = info.value.dataset
    assert part.attrs["status"] == "failed" and "max_steps" in part.attrs["message"]
    assert 0 < float(part.t[-1]) < 1.0
    assert part.sizes["t"] >= 2


def test_negative_initial_R_is_a_config_error():
    with pytest.raises(bcre_mol.ConfigError, match="initial.R"):
        bcre_mol.simulate({"initial": {"R": "x - 5", "S": "1"}})


def test_nan_initial_is_a_config_error():
    with pytest.raises(bcre_mol.ConfigError, match="initial.S"):
        bcre_mol.simulate({"initial": {"R": "0", "S": "log(x - 5)"}})


def test_thermodynamic_equivalent_equals_alamino_prado_run():
    """Term for term the same dS/dt (end of section 5), with the same (equivalent)
    velocity in the rolling flux: the right-hand sides agree to round-off, so the two
    runs agree far below the solver tolerance (rtol 1e-9; we allow 1e-8 absolute)."""
    common = {"grid": {"cells": 80}, "time": {"t_end": 1.0, "outputs": 3},
              "solver": {"rtol": 1e-9, "atol": 1e-12}}
    ap = bcre_mol.simulate({**common, "model": {"exchange": "alamino-prado", "velocity": "equivalent"}})
    th = bcre_mol.simulate({**common, "model": {"exchange": "thermodynamic", "velocity": "equivalent"}})
    np.testing.assert_allclose(th.S.isel(t=-1), ap.S.isel(t=-1), atol=1e-8)
    np.testing.assert_allclose(th.R.isel(t=-1), ap.R.isel(t=-1), atol=1e-8)
    np.testing.assert_allclose(th.exchange.isel(t=0), ap.exchange.isel(t=0), rtol=1e-12, atol=1e-15)


def test_smoothed_slope_switch_makes_the_barrier_with_exchange_tractable():
    """fig5-barrier with the exchange on: the sharp switch of eq. velo chatters at the
    crater bottom (measured: > 20000 steps to reach t = 2.3); a switch width of 0.02
    in dh/dx takes ~1500 steps to t = 6.  We require completion within 6000 steps."""
    from bcre_mol.examples import load_example
    cfg = load_example("fig5-barrier").with_overrides({
        "parameters.gamma": 0.1, "parameters.slope_switch_width": 0.02,
        "solver.max_steps": 6000})
    ds = bcre_mol.simulate(cfg)
    assert ds.attrs["status"] == "ok" and float(ds.t[-1]) == pytest.approx(6.0)
    assert float(abs(ds.mass_error).max()) < 1e-6 * float(ds.mass[0])


# ------------------------------------------------------------------ the clocks of a run
#: how long the mocked compilations below take: far above what the integration of
#: ``TINY`` (a few milliseconds) takes, so the comparisons below are not timings but a
#: test of which clock the sleep was booked on
SLEEP = 0.5
TINY = {"grid.cells": 40, "time.t_end": 0.05, "time.outputs": 2}


def test_compile_time_is_recorded_apart(ds):
    """``compile_time_s`` (the warm-up of the kernels) and ``wall_time_s`` (the
    integration) are both attributes, both non-negative, the integration's positive."""
    assert ds.attrs["compile_time_s"] >= 0.0
    assert ds.attrs["wall_time_s"] > 0.0


def test_warm_up_is_not_in_the_wall_time(monkeypatch):
    """A warm-up that compiles (mocked: it sleeps SLEEP seconds) is booked on
    ``compile_time_s``, not on the integration's ``wall_time_s``."""
    warm_up = SemiDiscreteSystem.warm_up

    def slow_warm_up(self, *args, **kwargs):
        time.sleep(SLEEP)
        warm_up(self, *args, **kwargs)

    monkeypatch.setattr(SemiDiscreteSystem, "warm_up", slow_warm_up)
    out = bcre_mol.simulate(SMALL, overrides=TINY)
    assert out.attrs["compile_time_s"] >= SLEEP
    assert 0.0 < out.attrs["wall_time_s"] < SLEEP


def test_compilation_during_the_integration_is_taken_out(monkeypatch):
    """A kernel compiled during the integration (mocked: the first right-hand side
    raises numba's compile event around a sleep of SLEEP seconds) moves from
    ``wall_time_s`` to ``compile_time_s``."""
    rhs_function = SemiDiscreteSystem.rhs_function

    def compiling_rhs_function(self):
        rhs, first = rhs_function(self), [True]

        def wrapped(t, y, ydot):
            if first[0]:
                first[0] = False
                with numba.core.event.trigger_event("numba:compile", data={}):
                    time.sleep(SLEEP)
            return rhs(t, y, ydot)
        return wrapped

    monkeypatch.setattr(SemiDiscreteSystem, "rhs_function", compiling_rhs_function)
    out = bcre_mol.simulate(SMALL, overrides=TINY)
    assert out.attrs["status"] == "ok"
    assert out.attrs["compile_time_s"] >= SLEEP
    assert 0.0 < out.attrs["wall_time_s"] < SLEEP
