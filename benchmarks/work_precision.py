#!/usr/bin/env python
"""Work-precision study: error against a converged reference versus warm wall time.

For each method (a bcre-mol scheme, a py-pde scheme + solver, the operator-splitting
reference) a ladder of grids and tolerances is run on one case; every run gives one
point (wall time, error).  What counts is each method's *frontier* (the runs no other
run of the same method beats in both time and error) and the time at which it reaches
a target error ``E``.

Cases (the same PDE in both codes, to ``t_end = 1``):

``default``  the ``avalanche`` example: a bump of rolling grains on a slope steeper
             than repose, constant velocity, Alamino-Prado exchange (eq. FV).
``stiff``    the same with a curvature term ``kappa`` (:data:`STIFF_KAPPA`) in the
             exchange: under the bump ``S`` diffuses with coefficient ``c(R) kappa``
             (up to ``0.075 kappa``), so an explicit method's step is held by its
             stability limit ``~ dx^2 / (c kappa)``, far below what accuracy needs.

Error: the mean absolute error of ``R`` and ``S`` at ``t_end``, ``(mean |R - R_ref| +
mean |S - S_ref|) / 2`` over the cells, against a converged solution of the PDE (a
fine bcre-mol run, :data:`REFERENCE`, averaged onto each coarser grid; its own
convergence, the same measure between it and the run on half as many cells, is stored
with the results).

Timing: each configuration runs once (numba compilation, caches), then ``repeats``
times; the best is kept.  bcre-mol is timed from a loaded config through
``build_problem`` and ``solve`` (no Dataset), py-pde through its compiled stepper (the
compilation of the stepper is excluded), the splitting through
``bcre_mol.validation.splitting.simulate``.

Time to reach ``E``: by default interpolated along the method's frontier, linearly in
``log(time)`` against ``log(error)`` between the two frontier points that bracket ``E``
(the cheapest frontier point when it already meets ``E``; none when no run meets it);
``how="cheapest"`` takes the cheapest run whose error is ``<= E`` instead.  A family's
time (bcre-mol, py-pde) is that of its fastest method.

    python benchmarks/work_precision.py            # both cases, full ladders
    python benchmarks/work_precision.py --quick    # small ladders (a few minutes)

writes ``benchmarks/work_precision.json`` and the plot ``benchmarks/work-precision.png``
and prints a table; ``benchmarks/run.py`` calls :func:`study` and :func:`plot`.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for _p in (ROOT, HERE):
    if _p not in sys.path:
        sys.path.insert(0, _p)

#: the new smooth limiter's name; a scheme the installed bcre-mol rejects is skipped
SMOOTH_LIMITER = "vanalbada"

#: bcre-mol's schemes: (label, config overrides)
SCHEMES = (
    ("upwind1", {"numerics.advection": "upwind1"}),
    ("muscl vanleer", {"numerics.advection": "muscl", "numerics.limiter": "vanleer"}),
    (f"muscl {SMOOTH_LIMITER}", {"numerics.advection": "muscl",
                                 "numerics.limiter": SMOOTH_LIMITER}),
    ("central", {"numerics.advection": "central"}),
)

#: curvature coefficient of the stiff case
STIFF_KAPPA = 1.0

#: the cases: config overrides on top of the default example (t_end = 1, two outputs)
BASE = {"time.t_end": 1.0, "time.outputs": 2}
CASES = {
    "default": {"title": "avalanche, t_end = 1", "overrides": {}, "kappa": 0.0},
    "stiff": {"title": f"avalanche with curvature kappa = {STIFF_KAPPA:g}, t_end = 1",
              "overrides": {"parameters.kappa": STIFF_KAPPA}, "kappa": STIFF_KAPPA},
}

#: the converged reference: a fine bcre-mol run (the default scheme made explicit)
REFERENCE = {"overrides": {"numerics.advection": "muscl", "numerics.limiter": "vanleer",
                           "solver.rtol": 1e-10, "solver.atol": 1e-13},
             "cells": 12800, "quick_cells": 6400}

#: bcre-mol's ``solver.atol`` is ``ATOL_PER_RTOL * solver.rtol`` along the ladder
ATOL_PER_RTOL = 1e-3

#: the ladders: grids divide the reference's cell count; ``pde_grids`` (a list, or one per
#: scheme) and ``pde_tolerances`` select py-pde's schemes and solvers (a solver without
#: tolerances is not run).  py-pde compiles a stepper per grid and tolerance (5-20 s
#: each): its ladders are the cost of the study.
LADDERS = {
    "full": {"grids": [100, 200, 320, 400, 640, 800, 1280, 1600, 3200, 6400],
             "rtols": [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8],
             # the first-order upwind scheme needs ~10^4 cells for 1e-4: fewer grids
             "pde_grids": {"central": [100, 200, 320, 400, 640, 800, 1280, 1600, 3200],
                           "upwind": [200, 400, 800, 1600, 3200]},
             "pde_tolerances": {"euler adaptive": [1e-4, 1e-5],
                                "runge-kutta adaptive": [1e-3, 1e-4, 1e-5, 1e-6],
                                "scipy RK45": [1e-4, 1e-5, 1e-6, 1e-7]},
             "split_grids": [200, 400, 800, 1600, 3200],
             "split_cfl": [0.5, 0.2, 0.1],
             "repeats": 3},
    # --quick: py-pde's central scheme with its Runge-Kutta stepper only (its fastest
    # here; its step is held by stability, so the tolerance hardly matters)
    "quick": {"grids": [200, 400, 640, 800, 1600, 3200],
              "rtols": [1e-3, 1e-4, 1e-5, 1e-6],
              "pde_grids": {"central": [200, 400, 640, 800, 1600]},
              "pde_tolerances": {"runge-kutta adaptive": [1e-5]},
              "split_grids": [400, 800, 1600],
              "split_cfl": [0.5, 0.2],
              "repeats": 3},
}

#: the same-grid comparison of the two first-order upwind schemes (:func:`same_scheme`):
#: tolerance ladders; the target is a time-integration error (against the converged
#: solution of the same semi-discrete system on the same grid)
SAME_GRID = {
    "full": {"rtols": [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8],
             "pde_tolerances": {"euler adaptive": [1e-4, 1e-5, 1e-6],
                                "runge-kutta adaptive": [1e-3, 1e-4, 1e-5, 1e-6],
                                "scipy RK45": [1e-4, 1e-5, 1e-6, 1e-7, 1e-8]},
             "repeats": 3},
    "quick": {"rtols": [1e-2, 1e-3, 1e-4, 1e-5, 1e-6],
              "pde_tolerances": {"runge-kutta adaptive": [1e-4]},
              "repeats": 3},
}
SAME_GRID_TARGET = 1e-5

#: the target error of the speed-up ratios
TARGET = 1e-4

#: a warm-up run longer than this is not repeated, and the ladder of its method
#: stops growing on that grid (tighter tolerances) and beyond (finer grids)
BUDGET_S = 30.0


# ---------------------------------------------------------------------------- error
def coarsen(u: np.ndarray, cells: int) -> np.ndarray:
    """Cell averages of ``u`` (on a grid ``k * cells`` cells) onto ``cells`` cells."""
    factor, rest = divmod(u.size, cells)
    if rest or factor < 1:
        raise ValueError(f"{u.size} cells do not divide into {cells}")
    return u.reshape(cells, factor).mean(axis=1)


def mean_abs_error(R, S, R_ref, S_ref) -> tuple[float, float, float]:
    """``(error, error_R, error_S)``: the mean absolute errors of ``R`` and ``S``
    against the reference averaged onto their grid, and their mean."""
    n = np.size(R)
    eR = float(np.mean(np.abs(np.asarray(R) - coarsen(np.asarray(R_ref), n))))
    eS = float(np.mean(np.abs(np.asarray(S) - coarsen(np.asarray(S_ref), n))))
    return 0.5 * (eR + eS), eR, eS


# ---------------------------------------------------------------------------- frontier
def frontier(points: list[dict]) -> list[dict]:
    """The points of one method that no other point beats in both wall time and error,
    by increasing wall time (so by decreasing error)."""
    good = sorted((p for p in points if _ok(p)), key=lambda p: (p["wall_s"], p["error"]))
    out, best = [], math.inf
    for p in good:
        if p["error"] < best:
            out.append(p)
            best = p["error"]
    return out


def _ok(p: dict) -> bool:
    return (p.get("wall_s") is not None and p.get("error") is not None
            and math.isfinite(p["error"]) and p["error"] > 0 and p["wall_s"] > 0)


def time_to_reach(points: list[dict], target: float, how: str = "interpolate"
                  ) -> float | None:
    """Wall time one method needs to reach error ``target`` (module doc), or ``None``
    if none of its runs does.  ``how``: ``"interpolate"`` (log-log, along the
    frontier) or ``"cheapest"`` (the cheapest run with ``error <= target``)."""
    if how == "cheapest":
        meets = [p["wall_s"] for p in points if _ok(p) and p["error"] <= target]
        return min(meets) if meets else None
    if how != "interpolate":
        raise ValueError(f"how = {how!r}: 'interpolate' or 'cheapest'")
    f = frontier(points)
    if not f or f[-1]["error"] > target:
        return None
    if f[0]["error"] <= target:
        return f[0]["wall_s"]
    for a, b in zip(f, f[1:]):
        if a["error"] > target >= b["error"]:
            s = (math.log(target) - math.log(a["error"])) / (
                math.log(b["error"]) - math.log(a["error"]))
            return math.exp(math.log(a["wall_s"]) + s * (
                math.log(b["wall_s"]) - math.log(a["wall_s"])))
    return None  # pragma: no cover - unreachable: f[-1] meets the target


def fastest(points: list[dict], family: str, target: float, how: str = "interpolate"):
    """``(method, time)`` of the family's fastest method to ``target`` (or ``None``)."""
    best = None
    for m in sorted({p["method"] for p in points if p["family"] == family}):
        t = time_to_reach([p for p in points if p["method"] == m], target, how)
        if t is not None and (best is None or t < best[1]):
            best = (m, t)
    return best


