"""Cross-check: the method-of-lines solver against the operator-splitting reference.

Two independent solvers of the same config (:func:`bcre_mol.simulate`, CVODE BDF at a
tight tolerance, and :func:`bcre_mol.validation.splitting.simulate`) are compared at the final
time by the discrete norms ``L1 = sum |d| dx``, ``L2 = sqrt(sum d^2 dx)``,
``Linf = max |d|`` of ``d = R_split - R_mol`` (and the same for ``S``).  Observed orders
are ``log(e_k / e_{k+1}) / log(h_k / h_{k+1})`` between consecutive entries.

Three studies, on smooth periodic cases:

1. **Time step, case "matched"** (the pass criterion for ``dt``): original ``bcre``
   rolling with diffusion ``D``, ``rho_s = 1.5``, ``boutreux`` exchange with curvature,
   no advection (``v = 0``).  Here the two semi-discretisations coincide (central
   ``d2R/dx2``, and the exchange with the same central ``dS/dx``, ``d2S/dx2`` in both),
   so as ``dt -> 0`` the split tends to the MOL's ODE solution on the same grid and the
   difference is the splitting error alone: order 1 (Lie), 2 (Strang).
2. **Grid, case "paper"**: the paper's model (MC/FBE1 with the ``alamino-prado``
   exchange FBE2, curvature, and the ``gradient`` velocity IS1, so all of the rolling
   ``L1 .. L4`` and static ``L1 .. L3`` are active).  Strang with ``dt`` proportional to
   ``dx``; the split on grid ``N`` against the MOL on the same grid ``N``: the two spatial
   discretisations differ (``muscl`` fluxes against central differences) at ``O(dx^2)``
   and so does their difference.  With ``quick=False`` both are also compared with a fine
   MOL reference (block averages of its cells onto grid ``N``), which gives each
   solver's own error.
3. **Time step, case "paper"** (information, not a criterion): on a fixed grid the
   difference in ``R`` falls with ``dt`` until it reaches the ``O(dx^2)`` difference of
   the two spatial discretisations, where it levels off; in ``S`` it falls at first
   order, the ``O(dt dx^2)`` of Lax-Wendroff against the semi-discrete ``b dS/dx``.
   That is why study 1 uses the matched case, where the slope coupling ``b = gamma c``
   is kept weak (``gamma = 0.25``) so that Strang's ``O(dt^2)`` dominates that term.

The MOL runs use ``numerics.slope = "central"`` (the split's ``dS/dx``) and
``advection = "muscl"``; the tolerances are in the report.

Any config (``bcre-mol crosscheck``, :func:`crosscheck_config`): one MOL run and split
runs at the given time steps, all on the Dask engine of :mod:`bcre_mol.studies`.  Where
the two semi-discretisations coincide (:func:`same_semidiscretisation`: a constant
speed, and boundaries the split imposes as the MOL does), the MOL runs with
``advection = "central"`` and ``slope = "central"``, the split's own stencils, so that
the difference is the splitting error alone, with advection on.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

import bcre_mol
from bcre_mol.config.schema import Config, load_config
from bcre_mol.errors import ConfigError
from bcre_mol.io.dataset import atomic_path, write_netcdf
from bcre_mol.pipeline.problem import build_problem
from bcre_mol.studies import call_member, client_for, run_member, run_tasks
from bcre_mol.studies import error_norms as norms   # (L1, L2, Linf) of a cell field
from bcre_mol.studies import restrict               # fine cell averages -> coarse

from . import splitting as split

__all__ = ["CrossCheckReport", "cross_check", "MATCHED_CASE", "PAPER_CASE", "norms",
           "observed_orders", "restrict", "dt_study", "grid_study", "crosscheck_config",
           "same_semidiscretisation", "choose_mol_numerics", "format_crosscheck",
           "plot_crosscheck",
           "write_crosscheck"]

FIELDS = ("R", "S")
NORMS = ("L1", "L2", "Linf")

MATCHED_CASE = """
title = "cross-check: matched (bcre rolling with diffusion, boutreux exchange, v = 0)"
[grid]
x_min = 0.0
x_max = 1.0
cells = 100
[model]
rolling = "bcre"
exchange = "boutreux"
velocity = "constant"
[parameters]
gamma = 0.25
kappa = 0.1
xi = 0.2
rho_s = 1.5
tan_theta_r = 0.5
diffusion = 0.02
v = 0.0
[boundary]
left = "periodic"
right = "periodic"
[initial]
R = "0.3 + 0.1 * sin(2 * pi * x)"
S = "1 + 0.1 * cos(2 * pi * x)"
[time]
t_end = 2.0
outputs = 2
[numerics]
slope = "central"
[solver]
rtol = 1e-10
atol = 1e-12
"""

PAPER_CASE = """
title = "cross-check: paper (MC + alamino-prado FBE2, gradient velocity IS1)"
[grid]
x_min = 0.0
x_max = 1.0
cells = 100
[model]
rolling = "conservative"
exchange = "alamino-prado"
velocity = "gradient"
[parameters]
gamma = 1.0
kappa = 0.01
xi = 0.2
tan_theta_r = 0.5
alpha = -0.02
beta = 0.5
delta = 0.5
[boundary]
left = "periodic"
right = "periodic"
[initial]
R = "0.3 + 0.1 * sin(2 * pi * x)"
S = "1 + 0.1 * cos(2 * pi * x)"
[time]
t_end = 0.5
outputs = 2
[numerics]
advection = "muscl"
limiter = "vanleer"
slope = "central"
[solver]
rtol = 1e-9
atol = 1e-11
"""

#: the studies of ``quick`` and full runs
SETTINGS = {
    True: dict(matched_cells=100, matched_steps=(10, 20, 40, 80, 160),
               grid_cells=(25, 50, 100), steps_per_cell=2, fine_cells=None,
               paper_dt_cells=100, paper_steps=(10, 20, 40, 80, 160)),
    False: dict(matched_cells=200, matched_steps=(10, 20, 40, 80, 160, 320, 640),
                grid_cells=(25, 50, 100, 200, 400), steps_per_cell=2, fine_cells=1600,
                paper_dt_cells=200, paper_steps=(10, 20, 40, 80, 160, 320, 640)),
}
#: pass criteria: minimum observed order (L2, R and S)
MIN_ORDER = {"lie": 0.8, "strang": 1.7, "grid": 1.7}


@dataclass
class CrossCheckReport:
    """What :func:`cross_check` produced: the Markdown table, the verdict, the files."""

    markdown: str
    passed: bool
    files: list[Path]
    dataset: xr.Dataset | None = None
    checks: dict[str, bool] = field(default_factory=dict)


# ------------------------------------------------------------------ measures
def observed_orders(h, e) -> np.ndarray:
    """Orders between consecutive ``(h, e)`` along the first axis (NaN for the first)."""
    h = np.asarray(h, float)
    e = np.asarray(e, float)
    out = np.full(e.shape, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log(e[:-1] / e[1:])
        lh = np.log(h[:-1] / h[1:]).reshape((-1,) + (1,) * (e.ndim - 1))
        out[1:] = ratio / lh
    return out


def _difference(a: xr.Dataset, b: xr.Dataset, dx: float, fine_factor: int = 1) -> np.ndarray:
    """``[[L1, L2, Linf] for R, for S]`` of ``a - b`` at the last time (``b`` restricted)."""
    out = np.empty((len(FIELDS), len(NORMS)))
    for i, name in enumerate(FIELDS):
        ub = b[name].values[-1]
        if fine_factor > 1:
            ub = restrict(ub, fine_factor)
        out[i] = norms(a[name].values[-1] - ub, dx)
    return out


def _case(template: str, cells: int) -> Config:
    return load_config(template).with_overrides({"grid.cells": int(cells)})


# ------------------------------------------------------------------- studies
def dt_study(cfg: Config, steps, splittings=split.SPLITTINGS, mol: xr.Dataset | None = None):
    """Split runs of ``cfg`` with ``t_end / m`` for each ``m`` in ``steps`` against the MOL
    run ``mol`` (computed from ``cfg`` if not given).  Returns ``(dt, differences,
    orders)`` with differences of shape ``(splitting, dt, field, norm)``."""
    if mol is None:
        mol = bcre_mol.simulate(cfg)
    t_end = cfg.time.t_end - float(mol.t.values[0])
    dx = float(mol.x.values[1] - mol.x.values[0])
    dts = np.array([t_end / m for m in steps])
    diff = np.empty((len(splittings), len(dts), len(FIELDS), len(NORMS)))
    for s, name in enumerate(splittings):
        for k, dt in enumerate(dts):
            diff[s, k] = _difference(split.simulate(cfg, dt, name), mol, dx)
    orders = np.stack([observed_orders(dts, diff[s]) for s in range(len(splittings))])
    return dts, diff, orders


def grid_study(template: str, cells, steps_per_cell: int, fine_cells: int | None = None):
    """Strang on each grid with ``t_end / (steps_per_cell * N)`` against the MOL on the
    same grid, and (if ``fine_cells``) both against a fine MOL run."""
    cells = [int(c) for c in cells]
    nf = len(FIELDS), len(NORMS)
    same = np.full((len(cells),) + nf, np.nan)
    split_fine = np.full_like(same, np.nan)
    mol_fine = np.full_like(same, np.nan)
    dts, dxs, mols = [], [], {}
    fine = bcre_mol.simulate(_case(template, fine_cells)) if fine_cells else None
    for k, n in enumerate(cells):
        cfg = _case(template, n)
        mol = bcre_mol.simulate(cfg)
        mols[n] = mol
        dt = (cfg.time.t_end - float(mol.t.values[0])) / (steps_per_cell * n)
        ds = split.simulate(cfg, dt, "strang")
        dx = float(mol.x.values[1] - mol.x.values[0])
        dts.append(dt)
        dxs.append(dx)
        same[k] = _difference(ds, mol, dx)
        if fine is not None and fine_cells % n == 0 and fine_cells >= 4 * n:
            split_fine[k] = _difference(ds, fine, dx, fine_cells // n)
            mol_fine[k] = _difference(mol, fine, dx, fine_cells // n)
    return np.array(dxs), np.array(dts), same, split_fine, mol_fine, mols


# -------------------------------------------------------------------- report
def _fmt(x: float) -> str:
    return "—" if not np.isfinite(x) else f"{x:.3e}"


def _fmt_order(p) -> str:
    return "—" if not np.all(np.isfinite(p)) else " / ".join(f"{v:.2f}" for v in p)


def _norm_header(prefix: str = "") -> str:
    return " | ".join(f"{prefix}{f} {n}" for f in FIELDS for n in NORMS)


def _rows(diff, orders) -> list[str]:
    """Table cells for one entry: six norms, then the orders for R and for S."""
    cells = [_fmt(diff[i, j]) for i in range(len(FIELDS)) for j in range(len(NORMS))]
    cells += [_fmt_order(orders[i]) for i in range(len(FIELDS))]
    return cells


def render_markdown(ds: xr.Dataset) -> str:
    """The report as Markdown (tables of the three studies and the checks)."""
    a = ds.attrs
    lines = [f"# Cross-check: method of lines (CVODE BDF) vs operator-splitting reference",
             "", f"Mode: {'quick' if a['quick'] else 'full'}.  Differences at the final "
             "time, discrete norms L1 = sum|d|dx, L2 = sqrt(sum d^2 dx), Linf = max|d|; "
             "orders (L1 / L2 / Linf) between consecutive rows.", ""]
    lines += [f"## 1. Time step, case \"matched\" ({a['matched_cells']} cells, "
              f"t_end = {a['matched_t_end']:g}; MOL rtol = {a['matched_rtol']:g}, "
              f"atol = {a['matched_atol']:g}, same grid)", "",
              "The two semi-discretisations coincide here, so the difference is the "
              "splitting error: expected order 1 (Lie), 2 (Strang).", "",
              f"| splitting | dt | {_norm_header()} | order R | order S |",
              "|---|---|" + "---|" * 8]
    for s, name in enumerate(ds.splitting.values):
        for k, dt in enumerate(ds.dt.values):
            cells = _rows(ds.dt_difference.values[s, k], ds.dt_order.values[s, k])
            lines.append(f"| {name} | {dt:.4g} | " + " | ".join(cells) + " |")
    lines += ["", f"## 2. Grid, case \"paper\" (Strang, dt = t_end / "
              f"({a['steps_per_cell']} N), t_end = {a['paper_t_end']:g}; MOL rtol = "
              f"{a['paper_rtol']:g}, atol = {a['paper_atol']:g})", "",
              "Split on N cells minus MOL on the same N cells (they differ by their "
              "spatial discretisations, muscl fluxes vs central differences: expected "
              "order 2).", "",
              f"| cells | dx | dt | {_norm_header()} | order R | order S |",
              "|---|---|---|" + "---|" * 8]
    for k, n in enumerate(ds.cells.values):
        cells = _rows(ds.grid_difference.values[k], ds.grid_order.values[k])
        lines.append(f"| {n} | {ds.dx.values[k]:.4g} | {ds.grid_dt.values[k]:.4g} | "
                     + " | ".join(cells) + " |")
    if np.any(np.isfinite(ds.split_fine_difference.values)):
        lines += ["", f"Against a fine MOL reference ({a['fine_cells']} cells, block "
                  "averages): each solver's own error.", "",
                  f"| cells | solver | {_norm_header()} | order R | order S |",
                  "|---|---|" + "---|" * 8]
        for var, label in (("split_fine", "splitting"), ("mol_fine", "MOL")):
            for k, n in enumerate(ds.cells.values):
                d = ds[f"{var}_difference"].values[k]
                if not np.all(np.isfinite(d)):
                    continue
                cells = _rows(d, ds[f"{var}_order"].values[k])
                lines.append(f"| {n} | {label} | " + " | ".join(cells) + " |")
    lines += ["", f"## 3. Time step, case \"paper\" ({a['paper_dt_cells']} cells, same grid; "
              "information)", "",
              "The R difference falls with dt until it meets the O(dx^2) difference of "
              "the two spatial discretisations, then levels off; the S difference keeps "
              "falling at first order, the O(dt dx^2) by which Lax-Wendroff's dt^2 term "
              "departs from the semi-discrete b dS/dx (validation/splitting.py).", "",
              f"| splitting | dt | {_norm_header()} | order R | order S |",
              "|---|---|" + "---|" * 8]
    for s, name in enumerate(ds.splitting.values):
        for k, dt in enumerate(ds.paper_dt.values):
            cells = _rows(ds.paper_dt_difference.values[s, k], ds.paper_dt_order.values[s, k])
            lines.append(f"| {name} | {dt:.4g} | " + " | ".join(cells) + " |")
    lines += ["", "## Checks", ""]
    lines += [f"- {line}" for line in ds.attrs["checks"].splitlines()]
    lines += ["", f"Overall: {'PASS' if a['passed'] else 'FAIL'}.  Wall time "
              f"{a['wall_time_s']:.1f} s.", ""]
    return "\n".join(lines)


def plot(ds: xr.Dataset, path: Path) -> Path:
    """Log-log plot of the L2 differences (matplotlib's object API, Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    fig = Figure(figsize=(13, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    j = NORMS.index("L2")
    color = {"R": "C0", "S": "C3"}
    line = {"lie": "-o", "strang": "--s"}

    def guide(ax, h, e, p, label):
        h = np.asarray(h)
        ax.loglog(h, 0.4 * e * (h / h[0]) ** p, ":", color="gray", label=label)

    for s, name in enumerate(ds.splitting.values):
        for i, f in enumerate(FIELDS):
            for ax, var, dt in ((axes[0], "dt_difference", "dt"),
                                (axes[2], "paper_dt_difference", "paper_dt")):
                ax.loglog(ds[dt].values, ds[var].values[s, :, i, j], line[name],
                          color=color[f], label=f"{name}, {f}")
    guide(axes[0], ds.dt.values, ds.dt_difference.values[0, 0, 0, j], 1, "order 1")
    guide(axes[0], ds.dt.values, ds.dt_difference.values[1, 0, 0, j], 2, "order 2")
    axes[0].set(title="1. dt, matched case (same grid)", xlabel="dt",
                ylabel="L2 difference at t_end")
    comparisons = (("grid_difference", "-o", "split - MOL (same grid)"),
                   ("split_fine_difference", "--^", "split - fine MOL"),
                   ("mol_fine_difference", ":v", "MOL - fine MOL"))
    for var, style, label in comparisons:
        for i, f in enumerate(FIELDS):
            e = ds[var].values[:, i, j]
            if np.any(np.isfinite(e)):
                axes[1].loglog(ds.dx.values, e, style, color=color[f], label=f"{label}, {f}")
    guide(axes[1], ds.dx.values, ds.grid_difference.values[0, 0, j], 2, "order 2")
    axes[1].set(title="2. grid, paper case (Strang, dt ~ dx)", xlabel="dx")
    axes[2].set(title="3. dt, paper case (R levels off at O(dx^2))", xlabel="dt")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.legend(fontsize=7)
    with atomic_path(path, ".png.tmp") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return Path(path)


def _checks(ds: xr.Dataset) -> dict[str, bool]:
    j = NORMS.index("L2")
    out = {}
    for s, name in enumerate(ds.splitting.values):
        p = ds.dt_order.values[s, 1:, :, j]
        out[f"dt study: {name} observed L2 orders (R, S) >= {MIN_ORDER[name]} "
            f"(min {np.nanmin(p):.2f})"] = bool(np.all(p >= MIN_ORDER[name]))
    p = ds.grid_order.values[1:, :, j]
    out[f"grid study: split - MOL on the same grid, mean L2 order (R, S) >= "
        f"{MIN_ORDER['grid']} (R {np.mean(p[:, 0]):.2f}, S {np.mean(p[:, 1]):.2f})"] = bool(
        np.all(np.mean(p, axis=0) >= MIN_ORDER["grid"]))
    return out


def cross_check(outdir, *, quick: bool) -> CrossCheckReport:
    """Run the three studies (module doc), write ``crosscheck.md``, ``crosscheck.nc`` and
    ``crosscheck.png`` into ``outdir`` and return the report.

    ``quick=True`` uses coarser grids and fewer steps (well under a minute);
    ``quick=False`` refines further and adds the fine-reference comparison.
    """
    import time
    start = time.perf_counter()
    st = SETTINGS[bool(quick)]
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)

    matched = _case(MATCHED_CASE, st["matched_cells"])
    dts, dt_diff, dt_ord = dt_study(matched, st["matched_steps"])

    dxs, gdts, same, split_fine, mol_fine, mols = grid_study(
        PAPER_CASE, st["grid_cells"], st["steps_per_cell"], st["fine_cells"])
    paper = _case(PAPER_CASE, st["paper_dt_cells"])
    pdts, p_diff, p_ord = dt_study(paper, st["paper_steps"],
                                   mol=mols.get(st["paper_dt_cells"]))

    dims4 = ("splitting", "dt", "field", "norm")
    pdims = ("splitting", "paper_dt", "field", "norm")
    gdims = ("cells", "field", "norm")
    ds = xr.Dataset(
        {
            "dt_difference": (dims4, dt_diff, {"long_name": "split - MOL, matched case"}),
            "dt_order": (dims4, dt_ord, {"long_name": "observed order in dt"}),
            "paper_dt_difference": (pdims, p_diff, {"long_name": "split - MOL, paper case"}),
            "paper_dt_order": (pdims, p_ord, {"long_name": "observed order in dt"}),
            "grid_dt": ("cells", gdts, {"long_name": "split time step"}),
            "dx": ("cells", dxs, {"long_name": "cell width"}),
            "grid_difference": (gdims, same, {"long_name": "split(N) - MOL(N)"}),
            "grid_order": (gdims, observed_orders(dxs, same), {"long_name": "order in dx"}),
            "split_fine_difference": (gdims, split_fine,
                                      {"long_name": "split(N) - fine MOL restricted to N"}),
            "split_fine_order": (gdims, observed_orders(dxs, split_fine),
                                 {"long_name": "order in dx"}),
            "mol_fine_difference": (gdims, mol_fine,
                                    {"long_name": "MOL(N) - fine MOL restricted to N"}),
            "mol_fine_order": (gdims, observed_orders(dxs, mol_fine),
                               {"long_name": "order in dx"}),
        },
        coords={"splitting": list(split.SPLITTINGS), "dt": dts, "paper_dt": pdts,
                "cells": np.array(st["grid_cells"]), "field": list(FIELDS),
                "norm": list(NORMS)},
    )
    ds.attrs.update(
        quick=int(bool(quick)), matched_cells=st["matched_cells"],
        matched_t_end=matched.time.t_end, matched_rtol=matched.solver.rtol,
        matched_atol=matched.solver.atol, paper_t_end=paper.time.t_end,
        paper_rtol=paper.solver.rtol, paper_atol=paper.solver.atol, paper_dt_cells=st["paper_dt_cells"],
        steps_per_cell=st["steps_per_cell"], fine_cells=st["fine_cells"] or 0,
        matched_config=matched.to_toml(), paper_config=paper.to_toml(),
        description=__doc__.split("\n\n")[0],
    )
    checks = _checks(ds)
    passed = all(checks.values())
    ds.attrs["checks"] = "\n".join(f"{'PASS' if v else 'FAIL'}: {k}" for k, v in checks.items())
    ds.attrs["passed"] = int(passed)
    ds.attrs["wall_time_s"] = time.perf_counter() - start
    markdown = render_markdown(ds)

    md_path, nc_path, png_path = (outdir / f"crosscheck.{e}" for e in ("md", "nc", "png"))
    with atomic_path(md_path, ".md.tmp") as tmp:
        tmp.write_text(markdown)
    write_netcdf(ds, nc_path)
    plot(ds, png_path)
    return CrossCheckReport(markdown=markdown, passed=passed,
                            files=[md_path, nc_path, png_path], dataset=ds, checks=checks)


