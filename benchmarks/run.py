#!/usr/bin/env python
"""bcre-mol benchmarks: the speed goals with their measured values, side by side.

    python benchmarks/run.py            # everything (an hour or more on a shared 2-core box)
    python benchmarks/run.py --quick    # a few minutes: 10^3, 10^4 cells, small ladders

What runs, each case in a fresh subprocess (peak RSS is that process's ``ru_maxrss``;
every ratio is measured side by side inside one subprocess):

- the size table: the default example (``avalanche``) at 10^3 ... 10^6 cells to
  ``t_end = 1`` (a 10^6-cell run to ``t_end = 0.01`` for memory and cost per step), the
  ``fig4-front`` and ``open-table`` examples: wall time, steps, RHS and Jacobian
  evaluations, linear-solver setups, CVODE's convergence failures, peak memory;
- the work-precision study (``work_precision.py``) on the default and the stiff case,
  with py-pde's solvers and the operator-splitting reference; its plot;
- the same first-order upwind scheme as py-pde on one grid (10^3 and 10^4 cells);
- ``scipy.integrate.solve_ivp(method="BDF", jac_sparsity=...)`` on the same
  semi-discrete system, first-order and default scheme;
- the cold start: ``bcre-mol run`` in a fresh process with an empty numba cache (the
  first run after an install) and again with that cache warm.

It prints the tables and the goals with their measured values and writes
``benchmarks/results.json`` and ``benchmarks/work-precision.png``.  Nothing here
asserts on time.  Every case first runs once on a small grid in its own process, so
compilation and first-call caches are not in the timings (the cold start measures
them).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for _p in (ROOT, HERE):
    if _p not in sys.path:
        sys.path.insert(0, _p)

T_END = 1.0

#: the schemes of the solve_ivp comparison
SCIPY_SCHEMES = (("first order (upwind1)", {"numerics.advection": "upwind1"}),
                 ("default scheme", {}))


# ---------------------------------------------------------------------------- helpers
def _rss_kb() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _config(example: str | None, overrides: dict):
    from bcre_mol.config.schema import load_config

    if example and example != "avalanche":
        from bcre_mol.examples import load_example

        cfg = load_example(example)
    else:
        cfg = load_config(None)
    return cfg.with_overrides(overrides) if overrides else cfg


class _CvodeProbe:
    """CVODE's own counters (error-test, convergence and constraint failures, order),
    which scikit-sundae does not expose, read through ctypes from the solver memory.
    Diagnostics only: validated against the driver's step count, else dropped.  The
    driver restarts CVODE when it lowers the BDF order: the counters of every solver
    are summed, and only the current one is kept alive (holding the earlier ones would
    add their memory to the peak RSS that the table reports)."""

    COUNTERS = ("NumSteps", "NumErrTestFails", "NumNonlinSolvIters",
                "NumNonlinSolvConvFails", "NumLinSolvSetups", "NumJacEvals",
                "NumConstraintFails")

    def __init__(self):
        self.solvers = []
        self.done = {}                  # counters of the solvers already replaced
        try:
            import ctypes
            import glob

            import sksundae
            import sksundae.cvode as cv

            libdir = os.path.join(os.path.dirname(sksundae.__file__), "..", "scikit_sundae.libs")
            self.lib = ctypes.CDLL(glob.glob(os.path.join(libdir, "libsundials_cvode-*.so*"))[0])
            self.ctypes = ctypes
            original = cv.CVODE

            def factory(*args, **kwargs):
                if self.solvers:        # a restart: keep its counts, let it go
                    for name, value in self._read(self.solvers.pop()).items():
                        if name != "LastOrder":
                            self.done[name] = self.done.get(name, 0) + value
                solver = original(*args, **kwargs)
                self.solvers.append(solver)
                return solver

            cv.CVODE = factory
        except Exception:  # pragma: no cover - diagnostics are optional
            self.lib = None

    def _read(self, solver) -> dict:
        ct = self.ctypes
        inner = solver._CVODE__CVODE
        mem = ct.c_void_p(ct.c_void_p.from_address(id(inner) + 24).value)
        out = {}
        for name in self.COUNTERS:
            v = ct.c_long(0)
            if getattr(self.lib, "CVodeGet" + name)(mem, ct.byref(v)) == 0:
                out[name] = v.value
        q = ct.c_int(0)
        self.lib.CVodeGetLastOrder(mem, ct.byref(q))
        out["LastOrder"] = q.value
        return out

    def stats(self, steps: int) -> dict:
        if self.lib is None or not self.solvers:
            return {}
        try:
            out = self._read(self.solvers[-1])
            for name, value in self.done.items():
                out[name] = out.get(name, 0) + value
            if out.get("NumSteps") != steps:
                return {}
            return out
        except Exception:  # pragma: no cover
            return {}


def _warm_up(example: str | None, overrides: dict) -> float:
    """One short run of the same config on 64 cells (compilation, first-call caches)."""
    from bcre_mol.pipeline.problem import build_problem
    from bcre_mol.pipeline.runner import solve

    cfg = _config(example, overrides)
    t0 = time.perf_counter()
    solve(build_problem(cfg.with_overrides({"grid.cells": 64, "time.outputs": 2,
                                            "time.t_end": 0.01 * cfg.time.t_end})))
    return time.perf_counter() - t0


# ---------------------------------------------------------------------------- workers
def job_mol(spec: dict) -> dict:
    """One run of the solver: ``spec = {example, overrides}``."""
    warm = _warm_up(spec.get("example"), spec.get("overrides", {}))
    probe = _CvodeProbe()
    from bcre_mol.pipeline.problem import build_problem
    from bcre_mol.pipeline.runner import solve

    rss0 = _rss_kb()
    cfg = _config(spec.get("example"), spec.get("overrides", {}))
    c0, w0 = time.process_time(), time.perf_counter()
    problem = build_problem(cfg)
    w1 = time.perf_counter()
    res = solve(problem)
    w2 = time.perf_counter()
    cells = problem.system.n
    rss = _rss_kb()
    out = dict(cells=cells, linear_solver=res.linear_solver, success=res.success,
               steps=res.steps, rhs_evals=res.rhs_evals, jac_evals=res.jac_evals,
               linear_setups=res.linear_setups, warmup_s=warm, build_s=w1 - w0,
               wall_s=w2 - w1, total_s=w2 - w0,
               cpu_s=time.process_time() - c0, t_end=float(problem.t_out[-1] - problem.t_out[0]),
               rss_kb=rss, rss_baseline_kb=rss0,
               rss_per_cell_b=1024.0 * rss / cells,
               rss_increment_per_cell_b=1024.0 * (rss - rss0) / cells,
               cell_steps_per_s=cells * res.steps / max(w2 - w1, 1e-12))
    out["cvode"] = probe.stats(res.steps)
    return out


def job_scipy(spec: dict) -> dict:
    """bcre-mol and ``solve_ivp(BDF, jac_sparsity)`` on the same semi-discrete system
    (one scheme: ``spec["overrides"]``), same rtol/atol and output times."""
    import numpy as np
    from scipy.integrate import solve_ivp

    from bcre_mol.pipeline.problem import build_problem
    from bcre_mol.pipeline.runner import solve

    cells = spec["cells"]
    over = {**spec.get("overrides", {}), "grid.cells": cells, "time.t_end": T_END,
            "time.outputs": 2}
    _warm_up(None, over)
    cfg = _config(None, over)
    w0 = time.perf_counter()
    problem = build_problem(cfg)
    res = solve(problem)
    w_mol = time.perf_counter() - w0
    system = problem.system
    s = cfg.solver
    pattern = system.pattern()
    system(problem.t_out[0], problem.y0.copy())      # its first call, outside the timing
    w0 = time.perf_counter()
    sol = solve_ivp(system, (problem.t_out[0], problem.t_out[-1]), problem.y0.copy(),
                    method="BDF", jac_sparsity=pattern, rtol=s.rtol,
                    atol=s.atol, t_eval=problem.t_out)
    w_sp = time.perf_counter() - w0
    n = system.n
    diff = float(np.abs(sol.y[:2 * n, -1] - res.y[-1][:2 * n]).mean())
    return dict(cells=cells, label=spec.get("label"), overrides=spec.get("overrides", {}),
                mol_wall_s=w_mol, mol_steps=res.steps, mol_rhs=res.rhs_evals,
                scipy_wall_s=w_sp, scipy_steps=int(len(sol.t)),
                scipy_nfev=int(sol.nfev), scipy_njev=int(sol.njev), scipy_nlu=int(sol.nlu),
                scipy_status=int(sol.status), mean_abs_difference=diff, ratio=w_sp / w_mol)


def job_wp(spec: dict) -> dict:
    """The work-precision study of one case (``work_precision.study``)."""
    import work_precision as wp

    return wp.study(spec["case"], spec["quick"], with_pde=spec.get("with_pde", True))


def job_same(spec: dict) -> dict:
    """The same first-order scheme as py-pde, one grid after the other in one process
    (``work_precision.same_scheme``): ``{str(cells): study}``."""
    import work_precision as wp

    return {str(n): wp.same_scheme(n, spec["quick"]) for n in spec["cells"]}


def job_pde_cold(spec: dict) -> dict:
    """py-pde's first result in a fresh process (the parent times the process)."""
    import pde_reference as pr

    if not pr.available():
        return {"skipped": "py-pde not installed"}
    label, solver, options = pr.SOLVERS[1]
    eq, state = pr.BCREPDE(), pr.initial_state(spec["cells"])
    stepper, obj = pr.make_stepper(eq, state, solver, options)
    stepper(state.copy(), 0.0, T_END)
    return {"done": True, "solver": label}


