"""Surfaces: bcre-mol against the explicit scheme a user writes by hand, and the table of
sizes.

The problem is the Hadeler-Kuttler pile (``docs/model.md``, "Surfaces"): uniform rain
``f = 1`` on the unit square, ``exchange = "bcre"``, ``velocity = "descent"``,
``gamma = mu = rho_s = rho_r = 1``, ``tan_theta_r = 0.5``, every edge an outflow with
``S = 0`` held at the rim, integrated to ``t = 20`` (near the steady state); the error is
measured against the exact steady state (mean of ``|S - S_exact|`` and of
``|R - R_exact|`` over the cells).  ``--kappa 0.05`` adds the curvature term
``kappa R lap S``, which limits the explicit step to ``~ dx^2 / (4 kappa R)``.

The hand-written scheme (as Falcone and Finzi Vita do for this model): first-order upwind
face fluxes ``v R`` with face velocities ``v = -grad S``, the monotone Godunov (Rouy-Tourin)
``|grad S|``, SSP-RK2 (Heun) at a CFL step ``dt = CFL min(dx / (2 (max|v| + max R)),
1 / max rate, dx^2 / (4 kappa max R))`` (``max R`` the speed of the Hamilton-Jacobi
equation of ``S``), compiled with numba.  Both schemes run side by side in one
process, so the ratios (not the absolute seconds of a shared machine) are the figures.

    python benchmarks/surfaces.py --sizes 32,64,128 --explicit-sizes 32,64 -o benchmarks/surfaces.json
    python benchmarks/surfaces.py --plot benchmarks/surfaces.json benchmarks/surfaces-kappa.json
"""
from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time

import numba
import numpy as np

A, F = 0.5, 1.0                                       # tan_theta_r, rain


def exact_steady_state(n: int):
    """``(S, R)`` of the Hadeler-Kuttler pile on the unit square, at cell centres."""
    c = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(c, c)
    ex, ey = np.minimum(X, 1 - X), np.minimum(Y, 1 - Y)
    d = np.minimum(ex, ey)
    m = np.where(ey <= ex, ex, ey)
    return A * d, F * (m - d) / A


def errors(S, R):
    Se, Re = exact_steady_state(S.shape[0])
    return float(np.abs(S - Se).mean()), float(np.abs(R - Re).mean())


@numba.njit(cache=True)
def _rates(S, R, dS, dR, dx, kappa):
    """The right-hand side of the explicit scheme; returns the largest face speed and
    exchange rate (for the step)."""
    n = S.shape[0]
    vmax = 0.0
    rmax = 0.0
    for j in range(n):
        for i in range(n):
            dR[j, i] = F
            dS[j, i] = 0.0
    # x faces: face f between cells f-1 and f, ghosts: S odd (rim 0), R constant
    for j in range(n):
        for f in range(n + 1):
            sl = S[j, f - 1] if f > 0 else -S[j, 0]
            sr = S[j, f] if f < n else -S[j, n - 1]
            rl = R[j, f - 1] if f > 0 else R[j, 0]
            rr = R[j, f] if f < n else R[j, n - 1]
            v = -(sr - sl) / dx
            vmax = max(vmax, abs(v))
            flux = v * (rl if v >= 0.0 else rr)
            if f > 0:
                dR[j, f - 1] -= flux / dx
            if f < n:
                dR[j, f] += flux / dx
    for i in range(n):
        for f in range(n + 1):
            sl = S[f - 1, i] if f > 0 else -S[0, i]
            sr = S[f, i] if f < n else -S[n - 1, i]
            rl = R[f - 1, i] if f > 0 else R[0, i]
            rr = R[f, i] if f < n else R[n - 1, i]
            v = -(sr - sl) / dx
            vmax = max(vmax, abs(v))
            flux = v * (rl if v >= 0.0 else rr)
            if f > 0:
                dR[f - 1, i] -= flux / dx
            if f < n:
                dR[f, i] += flux / dx
    for j in range(n):
        for i in range(n):
            s0 = S[j, i]
            sxm = S[j, i - 1] if i > 0 else -s0
            sxp = S[j, i + 1] if i < n - 1 else -s0
            sym = S[j - 1, i] if j > 0 else -s0
            syp = S[j + 1, i] if j < n - 1 else -s0
            gx = max(max((s0 - sxm) / dx, 0.0), -min((sxp - s0) / dx, 0.0))
            gy = max(max((s0 - sym) / dx, 0.0), -min((syp - s0) / dx, 0.0))
            lap = (sxm + sxp + sym + syp - 4.0 * s0) / (dx * dx)
            bracket = A - math.sqrt(gx * gx + gy * gy) + kappa * lap
            r = max(R[j, i], 0.0)
            E = r * bracket
            rmax = max(rmax, abs(bracket))
            dS[j, i] = E
            dR[j, i] -= E
    return vmax, rmax


