"""The tolerance ladder of a surface: steps, wall time, the time error and the spatial
error of the Hadeler-Kuttler pile at each ``solver.rtol``, on each grid.

The problem is that of ``benchmarks/surfaces.py`` (uniform rain on the unit square,
``exchange = "bcre"``, ``velocity = "descent"``, every edge an outflow at ``S = 0``, to
``t = 20``), with ``solver.atol`` at the schema's default.  On each grid:

* the *time error* is the mean over the cells of ``|S - S_ref|`` (and of ``|R - R_ref|``)
  at ``t = 20``, ``S_ref, R_ref`` the same grid integrated at ``--reference-rtol``
  (``atol`` a thousandth of the default's): what the tolerance costs;
* the *spatial error* is the mean of ``|S - S_exact|`` (and of ``|R - R_exact|``) against
  the exact steady state (``exact_steady_state``): what the grid costs.

A tolerance is loose enough for a grid when its time error is well below the spatial one.
Each row also holds the step statistics that tell a step set by accuracy from a frozen
one (``step_statistics``): the largest step and the steps taken in the second half of
the run, when the pile is at rest (a handful when the step grows as it should).

    python benchmarks/surface_tolerances.py --sizes 32,64,128 --rtols 1e-4,1e-5,1e-6 -o benchmarks/surface_tolerances.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from bcre_mol.config.schema import load_config
from bcre_mol.pipeline.runner import run
from surfaces import errors, hk_config, step_statistics

#: ``solver.atol`` of the ladder: the schema's default
DEFAULT_ATOL = load_config({}).solver.atol


def hk_run(n: int, rtol: float, atol: float) -> dict:
    """One run of the pile: its final ``S, R``, steps, wall time and step statistics."""
    times: list[float] = []
    cfg = hk_config(n, rtol=rtol)
    cfg["solver"]["atol"] = atol
    start = time.perf_counter()
    ds = run(cfg, notify=None, progress=lambda t, steps: times.append(t))
    wall = time.perf_counter() - start
    return dict(S=ds.S.values[-1], R=ds.R.values[-1], steps=int(ds.attrs["steps"]),
                wall_s=wall, rhs_evals=int(ds.attrs["rhs_evals"]),
                preconditioner_solves=int(ds.attrs["preconditioner_solves"]),
                order_caps=str(ds.attrs.get("max_order", "")),
                **step_statistics(times, float(ds.t.values[0]), float(ds.t.values[-1])))


def ladder(n: int, rtols: list[float], reference_rtol: float, atol: float) -> list[dict]:
    """The rows of one grid: each tolerance against the reference run and the exact
    steady state."""
    ref = hk_run(n, reference_rtol, atol * 1e-3)
    rows = []
    for rtol in rtols:
        r = hk_run(n, rtol, atol)
        eS, eR = errors(r["S"], r["R"])
        rows.append(dict(
            n=n, rtol=rtol, atol=atol, steps=r["steps"], wall_s=r["wall_s"],
            rhs_evals=r["rhs_evals"], preconditioner_solves=r["preconditioner_solves"],
            order_caps=r["order_caps"], h_max=r["h_max"], steps_late=r["steps_late"],
            time_err_S=float(np.abs(r["S"] - ref["S"]).mean()),
            time_err_R=float(np.abs(r["R"] - ref["R"]).mean()),
            space_err_S=eS, space_err_R=eR, reference_rtol=reference_rtol,
            reference_steps=ref["steps"]))
        print(json.dumps(rows[-1]), flush=True)
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| cells | rtol | steps | wall s | largest step | steps in t > t_end/2 | time "
             "err S | space err S | time err R | space err R |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n']}^2 | {r['rtol']:g} | {r['steps']} | {r['wall_s']:.3g} | "
                     f"{r['h_max']:.3g} | {r['steps_late']} | {r['time_err_S']:.2e} | "
                     f"{r['space_err_S']:.2e} | {r['time_err_R']:.2e} | "
                     f"{r['space_err_R']:.2e} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="32,64", help="cells per side")
    p.add_argument("--rtols", default="1e-4,1e-5,1e-6")
    p.add_argument("--reference-rtol", type=float, default=1e-8)
    p.add_argument("--atol", type=float, default=DEFAULT_ATOL)
    p.add_argument("-o", "--output", default=None)
    a = p.parse_args(argv)
    run(hk_config(8, t_end=1e-3), notify=None)                  # compile, load
    rows = []
    for n in [int(v) for v in a.sizes.split(",") if v]:
        rows += ladder(n, [float(v) for v in a.rtols.split(",") if v], a.reference_rtol,
                       a.atol)
        if a.output:
            Path(a.output).write_text(json.dumps({"rows": rows}, indent=1))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
