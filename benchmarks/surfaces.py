"""Surfaces: bcre-mol against the explicit scheme a user writes by hand, and the table of
sizes.

The problem is the Hadeler-Kuttler pile (``docs/model.md``, "Surfaces"): uniform rain
``f = 1`` on the unit square, ``exchange = "bcre"``, ``velocity = "descent"``,
``gamma = mu = rho_s = rho_r = 1``, ``tan_theta_r = 0.5``, every edge an outflow with
``S = 0`` held at the rim, integrated to ``t = 20`` (near the steady state); the error is
measured against the exact steady state (mean of ``|S - S_exact|`` and of
``|R - R_exact|`` over the cells).  ``--kappa 0.05`` adds the curvature term
``kappa R lap S``, which limits the explicit step to ``dx^2 / (4 kappa R)``.

The hand-written scheme (as Falcone and Finzi Vita do for this model): first-order upwind
face fluxes ``v R`` with face velocities ``v = -grad S``, the monotone Godunov (Rouy-Tourin)
``|grad S|``, SSP-RK2 (Heun), compiled with numba, single-threaded.  Its step is
``dt = CFL / c``, ``c`` the largest over the cells of the rate of the rolling phase
(the speeds out of a cell's faces over ``dx``, plus ``|bracket|``) and of the static one
(``R (sqrt 2 / dx + 4 kappa / dx^2)``), taken over both stages of a step (a step whose
stages need a smaller one is redone): the bounds under which a forward-Euler stage keeps
``R >= 0`` and ``S`` monotone (``_stage``).  ``CFL`` defaults to the largest measured
stable on 32^2 to 256^2: 1.5 without curvature, 1 with it.  Both schemes run in one
process unless told otherwise; the ratios (not the absolute seconds of a shared machine)
are the figures.

    python benchmarks/surfaces.py --sizes 32,64,128,256 --explicit-sizes 32,64,128,256,512,1024 --rtols 1e-3,1e-5 -o benchmarks/surfaces.json
    python benchmarks/surfaces.py --kappa 0.05 --sizes 32,64,128,256 --explicit-sizes 32,64,128,256 --rtols 1e-3,1e-5 -o benchmarks/surfaces-kappa.json
    python benchmarks/surfaces.py --explicit-only --explicit-sizes 16,32 -o explicit.json
    python benchmarks/surfaces.py --plot benchmarks/surfaces.json benchmarks/surfaces-kappa.json
    python benchmarks/surfaces.py --table benchmarks/surfaces.json benchmarks/surfaces-kappa.json

(``--plot`` and ``--table`` merge the rows of several files, a later file's row replacing
an earlier one's of the same scheme, ``kappa`` and size.)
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
def _ghosts(S, R):
    """Fill the ghost frame of the padded ``(n + 2)^2`` arrays: ``S`` odd about the rim
    (the face value held at 0, as bcre-mol's ``fixed`` static edge), ``R`` constant (an
    outflow: the ghost is only read where the flux enters, which it never does here)."""
    n = S.shape[0] - 2
    for k in range(1, n + 1):
        S[k, 0], S[k, n + 1] = -S[k, 1], -S[k, n]
        S[0, k], S[n + 1, k] = -S[1, k], -S[n, k]
        R[k, 0], R[k, n + 1] = R[k, 1], R[k, n]
        R[0, k], R[n + 1, k] = R[1, k], R[n, k]


@numba.njit(cache=True)
def _stage(S, R, S0, R0, w, dt, Sout, Rout, dx, kappa):
    """One pass over the cells: the right-hand side ``L`` at ``(S, R)`` (padded arrays,
    ghosts filled) and the stage ``out = w (S0, R0) + (1 - w) ((S, R) + dt L)``
    (``w = 0``: the Euler stage; ``w = 1/2``: Heun's average), ``R`` clipped at 0, its
    ghosts filled.  Returns the largest rate ``c`` over the cells, of

    - the rolling phase (upwind transport and exchange): ``R_new >= 0`` needs
      ``dt (sum of the speeds out of the cell's four faces / dx + |bracket|) <= 1``;
    - the static phase (the Rouy-Tourin ``|grad S|`` is a monotone Hamilton-Jacobi
      scheme; with the curvature's 5-point Laplacian): the weight of ``S_c`` in its update
      stays >= 0 while ``dt R ((g_x + g_y) / (|g| dx) + 4 kappa / dx^2) <= 1``, and
      ``(g_x + g_y) / |g| <= sqrt 2``;

    so that a forward-Euler stage, hence an SSP-RK2 step, with ``dt c <= 1`` keeps
    ``R >= 0`` and does not create new extrema of ``S``.  The upwind flux is written
    ``v+ R_left + v- R_right`` and the largest rate is kept per column of a row buffer:
    without branches and loop-carried maxima the loop vectorises (3-4x faster).
    """
    n = S.shape[0] - 2
    inv = 1.0 / dx
    hj = math.sqrt(2.0) * inv + 4.0 * kappa * inv * inv
    kl = kappa * inv * inv
    cb = np.zeros(n)
    for j in range(1, n + 1):
        Sc, Sd, Su = S[j], S[j - 1], S[j + 1]
        Rc, Rd, Ru = R[j], R[j - 1], R[j + 1]
        S0c, R0c, So, Ro = S0[j], R0[j], Sout[j], Rout[j]
        for k in range(n):
            i = k + 1
            s0 = Sc[i]
            r0 = Rc[i]
            dxm = s0 - Sc[k]
            dxp = Sc[i + 1] - s0
            dym = s0 - Sd[i]
            dyp = Su[i] - s0
            # face velocities v = -grad S (positive along +x, +y), upwind fluxes v R
            vl, vr, vb, vt = -dxm * inv, -dxp * inv, -dym * inv, -dyp * inv
            div = (max(vr, 0.0) * r0 + min(vr, 0.0) * Rc[i + 1]
                   - max(vl, 0.0) * Rc[k] - min(vl, 0.0) * r0
                   + max(vt, 0.0) * r0 + min(vt, 0.0) * Ru[i]
                   - max(vb, 0.0) * Rd[i] - min(vb, 0.0) * r0) * inv
            out = max(vr, 0.0) - min(vl, 0.0) + max(vt, 0.0) - min(vb, 0.0)
            # Rouy-Tourin |grad S|, the Laplacian, the exchange E = R bracket
            gx = max(max(dxm, 0.0), -min(dxp, 0.0)) * inv
            gy = max(max(dym, 0.0), -min(dyp, 0.0)) * inv
            bracket = A - math.sqrt(gx * gx + gy * gy) + kl * (dxp - dxm + dyp - dym)
            E = r0 * bracket
            cb[k] = max(cb[k], max(out * inv + abs(bracket), r0 * hj))
            So[i] = w * S0c[i] + (1.0 - w) * (s0 + dt * E)
            Ro[i] = max(w * R0c[i] + (1.0 - w) * (r0 + dt * (F - div - E)), 0.0)
    _ghosts(Sout, Rout)
    return cb.max()


@numba.njit(cache=True)
def explicit_run(n, t_end, cfl, kappa):
    """SSP-RK2 (Heun) from the empty table to ``t_end``; returns ``(S, R, steps,
    rejected)``.  The step is ``dt = 0.9 CFL / c`` with ``c`` the largest rate of the
    last accepted step's two stages (``_stage``); a step whose own stages need a smaller
    one (``dt c > CFL``) is redone with ``dt = 0.9 CFL / c``, so every stage of every
    accepted step satisfies ``dt c <= CFL``.  (The rates of the state at the start of a
    step alone are not enough: on the empty table ``R = 0`` and ``v = 0`` allow a step of
    ``CFL / tan_theta_r``, in which the rain piles ``S`` up to the rim.)"""
    dx = 1.0 / n
    m = n + 2
    S, R = np.zeros((m, m)), np.zeros((m, m))
    S1, R1 = np.zeros((m, m)), np.zeros((m, m))
    S2, R2 = np.zeros((m, m)), np.zeros((m, m))
    t = 0.0
    steps = 0
    rejected = 0
    c = A                                                 # the rates of the empty table
    while t < t_end:
        dt = min(0.9 * cfl / c, t_end - t)
        c0 = _stage(S, R, S, R, 0.0, dt, S1, R1, dx, kappa)
        if not c0 < 1e300:                                # blown up (inf or nan)
            break
        if dt * c0 > cfl:
            rejected += 1
            c = c0
            continue
        c1 = _stage(S1, R1, S, R, 0.5, dt, S2, R2, dx, kappa)
        if not c1 < 1e300:
            break
        if dt * c1 > cfl:
            rejected += 1
            c = max(c0, c1)
            continue
        S, S2 = S2, S
        R, R2 = R2, R
        c = max(c0, c1)
        t += dt
        steps += 1
    return S[1:-1, 1:-1].copy(), R[1:-1, 1:-1].copy(), steps, rejected


def hk_config(n: int, *, t_end: float = 20.0, kappa: float = 0.0, rtol: float = 1e-5,
              preconditioner: str = "auto") -> dict:
    """The Hadeler-Kuttler pile on ``n x n`` cells as a bcre-mol config (module doc)."""
    return {
        "title": "Hadeler-Kuttler pile benchmark",
        "grid": {"x_min": 0.0, "x_max": 1.0, "y_min": 0.0, "y_max": 1.0, "cells": [n, n]},
        "model": {"exchange": "bcre", "velocity": "descent"},
        "parameters": {"gamma": 1.0, "mu": 1.0, "kappa": kappa, "tan_theta_r": A},
        "boundary": {e: "outflow" for e in ("left", "right", "bottom", "top")}
        | {f"static_{e}": "fixed" for e in ("left", "right", "bottom", "top")},
        "initial": {"S": "0", "R": "0"}, "source": {"R": repr(F)},
        "time": {"t_end": t_end, "outputs": 2},
        "solver": {"rtol": rtol, "atol": 1e-8, "preconditioner": preconditioner},
    }


def step_statistics(times, t0: float, t_end: float) -> dict:
    """The step statistics of a run from the times it reached after each step (a
    ``progress(t, steps)`` callback's ``t``): ``h_max``, the largest step, and
    ``steps_late``, the steps taken in the second half of ``[t0, t_end]``.  The pile is at
    rest long before ``t = 10``: a step set by accuracy grows to ~1 there, so a few steps;
    a step held back by something else stays at its transient size (hundreds)."""
    t = np.asarray(times, float)
    h = np.diff(np.concatenate(([t0], t)))
    return dict(h_max=float(h.max(initial=0.0)),
                steps_late=int(np.count_nonzero(t > 0.5 * (t0 + t_end))))


def bcre_mol_run(n: int, t_end: float, kappa: float, rtol: float):
    from bcre_mol.pipeline.runner import run

    run(hk_config(8, t_end=1e-3, kappa=kappa), notify=None)        # compile, load
    start = time.perf_counter()
    ds = run(hk_config(n, t_end=t_end, kappa=kappa, rtol=rtol), notify=None)
    wall = time.perf_counter() - start
    return ds.S.values[-1], ds.R.values[-1], int(ds.attrs["steps"]), wall, ds


def equal_error_ratios(results: list[dict], tolerance: float = 0.01) -> list[str]:
    """The explicit scheme's wall time over bcre-mol's at equal error (``merge_results``
    rows): in ``S`` on the same grid (bcre-mol's fastest tolerance whose error in ``S``
    is within ``tolerance`` of the explicit scheme's there); in ``R`` the explicit
    scheme's time interpolated (log-log, between its grids) at each bcre-mol row's error
    in ``R``, and a lower bound (the finest explicit grid's time) where bcre-mol's error
    is below all of the explicit scheme's."""
    merged = merge_results(results)
    out = []
    for kappa in sorted({k for _, k in merged}):
        ex = merged.get(("explicit", kappa), [])
        mol = merged.get(("bcre_mol", kappa), [])
        for r in ex:
            same = [m for m in mol if m["n"] == r["n"]
                    and abs(m["err_S"] - r["err_S"]) <= tolerance * r["err_S"]]
            if same:
                best = min(same, key=lambda m: m["wall_s"])
                out.append(f"kappa = {kappa:g}, {r['n']}^2, equal error in S ({_e(r['err_S'])}): "
                           f"explicit {r['wall_s']:.3g} s / bcre-mol {best['wall_s']:.3g} s "
                           f"(rtol {best.get('rtol', 0):g}) = {r['wall_s'] / best['wall_s']:.3g}x")
        pts = sorted((r["err_R"], r["wall_s"], r["n"]) for r in ex)
        for m in mol:
            if pts and m["err_R"] < pts[0][0]:
                e1, w1, n1 = pts[0]
                out.append(f"kappa = {kappa:g}, error in R {_e(m['err_R'])} (bcre-mol "
                           f"{m['n']}^2, {m['wall_s']:.3g} s, rtol {m.get('rtol', 0):g}) is "
                           f"below the explicit scheme's finest ({_e(e1)} on {n1}^2, "
                           f"{w1:.3g} s): > {w1 / m['wall_s']:.3g}x")
                continue
            for (e1, w1, n1), (e2, w2, n2) in zip(pts, pts[1:]):
                if e1 <= m["err_R"] <= e2:
                    q = math.log(m["err_R"] / e1) / math.log(e2 / e1)
                    w = math.exp(math.log(w1) + q * (math.log(w2) - math.log(w1)))
                    out.append(f"kappa = {kappa:g}, equal error in R ({_e(m['err_R'])}): "
                               f"explicit ~{w:.3g} s (between {n1}^2 and {n2}^2) / bcre-mol "
                               f"{m['n']}^2 {m['wall_s']:.3g} s (rtol {m.get('rtol', 0):g}) "
                               f"= {w / m['wall_s']:.3g}x")
                    break
    return out


SCHEMES = ("explicit", "bcre_mol")


def merge_results(results: list[dict]) -> dict:
    """The rows of several result files, ``{(scheme, kappa): [rows by n]}``: a row of a
    later file replaces the row of the same scheme, ``kappa`` and ``n`` of an earlier one
    (so that explicit-only and bcre-mol-only files combine, newest last); bcre-mol's rows
    are told apart by their ``rtol`` as well."""
    merged: dict = {}
    for res in results:
        for scheme in SCHEMES:
            for row in res.get(scheme, []):
                rtol = float(row.get("rtol", 0.0))
                merged.setdefault((scheme, float(res["kappa"])), {})[(row["n"], rtol)] = row
    order = sorted(merged, key=lambda key: (SCHEMES.index(key[0]), key[1]))
    return {key: [merged[key][k] for k in sorted(merged[key])] for key in order}


def plot_work_precision(results: list[dict], path: str) -> None:
    """Wall time against the mean error of ``S`` and of ``R`` without curvature, and
    against the cells per side for every ``kappa`` (at equal error in ``S``: the same
    grid), both schemes (the rows of one or more result files, ``merge_results``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    style = {"explicit": "--", "bcre_mol": "-"}
    marker = {"explicit": "s", "bcre_mol": "o"}
    for (scheme, kappa), rows in merge_results(results).items():
        rows = [r for r in rows if math.isfinite(r["err_S"])]
        for rtol in sorted({r.get("rtol") for r in rows}, key=lambda v: -(v or 0.0)):
            series = [r for r in rows if r.get("rtol") == rtol]
            label = f"{scheme.replace('_', '-')}, kappa = {kappa:g}"
            if rtol is not None:
                label += f", rtol {rtol:g}"
            fmt = marker[scheme] + style[scheme]
            if kappa == 0.0:
                for ax, field in zip(axes, ("err_S", "err_R")):
                    ax.loglog([r[field] for r in series], [r["wall_s"] for r in series],
                              fmt, label=label)
                    for r in series:
                        ax.annotate(f"{r['n']}", (r[field], r["wall_s"]), fontsize=6)
            axes[2].loglog([r["n"] for r in series], [r["wall_s"] for r in series], fmt,
                           label=label)
    for ax, name in zip(axes, ("S", "R")):
        ax.set_xlabel(f"mean |{name} - {name}_exact| (kappa = 0)")
        ax.set_ylabel("wall time (s)")
    axes[2].set_xlabel("cells per side (equal error in S)")
    axes[2].set_ylabel("wall time (s)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize="x-small")
    axes[2].legend(fontsize="x-small")
    fig.suptitle("Hadeler-Kuttler pile to t = 20: bcre-mol against explicit SSP-RK2 "
                 "(labels: cells per side)", fontsize="small")
    fig.savefig(path, dpi=110)


def _e(x: float) -> str:
    return f"{x:.2e}".replace("e-0", "e-").replace("e+0", "e")


def markdown_table(results: list[dict]) -> str:
    """The README's table of the rows of one or more result files (``merge_results``)."""
    lines = ["| scheme | kappa | cells | steps | wall s | err S | err R | us per cell and step "
             "|", "|---|---|---|---|---|---|---|---|"]
    for (scheme, kappa), rows in merge_results(results).items():
        for r in rows:
            if scheme == "explicit":
                name = f"explicit SSP-RK2, CFL {r['cfl']:g}" if "cfl" in r else "explicit"
            else:
                name = f"bcre-mol, rtol {r['rtol']:g}" if "rtol" in r else "bcre-mol"
            us = r.get("us_per_cell_step")
            lines.append(f"| {name} | {kappa:g} | {r['n']}^2 | {r['steps']} | {r['wall_s']:.3g} "
                         f"| {_e(r['err_S'])} | {_e(r['err_R'])} "
                         f"| {'' if us is None else f'{us:.3g}'} |")
    return "\n".join(lines)


def default_cfl(kappa: float) -> float:
    """The largest CFL number measured stable on every grid from 32^2 to 256^2 (README,
    "Surfaces"): 1.5 without curvature; 1 with it, the diffusion limit of SSP-RK2, which
    the curvature's rate ``4 kappa R / dx^2`` approaches as the grid is refined."""
    return 1.5 if kappa == 0.0 else 1.0


def sizes(text: str) -> list[int]:
    return [int(s) for s in text.split(",") if s.strip()]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="32,64",
                   help="bcre-mol grids (cells per side); '' runs none")
    p.add_argument("--explicit-sizes", default="32,64,128",
                   help="explicit-scheme grids; '' runs none")
    p.add_argument("--explicit-only", action="store_true",
                   help="run only the explicit scheme (the same as --sizes '')")
    p.add_argument("--t-end", type=float, default=20.0)
    p.add_argument("--kappa", type=float, default=0.0)
    p.add_argument("--cfl", type=float, default=None,
                   help="CFL number of the explicit step, dt = CFL / c (default: 1.5 "
                        "without curvature, 1 with it: the largest measured stable)")
    p.add_argument("--rtols", default="1e-5",
                   help="bcre-mol's tolerances (solver.rtol), each size at each")
    p.add_argument("-o", "--output", default=None)
    p.add_argument("--plot", nargs="+", metavar="JSON", default=None,
                   help="only draw benchmarks/surfaces-work-precision.png from result files")
    p.add_argument("--table", nargs="+", metavar="JSON", default=None,
                   help="only print the Markdown table of the rows of result files")
    a = p.parse_args(argv)
    if a.plot or a.table:
        if a.plot:
            plot_work_precision([json.load(open(path)) for path in a.plot],
                                "benchmarks/surfaces-work-precision.png")
        if a.table:
            tables = [json.load(open(path)) for path in a.table]
            print(markdown_table(tables))
            for line in equal_error_ratios(tables):
                print(line)
        return 0
    cfl = default_cfl(a.kappa) if a.cfl is None else a.cfl
    out = {"t_end": a.t_end, "kappa": a.kappa, "explicit": [], "bcre_mol": []}

    def save():
        if a.output:
            with open(a.output, "w") as fh:
                json.dump(out, fh, indent=1)

    explicit_run(8, 0.01, cfl, a.kappa)                         # compile
    for n in sizes(a.explicit_sizes):
        start = time.perf_counter()
        S, R, steps, rejected = explicit_run(n, a.t_end, cfl, a.kappa)
        wall = time.perf_counter() - start
        eS, eR = errors(S, R)
        row = dict(n=n, steps=int(steps), wall_s=wall, err_S=eS, err_R=eR, cfl=cfl,
                   rejected=int(rejected),
                   us_per_cell_step=1e6 * wall / (max(steps, 1) * n * n))
        out["explicit"].append(row)
        print("explicit ", json.dumps(row), flush=True)
        save()
    rtols = [float(r) for r in a.rtols.split(",")]
    for n, rtol in [] if a.explicit_only else [(n, r) for n in sizes(a.sizes) for r in rtols]:
        S, R, steps, wall, ds = bcre_mol_run(n, a.t_end, a.kappa, rtol)
        eS, eR = errors(S, R)
        row = dict(n=n, rtol=rtol, steps=steps, wall_s=wall, err_S=eS, err_R=eR,
                   us_per_cell_step=1e6 * wall / (steps * n * n),
                   peak_rss_MB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
                   mass_error=float(np.abs(ds.mass_error).max()))
        out["bcre_mol"].append(row)
        print("bcre-mol ", json.dumps(row), flush=True)
        save()
    save()
    for line in equal_error_ratios([out]):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
