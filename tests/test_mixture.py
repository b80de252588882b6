"""Mixtures of two species (``model.species = 2``, docs/model.md "Mixtures"): the
Jacobian, the reductions to one species, the paper's point about one velocity, the
per-species mass balances, the steady silo, segregation and bad input.

Tolerances, and why:

* the analytic Jacobian against central differences with ``h = 1e-7``: 1e-6 of the
  largest entry (as tests/test_jacobian.py: the differences are good to ~1e-8 away from
  the kinks of the upwind switches);
* reductions (runs at ``rtol = 1e-9``, ``atol = 1e-12``): 1e-6 on ``R`` and ``S``; the two
  runs integrate the same semi-discrete equations (the reduction is exact in the
  discrete system, see bcre_mol/laws/capture.py and species_slope), so they differ only by
  the solver's error control, which steps the two systems differently (measured:
  2e-9 on ``R``, 3e-8 on ``S``);
* mass balances: 1e-9 of the mass (round-off of the sums and the Newton iteration's
  residual, which is exactly conservative only as far as the Newton iteration converged:
  with the analytic sparse Jacobian measured 8e-10 absolute, 5e-11 of the mass; with the
  band solver's difference quotients the same run has 8e-7, and so has one species,
  1.3e-7, so the test uses the sparse solver);
* the steady silo: ``dS/dt = Q / L`` to 1e-6 (the transient is over: measured 1e-12)
  and ``R`` to one cell's share of the flux, ``Q dx / (v L)`` (the cell average of the
  upwinded profile sits half a cell from the exact linear profile; measured 0.8 of it).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import bcre_mol
from bcre_mol import ConfigError, load_config
from bcre_mol.examples import load_example
from bcre_mol.pipeline.mixture import (build_mixture_problem, deposit_fraction,
                                      mixture_parameters)

TIGHT = {"rtol": 1e-9, "atol": 1e-12}


def _run(cfg):
    return bcre_mol.run(cfg, notify=None)


# ------------------------------------------------------------------------ the Jacobian
def _jacobian_config(**over):
    model = {"species": 2, "rolling": over.pop("rolling", "conservative"),
             "velocity": over.pop("velocity", "constant")}
    left, right = over.pop("left", "wall"), over.pop("right", "outflow")
    boundary = {"left": left, "right": right,
                **({"inflow_flux": 0.2, "inflow_fraction": 0.3} if left == "inflow" else {})}
    if left != "periodic":
        static = over.pop("static", "free")
        boundary.update(static_left=static, static_right=static, static_right_value=0.4)
    parameters = {"kappa": over.pop("kappa", 0.3), "alpha": -0.2, "beta": 0.4,
                  "repose_11": 27.0, "repose_12": 29.0, "repose_21": 31.0,
                  "repose_22": 33.0, "switch_width": 0.05, "active_layer": 0.05}
    if model["rolling"] == "makse":
        parameters.update(v_1=1.0, v_2=0.7)
    return load_config({
        "grid": {"cells": 12}, "model": model, "parameters": parameters,
        "boundary": boundary, "source": {"R1": "0.1 + 0 * x"},
        "numerics": {"advection": over.pop("advection", "muscl"),
                     "slope": over.pop("slope", "upwind"),
                     "limiter": over.pop("limiter", "vanalbada")}})


def _check_jacobian(cfg):
    pb = build_mixture_problem(cfg)
    system = pb.system
    x = pb.grid.centres
    rng = np.random.default_rng(0)
    R1 = 0.5 + 0.3 * np.sin(x) + 0.05 * rng.random(x.size)
    R2 = 0.4 + 0.2 * np.cos(x) + 0.05 * rng.random(x.size)
    S = 3 - 0.6 * x + 0.3 * np.sin(2 * x) + 0.05 * rng.random(x.size)
    phi = 0.4 + 0.2 * np.sin(x)
    y = system.pack({"R1": R1, "R2": R2, "S1": 0.45 * S, "S2": 0.55 * S, "phi": phi})
    J = system.jacobian_matrix(0.0, y).toarray()
    Jfd = np.empty_like(J)
    for j in range(y.size):
        h = 1e-7 * max(1.0, abs(y[j]))
        up, dn = y.copy(), y.copy()
        up[j] += h
        dn[j] -= h
        Jfd[:, j] = (system(0.0, up) - system(0.0, dn)) / (2 * h)
    scale = max(1.0, np.abs(Jfd).max())
    np.testing.assert_allclose(J, Jfd, atol=1e-6 * scale, rtol=0)
    outside = system.pattern().toarray() == 0
    assert np.abs(Jfd[outside]).max(initial=0.0) <= 1e-8 * scale   # the pattern covers it


@pytest.mark.parametrize("over", [
    {}, {"rolling": "makse"}, {"velocity": "gradient"}, {"velocity": "equivalent"},
    {"advection": "upwind1"}, {"advection": "central"}, {"limiter": "vanleer"},
    {"left": "inflow", "right": "wall"}, {"left": "periodic", "right": "periodic"},
    {"slope": "central"}, {"static": "fixed", "kappa": 0.0},
], ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()) or "default")
def test_jacobian_matches_finite_differences(over):
    _check_jacobian(_jacobian_config(**over))


def test_cell_block_is_wider_but_banded():
    """Five fields per cell: the half-bandwidth is 5 * 2 (MUSCL's reach) plus the offset
    within a cell, not the grid."""
    pb = build_mixture_problem(_jacobian_config())
    lower, upper = pb.system.bandwidths()
    assert lower <= 14 and upper <= 14


# ---------------------------------------------------------------------- reductions
def _silo(n=100, t_end=8.0, gamma=20.0, **sections):
    cfg = {"grid": {"x_min": 0.0, "x_max": 1.0, "cells": n},
           "parameters": {"gamma": gamma, "tan_theta_r": 0.5, "v": 1.0},
           "boundary": {"left": "inflow", "right": "wall", "inflow_flux": 0.1},
           "time": {"t_end": t_end, "outputs": 9}, "solver": dict(TIGHT)}
    for key, value in sections.items():
        cfg[key] = {**cfg.get(key, {}), **value}
    return cfg


def _single_bcre(n=100, t_end=8.0, gamma=20.0, tan=0.5):
    return _run(_silo(n, t_end, gamma, model={"exchange": "bcre"},
                      parameters={"tan_theta_r": tan},
                      initial={"S": "0.1 * (1 - x)", "R": "0.02"}))


def test_identical_species_are_the_single_species_bcre_run():
    single = _single_bcre()
    mix = _run(_silo(model={"species": 2},
                     initial={"R1": "0.01", "R2": "0.01", "S": "0.1 * (1 - x)",
                              "phi": "0.5"}))
    np.testing.assert_allclose(mix.R, single.R, atol=1e-6, rtol=0)
    np.testing.assert_allclose(mix.S, single.S, atol=1e-6, rtol=0)
    np.testing.assert_allclose(mix.R1 + mix.R2, mix.R, rtol=1e-15)


def test_an_inflow_of_one_species_is_the_single_species_run():
    """Species 2 absent (no inflow of it, none in the pile): its angles do not matter,
    species 1 rolls on its own grains at repose_11."""
    angle = 30.0
    single = _single_bcre(tan=math.tan(math.radians(angle)))
    mix = _run(_silo(model={"species": 2},
                     parameters={"repose_11": angle, "repose_12": 20.0, "repose_21": 40.0,
                                 "repose_22": 45.0},
                     boundary={"inflow_fraction": 1.0},
                     initial={"R1": "0.02", "R2": "0", "S": "0.1 * (1 - x)", "phi": "1"}))
    np.testing.assert_allclose(mix.R1, single.R, atol=1e-6, rtol=0)
    np.testing.assert_allclose(mix.S1, single.S, atol=1e-6, rtol=0)
    assert float(np.abs(mix.R2).max()) <= 1e-12 and float(np.abs(mix.S2).max()) <= 1e-12


@pytest.mark.parametrize("advection", ["muscl", "upwind1"])
def test_a_passive_tracer_makes_no_bands(advection):
    """Identical angles and one composition f everywhere (inflow, pile, surface layer):
    every deposit has the composition f, on the default smooth limiter too (its
    threshold scales with a species' share, bcre_mol.models.mixture.kernels.species_slope)."""
    f = 0.3
    mix = _run(_silo(model={"species": 2}, boundary={"inflow_fraction": f},
                     initial={"R1": "0", "R2": "0", "S": "0", "phi": str(f)},
                     numerics={"advection": advection}))
    frac = mix.deposit_fraction.values[1:]
    assert np.isfinite(frac).sum() > frac.size // 2          # most of the pile was built
    assert np.nanmax(np.abs(frac - f)) <= 1e-6
    assert float(np.abs(mix.phi - f).max()) <= 1e-6


# ------------------------------------------------------------------- the paper's point
def _transport(rolling, n, v_1=None, v_2=None):
    """Two species released together on a heap; they exchange with the pile."""
    parameters = {"gamma": 0.5, "repose_11": 26.0, "repose_12": 27.0, "repose_21": 28.0,
                  "repose_22": 29.0}
    if rolling == "makse":
        parameters.update(v_1=v_1, v_2=v_2)
    return load_config({
        "grid": {"x_min": 0.0, "x_max": 10.0, "cells": n},
        "model": {"species": 2, "rolling": rolling}, "parameters": parameters,
        "initial": {"R1": "0.2 * exp(-((x - 2) / 0.5)**2)",
                    "R2": "0.2 * exp(-((x - 2) / 0.5)**2)", "S": "0.55 * (10 - x)",
                    "phi": "0.5"},
        "time": {"t_end": 3.0, "outputs": 4}, "solver": {"rtol": 1e-8, "atol": 1e-11}})


def single_velocity_residual(cfg) -> float:
    """How far the total rolling mass is from obeying eq. MC with one constant velocity:
    at the last output, with ``q = dR/dt + dS/dt`` (``R``, ``S`` the totals; ``dR/dt``
    and ``dS/dt`` the semi-discrete right-hand side), the least-squares velocity ``v*``
    of ``q + v dR/dx = 0`` and the residual ``|q + v* dR/dx| / |q|``."""
    ds = _run(cfg)
    pb = build_mixture_problem(cfg)
    last = [ds[k].values[-1] for k in ("R1", "R2", "S1", "S2", "phi")]
    ydot = pb.system(float(ds.t[-1]), pb.system.pack(dict(zip(pb.system.field_names, last))))
    q = sum(pb.system.layout.field(ydot, k) for k in ("R1", "R2", "s1", "s2"))
    Rx = np.gradient(last[0] + last[1], pb.grid.dx)
    v = -float(q @ Rx) / float(Rx @ Rx)
    return float(np.linalg.norm(q + v * Rx) / np.linalg.norm(q))


def test_makse_with_two_speeds_has_no_single_velocity_and_conservative_does():
    """The paper, after eq. Mak: applying eq. MC to the mixture makes ``v_1 = v_2`` an
    imposition.  With ``makse`` and ``v_1 != v_2`` the best single velocity leaves a
    residual that does not shrink with the grid; ``conservative`` obeys eq. MC with one
    velocity up to the discretisation error, which shrinks."""
    grids = (100, 200, 400)
    makse = [single_velocity_residual(_transport("makse", n, 1.3, 0.7)) for n in grids]
    cons = [single_velocity_residual(_transport("conservative", n)) for n in grids]
    assert min(makse) > 0.2                        # O(1), on every grid
    assert makse[-1] > 0.7 * makse[0]              # and not shrinking
    assert cons[-1] < 0.5 * cons[0]                # shrinks with the grid
    assert cons[-1] < 0.05 * makse[-1]


def test_makse_with_one_speed_is_conservative():
    a = _run(_transport("makse", 100, 1.0, 1.0))
    b = _run(_transport("conservative", 100))
    for name in ("R1", "R2", "S1", "S2", "phi"):
        np.testing.assert_allclose(a[name], b[name], atol=1e-7, rtol=0)


# ------------------------------------------------------------------------------ mass
@pytest.mark.parametrize("rolling", ["conservative", "makse"])
def test_each_species_balances_with_sources_inflow_and_outflow(rolling):
    parameters = {"repose_11": 26.0, "repose_12": 28.0, "repose_21": 30.0,
                  "repose_22": 32.0}
    if rolling == "makse":
        parameters.update(v_1=1.2, v_2=0.8)
    ds = _run({"grid": {"cells": 120}, "model": {"species": 2, "rolling": rolling},
               "parameters": parameters,
               "boundary": {"left": "inflow", "right": "outflow", "inflow_flux": 0.3,
                            "inflow_fraction": 0.7},
               "source": {"R1": "0.05 * exp(-((x - 8) / 0.5)**2)",
                          "R2": "0.02 * (1 + sin(t)) * exp(-((x - 7) / 0.5)**2)"},
               "initial": {"S": "0.8 * (10 - x)", "phi": "0.4"},     # steeper than repose
               "time": {"t_end": 4.0, "outputs": 9},
               "solver": {"linear_solver": "sparse"}})
    for a in (1, 2):
        moved = float(ds[f"inflow_{a}"][-1] + ds[f"outflow_{a}"][-1] + ds[f"source_{a}"][-1])
        assert float(ds[f"outflow_{a}"][-1]) > 0.01 and moved > 0.1
        assert float(np.abs(ds[f"mass_error_{a}"]).max()) <= 1e-9 * max(
            moved, float(ds[f"mass_{a}"][0]))
    np.testing.assert_allclose(ds.mass_error, ds.mass_error_1 + ds.mass_error_2, atol=1e-12)


# ------------------------------------------------------------------- the steady silo
@pytest.mark.parametrize("species", [1, 2])
def test_steady_silo_filling(species):
    """A closed silo of length L fed with Q at the wall side: after the transient
    ``dS/dt = Q / L`` everywhere and ``R = (Q / v)(1 - x / L)`` (the signed-slope laws:
    ``bcre`` for one species, ``capture`` for a mixture of unequal grains)."""
    Q, L, v, n = 0.1, 1.0, 1.0, 200
    cfg = _silo(n, 30.0, 20.0, time={"outputs": [29.0]}, solver={"rtol": 1e-8})
    if species == 1:
        cfg.update(model={"exchange": "bcre"}, initial={"S": "0", "R": "0"})
    else:
        cfg.update(model={"species": 2}, initial={"R1": "0", "R2": "0", "S": "0",
                                                  "phi": "0.5"})
        cfg["parameters"].update(repose_11=26.0, repose_12=28.0, repose_21=30.0,
                                 repose_22=32.0)
    ds = _run(cfg)
    x = ds.x.values
    dSdt = (ds.S[-1] - ds.S[-2]).values / float(ds.t[-1] - ds.t[-2])
    assert np.abs(dSdt - Q / L).max() <= 1e-6
    assert np.abs(ds.R[-1].values - Q / v * (1 - x / L)).max() <= Q * (L / n) / (v * L)


# -------------------------------------------------------------------- segregation
def test_the_larger_angles_settle_first():
    """Species 2's angles the larger: the deposit near the pouring point is richer in
    species 2, the far end in species 1, and the profile of the last layer is monotone
    (to 1e-3: the layer's composition is smooth, a rise above that would be a band)."""
    ds = _run(_silo(200, 12.0, model={"species": 2},
                    parameters={"repose_11": 28.0, "repose_12": 30.0, "repose_21": 32.0,
                                "repose_22": 34.0},
                    initial={"R1": "0", "R2": "0", "S": "0", "phi": "0.5"},
                    boundary={"inflow_fraction": 0.5}, solver={"rtol": 1e-6}))
    frac = ds.deposit_fraction.values[-1]
    x = ds.x.values
    assert np.all(np.isfinite(frac))
    assert frac[x < 0.2].max() < 0.3 and frac[x > 0.8].min() > 0.7
    assert np.diff(frac).min() >= -1e-3
    total = ds.S1[-1] / (ds.S1[-1] + ds.S2[-1])
    assert float(total[0]) < 0.5 < float(total[-1])


def test_deposit_fraction_counts_what_was_laid_down():
    S1 = np.array([[1.0, 1.0, 1.0], [1.3, 1.0, 0.5], [1.3, 1.2, 0.5]])
    S2 = np.array([[1.0, 1.0, 1.0], [1.1, 1.0, 1.5], [1.3, 1.2, 1.5]])
    f = deposit_fraction(S1, S2)
    assert np.all(np.isnan(f[0]))
    np.testing.assert_allclose(f[1], [0.75, np.nan, 0.0])
    np.testing.assert_allclose(f[2], [0.0, 0.5, np.nan])


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize("data,key", [
    ({"model": {"species": 2}, "parameters": {"repose_12": 90.0}}, "parameters.repose_12"),
    ({"model": {"species": 2}, "parameters": {"repose_21": 0.0}}, "parameters.repose_21"),
    ({"model": {"species": 2}, "parameters": {"active_layer": 0.0}},
     "parameters.active_layer"),
    ({"model": {"species": 2}, "parameters": {"active_layer": -1.0}},
     "parameters.active_layer"),
    ({"model": {"species": 2}, "boundary": {"inflow_fraction": 1.2}},
     "boundary.inflow_fraction"),
    ({"model": {"species": 2}, "boundary": {"inflow_fraction": -0.1}},
     "boundary.inflow_fraction"),
    ({"parameters": {"repose_11": 30.0}}, "parameters.repose_11"),
    ({"parameters": {"active_layer": 0.1}}, "parameters.active_layer"),
    ({"boundary": {"inflow_fraction": 0.5}}, "boundary.inflow_fraction"),
    ({"initial": {"R1": "0"}}, "initial.R1"),
    ({"source": {"R2": "0"}}, "source.R2"),
    ({"model": {"rolling": "makse"}}, "model.rolling"),
    ({"model": {"exchange": "capture"}}, "model.exchange"),
    ({"model": {"species": 2}, "initial": {"R": "0"}}, "initial.R"),
    ({"model": {"species": 2}, "source": {"S": "0"}}, "source.S"),
    ({"model": {"species": 2, "exchange": "alamino-prado"}}, "model.exchange"),
    ({"model": {"species": 2, "rolling": "bcre"}}, "model.rolling"),
    ({"model": {"species": 2}, "parameters": {"v_1": 1.0}}, "parameters.v_1"),
    ({"model": {"species": 3}}, "model.species"),
    ({"model": {"species": 2}, "initial": {"S1": "1"}}, "initial.S1"),
])
def test_bad_mixture_input_is_one_line_naming_the_key(data, key):
    with pytest.raises(ConfigError) as err:
        load_config(data)
    message = str(err.value)
    assert key in message and "\n" not in message


def test_a_fraction_outside_zero_one_is_refused_before_the_run():
    with pytest.raises(ConfigError, match="initial.phi"):
        bcre_mol.run({"model": {"species": 2}, "initial": {"phi": "1.5"}}, notify=None)


# ---------------------------------------------------------------------- the output
def test_mixture_output_layout(tmp_path):
    cfg = _silo(60, 2.0, model={"species": 2},
                initial={"R1": "0", "R2": "0", "S": "0", "phi": "0.5"},
                parameters={"repose_22": 33.0})
    path = tmp_path / "mix.nc"
    ds = bcre_mol.run(cfg, output=path, notify=None)
    reread = bcre_mol.open_dataset(path)
    for name in ("R", "S", "h", "R1", "R2", "S1", "S2", "phi", "deposit_fraction",
                 "mass_1", "mass_2", "mass_error_1", "mass_error_2"):
        assert name in reread and reread[name].attrs["units"] == "1"
        assert reread[name].attrs["long_name"]
    np.testing.assert_allclose(reread.S, reread.S1 + reread.S2)
    assert load_config(ds.attrs["config"]).model.species == 2     # the file reruns
    p = mixture_parameters(load_config(ds.attrs["config"]))
    assert p.t22 == pytest.approx(math.tan(math.radians(33.0)))


# ------------------------------------------------------------- the pictures, the CLI
@pytest.fixture(scope="module")
def silo_result(tmp_path_factory):
    path = tmp_path_factory.mktemp("silo") / "silo.nc"
    from bcre_mol.cli import main
    status = main(["run", "silo-segregation", "--set", "grid.cells=60", "--set",
                   "time.t_end=6.0", "--set", "time.outputs=13", "-o", str(path), "--quiet"])
    assert status == 0
    return path


def test_the_layers_stack_up_to_the_static_profile(silo_result):
    """The stratigraphy's layers of each cell, stacked, reach the static surface of the
    last time (nothing eroded in a filling silo), and each has a composition in [0, 1]."""
    from bcre_mol.plotting.stratigraphy import layers
    ds = bcre_mol.open_dataset(silo_result)
    polygons, fractions = layers(ds)
    edges = ds["x_edges"].values
    height = np.zeros(ds.sizes["x"])
    for (x0, bottom), _, (_, top), _ in polygons:
        height[np.searchsorted(edges, x0 + 1e-12) - 1] += top - bottom
    thin = ds["deposit_fraction"].isnull().values[1:]          # layers too thin to draw
    missing = np.where(thin, np.diff(ds["h"].values, axis=0), 0.0).sum(axis=0)
    np.testing.assert_allclose(height + missing, ds["h"].values[-1], atol=1e-9)
    assert fractions.min() >= 0.0 and fractions.max() <= 1.0


def test_plot_and_animate_draw_the_stratigraphy(silo_result, tmp_path):
    from bcre_mol.cli import main
    png, gif = tmp_path / "silo.png", tmp_path / "silo.gif"
    assert main(["plot", str(silo_result), "-o", str(png)]) == 0
    assert main(["animate", str(silo_result), "-o", str(gif), "--frames", "3"]) == 0
    assert png.stat().st_size > 10_000 and gif.stat().st_size > 10_000


# -------------------------------------------------------------- order of the transport
def _translation_errors(rolling, advection, cells=(25, 50, 100, 200)):
    """L1 errors of the two species' rolling masses against the exact translation
    ``R_a(x - v_a t)`` on a periodic line without exchange (``gamma = 0``)."""
    errors = []
    speeds = (1.0, 0.5) if rolling == "makse" else (1.0, 1.0)
    for n in cells:
        parameters = {"gamma": 0.0}
        if rolling == "makse":
            parameters.update(v_1=speeds[0], v_2=speeds[1])
        ds = _run({"grid": {"x_min": 0.0, "x_max": 1.0, "cells": n},
                   "model": {"species": 2, "rolling": rolling}, "parameters": parameters,
                   "boundary": {"left": "periodic", "right": "periodic"},
                   "initial": {"R1": "0.5 + 0.25 * sin(2 * pi * x)",
                               "R2": "0.5 + 0.25 * cos(2 * pi * x)", "S": "1"},
                   "numerics": {"advection": advection},
                   "time": {"t_end": 0.5, "outputs": 2},
                   "solver": {"rtol": 1e-10, "atol": 1e-12}})
        x, t = ds.x.values, float(ds.t[-1])
        exact = (0.5 + 0.25 * np.sin(2 * np.pi * (x - speeds[0] * t)),
                 0.5 + 0.25 * np.cos(2 * np.pi * (x - speeds[1] * t)))
        errors.append(max(float(np.abs(ds[f"R{a + 1}"].values[-1] - exact[a]).mean())
                          for a in (0, 1)))
    return np.array(errors)


@pytest.mark.parametrize("rolling", ["conservative", "makse"])
@pytest.mark.parametrize("advection,order", [("muscl", 2.0), ("upwind1", 1.0)])
def test_observed_order_of_the_two_species_transport(rolling, advection, order):
    """The formal order on smooth data, as for one species: observed orders of the last
    two refinements within 0.3 of it (measured 2.05, 2.02 for muscl, 0.93, 0.96 for upwind1;
    the solver's error at rtol 1e-10 is far below the finest grid's)."""
    e = _translation_errors(rolling, advection)
    p = np.log2(e[:-1] / e[1:])
    assert np.all(np.abs(p[-2:] - order) <= 0.3), p


# ---------------------------------------------------------- a manufactured solution
def _manufactured(n, rolling="conservative"):
    """The mixture on a periodic line against a manufactured solution: smooth ``R_a``,
    ``S_a``, ``phi`` whose static slope crosses the repose slopes (so every smoothed
    switch of the capture law is exercised), sources derived with sympy for all five
    equations.  Returns the L1 error of each field at ``t = 0.4``."""
    import sympy as sp
    from bcre_mol.discretisation import GhostCells, UniformGrid
    from bcre_mol.laws.capture import MixtureParameters, repose_slopes
    from bcre_mol.integrators.cvode import integrate
    from bcre_mol.models.mixture.system import MixtureBoundaries, MixtureSystem
    from bcre_mol.laws.parameters import Parameters

    x, t = sp.symbols("x t")
    k = 2 * sp.pi
    exact = {"R1": sp.Rational(2, 5) + sp.sin(k * (x - t)) / 10,
             "R2": sp.Rational(3, 10) + sp.cos(k * (x + t / 2)) / 10,
             "S1": 1 + sp.sin(k * x) * sp.cos(t) / 20 + x * 0,
             "S2": 1 + sp.sin(k * x + 1) / 20 + sp.sin(t) / 10,
             "phi": sp.Rational(1, 2) + sp.sin(k * (x - t / 3)) / 5}
    gamma, kappa, eps, L = 1.0, 0.05, 0.05, 0.5
    v1, v2 = (1.0, 0.6) if rolling == "makse" else (1.0, 1.0)
    slopes = repose_slopes((27.0, 29.0, 31.0, 33.0), 1.0)
    m = MixtureParameters(*slopes, L, eps, v1, v2)
    S = exact["S1"] + exact["S2"]
    sigma, d2S = -sp.diff(S, x), sp.diff(S, x, 2)
    def p(z):                                   # bcre_mol.laws.capture.smooth_positive
        return (z + sp.sqrt(z ** 2 + eps ** 2)) / 2

    f = (exact["phi"], 1 - exact["phi"])
    Rs = (exact["R1"], exact["R2"])
    tt = ((slopes[0], slopes[1]), (slopes[2], slopes[3]))        # t_ab
    E = [gamma * (Rs[a] * sum(f[b] * p(tt[a][b] - sigma) for b in (0, 1))
                  - f[a] * sum(Rs[b] * p(sigma - tt[b][a]) for b in (0, 1)))
         + kappa * Rs[a] * d2S for a in (0, 1)]
    speeds = (v1, v2)
    src = {f"R{a + 1}": sp.diff(Rs[a], t) + speeds[a] * sp.diff(Rs[a], x) + E[a]
           for a in (0, 1)}
    src.update({f"S{a + 1}": sp.diff(exact[f"S{a + 1}"], t) - E[a] for a in (0, 1)})
    src["phi"] = sp.diff(exact["phi"], t) - (E[0] - exact["phi"] * (E[0] + E[1])) / L
    grid = UniformGrid(0.0, 1.0, n)
    xc = grid.centres

    def function(expr):
        g = sp.lambdify((x, t), expr, "numpy")
        return lambda time: np.broadcast_to(g(xc, time), xc.shape).astype(float)

    ghosts = GhostCells(n, 2, "periodic", "periodic")
    system = MixtureSystem(
        grid=grid, params=Parameters(gamma=gamma, kappa=kappa, v=1.0), mixture=m,
        rolling=rolling, velocity="constant", advection="muscl", limiter="vanalbada",
        slope="central", ghost_R=ghosts, ghost_S=ghosts,
        boundaries=MixtureBoundaries("periodic", "periodic"),
        source_R1=function(src["R1"]), source_R2=function(src["R2"]),
        source_static=tuple(function(src[key]) for key in ("S1", "S2", "phi")))
    at = {key: function(expr) for key, expr in exact.items()}
    system.set_reference({key: at[key](0.0) for key in ("S1", "S2")})
    y0 = system.pack({key: at[key](0.0) for key in ("R1", "R2", "S1", "S2", "phi")})
    t_end = 0.4
    res = integrate(system.rhs_function(), y0, np.array([0.0, t_end]),
                    jac=system.jacobian, pattern=system.pattern(), linear_solver="sparse",
                    rtol=1e-10, atol=1e-12, nonnegative=system.nonnegative())
    assert res.success, res.message
    fields = system.fields(res.y[-1])
    return {key: float(np.abs(fields[key] - at[key](t_end)).mean()) for key in exact}


@pytest.mark.parametrize("rolling", ["conservative", "makse"])
def test_manufactured_solution_converges_at_second_order(rolling):
    """muscl (van Albada) for the flux, central slope and curvature in the capture law:
    second order on smooth data, as for one species: the observed orders of the two
    finest refinements within [1.8, 2.3] for every field (measured 1.96-2.08 for
    conservative on 25 ... 200 cells; the solver's error at rtol 1e-10 is far below
    the finest grid's)."""
    cells = (25, 50, 100, 200)
    errors = [_manufactured(n, rolling) for n in cells]
    for key in errors[0]:
        e = np.array([err[key] for err in errors])
        p = np.log2(e[:-1] / e[1:])
        assert np.all((p[-2:] >= 1.8) & (p[-2:] <= 2.3)), (key, e, p)


def test_a_mixture_restarts_from_its_result(tmp_path):
    """Run to t = 3, restart from the file to t = 6: the same as one run to 6, to the
    solver's tolerance (rtol 1e-9: 1e-6 on the fields), phi and the deposit included."""
    cfg = _silo(60, 6.0, model={"species": 2},
                parameters={"repose_11": 28.0, "repose_22": 34.0},
                initial={"R1": "0", "R2": "0", "S": "0", "phi": "0.5"},
                time={"outputs": [3.0, 6.0]})
    whole = _run(cfg)
    first = tmp_path / "first.nc"
    bcre_mol.run(load_config(cfg).with_overrides({"time.t_end": 3.0,
                                                  "time.outputs": [3.0]}),
                 output=first, notify=None)
    again = _run(load_config(cfg).with_overrides({"initial.from": str(first)}))
    assert float(again.t[0]) == 3.0
    for name in ("R1", "R2", "S1", "S2", "phi"):
        np.testing.assert_allclose(again[name].values[-1], whole[name].values[-1],
                                   atol=1e-6, rtol=0)
    single = tmp_path / "single.nc"
    bcre_mol.run({"grid": {"x_min": 0.0, "x_max": 1.0, "cells": 60},
                  "time": {"t_end": 0.1, "outputs": 2}}, output=single, notify=None)
    with pytest.raises(ConfigError, match="initial.from: .* not the result of a mixture"):
        _run(load_config(cfg).with_overrides({"initial.from": str(single)}))


def test_an_override_of_the_species_makes_a_valid_config():
    """``--set model.species=2`` on a single-species config, and back: the other number
    of species' own keys go (the exchange law to its default for that number)."""
    mix = load_config("silo-segregation").with_overrides({"model.species": 1})
    assert mix.model.exchange == "alamino-prado" and mix.parameters.repose_11 is None
    assert mix.initial.R1 is None and mix.initial.R is not None
    two = load_config(None).with_overrides({"model.species": 2})
    assert two.model.exchange == "capture" and two.initial.R is None
    assert two.initial.S == load_config(None).initial.S
    kept = load_config(None).with_overrides({"model.species": 2,
                                             "parameters.repose_11": 31.0})
    assert kept.parameters.repose_11 == 31.0


def test_the_command_line_refuses_a_mixture_key_with_one_species(capsys, tmp_path,
                                                                 monkeypatch):
    from bcre_mol.cli import main
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--quiet", "--set", "parameters.repose_11=30.0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "parameters.repose_11" in err[0] and "species" in err[0]
    assert list(tmp_path.iterdir()) == []                    # nothing started or written


@pytest.mark.slow
def test_sweep_and_converge_run_on_a_mixture(dask_client, tmp_path):
    """The studies take a mixture like any config: a sweep's members are the ordinary
    runs (bitwise: same code, same inputs, one thread per worker), with the species'
    fields; a grid ladder of the silo gives errors that fall with the grid (the
    finest of three nested grids is the reference, so the coarse error must exceed the
    middle one: a ladder that did not converge would fail)."""
    from bcre_mol.studies import converge, member, sweep

    cfg = load_config("silo-segregation").with_overrides(
        {"grid.cells": 40, "time.t_end": 2.0, "time.outputs": 3})
    tree = sweep(cfg, {"parameters.active_layer": [0.01, 0.02]}, client=dask_client,
                 output=tmp_path / "s.nc", progress=False)
    assert np.all(tree.dataset["status"].values == "ok")
    for layer in (0.01, 0.02):
        got = member(tree, **{"parameters.active_layer": layer})
        serial = bcre_mol.simulate(cfg.with_overrides({"parameters.active_layer": layer}))
        for name in ("R1", "R2", "S1", "S2", "phi"):
            np.testing.assert_array_equal(got[name].values, serial[name].values)
    study = converge(cfg, cells=[20, 40, 80], client=dask_client, progress=False)
    assert list(study["status"].values) == ["ok"] * 3
    errors = study["error"].sel(field="S", norm="L1").values
    assert errors[0] > errors[1] > 0.0, errors


def _numbered_to_lists(cfg_dict: dict) -> dict:
    """The silo's config with its numbered per-species keys spelt as lists."""
    p, b = dict(cfg_dict["parameters"]), dict(cfg_dict["boundary"])
    p["repose"] = [[p.pop(f"repose_{a}{c}") for c in "12"] for a in "12"]
    fraction = b.pop("inflow_fraction")
    b["inflow_fractions"] = [fraction, 1.0 - fraction]
    return {**cfg_dict, "parameters": p, "boundary": b}


def test_the_per_species_lists_are_spellings_of_the_numbered_keys():
    """``parameters.repose`` (a matrix, row: rolling species) and
    ``boundary.inflow_fractions`` give the silo the run of ``repose_ab`` and
    ``inflow_fraction``, bit for bit; the lists survive the config's TOML; a swapped
    matrix (its transpose) is another run, so the rows are read as rows."""
    base = load_example("silo-segregation").with_overrides({"time.t_end": 0.5})
    lists = load_config(_numbered_to_lists(base.to_dict()))
    assert load_config(lists.to_toml()).to_dict() == lists.to_dict()
    a, b = bcre_mol.simulate(base), bcre_mol.simulate(lists)
    for name in ("R1", "R2", "S1", "S2", "phi"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    swapped = lists.to_dict()
    swapped["parameters"]["repose"] = [list(r) for r in zip(*swapped["parameters"]["repose"])]
    c = bcre_mol.simulate(load_config(swapped))
    assert not np.array_equal(a["S1"].values, c["S1"].values)


def test_the_makse_speeds_as_a_list_are_the_numbered_speeds():
    from_keys = load_config({"model": {"species": 2, "rolling": "makse"},
                             "parameters": {"v_1": 1.0, "v_2": 0.5}})
    from_list = load_config({"model": {"species": 2, "rolling": "makse"},
                             "parameters": {"speeds": [1.0, 0.5]}})
    assert from_keys.parameters.species_speeds(2) == from_list.parameters.species_speeds(2)
    assert from_keys.parameters.species_speeds(2) == (1.0, 0.5)
    default = load_config({"model": {"species": 2, "rolling": "makse"},
                           "parameters": {"v": 0.7, "v_2": 0.5}})
    assert default.parameters.species_speeds(2) == (0.7, 0.5)     # v_1 absent: v


_SPECIES_FIELDS = {"model": {"species": 2},
                   "grid": {"cells": 60},
                   "time": {"t_end": 0.3, "outputs": 3}}
_NUMBERED = {"initial": {"R1": "0.1 * exp(-((x - 2) / 0.3)**2)", "R2": "0.05",
                         "S1": "0.3 * (10 - x)", "S2": "0.2 * (10 - x)", "phi": "0.6"},
             "source": {"R1": "0.02 * (x < 1)", "R2": "0.01 * (x < 1) * (1 + t)"}}
_LISTS = {"initial": {"rolling": ["0.1 * exp(-((x - 2) / 0.3)**2)", "0.05"],
                      "static": ["0.3 * (10 - x)", "0.2 * (10 - x)"], "phi": "0.6"},
          "source": {"rolling": ["0.02 * (x < 1)", "0.01 * (x < 1) * (1 + t)"]}}


def test_the_initial_and_source_lists_are_spellings_of_the_numbered_keys():
    """``initial.rolling``, ``initial.static`` and ``source.rolling`` (an expression per
    species, in the species' order) give the run of ``R1, R2, S1, S2`` and ``source.R1,
    R2``, bit for bit (a time-dependent source among them); the lists survive the TOML;
    the entries swapped are another run, so the order is the species'."""
    numbered = load_config({**_SPECIES_FIELDS, **_NUMBERED})
    lists = load_config({**_SPECIES_FIELDS, **_LISTS})
    assert load_config(lists.to_toml()).to_dict() == lists.to_dict()
    a, b = bcre_mol.simulate(numbered), bcre_mol.simulate(lists)
    for name in ("R1", "R2", "S1", "S2", "phi"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    swapped = {**_SPECIES_FIELDS, "initial": {**_LISTS["initial"],
                                              "rolling": _LISTS["initial"]["rolling"][::-1]},
               "source": _LISTS["source"]}
    c = bcre_mol.simulate(load_config(swapped))
    assert not np.array_equal(a["R1"].values, c["R1"].values)


@pytest.mark.parametrize("change, words", [
    ({"initial": {"rolling": ["0.1", "-0.1"]}}, ["initial.rolling[1]", ">= 0"]),
    ({"initial": {"rolling": ["0.1"]}}, ["initial.rolling", "1 entry", "species = 2"]),
    ({"initial": {"static": ["x", "y"]}}, ["initial.static[1]"]),
    ({"initial": {"rolling": ["0.1", "0.1"], "R1": "0.1"}},
     ["initial.rolling", "initial.R1", "at most one"]),
    ({"initial": {"static": ["1", "1"], "S": "1"}}, ["initial.static", "initial.S"]),
    ({"source": {"rolling": ["0", "0"], "R2": "0"}}, ["source.rolling", "source.R2"]),
    ({"source": {"rolling": ["0", "0", "0"]}}, ["source.rolling", "3 entries"]),
])
def test_a_bad_per_species_expression_list_is_refused_in_one_line(change, words):
    raw = {**_SPECIES_FIELDS, **change}
    with pytest.raises(ConfigError) as err:
        bcre_mol.simulate(load_config(raw))
    message = str(err.value)
    assert "\n" not in message and all(w in message for w in words), message


def test_the_expression_lists_need_a_mixture():
    with pytest.raises(ConfigError, match=r"initial\.rolling: only with model.species = 2"):
        load_config({"initial": {"rolling": ["0", "0"]}})
