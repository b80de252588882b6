"""The measured figures of the documentation, rendered from the benchmarks' JSON files.

Every figure README.md, benchmarks/*.md and docs/*.md quote from a benchmark sits
between two marker comments::

    <!-- numbers:begin NAME -->...<!-- numbers:end NAME -->

and is the rendering of the template ``NAME`` below (:data:`TEMPLATES`), built from the
JSON files the benchmarks write (``benchmarks/results.json``, ``overhead.json``, ...).
A marker alone on its line opens a block (a table, a code block's lines): the lines up to
the end marker are the rendering.  A marker inside a line is inline: the text up to the
end marker is the rendering (wrapped as the paragraph is when it is long).

    python benchmarks/doc_numbers.py            # rewrite the passages from the JSON files
    python benchmarks/doc_numbers.py --check    # exit 1 naming each stale passage, else 0
    python benchmarks/doc_numbers.py --root DIR # another copy of the repository

A marker whose NAME is no template, a begin marker without its end (or an end without
its begin), and a template no file uses are errors (exit 2): a passage cannot silently
stop being checked.  The generated docs/config.md and docs/gallery.md are not read.
"""
from __future__ import annotations

import argparse
import io
import json
import math
import re
import sys
import textwrap
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import surfaces  # noqa: E402  (the surface benchmark's own merging and ratios)
import work_precision  # noqa: E402  (the benchmark's own printing of a study)

#: ``<!-- numbers:begin NAME -->`` and ``<!-- numbers:end NAME -->``
MARKER = re.compile(r"<!-- numbers:(?P<kind>begin|end) (?P<name>[^\s>]+) -->")
#: the markdown files generated from other sources: never scanned
GENERATED = ("docs/config.md", "docs/gallery.md")
#: the start of a line of a list item: its further lines are indented as far
LIST_ITEM = re.compile(r"^\s*(?:[-*+]|\d+\.)\s+|^\s+")
#: the width inline passages are wrapped to (the paragraphs' own)
WIDTH = 90


class MarkerError(ValueError):
    """A marker that cannot be rendered: unknown, unterminated, unused."""


def markdown_files(root: Path) -> list[Path]:
    """README.md, benchmarks/*.md and docs/*.md (without the generated ones) of ``root``."""
    files = [root / "README.md", *sorted((root / "benchmarks").glob("*.md")),
             *sorted((root / "docs").glob("*.md"))]
    return [f for f in files if f.is_file()
            and f.relative_to(root).as_posix() not in GENERATED]


class Data:
    """The JSON files of ``root/benchmarks``, each read once, by its stem
    (``data["results"]`` is ``benchmarks/results.json``)."""

    def __init__(self, root: Path):
        self.folder = root / "benchmarks"
        self._cache: dict[str, dict] = {}

    def __getitem__(self, stem: str):
        if stem not in self._cache:
            self._cache[stem] = json.loads((self.folder / f"{stem}.json").read_text())
        return self._cache[stem]


