"""The surface kernels one at a time: nanoseconds per cell of the right-hand side (MUSCL,
and first-order upwind: the twin whose Jacobian preconditions GMRES, on the unit square
and on the round table), of the first-order Jacobian (the cell kernel, the row of
``Q_out`` and the CSC assembly, all of :meth:`SurfaceSystem.jacobian`), and nanoseconds
per unknown of one line-relaxation solve (four line sweeps), at 128^2 ... 512^2 cells.
"Per cell" counts the cells on the table (on the round table 64 % of the grid's); a line
solve runs over every unknown of the grid.

The yardstick is the hand-written explicit scheme of ``benchmarks/surfaces.py``: one
Euler stage of it (``_stage``: first-order upwind fluxes, the Rouy-Tourin ``|grad S|``,
the exchange and the stage update in one pass, numba, vectorised) on the same state of
the square, in ns per cell; a second table gives each right-hand side over it.

The system is the Hadeler-Kuttler pile of ``benchmarks/surfaces.py`` (``exchange =
"bcre"``, ``velocity = "descent"``, rain, outflow edges with ``S`` fixed at 0), its state
the exact steady state (on the table: the cone ``S = tan_theta_r (0.45 - r)``, ``R = f r
/ (2 tan_theta_r)``) with a little noise, so that every face and cell takes its general
branch.  Each figure is the least of ``--repeats`` calls (the machine is shared; the
least is the kernel's own cost).  Every size runs in a fresh process.

``--against DIR`` measures another checkout of the package (its root: the folder that
holds ``bcre_mol``) side by side: for every size the two trees' processes run in turn,
``--rounds`` times, and each figure is the least over the rounds; the table then has a
column per tree and their ratio.

    python benchmarks/surface_kernels.py --sizes 128,256,512 -o benchmarks/surface_kernels.json
    python benchmarks/surface_kernels.py --against ../main-checkout --rounds 3

Measured (``--against`` the kernels before the planned paths, ``--rounds 3``, on two
shared cores; ns per cell, before -> after, 128^2 / 256^2 / 512^2):

* rhs MUSCL, square: 225 -> 157, 186 -> 105, 171 -> 83 (1.4x, 1.8x, 2.1x); round
  table: 260 -> 199, 210 -> 133, 190 -> 103 (1.3x, 1.6x, 1.8x);
* rhs upwind1, square: 190 -> 146, 149 -> 94, 134 -> 72 (1.3x, 1.6x, 1.9x);
* first-order Jacobian, square: 2950 -> 441, 2840 -> 396, 3030 -> 420 (6.7x to 7.2x);
  round table 5.5x to 6.3x; the line solve unchanged (150-170 ns per unknown);
* the explicit stage: 8.2-9.0 ns per cell; the rhs over it, after: MUSCL 18.8x,
  12.8x, 9.2x on the square (11.5x on the round table at 512^2), upwind1 17.5x, 11.5x,
  8.0x.  The explicit stage is one vectorised pass of a fixed first-order scheme; the
  right-hand side reads its faces' and cells' paths, limiters and laws at run time and
  keeps the rim's and the domain edges' windows.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from surfaces import A, F, _stage, exact_steady_state, hk_config

#: the round table of ``bcre_mol/examples/round-table.toml``
ROUND_TABLE = "(x - 0.5)**2 + (y - 0.5)**2 < 0.2025"
RADIUS = 0.45
#: the figures of one size, in table order: (key, label)
FIGURES = (("rhs_square", "rhs MUSCL, square (ns/cell)"),
           ("rhs_table", "rhs MUSCL, round table (ns/cell)"),
           ("rhs1_square", "rhs upwind1, square (ns/cell)"),
           ("rhs1_table", "rhs upwind1, round table (ns/cell)"),
           ("explicit_square", "explicit stage, square (ns/cell)"),
           ("jac1_square", "first-order Jacobian, square (ns/cell)"),
           ("jac1_table", "first-order Jacobian, round table (ns/cell)"),
           ("lines_square", "line relaxation solve, square (ns/unknown)"),
           ("lines_table", "line relaxation solve, round table (ns/unknown)"))
GAMMA = 0.05            # the step's gamma of I - gamma J: a step of a few CFL numbers


def pile_state(system, table: bool, seed: int = 0):
    """The steady pile (module doc) with 1 % noise, packed for ``system``."""
    import numpy as np

    n = system.nx
    rng = np.random.default_rng(seed)
    if table:
        X, Y = system.grid.mesh()
        r = np.hypot(X - 0.5, Y - 0.5)
        S, R = A * np.maximum(RADIUS - r, 0.0), F * r / (2 * A)
    else:
        S, R = exact_steady_state(n)
    on = system.grid.on_table
    S = np.where(on, S * (1 + 0.01 * rng.random(S.shape)), 0.0)
    R = np.where(on, (R + 0.01) * (1 + 0.01 * rng.random(R.shape)), 0.0)
    system.set_reference({"S": S})
    return system.pack({"R": R, "S": S})


def build(n: int, table: bool):
    """The MUSCL system of the pile on ``n^2`` cells and its first-order twin."""
    from bcre_mol.config.schema import load_config
    from bcre_mol.pipeline.surface import build_surface_system, surface_grid

    raw = hk_config(n)
    if table:
        raw["grid"]["table"] = ROUND_TABLE
    cfg = load_config(raw)
    system = build_surface_system(cfg, surface_grid(cfg))
    return system


def least(fn, repeats: int) -> float:
    """The least wall time of ``repeats`` calls of ``fn`` (s)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def explicit_stage(system, y, repeats: int) -> float:
    """The least time of one Euler stage of the hand-written scheme (module doc) on the
    state ``y`` of the square (s)."""
    import numpy as np

    f = system.fields(y)
    S, R = np.pad(f["S"], 1), np.pad(f["R"], 1)
    S1, R1 = np.zeros_like(S), np.zeros_like(R)
    dx = 1.0 / system.nx
    _stage(S, R, S, R, 0.0, 1e-4, S1, R1, dx, 0.0)
    return least(lambda: _stage(S, R, S, R, 0.0, 1e-4, S1, R1, dx, 0.0), repeats)