JOBS = {"mol": job_mol, "scipy": job_scipy, "wp": job_wp, "same": job_same,
        "pde_cold": job_pde_cold}


def _env(numba_cache: str | None) -> dict:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if numba_cache:
        env["NUMBA_CACHE_DIR"] = numba_cache
    return env


def spawn(spec: dict, timeout: float, numba_cache: str | None = None) -> dict:
    """Run one job in a fresh interpreter; its JSON result (or an error/timeout)."""
    w0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker",
                            json.dumps(spec)], capture_output=True, text=True,
                           timeout=timeout, env=_env(numba_cache), cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"error": f"timeout after {timeout:.0f} s", "process_s": timeout}
    wall = time.perf_counter() - w0
    lines = [ln for ln in p.stdout.strip().splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        return {"error": (p.stderr.strip().splitlines() or ["no output"])[-1][:300],
                "process_s": wall}
    out = json.loads(lines[-1])
    out["process_s"] = wall
    return out


def cold_start(timeout: float = 600.0) -> dict:
    """``bcre-mol run --quiet`` (the default example, written to a netCDF file) in a
    fresh process: first with an empty numba cache (``NUMBA_CACHE_DIR`` a new
    directory: the first run after an install), then twice with that cache warm."""
    tmp = tempfile.mkdtemp(prefix="bcre-bench-cold-")
    cache = os.path.join(tmp, "numba-cache")
    out = {}
    try:
        for label in ("empty_cache", "warm_cache", "warm_cache_again"):
            cmd = [sys.executable, "-m", "bcre_mol", "run", "--quiet", "-o",
                   os.path.join(tmp, f"{label}.nc")]
            w0 = time.perf_counter()
            try:
                p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                                   env=_env(cache), cwd=tmp)
            except subprocess.TimeoutExpired:
                out[label] = {"error": f"timeout after {timeout:.0f} s"}
                continue
            wall = time.perf_counter() - w0
            out[label] = {"process_s": wall, "returncode": p.returncode,
                          "stderr": p.stderr.strip().splitlines()[:3]}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    warm = [v["process_s"] for k, v in out.items() if k.startswith("warm")
            and v.get("returncode") == 0]
    out["warm_s"] = min(warm) if warm else None
    e = out.get("empty_cache", {})
    out["empty_s"] = e.get("process_s") if e.get("returncode") == 0 else None
    return out


