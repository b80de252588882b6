#!/usr/bin/env python
"""bcre-mol benchmarks: wall time, steps, RHS/Jacobian evaluations, linear-solver
setups, peak memory and cell-steps per second for the default example at 10^3 .. 10^6
cells, the ``fig4-front`` and ``open-table`` examples, and the comparison ratios against
``scipy.integrate.solve_ivp(BDF)``, the splitting reference and py-pde.

    python benchmarks/run.py            # everything (tens of minutes on a shared 2-core box)
    python benchmarks/run.py --quick    # about two minutes: 10^3, 10^4 cells, small ratios

Every case runs in a fresh subprocess (peak RSS is that process's ``ru_maxrss``);
every ratio is measured side by side inside one subprocess.  Nothing here asserts on
time: the script prints a table, the goals with their measured values, and writes
``benchmarks/results.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

T_END = 1.0


# ---------------------------------------------------------------------------- helpers
def _rss_kb() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _config(example: str | None, overrides: dict):
    from bcre_mol.config import load_config

    if example and example != "avalanche":
        from bcre_mol.examples import load_example

        cfg = load_example(example)
    else:
        cfg = load_config(None)
    return cfg.with_overrides(overrides) if overrides else cfg


class _CvodeProbe:
    """CVODE's own counters (error-test, convergence and constraint failures, order),
    which scikit-sundae does not expose, read through ctypes from the solver memory.
    Diagnostics only: validated against the driver's step count, else dropped."""

    def __init__(self):
        self.solvers = []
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
                solver = original(*args, **kwargs)
                self.solvers.append(solver)
                return solver

            cv.CVODE = factory
        except Exception:  # pragma: no cover - diagnostics are optional
            self.lib = None

    def stats(self, steps: int) -> dict:
        if self.lib is None or not self.solvers:
            return {}
        try:
            ct = self.ctypes
            inner = self.solvers[-1]._CVODE__CVODE
            mem = ct.c_void_p(ct.c_void_p.from_address(id(inner) + 24).value)
            out = {}
            for name in ("NumSteps", "NumErrTestFails", "NumNonlinSolvIters",
                         "NumNonlinSolvConvFails", "NumLinSolvSetups", "NumJacEvals",
                         "NumConstraintFails"):
                v = ct.c_long(0)
                if getattr(self.lib, "CVodeGet" + name)(mem, ct.byref(v)) == 0:
                    out[name] = v.value
            q = ct.c_int(0)
            self.lib.CVodeGetLastOrder(mem, ct.byref(q))
            out["LastOrder"] = q.value
            if out.get("NumSteps") != steps:
                return {}
            return out
        except Exception:  # pragma: no cover
            return {}


# ---------------------------------------------------------------------------- workers
def job_mol(spec: dict) -> dict:
    """One run of the solver: ``spec = {example, overrides}``."""
    probe = _CvodeProbe()
    from bcre_mol.problem import build_problem
    from bcre_mol.simulation import solve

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
               linear_setups=res.linear_setups, build_s=w1 - w0, wall_s=w2 - w1,
               cpu_s=time.process_time() - c0, t_end=float(problem.t_out[-1] - problem.t_out[0]),
               rss_kb=rss, rss_baseline_kb=rss0,
               rss_per_cell_b=1024.0 * rss / cells,
               rss_increment_per_cell_b=1024.0 * (rss - rss0) / cells,
               cell_steps_per_s=cells * res.steps / max(w2 - w1, 1e-12))
    out["cvode"] = probe.stats(res.steps)
    return out


def job_scipy(spec: dict) -> dict:
    """bcre-mol and ``solve_ivp(BDF, jac_sparsity)`` on the same semi-discrete system."""
    import numpy as np
    from scipy.integrate import solve_ivp

    from bcre_mol.problem import build_problem
    from bcre_mol.simulation import solve

    cells = spec["cells"]
    cfg = _config(None, {"grid.cells": cells, "time.t_end": T_END, "time.outputs": 2})
    problem = build_problem(cfg)
    system = problem.system
    w0 = time.perf_counter()
    res = solve(problem)
    w_mol = time.perf_counter() - w0
    s = cfg["solver"]
    pattern = system.pattern()
    w0 = time.perf_counter()
    sol = solve_ivp(system, (problem.t_out[0], problem.t_out[-1]), problem.y0.copy(),
                    method="BDF", jac_sparsity=pattern, rtol=float(s["rtol"]),
                    atol=float(s["atol"]), t_eval=problem.t_out)
    w_sp = time.perf_counter() - w0
    n = system.n
    diff = float(np.abs(sol.y[:2 * n, -1] - res.y[-1][:2 * n]).sum() * problem.grid.dx)
    return dict(cells=cells, mol_wall_s=w_mol, mol_steps=res.steps, mol_rhs=res.rhs_evals,
                scipy_wall_s=w_sp, scipy_steps=int(sol.t.size and len(sol.t)),
                scipy_nfev=int(sol.nfev), scipy_njev=int(sol.njev), scipy_nlu=int(sol.nlu),
                scipy_status=int(sol.status), l1_difference=diff, ratio=w_sp / w_mol)


