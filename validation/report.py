"""The validation report: ``bcre-mol validate [-o DIR] [--quick]`` writes ``DIR/report.md``.

Sections, each with rows that pass or fail (the command's exit status is 1 if any fails):

1. manufactured solutions (:mod:`bcre_mol.validation.manufactured`): errors on four grids, the
   observed order between the two finest in L1 against the formal order;
   1b. the same on a surface (:mod:`bcre_mol.validation.manufactured2d`);
2. time integration: a tolerance sweep (:func:`bcre_mol.validation.convergence.tolerance_sweep`);
   2b. the observed temporal order of every ``solver.method``, the spatial error taken
   out (:mod:`bcre_mol.validation.temporal`);
3. mass balance: ``conservative`` vs ``bcre`` rolling with ``rho_s = 2``;
4. the cross-check against the splitting reference (``bcre_mol.validation.crosscheck``, when it
   is installed);
5. the paper's figures 3-5 from the bundled examples (when they are installed).

Log-log plots, the mass plot and the figure panels are PNGs next to ``report.md``;
``convergence.csv`` holds every error of section 1.
"""
from __future__ import annotations

import copy
import csv
import datetime as _dt
import itertools
import pathlib
import platform
import time as _time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

import bcre_mol
from bcre_mol import examples, load_config
from bcre_mol.examples.comparisons import run_comparison
from bcre_mol.plotting.figures import plot_comparison

from .convergence import FIELDS, convergence, tolerance_sweep
from .crosscheck import cross_check
from .manufactured import (ATOL, BOUNDARIES, CELLS, DIFFUSION, EXCHANGES, PARAMETERS, RTOL,
                           SCHEMES, T_END, VELOCITIES, all_cases, manufactured_case,
                           quick_cases)
from .manufactured2d import LAWS as SURFACE_LAWS
from .manufactured2d import observed_orders as surface_orders
from .manufactured2d import run_ladder as surface_ladder
from .temporal import CASE as TEMPORAL_CASE
from .temporal import CELLS as TEMPORAL_CELLS
from .temporal import TOLERANCE as TEMPORAL_TOLERANCE
from .temporal import temporal_orders

__all__ = ["SECTIONS", "Row", "Report", "build_report", "PASS_MARGIN"]

SECTIONS = ("manufactured", "surfaces", "tolerance", "temporal", "mass", "cross-check",
            "figures")
#: the observed L1 order must reach ``formal - PASS_MARGIN``
PASS_MARGIN = 0.2
DPI = 90
PAPER_FIGURES = ("fig3-diffusion", "fig4-front", "fig5-barrier")


@dataclass
class Row:
    """One checked claim of the report."""

    section: str
    label: str
    passed: bool
    values: dict = field(default_factory=dict)


@dataclass
class Report:
    """What :func:`build_report` made: the report's text (``report.md``), whether every
    checked claim passed, the files written, the claims (:class:`Row`) and the wall time
    of each section in seconds."""

    markdown: str
    passed: bool
    files: list[pathlib.Path]
    rows: list[Row]
    timings: dict[str, float]


def _default_limiter() -> str:
    """The MUSCL limiter a config gets when it names none (the manufactured runs')."""
    return load_config(None).numerics.limiter

def _mark(ok: bool) -> str:
    return "pass" if ok else "**FAIL**"


def _fmt(value: float, spec: str = ".2f") -> str:
    return "-" if value is None or not np.isfinite(value) else format(value, spec)


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: pathlib.Path) -> pathlib.Path:
    fig.savefig(path, format="png", dpi=DPI)
    fig.clear()
    return path