@numba.njit(cache=True)
def explicit_run(n, t_end, cfl, kappa):
    """SSP-RK2 from the empty table to ``t_end``; returns ``(S, R, steps)``."""
    dx = 1.0 / n
    S, R = np.zeros((n, n)), np.zeros((n, n))
    dS, dR = np.empty((n, n)), np.empty((n, n))
    dS2, dR2 = np.empty((n, n)), np.empty((n, n))
    S1, R1 = np.empty((n, n)), np.empty((n, n))
    t = 0.0
    steps = 0
    while t < t_end:
        vmax, rmax = _rates(S, R, dS, dR, dx, kappa)
        # the flux (speed |v|) and the Hamilton-Jacobi equation of S (speed R |dH/dp| = R)
        dt = dx / (2.0 * (vmax + R.max()) + 1e-300)
        dt = min(dt, 1.0 / (rmax + 1e-300))
        if kappa > 0.0:
            dt = min(dt, dx * dx / (4.0 * kappa * (R.max() + 1e-300)))
        dt = min(cfl * dt, t_end - t)
        for j in range(n):
            for i in range(n):
                S1[j, i] = S[j, i] + dt * dS[j, i]
                R1[j, i] = max(R[j, i] + dt * dR[j, i], 0.0)
        _rates(S1, R1, dS2, dR2, dx, kappa)
        for j in range(n):
            for i in range(n):
                S[j, i] = 0.5 * (S[j, i] + S1[j, i] + dt * dS2[j, i])
                R[j, i] = max(0.5 * (R[j, i] + R1[j, i] + dt * dR2[j, i]), 0.0)
        t += dt
        steps += 1
    return S, R, steps


def bcre_mol_run(n: int, t_end: float, kappa: float, rtol: float):
    from bcre_mol.pipeline import run

    cfg = {
        "title": "table pile benchmark",
        "grid": {"x_min": 0.0, "x_max": 1.0, "y_min": 0.0, "y_max": 1.0, "cells": [n, n]},
        "model": {"exchange": "bcre", "velocity": "descent"},
        "parameters": {"gamma": 1.0, "mu": 1.0, "kappa": kappa, "tan_theta_r": A},
        "boundary": {e: "outflow" for e in ("left", "right", "bottom", "top")}
        | {f"static_{e}": "fixed" for e in ("left", "right", "bottom", "top")},
        "initial": {"S": "0", "R": "0"}, "source": {"R": repr(F)},
        "time": {"t_end": t_end, "outputs": 2},
        "solver": {"rtol": rtol, "atol": 1e-8},
    }
    run(dict(cfg, time={"t_end": 1e-3, "outputs": 2}), notify=None)   # compile, load
    start = time.perf_counter()
    ds = run(cfg, notify=None)
    wall = time.perf_counter() - start
    return ds.S.values[-1], ds.R.values[-1], int(ds.attrs["steps"]), wall, ds


def plot_work_precision(results: list[dict], path: str) -> None:
    """Wall time against the mean error of ``S`` and of ``R``, both schemes, one panel
    per field (the rows of one or more result files)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    for res in results:
        tag = f"kappa = {res['kappa']:g}"
        for scheme, style in (("explicit", "s--"), ("bcre_mol", "o-")):
            rows = [r for r in res[scheme] if math.isfinite(r["err_S"])]
            for ax, field in zip(axes, ("err_S", "err_R")):
                ax.loglog([r[field] for r in rows], [r["wall_s"] for r in rows], style,
                          label=f"{scheme.replace('_', '-')}, {tag}")
                for r in rows:
                    ax.annotate(f"{r['n']}", (r[field], r["wall_s"]), fontsize=6)
    for ax, name in zip(axes, ("S", "R")):
        ax.set_xlabel(f"mean |{name} - {name}_exact|")
        ax.set_ylabel("wall time (s)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize="x-small")
    fig.suptitle("Hadeler-Kuttler pile to t = 20: bcre-mol against explicit SSP-RK2 "
                 "(labels: cells per side)", fontsize="small")
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="32,64", help="bcre-mol grids (cells per side)")
    p.add_argument("--explicit-sizes", default="32,64,128")
    p.add_argument("--t-end", type=float, default=20.0)
    p.add_argument("--kappa", type=float, default=0.0)
    p.add_argument("--cfl", type=float, default=0.3,
                   help="CFL number of the explicit step (0.9 blows up at 32^2, measured)")
    p.add_argument("--rtol", type=float, default=1e-5)
    p.add_argument("-o", "--output", default=None)
    p.add_argument("--plot", nargs="+", metavar="JSON", default=None,
                   help="only draw benchmarks/surfaces-work-precision.png from result files")
    a = p.parse_args(argv)
    if a.plot:
        results = [json.load(open(path)) for path in a.plot]
        plot_work_precision(results, "benchmarks/surfaces-work-precision.png")
        return 0
    out = {"t_end": a.t_end, "kappa": a.kappa, "explicit": [], "bcre_mol": []}
    explicit_run(8, 0.01, a.cfl, a.kappa)                       # compile
    for n in map(int, a.explicit_sizes.split(",")):
        start = time.perf_counter()
        S, R, steps = explicit_run(n, a.t_end, a.cfl, a.kappa)
        wall = time.perf_counter() - start
        eS, eR = errors(S, R)
        row = dict(n=n, steps=int(steps), wall_s=wall, err_S=eS, err_R=eR)
        out["explicit"].append(row)
        print("explicit ", json.dumps(row), flush=True)
    for n in map(int, a.sizes.split(",")):
        S, R, steps, wall, ds = bcre_mol_run(n, a.t_end, a.kappa, a.rtol)
        eS, eR = errors(S, R)
        row = dict(n=n, steps=steps, wall_s=wall, err_S=eS, err_R=eR,
                   us_per_cell_step=1e6 * wall / (steps * n * n),
                   peak_rss_MB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
                   mass_error=float(np.abs(ds.mass_error).max()))
        out["bcre_mol"].append(row)
        print("bcre-mol ", json.dumps(row), flush=True)
    if a.output:
        with open(a.output, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