# ---------------------------------------------------------------------------- report
def _fmt(v, spec=".3g"):
    if v is None:
        return "-"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def print_cases(cases: list[dict]) -> None:
    head = ("case", "cells", "lin", "wall s", "steps", "rhs", "jac", "setups", "conv f",
            "RSS MB", "B/cell", "cell-steps/s")
    print(" | ".join(f"{h:>12s}" if i else f"{h:<26s}" for i, h in enumerate(head)))
    for c in cases:
        r = c["result"]
        if "error" in r:
            print(f"{c['name']:<26s} | {r['error']}")
            continue
        cv = r.get("cvode", {})
        row = (c["name"], r["cells"], r["linear_solver"], _fmt(r["wall_s"]), r["steps"],
               r["rhs_evals"], r["jac_evals"], cv.get("NumLinSolvSetups", r["linear_setups"]),
               cv.get("NumNonlinSolvConvFails"), _fmt(r["rss_kb"] / 1024.0, ".0f"),
               _fmt(r["rss_per_cell_b"], ".0f"), _fmt(r["cell_steps_per_s"], ".3g"))
        print(" | ".join(f"{_fmt(x):>12s}" if i else f"{x:<26s}" for i, x in enumerate(row)))


def _goal(goal, value, met, detail="", unit="x"):
    return dict(goal=goal, value=value, unit=unit, met=met, detail=detail)


