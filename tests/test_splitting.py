"""The operator-splitting reference (validation/splitting.py): each sub-step against an
exact solution, the splitting orders against the MOL solver, agreement for every
supported law, the honest mass balance, and the API."""
from __future__ import annotations

import numpy as np
import pytest

import bcre_mol
from bcre_mol import ConfigError, load_config
from bcre_mol.discretisation import GhostCells
from bcre_mol.validation import crosscheck, splitting
from bcre_mol.validation.splitting import (crank_nicolson, cyclic_tridiagonal_solve, ftcs,
                                  lax_wendroff, rk4)

G = 2


def grid(n, a=0.0, b=1.0):
    dx = (b - a) / n
    return a + dx * (np.arange(n) + 0.5), dx


def order(e_coarse, e_fine, ratio=2.0):
    return np.log(e_coarse / e_fine) / np.log(ratio)


# ------------------------------------------------------------------ linear algebra
def test_cyclic_tridiagonal_solve_matches_dense():
    rng = np.random.default_rng(1)
    n = 9
    lo, up = rng.normal(size=n), rng.normal(size=n)
    di = 4.0 + rng.random(n)
    A = np.diag(di) + np.diag(lo[1:], -1) + np.diag(up[:-1], 1)
    A[0, -1], A[-1, 0] = lo[0], up[-1]
    rhs = rng.normal(size=n)
    assert np.allclose(cyclic_tridiagonal_solve(lo, di, up, rhs), np.linalg.solve(A, rhs),
                       rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kinds", [("periodic", "periodic"), ("even", "constant"),
                                   ("constant", "constant"), ("linear", "linear"),
                                   ("odd", "odd"), ("odd", "linear")])
