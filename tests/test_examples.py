"""The bundled examples: they load, run, conserve mass, and show what the paper's figures show.

The figure properties are measured on coarser grids than the examples'
defaults to keep this file fast; the same properties, with the same margins, hold at the
default grids (see the measured values in each example's comments).
"""

from __future__ import annotations

import numpy as np
import pytest

import bcre_mol
from bcre_mol import ConfigError, load_config, simulate
from bcre_mol.examples import (DEFAULT, EXAMPLE_VARIANTS, example_path, example_text,
                               list_examples, load_example)
from bcre_mol.examples.comparisons import run_comparison

EXPECTED = ["avalanche", "fig3-diffusion", "fig4-front", "fig5-barrier", "open-table",
            "round-table", "silo-segregation", "silo-stratification", "surface-avalanche",
            "table-pile"]
TEST_CELLS = 150  # figure examples; their default is 300


# --------------------------------------------------------------------------------------
# measurements (also used to tune the examples; they read only the output Dataset)
# --------------------------------------------------------------------------------------
def bump_shape(ds, index: int = -1) -> tuple[float, float]:
    """Peak and standard deviation (square root of the second central moment) of R(x)."""
    x = ds["x"].values
    R = ds["R"].values[index]
    m = R.sum()
    centre = (R * x).sum() / m
    return float(R.max()), float(np.sqrt((R * (x - centre) ** 2).sum() / m))


def flank_slopes(ds, index: int = -1) -> tuple[float, float]:
    """max |dR/dx| over the faces downhill of the peak of R, and over those uphill of it."""
    x = ds["x"].values
    R = ds["R"].values[index]
    k = int(np.argmax(R))
    grad = np.abs(np.diff(R) / np.diff(x))  # grad[i] between cells i and i + 1
    return float(grad[k:].max()), float(grad[:k].max())


def barrier_window(ds) -> np.ndarray:
    """Cells from 0.5 before the crater bottom to the top of its uphill wall (where the
    initial static surface rises, dh/dx > 0)."""
    x = ds["x"].values
    rising = np.flatnonzero(np.gradient(ds["h"].values[0], x) > 0.0)
    assert rising.size, "the bed has no barrier"
    return (x >= x[rising[0]] - 0.5) & (x <= x[rising[-1]])


def rolling_mass(ds, cells=None, index: int = -1) -> float:
    R = ds["R"].values[index]
    dx = float(ds["x"].values[1] - ds["x"].values[0])
    return float((R if cells is None else R[cells]).sum() * dx)


def totals(ds, name: str) -> np.ndarray:
    dx = float(ds["x"].values[1] - ds["x"].values[0])
    return ds[name].values.sum(axis=1) * dx


def assert_mass_conserved(ds) -> None:
    """Conservative rolling is in flux form, so R + S changes only through the boundary
    and source fluxes; these are integrated by CVODE as extra states, so the balance holds
    to the solver tolerance (rtol = 1e-6) relative to the mass in play."""
    scale = max(float(np.max(np.abs(ds["mass"].values))), float(ds["source"].values[-1]),
                float(ds["outflow"].values[-1]), 1e-300)
    error = float(np.max(np.abs(ds["mass_error"].values)))
    assert error <= 1e-6 * scale, f"mass_error {error:.3g} vs mass {scale:.3g}"


# --------------------------------------------------------------------------------------
# the package API
# --------------------------------------------------------------------------------------
def test_list_examples():
    assert list_examples() == EXPECTED
    assert DEFAULT == "avalanche" and DEFAULT in list_examples()


def test_unknown_example_names_the_available_ones():
    with pytest.raises(ConfigError) as info:
        example_text("fig6")
    message = str(info.value)
    assert "fig6" in message
    assert all(name in message for name in EXPECTED)
    with pytest.raises(ConfigError):
        example_path("../config")
    assert issubclass(ConfigError, ValueError)