# ------------------------------------------------------------------ 1. manufactured
def _manufactured(out: pathlib.Path, quick: bool, log: Callable) -> tuple[str, list, list]:
    cases = quick_cases() if quick else all_cases()
    rows, results = [], []
    for k, case in enumerate(cases, 1):
        start = _time.perf_counter()
        ds = convergence(case.config(), case.cells, case.exact,
                         formal_order=case.formal_order, name=case.label)
        wall = _time.perf_counter() - start
        l1 = ds.order.sel(norm="L1").isel(cells=-1)
        orders = {f: float(l1.sel(field=f)) for f in FIELDS}
        finest = ds.error.isel(cells=-1)
        exact_run = all(float(finest.sel(field=f, norm="L1")) < 1e-13 for f in FIELDS)
        ok = exact_run or all(np.isfinite(o) and o >= case.formal_order - PASS_MARGIN
                              for o in orders.values())
        rows.append(Row("manufactured", case.label, bool(ok), {
            "case": case, "orders": orders, "wall": wall,
            "L2": {f: float(ds.order.sel(norm="L2", field=f).isel(cells=-1)) for f in FIELDS},
            "Linf": {f: float(ds.order.sel(norm="Linf", field=f).isel(cells=-1))
                     for f in FIELDS},
            "err": {f: float(finest.sel(field=f, norm="L1")) for f in FIELDS}}))
        results.append((case, ds))
        log(f"[{k}/{len(cases)}] {case.label}: L1 orders R {orders['R']:.2f} "
            f"S {orders['S']:.2f} ({'pass' if ok else 'FAIL'}, {wall:.1f} s)")

    files = [_write_csv(out / "convergence.csv", results)]
    files += _convergence_plots(out, results)

    p = {k: float(v) for k, v in PARAMETERS.items()}
    text = [
        "## 1. Manufactured solutions\n",
        "Exact smooth fields `R(x, t) > 0`, `S(x, t)` on `[0, 1]`; the sources "
        "`s_R = dR/dt - rhs_R`, `s_S = dS/dt - E` are derived with sympy from the equations "
        "of the model (`docs/model.md`), printed into the config's expression language and "
        "passed through "
        "`[source]` (initial state through `[initial]`), so each run is an ordinary "
        "`bcre_mol.simulate(config)`. Solutions (details in `validation/manufactured.py`):\n",
        "* open boundaries: `R = 1 + (3/10 + sin(2t)/10)(1 - cos(pi x))`, "
        "`S = 1 - 6/5 x + (1 + t)/20 sin(pi x)^4` (`dS/dx < 0` everywhere, so `|dS/dx|` is "
        "smooth and `slope` stays on its downhill branch; `dR/dx = 0` at both ends; "
        "`S` linear to `O(x^4)` at both ends). Rolling `inflow` on the left with the exact "
        "(constant) flux, `outflow` on the right.",
        "  * `inflow-outflow`: static `free` left, `fixed` right (the exchange makes `S` a "
        "Hamilton-Jacobi equation whose characteristics run uphill, so `x = 1` is where "
        "data enter);",
        "  * `inflow-outflow-free`: static `free` on both sides (no data where the "
        "characteristics enter: it converges at the formal order for the laws run here, "
        "but not for `bcre/equivalent/conservative`, whose errors made at `x = 1` "
        "accumulate there (S: L1 order 1): a property of that boundary condition, see "
        "`validation/manufactured.py`); `inflow-outflow-fixed`: `fixed` on both sides.",
        "* `periodic`: `R = 1 + 3/10 sin(2 pi x - t)`, `S = (1 + t/2)/5 cos(2 pi x)`, for the "
        "laws that are smooth on a periodic `S` (exchanges `bcre`, `boutreux`, "
        "`thermodynamic`; velocities `constant`, `gradient`).\n",
        f"Parameters: {', '.join(f'{k} = {v:g}' for k, v in p.items())}; "
        f"`diffusion = {float(DIFFUSION):g}` with `rolling = bcre`. Schemes: `first` = "
        "`upwind1` + `upwind` slope (formal order 1), `second` = `muscl` (limiter "
        f"`{_default_limiter()}`, the default) + "
        f"`central` slope (formal order 2). Grids {', '.join(map(str, CELLS))} cells, "
        f"`t_end = {T_END:g}`, `rtol = {RTOL:g}`, `atol = {ATOL:g}` (section 2 shows the "
        "time error is negligible). Errors at the cell centres at `t_end`: "
        "`L1 = sum |e| dx`, `L2 = sqrt(sum e^2 dx)`, `Linf = max |e|`. "
        f"**Pass**: the L1 order of both `R` and `S` between the two finest grids is at "
        f"least formal - {PASS_MARGIN:g}. L2 and Linf orders are shown for information: "
        "at the ends of open domains a boundary cell can hold a lower-order error that L1 "
        "weighs by `dx` (the MUSCL limiter flattens the slope next to `dR/dx = 0`).\n",
        "| variant (exchange/velocity/rolling) | boundary | scheme | formal | L1 error R | "
        "L1 error S | L1 order R | L1 order S | L2 order R / S | Linf order R / S | "
        "result |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        v, c = row.values, row.values["case"]
        text.append(
            f"| {c.name} | {c.boundary} | {c.scheme} | {c.formal_order} | "
            f"{v['err']['R']:.2e} | {v['err']['S']:.2e} | {_fmt(v['orders']['R'])} | "
            f"{_fmt(v['orders']['S'])} | {_fmt(v['L2']['R'])} / {_fmt(v['L2']['S'])} | "
            f"{_fmt(v['Linf']['R'])} / {_fmt(v['Linf']['S'])} | {_mark(row.passed)} |")
    npass = sum(r.passed for r in rows)
    text.append(f"\n{npass} of {len(rows)} studies pass. Every error on every grid: "
                "[convergence.csv](convergence.csv).\n")
    for f in files[1:]:
        text.append(f"![{f.stem}]({f.name})\n")
    return "\n".join(text), rows, files


def _write_csv(path: pathlib.Path, results) -> pathlib.Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["exchange", "velocity", "rolling", "boundary", "scheme", "formal_order",
                    "cells", "dx", "field", "norm", "error", "order", "steps", "wall_time_s"])
        for case, ds in results:
            for n, f, m in itertools.product(ds.cells.values, ds.field.values, ds.norm.values):
                sel = dict(cells=n, field=f, norm=m)
                w.writerow([case.exchange, case.velocity, case.rolling, case.boundary,
                            case.scheme, case.formal_order, int(n),
                            f"{float(ds.dx.sel(cells=n)):.6g}", f, m,
                            f"{float(ds.error.sel(**sel)):.6e}",
                            _fmt(float(ds.order.sel(**sel)), ".4f"),
                            int(ds.steps.sel(cells=n)),
                            f"{float(ds.wall_time_s.sel(cells=n)):.3f}"])
    return path


