"""The table of sizes of a surface: steps, wall time, cost per cell and step and peak
memory of the Hadeler-Kuttler pile from 64^2 to 512^2 cells, each size in a fresh
process, with the line relaxation (the default) and the sparse LU side by side where
the LU is affordable.

The problem is that of ``benchmarks/surfaces.py`` (uniform rain on the unit square,
``exchange = "bcre"``, ``velocity = "descent"``, every edge an outflow at ``S = 0``, to
``t = 20``).  Each run is a child process that imports the package, warms the kernels
up on a short run, records its resident memory (the *baseline*: interpreter, numpy,
scipy, numba, netCDF4, the compiled kernels), then runs the pile and records its peak
resident memory.  ``memory per cell`` is ``(peak - baseline) / cells``; the peak over
all cells is printed as well.  The step statistics of ``surfaces.step_statistics`` (the
largest step, the steps after ``t = 10``, when the pile is at rest) tell a step set by
accuracy (it grows to ~1, a handful of late steps) from one frozen at its transient
size (hundreds of late steps).

    python benchmarks/surface_sizes.py --sizes 64,128,256,512 --lu-sizes 64,128 -o benchmarks/surface_sizes.json
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

from surfaces import exact_steady_state, hk_config, step_statistics


def rss_now_kb() -> int:
    """The current resident set size (kB), from /proc."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def child(n: int, preconditioner: str, kappa: float, rtol: float) -> dict:
    """One run in this process (the parent starts a fresh one per row)."""
    import numpy as np

    from bcre_mol.pipeline.runner import run

    run(hk_config(8, t_end=1e-3, kappa=kappa, preconditioner=preconditioner), notify=None)
    baseline = rss_now_kb()
    times: list[float] = []
    start = time.perf_counter()
    ds = run(hk_config(n, kappa=kappa, rtol=rtol, preconditioner=preconditioner),
             notify=None, progress=lambda t, steps: times.append(t))
    wall = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    Se, Re = exact_steady_state(n)
    steps = int(ds.attrs["steps"])
    return dict(n=n, preconditioner=ds.attrs["preconditioner"], kappa=kappa, rtol=rtol,
                steps=steps, wall_s=wall, rhs_evals=int(ds.attrs["rhs_evals"]),
                preconditioner_solves=int(ds.attrs["preconditioner_solves"]),
                linear_setups=int(ds.attrs["linear_setups"]),
                us_per_cell_step=1e6 * wall / (steps * n * n),
                err_S=float(np.abs(ds.S.values[-1] - Se).mean()),
                err_R=float(np.abs(ds.R.values[-1] - Re).mean()),
                baseline_MB=baseline / 1e3, peak_MB=peak / 1e3,
                bytes_per_cell=1e3 * (peak - baseline) / (n * n),
                bytes_per_cell_total=1e3 * peak / (n * n),
                mass_error=float(np.abs(ds.mass_error).max()),
                **step_statistics(times, float(ds.t.values[0]), float(ds.t.values[-1])))


def spawn(n: int, preconditioner: str, kappa: float, rtol: float) -> dict:
    cmd = [sys.executable, __file__, "--child", str(n), preconditioner, repr(kappa),
           repr(rtol)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True,
                         env=os.environ | {"BCRE_MOL_COMPILE_NOTICE": "0"})
    return json.loads(out.stdout.strip().splitlines()[-1])


def table(rows: list[dict]) -> str:
    head = ("| cells | preconditioner | steps | largest step | late steps | wall s | us per "
            "cell and step | solves per step | err S | err R | memory per cell (B) | peak MB "
            "|\n|---|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        lines.append(f"| {r['n']}^2 | {r['preconditioner']} | {r['steps']} | "
                     f"{r.get('h_max', float('nan')):.3g} | {r.get('steps_late', '')} | "
                     f"{r['wall_s']:.3g} | {r['us_per_cell_step']:.2f} | "
                     f"{r['preconditioner_solves'] / r['steps']:.2f} | {r['err_S']:.3g} | "
                     f"{r['err_R']:.3g} | {r['bytes_per_cell']:.0f} | {r['peak_MB']:.0f} |")
    return "\n".join(lines)


def summary(rows: list[dict]) -> list[str]:
    """The ratios the goals are about, from rows of one run."""
    out = []
    lines = sorted((r for r in rows if r["preconditioner"] == "lines"), key=lambda r: r["n"])
    lu = {r["n"]: r for r in rows if r["preconditioner"] == "lu"}
    for r in lines:
        if r["n"] in lu:
            out.append(f"{r['n']}^2: lu / lines wall time {lu[r['n']]['wall_s'] / r['wall_s']:.2f}x "
                       f"(steps {lu[r['n']]['steps']} / {r['steps']})")
    if len(lines) >= 2:
        a, b = lines[0], lines[-1]
        out.append(f"cost per cell and step {b['n']}^2 / {a['n']}^2: "
                   f"{b['us_per_cell_step'] / a['us_per_cell_step']:.2f}x")
        for p, q in zip(lines, lines[1:]):
            out.append(f"steps {p['n']}^2 -> {q['n']}^2 grow like nx^"
                       f"{math.log(q['steps'] / p['steps']) / math.log(q['n'] / p['n']):.2f}")
        out.append(f"memory at {b['n']}^2: {b['bytes_per_cell']:.0f} B per cell above the "
                   f"baseline of {b['baseline_MB']:.0f} MB, {b['bytes_per_cell_total']:.0f} B "
                   f"per cell in all")
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        n, pre, kappa, rtol = int(argv[1]), argv[2], float(argv[3]), float(argv[4])
        print(json.dumps(child(n, pre, kappa, rtol)))
        return 0
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="64,128,256", help="cells per side (line relaxation)")
    p.add_argument("--lu-sizes", default="64,128", help="cells per side for the sparse LU")
    p.add_argument("--kappa", type=float, default=0.0)
    p.add_argument("--rtol", type=float, default=1e-5)
    p.add_argument("-o", "--output", default=None)
    a = p.parse_args(argv)
    rows = []
    sizes = [int(v) for v in a.sizes.split(",") if v]
    lu_sizes = {int(v) for v in a.lu_sizes.split(",") if v}
    for n in sizes:
        kinds = ("lines", "lu") if n in lu_sizes else ("lines",)
        for kind in kinds:
            row = spawn(n, kind, a.kappa, a.rtol)
            rows.append(row)
            print(json.dumps(row), flush=True)
    print(table(rows))
    for line in summary(rows):
        print(line)
    if a.output:
        Path(a.output).write_text(json.dumps({"kappa": a.kappa, "rtol": a.rtol, "rows": rows},
                                             indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