def _l1(a_R, a_S, b_R, b_S, dx) -> float:
    import numpy as np

    return float((np.abs(a_R - b_R).sum() + np.abs(a_S - b_S).sum()) * dx)


def _coarsen(u, factor):
    return u.reshape(-1, factor).mean(axis=1)


def job_split(spec: dict) -> dict:
    """Wall time at equal accuracy: the cheapest run of each method whose L1 error (R and
    S at ``t_end``) against a converged reference is <= ``target``."""
    import numpy as np

    from bcre_mol.simulation import simulate

    try:
        from validation.splitting import simulate as split_simulate
    except ImportError as exc:
        return {"skipped": f"validation.splitting not importable: {exc}"}
    t_end, target = spec["t_end"], spec["target"]
    ref_cells, ladder = spec["ref_cells"], spec["ladder"]
    base = {"time.t_end": t_end, "time.outputs": 2}
    cfg_ref = _config(None, {**base, "grid.cells": ref_cells, "solver.rtol": 1e-9,
                             "solver.atol": 1e-12})
    w0 = time.perf_counter()
    ref = simulate(cfg_ref)
    ref_wall = time.perf_counter() - w0
    Rr, Sr = ref.R.values[-1], ref.S.values[-1]
    runs = []
    best = {}
    for cells in ladder:
        f = ref_cells // cells
        dx = 10.0 / cells                     # the default example's domain is [0, 10]
        R0, S0 = _coarsen(Rr, f), _coarsen(Sr, f)
        cands = [("mol", {"solver.rtol": r}) for r in spec["mol_rtols"]]
        cands += [("split", {"dt": c * dx}) for c in spec["split_cfl"]]
        for method, opt in cands:
            if method in best and best[method]["cells"] < cells:
                continue
            over = {**base, "grid.cells": cells}
            try:
                w0 = time.perf_counter()
                if method == "mol":
                    ds = simulate(_config(None, {**over, **opt}))
                else:
                    ds = split_simulate(_config(None, over), opt["dt"])
                wall = time.perf_counter() - w0
                err = _l1(ds.R.values[-1], ds.S.values[-1], R0, S0, dx)
            except Exception as exc:  # a setting the method cannot run
                runs.append(dict(method=method, cells=cells, **opt, error=str(exc)[:200]))
                continue
            runs.append(dict(method=method, cells=cells, **opt, wall_s=wall, l1=err))
            if err <= target and (method not in best or wall < best[method]["wall_s"]):
                best[method] = dict(cells=cells, wall_s=wall, l1=err, **opt)
    out = dict(t_end=t_end, target=target, ref_cells=ref_cells, ref_wall_s=ref_wall,
               runs=runs, best=best)
    if "mol" in best and "split" in best:
        out["ratio"] = best["split"]["wall_s"] / best["mol"]["wall_s"]
    return out


def job_pde(spec: dict) -> dict:
    """py-pde's solvers (warm) against bcre-mol at the loosest rtol whose L1 error
    against its own converged solution (same grid) is <= 1e-4."""
    import numpy as np

    sys.path.insert(0, HERE)
    import pde_reference as pr

    if not pr.available():
        return {"skipped": "py-pde not installed (pip install -e .[benchmarks])"}
    from bcre_mol.problem import build_problem
    from bcre_mol.simulation import solve

    cells, kappa = spec["cells"], spec["kappa"]
    dx = 10.0 / cells
    over = {"grid.cells": cells, "time.t_end": T_END, "time.outputs": 2,
            "parameters.kappa": kappa}
    ref = solve(build_problem(_config(None, {**over, "solver.rtol": 1e-10,
                                              "solver.atol": 1e-13})))
    yref = ref.y[-1]
    ours = []
    chosen = None
    for rtol, atol in spec["mol_tols"]:
        pb = build_problem(_config(None, {**over, "solver.rtol": rtol, "solver.atol": atol}))
        solve(pb)                                 # warm (imports, first-call caches)
        pb = build_problem(_config(None, {**over, "solver.rtol": rtol, "solver.atol": atol}))
        w0 = time.perf_counter()
        r = solve(pb)
        wall = time.perf_counter() - w0
        err = float(np.abs(r.y[-1][:2 * cells] - yref[:2 * cells]).sum() * dx)
        ours.append(dict(rtol=rtol, atol=atol, wall_s=wall, steps=r.steps, l1=err))
        if err <= 1e-4 and chosen is None:
            chosen = ours[-1]
    theirs = pr.time_solvers(cells, kappa, T_END, repeats=2, budget_s=spec.get("budget_s", 60),
                             only=tuple(spec["solvers"]) if spec.get("solvers") else None)
    R_ref, S_ref = yref[0:2 * cells:2], yref[1:2 * cells:2]
    table = {}
    for label, e in theirs.items():
        table[label] = dict(wall_s=e["wall_s"], first_s=e["first_s"],
                            make_stepper_s=e["make_stepper_s"], steps=e["steps"],
                            l1_vs_mol_reference=_l1(e["R"], e["S"], R_ref, S_ref, dx))
    fastest = min(table, key=lambda k: table[k]["wall_s"])
    out = dict(cells=cells, kappa=kappa, mol=ours, mol_chosen=chosen, pde=table,
               pde_fastest=fastest)
    if chosen:
        out["ratio"] = table[fastest]["wall_s"] / chosen["wall_s"]
    return out


