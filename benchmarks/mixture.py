"""What a mixture costs against one species, side by side, in one process.

    python benchmarks/mixture.py                          # 200 ... 3200 cells
    python benchmarks/mixture.py --sizes 200,400 --repeats 3 -o mixture.json

The case is the closed silo of the example ``silo-segregation`` (a mixture poured at a
wall, ``t_end = 20``): for each grid it runs, best of ``--repeats``,

- ``single``: one species, the ``bcre`` exchange (the signed slope, as the capture law),
  the same inflow, velocity, rate and tolerances;
- ``mixture band``: the example itself, CVODE's band solver with its difference-quotient
  Jacobian (``solver.linear_solver = "auto"``);
- ``mixture sparse``: the same with the analytic sparse Jacobian (SuperLU_MT).

It prints the wall time of each, the ratio ``mixture / single`` (the figure that counts:
measured side by side, on a shared machine the seconds alone do not), and the steps,
right-hand sides and Jacobians of each, so that step counts can be compared across
grids; the table is also written as JSON (``-o``).
"""
from __future__ import annotations

import argparse
import json
import time


def _runs(cells: int):
    import bcre_mol

    mixture = bcre_mol.load_config("silo-segregation").with_overrides(
        {"grid.cells": cells, "time.outputs": 11})
    p = mixture.parameters
    single = bcre_mol.load_config({
        "title": "silo, one species", "grid": {"x_min": 0.0, "x_max": 1.0, "cells": cells},
        "model": {"exchange": "bcre"},
        "parameters": {"gamma": p.gamma, "v": p.v, "tan_theta_r": 0.6},
        "boundary": {"left": "inflow", "right": "wall",
                     "inflow_flux": mixture.boundary.inflow_flux},
        "initial": {"S": "0", "R": "0"},
        "time": {"t_end": mixture.time.t_end, "outputs": 11},
        "solver": {"rtol": mixture.solver.rtol, "atol": mixture.solver.atol}})
    return {"single": single, "mixture band": mixture,
            "mixture sparse": mixture.with_overrides({"solver.linear_solver": "sparse"})}


def measure(cells: int, repeats: int) -> dict:
    import bcre_mol

    row: dict = {"cells": cells}
    for name, cfg in _runs(cells).items():
        bcre_mol.run(cfg, notify=None)                       # compiled, warm
        best = None
        for _ in range(repeats):
            t0 = time.perf_counter()
            ds = bcre_mol.run(cfg, notify=None)
            wall = time.perf_counter() - t0
            if best is None or wall < best[0]:
                best = (wall, ds)
        wall, ds = best
        row[name] = {"wall_s": wall, "steps": int(ds.attrs["steps"]),
                     "rhs_evals": int(ds.attrs["rhs_evals"]),
                     "jac_evals": int(ds.attrs["jac_evals"])}
    for name in ("mixture band", "mixture sparse"):
        row[name]["ratio"] = row[name]["wall_s"] / row["single"]["wall_s"]
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="200,400,800,1600,3200")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("-o", "--output", default=None, help="JSON file of the table")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    print(f"{'cells':>6} | {'single s':>9} {'steps':>6} | {'band s':>8} {'ratio':>6} "
          f"{'steps':>6} {'jacs':>5} | {'sparse s':>8} {'ratio':>6} {'steps':>6} {'jacs':>5}")
    for n in sizes:
        r = measure(n, args.repeats)
        rows.append(r)
        s, b, q = r["single"], r["mixture band"], r["mixture sparse"]
        print(f"{n:>6} | {s['wall_s']:>9.3f} {s['steps']:>6} | {b['wall_s']:>8.3f} "
              f"{b['ratio']:>6.2f} {b['steps']:>6} {b['jac_evals']:>5} | "
              f"{q['wall_s']:>8.3f} {q['ratio']:>6.2f} {q['steps']:>6} {q['jac_evals']:>5}",
              flush=True)
    if args.output:
        with open(args.output, "w", encoding="utf-8") as fh:
            json.dump({"case": "silo-segregation, t_end = 20", "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