@pytest.mark.parametrize("name", EXPECTED)
def test_example_file_is_a_commented_config(name):
    path = example_path(name)
    assert path.is_file() and path.suffix == ".toml"
    text = example_text(name)
    assert text == path.read_text(encoding="utf-8")
    assert text.startswith(f"# {name}:")  # a comment says what it shows
    assert load_config(path) == load_config(text) == load_example(name)


def test_avalanche_is_the_builtin_default():
    assert load_config(example_path("avalanche")) == load_config(None) == load_config("")


def test_variants_are_valid_overrides():
    for name, variants in EXAMPLE_VARIANTS.items():
        assert name in list_examples()
        labels = list(variants)
        assert variants[labels[0]] == {}, "the first variant is the example file itself"
        assert len(labels) >= 2
        base = load_example(name)
        configs = [base.with_overrides(overrides) for overrides in variants.values()]
        assert len({c.to_toml() for c in configs}) == len(configs)


def test_run_comparison_single_example_and_overrides():
    runs = run_comparison("avalanche", cells=40, t_end=0.2)
    assert list(runs) == [load_example("avalanche")["title"]]
    ds = runs["avalanche on a heap"]
    assert ds.sizes["x"] == 40 and float(ds["t"].values[-1]) == pytest.approx(0.2)


# --------------------------------------------------------------------------------------
# every example runs
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", EXPECTED)
def test_example_runs(name):
    cfg = load_example(name)
    short = cfg.with_overrides({"time.t_end": min(0.5, cfg.get("time.t_end"))})
    ds = simulate(short)
    assert ds.attrs["status"] != "failed"
    cells = cfg.get("grid.cells")
    surface = isinstance(cells, list)
    if surface:
        assert (ds.sizes["x"], ds.sizes["y"]) == tuple(cells)
    else:
        assert ds.sizes["x"] == cells
    for var in ("R", "S", "h", "rolling_height", "v_x" if surface else "v", "exchange",
                "mass", "inflow", "outflow", "source", "mass_error"):
        assert np.all(np.isfinite(ds[var].values)), var
    assert np.all(ds["R"].values >= -1e-8)
    assert cfg.get("model.rolling") == "conservative"
    assert_mass_conserved(ds)


# --------------------------------------------------------------------------------------
# the paper's figures
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fig3():
    return run_comparison("fig3-diffusion", cells=TEST_CELLS)


@pytest.fixture(scope="module")
def fig4():
    return run_comparison("fig4-front", cells=TEST_CELLS)


@pytest.fixture(scope="module")
def fig5():
    return run_comparison("fig5-barrier", cells=TEST_CELLS)


def test_fig3_alpha_lowers_and_widens_the_bump(fig3):
    strong, weak, constant = (bump_shape(fig3[label]) for label in
                              ("gradient, alpha = -1", "gradient, alpha = -0.25",
                               "constant v = 1"))
    # peak: constant 0.457, alpha = -0.25: 0.235, alpha = -1: 0.155 (150 cells)
    assert weak[0] < 0.75 * constant[0]
    assert strong[0] < 0.8 * weak[0]
    # width (standard deviation): 0.289, 0.510, 0.769
    assert weak[1] > 1.4 * constant[1]
    assert strong[1] > 1.3 * weak[1]
    for ds in fig3.values():
        assert_mass_conserved(ds)
        # the bed is at repose: the exchange is identically zero
        assert np.max(np.abs(ds["S"].values - ds["S"].values[0])) < 1e-12


def test_fig4_beta_steepens_one_flank(fig4):
    front, back = flank_slopes(fig4["beta = 2"])
    assert front > 5.0 * back  # downhill flank steeper (measured ratio 18.5 at 150 cells)
    front0, back0 = flank_slopes(fig4["beta = 0"])
    assert abs(front0 / back0 - 1.0) < 0.15  # near symmetric (measured 1.06)
    front_m, back_m = flank_slopes(fig4["beta = -1"])
    assert back_m > 5.0 * front_m  # beta < 0: the front is uphill (measured 9.1)
    for ds in fig4.values():
        assert_mass_conserved(ds)


