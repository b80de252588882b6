"""What creating a CVODE solver costs, side by side with a plain one, in one run.

    python benchmarks/solver_setup.py                       # 200 ... 10^6 cells
    python benchmarks/solver_setup.py --sizes 200,1000 --repeats 20

The driver (``bcre_mol.integrators.cvode.integrate``) creates a solver at the start of a run
and again at each lower BDF order cap, with ``R >= 0`` as CVODE constraints.
scikit-sundae validates the constraint indices and types and copies them into CVODE's
vector one entry at a time in Python, and its vector is uninitialised, so every entry
must be listed (``constraint_options``).  For each size this script times, in this
process, the best of ``--repeats``:

- ``driver``: a band CVODE with the driver's constraint options, created and
  initialised (``init_step``) on the default example's state;
- ``plain``: the same solver without constraints;
- ``run``: the whole default example to ``t_end = 1`` (``build_problem`` + ``solve``),
  for sizes up to ``--run-up-to`` cells, so that the set-up's share of a run shows.

It prints ``driver / plain`` and ``driver / run`` (the set-up of one solver as a share
of a run; a run that lowers its order cap creates two or three).  Wall times on a
shared machine vary; the ratios measured side by side are the figures that count.
"""
from __future__ import annotations

import argparse
import sys
import time


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def measure(cells: int, repeats: int, run: bool) -> dict:
    import numpy as np
    from sksundae.cvode import CVODE

    import bcre_mol
    from bcre_mol.integrators.cvode import constraint_options
    from bcre_mol.pipeline.problem import build_problem
    from bcre_mol.pipeline.runner import solve

    cfg = bcre_mol.load_config(None).with_overrides(
        {"grid.cells": cells, "time.t_end": 1.0, "time.outputs": 2})
    problem = build_problem(cfg)
    y0 = np.array(problem.y0, dtype=float)
    lower, upper = problem.system.bandwidths()
    nonnegative = np.arange(0, 2 * problem.system.n, 2)

    def noop(t, y, ydot):
        ydot.fill(0.0)

    def create(constrained: bool):
        extra = constraint_options(y0.size, nonnegative) if constrained else {}
        s = CVODE(noop, linsolver="band", lband=lower, uband=upper, **extra)
        s.init_step(0.0, y0)

    out = {"cells": cells,
           "driver_s": _best(lambda: create(True), repeats),
           "plain_s": _best(lambda: create(False), repeats)}
    if run:
        out["run_s"] = _best(lambda: solve(build_problem(cfg)), max(1, min(repeats, 3)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="200,1000,10000,100000,1000000",
                    help="comma-separated cell counts (default: %(default)s)")
    ap.add_argument("--repeats", type=int, default=5, help="best of (default: %(default)s)")
    ap.add_argument("--run-up-to", type=int, default=100_000,
                    help="time whole runs up to this many cells (default: %(default)s)")
    args = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        print(f"--sizes {args.sizes!r}: comma-separated positive integers", file=sys.stderr)
        return 2
    if not sizes or min(sizes) < 4 or args.repeats < 1:
        print("--sizes: integers >= 4; --repeats: >= 1", file=sys.stderr)
        return 2

    print(f"{'cells':>9s} | {'driver ms':>10s} | {'plain ms':>9s} | {'driver/plain':>12s} | "
          f"{'run ms':>9s} | {'driver/run':>10s}")
    for n in sizes:
        m = measure(n, args.repeats, n <= args.run_up_to)
        run = m.get("run_s")
        print(f"{n:9d} | {m['driver_s'] * 1e3:10.3f} | {m['plain_s'] * 1e3:9.3f} | "
              f"{m['driver_s'] / m['plain_s']:12.1f} | "
              + (f"{run * 1e3:9.2f} | {m['driver_s'] / run:10.3f}" if run else
                 f"{'-':>9s} | {'-':>10s}"), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