def job_cold(spec: dict) -> dict:
    """Fresh process to first result (the parent times the whole subprocess)."""
    if spec["which"] == "mol":
        from bcre_mol.simulation import simulate

        simulate(_config(None, {"grid.cells": spec["cells"], "time.t_end": T_END,
                                "time.outputs": 2}))
    else:
        sys.path.insert(0, HERE)
        import pde_reference as pr

        if not pr.available():
            return {"skipped": "py-pde not installed"}
        label, solver, options = pr.SOLVERS[1]
        stepper, state, _ = pr.make_stepper(spec["cells"], 0.0, solver, options)
        stepper(state.copy(), 0.0, T_END)
    return {"done": True}


JOBS = {"mol": job_mol, "scipy": job_scipy, "split": job_split, "pde": job_pde,
        "cold": job_cold}


def spawn(spec: dict, timeout: float) -> dict:
    """Run one job in a fresh interpreter; its JSON result (or an error/timeout)."""
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""),
               NUMBA_CACHE_DIR=os.environ.get("NUMBA_CACHE_DIR", "/nonexistent-numba-cache"))
    w0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker",
                            json.dumps(spec)], capture_output=True, text=True,
                           timeout=timeout, env=env, cwd=ROOT)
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
    print(" | ".join(f"{h:>12s}" if i else f"{h:<24s}" for i, h in enumerate(head)))
    for c in cases:
        r = c["result"]
        if "error" in r:
            print(f"{c['name']:<24s} | {r['error']}")
            continue
        cv = r.get("cvode", {})
        row = (c["name"], r["cells"], r["linear_solver"], _fmt(r["wall_s"]), r["steps"],
               r["rhs_evals"], r["jac_evals"], cv.get("NumLinSolvSetups", r["linear_setups"]),
               cv.get("NumNonlinSolvConvFails"), _fmt(r["rss_kb"] / 1024.0, ".0f"),
               _fmt(r["rss_per_cell_b"], ".0f"), _fmt(r["cell_steps_per_s"], ".3g"))
        print(" | ".join(f"{_fmt(x):>12s}" if i else f"{x:<24s}" for i, x in enumerate(row)))


