"""Grid and tolerance convergence of any config, without an exact solution.

Grid ladder (``cells = [n_0 < n_1 < ... < n_L]``, nested: each a multiple of the one
before).  Every member is the config on one grid, run by :func:`~bcre_mol.studies.sweep`.
At the comparison time (default the last output time):

* ``error`` of grid ``k`` against the finest: the norms of ``u_k - A u_L``, where ``A``
  averages the fine cells onto the coarse ones (cell averages of nested grids);
* ``order`` from grid ``k-1`` to grid ``k``: ``log(e_{k-1} / e_k) / log(n_k / n_{k-1})``.
  Measured against the finest grid rather than the exact solution, the last order is
  biased upwards (for ratio 2 and order 2 by ``log2(5/4) = 0.32``);
* ``difference`` of successive grids, ``u_k - A u_{k+1}``, and its ``order_difference``,
  which has no such bias (``u_k - u_{k+1} ~ C h_k^p (1 - 2^-p)`` for ratio 2);
* ``value`` of scalar functionals (:data:`~bcre_mol.studies.FUNCTIONALS`) on every grid
  and their Richardson extrapolation from the three finest grids,
  ``f(h) = f_0 + C h^p``: ``richardson`` (``f_0``), ``richardson_order`` (``p``) and
  ``richardson_error`` (``|f_0 - f_L|``, the error estimate of the finest grid).

Tolerance ladder (``rtols``, one grid): each member runs with ``solver.rtol = r`` and
``solver.atol`` scaled by the same factor as ``rtol`` (the config's ratio ``atol/rtol``
is kept); errors are against the tightest tolerance, ``order`` is the slope
``d log(error) / d log(rtol)``.

Norms of a cell field ``e`` on cells of width ``dx``: ``L1 = sum |e| dx``,
``L2 = sqrt(sum e^2 dx)``, ``Linf = max |e|``.
"""
from __future__ import annotations

import csv
import math
import pathlib
from collections.abc import Sequence

import numpy as np
import xarray as xr

from ..config import load_config
from ..errors import ConfigError
from ..output import atomic_path, last_state, write_netcdf
from ..plotting import new_figure, save_figure
from ..problem import output_times
from .functionals import DEFAULT_FUNCTIONALS, FUNCTIONALS, cell_width, check_functionals
from .sweeps import member, sweep

__all__ = ["converge", "error_norms", "restrict", "observed_orders", "richardson",
           "format_table", "write_outputs", "plot_convergence", "FIELDS", "NORMS"]

FIELDS = ("R", "S", "h", "r", "v", "exchange")
NORMS = ("L1", "L2", "Linf")
#: errors at or below this fraction of the field's size are round-off: no order
ROUND_OFF = 1e-13


# ------------------------------------------------------------------------ measures
def error_norms(e: np.ndarray, dx: float) -> tuple[float, float, float]:
    """``(L1, L2, Linf)`` of a cell field ``e`` on cells of width ``dx``."""
    e = np.asarray(e, float)
    a = np.abs(e)
    return float(a.sum() * dx), float(np.sqrt((e * e).sum() * dx)), float(a.max(initial=0.0))


def restrict(u: np.ndarray, factor: int) -> np.ndarray:
    """Averages of ``factor`` consecutive cells: fine cell averages onto a nested coarse
    grid (``len(u)`` a multiple of ``factor``)."""
    u = np.asarray(u, float)
    return u.reshape(-1, int(factor)).mean(axis=1)