def measure(n: int, table: bool, repeats: int) -> dict:
    """The kernels' costs on one grid (module doc), in ns per cell or unknown."""
    import numpy as np

    system = build(n, table)
    y = pile_state(system, table)
    ydot = np.empty_like(y)
    rhs = system.kernel_call()
    twin = system.preconditioner_system()
    rhs1 = twin.kernel_call()
    JJ = np.zeros(twin.assembler.nnz)
    relax = twin.line_relaxation()
    rhs(0.0, y, ydot)
    rhs1(0.0, y, ydot)
    twin.jacobian(0.0, y, JJ)
    relax.setup(JJ, GAMMA)
    r = np.ascontiguousarray(ydot)
    z = np.empty_like(r)
    relax.solve(r, z)
    cells = int(system.grid.on_table.sum())
    unknowns = relax.ncn
    out = {"rhs": 1e9 * least(lambda: rhs(0.0, y, ydot), repeats) / cells,
           "rhs1": 1e9 * least(lambda: rhs1(0.0, y, ydot), repeats) / cells,
           "jac1": 1e9 * least(lambda: twin.jacobian(0.0, y, JJ), repeats) / cells,
           "lines": 1e9 * least(lambda: relax.solve(r, z), repeats) / unknowns}
    if not table:
        out["explicit"] = 1e9 * explicit_stage(system, y, repeats) / cells
    return out


def child(n: int, repeats: int) -> dict:
    """Every figure of one size (this process; the parent starts one per size)."""
    for table in (False, True):                 # compile or load, on a small grid
        measure(16, table, 1)
    out = {"n": n}
    for table in (False, True):
        shape = "table" if table else "square"
        for key, value in measure(n, table, repeats).items():
            out[f"{key}_{shape}"] = value
    return out