def test_fig5_slope_law_holds_grains_at_the_barrier(fig5):
    labels = ("slope law, v_s = 0.05", "slope law, v_s = 0.25", "slope-independent")
    total = rolling_mass(fig5[labels[0]], index=0)
    slow, fast, free = (rolling_mass(fig5[label], barrier_window(fig5[label]))
                        for label in labels)
    # measured (150 cells, the bed evolving with gamma = 0.1): 1.02, 0.49 and 0.00 of the
    # released rolling mass in the window
    assert slow > 0.9 * total
    assert slow > 1.3 * fast
    assert fast > free + 0.25 * total
    for ds in fig5.values():
        assert_mass_conserved(ds)


# --------------------------------------------------------------------------------------
# open table: the heap grows to the repose slope
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def table():
    return run_comparison("open-table", cells=100)


def test_open_table_heap_grows_by_the_poured_mass(table):
    ds = table["boutreux exchange"]
    S, R = totals(ds, "S"), totals(ds, "R")
    grown = S[-1] - S[0]
    poured, left = float(ds["source"].values[-1]), float(ds["outflow"].values[-1])
    assert float(ds["inflow"].values[-1]) == 0.0
    assert grown == pytest.approx(poured - left - (R[-1] - R[0]), rel=1e-6, abs=1e-9)
    assert np.all(np.diff(S) > -1e-9)  # the heap only grows
    # complete: S = rho_s tan_theta_r (L - x), mass 0.5 * 0.5 * 3^2 = 2.25
    assert grown == pytest.approx(2.25, rel=0.02)
    x = ds["x"].values
    inner = (x > 0.3) & (x < 2.7)
    slope = np.diff(ds["S"].values[-1])[inner[:-1] & inner[1:]] / np.diff(x)[0]
    assert np.all(np.abs(slope + 0.5) < 0.01)
    # steady from then on: the pouring rate leaves at the edge
    flow = np.gradient(ds["outflow"].values, ds["t"].values)[-1]
    assert flow == pytest.approx(2.0 * 0.15 * np.sqrt(np.pi) / 2.0, rel=0.02)
    assert_mass_conserved(ds)


def test_open_table_modulus_law_grows_a_tent(table):
    ds = table["alamino-prado exchange"]
    x, S = ds["x"].values, ds["S"].values[-1]
    top = x[np.argmax(S)]
    assert 1.2 < top < 1.8  # S = 0.5 min(x, 3 - x): the top in the middle, not at the wall
    assert S[0] < 0.2 * S.max()
    assert_mass_conserved(ds)


# --------------------------------------------------------------------------------------
# the mixtures in a silo
# --------------------------------------------------------------------------------------
def _silo(name: str, cells: int = 100, t_end: float = 14.0):
    cfg = load_example(name).with_overrides({"grid.cells": cells, "time.t_end": t_end,
                                             "time.outputs": 15})
    return simulate(cfg)


def test_silo_segregation_puts_the_larger_angles_at_the_pouring_point():
    """Measured at 100 cells, t = 14: 2 % of species 1 in the last layer at the pouring
    point, 87 % at the far wall, rising everywhere; the margins are wide, the
    monotonicity to 1e-3."""
    ds = _silo("silo-segregation")
    last = ds["deposit_fraction"].values[-1]
    assert np.all(np.isfinite(last))
    assert last[0] < 0.2 and last[-1] > 0.7 and np.diff(last).min() >= -1e-3
    assert_mass_conserved(ds)


def test_silo_stratification_fills_steadily_without_layers():
    """What the model shows with angles that favour layers: after the transient every
    layer has the same composition profile (to 1e-3 from t = 10 on; measured 3e-5 at 200
    cells), varying along the pile, not from layer to layer."""
    ds = _silo("silo-stratification")
    frac = ds["deposit_fraction"].values
    late = ds["t"].values >= 10.0
    assert np.nanmax(np.abs(frac[late] - frac[-1])) < 1e-3
    assert np.ptp(frac[-1]) > 0.1                    # but it does vary along x