# ============================================================ cross-check of any config
#: the MOL's numerics for a cross-check: ``auto`` (central where the two
#: semi-discretisations coincide, else the config's), ``central``, ``config``
MOL_NUMERICS = ("auto", "central", "config")
#: ``auto`` takes central advection only if the initial ``R`` stays above this fraction
#: of its maximum: central face states are not positive, and where ``R`` comes near 0
#: their undershoots against CVODE's ``R >= 0`` constraint stall the MOL (the default
#: avalanche, a Gaussian heap of rolling grains on a bare pile, reaches
#: ``solver.max_steps`` before ``t = 2.6`` at rtol 1e-9)
POSITIVE_FRACTION = 0.01
CENTRAL = {"numerics.advection": "central", "numerics.slope": "central"}


def _constant_speed(cfg: Config) -> float | None:
    """The rolling velocity if it is one constant, else ``None``."""
    velocity, p = cfg.model.velocity, cfg.parameters
    if velocity == "constant":
        return p.v
    if velocity == "gradient" and p.alpha == 0.0 and p.beta == 0.0:
        return p.delta
    return None


def same_semidiscretisation(cfg: Config) -> tuple[bool, str]:
    """Whether the MOL with ``advection = slope = "central"`` has, on the same grid, the
    split's semi-discretisation (so that as ``dt -> 0`` the split tends to the MOL's ODE
    solution and their difference is the splitting error alone), and if not, why.

    The split writes the flux divergence as ``f(R) dR/dx + g d2R/dx2 + k (dR/dx)^2`` with
    central differences; for a constant speed ``c`` that is the MOL's ``-(F_{i+1/2} -
    F_{i-1/2}) / dx`` with central face states exactly, and every exchange law has the
    same central ``dS/dx``, ``|dS/dx|`` and ``d2S/dx2`` in both.  At a ``wall`` or
    ``inflow`` face the split imposes the face value ``F_b / c`` through odd ghosts when
    ``c`` points into the domain: that reproduces the MOL's face flux for the advection
    but not for a diffusion ``D`` (``rolling = "bcre"``), and nothing reproduces a wall
    that grains run into.  ``tests/test_crosscheck_config.py`` checks every case
    against the split's own step.
    """
    c = _constant_speed(cfg)
    if c is None:
        return False, (f"model.velocity = '{cfg.model.velocity}' is not a constant "
                       f"speed: the split advects in the non-conservative form f(R) dR/dx "
                       f"(+ g d2R/dx2 + k (dR/dx)^2), the MOL as the divergence of face "
                       f"fluxes; they differ at O(dx^2)")
    b = cfg.boundary
    if b.left == "periodic":
        return True, "periodic boundaries, constant speed"
    D = cfg.parameters.diffusion if cfg.model.rolling == "bcre" else 0.0
    left, right = b.left, b.right
    if left == "wall":
        if c < 0.0:
            return False, (f"boundary.left = 'wall' with speed {c:g} < 0: grains run into "
                           f"the wall, which the split cannot hold")
        if c > 0.0 and D != 0.0:
            return False, ("boundary.left = 'wall' with diffusion: the split's odd ghost "
                           "cells do not give the MOL's zero diffusive flux")
    elif left == "inflow":
        if c < 0.0:
            return False, (f"boundary.left = 'inflow' with speed {c:g} < 0: the split "
                           f"cannot impose the inflow")
        if c == 0.0 and b.inflow_flux != 0.0:
            return False, ("boundary.left = 'inflow' with speed 0: the split cannot "
                           "impose an inflow that nothing carries")
        if c > 0.0 and D != 0.0:
            return False, ("boundary.left = 'inflow' with diffusion: the split's odd ghost "
                           "cells do not give the MOL's face flux")
    if right == "wall":
        if c > 0.0:
            return False, (f"boundary.right = 'wall' with speed {c:g} > 0: grains run into "
                           f"the wall, which the split cannot hold")
        if c < 0.0 and D != 0.0:
            return False, ("boundary.right = 'wall' with diffusion: the split's odd ghost "
                           "cells do not give the MOL's zero diffusive flux")
    return True, f"constant speed {c:g}, boundaries {left} / {right}"


