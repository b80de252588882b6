"""A growing cone under a narrow source: the pile's symmetry, stencil by stencil, grid by
grid, with and without a seed that breaks the grid's four-fold symmetry.

The problem and its measures are :mod:`bcre_mol.validation.cones`'s: a source of flux
0.02 and radius 0.05 at the centre of the unit square, the Hadeler-Kuttler laws,
``t = 2``; the azimuthal spectrum of the radial flux ``r R`` over ``0.1 < r < 0.25``
(``|c_4| / c_0``, the grid's mode, and the dominant mode ``m >= 1`` with its amplitude)
and the flank's slope along the axes and the diagonals. A row per exchange rate, grid
and ``numerics.slope`` (and seed), one process, after a warm-up run that loads the
compiled kernels.

    python benchmarks/growing_cone.py --gammas 20,200 --sizes 32,64,128 -o benchmarks/growing_cone.json
    python benchmarks/growing_cone.py --gammas 50,200 --sizes 64,128 --slopes upwind --seed 1e-3
    python benchmarks/growing_cone.py --plot docs/growing-cone.png

(``--plot``: the rolling layer at ``t = 2`` on 64^2 cells with ``upwind``, at ``gamma =
20``, at ``gamma = 200``, and at ``gamma = 200`` from the seed, side by side; no table.)
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from bcre_mol.pipeline.runner import run
from bcre_mol.validation.cones import cone_symmetry, growing_cone


def row(n: int, gamma: float, slope: str, seed: float, kappa: float) -> dict:
    cfg = growing_cone(n, gamma=gamma, slope=slope, seed=seed, kappa=kappa)
    start = time.perf_counter()
    ds = run(cfg, notify=None)
    wall = time.perf_counter() - start
    m = cone_symmetry(ds)
    return {"gamma": gamma, "kappa": kappa, "seed": seed, "cells": n, "slope": slope,
            "grid_mode": m.grid_mode, "dominant_mode": m.dominant_mode,
            "dominant": m.dominant, "slope_axes": m.slope_axes,
            "slope_diagonals": m.slope_diagonals, "wall_s": wall,
            "steps": int(ds.attrs["steps"])}


def markdown(rows: list[dict]) -> str:
    lines = ["| gamma | kappa | seed | cells | slope | \\|c_4\\|/c_0 | dominant m | "
             "\\|c_m\\|/c_0 | flank axes | flank diagonals | wall s | steps |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['gamma']:g} | {r['kappa']:g} | {r['seed']:g} | {r['cells']}^2 "
                     f"| {r['slope']} | {r['grid_mode']:.1e} | {r['dominant_mode']} | "
                     f"{r['dominant']:.1e} | {r['slope_axes']:.3f} | "
                     f"{r['slope_diagonals']:.3f} | {r['wall_s']:.1f} | {r['steps']} |")
    return "\n".join(lines)


def plot(path: str, n: int = 64) -> None:
    """The maps of ``--plot`` (module doc)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = [(20.0, 0.0, "gamma = 20: a round cone"),
             (200.0, 0.0, "gamma = 200: arms on the diagonals"),
             (200.0, 1e-3, "gamma = 200, seeded: the arms turned")]
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2), constrained_layout=True)
    for ax, (gamma, seed, title) in zip(axes, cases):
        ds = run(growing_cone(n, gamma=gamma, seed=seed), notify=None)
        m = cone_symmetry(ds)
        image = ax.pcolormesh(ds.x.values, ds.y.values, ds.R.values[-1], cmap="magma",
                              shading="nearest")
        ax.set_aspect("equal")
        ax.set_title(f"{title}\n|c_4|/c_0 = {m.grid_mode:.2g}, dominant m = "
                     f"{m.dominant_mode}", fontsize=10)
        ax.set_xlabel("x")
        fig.colorbar(image, ax=ax, shrink=0.8, label="R at t = 2")
    axes[0].set_ylabel("y")
    fig.savefig(path, dpi=80)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gammas", default="20,200", help="exchange rates")
    ap.add_argument("--sizes", default="32,64,128", help="grids (cells per side)")
    ap.add_argument("--slopes", default="upwind,eno2", help="numerics.slope values")
    ap.add_argument("--seed", type=float, default=0.0,
                    help="amplitude of the initial perturbation of S (0: none)")
    ap.add_argument("--kappa", type=float, default=0.0, help="curvature coefficient")
    ap.add_argument("-o", "--output", help="write the rows as JSON")
    ap.add_argument("--plot", help="draw the three maps of the module doc to this file")
    args = ap.parse_args(argv)
    if args.plot:
        plot(args.plot)
        return 0
    slopes = args.slopes.split(",")
    for slope in slopes:                                   # load the compiled kernels
        run(growing_cone(8, gamma=1.0, slope=slope, t_end=1e-3), notify=None)
    rows = []
    for gamma in (float(g) for g in args.gammas.split(",")):
        for n in (int(s) for s in args.sizes.split(",")):
            for slope in slopes:
                rows.append(row(n, gamma, slope, args.seed, args.kappa))
                print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(markdown(rows))
    if args.output:
        with open(args.output, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
