"""Studies on Dask (bcre_mol.studies): sweeps and convergence, with real worker
processes (the two-worker LocalCluster of the test run, ``dask_client``)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

import bcre_mol
from bcre_mol.cli import main
from bcre_mol.errors import ConfigError
from bcre_mol.studies import converge, member, parse_vary, plan_sweep, read_sweep, sweep
from bcre_mol.studies.convergence import error_norms, observed_orders, restrict, richardson
from bcre_mol.studies.engine import Outcome
from bcre_mol.studies.sweeps import _tree, split_values, write_sweep

#: a member of ~0.05 s: the default example, coarse and short
SMALL = {"grid": {"cells": 60}, "time": {"t_end": 0.5, "outputs": 3}}
SMALL_TOML = """
[grid]
cells = 60
[time]
t_end = 0.5
outputs = 3
"""
#: a smooth periodic case (the paper's model, MC + FBE2, with curvature); central dS/dx
#: because the default Godunov |dS/dx| is first order by design
SMOOTH = {
    "grid": {"x_max": 1.0},
    "parameters": {"gamma": 1.0, "kappa": 0.01, "xi": 0.2},
    "boundary": {"left": "periodic", "right": "periodic"},
    "initial": {"R": "0.3 + 0.1 * sin(2 * pi * x)", "S": "1 + 0.1 * cos(2 * pi * x)"},
    "time": {"t_end": 0.5, "outputs": 2},
    "numerics": {"slope": "central"},
    "solver": {"rtol": 1e-8, "atol": 1e-10},
}


def _same_data(a: xr.Dataset, b: xr.Dataset) -> bool:
    """Every variable and coordinate bitwise equal (attrs hold wall times: not compared)."""
    return (set(a.variables) == set(b.variables)
            and all(np.array_equal(a[v].values, b[v].values) for v in a.variables))


# ------------------------------------------------------------------ --vary parsing
def test_split_values_keeps_brackets_and_quotes_together():
    assert split_values("1, 2.5,[3, 4],'a,b', \"c\"") == ["1", "2.5", "[3, 4]", "'a,b'",
                                                           '"c"']


def test_parse_vary_reads_toml_values():
    vary = parse_vary(["parameters.gamma=0.5,1,2", "model.exchange=bcre,'boutreux'",
                       "time.outputs=[0.1, 0.2],3"])
    assert vary == {"parameters.gamma": [0.5, 1, 2], "model.exchange": ["bcre", "boutreux"],
                    "time.outputs": [[0.1, 0.2], 3]}


@pytest.mark.parametrize("items,needle", [
    (["parameters.gamma"], "KEY=V1,V2"),
    (["parameters.gamma="], "KEY=V1,V2"),
    (["parameters.gamma=1,,2"], "empty value"),
    (["parameters.gamma=1", "parameters.gamma=2"], "given twice"),
])
def test_parse_vary_rejects(items, needle):
    with pytest.raises(ConfigError, match=needle):
        parse_vary(items)


def test_plan_product_and_zip():
    plan = plan_sweep(SMALL, {"parameters.gamma": [0.5, 1.0, 2.0], "grid.cells": [30, 60]})
    assert plan.shape == (3, 2) and plan.dims == ("parameters.gamma", "grid.cells")
    assert len(plan.members) == 6 and len({m.group for m in plan.members}) == 6
    m = plan.members[3]                              # C order: gamma index 1, cells index 1
    assert m.position == (1, 1) and m.overrides == {"parameters.gamma": 1.0, "grid.cells": 60}
    assert m.config.get("parameters.gamma") == 1.0 and m.config.get("grid.cells") == 60
    zipped = plan_sweep(SMALL, {"parameters.gamma": [0.5, 1.0], "grid.cells": [30, 60]},
                        zip=True)
    assert zipped.shape == (2,) and [m.overrides for m in zipped.members] == [
        {"parameters.gamma": 0.5, "grid.cells": 30}, {"parameters.gamma": 1.0, "grid.cells": 60}]


@pytest.mark.parametrize("vary,zip_,needle", [
    ({"parameters.gama": [1, 2]}, False, "parameters.gama"),
    ({"parameters.gamma": ["a", 1]}, False, "parameters.gamma"),
    ({"parameters.gamma": [-1.0]}, False, "parameters.gamma"),
    ({"grid.cells": [2, 10]}, False, "grid.cells"),
    ({"nosuch.key": [1]}, False, "nosuch"),
    ({"parameters.gamma": [1, 1]}, False, "given twice"),
    ({"parameters.gamma": [1, 2, 1.0]}, False, "given twice"),
    ({"parameters.gamma": [1, 2], "grid.cells": [30]}, True, "--zip"),
    ({}, False, "--vary"),
])
def test_plan_validates_every_member_up_front(vary, zip_, needle):
    with pytest.raises(ConfigError, match=needle.replace(".", r"\.")):
        plan_sweep(SMALL, vary, zip=zip_)


# ---------------------------------------------------------------------- sweeps
@pytest.fixture(scope="module")
def small_sweep(dask_client, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s.nc"
    vary = {"parameters.gamma": [0.5, 2.0], "grid.cells": [40, 60]}
    tree = sweep(SMALL, vary, client=dask_client, output=out, progress=False)
    return out, vary, tree


@pytest.mark.slow
def test_sweep_members_equal_the_same_runs_made_serially(small_sweep):
    out, vary, tree = small_sweep
    summary = tree.ds
    assert summary["status"].dims == ("parameters.gamma", "grid.cells")
    assert summary["status"].shape == (2, 2) and np.all(summary["status"].values == "ok")
    for gamma in vary["parameters.gamma"]:
        for cells in vary["grid.cells"]:
            serial = bcre_mol.simulate(bcre_mol.load_config(SMALL).with_overrides(
                {"parameters.gamma": gamma, "grid.cells": cells}))
            where = {"parameters.gamma": gamma, "grid.cells": cells}
            got = member(tree, **where)
            # same code, same inputs, one thread per worker: bitwise equal
            assert _same_data(got, serial), where
            assert got.attrs["config"] == serial.attrs["config"]
            assert got.attrs["steps"] == serial.attrs["steps"]
            point = summary.sel(where)
            assert int(point.steps) == serial.attrs["steps"]
            assert float(point.mass_error_final) == float(serial.mass_error[-1])
            assert float(point.t_final) == pytest.approx(0.5)


@pytest.mark.slow
def test_sweep_file_holds_summary_and_every_member(small_sweep):
    out, vary, tree = small_sweep
    summary = xr.load_dataset(out)                          # the root group
    assert list(summary["parameters.gamma"].values) == [0.5, 2.0]
    assert list(summary["grid.cells"].values) == [40, 60]
    for name in ("status", "message", "steps", "rhs_evals", "jac_evals", "wall_time_s",
                 "member_wall_time_s", "mass_error_final", "mass_error_max", "group"):
        assert name in summary, name
    group = str(summary["group"].sel({"parameters.gamma": 2.0, "grid.cells": 40}).item())
    one = xr.load_dataset(out, group=group)                 # members on their own grids
    assert one.sizes["x"] == 40 and "gamma = 2.0" in one.attrs["config"]
    back = read_sweep(out)
    assert _same_data(member(back, **{"parameters.gamma": 2.0, "grid.cells": 40}), one)
    assert not list(out.parent.glob(".*tmp"))               # written atomically


@pytest.mark.slow
def test_adding_a_member_changes_no_other(dask_client, small_sweep):
    _, _, tree = small_sweep
    more = sweep(SMALL, {"parameters.gamma": [0.5, 1.0, 2.0], "grid.cells": [40, 60]},
                 client=dask_client, progress=False)
    for gamma in (0.5, 2.0):
        for cells in (40, 60):
            where = {"parameters.gamma": gamma, "grid.cells": cells}
            assert _same_data(member(more, **where), member(tree, **where)), where


@pytest.mark.slow
def test_zip_sweep_has_one_member_dimension(dask_client):
    tree = sweep(SMALL, {"parameters.gamma": [0.5, 2.0], "grid.cells": [40, 60]}, zip=True,
                 client=dask_client, progress=False)
    s = tree.ds
    assert s["status"].dims == ("member",) and s.sizes["member"] == 2
    assert list(s["grid.cells"].values) == [40, 60]
    assert member(tree, member=1).sizes["x"] == 60


@pytest.mark.slow
def test_failed_member_is_isolated_and_recorded(dask_client, tmp_path):
    ok_R = "0.3 * exp(-((x - 2) / 0.3)**2)"
    vary = {"solver.max_steps": [5, 100000],            # 5 steps: the integrator stops
            "initial.R": [ok_R, "x - 5"]}               # negative R: refused in the worker
    tree = sweep(SMALL, vary, client=dask_client, output=tmp_path / "f.nc", progress=False)
    s = tree.ds
    at = {k: dict(zip(["solver.max_steps", "initial.R"], k)) for k in
          [(5, ok_R), (100000, ok_R), (5, "x - 5"), (100000, "x - 5")]}
    assert s.sel(at[(100000, ok_R)]).status.item() == "ok"
    failed = s.sel(at[(5, ok_R)])
    assert failed.status.item() == "failed" and "max_steps" in failed.message.item()
    partial = member(tree, **at[(5, ok_R)])
    assert partial.attrs["status"] == "failed" and float(partial.t[-1]) < 0.5
    for key in ((5, "x - 5"), (100000, "x - 5")):
        bad = s.sel(at[key])
        assert bad.status.item() == "error" and "initial.R" in bad.message.item()
        assert bad.group.item() == "" and bad.steps.item() == -1
    # the ok member is what a serial run gives: the failures did not touch it
    serial = bcre_mol.simulate(bcre_mol.load_config(SMALL))
    assert _same_data(member(tree, **at[(100000, ok_R)]), serial)
    assert s.attrs["members_ok"] == 1 and s.attrs["members_failed"] == 1
    assert s.attrs["members_error"] == 2


@pytest.mark.slow
def test_resume_skips_finished_members(dask_client, tmp_path):
    out = tmp_path / "r.nc"
    first = sweep(SMALL, {"parameters.gamma": [0.5, 2.0]}, client=dask_client, output=out,
                  progress=False)
    logged = []
    again = sweep(SMALL, {"parameters.gamma": [0.5, 1.0, 2.0]}, client=dask_client,
                  output=out, resume=True, progress=False, log=logged.append)
    assert any("2 of 3 members kept" in line for line in logged), logged
    for gamma in (0.5, 2.0):
        old = member(first, **{"parameters.gamma": gamma})
        new = member(again, **{"parameters.gamma": gamma})
        # not run again: even the measured wall time is the stored one
        assert new.attrs["wall_time_s"] == old.attrs["wall_time_s"]
        assert _same_data(new, old)
    assert again.ds.status.sel({"parameters.gamma": 1.0}).item() == "ok"
    assert list(xr.load_dataset(out)["parameters.gamma"].values) == [0.5, 1.0, 2.0]


@pytest.mark.slow
def test_resume_runs_members_that_did_not_finish(dask_client, tmp_path):
    """An interrupted sweep is written with the unfinished members ``not-run``; a member
    that raised (e.g. lost with its worker) is ``error``: resume runs both."""
    out = tmp_path / "i.nc"
    vary = {"parameters.gamma": [0.5, 1.0, 2.0]}
    plan = plan_sweep(SMALL, vary)
    done = sweep(SMALL, {"parameters.gamma": [0.5]}, client=dask_client, progress=False)
    kept = member(done, **{"parameters.gamma": 0.5})
    outcomes = {0: Outcome("ok", "", kept, 0.1),
                1: Outcome("error", "lost in the cluster: KilledWorker", None, 0.0)}
    write_sweep(_tree(plan, outcomes, None), out)           # member 2: not-run
    assert list(xr.load_dataset(out).status.values) == ["ok", "error", "not-run"]
    logged = []
    tree = sweep(SMALL, vary, client=dask_client, output=out, resume=True, progress=False,
                 log=logged.append)
    assert any("1 of 3 members kept" in line for line in logged), logged
    assert list(tree.ds.status.values) == ["ok", "ok", "ok"]
    assert member(tree, **{"parameters.gamma": 0.5}).attrs["wall_time_s"] == \
        kept.attrs["wall_time_s"]


# ------------------------------------------------------------------ convergence
def test_measures():
    assert np.array_equal(restrict(np.arange(12.0), 4), [1.5, 5.5, 9.5])
    L1, L2, Linf = error_norms(np.full(50, -0.2), 2.0 / 50)
    assert (L1, Linf) == (pytest.approx(0.4), pytest.approx(0.2))
    assert L2 == pytest.approx(0.2 * math.sqrt(2.0))
    h = np.array([0.1, 0.05, 0.025])
    p = observed_orders(h, np.stack([3 * h ** 2, h]))
    assert np.all(np.isnan(p[:, 0])) and np.allclose(p[:, 1:], [[2, 2], [1, 1]])


@pytest.mark.parametrize("h", [(0.4, 0.2, 0.1), (0.3, 0.2, 0.05)])   # ratio 2; uneven
def test_richardson_recovers_a_power_law(h):
    f = [1.5 - 0.7 * x ** 1.7 for x in h]
    f0, p, err = richardson(h, f)
    # exact data: only round-off (and brentq's xtol ~1e-12 for the uneven ratios)
    assert f0 == pytest.approx(1.5, abs=1e-9) and p == pytest.approx(1.7, abs=1e-8)
    assert err == pytest.approx(0.7 * h[-1] ** 1.7, rel=1e-6)
    assert all(math.isnan(v) for v in richardson(h, [1.0, 1.2, 1.1]))  # not monotone


@pytest.fixture(scope="module")
def smooth_ladder(dask_client):
    return converge(SMOOTH, cells=[25, 50, 100, 200], client=dask_client, progress=False)


@pytest.mark.slow
def test_converge_reports_second_order_on_a_smooth_case(smooth_ladder):
    ds = smooth_ladder
    assert list(ds.cells.values) == [25, 50, 100, 200] and np.all(ds.status.values == "ok")
    assert np.all(np.isnan(ds.error.values[..., -1]))           # the finest is the reference
    for f in ("R", "S"):
        e = ds.error.sel(field=f, norm="L1").values[:-1]
        assert np.all(np.diff(e) < 0), e
        # muscl (van Leer) is second order; the limiter clips at the extrema of sin/cos,
        # so the observed order from successive differences is 1.7-2.0 here
        p = ds.order_difference.sel(field=f, norm="L2").values[2]
        assert 1.6 <= p <= 2.4, (f, p)
        # against the finest grid the last order is biased up by log2(5/4) = 0.32
        q = ds.order.sel(field=f, norm="L1").values[2]
        assert 1.7 <= q <= 2.8, (f, q)
    # rolling mass converges at about second order, and its Richardson value lies beyond
    # the finest grid's value by the error estimate
    v = ds.value.sel(functional="rolling_mass").values
    r = ds.richardson.sel(functional="rolling_mass").item()
    assert 1.5 <= ds.richardson_order.sel(functional="rolling_mass").item() <= 2.5
    assert abs(r - v[-1]) == pytest.approx(ds.richardson_error.sel(
        functional="rolling_mass").item())
    assert abs(r - v[-1]) < abs(v[-1] - v[-2])


def test_converge_rejects_bad_ladders():
    with pytest.raises(ConfigError, match="nested"):
        converge(SMOOTH, cells=[25, 60, 120])
    with pytest.raises(ConfigError, match="at least three"):
        converge(SMOOTH, cells=[25, 50])
    with pytest.raises(ConfigError, match="not both"):
        converge(SMOOTH, cells=[25, 50, 100], rtols=[1e-4, 1e-5, 1e-6])
    with pytest.raises(ConfigError, match="--fields"):
        converge(SMOOTH, cells=[25, 50, 100], fields=["Q"])
    with pytest.raises(ConfigError, match="--time"):
        converge(SMOOTH, cells=[25, 50, 100], time=0.3)
    with pytest.raises(ConfigError, match="--rtol"):
        converge(SMOOTH, rtols=[1e-4, 1e-5, 2.0])


@pytest.mark.slow
def test_tolerance_ladder(dask_client):
    ds = converge(SMALL, rtols=[1e-4, 1e-6, 1e-5, 1e-7], client=dask_client, progress=False)
    assert list(ds.rtol.values) == [1e-4, 1e-5, 1e-6, 1e-7]          # loosest first
    assert np.allclose(ds.atol.values, 1e-3 * ds.rtol.values)         # config ratio kept
    e = ds.error.sel(field="R", norm="L2").values[:-1]
    # the time error falls with rtol; CVODE's global error is not proportional to rtol
    # (the step controller and the BDF order change with it): slopes 0.3-0.9 measured
    assert np.all(np.diff(e) < 0), e
    assert np.all(ds.order.sel(field="R", norm="L2").values[1:-1] > 0.1)
    assert np.all(np.diff(ds.steps.values) > 0)    # tighter tolerance, more steps


# ---------------------------------------------------------------------- the CLI
def _files(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.slow
def test_cli_sweep(dask_client, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL_TOML)
    out = tmp_path / "s.nc"
    code = main(["sweep", str(cfg), "--vary", "parameters.gamma=0.5,2", "--vary",
                 "solver.max_steps=5,100000", "-o", str(out),
                 "--scheduler", dask_client.scheduler.address, "--functionals",
                 "rolling_mass,R_max"])
    io = capsys.readouterr()
    assert code == 1                       # two members failed (max_steps = 5)
    assert "4 members (2 ok, 2 failed)" in io.out
    assert io.err.count("failed") == 2 and "max_steps" in io.err
    s = xr.load_dataset(out)
    assert s.status.sel({"solver.max_steps": 100000}).values.tolist() == ["ok", "ok"]
    assert np.all(np.isfinite(s.rolling_mass.values)) and "R_max" in s
    assert _files(tmp_path) == ["c.toml", "s.nc"]


@pytest.mark.slow
def test_cli_converge(dask_client, tmp_path, capsys):
    outdir = tmp_path / "conv"
    code = main(["converge", "--set", "grid.cells=40", "--set", "time.t_end=0.5",
                 "--set", "time.outputs=2", "--cells", "40,80,160", "--fields", "R",
                 "-o", str(outdir), "--scheduler", dask_client.scheduler.address])
    io = capsys.readouterr()
    assert code == 0, io.err
    assert "field R" in io.out and "Richardson" in io.out
    assert _files(outdir) == ["convergence.csv", "convergence.nc", "convergence.png"]
    assert (outdir / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = (outdir / "convergence.csv").read_text().splitlines()
    assert rows[0].startswith("cells,dx,field,norm,error,order")
    assert len(rows) == 1 + 3 * 1 * 3                 # 3 grids x 1 field x 3 norms
    ds = xr.load_dataset(outdir / "convergence.nc")
    assert ds.error.sel(field="R", norm="L2").values[0] > ds.error.sel(
        field="R", norm="L2").values[1] > 0


@pytest.fixture
def no_cluster(monkeypatch):
    """Records any attempt to start a LocalCluster (a bad argument must start nothing)."""
    import distributed
    started = []

    def refuse(*args, **kwargs):
        started.append(1)
        raise AssertionError("a cluster was started")
    monkeypatch.setattr(distributed, "LocalCluster", refuse)
    return started


@pytest.mark.parametrize("argv,needle", [
    (["sweep", "--vary", "parameters.gamma=1", "--vary", "parameters.gamm=1,2"],
     "parameters.gamm"),
    (["sweep", "--vary", "parameters.gamma=1,abc"], "parameters.gamma"),
    (["sweep", "--vary", "grid.cells=100,1.5"], "grid.cells"),
    (["sweep", "--vary", "model.exchange=bcre,magic"], "model.exchange"),
    (["sweep", "--vary", "parameters.gamma=1,2", "--vary", "grid.cells=10", "--zip"], "--zip"),
    pytest.param(["sweep", "--vary", "parameters.gamma=1,2", "--scheduler", "tcp://127.0.0.1:9"],
                 "--scheduler tcp://127.0.0.1:9", marks=pytest.mark.slow),   # a 2 s connect
    (["sweep", "--vary", "parameters.gamma=1,2", "--workers", "0"], "--workers"),
    (["sweep", "--vary", "parameters.gamma=1,2", "--resume", "-o", "missing.toml",
      "--functionals", "mass"], "--functionals"),
    (["sweep"], "--vary"),
    (["converge", "--cells", "100,150,300"], "nested"),
    (["converge", "--cells", "100,2x0,400"], "--cells"),
    (["converge", "--cells", "100,200,400", "--fields", "R,Q"], "--fields"),
    (["converge", "--rtol", "1e-4,1e-5,1e-6", "--cells", "100,200,400"], "not both"),
    (["converge"], "--cells"),
    pytest.param(["converge", "--cells", "100,200,400", "--scheduler", "tcp://127.0.0.1:9"],
                 "--scheduler", marks=pytest.mark.slow),                      # a 2 s connect
])
def test_bad_study_arguments_exit_2_start_nothing(tmp_path, monkeypatch, capsys, no_cluster,
                                                   argv, needle):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(argv))
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and len(err) == 1 and needle in err[0], err
    assert "Traceback" not in err[0]
    assert no_cluster == [] and _files(tmp_path) == []


def test_resume_of_a_file_that_is_not_a_sweep_is_exit_2(tmp_path, capsys, no_cluster):
    out = tmp_path / "run.nc"
    assert main(["run", "-o", str(out), "--quiet", "--set", "grid.cells=40",
                 "--set", "time.t_end=0.2"]) == 0
    code = main(["sweep", "--vary", "parameters.gamma=1,2", "-o", str(out), "--resume"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "not a bcre-mol sweep file" in err[0]
    assert no_cluster == []


def test_interrupt_writes_the_finished_members(tmp_path, monkeypatch):
    """Ctrl-C during a sweep: what finished is written, the rest is ``not-run``."""
    from bcre_mol.studies import sweeps as sweep_module
    from bcre_mol.studies.engine import run_member

    def one_then_interrupt(client, tasks, **kwargs):
        yield 1, run_member(*tasks[1][1])           # the second member finishes first
        raise KeyboardInterrupt
    monkeypatch.setattr(sweep_module, "run_tasks", one_then_interrupt)
    out = tmp_path / "i.nc"
    with pytest.raises(sweep_module.SweepInterrupted) as info:
        sweep(SMALL, {"parameters.gamma": [0.5, 1.0, 2.0]}, client=object(), output=out,
              progress=False)
    assert isinstance(info.value, KeyboardInterrupt)
    s = xr.load_dataset(out)
    assert list(s.status.values) == ["not-run", "ok", "not-run"]
    assert s.attrs["members_not_run"] == 2 and info.value.path == out
