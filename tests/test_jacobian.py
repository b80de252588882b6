"""The analytic Jacobian equals a finite-difference one, for every variant.

States are chosen away from the kinks (R > 0 everywhere, slopes of one sign and
not at a limiter switch), so central differences with h = 1e-7 are accurate to
~1e-8 relative; we require 1e-6.
"""
import itertools

import numpy as np
import pytest

from bcre_mol.config.schema import load_config
from bcre_mol.pipeline.problem import build_problem

EXCHANGES = ["bcre", "boutreux", "alamino-prado", "thermodynamic"]
VELOCITIES = ["constant", "gradient", "slope", "equivalent"]
SCHEMES = ["upwind1", "muscl", "central"]


def _config(exchange, velocity, advection, rolling="conservative", left="wall", right="outflow",
            slope="upwind", limiter="vanleer", static="free"):
    return load_config({
        "grid": {"cells": 12},
        "model": {"exchange": exchange, "velocity": velocity, "rolling": rolling},
        "parameters": {"kappa": 0.3, "alpha": -0.2, "beta": 0.4,
                       "diffusion": 0.1 if rolling == "bcre" else 0.0,
                       "rho_s": 1.5 if rolling == "bcre" else 1.0},
        "boundary": {"left": left, "right": right,
                     **({"inflow_flux": 0.2} if left == "inflow" else {}),
                     **({} if left == "periodic" else {"static_left": static, "static_right": static,
                                                        "static_right_value": 0.4})},
        "numerics": {"advection": advection, "slope": slope, "limiter": limiter},
    })


def _check(cfg):
    pb = build_problem(cfg)
    system = pb.system
    x = pb.grid.centres
    rng = np.random.default_rng(0)
    R = 0.5 + 0.3 * np.sin(x) + 0.05 * rng.random(x.size)
    S = 3 - 0.7 * x + 0.3 * np.sin(2 * x) + 0.05 * rng.random(x.size)
    y = system.pack({"R": R, "S": S}, {"Q_in": 0.1, "Q_out": 0.2, "Q_src": 0.3})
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
    assert np.abs(Jfd[outside]).max(initial=0.0) <= 1e-8 * scale   # pattern covers every entry


@pytest.mark.parametrize("exchange,velocity,advection",
                         list(itertools.product(EXCHANGES, VELOCITIES, SCHEMES)))
def test_jacobian_every_law(exchange, velocity, advection):
    _check(_config(exchange, velocity, advection))


@pytest.mark.parametrize("left,right", [("periodic", "periodic"), ("inflow", "wall"),
                                        ("wall", "outflow")])
@pytest.mark.parametrize("rolling", ["conservative", "bcre"])
def test_jacobian_boundaries_and_rolling(left, right, rolling):
    _check(_config("alamino-prado", "gradient", "muscl", rolling=rolling, left=left, right=right,
                   static="fixed"))


@pytest.mark.parametrize("limiter", ["minmod", "vanleer", "mc", "superbee", "vanalbada"])
@pytest.mark.parametrize("slope", ["upwind", "central", "eno2"])
def test_jacobian_limiters_and_slope(limiter, slope):
    _check(_config("thermodynamic", "equivalent", "muscl", slope=slope, limiter=limiter))


@pytest.mark.parametrize("exchange,velocity",
                         list(itertools.product(EXCHANGES, [*VELOCITIES, "descent"])))
@pytest.mark.parametrize("static", ["free", "fixed"])
def test_jacobian_eno2_slope(exchange, velocity, static):
    """The ENO2 slope reads the static phase two cells each way: its partials, folded
    through the ghosts of both static kinds, and the pattern that holds them."""
    _check(_config(exchange, velocity, "upwind1", slope="eno2", static=static))


def test_bandwidth_is_interleaved_and_small():
    pb = build_problem(_config("alamino-prado", "equivalent", "muscl"))
    a = pb.system.assembler
    assert a.lower <= 5 and a.upper <= 5      # 2 * radius + 1 with radius 2


@pytest.mark.parametrize("exchange", ["alamino-prado", "thermodynamic"])
def test_jacobian_smoothed_slope_switch(exchange):
    """With parameters.slope_switch_width > 0 the slope law depends smoothly on dh/dx."""
    cfg = _config(exchange, "slope", "muscl").with_overrides({"parameters.slope_switch_width": 0.5})
    _check(cfg)