def _speedup(study: dict | None, goal: str, need: float, key: str = "speedup_vs_pde",
             other: str = "py-pde") -> dict:
    """A goal ``t(other) / t(bcre-mol) >= need`` at the study's target (interpolated
    along the frontiers; the cheapest run meeting the target in the detail)."""
    if not study or "error" in study or "summary" not in study:
        return _goal(goal, None, False, (study or {}).get("error", "not run"))
    s = study["summary"]
    v, c = s["interpolate"][key], s["cheapest"][key]
    mol, oth = s["interpolate"]["bcre-mol"], s["interpolate"][other]
    detail = (f"E = {s['target']:g}: {mol['method'] if mol else 'bcre-mol -'} "
              f"{_fmt(mol and mol['wall_s'] * 1e3)} ms, "
              f"{oth['method'] if oth else other + ' -'} {_fmt(oth and oth['wall_s'] * 1e3)}"
              f" ms (interpolated); cheapest run meeting E: {_fmt(c)}x")
    if study.get("skipped"):
        detail += "; skipped: " + ", ".join(study["skipped"])
    return _goal(goal, v, v is not None and v >= need, detail)


def goals(res: dict) -> list[dict]:
    """The goals of the speed work with their measured values (module doc)."""
    out = []
    wp = res.get("wp", {})
    out.append(_speedup(wp.get("default"), "work-precision, default case, error 1e-4: "
                        "at least as fast as py-pde's fastest", 1.0))
    out.append(_speedup(wp.get("stiff"), "work-precision, stiff case, error 1e-4: "
                        ">= 10x faster than py-pde's fastest", 10.0))
    for cells in (1_000, 10_000):
        same = res.get("same", {}).get(str(cells))
        g = _speedup(same, f"same first-order scheme as py-pde, {cells} cells: "
                     ">= 1x its fastest", 1.0)
        if same and same.get("agreement") is not None:
            g["detail"] += f"; systems agree to {same['agreement']:.1e}"
        out.append(g)
    for label, _ in SCIPY_SCHEMES:
        sc = res.get("scipy", {}).get(label) or {}
        cells = sc.get("cells")
        out.append(_goal(f">= 10x solve_ivp(BDF, jac_sparsity), 10^4 cells, {label}",
                         sc.get("ratio"), (sc.get("ratio") or 0) >= 10 and cells == 10_000,
                         (f"{cells} cells: bcre-mol {_fmt(sc.get('mol_wall_s'))} s, "
                          f"solve_ivp {_fmt(sc.get('scipy_wall_s'))} s, states differ by "
                          f"{_fmt(sc.get('mean_abs_difference'), '.1e')}") if "ratio" in sc
                         else sc.get("error", "not run")))
    sizes = {c["result"].get("cells"): c["result"] for c in res["cases"]
             if c["name"].startswith("avalanche") and "error" not in c["result"]
             and c["result"].get("success") and abs(c["result"].get("t_end", 0) - T_END) < 1e-12}
    if 1_000 in sizes and 1_000_000 in sizes:
        ratio = sizes[1_000_000]["steps"] / sizes[1_000]["steps"]
        out.append(_goal("steps(10^6) <= 1.5 x steps(10^3), default example", ratio,
                         ratio <= 1.5, f"{sizes[1_000_000]['steps']} vs {sizes[1_000]['steps']}"))
    else:
        big = max((n for n in sizes if n and n > 1_000), default=None)
        detail = "10^6 not run or not finished"
        if big and 1_000 in sizes:
            detail += (f"; steps({big}) / steps(1000) = "
                       f"{sizes[big]['steps'] / sizes[1_000]['steps']:.2f}")
        out.append(_goal("steps(10^6) <= 1.5 x steps(10^3), default example", None, False,
                         detail))
    r5 = sizes.get(100_000)
    out.append(_goal("10^5 cells to t_end = 1 in <= 5 s", r5 and r5["total_s"],
                     bool(r5 and r5["total_s"] <= 5), "" if r5 else "not run or not finished",
                     unit="s"))
    r6 = sizes.get(1_000_000)
    short = [c["result"] for c in res["cases"] if c["name"].startswith("avalanche 1e6, t_end")
             and "error" not in c["result"]]
    mem = r6 or (short[0] if short else None)
    out.append(_goal("10^6 cells to t_end = 1 in <= 30 s at <= 1 KB/cell peak",
                     r6 and r6["total_s"],
                     bool(r6 and r6["total_s"] <= 30 and r6["rss_per_cell_b"] <= 1024),
                     (f"peak {mem['rss_per_cell_b']:.0f} B/cell"
                      + ("" if r6 else " (from the t_end = 0.01 run); 10^6 to t_end = 1 "
                         "not run or not finished")) if mem else "not run", unit="s"))
    out.append(_speedup(wp.get("default"), ">= 10x less wall time than the splitting "
                        "reference at equal accuracy (error 1e-4)", 10.0,
                        key="speedup_vs_split", other="splitting"))
    cold = res.get("cold_start") or {}
    out.append(_goal("cold start: fresh process, warm numba cache, to first result "
                     "<= 1.5 s", cold.get("warm_s"),
                     cold.get("warm_s") is not None and cold["warm_s"] <= 1.5,
                     "bcre-mol run --quiet, the default example" if cold else "not run",
                     unit="s"))
    e = cold.get("empty_cache", {})
    out.append(_goal("first run after an install (empty numba cache) <= 20 s",
                     cold.get("empty_s"), cold.get("empty_s") is not None
                     and cold["empty_s"] <= 20,
                     ("stderr: " + " / ".join(e.get("stderr") or ["(nothing)"]))[:160]
                     if cold else "not run", unit="s"))
    return out