# ---------------------------------------------------------------------------- runs
def _config(overrides: dict):
    from bcre_mol.config.schema import load_config

    return load_config(None).with_overrides(overrides)


def _state(problem, result):
    f = problem.system.fields(result.y[-1])
    return f["R"].copy(), f["S"]


def run_mol(overrides: dict):
    """One bcre-mol run from a config: ``(seconds, R, S, result)``."""
    from bcre_mol.pipeline.problem import build_problem
    from bcre_mol.pipeline.runner import solve

    cfg = _config(overrides)
    t0 = time.perf_counter()
    problem = build_problem(cfg)
    res = solve(problem)
    wall = time.perf_counter() - t0
    R, S = _state(problem, res)
    return wall, R, S, res


def reference(case: str, cells: int) -> dict:
    """The converged reference of ``case``: ``R``, ``S`` at ``t_end`` on ``cells`` cells
    and its convergence (the error of the run on ``cells / 2`` cells against it)."""
    over = {**BASE, **CASES[case]["overrides"], **REFERENCE["overrides"]}
    wall, R, S, res = run_mol({**over, "grid.cells": cells})
    if not res.success:
        raise RuntimeError(f"reference run failed: {res.message}")
    wall2, R2, S2, res2 = run_mol({**over, "grid.cells": cells // 2})
    conv = mean_abs_error(R2, S2, R, S)
    return {"R": R, "S": S, "cells": cells, "wall_s": wall, "steps": res.steps,
            "overrides": REFERENCE["overrides"],
            "half_grid_error": conv[0], "half_grid_error_R": conv[1],
            "half_grid_error_S": conv[2]}


def _repeat(fn, repeats: int, budget_s: float):
    """Run ``fn()`` once (warm-up), then ``repeats`` times: ``(best, first, value)``."""
    t_first, value = fn()
    walls = []
    if t_first <= budget_s:
        for _ in range(repeats):
            t, value = fn()
            walls.append(t)
    return (min(walls) if walls else t_first), t_first, value


def _ladder(grids, tols, run_one, log=None):
    """Run ``run_one(cells, tol)`` over the ladder, loose to tight on each grid; a
    method's ladder stops growing at a run over :data:`BUDGET_S` (no tighter tolerance
    on that grid, and no finer grid at that tolerance or tighter); a failed run is kept
    (with its ``error_message``) and the ladder goes on."""
    points = []
    cut = math.inf          # index of the first tolerance no longer run
    for cells in grids:
        for k, tol in enumerate(tols):
            if k >= cut:
                break
            p = run_one(cells, tol)
            points.append(p)
            if log:
                log(p)
            if p.get("first_s", 0.0) > BUDGET_S:
                cut = k
                break
    return points


def mol_points(case: str, ref: dict, ladder: dict, schemes=SCHEMES, log=None):
    """bcre-mol's points on ``case`` for every scheme (``skipped`` for a scheme the
    installed version rejects: ``{label: message}``)."""
    from bcre_mol.errors import ConfigError

    points, skipped = [], {}
    base = {**BASE, **CASES[case]["overrides"]}
    for label, scheme in schemes:
        try:
            _config({**base, **scheme})
        except ConfigError as exc:
            skipped[label] = str(exc)
            continue

        def run_one(cells, rtol, scheme=scheme, label=label):
            over = {**base, **scheme, "grid.cells": cells, "solver.rtol": rtol,
                    "solver.atol": ATOL_PER_RTOL * rtol}
            p = {"family": "bcre-mol", "method": f"bcre-mol {label}", "cells": cells,
                 "tol": rtol}

            def once():
                wall, R, S, res = run_mol(over)
                return wall, (R, S, res)

            try:
                wall, first, (R, S, res) = _repeat(once, ladder["repeats"], BUDGET_S)
            except Exception as exc:  # a setting the solver cannot run
                p["error_message"] = f"{type(exc).__name__}: {exc}"[:300]
                return p
            e = mean_abs_error(R, S, ref["R"], ref["S"])
            p.update(wall_s=wall, first_s=first, steps=res.steps, rhs=res.rhs_evals,
                     success=res.success, error=e[0] if res.success else None,
                     error_R=e[1], error_S=e[2])
            return p

        points += _ladder(ladder["grids"], ladder["rtols"], run_one, log)
    return points, skipped


def pde_points(case: str, ref: dict, ladder: dict, schemes=None, log=None):
    """py-pde's points on ``case`` for each of its schemes and adaptive solvers."""
    import pde_reference as pr

    if not pr.available():
        return [], {"py-pde": "py-pde not installed (pip install -e .[benchmarks])"}
    points = []
    kappa = CASES[case]["kappa"]
    tolerances = ladder["pde_tolerances"]
    grids = ladder["pde_grids"]
    if not isinstance(grids, dict):
        grids = {sch: grids for sch in pr.SCHEMES}
    for scheme in schemes or [sch for sch in pr.SCHEMES if sch in grids]:
        eqs = {}
        for label, solver, options in pr.SOLVERS:
            if label not in tolerances:
                continue

            def run_one(cells, tol, label=label, solver=solver, options=options):
                p = {"family": "py-pde", "method": f"py-pde {scheme} {label}",
                     "cells": cells, "tol": tol}
                if cells not in eqs:
                    eqs[cells] = (pr.BCREPDE(kappa=kappa, scheme=scheme),
                                  pr.initial_state(cells))
                eq, state = eqs[cells]
                try:
                    t0 = time.perf_counter()
                    stepper, obj = pr.make_stepper(eq, state, solver, options, tol)
                    p["make_stepper_s"] = time.perf_counter() - t0
                    r = pr.timed_run(stepper, obj, state, BASE["time.t_end"],
                                     ladder["repeats"], BUDGET_S)
                except Exception as exc:  # e.g. a step below dt_min, NaN in scipy
                    p["error_message"] = f"{type(exc).__name__}: {exc}"[:300]
                    return p
                e = mean_abs_error(r["R"], r["S"], ref["R"], ref["S"])
                finite = bool(np.all(np.isfinite(r["R"])) and np.all(np.isfinite(r["S"])))
                p.update(wall_s=r["wall_s"], first_s=r["first_s"], steps=r["steps"],
                         success=finite, error=e[0] if finite else None,
                         error_R=e[1], error_S=e[2])
                return p

            points += _ladder(grids[scheme], tolerances[label], run_one, log)
    return points, {}


def split_points(case: str, ref: dict, ladder: dict, log=None):
    """The operator-splitting reference's points (Lie, ``dt = c dx / v``)."""
    try:
        from bcre_mol.validation.splitting import simulate as split_simulate
    except ImportError as exc:
        return [], {"splitting": f"bcre_mol.validation.splitting not importable: {exc}"}
    base = {**BASE, **CASES[case]["overrides"]}

    def run_one(cells, c):
        cfg = _config({**base, "grid.cells": cells})
        dt = c * 10.0 / cells                  # the default example: [0, 10], v = 1
        p = {"family": "splitting", "method": "splitting (Lie)", "cells": cells,
             "tol": c, "dt": dt}

        def once():
            t0 = time.perf_counter()
            ds = split_simulate(cfg, dt)
            return time.perf_counter() - t0, ds

        try:
            wall, first, ds = _repeat(once, ladder["repeats"], BUDGET_S)
        except Exception as exc:
            p["error_message"] = f"{type(exc).__name__}: {exc}"[:300]
            return p
        e = mean_abs_error(ds.R.values[-1], ds.S.values[-1], ref["R"], ref["S"])
        p.update(wall_s=wall, first_s=first, error=e[0], error_R=e[1], error_S=e[2])
        return p

    return _ladder(ladder["split_grids"], ladder["split_cfl"], run_one, log), {}


# ---------------------------------------------------------------------------- study
def _loggers(verbose: bool):
    """``(say, log)``: progress lines on stderr (or nothing)."""
    if not verbose:
        return (lambda *a: None), (lambda p: None)

    def say(*a):
        print(*a, file=sys.stderr, flush=True)

    def log(p):
        head = f"  {p['method']:36s} {p['cells']:6d} tol {p['tol']:.0e}: "
        if "error_message" in p:
            say(head + p["error_message"][:80])
        else:
            say(head + f"{p['wall_s'] * 1e3:9.2f} ms  {p.get('steps') or '-':>6} steps  "
                       f"error {_g(p.get('error'))}")

    return say, log


def summary(points: list[dict], target: float) -> dict:
    """Per method: its time to ``target`` both ways; per family: its fastest; and the
    speed-ups ``t(py-pde) / t(bcre-mol)`` and ``t(splitting) / t(bcre-mol)``."""
    methods = {}
    for m in sorted({p["method"] for p in points}):
        pts = [p for p in points if p["method"] == m]
        f = frontier(pts)
        methods[m] = {"interpolate_s": time_to_reach(pts, target),
                      "cheapest_s": time_to_reach(pts, target, "cheapest"),
                      "best_error": min((p["error"] for p in f), default=None),
                      "frontier": [[p["cells"], p["tol"]] for p in f]}
    out = {"target": target, "methods": methods}
    for how in ("interpolate", "cheapest"):
        fam = {f: fastest(points, f, target, how)
               for f in ("bcre-mol", "py-pde", "splitting")}
        out[how] = {f: (None if v is None else {"method": v[0], "wall_s": v[1]})
                    for f, v in fam.items()}
        mol = fam["bcre-mol"]
        for other, key in (("py-pde", "speedup_vs_pde"), ("splitting", "speedup_vs_split")):
            o = fam[other]
            out[how][key] = (o[1] / mol[1]) if (mol and o) else None
    return out


def study(case: str = "default", quick: bool = False, *, target: float = TARGET,
          with_pde: bool = True, with_split: bool | None = None, verbose: bool = True,
          ladder: dict | None = None, ref_cells: int | None = None) -> dict:
    """The work-precision study of one case (JSON-ready): the reference, every point,
    the skipped schemes and :func:`summary` at ``target``.  ``with_split``: the
    splitting reference too (default: on the default case only)."""
    ladder = ladder or LADDERS["quick" if quick else "full"]
    ref_cells = ref_cells or REFERENCE["quick_cells" if quick else "cells"]
    say, log = _loggers(verbose)
    t0 = time.perf_counter()
    ref = reference(case, ref_cells)
    say(f"{case}: reference {ref_cells} cells in {ref['wall_s']:.1f} s, "
        f"half-grid error {ref['half_grid_error']:.2e}")
    points, skipped = mol_points(case, ref, ladder, log=log)
    if with_pde:
        pts, sk = pde_points(case, ref, ladder, log=log)
        points += pts
        skipped.update(sk)
    if with_split if with_split is not None else case == "default":
        pts, sk = split_points(case, ref, ladder, log=log)
        points += pts
        skipped.update(sk)
    return {"case": case, "title": CASES[case]["title"], "quick": quick,
            "reference": {k: v for k, v in ref.items() if k not in ("R", "S")},
            "atol_per_rtol": ATOL_PER_RTOL, "ladder": ladder, "points": points,
            "skipped": skipped, "summary": summary(points, target),
            "total_s": time.perf_counter() - t0}


def same_scheme(cells: int, quick: bool = False, *, target: float = SAME_GRID_TARGET,
                case: str = "default", verbose: bool = True, ladder: dict | None = None
                ) -> dict:
    """bcre-mol's ``upwind1`` against py-pde's ``upwind`` scheme on one grid: the same
    semi-discrete system (module doc of ``pde_reference``), so the error of a run is
    measured against that system's converged solution on the same grid (bcre-mol,
    rtol 1e-10): a time-integration error, whose target ``target`` lies well below
    the first-order scheme's spatial error at 10^3 and 10^4 cells.  ``agreement``: the
    smallest such error of any py-pde run, which shows that the two systems are one."""
    lad = dict(ladder or SAME_GRID["quick" if quick else "full"])
    lad.update(grids=[cells], pde_grids={"upwind": [cells]})
    say, log = _loggers(verbose)
    t0 = time.perf_counter()
    scheme = ("upwind1", {"numerics.advection": "upwind1"})
    over = {**BASE, **CASES[case]["overrides"], **scheme[1], "grid.cells": cells,
            "solver.rtol": 1e-10, "solver.atol": 1e-13}
    wall, R, S, res = run_mol(over)
    ref = {"R": R, "S": S, "cells": cells, "wall_s": wall, "steps": res.steps,
           "overrides": {k: v for k, v in over.items() if k.startswith(("numerics", "solver"))}}
    say(f"same scheme, {cells} cells: reference in {wall:.1f} s ({res.steps} steps)")
    points, skipped = mol_points(case, ref, lad, schemes=[scheme], log=log)
    pts, sk = pde_points(case, ref, lad, log=log)
    skipped.update(sk)
    agreement = min((p["error"] for p in pts if _ok(p)), default=None)
    return {"case": case, "cells": cells, "quick": quick,
            "title": f"{CASES[case]['title']}, first-order upwind, {cells} cells",
            "reference": {k: v for k, v in ref.items() if k not in ("R", "S")},
            "ladder": lad, "points": points + pts, "skipped": skipped,
            "agreement": agreement, "summary": summary(points + pts, target),
            "total_s": time.perf_counter() - t0}


# ---------------------------------------------------------------------------- report
def _g(v, spec=".2e"):
    return "-" if v is None else format(v, spec)


def _ms(v):
    return "-" if v is None else f"{v * 1e3:.2f} ms"


def print_study(res: dict, file=None) -> None:
    """The table of one study: per method its frontier and its time to the target."""
    file = file or sys.stdout
    s, ref = res["summary"], res["reference"]
    if "half_grid_error" in ref:
        what = (f"reference {ref['cells']} cells (rtol {ref['overrides']['solver.rtol']:g}), "
                f"its error estimate (vs {ref['cells'] // 2} cells) "
                f"{ref['half_grid_error']:.1e}")
    else:
        what = (f"reference: the same system on the same grid (rtol "
                f"{ref['overrides']['solver.rtol']:g}); closest py-pde run "
                f"{_g(res.get('agreement'), '.1e')}")
    print(f"work-precision, {res['title']}: error = mean |R - R_ref| and |S - S_ref| at "
          f"t_end; {what}", file=file)
    for label, why in res["skipped"].items():
        print(f"  skipped {label}: {why}", file=file)
    print(f"  {'method':36s} {'best error':>10s} {'t(E) interp':>12s} {'t(E) cheapest':>13s}"
          f"   frontier (cells, tol)", file=file)
    for m, v in s["methods"].items():
        fr = " ".join(f"{c}/{t:.0e}" for c, t in v["frontier"])
        print(f"  {m:36s} {_g(v['best_error']):>10s} {_ms(v['interpolate_s']):>12s} "
              f"{_ms(v['cheapest_s']):>13s}   {fr}", file=file)
    for how in ("interpolate", "cheapest"):
        h = s[how]
        fam = ", ".join(f"{f}: {v['method']} {_ms(v['wall_s'])}" if v else f"{f}: -"
                        for f, v in h.items() if f in ("bcre-mol", "py-pde", "splitting"))
        print(f"  E = {s['target']:g} ({how}): {fam}; speed-up t(py-pde)/t(bcre-mol) "
              f"{_g(h['speedup_vs_pde'], '.3g')}, t(splitting)/t(bcre-mol) "
              f"{_g(h['speedup_vs_split'], '.3g')}", file=file)


def plot(studies: list[dict], path: str) -> str:
    """Log-log error against warm wall time, one panel per case, one line (its frontier;
    dominated runs as faint markers) per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(studies), figsize=(6.4 * len(studies), 6.2),
                             squeeze=False, sharey=True)
    styles = {"bcre-mol": "-", "py-pde": "--", "splitting": ":"}
    markers = {"bcre-mol": "o", "py-pde": "s", "splitting": "^"}
    methods = sorted({p["method"] for res in studies for p in res["points"]})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    color = {m: colors[k % len(colors)] for k, m in enumerate(methods)}
    handles = {}
    for ax, res in zip(axes[0], studies):
        for m in methods:
            pts = [p for p in res["points"] if p["method"] == m and _ok(p)]
            if not pts:
                continue
            fam = pts[0]["family"]
            f = frontier(pts)
            handles[m], = ax.plot([p["wall_s"] for p in f], [p["error"] for p in f],
                                  styles[fam], marker=markers[fam], color=color[m],
                                  label=m, ms=4)
            ax.plot([p["wall_s"] for p in pts], [p["error"] for p in pts], markers[fam],
                    color=color[m], alpha=0.25, ms=3)
        s = res["summary"]
        ax.axhline(s["target"], color="0.5", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("warm wall time [s]")
        sp = s["interpolate"]["speedup_vs_pde"]
        ax.set_title(f"{res['title']}\nat E = {s['target']:g}: t(py-pde)/t(bcre-mol) = "
                     f"{_g(sp, '.2g')}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("mean absolute error of R and S at t_end")
    fig.legend(handles=list(handles.values()), loc="lower center", ncol=3, fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.03 + 0.035 * math.ceil(len(handles) / 3), 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small ladders (a few minutes)")
    ap.add_argument("--cases", default="default,stiff",
                    help=f"comma-separated, of: {', '.join(CASES)}")
    ap.add_argument("--target", type=float, default=TARGET)
    ap.add_argument("--no-pde", action="store_true", help="bcre-mol (and splitting) only")
    ap.add_argument("--out", default=os.path.join(HERE, "work_precision.json"))
    ap.add_argument("--plot", default=os.path.join(HERE, "work-precision.png"))
    args = ap.parse_args(argv)
    cases = [c for c in args.cases.split(",") if c]
    for c in cases:
        if c not in CASES:
            print(f"--cases: {c!r} is not one of {', '.join(CASES)}", file=sys.stderr)
            return 2
    studies = [study(c, args.quick, target=args.target, with_pde=not args.no_pde)
               for c in cases]
    for res in studies:
        print()
        print_study(res)
    with open(args.out, "w") as fh:
        json.dump(studies, fh, indent=1)
    plot(studies, args.plot)
    print(f"\nwrote {args.out} and {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