# ------------------------------------------------------------------------- formats
def g(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, as the benchmarks print it."""
    return f"{x:.{digits}g}"


def span(values, fmt=".1f", unit: str = "") -> str:
    """``"a-b"`` of the smallest and largest of ``values`` (one figure when equal)."""
    lo, hi = format(min(values), fmt), format(max(values), fmt)
    return f"{lo}{unit}" if lo == hi else f"{lo}-{hi}{unit}"


def _e(x: float) -> str:      # benchmarks/surfaces.py's format of an error
    return f"{x:.2e}".replace("e-0", "e-").replace("e+0", "e")


def _e1(x: float) -> str:
    return f"{x:.1e}".replace("e-0", "e-").replace("e+0", "e")


def _mark(met) -> str:
    return "" if met or met is None else " (not met)"


# -------------------------------------------------------------- benchmarks/run.py
def _cases(d: Data) -> dict:
    return {c["name"]: c["result"] for c in d["results"]["cases"]}


def _goals(d: Data) -> list[dict]:
    return d["results"]["goals"]


def _goal(d: Data, start: str) -> dict:
    found = [x for x in _goals(d) if x["goal"].startswith(start)]
    if len(found) != 1:
        raise KeyError(f"results.json: {len(found)} goals start with {start!r}")
    return found[0]


def _goal_value(x: dict) -> str:
    if x["value"] is None:
        return "-"
    return f"{x['value']:.3g}" + (" s" if x["unit"] == "s" else "x")


def readme_cases(d: Data) -> str:
    """docs/performance.md: the default example at 10^3 ... 10^6 cells."""
    rows = ["| cells | steps | RHS calls | wall s | peak RSS |", "|---|---|---|---|---|"]
    for k in (3, 4, 5, 6):
        r = _cases(d)[f"avalanche 1e{k}"]
        rows.append(f"| 10^{k} | {r['steps']} | {r['rhs_evals']} | {g(r['wall_s'])} | "
                    f"{r['rss_kb'] / 1024:.0f} MB ({r['rss_per_cell_b']:.0f} B/cell) |")
    return "\n".join(rows)


def rss_baseline(d: Data) -> str:
    """The resident memory of the benchmark's process before a case's run (the least)."""
    return f"~{min(r['rss_baseline_kb'] for r in _cases(d).values()) / 1024:.0f} MB"


def bench_cases(d: Data) -> str:
    """benchmarks/README.md, "Results": every case of the size table."""
    rows = ["| case | cells | steps | RHS calls | wall s | peak RSS MB | B/cell | conv. "
            "failures |", "|---|---|---|---|---|---|---|---|"]
    for c in d["results"]["cases"]:
        r = c["result"]
        rows.append(f"| {c['name']} | {r['cells']} | {r['steps']} | {r['rhs_evals']} | "
                    f"{g(r['wall_s'])} | {r['rss_kb'] / 1024:.0f} | "
                    f"{r['rss_per_cell_b']:.0f} | "
                    f"{r['cvode'].get('NumNonlinSolvConvFails', '-')} |")
    return "\n".join(rows)


def bench_goals(d: Data) -> str:
    """benchmarks/README.md, "Results": every goal of ``run.py`` as it printed it."""
    rows = ["| goal | measured | met | detail |", "|---|---|---|---|"]
    for x in _goals(d):
        met = "-" if x["met"] is None else "yes" if x["met"] else "**no**"
        rows.append(f"| {x['goal']} | {_goal_value(x)} | {met} | {x['detail']} |")
    return "\n".join(rows)


def bench_run(d: Data) -> str:
    """How long the full run took and the load it ran under."""
    r = d["results"]
    return (f"{r['total_s'] / 60:.0f} minutes; load average "
            f"{r['load_average_at_start'][0]:.1f} at the start")


def _study_lines(study: dict) -> list[str]:
    out = io.StringIO()
    work_precision.print_study(study, file=out)
    lines = out.getvalue().splitlines()
    return [lines[0]] + [s.strip() for s in lines if s.strip().startswith("E = ")]


def bench_summary(d: Data) -> str:
    """benchmarks/README.md: the summary lines ``run.py`` printed (work-precision, the
    solve_ivp ratios, the cold starts)."""
    r = d["results"]
    lines = ["```"]
    for case in ("default", "stiff"):
        if "points" in r["wp"].get(case, {}):
            lines += _study_lines(r["wp"][case])
    for study in r["same"].values():
        if "points" in study:
            lines += _study_lines(study)
    for label, sc in r["scipy"].items():
        lines.append(f"solve_ivp BDF, {label}, {sc['cells']} cells: bcre-mol "
                     f"{sc['mol_wall_s']:.2f} s ({sc['mol_steps']} steps), solve_ivp "
                     f"{sc['scipy_wall_s']:.2f} s (nfev {sc['scipy_nfev']}, njev "
                     f"{sc['scipy_njev']}, nlu {sc['scipy_nlu']}); ratio {sc['ratio']:.1f}; "
                     f"states differ by {sc['mean_abs_difference']:.1e}")
    cold = r["cold_start"]
    lines.append(f"cold start (bcre-mol run --quiet, fresh process): empty numba cache "
                 f"{g(cold['empty_s'])} s, warm cache {g(cold['warm_s'])} s")
    lines.append(f"py-pde, fresh process to its first result (Runge-Kutta, 10^3 cells, "
                 f"numba compilation): {g(r['pde_cold_start_s'])} s")
    return "\n".join(lines + ["```"])


#: the goal table of docs/performance.md (once the README's): each goal, what the code
#: before the compiled solver measured (a record of that code, which is no longer run), and
#: the rendering of "now"
def _now_ratio(d, start):
    x = _goal(d, start)
    return _goal_value(x) + _mark(x["met"])


def _now_pair(d, first, second):
    return f"{_now_ratio(d, first)} / {_now_ratio(d, second)}"


def _cold_400(d: Data) -> str:
    o = d["overhead"]
    best = o["cold"]["best_s"]["bcre-mol run (400 cells, to the file)"]
    met = o["goals_met"]["bcre-mol run (400 cells, to the file) <= 1.5 s"]
    load = o["machine"]["load_average_start"] + o["machine"]["load_average_end"]
    return (f"{best:.2f} s{_mark(met)} (`benchmarks/overhead.py`, best of "
            f"{o['cold']['repeat']} fresh processes, load average {span(load)})")


def _million(d: Data) -> str:
    x = _goal(d, "10^6 cells to t_end = 1")
    per_cell = _cases(d)["avalanche 1e6"]["rss_per_cell_b"]
    return f"{_goal_value(x)}{_mark(x['met'])}, {per_cell:.0f} B/cell"


README_GOALS = (
    ("work-precision, default case, error 1e-4: at least as fast as py-pde's fastest",
     "0.04x", lambda d: _now_ratio(d, "work-precision, default case")),
    ("work-precision, stiff case: >= 10x faster than py-pde's fastest",
     "3.4x (on another stiff case)", lambda d: _now_ratio(d, "work-precision, stiff case")),
    ("same first-order scheme as py-pde, 10^3 / 10^4 cells: >= 1x its fastest",
     "0.31x / 1.4x", lambda d: _now_pair(d, "same first-order scheme as py-pde, 1000 ",
                                         "same first-order scheme as py-pde, 10000 ")),
    (">= 10x `solve_ivp(BDF, jac_sparsity)` at 10^4 cells, first-order / default scheme",
     "2.8x / -", lambda d: _now_pair(d, ">= 10x solve_ivp(BDF, jac_sparsity), 10^4 cells, "
                                        "first", ">= 10x solve_ivp(BDF, jac_sparsity), "
                                                 "10^4 cells, default")),
    ("steps(10^6) <= 1.5 x steps(10^3), default example",
     "steps(10^5) = 14.9 x steps(10^3)", lambda d: _now_ratio(d, "steps(10^6)")),
    ("10^5 cells to `t_end = 1` <= 5 s", "340 s", lambda d: _now_ratio(d, "10^5 cells")),
    ("10^6 cells to `t_end = 1` <= 30 s at <= 1 KB/cell peak", "does not finish", _million),
    (">= 10x less wall time than the splitting reference at equal accuracy", "2.8x",
     lambda d: _now_ratio(d, ">= 10x less wall time than the splitting")),
    ("cold start of `bcre-mol run`, warm numba cache, 400 cells, to the written file "
     "<= 1.5 s", "1.53-1.55 s", _cold_400),
    ("first run after an install (empty numba cache) <= 20 s", "-",
     lambda d: _now_ratio(d, "first run after an install")),
)


def readme_goals(d: Data) -> str:
    """docs/performance.md: the goals, before the compiled solver and now."""
    rows = ["| goal | before the compiled solver | now |", "|---|---|---|"]
    rows += [f"| {goal} | {before} | {now(d)} |" for goal, before, now in README_GOALS]
    return "\n".join(rows)


def wp_default_ms(d: Data) -> str:
    """bcre-mol's time to the error 1e-4 on the default case (interpolated)."""
    s = d["results"]["wp"]["default"]["summary"]["interpolate"]["bcre-mol"]
    return f"~{s['wall_s'] * 1e3:.1f} ms"


def wp_default_steps(d: Data) -> str:
    """The steps of bcre-mol's cheapest run meeting the error 1e-4 on the default case."""
    study = d["results"]["wp"]["default"]
    target = study["summary"]["target"]
    runs = [p for p in study["points"] if p["family"] == "bcre-mol" and p.get("success")
            and p["error"] <= target]
    best = min(runs, key=lambda p: p["wall_s"])
    return f"{best['steps']} implicit steps (its cheapest run meeting it: {best['cells']} cells)"


def stiff_ratio(d: Data) -> str:
    x = _goal(d, "work-precision, stiff case")
    return f"{x['value']:.2g}x"


def same_10k_ratio(d: Data) -> str:
    x = _goal(d, "same first-order scheme as py-pde, 10000 ")
    return f"{x['value']:.2g}x"


def cold_start_s(d: Data) -> str:
    """benchmarks/README.md, "Cold start"."""
    c = d["results"]["cold_start"]
    return f"{g(c['empty_s'], 2)} s with an empty numba cache, {g(c['warm_s'], 3)} s warm"


# -------------------------------------------------------------- benchmarks/sweep.py
def readme_sweep(d: Data) -> str:
    """docs/guide.md, "Studies on Dask": the study engine against serial runs."""
    s = d["sweep"]
    extra = [c - w for c, w in zip(s["worker_cpu_cold_s"], s["worker_cpu_warm_s"])
             if c > 1.0]                 # the workers that ran members (not the nanny)
    goal = s["goals_met"]["cold sweep <= 0.6 x serial (16 members, 2 workers)"]
    equal = s["equal_to_serial"].split("/")
    every = ("every member equalled its serial run bitwise" if equal[0] == equal[1]
             else f"{s['equal_to_serial']} members equalled their serial runs bitwise")
    return (f"Measured on the shared {s['machine']['cpu_count']}-core machine (members of "
            f"{s['member_in_worker_s_mean']:.1f} s): the sweep took {s['ratio_cold']:.2f} x "
            f"the serial wall time with the cluster's start ({s['cluster_start_s']:.1f} s) "
            f"included, {s['ratio_warm']:.2f} x on the warm cluster (goal 0.6 x: "
            f"{'met' if goal else 'not met'}); the busiest worker's CPU time was "
            f"{s['cpu_ratio_cold']:.2f} x / {s['cpu_ratio_warm']:.2f} x the serial one: "
            f"each new worker first imports the stack and loads the compiled kernels (its "
            f"CPU time on the new cluster exceeds that on the warm one by "
            f"{span(extra)} s), which {s['members']} one-second members do not amortise. "
            f"The scheduling overhead was {s['overhead_per_member_s'] * 1e3:.1f} ms per "
            f"member (goal <= 50 ms), a no-op task's round trip "
            f"{s['noop_task_s'] * 1e3:.1f} ms; {every}.")


# -------------------------------------------------------------- benchmarks/methods.py
def methods_table(d: Data) -> str:
    """docs/model.md: the time integrators side by side (``methods.py``'s table)."""
    names = ("bdf", "erk", "ssp")
    rows = ["| case | CVODE BDF | ARKODE erk (DP5(4)) | ARKODE ssp (SSP(4,3)) | best / BDF "
            "| auto: ran, time / best |", "|---|---|---|---|---|---|"]
    for row in d["methods"]["rows"]:
        cells = []
        for name in names:
            m = row["methods"][name]
            cells.append(f"{m['wall_s']:.3g} s, {m['steps']} steps, {m['rhs_evals']} rhs, "
                         f"err {m['err_R']:.1e}" if m["status"] == "ok" else m["status"])
        methods = row["methods"]
        bdf = methods["bdf"]["wall_s"]
        best = min(names[1:], key=lambda k: methods[k]["wall_s"])
        fastest = min(methods[k]["wall_s"] for k in names)
        auto = methods.get("auto")
        parts = "+".join(m.removeprefix("mol-") for m in auto["ran"].split("+")) if auto else ""
        ran = (f"{parts}, {auto['wall_s'] / fastest:.2f}x"
               if auto and auto["status"] == "ok" else (auto or {}).get("status", "not run"))
        rows.append(f"| {row['what']} | " + " | ".join(cells)
                    + f" | {best} {methods[best]['wall_s'] / bdf:.2f}x | {ran} |")
    return "\n".join(rows)


# -------------------------------------------------------------- benchmarks/mixture.py
def mixture_table(d: Data) -> str:
    """benchmarks/README.md: a mixture against one species."""
    rows = ["| cells | one species s | steps | mixture (band) s | ratio | steps | Jacobians "
            "| mixture (sparse) s | ratio |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in d["mixture"]["rows"]:
        s, b, p = r["single"], r["mixture band"], r["mixture sparse"]
        rows.append(f"| {r['cells']} | {s['wall_s']:.3f} | {s['steps']} | {b['wall_s']:.3f} | "
                    f"{b['ratio']:.3g} | {b['steps']} | {b['jac_evals']} | "
                    f"{p['wall_s']:.4g} | {p['ratio']:.3g} |")
    return "\n".join(rows)


def mixture_goal(d: Data) -> str:
    """Where the mixture's goal (at most 3x one species) is met."""
    rows = d["mixture"]["rows"]
    met = [r["cells"] for r in rows if r["mixture band"]["ratio"] <= 3.0]
    missed = [r["mixture band"]["ratio"] for r in rows if r["mixture band"]["ratio"] > 3.0]
    if not missed:
        return "met on every grid"
    if not met:
        return f"missed on every grid ({span(missed)}x)"
    return f"met up to {max(met)} cells and missed above ({span(missed)}x)"


def mixture_sparse(d: Data) -> str:
    rows = d["mixture"]["rows"]
    return span([r["mixture sparse"]["wall_s"] / r["mixture band"]["wall_s"] for r in rows])


def mixture_finest(d: Data) -> str:
    """The walls and the cost per step of the finest grid."""
    r = d["mixture"]["rows"][-1]
    s, b = r["single"], r["mixture band"]
    return (f"at {r['cells']} cells: {b['rhs_evals']} right-hand sides, "
            f"{b['steps']} steps, {b['wall_s']:.1f} s (one species: {s['rhs_evals']}, "
            f"{s['steps']}, {s['wall_s']:.1f} s): {b['wall_s'] / b['steps'] * 1e3:.2f} ms "
            f"per step against {s['wall_s'] / s['steps'] * 1e3:.2f} ms")


# -------------------------------------------------------- benchmarks/surface_sizes.py
def _sizes(d: Data, preconditioner: str = "lines") -> list[dict]:
    return sorted((r for r in d["surface_sizes"]["rows"]
                   if r["preconditioner"] == preconditioner), key=lambda r: r["n"])


def sizes_table(d: Data) -> str:
    """benchmarks/README.md: the table of sizes (``surface_sizes.py``'s table)."""
    rows = ["| cells | preconditioner | steps | wall s | us per cell and step | solves per "
            "step | err S | err R | memory per cell (B) | peak MB |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in d["surface_sizes"]["rows"]:
        rows.append(f"| {r['n']}^2 | {r['preconditioner']} | {r['steps']} | "
                    f"{r['wall_s']:.3g} | {r['us_per_cell_step']:.2f} | "
                    f"{r['preconditioner_solves'] / r['steps']:.2f} | {r['err_S']:.3g} | "
                    f"{r['err_R']:.3g} | {r['bytes_per_cell']:.0f} | {r['peak_MB']:.0f} |")
    return "\n".join(rows)


def _lu_ratios(d: Data) -> list[tuple[int, float]]:
    lu = {r["n"]: r for r in _sizes(d, "lu")}
    return [(r["n"], lu[r["n"]]["wall_s"] / r["wall_s"]) for r in _sizes(d) if r["n"] in lu]


def surface_cost(d: Data) -> str:
    """docs/guide.md, "Surfaces": the cost per cell and step and the memory of the line
    relaxation."""
    rows = _sizes(d)
    return (f"{span([r['us_per_cell_step'] for r in rows])} us from {rows[0]['n']}^2 to "
            f"{rows[-1]['n']}^2 on one core) and about 2 KB of memory per cell "
            f"({rows[-1]['bytes_per_cell']:.0f} B at {rows[-1]['n']}^2), "
            f"{span([q for _, q in _lu_ratios(d)])}x faster than with the sparse LU")


def surface_lu_each(d: Data) -> str:
    """docs/model.md: the sparse LU against the line relaxation, grid by grid."""
    parts = [f"{q:.1f}x the line relaxation at {n}^2 cells" if i == 0 else
             f"{q:.1f}x at {n}^2" for i, (n, q) in enumerate(_lu_ratios(d))]
    return " and ".join(parts)


def sizes_summary(d: Data) -> str:
    """benchmarks/README.md: cost per cell and step and memory, first and last grid."""
    rows = _sizes(d)
    a, b = rows[0], rows[-1]
    ratios = " and ".join(f"{q:.1f}x" + (" the line relaxation" if i == 0 else "")
                          + f" at {n}^2" for i, (n, q) in enumerate(_lu_ratios(d)))
    return (f"{a['us_per_cell_step']:.2f} us at {a['n']}^2, {b['us_per_cell_step']:.2f} us "
            f"at {b['n']}^2: **{b['us_per_cell_step'] / a['us_per_cell_step']:.2f}x, "
            f"{'within' if b['us_per_cell_step'] <= 2 * a['us_per_cell_step'] else 'beyond'}"
            f" the 2x of the goal**. Before the line relaxation (sparse LU of the same matrix, "
            f"COLAMD) it grew 2.6 -> 24 us from 32^2 to 256^2; side by side now the LU costs "
            f"{ratios}")


def sizes_memory(d: Data) -> str:
    b = _sizes(d)[-1]
    return (f"{b['bytes_per_cell']:.0f} B per cell at {b['n']}^2 above the loaded package "
            f"(**{'within' if b['bytes_per_cell'] <= 2048 else 'beyond'} the 2 KB of the "
            f"goal**; {b['bytes_per_cell_total']:.0f} B per cell counting the package's "
            f"{b['baseline_MB']:.0f} MB too), flat from {_sizes(d)[0]['n']}^2 "
            f"({_sizes(d)[0]['bytes_per_cell']:.0f} B)")


def sizes_baseline(d: Data) -> str:
    return f"{max(r['baseline_MB'] for r in d['surface_sizes']['rows']):.0f} MB"


def sizes_steps(d: Data) -> str:
    rows = _sizes(d)
    steps = ", ".join(str(r["steps"]) for r in rows[:-1]) + f" and {rows[-1]['steps']}"
    per = ", ".join(f"`nx^{math.log(q['steps'] / p['steps']) / math.log(q['n'] / p['n']):.2f}`"
                    for p, q in zip(rows, rows[1:]))
    whole = (math.log(rows[-1]["steps"] / rows[0]["steps"])
             / math.log(rows[-1]["n"] / rows[0]["n"]))
    return (f"{steps} from {rows[0]['n']}^2 to {rows[-1]['n']}^2: {per} per doubling, "
            f"`nx^{whole:.2f}` over the range")


# ------------------------------------------------------------- benchmarks/surfaces.py
SURFACE_FILES = ("surfaces", "surfaces-kappa", "surfaces-kappa-512")


def _surface_rows(d: Data) -> dict:
    """``{(scheme, kappa): [rows by (n, rtol)]}`` of the surface files, a later file's row
    replacing an earlier one's (``surfaces.merge_results``)."""
    return surfaces.merge_results([d[stem] for stem in SURFACE_FILES])


def surfaces_table(d: Data) -> str:
    """benchmarks/README.md: both schemes (``surfaces.py --table``'s table)."""
    rows = ["| scheme | kappa | cells | steps | wall s | err S | err R | us per cell and "
            "step |", "|---|---|---|---|---|---|---|---|"]
    for (scheme, kappa), rs in _surface_rows(d).items():
        for r in rs:
            name = (f"explicit SSP-RK2, CFL {r['cfl']:g}" if scheme == "explicit"
                    else f"bcre-mol, rtol {r['rtol']:g}")
            rows.append(f"| {name} | {kappa:g} | {r['n']}^2 | {r['steps']} | "
                        f"{r['wall_s']:.3g} | {_e(r['err_S'])} | {_e(r['err_R'])} | "
                        f"{r['us_per_cell_step']:.3g} |")
    return "\n".join(rows)


def _equal_S(d: Data, kappa: float) -> list[tuple[int, float]]:
    """``(n, explicit wall / bcre-mol's fastest wall)`` at equal error in S, same grid."""
    m = _surface_rows(d)
    out = []
    for r in m.get(("explicit", kappa), []):
        same = [b for b in m.get(("bcre_mol", kappa), []) if b["n"] == r["n"]
                and abs(b["err_S"] - r["err_S"]) <= 0.01 * r["err_S"]]
        if same:
            out.append((r["n"], r["wall_s"] / min(b["wall_s"] for b in same)))
    return out


def _below_finest(d: Data, kappa: float = 0.0):
    """The coarsest bcre-mol grid more accurate in R than the explicit scheme's finest:
    ``(n, finest n, ratio of the walls)``, bcre-mol's fastest run on that grid (as at
    equal error in S)."""
    m = _surface_rows(d)
    ex = m[("explicit", kappa)]
    finest = min(ex, key=lambda r: r["err_R"])
    better = [b for b in m[("bcre_mol", kappa)] if b["err_R"] < finest["err_R"]]
    n = min(b["n"] for b in better)
    ratio = max(finest["wall_s"] / b["wall_s"] for b in better if b["n"] == n)
    return n, finest["n"], ratio


def surfaces_ratios(d: Data) -> str:
    """benchmarks/README.md: the ratios ``surfaces.py --table`` prints (equal error in S;
    in R against the explicit scheme interpolated between its grids)."""
    return "\n".join(["```", *_ratio_lines(d), "```"])


def _ratio_lines(d: Data) -> list[str]:
    """The lines ``surfaces.py --table`` prints (``surfaces.equal_error_ratios``)."""
    return surfaces.equal_error_ratios([d[stem] for stem in SURFACE_FILES])


def _fastest(rows: list[dict]) -> dict[int, dict]:
    """The fastest row of each grid."""
    out: dict[int, dict] = {}
    for r in rows:
        if r["n"] not in out or r["wall_s"] < out[r["n"]]["wall_s"]:
            out[r["n"]] = r
    return dict(sorted(out.items()))


def _growth(rows: list[dict]) -> list[float]:
    """The wall time's growth per doubling of the grid (the fastest run of each grid)."""
    best = list(_fastest(rows).values())
    return [q["wall_s"] / p["wall_s"] for p, q in zip(best, best[1:]) if q["n"] == 2 * p["n"]]


def explicit_step_cost(d: Data) -> str:
    """Steps and cost per cell and step of both schemes on the finest common grid, no
    curvature."""
    m = _surface_rows(d)
    ex, mol = m[("explicit", 0.0)], m[("bcre_mol", 0.0)]
    n = max(b["n"] for b in mol)
    e = next(r for r in ex if r["n"] == n)
    b = min((r for r in mol if r["n"] == n), key=lambda r: r["steps"])
    return (f"({e['steps']} steps to `t = 20` at {n}^2) and costs "
            f"{span([r['us_per_cell_step'] * 1e3 for r in ex], '.0f')} ns per cell (two "
            f"fused, vectorised passes). bcre-mol takes {e['steps'] / b['steps']:.0f}x fewer "
            f"steps ({b['steps']} at `rtol = {b['rtol']:g}`), but each costs "
            f"{span([r['us_per_cell_step'] for r in mol])} us per cell")


def surface_R_64(d: Data) -> str:
    """bcre-mol on its 64^2 grid against the explicit scheme at equal error in R."""
    lines = [x for x in _ratio_lines(d) if x.startswith("kappa = 0, equal error in R")
             and "bcre-mol 64^2" in x]
    best = max(lines, key=lambda x: float(x.rsplit("= ", 1)[1].rstrip("x")))
    between = re.search(r"between (\d+)\^2 and (\d+)\^2", best)
    ratio = float(best.rsplit("= ", 1)[1].rstrip("x"))
    return (f"at the explicit {between[2]}^2-{between[1]}^2 error bcre-mol on 64^2 is "
            f"{ratio:.1f}x faster")


def surface_stiff_growth(d: Data) -> str:
    m = _surface_rows(d)
    ex, mol = m[("explicit", 0.05)], m[("bcre_mol", 0.05)]
    return (f"with the grid (the explicit time grows {span(_growth(ex), '.0f')}x per "
            f"doubling, bcre-mol's {span(_growth(mol), '.0f')}x, the fastest run of each "
            f"grid)")


def surface_stiff_steps(d: Data) -> str:
    ex = {r["n"]: r for r in _surface_rows(d)[("explicit", 0.05)]}
    return f"{ex[256]['steps']} steps at 256^2"


def surface_stiff_finest(d: Data) -> str:
    ex = _surface_rows(d)[("explicit", 0.05)]
    r = max(ex, key=lambda r: r["n"])
    return (f"explicit {r['n']}^2 run took {r['steps']} steps and "
            f"{r['wall_s'] / 60:.0f} minutes")


def explicit_rejected(d: Data) -> str:
    """The explicit scheme's redone steps (a stage asked for a smaller step)."""
    counts = [r["rejected"] for (scheme, _), rows in _surface_rows(d).items()
              if scheme == "explicit" for r in rows]
    return f"{min(counts)} to {max(counts)} redone steps per run"


def sizes_lu_memory(d: Data) -> str:
    return f"{span([r['bytes_per_cell'] / 1e3 for r in _sizes(d, 'lu')])} KB per cell"


def sweep_member(d: Data) -> str:
    s = d["sweep"]
    return (f"{s['members']} members of ~{s['member_in_worker_s_mean']:.0f} s (the default "
            f"example, {s['cells']} cells, `t_end = {s['t_end']:g}`)")


def _S_slower(d: Data) -> str:
    """How many times the explicit scheme is faster at equal error in S, no curvature."""
    inv = [1.0 / q for _, q in _equal_S(d, 0.0)]
    return f"{math.floor(min(inv))}-{math.ceil(max(inv))}x"


def surface_explicit(d: Data) -> str:
    """docs/guide.md, "Surfaces": bcre-mol against the explicit scheme, in one sentence."""
    n, finest, ratio = _below_finest(d)
    stiff = _equal_S(d, 0.05)
    last = stiff[-2:]
    return (f"{n}^2 cells are more accurate than the explicit scheme's {finest}^2, more than "
            f"{math.floor(ratio)}x faster); at equal error in the static phase, which both "
            f"schemes get from the grid alone, the explicit scheme is {_S_slower(d)} faster "
            f"without curvature (it is not stiff there: a few thousand steps of a few "
            f"nanoseconds per cell), and with curvature (`kappa = 0.05`), where its step "
            f"shrinks like `dx^2`, bcre-mol is {last[0][1]:.2g}x faster on {last[0][0]}^2 "
            f"cells and {last[1][1]:.2g}x on {last[1][0]}^2.")


def surface_S_slower(d: Data) -> str:
    return f"bcre-mol is {_S_slower(d)} slower"


def surface_stiff(d: Data) -> str:
    last = _equal_S(d, 0.05)[-2:]
    return (f"bcre-mol is {last[0][1]:.2g}x faster at {last[0][0]}^2 and {last[1][1]:.2g}x "
            f"at {last[1][0]}^2")


def surface_R_lead(d: Data) -> str:
    n, finest, ratio = _below_finest(d)
    m = _surface_rows(d)
    err = min(b["err_R"] for b in m[("bcre_mol", 0.0)] if b["n"] == n)
    fin = min(r["err_R"] for r in m[("explicit", 0.0)])
    return (f"bcre-mol on {n}^2 (error {_e1(err)}) is already below the explicit "
            f"scheme's finest grid, {finest}^2 ({_e1(fin)}): more than {math.floor(ratio)}x "
            f"faster")


# ------------------------------------------------------------- benchmarks/overhead.py
def _ms(x: float) -> str:
    return f"{x * 1e3:.1f} ms"


def overhead_after(d: Data) -> dict[str, str]:
    o = d["overhead"]
    s, c, w = o["simulate"], o["cold"]["best_s"], o["sweep"]
    p = s["parts_best_s"]
    return {
        "simulate": (f"{_ms(s['beyond_integrator_median_s'])} "
                     f"({s['beyond_integrator_min_s'] * 1e3:.1f})"),
        "parts": (f"{p['check_memory'] * 1e3:.1f} / {p['build_problem'] * 1e3:.1f} / "
                  f"{p['to_dataset'] * 1e3:.1f} ms"),
        "run": f"{c['bcre-mol run (400 cells, to the file)']:.2f} s",
        "import": (f"{c['import bcre_mol']:.2f} / "
                   f"{c['import bcre_mol; bcre_mol.simulate']:.2f} s"),
        "help": f"{c['bcre-mol --help']:.2f} s",
        "heavy": ", ".join(sorted(set().union(*o["cold"]["heavy_imports"].values())))
                 or "none",
        "sweep": (f"{_ms(w['overhead_per_member_s'])} "
                  f"({_ms(w['overhead_cpu_per_member_s'])})"),
        "worker": _ms(w["in_worker_beyond_integrator_per_member_s"]),
    }


#: the rows of the overhead table: measure, goal, "before" (a record of the code before
#: those changes, measured by the same script then; not re-measured), key of "after"
OVERHEAD_ROWS = (
    ("`simulate()` beyond the integrator, median (least)", "<= 2 ms", "6.4 ms (5.8)",
     "simulate"),
    ("of which, timed alone: memory check / problem / Dataset", "", "1.1 / 0.4 / 1.8 ms",
     "parts"),
    ("`bcre-mol run` to the file, 400 cells, warm cache: best wall", "<= 1.5 s",
     "1.49 s", "run"),
    ("`import bcre_mol` / with `bcre_mol.simulate`", "<= 0.8 s", "0.02 / 0.66 s", "import"),
    ("`bcre-mol --help`: best wall", "<= 0.5 s", "0.70 s", "help"),
    ("heavy packages imported by `--help`, `examples`, `example NAME`", "none",
     "numba, pandas, scipy, xarray", "heavy"),
    ("sweep, overhead per member beyond its solve: wall (CPU)", "<= 5 ms", "21.9 ms (16.5 ms)",
     "sweep"),
    ("of which in the worker, beyond its integrator", "", "15.0 ms", "worker"),
)


def overhead_table(d: Data) -> str:
    """benchmarks/README.md: the overhead of small runs, before and after."""
    after = overhead_after(d)
    rows = ["| measure | goal | before | after |", "|---|---|---|---|"]
    rows += [f"| {m} | {goal} | {before} | {after[key]} |"
             for m, goal, before, key in OVERHEAD_ROWS]
    return "\n".join(rows)


def overhead_machine(d: Data) -> str:
    m = d["overhead"]["machine"]
    load = m["load_average_start"] + m["load_average_end"]
    return (f"{m['cpu_count']} cores shared with other jobs (load average {span(load)} "
            f"during these runs), Linux, Python {m['python']}")


#: every template: its name in the markers -> its rendering from the JSON files
TEMPLATES = {
    "readme-cases": readme_cases,
    "readme-goals": readme_goals,
    "rss-baseline": rss_baseline,
    "wp-default-ms": wp_default_ms,
    "wp-default-steps": wp_default_steps,
    "stiff-ratio": stiff_ratio,
    "same-10k-ratio": same_10k_ratio,
    "readme-sweep": readme_sweep,
    "surface-cost": surface_cost,
    "surface-explicit": surface_explicit,
    "bench-run": bench_run,
    "bench-cases": bench_cases,
    "bench-goals": bench_goals,
    "bench-summary": bench_summary,
    "mixture-table": mixture_table,
    "mixture-goal": mixture_goal,
    "mixture-sparse": mixture_sparse,
    "mixture-finest": mixture_finest,
    "sizes-table": sizes_table,
    "sizes-baseline": sizes_baseline,
    "sizes-summary": sizes_summary,
    "sizes-memory": sizes_memory,
    "sizes-steps": sizes_steps,
    "surfaces-table": surfaces_table,
    "surfaces-ratios": surfaces_ratios,
    "surface-S-slower": surface_S_slower,
    "surface-R-lead": surface_R_lead,
    "surface-stiff": surface_stiff,
    "surface-lu-each": surface_lu_each,
    "explicit-step-cost": explicit_step_cost,
    "surface-R-64": surface_R_64,
    "surface-stiff-growth": surface_stiff_growth,
    "surface-stiff-steps": surface_stiff_steps,
    "surface-stiff-finest": surface_stiff_finest,
    "sizes-lu-memory": sizes_lu_memory,
    "explicit-rejected": explicit_rejected,
    "sweep-member": sweep_member,
    "overhead-table": overhead_table,
    "overhead-machine": overhead_machine,
    "methods-table": methods_table,
    "model-smooth-steps": lambda d: (
        ", ".join(str(_cases(d)[f"avalanche 1e{k}"]["steps"]) for k in (3, 4))
        + f" and {_cases(d)['avalanche 1e5']['steps']} steps, "
        + f"{_cases(d)['avalanche 1e5']['wall_s']:.2f} s"),
}


# ------------------------------------------------------------------------- the markers
def passages(text: str, where: str):
    """``(name, start, end, block, column, indent)`` of every marked passage of ``text``:
    the passage is ``text[start:end]``; ``block`` when the begin marker is alone on its
    line; ``column`` where an inline passage starts, ``indent`` that of its line.  Raises
    :class:`MarkerError` for an unknown name, a begin without its end, an end without its
    begin, or a marker inside another passage."""
    found, open_ = [], None
    for m in MARKER.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        name = m["name"]
        if name not in TEMPLATES:
            raise MarkerError(f"{where}:{line}: unknown numbers template {name!r}")
        if m["kind"] == "begin":
            if open_ is not None:
                raise MarkerError(f"{where}:{open_[1]}: passage {open_[0].group('name')!r} "
                                  f"is not ended before the next begins (line {line})")
            open_ = (m, line)
            continue
        if open_ is None or open_[0]["name"] != name:
            raise MarkerError(f"{where}:{line}: end of {name!r} without its begin")
        begin = open_[0]
        start_of_line = text.rfind("\n", 0, begin.start()) + 1
        block = (text[start_of_line:begin.start()].strip() == ""
                 and text[begin.end():begin.end() + 1] == "\n")
        line_text = text[start_of_line:begin.start()]
        if not block and line_text.strip() == "":
            raise MarkerError(f"{where}:{open_[1]}: inline passage {name!r} starts its line "
                              f"(markdown would take the comment for an HTML block and "
                              f"break the paragraph): begin it after a word")
        item = LIST_ITEM.match(line_text)
        indent = " " * len(item[0]) if item else ""
        found.append((name, begin.end(), m.start(), block, begin.end() - start_of_line,
                      indent))
        open_ = None
    if open_ is not None:
        raise MarkerError(f"{where}:{open_[1]}: passage {open_[0]['name']!r} is never ended "
                          f"(no <!-- numbers:end {open_[0]['name']} -->)")
    return found


def rendering(name: str, data: Data, block: bool, column: int, indent: str = "") -> str:
    """What the passage ``name`` holds: ``"\\n" + block + "\\n"``, or inline text wrapped
    to :data:`WIDTH` from ``column`` on, its further lines indented by ``indent`` (that
    of the line the passage starts on: a list item's)."""
    text = TEMPLATES[name](data).strip("\n")
    if block:
        return "\n" + text + "\n"
    if len(text) <= 60 or column + len(text) <= WIDTH + 20 or "\n" in text:
        return text                  # a figure or a phrase: never broken
    lines = textwrap.wrap(text, WIDTH, initial_indent=" " * column, subsequent_indent=indent,
                          break_long_words=False, break_on_hyphens=False)
    return "\n".join([lines[0][column:], *lines[1:]])


def _same(old: str, new: str, block: bool) -> bool:
    """Equal, where an inline passage may be wrapped otherwise."""
    return old == new if block else old.split() == new.split()


def render(root: Path, check: bool) -> tuple[list[str], list[str]]:
    """Render (or with ``check`` only compare) every marked passage under ``root``:
    ``(stale passages as "file: NAME", files rewritten)``."""
    data = Data(root)
    stale, written, used = [], [], set()
    for path in markdown_files(root):
        rel = path.relative_to(root).as_posix()
        text = path.read_text(encoding="utf-8")
        pieces, last = [], 0
        for name, start, end, block, column, indent in passages(text, rel):
            used.add(name)
            new = rendering(name, data, block, column, indent)
            if not _same(text[start:end], new, block):
                stale.append(f"{rel}: {name}")
            pieces += [text[last:start], new]
            last = end
        pieces.append(text[last:])
        new_text = "".join(pieces)
        if not check and new_text != text:
            path.write_text(new_text, encoding="utf-8")
            written.append(rel)
    unused = sorted(set(TEMPLATES) - used)
    if unused:
        raise MarkerError("templates no file uses (a marker was lost?): " + ", ".join(unused))
    return stale, written


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true",
                   help="compare only: exit 1 naming each stale passage, 0 when all match")
    p.add_argument("--root", type=Path, default=HERE.parent,
                   help="the repository (default: the one holding this script)")
    a = p.parse_args(argv)
    try:
        stale, written = render(a.root.resolve(), a.check)
    except (MarkerError, KeyError, FileNotFoundError) as exc:
        print(f"numbers: error: {exc}", file=sys.stderr)
        return 2
    if a.check:
        for item in stale:
            print(f"stale: {item}")
        if stale:
            print(f"{len(stale)} stale passage(s): run python benchmarks/doc_numbers.py")
        return 1 if stale else 0
    for rel in written:
        print(f"rewrote {rel}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