def choose_mol_numerics(cfg: Config, numerics: str = "auto", problem=None,
                        ) -> tuple[bool, bool, str]:
    """``(central, same, reason)``: whether the cross-check's MOL runs with central
    advection and slope, whether that is the split's semi-discretisation
    (:func:`same_semidiscretisation`), and why (see :func:`crosscheck_config`)."""
    same, reason = same_semidiscretisation(cfg)
    if numerics != "auto":
        return numerics == "central", same, reason
    if not same:
        return False, same, reason
    if problem is None:
        problem = build_problem(cfg)
    R0 = problem.system.fields(problem.y0)["R"]
    if R0.max() > 0 and R0.min() >= POSITIVE_FRACTION * R0.max():
        return True, same, reason
    return False, same, (f"{reason}; but the initial R comes near 0 (min {R0.min():.3g}, "
                         f"max {R0.max():.3g}), where central advection, which is not "
                         f"positive, undershoots and CVODE's R >= 0 constraint stalls it; "
                         f"--numerics central forces it")


def _split_run(config_toml: str, dt: float, splitting: str) -> xr.Dataset:
    """One member of a cross-check in a worker (module level: workers import it)."""
    return split.simulate(config_toml, dt, splitting)


def _check_dts(dts) -> list[float]:
    out = []
    for v in dts:
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ConfigError(f"--dt {v!r}: must be a number > 0") from None
        if not (np.isfinite(v) and v > 0.0):
            raise ConfigError(f"--dt {v!r}: each time step must be finite and > 0")
        out.append(v)
    if not out:
        raise ConfigError("--dt: give at least one time step")
    if len(set(out)) != len(out):
        raise ConfigError(f"--dt {','.join(map(repr, out))}: a time step is repeated")
    return sorted(out, reverse=True)