def test_implicit_solve_folds_the_ghost_cells(kinds):
    """The folded tridiagonal equals the dense ``I - h L G`` built from GhostCells.matrix()."""
    n = 7
    ghost = GhostCells(n, G, *kinds, 0.3, -0.2)
    rng = np.random.default_rng(2)
    lo, di, up = rng.normal(size=n), 3.0 + rng.random(n), rng.normal(size=n)
    L = np.zeros((n, n + 2 * G))
    for i in range(n):
        L[i, G + i - 1], L[i, G + i], L[i, G + i + 1] = lo[i], di[i], up[i]
    Gm, _ = ghost.matrix()
    A = L @ Gm.toarray()
    rhs = rng.normal(size=n)
    got = splitting._solve_implicit(ghost, lo, di, up, rhs)
    assert np.allclose(got, np.linalg.solve(A, rhs), rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------- sub-steps vs exact
def _advect(n, steps, t=0.5, v=0.7):
    x, dx = grid(n)
    ghost = GhostCells(n, G, "periodic", "periodic")
    u = np.sin(2 * np.pi * x)
    for _ in range(steps):
        u = crank_nicolson(u, ghost, dx, t / steps, first=-v)
    return np.max(np.abs(u - np.sin(2 * np.pi * (x - v * t))))


def test_crank_nicolson_advection_exact_solution():
    """``du/dt = -v du/dx``: translation; second order in dx and dt together."""
    e1, e2 = _advect(64, 32), _advect(128, 64)
    assert e2 < 2e-3 and order(e1, e2) > 1.9


def _diffuse(n, steps, kind, t=0.1, g=0.3, b=0.4):
    x, dx = grid(n)
    if kind == "periodic":
        ghost = GhostCells(n, G, "periodic", "periodic")
        u, k, base = np.cos(2 * np.pi * x), 2 * np.pi, 0.0
    else:  # held face values b at both ends (the static phase's "fixed")
        ghost = GhostCells(n, G, "odd", "odd", b, b)
        u, k, base = b + np.sin(np.pi * x), np.pi, b
    exact = base + (u - base) * np.exp(-g * k * k * t)
    for _ in range(steps):
        u = crank_nicolson(u, ghost, dx, t / steps, second=g)
    return np.max(np.abs(u - exact))


@pytest.mark.parametrize("kind", ["periodic", "fixed"])
def test_crank_nicolson_diffusion_exact_solution(kind):
    e1, e2 = _diffuse(40, 10, kind), _diffuse(80, 20, kind)
    assert e2 < 1e-3 and order(e1, e2) > 1.9


def _burgers(n, steps, t=0.3):
    """``du/dt = -u du/dx`` (f(u) = -u) by linearised CN, and the exact solution
    ``u = u0(x - u t)`` by characteristics (smooth: the shock forms at t ~ 0.8)."""
    x, dx = grid(n)
    ghost = GhostCells(n, G, "periodic", "periodic")
    u0 = lambda s: 0.5 + 0.2 * np.sin(2 * np.pi * s)  # noqa: E731
    u = u0(x)
    for _ in range(steps):
        u = crank_nicolson(u, ghost, dx, t / steps, first=-u, dfirst=-np.ones(n))
    w = u0(x)
    for _ in range(200):
        w = u0(x - w * t)
    return u, w


def test_crank_nicolson_nonlinear_is_second_order_in_time():
    """Frozen Jacobian (Beam-Warming) linearisation: O(tau^2) for a u-dependent f."""
    u1, exact = _burgers(400, 15)
    u2, _ = _burgers(400, 30)
    u4, _ = _burgers(400, 60)
    assert np.max(np.abs(u4 - exact)) < 2e-4
    assert order(np.max(np.abs(u1 - u2)), np.max(np.abs(u2 - u4))) > 1.9


def test_rk4_is_fourth_order():
    exact = 1.0 / (1.0 + 2.0)
    err = []
    for steps in (20, 40):
        u, tau = np.array([1.0]), 2.0 / steps
        for j in range(steps):
            u = rk4(u, j * tau, tau, lambda w, s: -w * w)
        err.append(abs(u[0] - exact))
    assert order(*err) > 3.8


def _hamilton_jacobi(steps, stages, t=0.2, k=0.5, c0=0.4):
    """``du/dt = k (du/dx)^2`` from ``c0 x^2``: ``u = c0 x^2 / (1 - 4 c0 k t)``.

    Central differences are exact for quadratics, so inside the grid (away from the
    extrapolated ends, which act one cell per step) the error is the time error alone."""
    n = 200
    x, dx = grid(n, -1.0, 1.0)
    ghost = GhostCells(n, G, "linear", "linear")
    u = c0 * x * x
    for _ in range(steps):
        u = ftcs(u, ghost, dx, t / steps, k, stages)
    inner = slice(60, 140)
    return np.max(np.abs(u - c0 * x * x / (1 - 4 * c0 * k * t))[inner])


def test_ftcs_orders():
    """FTCS (forward Euler) is first order; two FTCS stages (Strang's) second."""
    assert 0.9 < order(_hamilton_jacobi(10, 1), _hamilton_jacobi(20, 1)) < 1.2
    assert order(_hamilton_jacobi(10, 2), _hamilton_jacobi(20, 2)) > 1.9


def _lax_wendroff(n, t=0.5, b=0.6):
    x, dx = grid(n)
    ghost = GhostCells(n, G, "periodic", "periodic")
    steps = 2 * n           # CFL b tau / dx = 0.15
    u = np.sin(2 * np.pi * x)
    b_ext = np.full(n + 2, b)
    for _ in range(steps):
        u = lax_wendroff(u, ghost, dx, t / steps, b_ext)
    return np.max(np.abs(u - np.sin(2 * np.pi * (x + b * t))))


def test_lax_wendroff_exact_solution():
    """``du/dt = b du/dx``: translation towards -x; second order."""
    e1, e2 = _lax_wendroff(50), _lax_wendroff(100)
    assert e2 < 2e-3 and order(e1, e2) > 1.9


# ------------------------------------------------------------------ the API
SMOOTH = """
[grid]
x_min = 0.0
x_max = 1.0
cells = {cells}
[model]
rolling = "{rolling}"
exchange = "{exchange}"
velocity = "{velocity}"
[parameters]
gamma = 1.0
kappa = 0.05
xi = 0.2
rho_s = {rho_s}
tan_theta_r = 0.5
diffusion = {diffusion}
v = 0.5
alpha = -0.02
beta = 0.5
delta = 0.5
[boundary]
left = "periodic"
right = "periodic"
[initial]
R = "0.3 + 0.1 * sin(2 * pi * x)"
S = "1 + 0.1 * cos(2 * pi * x)"
[time]
t_end = 0.3
outputs = 3
[numerics]
slope = "central"
[solver]
rtol = 1e-8
atol = 1e-10
"""


def smooth(cells=64, rolling="conservative", exchange="alamino-prado", velocity="gradient"):
    bcre = rolling == "bcre"
    return load_config(SMOOTH.format(cells=cells, rolling=rolling, exchange=exchange,
                                     velocity=velocity, rho_s=1.5 if bcre else 1.0,
                                     diffusion=0.01 if bcre else 0.0))


def test_same_dataset_layout_as_the_main_solver():
    cfg = smooth(cells=16)
    mol, ds = bcre_mol.simulate(cfg), splitting.simulate(cfg, 0.01, "strang")
    assert set(ds.data_vars) == set(mol.data_vars)
    assert set(ds.coords) == set(mol.coords)
    for name in mol.data_vars:
        assert ds[name].dims == mol[name].dims
    assert np.array_equal(ds.t.values, mol.t.values)
    assert ds.attrs["method"] == "splitting" and ds.attrs["splitting"] == "strang"
    assert ds.attrs["config"] == mol.attrs["config"]
    diff = mol - ds                       # one line of xarray
    assert float(abs(diff.R).max()) < 0.05


def test_output_times_are_hit_exactly():
    cfg = smooth(cells=16).with_overrides({"time.outputs": [0.0, 0.13, 0.3]})
    ds = splitting.simulate(cfg, 0.05)
    assert np.array_equal(ds.t.values, [0.0, 0.13, 0.3])
    assert 0.0 < ds.attrs["dt_used"] <= 0.05
    assert ds.attrs["steps"] == 3 + 4     # ceil(0.13 / 0.05) + ceil(0.17 / 0.05)


def test_what_the_split_cannot_express_is_a_config_error():
    with pytest.raises(ConfigError, match=r"model\.velocity = 'slope'.*concentrated"):
        splitting.simulate(smooth(cells=16, velocity="slope"), 0.01)
    with pytest.raises(ConfigError, match="dt"):
        splitting.simulate(smooth(cells=16), 0.0)
    with pytest.raises(ConfigError, match="splitting"):
        splitting.simulate(smooth(cells=16), 0.01, "yoshida")


def test_thermodynamic_with_equivalent_velocity_is_split_as_alamino_prado():
    a = splitting.simulate(smooth(cells=24, velocity="equivalent",
                                  exchange="thermodynamic"), 0.01)
    b = splitting.simulate(smooth(cells=24, velocity="equivalent"), 0.01)
    assert np.array_equal(a.R.values, b.R.values) and np.array_equal(a.S.values, b.S.values)


# --------------------------------------------------------- orders vs the MOL solver
@pytest.fixture(scope="module")
def matched():
    """The cross-check's matched case on 100 cells: both solvers have the same
    semi-discretisation, so the difference is the splitting error alone."""
    cfg = load_config(crosscheck.MATCHED_CASE).with_overrides({"grid.cells": 100})
    return cfg, bcre_mol.simulate(cfg)


def test_splitting_orders_against_the_mol_solution(matched):
    """Lie ~1 (>= 0.8), Strang ~2 (>= 1.7) in dt, L1/L2/Linf of R and S, same grid,
    MOL at rtol 1e-10, atol 1e-12."""
    cfg, mol = matched
    assert float(cfg["solver"]["rtol"]) == 1e-10 and float(cfg["solver"]["atol"]) == 1e-12
    dts, diff, orders = crosscheck.dt_study(cfg, (10, 20, 40, 80), mol=mol)
    lie, strang = orders[0, 1:], orders[1, 1:]
    assert np.all(lie >= 0.8) and np.all(lie <= 1.3), lie
    assert np.all(strang >= 1.7), strang
    assert np.all(diff[1] < diff[0])       # Strang is the more accurate at every dt


def test_all_operators_converge_at_the_splitting_order():
    """The paper's model (all of rolling L1..L4 and static L1..L3 active): successive
    differences of the split itself fall at order 1 (Lie) and 2 (Strang)."""
    cfg = smooth(cells=64)
    runs = {s: [splitting.simulate(cfg, 0.3 / m, s) for m in (10, 20, 40)]
            for s in ("lie", "strang")}
    ops = runs["lie"][0].attrs["operators"].split()
    assert len(ops) == 7
    for name, lo in (("lie", 0.8), ("strang", 1.7)):
        d = [float(np.abs(a.R[-1] - b.R[-1]).max() + np.abs(a.S[-1] - b.S[-1]).max())
             for a, b in zip(runs[name][:-1], runs[name][1:])]
        assert order(d[0], d[1]) >= lo, (name, d)


# ------------------------------------------------------- agreement for every law
# Strang at dt = t_end / 100, the MOL at rtol 1e-8.  Stated tolerance: max |R_split -
# R_mol| <= 2e-3 and max |S_split - S_mol| <= 1e-4 at t_end (R is 0.2 .. 0.45 and changes
# by 0.1 .. 0.25 over the run).  What is left at that dt is the O(dx^2) difference of the
# two spatial discretisations (muscl fluxes vs central differences), measured at 3e-4 ..
# 1e-3 in R on 64 cells, and first order at the inflow face.
TOL_R, TOL_S = 2e-3, 1e-4
PERIODIC_LAWS = [("conservative", e, v) for e in ("bcre", "boutreux", "alamino-prado",
                                                    "thermodynamic")
                 for v in ("constant", "gradient")] + [("bcre", "boutreux", "gradient")]

MONOTONE = """
[grid]
x_min = 0.0
x_max = 1.0
cells = 100
[model]
exchange = "{exchange}"
velocity = "equivalent"
[parameters]
gamma = 1.0
kappa = 0.02
xi = 0.5
tan_theta_r = 0.5
beta_e = 1.0
[boundary]
left = "inflow"
right = "outflow"
inflow_flux = {flux!r}
[initial]
R = "0.05 + 0.1 * exp(-((x - 0.5) / 0.2)**2)"
S = "1.5 - 0.8 * x"
[time]
t_end = 0.3
outputs = 3
[numerics]
slope = "central"
[solver]
rtol = 1e-8
atol = 1e-10
"""


def _agree(cfg):
    mol = bcre_mol.simulate(cfg)
    ds = splitting.simulate(cfg, float(cfg["time"]["t_end"]) / 100, "strang")
    dR = float(np.abs(ds.R[-1] - mol.R[-1]).max())
    dS = float(np.abs(ds.S[-1] - mol.S[-1]).max())
    return mol, ds, dR, dS


@pytest.mark.parametrize("rolling,exchange,velocity", PERIODIC_LAWS)
def test_agrees_with_the_mol_solver_periodic(rolling, exchange, velocity):
    mol, ds, dR, dS = _agree(smooth(64, rolling, exchange, velocity))
    assert dR <= TOL_R and dS <= TOL_S, (dR, dS)
    if rolling == "bcre":   # rho_s = 1.5: the original equation loses mass; both say how much
        assert abs(float(mol.mass_error[-1])) > 1e-3
        assert float(abs(ds.mass_error[-1] - mol.mass_error[-1])) < 0.02 * abs(
            float(mol.mass_error[-1]))


@pytest.mark.parametrize("exchange", ["bcre", "boutreux", "alamino-prado", "thermodynamic"])
def test_agrees_with_the_mol_solver_equivalent_velocity(exchange):
    """The equivalent velocity on a pile steeper than repose (v > 0, no kink of |dS/dx|),
    fed at the left at the initial state's flux, open at the right."""
    w = 0.5 * 0.3                       # -(xi / beta_e) gamma (rho_s tan - |dS/dx|)
    flux = w / (0.05 + 0.5) * 0.05      # v R at x = 0
    mol, ds, dR, dS = _agree(load_config(MONOTONE.format(exchange=exchange, flux=flux)))
    assert dR <= TOL_R and dS <= TOL_S, (dR, dS)
    assert float(ds.inflow[-1]) == pytest.approx(flux * 0.3, rel=1e-12)
    assert float(ds.outflow[-1]) == pytest.approx(float(mol.outflow[-1]), rel=1e-2)
    assert abs(float(ds.mass_error[-1])) < 1e-4


# ------------------------------------------------------------------ mass balance
SOURCES = SMOOTH.replace("[time]", """[source]
R = "0.05 * (1 + sin(2 * pi * x)) * (1 + t)"
S = "0.02 * cos(2 * pi * x) ** 2 * t ** 2"
[time]""")


def test_mass_error_is_reported_and_shrinks_with_dt():
    """Constant velocity, periodic: the spatial part of the mass error vanishes and what
    is left is the splitting's (module doc, items 1-2): ~dt for Lie, faster for Strang.
    The source is booked exactly (Simpson on each RK4 sub-step)."""
    cfg = load_config(SOURCES.format(cells=80, rolling="conservative",
                                     exchange="alamino-prado", velocity="constant",
                                     rho_s=1.0, diffusion=0.0)).with_overrides(
        {"time.t_end": 0.5})
    err = {s: [] for s in ("lie", "strang")}
    for s in err:
        for m in (10, 20, 40, 80):
            ds = splitting.simulate(cfg, 0.5 / m, s)
            err[s].append(abs(float(ds.mass_error[-1])))
    exact_source = 0.05 * (0.5 + 0.5 ** 2 / 2) + 0.02 * 0.5 * 0.5 ** 3 / 3
    assert float(ds.source[-1]) == pytest.approx(exact_source, rel=1e-12)
    lie, strang = np.array(err["lie"]), np.array(err["strang"])
    assert lie[0] > 1e-5                              # not round-off: it is reported
    assert np.all(lie[:-1] / lie[1:] > 1.8)          # first order
    assert np.all(strang[:-1] / strang[1:] > 1.8)
    assert np.all(strang < lie)