def print_goals(gs: list[dict]) -> None:
    print("Goals (ratios measured side by side in this run; seconds are this machine's)")
    for g in gs:
        mark = "INFO" if g["met"] is None else "MET" if g["met"] else "NOT MET"
        val = "-" if g["value"] is None else f"{g['value']:.3g}{' s' if g['unit'] == 's' else 'x'}"
        print(f"  [{mark:7s}] {g['goal']}: {val}")
        if g["detail"]:
            print(f"            {g['detail']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short version (a few minutes)")
    ap.add_argument("--out", default=os.path.join(HERE, "results.json"))
    ap.add_argument("--plot", default=os.path.join(HERE, "work-precision.png"),
                    help="the work-precision plot (PNG)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--sizes", help="comma-separated cell counts of the default example")
    ap.add_argument("--timeout", type=float, default=1800.0,
                    help="seconds allowed for each of the 10^5 and 10^6-cell runs "
                         "(default 1800)")
    ap.add_argument("--skip", default="",
                    help="comma-separated: cases,scipy,wp,same,cold,pde-cold")
    args = ap.parse_args(argv)
    if args.worker:
        spec = json.loads(args.worker)
        print(json.dumps(JOBS[spec["job"]](spec), default=float))
        return 0
    skip = set(filter(None, args.skip.split(",")))
    bad = skip - {"cases", "scipy", "wp", "same", "cold", "pde-cold"}
    if bad:
        print(f"--skip: {', '.join(sorted(bad))}: allowed cases, scipy, wp, same, cold, "
              f"pde-cold", file=sys.stderr)
        return 2

    quick = args.quick
    sizes = ([int(s) for s in args.sizes.split(",")] if args.sizes else
             [1_000, 10_000] if quick else [1_000, 10_000, 100_000, 1_000_000])
    res: dict = {"quick": quick, "python": platform.python_version(),
                 "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                 "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                 "load_average_at_start": os.getloadavg(), "cases": []}
    t_start = time.perf_counter()

    # the cold start first: it needs its own empty cache; the rest shares one cache
    res["cold_start"] = {} if "cold" in skip else cold_start()
    if res["cold_start"]:
        print(f"  cold start: empty cache {_fmt(res['cold_start']['empty_s'])} s, warm "
              f"{_fmt(res['cold_start']['warm_s'])} s", flush=True)
    own_cache = None if os.environ.get("NUMBA_CACHE_DIR") else tempfile.mkdtemp(
        prefix="bcre-bench-numba-")
    cache = own_cache or os.environ["NUMBA_CACHE_DIR"]
    try:
        _run_all(args, res, quick, sizes, skip, cache)
    finally:
        if own_cache:
            shutil.rmtree(own_cache, ignore_errors=True)
    res["goals"] = goals(res)
    res["total_s"] = time.perf_counter() - t_start
    _report(res)
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1, default=float)
    print(f"\nwrote {args.out} ({res['total_s']:.0f} s)")
    return 0


