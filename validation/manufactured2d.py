"""Manufactured solutions on a surface: observed orders of the 2-D discretisation.

The method is that of :mod:`bcre_mol.validation.manufactured`: smooth exact fields ``R(x, y, t) >
0`` and ``S(x, y, t)`` on the periodic unit square, the surface model of
``docs/model.md`` ("Surfaces") written for them with sympy, and the residuals as sources
``[source] R, S`` of a config (printed into the config's expression language), so the
study runs what a user runs.  The formulas are written here from the documentation, not
taken from :mod:`bcre_mol`::

    s_R = dR/dt + v . grad R + E        (constant velocity (v, v_y), eq. MC)
    s_S = dS/dt - E

    E = R [gamma (rho_s tan_theta_r + v_hat . grad S) + kappa lap S]   (bcre)
        c(R) [ ... the same bracket ... ]                               (boutreux)
        -beta_e |v| R                                                   (thermodynamic)

Exact solution: ``R = 1 + 3/10 sin(2 pi x) cos(2 pi y) (1 + t / 2)``, ``S = 1/5 cos(2 pi
(x - y)) (1 + t)``, periodic in both directions.  The laws run here are the ones whose
surface form is smooth on such data: the constant vector velocity with the ``bcre``,
``boutreux`` and ``thermodynamic`` exchanges and ``numerics.slope = "central"``.  The
Godunov ``|grad S|`` (``alamino-prado``, and the slope along the flow of ``descent``) is
monotone but only first order, and its modulus has a kink wherever ``grad S = 0``, which
every periodic ``S`` has: those laws are checked by the exact Hadeler-Kuttler pile
instead (``tests/test_surface.py``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from bcre_mol import simulate

from .manufactured import to_expression

__all__ = ["LAWS", "surface_case", "observed_orders", "run_ladder"]

LAWS = ("bcre", "boutreux", "thermodynamic")
T_END = 0.2
PARAMS = dict(gamma=1.0, kappa=0.02, xi=0.5, rho_s=1.0, tan_theta_r=0.5, v=0.7, v_y=0.4,
              beta_e=0.8)
x, y, t = sp.symbols("x y t", real=True)
R_EXACT = 1 + sp.Rational(3, 10) * sp.sin(2 * sp.pi * x) * sp.cos(2 * sp.pi * y) * (1 + t / 2)
S_EXACT = sp.Rational(1, 5) * sp.cos(2 * sp.pi * (x - y)) * (1 + t)


@dataclass(frozen=True)
class SurfaceCase:
    """A manufactured solution on a surface: the exchange law it checks and the config
    (a mapping) of its run, whose sources make :meth:`exact` the solution."""

    exchange: str
    config: dict

    def exact(self, X, Y, time):
        """``(R, S)`` of the exact solution at the cell centres ``X, Y``."""
        f = sp.lambdify((x, y, t), (R_EXACT, S_EXACT), "numpy")
        R, S = f(X, Y, time)
        return np.broadcast_to(R, X.shape), np.broadcast_to(S, X.shape)


def _exchange(exchange: str):
    p = {k: sp.nsimplify(v) for k, v in PARAMS.items()}
    v, vy = p["v"], p["v_y"]
    speed = sp.sqrt(v ** 2 + vy ** 2)
    slope = (v * sp.diff(S_EXACT, x) + vy * sp.diff(S_EXACT, y)) / speed
    lap = sp.diff(S_EXACT, x, 2) + sp.diff(S_EXACT, y, 2)
    bracket = p["gamma"] * (p["rho_s"] * p["tan_theta_r"] + slope) + p["kappa"] * lap
    if exchange == "bcre":
        return R_EXACT * bracket
    if exchange == "boutreux":
        return R_EXACT * p["xi"] / (R_EXACT + p["xi"]) * bracket
    return -p["beta_e"] * speed * R_EXACT


def surface_case(exchange: str, cells: int, advection: str = "muscl") -> SurfaceCase:
    """The config of the manufactured solution for ``exchange`` on ``cells^2`` cells."""
    v, vy = sp.nsimplify(PARAMS["v"]), sp.nsimplify(PARAMS["v_y"])
    E = _exchange(exchange)
    s_R = sp.diff(R_EXACT, t) + v * sp.diff(R_EXACT, x) + vy * sp.diff(R_EXACT, y) + E
    s_S = sp.diff(S_EXACT, t) - E
    names = ("x", "y", "t")
    cfg = {
        "title": f"manufactured surface {exchange}",
        "grid": {"x_min": 0.0, "x_max": 1.0, "y_min": 0.0, "y_max": 1.0,
                 "cells": [cells, cells]},
        "model": {"rolling": "conservative", "exchange": exchange, "velocity": "constant"},
        "parameters": dict(PARAMS),
        "boundary": {e: "periodic" for e in ("left", "right", "bottom", "top")},
        "initial": {"R": to_expression(R_EXACT.subs(t, 0), ("x", "y")),
                    "S": to_expression(S_EXACT.subs(t, 0), ("x", "y"))},
        "source": {"R": to_expression(s_R, names), "S": to_expression(s_S, names)},
        "time": {"t_end": T_END, "outputs": 2},
        "numerics": {"advection": advection, "slope": "central"},
        "solver": {"rtol": 1e-9, "atol": 1e-11},
    }
    return SurfaceCase(exchange, cfg)


def run_ladder(exchange: str, cells=(16, 32, 64), advection: str = "muscl", run=None):
    """Mean absolute errors of ``R`` and ``S`` at ``T_END`` on each grid of the ladder;
    ``run(config) -> Dataset`` (default :func:`bcre_mol.simulate`)."""
    run = simulate if run is None else run
    out = []
    for n in cells:
        case = surface_case(exchange, n, advection)
        ds = run(case.config)
        X, Y = np.meshgrid(ds.x.values, ds.y.values)
        R, S = case.exact(X, Y, float(ds.t[-1]))
        out.append((float(np.abs(ds.R.values[-1] - R).mean()),
                    float(np.abs(ds.S.values[-1] - S).mean())))
    return np.array(out)


def observed_orders(errors: np.ndarray) -> np.ndarray:
    """``log2`` of the ratio of successive errors (grids refined by 2)."""
    return np.log2(errors[:-1] / errors[1:])