def crosscheck_config(config, dt, *, splittings=split.SPLITTINGS, numerics: str = "auto",
                      mol_rtol: float | None = None, client=None, workers: int | None = None,
                      scheduler: str | None = None, progress: bool | None = None) -> xr.Dataset:
    """The splitting reference against the MOL for any config, every run on Dask.

    One MOL run (``bcre_mol.simulate``) and one split run per time step in ``dt`` and
    per splitting, both with ``time.outputs = 2`` (intermediate outputs would cap the
    split's step at the output interval), compared at ``t_end``: ``difference(splitting, dt, field,
    norm)`` of ``split - MOL``, its ``order`` in ``dt`` between successive steps, the
    split's ``dt_used``, ``mass_error`` (at the last time), ``status`` and ``message``.

    ``numerics``: the MOL's discretisation.  ``auto``: where
    :func:`same_semidiscretisation` holds and the initial ``R`` stays away from 0
    (:data:`POSITIVE_FRACTION`), central advection and slope (the difference is then the
    splitting error: order 1 for Lie, 2 for Strang, down to the MOL's own time error),
    else the config's own (the difference levels off at the gap between the two spatial
    discretisations); ``central`` or ``config`` force one.  ``mol_rtol``: the
    MOL's rtol (default ``min(solver.rtol, 1e-9)``, atol scaled alike).  A config the
    split cannot represent, or bad arguments, raise :class:`ConfigError` before
    anything runs.
    """
    cfg = load_config(config)
    dts = _check_dts(np.atleast_1d(dt) if not isinstance(dt, (list, tuple)) else dt)
    splittings = tuple(splittings)
    for s in splittings:
        if s not in split.SPLITTINGS:
            raise ConfigError(f"--splitting {s}: allowed {', '.join(split.SPLITTINGS)}")
    if not splittings or len(set(splittings)) != len(splittings):
        raise ConfigError(f"--splitting {','.join(splittings)}: give each of "
                          f"{', '.join(split.SPLITTINGS)} at most once, at least one")
    if numerics not in MOL_NUMERICS:
        raise ConfigError(f"--numerics {numerics}: allowed {', '.join(MOL_NUMERICS)}")
    problem = build_problem(cfg)
    split.SplitScheme(problem, splittings[0])               # refuses what it cannot split
    central, same, reason = choose_mol_numerics(cfg, numerics, problem)
    s = cfg.solver
    rtol = float(mol_rtol) if mol_rtol is not None else min(s.rtol, 1e-9)
    if not (0.0 < rtol < 1.0):
        raise ConfigError(f"--mol-rtol {mol_rtol!r}: must be in (0, 1)")
    atol = s.atol * rtol / s.rtol
    # compared at t_end only: intermediate outputs would cap the split's step at the
    # output interval (and make a dt ladder above it meaningless)
    cfg = cfg.with_overrides({"time.outputs": 2})
    mol_cfg = cfg.with_overrides({**(CENTRAL if central else {}),
                                  "solver.rtol": rtol, "solver.atol": atol})
    toml = cfg.to_toml()
    tasks = [(run_member, (mol_cfg.to_toml(),))]
    tasks += [(call_member, (_split_run, toml, d, name)) for name in splittings for d in dts]
    outcomes = [None] * len(tasks)
    with client_for(client, workers, scheduler) as c:
        for i, out in run_tasks(c, tasks, progress=progress, desc="crosscheck"):
            outcomes[i] = out
    mol = outcomes[0]
    shape = (len(splittings), len(dts))
    diff = np.full(shape + (len(FIELDS), len(NORMS)), np.nan)
    used, mass_err, wall = np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan)
    status = np.full(shape, "", dtype=object)
    message = np.full(shape, "", dtype=object)
    for j, name in enumerate(splittings):
        for k in range(len(dts)):
            out = outcomes[1 + j * len(dts) + k]
            status[j, k], message[j, k], wall[j, k] = out.status, out.message, out.wall_time_s
            ds = out.dataset
            if ds is None:
                continue
            used[j, k] = float(ds.attrs.get("dt_used", np.nan))
            mass_err[j, k] = float(ds["mass_error"].values[-1])
            if out.status == "ok" and mol.status == "ok":
                dx = float(ds.x_edges[1] - ds.x_edges[0])
                diff[j, k] = _difference(ds, mol.dataset, dx)
    # orders against the step actually used (an output interval holds whole steps)
    order = np.stack([observed_orders(used[j], diff[j]) for j in range(len(splittings))])
    dims = ("splitting", "dt", "field", "norm")
    t_end = (float(mol.dataset["t"].values[-1]) if mol.dataset is not None
             else cfg.time.t_end)
    result = xr.Dataset(
        {
            "difference": (dims, diff, {"long_name": "norm of split - MOL at the last "
                                                     "output time", "units": "1"}),
            "order": (dims, order, {"long_name": "observed order in dt from the previous "
                                                 "(larger) time step", "units": "1"}),
            "dt_used": (dims[:2], used, {"long_name": "split step actually used (output "
                                                      "intervals hold whole steps)"}),
            "mass_error": (dims[:2], mass_err, {"long_name": "split mass_error at the last "
                                                             "output time", "units": "1"}),
            "wall_time_s": (dims[:2], wall, {"long_name": "wall time of the split run",
                                             "units": "s"}),
            "status": (dims[:2], status.astype(str), {"long_name": "split run outcome"}),
            "message": (dims[:2], message.astype(str), {"long_name": "split run message"}),
        },
        coords={"splitting": list(splittings), "dt": np.asarray(dts),
                "field": list(FIELDS), "norm": list(NORMS)},
        attrs={
            "title": f"cross-check of {cfg.title}", "time": t_end,
            "same_semidiscretisation": int(same), "reason": reason,
            "mol_numerics": "central advection and slope" if central else
            f"the config's (advection = {cfg.numerics.advection}, slope = "
            f"{cfg.numerics.slope})",
            "matched": int(central and same),
            "mol_rtol": rtol, "mol_atol": atol, "mol_status": mol.status,
            "mol_message": mol.message, "mol_steps": int(mol.dataset.attrs.get("steps", -1))
            if mol.dataset is not None else -1,
            "mol_wall_time_s": mol.wall_time_s, "config": toml,
            "mol_config": mol_cfg.to_toml(),
        },
    )
    return result


