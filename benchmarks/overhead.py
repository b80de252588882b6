"""What a run costs beyond its integration: small runs, cold starts, many members.

    python benchmarks/overhead.py                  # everything, a few minutes
    python benchmarks/overhead.py --skip sweep     # without the 200-member sweep
    python benchmarks/overhead.py --repeat 3       # fewer fresh processes per row

1. **simulate() beyond its integrator**: the default example on ``--sim-cells`` cells
   (800), run ``--calls`` times in this process after a first call; each call's total
   wall time against the integrator's own (``wall_time_s`` of the result: the solver's
   creation and every step).  The difference is what the pipeline adds (config, memory
   check, building the problem, the Dataset); its parts are timed alone next to it.
   Goal: <= 2 ms.
2. **Cold starts**, each a fresh ``python`` process, best of ``--repeat``, with the
   compile cache warm (one untimed run fills it first): ``bcre-mol run`` of the default
   example on ``--run-cells`` cells (400) to the written file (goal <= 1.5 s),
   ``import bcre_mol`` (goal <= 0.8 s; and ``import bcre_mol; bcre_mol.simulate``, the
   name that loads the pipeline), ``bcre-mol --help`` (goal <= 0.5 s), ``bcre-mol
   examples``, and ``python -c pass`` (the interpreter alone).  The heavy packages that
   ``--help``, ``examples`` and ``example NAME`` import are listed: none is the goal.
3. **A sweep of many small members**: ``--members`` (200) members of ``--run-cells``
   cells on a warm ``LocalCluster`` of ``--workers`` (2) worker processes
   (:func:`bcre_mol.studies.sweep`, ``parameters.gamma`` varied).  The overhead per
   member is the worker time a member costs beyond its integration,
   ``(workers * wall - sum of the members' integrator times) / members``: scheduling,
   the pipeline in the worker, the Dataset's trip back, the summary.  Shown next to it:
   its part inside the worker (the member's own wall time minus its integrator's), the
   part after the tasks (the same members run as bare tasks, ``run_tasks``, against the
   whole sweep: the summary and the tree), and the same overhead in CPU seconds (this
   process, which holds the scheduler, and the workers, less the integrators' CPU
   time), which other jobs on a shared machine do not inflate.  Goal: <= 5 ms.

Prints a table and the goals, writes ``--out`` (JSON, default
``benchmarks/overhead.json``).  The machine is shared: the figures of one run are
measured side by side, best of several where they are short.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: packages that the light commands must not import (``--help``, ``examples``, ...)
HEAVY = ("xarray", "pandas", "numba", "sksundae", "scipy", "dask", "distributed",
         "matplotlib", "netCDF4")

_PROBE = """\
import json, sys
from bcre_mol.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
heavy = {heavy!r}
print(json.dumps(sorted(m for m in heavy if m in sys.modules)), file=sys.stderr)
"""


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _fresh(args: list[str], cwd: str, repeat: int) -> float:
    """Best wall time of ``python ARGS`` in a fresh process (its output discarded)."""
    def once():
        subprocess.run([sys.executable, *args], cwd=cwd, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return _best(once, repeat)


def _heavy_imports(command: list[str], cwd: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", _PROBE.format(heavy=HEAVY), *command],
                         cwd=cwd, capture_output=True, text=True, check=True)
    return json.loads(out.stderr.strip().splitlines()[-1])


def measure_simulate(cells: int, calls: int) -> dict:
    import bcre_mol
    from bcre_mol.pipeline.runner import solve, to_dataset
    from bcre_mol.pipeline.problem import build_problem
    from bcre_mol.pipeline.variants import check_memory

    cfg = bcre_mol.load_config(None).with_overrides({"grid.cells": cells})
    bcre_mol.simulate(cfg)                         # kernels, imports, first-call caches
    totals, integrator = [], []
    for _ in range(calls):
        start = time.perf_counter()
        ds = bcre_mol.simulate(cfg)
        totals.append(time.perf_counter() - start)
        integrator.append(float(ds.attrs["wall_time_s"]))
    beyond = [a - b for a, b in zip(totals, integrator)]
    problem = build_problem(cfg)
    result = solve(problem)
    parts = {
        "load_config": _best(lambda: bcre_mol.load_config(None).with_overrides(
            {"grid.cells": cells}), calls),
        "check_memory": _best(lambda: check_memory(cfg), calls),
        "build_problem": _best(lambda: build_problem(cfg), calls),
        "to_dataset": _best(lambda: to_dataset(problem, result), calls),
    }
    k = min(range(calls), key=totals.__getitem__)
    return {"cells": cells, "calls": calls, "total_best_s": totals[k],
            "integrator_of_best_s": integrator[k], "beyond_integrator_min_s": min(beyond),
            "beyond_integrator_median_s": statistics.median(beyond),
            "integrator_median_s": statistics.median(integrator), "parts_best_s": parts}


def measure_cold(cells: int, repeat: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        run = ["-m", "bcre_mol", "run", "--quiet", "--set", f"grid.cells={cells}",
               "-o", str(Path(tmp) / "out.nc")]
        subprocess.run([sys.executable, *run], cwd=tmp, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # the cache
        rows = {
            "python -c pass": _fresh(["-c", "pass"], tmp, repeat),
            "import bcre_mol": _fresh(["-c", "import bcre_mol"], tmp, repeat),
            "import bcre_mol; bcre_mol.simulate": _fresh(
                ["-c", "import bcre_mol; bcre_mol.simulate"], tmp, repeat),
            "bcre-mol --help": _fresh(["-m", "bcre_mol", "--help"], tmp, repeat),
            "bcre-mol examples": _fresh(["-m", "bcre_mol", "examples"], tmp, repeat),
            f"bcre-mol run ({cells} cells, to the file)": _fresh(run, tmp, repeat),
        }
        heavy = {" ".join(c): _heavy_imports(c, tmp)
                 for c in (["--help"], ["examples"], ["example", "avalanche"])}
    return {"repeat": repeat, "best_s": rows, "heavy_imports": heavy}


def _cpu() -> tuple[float, float]:
    """CPU seconds (user + system) of this process (client and scheduler) and of its
    children (the LocalCluster's nanny and worker processes)."""
    import psutil                          # a dependency of distributed

    here = psutil.Process()
    total = 0.0
    for child in here.children(recursive=True):
        try:
            t = child.cpu_times()
        except psutil.Error:
            continue
        total += t.user + t.system
    t = here.cpu_times()
    return t.user + t.system, total


def measure_sweep(cells: int, members: int, workers: int) -> dict:
    import numpy as np

    import bcre_mol
    from bcre_mol import studies

    key = "parameters.gamma"
    cfg = bcre_mol.load_config(None).with_overrides({"grid.cells": cells})
    values = [round(float(g), 6) for g in np.linspace(0.5, 2.0, members)]
    tasks = [(studies.run_member, (m.toml,))
             for m in studies.plan_sweep(cfg, {key: values}, False).members]
    with studies.cluster(workers) as client:
        studies.sweep(cfg, {key: values[:4 * workers]}, client=client, progress=False)
        here0, children0 = _cpu()
        start = time.perf_counter()
        result = studies.sweep(cfg, {key: values}, client=client, progress=False)
        wall = time.perf_counter() - start
        here1, children1 = _cpu()
        start = time.perf_counter()
        outcomes = [out for _, out in studies.run_tasks(client, tasks, progress=False)]
        wall_tasks = time.perf_counter() - start
    ds = result.dataset
    integ = np.asarray(ds.wall_time_s.values, float)
    member = np.asarray(ds.member_wall_time_s.values, float)
    member_cpu = np.asarray(ds.member_cpu_time_s.values, float)
    # the integrators' CPU time: their wall time at the share of a core each member had
    integ_cpu = float(np.sum(integ * np.minimum(member_cpu / member, 1.0)))
    cpu = (here1 - here0) + (children1 - children0)
    return {"cells": cells, "members": members, "workers": workers, "wall_s": wall,
            "tasks_only_wall_s": wall_tasks,
            "cpu_this_process_s": here1 - here0, "cpu_workers_s": children1 - children0,
            "integrator_sum_s": float(integ.sum()), "integrator_cpu_sum_s": integ_cpu,
            "member_in_worker_sum_s": float(member.sum()),
            "overhead_per_member_s": (workers * wall - float(integ.sum())) / members,
            "overhead_cpu_per_member_s": (cpu - integ_cpu) / members,
            "in_worker_beyond_integrator_per_member_s": float((member - integ).mean()),
            "summary_and_tree_per_member_s": workers * (wall - wall_tasks) / members,
            "ok": sum(o.status == "ok" for o in outcomes)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-cells", type=int, default=800)
    ap.add_argument("--calls", type=int, default=30)
    ap.add_argument("--run-cells", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--members", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip", default="", help="comma-separated: simulate,cold,sweep")
    ap.add_argument("--out", default=str(Path(__file__).with_name("overhead.json")))
    args = ap.parse_args(argv)
    skip = {s for s in args.skip.split(",") if s}

    results: dict = {"machine": {"cpu_count": os.cpu_count(),
                                 "python": platform.python_version(),
                                 "platform": platform.platform(),
                                 "load_average_start": os.getloadavg()}}
    if "simulate" not in skip:
        print("# simulate() in this process", file=sys.stderr)
        results["simulate"] = measure_simulate(args.sim_cells, args.calls)
    if "cold" not in skip:
        print("# cold starts (fresh processes)", file=sys.stderr)
        results["cold"] = measure_cold(args.run_cells, args.repeat)
    if "sweep" not in skip:
        print(f"# sweep of {args.members} members on {args.workers} workers",
              file=sys.stderr)
        results["sweep"] = measure_sweep(args.run_cells, args.members, args.workers)
    results["machine"]["load_average_end"] = os.getloadavg()

    ms = lambda s: f"{1e3 * s:.1f} ms"   # noqa: E731
    goals = []
    if "simulate" in results:
        s = results["simulate"]
        print(f"\n| simulate(), default example, {s['cells']} cells | best of "
              f"{s['calls']} |\n|---|---|")
        print(f"| total (the best call) | {ms(s['total_best_s'])} |")
        print(f"| its integrator (`wall_time_s`) | {ms(s['integrator_of_best_s'])} |")
        print(f"| beyond the integrator: least / median | "
              f"{ms(s['beyond_integrator_min_s'])} / "
              f"{ms(s['beyond_integrator_median_s'])} |")
        for name, value in s["parts_best_s"].items():
            print(f"| part alone: {name} | {ms(value)} |")
        goals.append(("simulate(): pipeline beyond the integrator <= 2 ms",
                      f"{ms(s['beyond_integrator_median_s'])} (median; least "
                      f"{ms(s['beyond_integrator_min_s'])})",
                      s["beyond_integrator_median_s"] <= 2e-3))
    if "cold" in results:
        c = results["cold"]
        print(f"\n| fresh process, warm compile cache | best of {c['repeat']} |\n|---|---|")
        for name, value in c["best_s"].items():
            print(f"| {name} | {value:.3f} s |")
        for command, heavy in c["heavy_imports"].items():
            print(f"| heavy imports of `bcre-mol {command}` | {', '.join(heavy) or 'none'} |")
        b = c["best_s"]
        run_row = next(k for k in b if k.startswith("bcre-mol run"))
        goals += [
            (f"{run_row} <= 1.5 s", f"{b[run_row]:.2f} s", b[run_row] <= 1.5),
            ("import bcre_mol <= 0.8 s", f"{b['import bcre_mol']:.2f} s (with "
             f"bcre_mol.simulate: {b['import bcre_mol; bcre_mol.simulate']:.2f} s)",
             b["import bcre_mol; bcre_mol.simulate"] <= 0.8),
            ("bcre-mol --help <= 0.5 s", f"{b['bcre-mol --help']:.2f} s",
             b["bcre-mol --help"] <= 0.5),
            ("--help, examples, example NAME import nothing heavy",
             "; ".join(f"{k}: {', '.join(v) or 'none'}"
                       for k, v in c["heavy_imports"].items()),
             not any(c["heavy_imports"].values())),
        ]
    if "sweep" in results:
        w = results["sweep"]
        print(f"\n| sweep, {w['members']} members of {w['cells']} cells, {w['workers']} "
              f"workers (warm cluster) | |\n|---|---|")
        print(f"| wall: the sweep / the same members as bare tasks | {w['wall_s']:.2f} s / "
              f"{w['tasks_only_wall_s']:.2f} s |")
        print(f"| CPU: this process (client, scheduler, summary) / the workers | "
              f"{w['cpu_this_process_s']:.2f} s / {w['cpu_workers_s']:.2f} s |")
        print(f"| the members' integrators: wall / CPU (at each member's share of a core) | "
              f"{w['integrator_sum_s']:.2f} s / {w['integrator_cpu_sum_s']:.2f} s |")
        print(f"| per member, in its worker beyond its integrator | "
              f"{ms(w['in_worker_beyond_integrator_per_member_s'])} |")
        print(f"| per member, the summary and tree after the tasks (x workers) | "
              f"{ms(w['summary_and_tree_per_member_s'])} |")
        print(f"| overhead per member: (workers x wall - integrators) / members | "
              f"{ms(w['overhead_per_member_s'])} |")
        print(f"| the same in CPU: (all CPU - integrators' CPU) / members | "
              f"{ms(w['overhead_cpu_per_member_s'])} |")
        goals.append(("sweep: overhead per member beyond its solve <= 5 ms",
                      f"{ms(w['overhead_per_member_s'])} (in CPU time "
                      f"{ms(w['overhead_cpu_per_member_s'])})",
                      w["overhead_per_member_s"] <= 5e-3))
    print("\n| goal | measured | met |\n|---|---|---|")
    for name, value, met in goals:
        print(f"| {name} | {value} | {'yes' if met else 'no'} |")
    results["goals_met"] = {name: bool(met) for name, _, met in goals}
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
