"""ARKODE's explicit methods (``solver.method = "erk" | "ssp"``) beside CVODE's.

ARKODE (``sundials4py``) exists for Python >= 3.12 only, so this file has two halves that
exclude each other: on a Python with it, the driver's contract, the observed order, the
bundled examples against BDF, mass and ``R >= 0``, interrupts and restarts across
methods; on a Python without it (3.11), that the methods are refused in one line, exit 2.
The skip of one half is the split of supported Pythons, not a test that could not pass:
each half is meaningless on the other Python (CI runs both, ``.ci/run``).  The refusals
of a method's foreign options run on both.
"""
from __future__ import annotations

import numpy as np
import pytest

import bcre_mol
from bcre_mol import load_config, simulate
from bcre_mol.cli import main
from bcre_mol.examples import list_examples, load_example
from bcre_mol.integrators import arkode
from bcre_mol.integrators.arkode import ArkodeUnavailable, integrate_arkode
from bcre_mol.io.dataset import open_dataset

HAVE = arkode.available()
needs_arkode = pytest.mark.skipif(not HAVE, reason="sundials4py (ARKODE) exists for "
                                  "Python >= 3.12 only; the refusal tests run here instead")
without_arkode = pytest.mark.skipif(HAVE, reason="this Python has sundials4py: the methods "
                                    "run (the tests above) instead of being refused")
METHODS = ("erk", "ssp")
T = np.linspace(0.0, 1.0, 5)


def decay(t, y, ydot):
    ydot[:] = -np.arange(1, y.size + 1) * y


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# --------------------------------------------------------------------------------------
# Python 3.11: refused, in one line
# --------------------------------------------------------------------------------------
@without_arkode
@pytest.mark.parametrize("method", METHODS)
def test_a_method_is_refused_in_one_line_on_a_python_without_arkode(method, tmp_path,
                                                                      capsys):
    out = tmp_path / "out.nc"
    assert main(["run", "--quiet", "-o", str(out), "--set",
                 f'solver.method="{method}"']) == 2
    line = one_error_line(capsys)
    assert f"solver.method = '{method}'" in line and "3.12" in line and "'bdf'" in line
    assert not out.exists()
    with pytest.raises(ArkodeUnavailable, match="Python >= 3.12"):
        integrate_arkode(decay, np.ones(3), T, method=method)


# --------------------------------------------------------------------------------------
# every Python: options an explicit method does not take
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("key, value", [("linear_solver", '"band"'), ("jacobian", '"fd"'),
                                        ("preconditioner", '"lu"'), ("max_order", "3")])
@pytest.mark.parametrize("method", METHODS)
def test_an_option_an_explicit_method_does_not_take_is_refused(method, key, value,
                                                               tmp_path, capsys):
    assert main(["run", "--quiet", "-o", str(tmp_path / "o.nc"), "--set",
                 f'solver.method="{method}"', "--set", f"solver.{key}={value}"]) == 2
    line = one_error_line(capsys)
    # on 3.11 the method itself is refused first; with ARKODE, the option is named
    assert (f"solver.{key} = " in line and f"solver.method = '{method}'" in line
            if HAVE else "needs SUNDIALS ARKODE" in line), line
    assert not (tmp_path / "o.nc").exists()


def test_cvode_methods_keep_their_options_and_the_bdf_attribute():
    """The CVODE path as before: the options load, and the Dataset says mol-cvode-bdf."""
    cfg = load_config({"solver": {"method": "bdf", "linear_solver": "band", "max_order": 3}})
    assert cfg.solver.max_order == 3
    ds = simulate({"grid": {"cells": 40}, "time": {"t_end": 0.2, "outputs": 3},
                   "solver": {"method": "bdf"}})
    assert ds.attrs["method"] == "mol-cvode-bdf" and ds.attrs["linear_solver"] == "band"


# --------------------------------------------------------------------------------------
# the driver's contract (as cvode.integrate's)
# --------------------------------------------------------------------------------------
@needs_arkode
@pytest.mark.parametrize("method", METHODS)
def test_the_driver_reaches_every_output_with_the_exact_solution(method):
    # rtol 1e-8 on a smooth decay: both methods' global error is ~1e-9 (measured); 1e-6
    # relative leaves room and still fails a wrong coefficient or a lost output
    r = integrate_arkode(decay, np.ones(3), T, method=method, rtol=1e-8, atol=1e-12)
    assert r.status == "ok" and r.success and r.steps > 0 and r.rhs_evals > r.steps
    assert r.method == f"mol-arkode-{method}" and r.linear_solver == "none"
    np.testing.assert_array_equal(r.t, T)
    np.testing.assert_allclose(r.y, np.exp(-np.outer(T, np.arange(1, 4))), rtol=1e-6)


