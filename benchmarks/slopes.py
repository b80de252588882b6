"""The slope stencils of ``|grad S|`` on surfaces side by side: ``numerics.slope =
"upwind"`` (first-order Godunov, Rouy-Tourin) against ``"eno2"`` (the Godunov form with
second-order ENO one-sided differences, Osher and Shu 1991).

Two problems, both integrated to ``t = 20`` (near their steady states):

* the bundled ``round-table`` (rain on a disc of radius 0.45): the anisotropy of the
  cone, the spread (max - min) over 16 angular sectors of the fitted radial slope
  ``-dS/dr`` for ``0.05 < r < 0.38``, relative to ``tan_theta_r`` (the measure of
  ``tests/test_surface.py``), and its mean error against ``tan_theta_r (0.45 - r)``; the
  rolling layer against the exact ``R = f r / (2 tan_theta_r)`` (``tests/test_cutcells.
  py``'s measure: the mean error over the table and the largest ``R``, 0.45 exact), and
  the mean ratio ``R / R_exact`` over the cells of ``0.1 < r < 0.4`` whose centres lie
  within half a cell of the axes through the centre, and of its diagonals (the
  first-order Godunov cone's curvature differs between them);
* the Hadeler-Kuttler pile on the unit square (``surfaces.py``'s ``hk_config``): the mean
  errors of ``S`` and ``R`` against the exact steady state.

Each row has the wall time and the steps of the run (one process, both stencils
alternating, after a warm-up run that loads the compiled kernels); the ratios are the
figures, not the seconds of a shared machine.

    python benchmarks/slopes.py --disc 24,48,96 --square 32,64 -o benchmarks/slopes.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from surfaces import errors, hk_config

from bcre_mol.config.schema import load_config
from bcre_mol.pipeline.runner import run

SLOPES = ("upwind", "eno2")


def cone_metrics(ds, a=0.5, r0=0.45, xc=0.5, yc=0.5):
    """``(mean error, anisotropy)`` of the last state of a round-table run (module doc)."""
    X, Y = np.meshgrid(ds.x.values, ds.y.values)
    r, th = np.hypot(X - xc, Y - yc), np.arctan2(Y - yc, X - xc)
    on = ds.table.values == 1
    S = ds.S.values[-1]
    sel = on & (r > 0.05) & (r < 0.38)
    slopes = []
    for k in range(16):
        lo = -np.pi + k * np.pi / 8
        m = sel & (th >= lo) & (th < lo + np.pi / 8)
        slopes.append(-np.polyfit(r[m], S[m], 1)[0])
    return float(np.abs(S - a * (r0 - r))[on].mean()), (max(slopes) - min(slopes)) / a


def rolling_metrics(ds, a=0.5, f=1.0, xc=0.5, yc=0.5):
    """``(mean |R - exact|, max R, ratio along the axes, ratio along the diagonals)`` of
    the last state of a round-table run (module doc)."""
    X, Y = np.meshgrid(ds.x.values, ds.y.values)
    r = np.hypot(X - xc, Y - yc)
    on = ds.table.values == 1
    R = ds.R.values[-1]
    exact = f * r / (2 * a)
    ring = on & (r > 0.1) & (r < 0.4)
    half = 0.5 * (ds.x.values[1] - ds.x.values[0]) * (1 + 1e-9)
    u, w = X - xc, Y - yc
    axes = np.minimum(np.abs(u), np.abs(w)) <= half
    diagonals = np.minimum(np.abs(u - w), np.abs(u + w)) / np.sqrt(2) < half
    ratio = R / np.where(exact > 0, exact, 1.0)
    return (float(np.abs(R - exact)[on].mean()), float(R[on].max()),
            float(ratio[ring & axes].mean()), float(ratio[ring & diagonals].mean()))


def timed(cfg):
    start = time.perf_counter()
    ds = run(cfg, notify=None)
    return ds, time.perf_counter() - start, int(ds.attrs["steps"])


def disc_row(n: int, slope: str) -> dict:
    cfg = load_config("round-table").with_overrides(
        {"grid.cells": [n, n], "time.outputs": 2, "numerics.slope": slope})
    ds, wall, steps = timed(cfg)
    err, aniso = cone_metrics(ds)
    eR, maxR, axes, diagonals = rolling_metrics(ds)
    return {"problem": "disc", "cells": n, "slope": slope, "error_S": err,
            "anisotropy": aniso, "error_R": eR, "max_R": maxR, "ratio_axes": axes,
            "ratio_diagonals": diagonals, "wall_s": wall, "steps": steps}


def square_row(n: int, slope: str) -> dict:
    cfg = load_config(hk_config(n)).with_overrides({"numerics.slope": slope})
    ds, wall, steps = timed(cfg)
    eS, eR = errors(ds.S.values[-1], ds.R.values[-1])
    return {"problem": "square", "cells": n, "slope": slope, "error_S": eS, "error_R": eR,
            "wall_s": wall, "steps": steps}


def markdown(rows: list[dict]) -> str:
    lines = ["| problem | cells | slope | anisotropy | mean err S | mean err R | max R "
             "| R/exact axes | R/exact diagonals | wall s | steps |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]

    def cell(r, key, fmt):
        return format(r[key], fmt) if key in r else "-"

    for r in rows:
        lines.append(f"| {r['problem']} | {r['cells']}^2 | {r['slope']} | "
                     f"{cell(r, 'anisotropy', '.2e')} | {r['error_S']:.2e} | "
                     f"{r['error_R']:.2e} | {cell(r, 'max_R', '.3f')} | "
                     f"{cell(r, 'ratio_axes', '.3f')} | {cell(r, 'ratio_diagonals', '.3f')} "
                     f"| {r['wall_s']:.1f} | {r['steps']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--disc", default="24,48,96", help="round-table sizes")
    ap.add_argument("--square", default="32,64", help="Hadeler-Kuttler sizes")
    ap.add_argument("-o", "--output", help="write the rows as JSON")
    args = ap.parse_args(argv)
    for slope in SLOPES:                                   # load the compiled kernels
        run(load_config(hk_config(8, t_end=1e-3)).with_overrides(
            {"numerics.slope": slope}), notify=None)
    rows = []
    for kind, sizes, row in (("disc", args.disc, disc_row), ("square", args.square,
                                                             square_row)):
        for n in (int(s) for s in sizes.split(",") if s):
            for slope in SLOPES:
                rows.append(row(n, slope))
                print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(markdown(rows))
    if args.output:
        with open(args.output, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