def format_crosscheck(ds: xr.Dataset) -> str:
    """The cross-check as a plain-text table (what ``bcre-mol crosscheck`` prints)."""
    a = ds.attrs
    if a["matched"]:
        expect = ("same semi-discretisation (" + a["reason"] + "): the difference is the "
                  "splitting error, expected order 1 (lie) and 2 (strang) until it meets "
                  "the MOL's own error (rtol)")
    elif a["same_semidiscretisation"]:
        expect = ("the MOL keeps the config's numerics (" + a["reason"] + "): the "
                  "difference levels off at the gap between the two spatial "
                  "discretisations")
    else:
        expect = ("different semi-discretisations (" + a["reason"] + "): the difference "
                  "falls with dt until it meets their O(dx^p) gap, then levels off")
    lines = [f"{a['title']}: splitting reference - MOL at t = {a['time']:g}",
             f"MOL: {a['mol_numerics']}, rtol = {a['mol_rtol']:g}, atol = "
             f"{a['mol_atol']:g}: {a['mol_status']}", expect, "",
             f"{'splitting':>9} {'dt':>10} {'dt used':>10}"
             + "".join(f" {f + ' ' + n:>10}" for f in FIELDS for n in NORMS)
             + "".join(f" {'p ' + f + ' L2':>7}" for f in FIELDS)
             + f" {'mass_error':>11}  status"]
    j2 = NORMS.index("L2")
    for s in ds.splitting.values:
        for k, dt in enumerate(ds.dt.values):
            d = ds.difference.sel(splitting=s).values[k]
            p = ds.order.sel(splitting=s).values[k, :, j2]
            row = f"{s:>9} {dt:>10.4g} {ds.dt_used.sel(splitting=s).values[k]:>10.4g}"
            row += "".join(f" {v:>10.3e}" if np.isfinite(v) else f" {'-':>10}"
                           for v in d.ravel())
            row += "".join(f" {v:>7.2f}" if np.isfinite(v) else f" {'-':>7}" for v in p)
            me = ds.mass_error.sel(splitting=s).values[k]
            row += f" {me:>11.2e}" if np.isfinite(me) else f" {'-':>11}"
            lines.append(row + f"  {ds.status.sel(splitting=s).values[k]}")
    return "\n".join(lines)