@needs_arkode
@pytest.mark.parametrize("method", METHODS)
def test_the_monitor_stops_the_run_and_the_snapshot_holds_the_current_state(method):
    seen = []

    def monitor(t, steps, snapshot):
        res = snapshot()
        seen.append((t, res.t[-1], res.y[-1].copy()))
        return t > 0.3

    r = integrate_arkode(decay, np.ones(3), T, method=method, monitor=monitor)
    assert r.status == "interrupted" and "stopped at t" in r.message
    assert list(r.t[:2]) == [0.0, 0.25] and r.t[-1] > 0.3 and len(r.t) == 3
    t, t_snap, y_snap = seen[-1]
    assert t == t_snap == r.t[-1]
    np.testing.assert_array_equal(y_snap, r.y[-1])


def _tracebacks(tb):
    while tb is not None:
        yield tb
        tb = tb.tb_next


@needs_arkode
def test_an_exception_fails_the_run_and_keyboard_interrupt_propagates():
    def bad(t, y, ydot):
        if t > 0.5:
            raise ValueError("boom")
        decay(t, y, ydot)

    r = integrate_arkode(bad, np.ones(3), T)
    assert r.status == "failed" and "ValueError: boom" in r.message
    assert r.t[-1] <= 0.5 + 1e-12 and list(r.t[:3]) == [0.0, 0.25, 0.5]

    def interrupt(t, y, ydot):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as info:
        integrate_arkode(interrupt, np.ones(3), T, method="ssp")
    # the re-raised exception keeps no view of ARKODE's vectors (a frame of the callback
    # holding one outlives ARKODE's memory, and its collection, whenever it comes,
    # corrupted the heap for a later run in the process)
    frames = [tb.tb_frame for tb in _tracebacks(info.value.__traceback__)]
    callback = [fr for fr in frames if fr.f_code.co_name in ("__call__", "interrupt")]
    assert callback and all(not fr.f_locals for fr in callback)
    with pytest.raises(KeyboardInterrupt):         # from progress, as with CVODE
        integrate_arkode(decay, np.ones(3), T, progress=lambda t, k: (_ for _ in ()).throw(
            KeyboardInterrupt))


@needs_arkode
def test_max_steps_and_a_constraint_that_cannot_hold(capfd):
    r = integrate_arkode(decay, np.ones(3), T, max_steps=3, rtol=1e-10)
    assert r.status == "failed" and "solver.max_steps = 3" in r.message and r.steps == 3

    def down(t, y, ydot):                 # drives y[0] below 0 at t = 0.5
        ydot[:] = -1.0

    r = integrate_arkode(down, np.full(2, 0.5), T, method="ssp", nonnegative=[0])
    assert r.status == "failed" and "ARK_CONSTR_FAIL" in r.message and r.y[-1][0] >= 0
    assert capfd.readouterr().err == ""    # SUNDIALS prints nothing: the message says it


@needs_arkode
def test_the_state_given_to_the_rhs_is_read_only():
    seen = []

    def f(t, y, ydot):
        seen.append(y.flags.writeable)
        ydot[:] = 0.0

    integrate_arkode(f, np.ones(2), T)
    assert seen and not any(seen)


# --------------------------------------------------------------------------------------
# the observed order, on a step ladder
# --------------------------------------------------------------------------------------
def rotation(t, y, ydot):
    """y = (cos phi, sin phi), phi = t + t^2 / 2: smooth, nonlinear in t, exact."""
    w = 1.0 + t
    ydot[0] = -w * y[1]
    ydot[1] = w * y[0]


@needs_arkode
@pytest.mark.parametrize("method, order", [("erk", 5), ("ssp", 3)])
def test_observed_order_on_a_fixed_step_ladder(method, order):
    """A fixed-step ladder (h = 0.1 ... 0.0125 to t = 2), not a tolerance ladder: the
    adaptive controller makes the error only roughly proportional to a power of the
    tolerance, the fixed step measures the method's order itself.  Measured: Dormand-
    Prince 5.24, 5.16, 5.05 (fit 5.15); SSP(4,3) 3.10, 2.96, 2.97 (fit 3.01).  Allowed:
    the nominal order +- 0.3, which a method one order off fails."""
    hs = np.array([0.1, 0.05, 0.025, 0.0125])
    phi = 2.0 + 2.0 ** 2 / 2
    errors = []
    for h in hs:
        r = integrate_arkode(rotation, np.array([1.0, 0.0]), np.array([0.0, 2.0]),
                             method=method, fixed_step=h)
        assert r.status == "ok" and r.steps == round(2.0 / h)
        errors.append(np.abs(r.y[-1] - [np.cos(phi), np.sin(phi)]).max())
    errors = np.array(errors)
    pairs = np.log2(errors[:-1] / errors[1:])
    fit = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    assert np.all(np.abs(pairs - order) < 0.3) and abs(fit - order) < 0.3, (pairs, fit)