def spawn(root: str, n: int, repeats: int) -> dict:
    """:func:`child` in a fresh process that imports the package from ``root``."""
    env = os.environ | {"PYTHONPATH": str(root), "BCRE_MOL_COMPILE_NOTICE": "0"}
    cmd = [sys.executable, __file__, "--child", str(n), str(repeats)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env,
                         cwd=os.path.dirname(os.path.abspath(__file__)))
    return json.loads(out.stdout.strip().splitlines()[-1])


def merge(rows: list[dict]) -> dict:
    """The least of each figure over rows of one size."""
    out = dict(rows[0])
    for row in rows[1:]:
        for key, _ in FIGURES:
            out[key] = min(out[key], row[key])
    return out


def table(results: dict[str, list[dict]]) -> str:
    """A markdown table: a row per figure and size, a column per tree (and, with two,
    the ratio of the first to the second)."""
    names = list(results)
    head = "| kernel | cells | " + " | ".join(names)
    rule = "|---|---|" + "---|" * len(names)
    if len(names) == 2:
        head += f" | {names[0]} / {names[1]}"
        rule += "---|"
    lines = [head + " |", rule]
    sizes = [r["n"] for r in results[names[0]]]
    for key, label in FIGURES:
        for k, n in enumerate(sizes):
            vals = [results[name][k][key] for name in names]
            cells = " | ".join(f"{v:.3g}" for v in vals)
            if len(names) == 2:
                cells += f" | {vals[0] / vals[1]:.2f}x"
            lines.append(f"| {label} | {n}^2 | {cells} |")
    return "\n".join(lines)


def explicit_table(results: dict[str, list[dict]]) -> str:
    """A markdown table of each right-hand side over the explicit stage of the same
    process (module doc): a row per right-hand side and size, a column per tree."""
    names = list(results)
    lines = ["| rhs / explicit stage | cells | " + " | ".join(names) + " |",
             "|---|---|" + "---|" * len(names)]
    sizes = [r["n"] for r in results[names[0]]]
    for key, label in FIGURES[:4]:
        for k, n in enumerate(sizes):
            vals = [results[name][k][key] / results[name][k]["explicit_square"]
                    for name in names]
            cells = " | ".join(f"{v:.2f}x" for v in vals)
            lines.append(f"| {label.split(' (')[0]} | {n}^2 | {cells} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        print(json.dumps(child(int(argv[1]), int(argv[2]))))
        return 0
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="128,256,512", help="cells per side")
    p.add_argument("--repeats", type=int, default=7, help="calls per figure (the least)")
    p.add_argument("--rounds", type=int, default=1, help="processes per size and tree")
    p.add_argument("--against", default=None, help="another checkout's root, side by side")
    p.add_argument("-o", "--output", default=None)
    a = p.parse_args(argv)
    sizes = [int(v) for v in a.sizes.split(",") if v]
    here = Path(__file__).resolve().parent.parent
    trees = {"this": str(here)}
    if a.against:
        trees = {"before": str(Path(a.against).resolve()), "after": str(here)}
    results: dict[str, list[dict]] = {name: [] for name in trees}
    for n in sizes:
        runs: dict[str, list[dict]] = {name: [] for name in trees}
        for _ in range(a.rounds):
            for name, root in trees.items():
                runs[name].append(spawn(root, n, a.repeats))
        for name in trees:
            results[name].append(merge(runs[name]))
            print(json.dumps({"tree": name, **results[name][-1]}), flush=True)
    print(table(results))
    print()
    print(explicit_table(results))
    if a.output:
        Path(a.output).write_text(json.dumps({"sizes": sizes, "repeats": a.repeats,
                                              "rounds": a.rounds, "results": results},
                                             indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