def plot_crosscheck(ds: xr.Dataset, path) -> Path:
    """Log-log ``split - MOL`` (L2 solid, Linf dashed) against ``dt`` for ``R`` and ``S``,
    with order-1 and order-2 guides (matplotlib's Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    dt = ds.dt.values
    marker = {"lie": "o", "strang": "s"}
    for j, s in enumerate(ds.splitting.values):
        for i, f in enumerate(FIELDS):
            for n, style in (("L2", "-"), ("Linf", "--")):
                e = ds.difference.sel(splitting=s, field=f, norm=n).values
                ok = np.isfinite(e) & (e > 0)
                ax.loglog(dt[ok], e[ok], style + marker.get(str(s), "^"), color=f"C{i}",
                          mfc="none" if n == "Linf" else None, label=f"{s}, {f} {n}")
    e0 = ds.difference.sel(norm="L2").values[..., 0, :]
    if np.any(np.isfinite(e0)):
        top = float(np.nanmax(e0))
        for p, style in ((1, ":"), (2, "-.")):
            ax.loglog(dt, top * (dt / dt[0]) ** p, style, color="0.5", label=f"order {p}")
    ax.set(xlabel="dt", ylabel=f"|split - MOL| at t = {ds.attrs['time']:g}",
           title=f"{ds.attrs['title']}\nMOL: {ds.attrs['mol_numerics']}")
    ax.title.set_fontsize("medium")
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="x-small", ncol=2)
    with atomic_path(path, ".png.tmp") as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    return Path(path)


def write_crosscheck(ds: xr.Dataset, outdir) -> list[Path]:
    """``DIR/crosscheck.nc``, ``.csv`` (one row per splitting, dt, field, norm) and
    ``.png``, each written atomically."""
    import csv

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    nc = write_netcdf(ds, out / "crosscheck.nc")
    csv_path = out / "crosscheck.csv"
    with atomic_path(csv_path, ".csv.tmp") as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["splitting", "dt", "dt_used", "field", "norm", "difference", "order",
                        "mass_error", "status"])
            for s in ds.splitting.values:
                for k, dt in enumerate(ds.dt.values):
                    for f in FIELDS:
                        for n in NORMS:
                            sel = dict(splitting=s, field=f, norm=n)
                            w.writerow([s, repr(float(dt)),
                                        repr(float(ds.dt_used.sel(splitting=s).values[k])),
                                        f, n,
                                        repr(float(ds.difference.sel(sel).values[k])),
                                        repr(float(ds.order.sel(sel).values[k])),
                                        repr(float(ds.mass_error.sel(splitting=s).values[k])),
                                        ds.status.sel(splitting=s).values[k]])
    return [nc, csv_path, plot_crosscheck(ds, out / "crosscheck.png")]