def _run_all(args, res, quick, sizes, skip, cache) -> None:
    cases = [(f"avalanche {n:.0e}".replace("+0", ""), None,
              {"grid.cells": n, "time.t_end": T_END, "time.outputs": 2},
              args.timeout if n >= 100_000 else 3600)
             for n in ([] if "cases" in skip else sizes)]
    if "cases" not in skip and not quick:
        # memory and cost per step at 10^6 even when the full run does not finish
        cases += [("avalanche 1e6, t_end 0.01", None,
                   {"grid.cells": 1_000_000, "time.t_end": 0.01, "time.outputs": 2}, 1800)]
        cases += [("fig4-front", "fig4-front", {}, 1200),
                  ("open-table (t_end 25)", "open-table", {}, 1200)]
    elif "cases" not in skip:
        cases += [("fig4-front (t_end 0.5)", "fig4-front", {"time.t_end": 0.5}, 300)]
    for name, example, over, timeout in cases:
        r = spawn({"job": "mol", "example": example, "overrides": over}, timeout, cache)
        res["cases"].append({"name": name, "example": example or "avalanche",
                             "overrides": over, "result": r})
        print(f"  ran {name}: {r.get('wall_s', r.get('error'))}", flush=True)

    res["wp"] = {}
    for case in ([] if "wp" in skip else ["default", "stiff"]):
        r = spawn({"job": "wp", "case": case, "quick": quick}, 3600 if quick else 14400,
                  cache)
        res["wp"][case] = r
        sp = (r.get("summary") or {}).get("interpolate", {}).get("speedup_vs_pde")
        print(f"  ran work-precision {case}: speed-up vs py-pde {_fmt(sp)}"
              f"{' ' + r['error'] if 'error' in r else ''}", flush=True)
    studies = [res["wp"][c] for c in ("default", "stiff") if "points" in res["wp"].get(c, {})]
    if studies and args.plot:
        import work_precision as wp

        res["plot"] = os.path.relpath(wp.plot(studies, args.plot), ROOT)

    res["same"] = {}
    if "same" not in skip:
        r = spawn({"job": "same", "cells": [1_000, 10_000], "quick": quick},
                  1800 if quick else 7200, cache)
        process_s = r.pop("process_s", None)
        res["same"] = ({n: {"error": r["error"]} for n in ("1000", "10000")} if "error" in r
                       else r)
        res["same_process_s"] = process_s
        for cells, v in res["same"].items():
            sp = (v.get("summary") or {}).get("interpolate", {}).get("speedup_vs_pde")
            print(f"  ran same scheme {cells}: speed-up vs py-pde {_fmt(sp)}"
                  f"{' ' + v['error'] if 'error' in v else ''}", flush=True)

    res["scipy"] = {}
    sc_cells = 2_000 if quick else 10_000        # the goal is at 10^4; --quick shows 2000
    for label, over in ([] if "scipy" in skip else SCIPY_SCHEMES):
        r = spawn({"job": "scipy", "cells": sc_cells, "label": label, "overrides": over},
                  600 if quick else 3600, cache)
        res["scipy"][label] = r
        print(f"  ran scipy comparison, {label}: ratio {r.get('ratio', r.get('error'))}",
              flush=True)

    if "pde-cold" not in skip and not quick:
        r = spawn({"job": "pde_cold", "cells": 1_000}, 600, None)
        res["pde_cold_start_s"] = r.get("process_s") if "done" in r else r