def _convergence_plots(out: pathlib.Path, results) -> list[pathlib.Path]:
    """One PNG per (boundary, scheme): rows R and S, one column per exchange law; a line
    per velocity (colour) and rolling (style); dashed reference slope = formal order."""
    colours = dict(zip(VELOCITIES, ("tab:blue", "tab:orange", "tab:green", "tab:red")))
    styles = {"conservative": "-", "bcre": "--"}
    files = []
    for boundary, scheme in itertools.product(BOUNDARIES, SCHEMES):
        group = [(c, ds) for c, ds in results if c.boundary == boundary and c.scheme == scheme]
        if not group:
            continue
        exchanges = [e for e in EXCHANGES if any(c.exchange == e for c, _ in group)]
        fig = _figure(2.9 * len(exchanges) + 0.6, 5.0)
        axes = fig.subplots(2, len(exchanges), squeeze=False, sharex=True)
        formal = group[0][0].formal_order
        for j, exchange in enumerate(exchanges):
            for i, f in enumerate(("R", "S")):
                ax = axes[i, j]
                errs = []
                for c, ds in group:
                    if c.exchange != exchange:
                        continue
                    e = ds.error.sel(field=f, norm="L1").values
                    errs.append(e)
                    ax.loglog(ds.dx.values, e, marker="o", ms=3, color=colours[c.velocity],
                              ls=styles[c.rolling], lw=1,
                              label=f"{c.velocity}, {c.rolling}")
                dx = group[0][1].dx.values
                anchor = float(np.exp(np.mean(np.log([e[-1] for e in errs]))))
                ax.loglog(dx, anchor * (dx / dx[-1]) ** formal, color="k", ls=":", lw=1.2,
                          label=f"slope {formal}")
                ax.set_title(f"{exchange}: {f}", fontsize="small")
                _dx_ticks(ax, group[0][1])
                if i == 1:
                    ax.set_xlabel("dx", fontsize="small")
                if j == 0:
                    ax.set_ylabel("L1 error", fontsize="small")
        legend = {}
        for ax in axes.ravel():
            for h, lab in zip(*ax.get_legend_handles_labels()):
                legend.setdefault(lab, h)
        fig.legend(list(legend.values()), list(legend), loc="outside right center",
                   fontsize="x-small")
        fig.suptitle(f"manufactured solutions: {boundary}, {scheme} order "
                     f"({SCHEMES[scheme][0]} + {SCHEMES[scheme][1]} slope)", fontsize="small")
        files.append(_save(fig, out / f"convergence-{boundary}-{scheme}.png"))
    return files