def observed_orders(h: Sequence[float], e: np.ndarray, tiny: float = 0.0) -> np.ndarray:
    """``log(e_{k-1} / e_k) / log(h_{k-1} / h_k)`` along the last axis of ``e`` (``NaN``
    for ``k = 0`` and wherever an error is ``<= tiny`` or not finite)."""
    h = np.asarray(h, float)
    e = np.asarray(e, float)
    out = np.full(e.shape, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log(e[..., :-1] / e[..., 1:]) / np.log(h[:-1] / h[1:])
    bad = ~(np.isfinite(p) & (e[..., :-1] > tiny) & (e[..., 1:] > tiny))
    p[bad] = np.nan
    out[..., 1:] = p
    return out


def richardson(h: Sequence[float], f: Sequence[float]) -> tuple[float, float, float]:
    """``(f_0, p, |f_0 - f_3|)`` for ``f(h) = f_0 + C h^p`` through three points
    ``h_1 > h_2 > h_3``; ``NaN`` if the differences do not shrink monotonically."""
    h1, h2, h3 = (float(v) for v in h)
    f1, f2, f3 = (float(v) for v in f)
    e21, e32 = f2 - f1, f3 - f2
    nan = (math.nan, math.nan, math.nan)
    if not all(map(math.isfinite, (f1, f2, f3))) or e32 == 0.0 or e21 / e32 <= 1.0:
        return nan
    ratio = e21 / e32                 # = (h1^p - h2^p) / (h2^p - h3^p), > 1 if converging
    r21, r32 = h1 / h2, h2 / h3
    if abs(r21 - r32) <= 1e-12 * r32:
        p = math.log(ratio) / math.log(r32)
    else:
        from scipy.optimize import brentq

        def g(q):
            return (h1 ** q - h2 ** q) / (h2 ** q - h3 ** q) - ratio
        try:
            p = brentq(g, 1e-3, 20.0)
        except ValueError:
            return nan
    C = e32 / (h3 ** p - h2 ** p)
    f0 = f3 - C * h3 ** p
    return f0, p, abs(f0 - f3)


# ------------------------------------------------------------------------ checking
def _ladder(values, option: str, kind: type) -> list:
    try:
        out = [kind(v) for v in values]
    except (TypeError, ValueError):
        raise ConfigError(f"{option} {values!r}: expected a list of numbers") from None
    if len(out) < 3:
        raise ConfigError(f"{option} {','.join(map(str, out))}: give at least three values "
                          f"(two errors against the finest, one observed order)")
    if len(set(out)) != len(out):
        raise ConfigError(f"{option} {','.join(map(str, out))}: a value is repeated")
    return out


def _check_cells(cells) -> list[int]:
    for v in cells:
        if isinstance(v, bool) or (isinstance(v, float) and not float(v).is_integer()):
            raise ConfigError(f"--cells {v!r}: the numbers of cells must be integers")
    cells = sorted(_ladder(cells, "--cells", int))
    for a, b in zip(cells, cells[1:]):
        if b % a:
            raise ConfigError(f"--cells {','.join(map(str, cells))}: the grids must be nested "
                              f"(each a multiple of the one before; {b} is not a multiple "
                              f"of {a})")
    return cells


def _check_rtols(rtols) -> list[float]:
    rtols = sorted(_ladder(rtols, "--rtol", float), reverse=True)
    for r in rtols:
        if not (0.0 < r < 1.0):
            raise ConfigError(f"--rtol {r!r}: each tolerance must be in (0, 1)")
    return rtols


def _check_fields(fields) -> tuple[str, ...]:
    fields = tuple(fields)
    if not fields:
        raise ConfigError(f"--fields: give at least one of {', '.join(FIELDS)}")
    for f in fields:
        if f not in FIELDS:
            raise ConfigError(f"--fields {f}: unknown field (allowed: {', '.join(FIELDS)})")
    return fields


def _time_index(ds: xr.Dataset, time: float) -> int | None:
    t = np.asarray(ds["t"].values, float)
    k = int(np.argmin(np.abs(t - time)))
    return k if abs(t[k] - time) <= 1e-12 * max(1.0, abs(time)) else None


def _output_times(cfg) -> np.ndarray:
    restart = cfg.initial.restart
    t0 = last_state(restart)[0] if restart is not None else 0.0
    return output_times(cfg, t0)


# ---------------------------------------------------------------------- converge()
def converge(config, *, cells: Sequence[int] | None = None,
             rtols: Sequence[float] | None = None, fields: Sequence[str] = ("R", "S"),
             functionals: Sequence[str] = DEFAULT_FUNCTIONALS, time: float | None = None,
             client=None, workers: int | None = None, scheduler: str | None = None,
             progress: bool | None = None) -> xr.Dataset:
    """A grid ladder (``cells``) or a tolerance ladder (``rtols``) of ``config`` on Dask.

    Returns a Dataset on the ladder dimension (``cells`` or ``rtol``), ``field``,
    ``norm`` and ``functional`` with ``error``, ``order``, ``difference``,
    ``order_difference``, ``value`` (and for grids ``richardson``, ``richardson_order``,
    ``richardson_error``), the members' ``status``, ``steps``, ``rhs_evals`` and
    ``wall_time_s`` (module doc).  ``time``: an output time to compare at (default the
    last).  Bad input raises :class:`ConfigError` before anything runs.
    """
    cfg = load_config(config)
    if (cells is None) == (rtols is None):
        raise ConfigError("converge: give either --cells (a grid ladder) or --rtol "
                          "(a tolerance ladder on one grid), not both")
    if cells is not None and cfg.grid.surface:
        raise ConfigError(f"converge --cells: a grid ladder of a surface (grid.cells = "
                          f"{list(cfg.grid.cells)}) is not supported yet; run it as a sweep "
                          f"of grid.cells lists, or use --rtol")
    fields = _check_fields(fields)
    functionals = check_functionals(functionals)
    times = _output_times(cfg)
    if time is None:
        time = float(times[-1])
    else:
        time = float(time)
        if not np.any(np.abs(times - time) <= 1e-12 * max(1.0, abs(time))):
            raise ConfigError(f"--time {time:g}: not an output time of the config "
                              f"(time.outputs; the last is {times[-1]:g})")
    if cells is not None:
        ladder, axis = _check_cells(cells), "cells"
        vary, zipped = {"grid.cells": ladder}, False
    else:
        ladder, axis = _check_rtols(rtols), "rtol"
        scale = cfg.solver.atol / cfg.solver.rtol
        vary = {"solver.rtol": ladder, "solver.atol": [scale * r for r in ladder]}
        zipped = True
    tree = sweep(cfg, vary, zip=zipped, client=client, workers=workers,
                 scheduler=scheduler, progress=progress)
    summary = tree.ds
    snaps = []
    for k in range(len(ladder)):
        where = {"grid.cells": ladder[k]} if axis == "cells" else {"member": k}
        status = str(np.asarray(summary["status"].sel(where).values).item())
        snap = None
        if status == "ok":
            ds = member(tree, **where)
            i = _time_index(ds, time)
            snap = None if i is None else ds.isel(t=i)
        snaps.append(snap)
    ds = _analyse(ladder, axis, snaps, fields, functionals, cfg)
    for name in ("status", "message", "steps", "rhs_evals", "wall_time_s"):
        # one varied key (grid.cells) or one zipped member dimension: ladder order
        ds[name] = (axis, np.asarray(summary[name].values).ravel(), summary[name].attrs)
    if axis == "rtol":
        ds["atol"] = ("rtol", np.asarray(vary["solver.atol"]), {"long_name": "solver.atol"})
    ds.attrs.update(time=time, config=cfg.to_toml(), title=f"convergence of {cfg.title}",
                    kind="grid" if axis == "cells" else "tolerance",
                    reference=f"{ladder[-1]} cells" if axis == "cells"
                    else f"rtol = {ladder[-1]:g}",
                    fields=" ".join(fields), description=__doc__.split("\n\n")[0])
    return ds


def _analyse(ladder, axis, snaps, fields, functionals, cfg) -> xr.Dataset:
    L = len(ladder)
    length = cfg.grid.x_max - cfg.grid.x_min
    if axis == "cells":
        h = np.array([length / n for n in ladder])
    else:
        h = np.asarray(ladder, float)
    shape = (len(fields), len(NORMS), L)
    error = np.full(shape, np.nan)
    diff = np.full(shape, np.nan)
    ref = snaps[-1]
    tiny = np.zeros(len(fields))
    for i, f in enumerate(fields):
        if ref is not None:
            tiny[i] = ROUND_OFF * max(1.0, float(np.max(np.abs(ref[f].values))))
        for k in range(L - 1):
            a, b, fine = snaps[k], snaps[k + 1], snaps[-1]
            if a is None:
                continue
            dx = cell_width(a)

            def onto(s):
                u = np.asarray(s[f].values, float)
                return restrict(u, u.size // a.sizes["x"]) if axis == "cells" else u

            if fine is not None:
                error[i, :, k] = error_norms(a[f].values - onto(fine), dx)
            if b is not None:
                diff[i, :, k] = error_norms(a[f].values - onto(b), dx)
    order = np.stack([observed_orders(h, error[i], tiny[i]) for i in range(len(fields))])
    order_diff = np.stack([observed_orders(h, diff[i], tiny[i]) for i in range(len(fields))])
    values = np.full((len(functionals), L), np.nan)
    for k, s in enumerate(snaps):
        if s is not None:
            dx = cell_width(s)
            values[:, k] = [FUNCTIONALS[name](s, dx) for name in functionals]
    if axis == "cells":
        hl = {"dx": ("cells", h, {"long_name": "cell width", "units": "1"})}
        coord = np.asarray(ladder, np.int64)
    else:
        hl = {}
        coord = np.asarray(ladder, float)
    dims = ("field", "norm", axis)
    against = "the finest grid" if axis == "cells" else "the tightest tolerance"
    by = "grid" if axis == "cells" else "tolerance"
    order_text = ("observed order from the previous grid" if axis == "cells"
                  else "slope d log(error) / d log(rtol) from the previous tolerance")
    data = {
        **hl,
        "error": (dims, error, {"long_name": f"norm of the difference from {against} "
                                              f"at the comparison time", "units": "1"}),
        "order": (dims, order, {"long_name": order_text, "units": "1"}),
        "difference": (dims, diff, {"long_name": f"norm of the difference from the next "
                                                   f"{by}", "units": "1"}),
        "order_difference": (dims, order_diff, {"long_name": f"{order_text}, from the "
                                                               f"successive differences",
                                                "units": "1"}),
        "value": (("functional", axis), values, {"long_name": "functional at the "
                                                              "comparison time"}),
    }
    if axis == "cells":
        rich = np.full((len(functionals), 3), np.nan)
        ok = [k for k, s in enumerate(snaps) if s is not None]
        if len(ok) >= 3:
            last = ok[-3:]
            for j in range(len(functionals)):
                rich[j] = richardson(h[last], values[j, last])
        data["richardson"] = ("functional", rich[:, 0], {
            "long_name": "Richardson extrapolation f_0 of f(h) = f_0 + C h^p from the "
                         "three finest grids"})
        data["richardson_order"] = ("functional", rich[:, 1], {
            "long_name": "observed order p of the functional", "units": "1"})
        data["richardson_error"] = ("functional", rich[:, 2], {
            "long_name": "|f_0 - f(finest grid)|, the error estimate of the finest grid"})
    coords = {axis: coord, "field": list(fields), "norm": list(NORMS),
              "functional": list(functionals)}
    return xr.Dataset(data, coords=coords)


# ------------------------------------------------------------------------- outputs
def _fmt(v: float, width: int = 10) -> str:
    return f"{'-':>{width}}" if not np.isfinite(v) else f"{v:>{width}.3e}"


def _fmt_order(v: float) -> str:
    return f"{'-':>8}" if not np.isfinite(v) else f"{v:>8.2f}"


def format_table(ds: xr.Dataset) -> str:
    """The study as a plain-text table (what ``bcre-mol converge`` prints)."""
    axis = "cells" if "cells" in ds.dims else "rtol"
    lines = [f"{ds.attrs['title']}: errors at t = {ds.attrs['time']:g} against "
             f"{ds.attrs['reference']}"
             + (" (fine cells averaged onto the coarse ones)" if axis == "cells" else "")]
    head = (f"{'cells':>8} {'dx':>10}" if axis == "cells" else f"{'rtol':>8} {'atol':>10}")
    head += "".join(f" {n + ' error':>10}" for n in NORMS)
    head += "".join(f" {'p ' + n:>8}" for n in NORMS) + f" {'p succ L2':>9}  status"
    j2 = list(ds.norm.values).index("L2")
    for f in ds.field.values:
        lines += ["", f"field {f}", head]
        for k in range(ds.sizes[axis]):
            c = ds[axis].values[k]
            left = (f"{int(c):>8} {ds.dx.values[k]:>10.4g}" if axis == "cells"
                    else f"{c:>8.0e} {ds.atol.values[k]:>10.1e}")
            e = ds.error.sel(field=f).values[:, k]
            p = ds.order.sel(field=f).values[:, k]
            q = ds.order_difference.sel(field=f).values[j2, k]
            lines.append(left + "".join(f" {_fmt(v)}" for v in e)
                         + "".join(f" {_fmt_order(v)}" for v in p)
                         + f" {_fmt_order(q):>9}  {ds.status.values[k]}")
    if ds.sizes.get("functional", 0):
        lines += ["", "functionals" + (" (Richardson from the three finest grids)"
                                       if axis == "cells" else "")]
        head = f"{'':14}" + "".join(f" {str(c):>13}" for c in ds[axis].values)
        if axis == "cells":
            head += f" {'order':>7} {'Richardson':>13} {'+-':>9}"
        lines.append(head)
        for name in ds.functional.values:
            v = ds.value.sel(functional=name).values
            row = f"{name:14}" + "".join(
                f" {'-':>13}" if not np.isfinite(x) else f" {x:>13.7g}" for x in v)
            if axis == "cells":
                r = ds.richardson.sel(functional=name).item()
                p = ds.richardson_order.sel(functional=name).item()
                e = ds.richardson_error.sel(functional=name).item()
                row += (f" {_fmt_order(p)[1:]:>7} "
                        + (f"{r:>13.7g}" if np.isfinite(r) else f"{'-':>13}")
                        + f" {_fmt(e, 9)}")
            lines.append(row)
    return "\n".join(lines)


def write_csv(ds: xr.Dataset, path) -> pathlib.Path:
    """One row per ladder entry, field and norm: the errors, differences and orders."""
    axis = "cells" if "cells" in ds.dims else "rtol"
    target = pathlib.Path(path)
    with atomic_path(target, ".csv.tmp") as tmp:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([axis, "dx" if axis == "cells" else "atol", "field", "norm", "error",
                        "order", "difference", "order_difference", "status"])
            for k in range(ds.sizes[axis]):
                second = ds.dx.values[k] if axis == "cells" else ds.atol.values[k]
                for f in ds.field.values:
                    for n in ds.norm.values:
                        sel = dict(field=f, norm=n)
                        w.writerow([ds[axis].values[k], repr(float(second)), f, n] + [
                            repr(float(ds[v].sel(sel).values[k])) for v in
                            ("error", "order", "difference", "order_difference")]
                            + [ds.status.values[k]])
    return target


def plot_convergence(ds: xr.Dataset, path) -> pathlib.Path:
    """Log-log errors (against the reference, solid) and successive differences
    (dashed) of each field in the L2 and Linf norms, with order-1 and order-2 guides."""
    from matplotlib.ticker import NullFormatter


    axis = "cells" if "cells" in ds.dims else "rtol"
    h = ds.dx.values if axis == "cells" else ds.rtol.values
    fig = new_figure(6.4, 4.6)
    ax = fig.add_subplot()
    styles = {"L2": "o", "Linf": "s"}
    for i, f in enumerate(ds.field.values):
        for n, marker in styles.items():
            e = ds.error.sel(field=f, norm=n).values
            d = ds.difference.sel(field=f, norm=n).values
            ok = np.isfinite(e) & (e > 0)
            ax.loglog(h[ok], e[ok], "-" + marker, color=f"C{i}",
                      label=f"{f} {n} (vs reference)")
            ok = np.isfinite(d) & (d > 0)
            ax.loglog(h[ok], d[ok], "--" + marker, color=f"C{i}", mfc="none", alpha=0.7,
                      label=f"{f} {n} (successive)")
    e0 = ds.error.sel(norm="L2").values[:, 0]
    if np.any(np.isfinite(e0)) and axis == "cells":
        top, hs = float(np.nanmax(e0)), h[:-1]      # where there are errors
        for p, style in ((1, ":"), (2, "-.")):
            ax.loglog(hs, top * (hs / hs[0]) ** p, style, color="0.5", label=f"order {p}")
    ax.xaxis.set_minor_formatter(NullFormatter())
    if axis == "cells":
        ax.set_xticks(h, [f"{dx:.3g}\n({n})" for dx, n in zip(h, ds.cells.values)])
        ax.set_xlabel("dx (cells)")
    else:
        ax.set_xticks(h, [f"{r:.0e}" for r in h])
        ax.set_xlabel("rtol")
    ax.set_ylabel(f"error at t = {ds.attrs['time']:g}")
    ax.set_title(f"{ds.attrs['title']}\n(reference: {ds.attrs['reference']})",
                 fontsize="medium")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="x-small", ncol=2)
    return save_figure(fig, path)


def write_outputs(ds: xr.Dataset, outdir, stem: str = "convergence") -> list[pathlib.Path]:
    """``DIR/convergence.nc``, ``.csv`` and ``.png`` (each written atomically)."""
    out = pathlib.Path(outdir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"-o {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    return [write_netcdf(ds, out / f"{stem}.nc"), write_csv(ds, out / f"{stem}.csv"),
            plot_convergence(ds, out / f"{stem}.png")]