def _report(res: dict) -> None:
    import work_precision as wp

    print()
    print_cases(res["cases"])
    for case in ("default", "stiff"):
        if "points" in res["wp"].get(case, {}):
            print()
            wp.print_study(res["wp"][case])
    for cells, r in res["same"].items():
        if "points" in r:
            print()
            wp.print_study(r)
    print()
    for label, sc in res["scipy"].items():
        if "ratio" in sc:
            print(f"solve_ivp BDF, {label}, {sc['cells']} cells: bcre-mol "
                  f"{sc['mol_wall_s']:.2f} s ({sc['mol_steps']} steps), solve_ivp "
                  f"{sc['scipy_wall_s']:.2f} s (nfev {sc['scipy_nfev']}, njev "
                  f"{sc['scipy_njev']}, nlu {sc['scipy_nlu']}); ratio {sc['ratio']:.1f}; "
                  f"states differ by {sc['mean_abs_difference']:.1e}")
    cold = res.get("cold_start") or {}
    if cold:
        print(f"cold start (bcre-mol run --quiet, fresh process): empty numba cache "
              f"{_fmt(cold.get('empty_s'))} s, warm cache {_fmt(cold.get('warm_s'))} s")
    if "pde_cold_start_s" in res:
        print(f"py-pde, fresh process to its first result (Runge-Kutta, 10^3 cells, "
              f"numba compilation): {_fmt(res['pde_cold_start_s'])} s")
    print()
    print_goals(res["goals"])


if __name__ == "__main__":
    sys.exit(main())