def goals(res: dict) -> list[dict]:
    out = []
    sizes = {c["result"].get("cells"): c["result"] for c in res["cases"]
             if c["name"].startswith("avalanche") and "error" not in c["result"]
             and abs(c["result"].get("t_end", 0.0) - T_END) < 1e-12}
    short = [c["result"] for c in res["cases"] if c["name"].startswith("avalanche 1e6, t_end")
             and "error" not in c["result"]]
    sc = res.get("scipy", {})
    out.append(dict(goal=">= 10x faster than solve_ivp(BDF, jac_sparsity) at 10^4 cells",
                    value=sc.get("ratio"), met=(sc.get("ratio") or 0) >= 10 and
                    sc.get("cells") == 10_000,
                    detail=f"cells {sc.get('cells')}, bcre-mol {_fmt(sc.get('mol_wall_s'))} s, "
                           f"scipy {_fmt(sc.get('scipy_wall_s'))} s" if sc else "not run"))
    sp = res.get("split", {})
    out.append(dict(goal=">= 10x less wall time than the splitting reference at L1 <= 1e-4",
                    value=sp.get("ratio"), met=(sp.get("ratio") or 0) >= 10,
                    detail=(sp.get("skipped") or f"best {sp.get('best')}") if sp else "not run"))
    if 1_000 in sizes and 1_000_000 in sizes:
        ratio = sizes[1_000_000]["steps"] / sizes[1_000]["steps"]
        out.append(dict(goal="steps(10^6) <= 3 x steps(10^3)", value=ratio, met=ratio <= 3,
                        detail=f"{sizes[1_000_000]['steps']} vs {sizes[1_000]['steps']}"))
    else:
        big = max((n for n in sizes if n), default=None)
        if big and 1_000 in sizes:
            ratio = sizes[big]["steps"] / sizes[1_000]["steps"]
            out.append(dict(goal="steps(10^6) <= 3 x steps(10^3)", value=None, met=False,
                            detail=f"10^6 not run; steps({big}) / steps(1000) = {ratio:.2f}"))
    r6 = sizes.get(1_000_000)
    out.append(dict(goal="10^6 cells to t_end = 1 in < 60 s", value=r6 and r6["wall_s"],
                    met=bool(r6 and r6["success"] and r6["wall_s"] < 60),
                    detail="" if r6 else "10^6 not run (or failed / timed out)"))
    mem = r6 or (short[0] if short else None)
    out.append(dict(goal="peak memory <= 1 KB per cell at 10^6",
                    value=mem and mem["rss_per_cell_b"],
                    met=bool(mem and mem["rss_per_cell_b"] <= 1024),
                    detail=("" if r6 else "from the t_end = 0.01 run at 10^6" if mem
                            else "10^6 not run")))
    if short:
        s6 = short[0]
        out.append(dict(goal="(info) 10^6 cells, t_end 0.01: seconds per step",
                        value=s6["wall_s"] / max(s6["steps"], 1), met=None,
                        detail=f"{s6['steps']} steps, {s6['rhs_evals']} RHS in "
                               f"{s6['wall_s']:.1f} s"))
    for p in res.get("pde", []):
        lab = f"faster than py-pde's fastest at {p.get('cells')} cells, kappa {p.get('kappa')}"
        if "skipped" in p or "error" in p:
            out.append(dict(goal=lab, value=None, met=False,
                            detail=p.get("skipped") or p.get("error")))
            continue
        ch = p.get("mol_chosen") or {}
        out.append(dict(goal=lab, value=p.get("ratio"), met=(p.get("ratio") or 0) > 1,
                        detail=f"py-pde {p['pde_fastest']} {_fmt(p['pde'][p['pde_fastest']]['wall_s'])} s"
                               f" vs bcre-mol {_fmt(ch.get('wall_s'))} s at rtol {ch.get('rtol')}"
                               f" (L1 {_fmt(ch.get('l1'))})"))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short version (~2 minutes)")
    ap.add_argument("--out", default=os.path.join(HERE, "results.json"))
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--sizes", help="comma-separated cell counts of the default example")
    ap.add_argument("--timeout", type=float, default=1800.0,
                    help="seconds allowed for the 10^6-cell run (default 1800)")
    ap.add_argument("--skip", default="", help="comma-separated: scipy,split,pde,cold")
    args = ap.parse_args(argv)
    if args.worker:
        spec = json.loads(args.worker)
        print(json.dumps(JOBS[spec["job"]](spec)))
        return 0

    quick = args.quick
    sizes = ([int(s) for s in args.sizes.split(",")] if args.sizes else
             [1_000, 10_000] if quick else [1_000, 10_000, 100_000, 1_000_000])
    res: dict = {"quick": quick, "python": platform.python_version(),
                 "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                 "started": time.strftime("%Y-%m-%d %H:%M:%S"), "cases": []}
    t_start = time.perf_counter()

    cases = [(f"avalanche {n:.0e}".replace("+0", ""), None,
              {"grid.cells": n, "time.t_end": T_END, "time.outputs": 2},
              args.timeout if n >= 1_000_000 else 3600)
             for n in sizes]
    if not quick:
        # memory and cost per step at 10^6 even when the full run does not finish
        cases += [("avalanche 1e6, t_end 0.01", None,
                   {"grid.cells": 1_000_000, "time.t_end": 0.01, "time.outputs": 2}, 1800)]
        cases += [("fig4-front", "fig4-front", {}, 1200),
                  ("open-table (t_end 25)", "open-table", {}, 1200)]
    else:
        cases += [("fig4-front (t_end 0.5)", "fig4-front", {"time.t_end": 0.5}, 300)]
    for name, example, over, timeout in cases:
        r = spawn({"job": "mol", "example": example, "overrides": over}, timeout)
        res["cases"].append({"name": name, "example": example or "avalanche",
                             "overrides": over, "result": r})
        print(f"  ran {name}: {r.get('wall_s', r.get('error'))}", flush=True)

    skip = set(filter(None, args.skip.split(",")))
    sc_cells = 2_000 if quick else 10_000        # the goal is at 10^4; --quick shows 2000
    res["scipy"] = ({"skipped": "--skip"} if "scipy" in skip else
                    spawn({"job": "scipy", "cells": sc_cells}, 300 if quick else 1800))
    print(f"  ran scipy comparison: ratio {res['scipy'].get('ratio', res['scipy'].get('error'))}",
          flush=True)

    split_spec = ({"job": "split", "t_end": 0.5, "target": 1e-4, "ref_cells": 3200,
                   "ladder": [400, 800, 1600], "mol_rtols": [1e-5, 1e-6],
                   "split_cfl": [0.5, 0.2]} if quick else
                  {"job": "split", "t_end": 0.5, "target": 1e-4, "ref_cells": 6400,
                   "ladder": [400, 800, 1600, 3200], "mol_rtols": [1e-4, 1e-5, 1e-6],
                   "split_cfl": [0.5, 0.2, 0.1]})
    res["split"] = ({"skipped": "--skip"} if "split" in skip else
                    spawn(split_spec, 300 if quick else 3600))
    print(f"  ran splitting comparison: ratio {res['split'].get('ratio', res['split'].get('skipped', res['split'].get('error')))}",
          flush=True)

    res["pde"] = []
    mol_tols = [[1e-3, 1e-6], [1e-4, 1e-7], [1e-5, 1e-8], [1e-6, 1e-9], [1e-7, 1e-10]]
    for cells in ([] if "pde" in skip else [1_000] if quick else [1_000, 10_000]):
        for kappa in (0.0, 0.3):
            r = spawn({"job": "pde", "cells": cells, "kappa": kappa, "mol_tols": mol_tols,
                       "budget_s": 20 if quick else 120,
                       "solvers": ["runge-kutta adaptive"] if quick else None},
                      600 if quick else 3600)
            res["pde"].append(r)
            print(f"  ran py-pde comparison {cells} kappa {kappa}: ratio "
                  f"{r.get('ratio', r.get('skipped', r.get('error')))}", flush=True)
    cold = {}
    for which in (() if "cold" in skip else ("mol", "pde")):
        r = spawn({"job": "cold", "which": which, "cells": 1_000}, 600)
        cold[which] = r.get("process_s") if "error" not in r and "skipped" not in r else r
    res["cold_start_s"] = cold
    res["goals"] = goals(res)
    res["total_s"] = time.perf_counter() - t_start

    print()
    print_cases(res["cases"])
    print()
    sc = res["scipy"]
    if "ratio" in sc:
        print(f"scipy BDF at {sc['cells']} cells: bcre-mol {sc['mol_wall_s']:.2f} s "
              f"({sc['mol_steps']} steps), solve_ivp {sc['scipy_wall_s']:.2f} s "
              f"(nfev {sc['scipy_nfev']}, njev {sc['scipy_njev']}, nlu {sc['scipy_nlu']}); "
              f"ratio {sc['ratio']:.1f}; L1 difference {sc['l1_difference']:.2e}")
    sp = res["split"]
    if sp.get("best"):
        print(f"splitting at L1 <= {sp['target']:g} (t_end {sp['t_end']}, reference "
              f"{sp['ref_cells']} cells): best {json.dumps(sp['best'])}; ratio "
              f"{_fmt(sp.get('ratio'))}")
    for p in res["pde"]:
        if "pde" in p:
            ch = p.get("mol_chosen") or {}
            theirs = ", ".join(f"{k} {v['wall_s'] * 1e3:.1f} ms ({v['steps']} steps, "
                               f"L1 {v['l1_vs_mol_reference']:.1e})" for k, v in p["pde"].items())
            print(f"py-pde {p['cells']} cells kappa {p['kappa']}: {theirs}; bcre-mol "
                  f"{_fmt(ch.get('wall_s', 0) * 1e3)} ms at rtol {ch.get('rtol')} "
                  f"(L1 {_fmt(ch.get('l1'))}); ratio {_fmt(p.get('ratio'))}")
    print(f"cold start (fresh process to first result, 10^3 cells): {json.dumps(cold)}")
    print()
    for g in res["goals"]:
        mark = "INFO" if g["met"] is None else "MET" if g["met"] else "NOT MET"
        print(f"[{mark}] {g['goal']}: {_fmt(g['value'])}  {g['detail']}")
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1, default=float)
    print(f"\nwrote {args.out} ({res['total_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