def _dx_ticks(ax, ds) -> None:
    """Ticks at the grids' ``dx``, labelled ``1/N`` (no crowded minor labels)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    ax.xaxis.set_major_locator(FixedLocator(ds.dx.values))
    ax.xaxis.set_major_formatter(lambda value, pos: "1/%d" % round(1.0 / value)
                                 if value > 0 else "")
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.tick_params(labelsize="x-small")


# -------------------------------------------------------------------- 2. tolerance
def _tolerance(out: pathlib.Path, quick: bool, log: Callable) -> tuple[str, list, list]:
    studies = [("boutreux", "gradient", "bcre", "inflow-outflow")]
    if not quick:
        studies.append(("bcre", "constant", "conservative", "periodic"))
    rtols = [1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10] if quick else \
        [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
    cells = 80 if quick else 160
    rows, text, files = [], [], []
    text.append("## 2. Time integration: tolerance sweep\n")
    text.append(
        "CVODE chooses its steps and orders, so the time error is controlled by the "
        f"tolerances. Each manufactured study below is run on {cells} cells with "
        "`rtol` from the list and `atol = rtol / 100`; the *time error* is the L1 "
        "difference from a run at `rtol / 100` below the smallest on the same grid (the "
        "spatial error cancels), the *total error* the L1 error against the exact "
        "solution. **Pass**: the time error falls with `rtol` (least-squares slope of "
        f"log error vs log rtol >= 0.5), and at the studies' `rtol = {RTOL:g}` it is below "
        "1 % of the total (spatial) error.\n")
    fig = _figure(4.6 * len(studies), 3.4)
    axes = fig.subplots(1, len(studies), squeeze=False)[0]
    for ax, (e, v, r, b) in zip(axes, studies):
        case = manufactured_case(e, v, r, boundary=b, scheme="second")
        ds = tolerance_sweep(case.config(cells), rtols, exact=case.exact, name=case.label)
        terr = ds.time_error.sel(norm="L1").max("field").values
        xerr = ds.error.sel(norm="L1").max("field").values
        slope = float(np.polyfit(np.log(rtols), np.log(np.maximum(terr, 1e-300)), 1)[0])
        at = rtols.index(RTOL)
        ratio = terr[at] / xerr[at]
        ok_slope, ok_ratio = slope >= 0.5, ratio < 1e-2
        rows.append(Row("tolerance", f"{case.label}: time error falls with rtol",
                        bool(ok_slope), {"slope": slope}))
        rows.append(Row("tolerance", f"{case.label}: time error at rtol {RTOL:g} "
                        "< 1 % of the spatial error", bool(ok_ratio), {"ratio": ratio}))
        log(f"tolerance sweep {case.label}: slope {slope:.2f}, ratio {ratio:.1e}")
        text.append(f"**{case.label}**, {cells} cells:\n")
        text.append("| rtol | steps | time error (L1, max of R, S) | total error (L1) |")
        text.append("|---|---|---|---|")
        for k, rt in enumerate(rtols):
            text.append(f"| {rt:.0e} | {int(ds.steps.values[k])} | {terr[k]:.2e} | "
                        f"{xerr[k]:.2e} |")
        text.append("")
        text.append("| check | value | result |\n|---|---|---|")
        text.append(f"| slope of time error vs rtol | {slope:.2f} | {_mark(ok_slope)} |")
        text.append(f"| time error / total error at rtol {RTOL:g} | {ratio:.1e} | "
                    f"{_mark(ok_ratio)} |\n")
        ax.loglog(rtols, terr, "o-", ms=3, label="time error")
        ax.loglog(rtols, xerr, "s-", ms=3, label="total error vs exact")
        ax.loglog(rtols, terr[0] * np.asarray(rtols) / rtols[0], "k:", label="slope 1")
        ax.set_xlabel("rtol")
        ax.set_ylabel("L1 error")
        ax.set_title(case.label, fontsize="small")
        ax.legend(fontsize="x-small")
    files.append(_save(fig, out / "tolerance-sweep.png"))
    text.append("![tolerance sweep](tolerance-sweep.png)\n")
    return "\n".join(text), rows, files


def _temporal(out: pathlib.Path, quick: bool, log: Callable) -> tuple[str, list, list]:
    """Section 2b: the observed temporal order of each method (the same ladders for
    ``--quick``: a few seconds)."""
    results = temporal_orders()
    (below_f, above_f), (below_t, above_t) = (TEMPORAL_TOLERANCE["fixed step"],
                                              TEMPORAL_TOLERANCE["tolerance"])
    text = ["## 2b. Time integration: the observed order of each method\n",
            f"The semi-discrete system of the manufactured study `{'/'.join(TEMPORAL_CASE)}` "
            f"(inflow-outflow, second-order scheme) to `t = {T_END:g}`; the error is the "
            "max-norm difference of the final state from the same system integrated by "
            "BDF at `rtol = 1e-14` (the spatial error cancels). `erk` and `ssp` on a "
            f"fixed-step ladder ({TEMPORAL_CELLS['arkode']} cells): the slope of the "
            "error against the step is the method's order; `bdf` and `adams` (CVODE, "
            "whose step cannot be usefully fixed: its order ramp from order 1 would "
            f"dominate) on a tolerance ladder ({TEMPORAL_CELLS['cvode']} cells, `rtol` "
            "1e-5 to 1e-10) at a fixed order cap, the slope against the number of steps. "
            f"**Pass**: fixed step within -{below_f:g} / +{above_f:g} of the design order, "
            f"tolerance ladder within -{below_t:g} / +{above_t:g} (the controller changes "
            "order and steps with the tolerance, so it overshoots; the lower bound is what "
            "a method that falls back to a low order fails; `bcre_mol/validation/"
            "temporal.py` says why).\n",
            "| method | ladder | steps | errors | observed order | design order | result |",
            "|---|---|---|---|---|---|---|"]
    rows = []
    for r in results:
        if r.skipped:
            text.append(f"| {r.label} | {r.kind} | - | - | - | {r.design} | skipped: "
                        f"{r.skipped} |")
            continue
        errors = ", ".join(f"{e:.1e}" for e in r.errors)
        steps = ", ".join(str(n) for n in r.steps)
        text.append(f"| {r.label} | {r.kind} | {steps} | {errors} | {r.observed:.2f} | "
                    f"{r.design} | {_mark(r.passed)} |")
        rows.append(Row("temporal", f"{r.label}: observed temporal order near {r.design}",
                        r.passed, {"observed": r.observed, "design": r.design}))
        log(f"temporal order {r.label}: {r.observed:.2f} (design {r.design})")
    fig = _figure(4.6, 3.4)
    ax = fig.subplots()
    for r in results:
        if not r.skipped:
            ax.loglog(r.steps, r.errors, "o-", ms=3, label=f"{r.label} ({r.observed:.2f})")
    ax.set_xlabel("steps")
    ax.set_ylabel("time error (max norm)")
    ax.legend(fontsize="x-small")
    path = _save(fig, out / "temporal-order.png")
    text.append("\n![temporal order](temporal-order.png)\n")
    return "\n".join(text), rows, [path]


# ------------------------------------------------------------------------- 3. mass
MASS_CONFIG = {
    "title": "mass balance: avalanche with rho_s = 2",
    "grid": {"x_min": 0.0, "x_max": 4.0, "cells": 100},
    "parameters": {"rho_s": 2.0},
    "initial": {"S": "1.2 * (4 - x)", "R": "0.2 * exp(-((x - 1) / 0.3)**2)"},
    "time": {"t_end": 2.0, "outputs": 41},
    "solver": {"rtol": 1e-8, "atol": 1e-11},
}


def _mass(out: pathlib.Path, quick: bool, log: Callable) -> tuple[str, list, list]:
    runs = {}
    for rolling in ("conservative", "bcre"):
        cfg = copy.deepcopy(MASS_CONFIG)
        cfg["model"] = {"rolling": rolling}
        cfg["grid"]["cells"] = 100 if quick else 400
        runs[rolling] = bcre_mol.simulate(cfg)
    cons, orig = runs["conservative"], runs["bcre"]
    rho_s = MASS_CONFIG["parameters"]["rho_s"]
    dx = float(orig.x_edges[1] - orig.x_edges[0])
    m0 = float(cons.mass[0])
    cons_err = float(np.abs(cons.mass_error).max())
    err = orig.mass_error.values
    static = orig.S.sum("x").values * dx
    predicted = (1.0 - 1.0 / rho_s) * (static - static[0])
    mismatch = float(np.abs(err - predicted).max())
    rolling0 = float(orig.R.isel(t=0).sum()) * dx
    rows = [
        Row("mass", "conservative: max abs(mass_error) <= 1e-7 mass(0)",
            cons_err <= 1e-7 * m0, {"value": cons_err}),
        Row("mass", "bcre: abs(mass_error(t_end)) > 1 % of the rolling mass (visible)",
            abs(err[-1]) > 1e-2 * rolling0, {"value": float(err[-1])}),
        Row("mass", "bcre: mass_error = (1 - 1/rho_s) (change of static mass), to 1e-6",
            mismatch <= 1e-6 * max(abs(err).max(), 1e-300) + 1e-9, {"value": mismatch}),
    ]
    fig = _figure(8.0, 3.2)
    a1, a2 = fig.subplots(1, 2)
    for name, ds, style in (("conservative", cons, "-"), ("bcre", orig, "--")):
        a1.plot(ds.t, ds.mass_error, style, label=name)
        a2.semilogy(ds.t, np.maximum(np.abs(ds.mass_error.values), 1e-18), style, label=name)
    a1.plot(orig.t, predicted, ":", color="k", label="(1 - 1/rho_s) dM_S")
    a1.set_xlabel("t")
    a1.set_ylabel("mass_error")
    a2.set_xlabel("t")
    a2.set_ylabel("|mass_error|")
    a1.legend(fontsize="x-small")
    a2.legend(fontsize="x-small")
    fig.suptitle("mass balance, rho_s = 2: conservative (MC) vs original BCRE (B1) rolling",
                 fontsize="small")
    path = _save(fig, out / "mass-balance.png")
    text = [
        "## 3. Mass balance: `conservative` vs `bcre` rolling, `rho_s = 2`\n",
        f"An avalanche (`S = 1.2 (4 - x)`, `h` steeper than repose; {cons.sizes['x']} cells, "
        "wall left, outflow right) run with both rolling equations. `mass_error(t) = "
        "mass(t) - mass(0) - inflow(t) + outflow(t) - source(t)`. The conservative "
        "equation (MC) keeps it at round-off; the original (B1) adds `E / rho_s` to `R` "
        "while `S` loses `E`, so `mass_error = (1 - 1/rho_s) (M_S(t) - M_S(0))` "
        "exactly: the paper's point.\n",
        "| check | value | result |", "|---|---|---|",
        f"| {rows[0].label} | {cons_err:.1e} (mass(0) = {m0:.3g}) | {_mark(rows[0].passed)} |",
        f"| {rows[1].label} | {err[-1]:.3e} (rolling mass(0) = {rolling0:.3g}) | "
        f"{_mark(rows[1].passed)} |",
        f"| {rows[2].label} | max difference {mismatch:.1e} | {_mark(rows[2].passed)} |",
        "", "![mass balance](mass-balance.png)\n",
    ]
    log(f"mass balance: conservative {cons_err:.1e}, bcre {err[-1]:.3e}")
    return "\n".join(text), rows, [path]


# ------------------------------------------------------------------ 1b. surfaces
def _surfaces(out: pathlib.Path, quick: bool, log: Callable) -> tuple[str, list, list]:
    """Manufactured solutions on a surface (:mod:`bcre_mol.validation.manufactured2d`)."""
    cells = (8, 16, 32) if quick else (8, 16, 32, 64)
    laws = SURFACE_LAWS[:1] if quick else SURFACE_LAWS
    text = ["## 1b. Manufactured solutions on a surface\n",
            "Smooth exact fields on the periodic unit square (`validation/manufactured2d.py`), "
            "constant vector velocity, `numerics.slope = \"central\"`; mean errors of `R` "
            f"and `S` at `t = 0.2` on {', '.join(f'{n}^2' for n in cells)} cells. A check "
            f"passes when the order between the two finest grids reaches the formal order "
            f"minus {PASS_MARGIN}.\n",
            "| exchange | scheme | error R | error S | order R | order S | result |",
            "|---|---|---|---|---|---|---|"]
    rows = []
    for law in laws:
        for scheme, formal in (("muscl", 2.0), ("upwind1", 1.0)):
            errors = surface_ladder(law, cells, scheme)
            q = surface_orders(errors)[-1]
            ok = bool(min(q) >= formal - PASS_MARGIN)
            rows.append(Row("surfaces", f"surface {law} {scheme}: order >= "
                            f"{formal - PASS_MARGIN:g}", ok, {"orders": q.tolist()}))
            text.append(f"| `{law}` | {scheme} | {errors[-1][0]:.2e} | {errors[-1][1]:.2e} | "
                        f"{q[0]:.2f} | {q[1]:.2f} | {_mark(ok)} |")
            log(f"surface {law} {scheme}: orders {q[0]:.2f} {q[1]:.2f}")
    return "\n".join(text) + "\n", rows, []


# -------------------------------------------------------------------- 4. cross-check
def _cross_check(out: pathlib.Path, quick: bool, log: Callable) -> tuple[str, list, list]:
    head = "## 4. Cross-check against the operator-splitting reference\n"
    report = cross_check(out, quick=quick)
    files = [pathlib.Path(f) for f in getattr(report, "files", [])]
    row = Row("cross-check", "cross-check (bcre_mol.validation.crosscheck)", bool(report.passed))
    log(f"cross-check: {'pass' if report.passed else 'FAIL'}")
    # its headings below this section's (its top level becomes ###)
    lines = ["##" + line if line.startswith("#") else line
             for line in report.markdown.strip().splitlines()]
    md = head + "\nFrom `bcre_mol.validation.crosscheck.cross_check` (its own report follows).\n\n"
    md += "\n".join(lines)
    for f in files:   # its plots, unless its text links them already
        if f.suffix == ".png" and f"({f.name})" not in md:
            md += f"\n\n![{f.stem}]({f.name})"
    return md + f"\n\nCross-check result: {_mark(row.passed)}\n", [row], files


# ------------------------------------------------------------------------ 5. figures
def _figures(out: pathlib.Path, quick: bool, log: Callable) -> tuple[str, list, list]:
    head = "## 5. The paper's figures 3-5 (bundled examples)\n"
    variants = examples.EXAMPLE_VARIANTS
    available = examples.list_examples()
    text, files = [head], []
    text.append("Each panel: static phase `h` grey, rolling phase `h + r` on top, at the last "
                "output time (`bcre_mol.plotting.figures.plot_comparison` of "
                "`bcre_mol.examples.comparisons.run_comparison(name)`). The properties are asserted by "
                "the examples' tests.\n")
    for name in PAPER_FIGURES:
        if name not in variants or name not in available:
            text.append(f"* `{name}`: not available.\n")
            continue
        start = _time.perf_counter()
        datasets = run_comparison(name)
        path = plot_comparison(datasets, out / f"{name}.png", title=name)
        files.append(pathlib.Path(path))
        text.append(f"### `{name}`\n\n![{name}]({pathlib.Path(path).name})\n")
        log(f"figure {name}: {_time.perf_counter() - start:.1f} s")
    return "\n".join(text), [], files


_BUILDERS = {"manufactured": _manufactured, "surfaces": _surfaces, "tolerance": _tolerance,
             "temporal": _temporal, "mass": _mass, "cross-check": _cross_check,
             "figures": _figures}


def build_report(outdir, *, quick: bool = False, sections=SECTIONS,
                 log: Callable[[str], None] | None = None, command: str | None = None) -> Report:
    """Run the ``sections`` and write ``outdir/report.md`` (and its PNGs, CSV)."""
    log = log or (lambda message: None)
    out = pathlib.Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    unknown = [s for s in sections if s not in _BUILDERS]
    if unknown:
        raise ValueError(f"unknown report sections {unknown}; allowed {SECTIONS}")
    parts, rows, files, timings = [], [], [], {}
    start_all = _time.perf_counter()
    for name in sections:
        start = _time.perf_counter()
        md, r, f = _BUILDERS[name](out, quick, log)
        timings[name] = _time.perf_counter() - start
        parts.append(md)
        rows += r
        files += f
    total = _time.perf_counter() - start_all
    passed = all(r.passed for r in rows)
    failing = [r for r in rows if not r.passed]
    versions = f"bcre_mol {bcre_mol.__version__}, Python {platform.python_version()}"
    try:
        import sksundae
        versions += f", scikit-sundae {sksundae.__version__}"
    except Exception:  # pragma: no cover
        pass
    command = command or ("bcre-mol validate" + (" --quick" if quick else "")
                          + f" -o {outdir}")
    header = [
        "# bcre-mol validation report\n",
        f"Generated by `{command}` on "
        f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')} "
        f"({'quick' if quick else 'full'} run; {versions}).\n",
        (f"**All {len(rows)} checks pass.**" if passed else
         f"**{len(failing)} of {len(rows)} checks FAIL**: "
         + "; ".join(r.label for r in failing[:5]) + ("; ..." if len(failing) > 5 else "")
         + "."),
        "",
        "Wall time: " + ", ".join(f"{k} {v:.0f} s" for k, v in timings.items())
        + f"; total {total:.0f} s.\n",
    ]
    markdown = "\n".join(header) + "\n" + "\n\n".join(parts) + "\n"
    path = out / "report.md"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(markdown)
    tmp.replace(path)
    return Report(markdown, passed, [path] + files, rows, timings)