# --------------------------------------------------------------------------------------
# the bundled examples: against BDF, mass, R >= 0
# --------------------------------------------------------------------------------------
#: relative L1 difference of the final R and S to BDF's at the default tolerances (rtol
#: 1e-6): BDF's own error is a few rtol and the explicit methods are more accurate, so
#: the difference is BDF's error; measured at most 7.4e-6 (open-table), bound 100 rtol
AGREE = 1e-4
#: |mass_error| / max mass: the explicit methods integrate the mass states with the
#: fields, so the balance holds to round-off (measured <= 3e-15)
MASS = 1e-12
#: erk keeps no constraint: Dormand-Prince undershoots in the tails of R by up to ~1.3
#: atol on these runs (~9 atol at 3200 cells); ssp keeps R >= 0 exactly (constraints)
UNDERSHOOT = 10.0


def small(name: str, method: str):
    cfg = load_example(name)
    cells = cfg.get("grid.cells")
    return cfg.with_overrides({"time.t_end": min(0.5, cfg.get("time.t_end")),
                               "time.outputs": 3, "solver.method": method,
                               "grid.cells": [16, 16] if isinstance(cells, list) else 100})


@needs_arkode
@pytest.mark.slow
@pytest.mark.parametrize("name", list_examples())
def test_every_example_with_each_method_agrees_with_bdf_and_keeps_mass_and_r(name):
    bdf = simulate(small(name, "bdf"))
    for method in METHODS:
        ds = simulate(small(name, method))
        assert ds.attrs["status"] == "ok" and ds.attrs["method"] == f"mol-arkode-{method}"
        for var in ("R", "S"):
            ref = bdf[var].values[-1]
            diff = np.abs(ds[var].values[-1] - ref).sum() / max(np.abs(ref).sum(), 1e-300)
            assert diff <= AGREE, (method, var, diff)
        mass = float(np.abs(ds["mass"].values).max())
        assert float(np.abs(ds["mass_error"].values).max()) <= MASS * mass, method
        atol = ds_atol(ds)
        floor = 0.0 if method == "ssp" else -UNDERSHOOT * atol
        assert float(ds["R"].values.min()) >= floor, (method, float(ds["R"].values.min()))


def ds_atol(ds) -> float:
    return load_config(ds.attrs["config"]).solver.atol


@needs_arkode
def test_the_default_run_with_erk_keeps_r_within_its_bound():
    """The full default example (400 cells, t = 5): R's undershoot measured -1.3e-9."""
    ds = simulate({"solver": {"method": "erk"}})
    assert ds.attrs["status"] == "ok"
    assert float(ds["R"].values.min()) >= -UNDERSHOOT * 1e-9
    assert float(np.abs(ds["mass_error"].values).max()) <= MASS * float(ds["mass"].max())


# --------------------------------------------------------------------------------------
# interrupt, checkpoint, restart: a file written by one method continued by another
# --------------------------------------------------------------------------------------
BASE = {"grid": {"cells": 200}, "time": {"t_end": 1.0, "outputs": 5}}


@needs_arkode
@pytest.mark.parametrize("first, second", [("bdf", "erk"), ("erk", "ssp"), ("ssp", "bdf")])
def test_stopped_by_the_monitor_written_and_continued_by_another_method(first, second,
                                                                        tmp_path):
    straight = simulate({**BASE, "solver": {"method": "bdf"}})
    part = tmp_path / "part.nc"
    with pytest.raises(bcre_mol.IntegrationError) as stop:
        bcre_mol.run({**BASE, "solver": {"method": first}}, output=part,
                     checkpoint_every=0, monitor=lambda t, steps, snap: t > 0.4)
    assert stop.value.dataset.attrs["status"] == "interrupted"
    written = open_dataset(part)
    assert written.attrs["status"] == "interrupted"
    assert written.attrs["method"] == (f"mol-cvode-{first}" if first == "bdf"
                                       else f"mol-arkode-{first}")
    t_stop = float(written.t[-1])
    assert 0.4 < t_stop < 0.5
    rest = simulate({**BASE, "initial": {"from": str(part)}, "solver": {"method": second}})
    assert rest.attrs["status"] == "ok" and float(rest.t[0]) == t_stop
    for var in ("R", "S"):           # the bound of the examples (AGREE), same reason
        ref = straight[var].values[-1]
        diff = np.abs(rest[var].values[-1] - ref).sum() / np.abs(ref).sum()
        assert diff <= AGREE, (var, diff)


@needs_arkode
def test_a_checkpoint_of_an_explicit_run_is_a_file_to_continue(tmp_path):
    """Checkpoints go through the same monitor: an ssp run checkpointed as often as the
    run control allows (checkpoint_every tiny) leaves a complete file whose last state
    continues with erk."""
    out = tmp_path / "run.nc"
    ds = bcre_mol.run({**BASE, "solver": {"method": "ssp"}}, output=out,
                      checkpoint_every=1e-9)
    assert ds.attrs["status"] == "ok" and ds.attrs["method"] == "mol-arkode-ssp"
    again = simulate({**BASE, "time": {"t_end": 1.2, "outputs": 3},
                      "initial": {"from": str(out)}, "solver": {"method": "erk"}})
    assert again.attrs["status"] == "ok" and float(again.t[0]) == 1.0
