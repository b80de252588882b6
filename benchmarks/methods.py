"""The time integrators side by side: CVODE BDF against ARKODE's erk (Dormand-Prince 5(4))
and ssp (SSP(4,3)), and ``auto`` (which chooses among them before the run and, while
explicit, again on the way; its estimates timed with it), on the same problems in one
process, one run after the other.

    python benchmarks/methods.py                 # every case; writes benchmarks/methods.json
    python benchmarks/methods.py --cases aval800,aval1600 --repeat 3
    python benchmarks/methods.py --quick         # without the kappa case and its 140 s of erk

The last column is auto's time over the better of bdf, erk and ssp (goal: <= 1.2).

Needs Python >= 3.12 (sundials4py).  Cases: the default example (avalanche) at 800, 1600
and 3200 cells to t = 5; the table-pile example at 64^2 to t = 20 (CVODE: GMRES with the
line relaxation, as the pipeline chooses); the default example with gamma = 1000 at 400
cells (a fast exchange, whose transient is all that auto's first estimate sees); the
default example with kappa = 0.05 at 10^4 cells (curvature: stiff).  Every run is the pipeline's integration (``solve`` of a built
problem, the default tolerances rtol 1e-6, atol 1e-9), timed alone: building the problem
and the Dataset are left out.  Each case first runs every method on a small grid, so the
kernels' compilation stays out of the timings; the wall time is the best of ``--repeat``
runs (1 for the two large cases, 3 for the fast exchange).  The error is the mean |difference| of the final R
(and S) to a reference: BDF at rtol 1e-9, atol 1e-12.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from bcre_mol.config.schema import load_config
from bcre_mol.examples import load_example
from bcre_mol.integrators import arkode
from bcre_mol.pipeline.runner import solve
from bcre_mol.pipeline.variants import variant_of

METHODS = ("bdf", "erk", "ssp", "auto")
#: the cases of --quick
QUICK = ("aval800", "aval1600", "aval3200", "pile64", "gamma1000")
#: case -> (what, config, overrides, the small grid of the warm-up, repeats)
CASES = {
    "aval800": ("default avalanche, 800 cells", None, {"grid.cells": 800}, 50, 3),
    "aval1600": ("default avalanche, 1 600 cells", None, {"grid.cells": 1600}, 50, 3),
    "aval3200": ("default avalanche, 3 200 cells", None, {"grid.cells": 3200}, 50, 2),
    "pile64": ("table-pile 64^2, t = 20", "table-pile",
               {"grid.cells": [64, 64], "time.t_end": 20.0}, [8, 8], 1),
    "gamma1000": ("gamma = 1000, 400 cells (fast exchange)", None,
                  {"grid.cells": 400, "parameters.gamma": 1000.0}, 50, 3),
    "kappa1e4": ("kappa = 0.05, 10^4 cells (stiff)", None,
                 {"grid.cells": 10000, "parameters.kappa": 0.05}, 50, 1),
}
REFERENCE = {"solver.rtol": 1e-9, "solver.atol": 1e-12}


def config(case: str, **overrides):
    _, name, base, _, _ = CASES[case]
    cfg = load_example(name) if name else load_config({})
    return cfg.with_overrides({**base, **overrides})


def build(cfg):
    return variant_of(cfg).build_problem(cfg)


def final(problem, result) -> tuple[np.ndarray, np.ndarray]:
    f = problem.system.fields(np.asarray(result.y[-1]))
    return np.asarray(f["R"]).ravel(), np.asarray(f["S"]).ravel()


def timed(cfg, repeat: int):
    problem = build(cfg)
    best, result = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        result = solve(problem)
        best = min(best, time.perf_counter() - start)
    return problem, result, best


def measure(case: str, repeat: int | None) -> dict:
    what, _, _, small, default_repeat = CASES[case]
    repeat = repeat or default_repeat
    for method in METHODS:                     # compile the kernels first
        solve(build(config(case, **{"grid.cells": small, "time.t_end": 0.05,
                                    "solver.method": method})))
    problem, ref, _ = timed(config(case, **REFERENCE), 1)
    R_ref, S_ref = final(problem, ref)
    row = {"case": case, "what": what, "cells": problem.y0.size, "methods": {}}
    for method in METHODS:
        problem, res, wall = timed(config(case, **{"solver.method": method}), repeat)
        R, S = final(problem, res)
        row["methods"][method] = {
            "status": res.status, "wall_s": wall, "steps": res.steps,
            "rhs_evals": res.rhs_evals, "err_R": float(np.mean(np.abs(R - R_ref))),
            "err_S": float(np.mean(np.abs(S - S_ref))), "R_min": float(R.min()),
            "linear_solver": res.linear_solver,
            "constraint_fails": res.stats.get("constraint_fails"),
            "ran": res.method, "auto_reason": res.stats.get("auto_reason")}
        m = row["methods"][method]
        print(f"  {case} {method}: {m['status']} {wall:.3f} s, {res.steps} steps, "
              f"{res.rhs_evals} rhs, err R {m['err_R']:.1e}"
              + (f" ({res.method}: {m['auto_reason']})" if method == "auto" else ""),
              flush=True)
    return row


def auto_ratio(row: dict) -> tuple[str, float]:
    """``(what auto ran, its time over the better of the other methods)``."""
    best = min(row["methods"][k]["wall_s"] for k in METHODS if k != "auto")
    auto = row["methods"]["auto"]
    ran = "+".join(m.removeprefix("mol-") for m in auto["ran"].split("+"))
    return ran, auto["wall_s"] / best


def table(rows: list[dict]) -> str:
    head = ("| case | CVODE BDF | ARKODE erk (DP5(4)) | ARKODE ssp (SSP(4,3)) | "
            "best / BDF | auto: ran, time / best |\n|---|---|---|---|---|---|")
    lines = [head]
    for row in rows:
        cells = []
        for method in METHODS[:3]:
            m = row["methods"][method]
            cells.append(f"{m['wall_s']:.3g} s, {m['steps']} steps, {m['rhs_evals']} rhs, "
                         f"err {m['err_R']:.1e}" if m["status"] == "ok" else m["status"])
        bdf = row["methods"]["bdf"]["wall_s"]
        best = min(("erk", "ssp"), key=lambda k: row["methods"][k]["wall_s"])
        ratio = f"{best} {row['methods'][best]['wall_s'] / bdf:.2f}x"
        ran, over = auto_ratio(row)
        lines.append(f"| {row['what']} | " + " | ".join(cells)
                     + f" | {ratio} | {ran}, {over:.2f}x |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--quick", action="store_true", help="the cases " + ", ".join(QUICK))
    ap.add_argument("--out", default=str(Path(__file__).with_name("methods.json")))
    args = ap.parse_args(argv)
    if not arkode.available():
        print("benchmarks/methods.py needs sundials4py (Python >= 3.12)", file=sys.stderr)
        return 2
    cases = QUICK if args.quick else args.cases.split(",")
    rows = [measure(case, args.repeat) for case in cases]
    print(table(rows))
    Path(args.out).write_text(json.dumps({
        "python": platform.python_version(), "machine": platform.machine(),
        "rows": rows, "table": table(rows)}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
