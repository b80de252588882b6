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
``L2 = sqrt(sum e^2 dx)``, ``Linf = max |e|``; on a surface's cells ``dx x dy``:
``L1 = sum |e| dx dy``, ``L2 = sqrt(sum e^2 dx dy)``, ``Linf = max |e|``, over the cells on
the table.

Surfaces (``grid.cells = [nx, ny]``).  The ladder gives the cells along ``x``; each grid
keeps the config's aspect ratio, ``cells = [n_k, n_k ny / nx]`` (``--cells 16,32,64`` of
a ``[48, 24]`` config runs ``[16, 8]``, ``[32, 16]``, ``[64, 32]``), so the grids are
refined by the same factor along ``x`` and ``y`` and ``A`` averages blocks of ``f x f``
fine cells; every ``n_k ny / nx`` must be an integer (at least 3).  ``dx`` (the ``h``
of the orders) is the width along ``x``.  With a shaped table (``grid.table``) each grid
has its own table (the cells whose centres the expression holds at): a coarse cell counts
when it is on its own table, its fine value is the mean of the fine cells inside it that
are on the fine table (fine cells off the table never enter it), and a coarse cell with
no such fine cell is left out.  Where the table's edge cuts through cells the tables of
two grids differ along the rim, and the errors there are those of the geometry (first
order in ``dx``); a rim that lies on the coarsest grid's cell edges nests exactly.
"""
from __future__ import annotations

import csv
import math
import pathlib
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
import xarray as xr

from bcre_mol.config.schema import did_you_mean, load_config
from bcre_mol.errors import ConfigError
from bcre_mol.io.dataset import atomic_path, last_state, write_netcdf
from bcre_mol.plotting.canvas import new_figure, save_figure
from bcre_mol.pipeline.problem import output_times
from bcre_mol.pipeline.variants import variant_key
from bcre_mol.studies.functionals import (
    DEFAULT_FUNCTIONALS,
    FUNCTIONALS,
    cell_measure,
    cell_sizes,
    check_functionals,
    table_of,
)
from bcre_mol.studies.sweeps import member, sweep

__all__ = ["converge", "error_norms", "restrict", "compare_cells", "observed_orders",
           "richardson", "format_table", "write_outputs", "plot_convergence", "FIELDS",
           "NORMS"]

FIELDS = ("R", "S", "h", "r", "v", "v_x", "v_y", "exchange")
#: a field of ``--fields`` -> its variable in the output Dataset (the rolling height ``r``
#: is stored as ``rolling_height``: CF names ignore case)
VARIABLES = {"r": "rolling_height"}
#: the fields of one kind of grid only
LINE_FIELDS = ("v",)
SURFACE_FIELDS = ("v_x", "v_y")
NORMS = ("L1", "L2", "Linf")
#: errors at or below this fraction of the field's size are round-off: no order
ROUND_OFF = 1e-13


# ------------------------------------------------------------------------ measures
def error_norms(e: np.ndarray, dx: float, dy: float | None = None,
                on: np.ndarray | None = None) -> tuple[float, float, float]:
    """``(L1, L2, Linf)`` of a cell field ``e``: on a line's cells of width ``dx``, or
    (``dy`` given, ``e`` of shape ``(ny, nx)``) on a surface's cells of area ``dx dy``.
    ``on``: booleans of ``e``'s shape, the cells that count (a table; the others, whatever
    they hold, are left out)."""
    e = np.asarray(e, float)
    if (e.ndim == 2) != (dy is not None):
        raise ValueError(f"error_norms: a field of shape {e.shape} needs "
                         + ("dy (a surface's cells)" if e.ndim == 2 else "no dy (a line)"))
    if on is not None:
        e = e[np.broadcast_to(np.asarray(on, bool), e.shape)]
    measure = dx if dy is None else dx * dy
    a = np.abs(e)
    return (float(a.sum() * measure), float(np.sqrt((e * e).sum() * measure)),
            float(a.max(initial=0.0)))


def restrict(u: np.ndarray, factor: int, on: np.ndarray | None = None) -> np.ndarray:
    """Fine cell averages onto a nested coarse grid: the means of ``factor`` consecutive
    cells of a line (``u`` of length a multiple of ``factor``), or of blocks of ``factor x
    factor`` cells of a surface (``u`` of shape ``(ny, nx)``, both multiples of ``factor``).
    ``on`` (booleans of ``u``'s shape, the fine grid's table): the means of the cells on
    it only; a coarse cell with none is ``NaN``."""
    u = np.asarray(u, float)
    f = int(factor)
    if f < 1 or u.ndim not in (1, 2) or any(n % f for n in u.shape):
        raise ValueError(f"restrict: cannot average cells of a grid of shape {u.shape} by "
                         f"{factor} along each axis")
    if u.ndim == 1:
        shape, axes = (u.size // f, f), (1,)
    else:
        shape, axes = (u.shape[0] // f, f, u.shape[1] // f, f), (1, 3)
    blocks = u.reshape(shape)
    if on is None:
        return blocks.mean(axis=axes)
    w = np.asarray(on, bool).reshape(shape)
    count = w.sum(axis=axes)
    total = np.where(w, blocks, 0.0).sum(axis=axes)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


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


#: differences of a functional within this many times the float epsilon of its values
#: are round-off (:func:`richardson`): 1000 eps, 2.2e-13 relative, far below any
#: tolerance a ladder runs at, and the typical round-off (``sqrt(N) eps``) of a sum over
#: 10^6 cells
ROUND_OFF = 1000 * 2.220446049250313e-16


def richardson(h: Sequence[float], f: Sequence[float]) -> tuple[float, float, float]:
    """``(f_0, p, |f_0 - f_3|)`` for ``f(h) = f_0 + C h^p`` through three points
    ``h_1 > h_2 > h_3``; ``NaN`` if the differences do not shrink monotonically, or if
    both are round-off (within :data:`ROUND_OFF` of the values: a functional the
    scheme conserves exactly, whose differences are noise, has nothing to
    extrapolate)."""
    h1, h2, h3 = (float(v) for v in h)
    f1, f2, f3 = (float(v) for v in f)
    e21, e32 = f2 - f1, f3 - f2
    nan = (math.nan, math.nan, math.nan)
    if not all(map(math.isfinite, (f1, f2, f3))) or e32 == 0.0 or e21 / e32 <= 1.0:
        return nan
    if max(abs(e21), abs(e32)) <= ROUND_OFF * max(abs(f1), abs(f2), abs(f3)):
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


def _check_fields(fields, surface: bool = False) -> tuple[str, ...]:
    fields = tuple(fields)
    other = LINE_FIELDS if surface else SURFACE_FIELDS
    allowed = [f for f in FIELDS if f not in other]
    if not fields:
        raise ConfigError(f"--fields: give at least one of {', '.join(allowed)}")
    for f in fields:
        if f in other:
            raise ConfigError(f"--fields {f}: a field of a {'line' if surface else 'surface'}"
                              f" only; this config is a "
                              f"{'surface' if surface else 'line'} (allowed: "
                              f"{', '.join(allowed)})")
        if f not in FIELDS:
            hint = did_you_mean(f, allowed)
            raise ConfigError(f"--fields {f}: unknown field{';' if hint else ''}{hint} "
                              f"(allowed: {', '.join(allowed)})")
    return fields


def _check_surface_cells(cells: list[int], grid_cells: tuple[int, int]) -> list[list[int]]:
    """``[[n, n ny / nx], ...]`` of a surface's ladder ``cells`` (along x, already nested)
    at the aspect ratio of ``grid.cells = [nx, ny]``."""
    nx, ny = grid_cells
    ratio = Fraction(ny, nx)
    shown = ",".join(map(str, cells))
    out = []
    for n in cells:
        m = n * ratio
        if m.denominator != 1:
            raise ConfigError(
                f"--cells {shown}: {n} cells along x would need {float(m):.4g} along y to "
                f"keep the aspect ratio of grid.cells = [{nx}, {ny}] (ny/nx = {ratio}); on "
                f"this surface each number of cells must be a multiple of "
                f"{ratio.denominator}")
        if m < 3:
            raise ConfigError(f"--cells {shown}: {n} cells along x give {m} along y (grid."
                              f"cells = [{nx}, {ny}]); each grid needs at least 3 cells "
                              f"along y")
        out.append([n, int(m)])
    return out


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

    On a surface (``grid.cells = [nx, ny]``) ``cells`` are the numbers of cells along
    ``x``, the command line's ``--cells 16,32,64``; grid ``k`` has ``[n_k, n_k ny / nx]``
    cells (the config's aspect ratio; ``n_k ny / nx`` must be an integer), the coordinate
    ``cells`` holds the ``n_k`` and ``attrs["cells_y"]`` the cells along ``y``.  The
    fields are those of a line, with ``v_x`` and ``v_y`` in place of ``v``; the norms and
    functionals run over the cells on the table (module doc).
    """
    cfg = load_config(config)
    if (cells is None) == (rtols is None):
        raise ConfigError("converge: give either --cells (a grid ladder) or --rtol "
                          "(a tolerance ladder on one grid), not both")
    surface = variant_key(cfg)[0] == 2                  # a ladder of [nx, ny] grids
    fields = _check_fields(fields, surface)
    functionals = check_functionals(functionals)
    times = _output_times(cfg)
    if time is None:
        time = float(times[-1])
    else:
        time = float(time)
        if not np.any(np.abs(times - time) <= 1e-12 * max(1.0, abs(time))):
            raise ConfigError(f"--time {time:g}: not an output time of the config "
                              f"(time.outputs; the last is {times[-1]:g})")
    grids = None
    if cells is not None:
        ladder, axis = _check_cells(cells), "cells"
        if surface:
            # one zipped key: its values are lists, the summary's dimension is "member"
            grids = _check_surface_cells(ladder, cfg.grid.cells)
            vary, zipped = {"grid.cells": grids}, True
        else:
            vary, zipped = {"grid.cells": ladder}, False
    else:
        ladder, axis = _check_rtols(rtols), "rtol"
        scale = cfg.solver.atol / cfg.solver.rtol
        vary = {"solver.rtol": ladder, "solver.atol": [scale * r for r in ladder]}
        zipped = True
    tree = sweep(cfg, vary, zip=zipped, client=client, workers=workers,
                 scheduler=scheduler, progress=progress)
    summary = tree.dataset
    snaps = []
    for k in range(len(ladder)):
        where = {"grid.cells": ladder[k]} if not zipped else {"member": k}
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
        reference = f"rtol = {ladder[-1]:g}"
    elif grids is not None:
        reference = f"{grids[-1][0]} x {grids[-1][1]} cells"
        # the cells along y of each grid (the coordinate ``cells`` counts them along x)
        ds.attrs["cells_y"] = np.asarray([g[1] for g in grids], np.int64)
    else:
        reference = f"{ladder[-1]} cells"
    ds.attrs.update(time=time, config=cfg.to_toml(), title=f"convergence of {cfg.title}",
                    kind="grid" if axis == "cells" else "tolerance", reference=reference,
                    grid="surface" if surface else "line",
                    fields=" ".join(fields), description=__doc__.split("\n\n")[0])
    return ds


def compare_cells(coarse: xr.Dataset, fine: xr.Dataset,
                  name: str) -> tuple[float, float, float]:
    """The norms of ``u - A w`` of variable ``name`` of two snapshots on nested grids (or on
    the same grid, ``A`` the identity): ``A`` averages the fine cells onto the coarse ones,
    a surface's over the fine cells on its table, and the norms run over the coarse cells
    on the coarse table that hold at least one fine cell on the fine table."""
    u = np.asarray(coarse[name].values, float)
    w = np.asarray(fine[name].values, float)
    factor, rest = divmod(w.shape[-1], u.shape[-1])
    if rest or w.shape != tuple(factor * n for n in u.shape):
        raise ValueError(f"compare_cells {name}: grids of shapes {u.shape} and {w.shape} "
                         f"are not nested")
    on, on_fine = table_of(coarse), table_of(fine)
    if factor > 1:
        w = restrict(w, factor, on_fine)
        if on_fine is not None:
            covered = restrict(on_fine.astype(float), factor) > 0
            on = covered if on is None else on & covered
    elif on is not None and on_fine is not None:
        on = on & on_fine
    return error_norms(u - w, *cell_sizes(coarse), on=on)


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
        name = VARIABLES.get(f, f)
        if ref is not None:
            tiny[i] = ROUND_OFF * max(1.0, float(np.max(np.abs(ref[name].values))))
        for k in range(L - 1):
            a, b, fine = snaps[k], snaps[k + 1], snaps[-1]
            if a is None:
                continue
            if fine is not None:
                error[i, :, k] = compare_cells(a, fine, name)
            if b is not None:
                diff[i, :, k] = compare_cells(a, b, name)
    order = np.stack([observed_orders(h, error[i], tiny[i]) for i in range(len(fields))])
    order_diff = np.stack([observed_orders(h, diff[i], tiny[i]) for i in range(len(fields))])
    values = np.full((len(functionals), L), np.nan)
    for k, s in enumerate(snaps):
        if s is not None:
            measure = cell_measure(s)
            values[:, k] = [FUNCTIONALS[name](s, measure) for name in functionals]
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


def _grid_labels(ds: xr.Dataset) -> list[str]:
    """``"100"`` per grid of a line's ladder, ``"32x16"`` (nx x ny) of a surface's."""
    if "cells" not in ds.dims:
        return []
    nx = [int(n) for n in ds.cells.values]
    ny = ds.attrs.get("cells_y")
    if ny is None:
        return [str(n) for n in nx]
    return [f"{a}x{int(b)}" for a, b in zip(nx, np.atleast_1d(ny))]


def format_table(ds: xr.Dataset) -> str:
    """The study as a plain-text table (what ``bcre-mol converge`` prints)."""
    axis = "cells" if "cells" in ds.dims else "rtol"
    lines = [f"{ds.attrs['title']}: errors at t = {ds.attrs['time']:g} against "
             f"{ds.attrs['reference']}"
             + (" (fine cells averaged onto the coarse ones)" if axis == "cells" else "")]
    labels = _grid_labels(ds)
    width = max([8] + [len(label) for label in labels])
    head = (f"{'cells':>{width}} {'dx':>10}" if axis == "cells"
            else f"{'rtol':>8} {'atol':>10}")
    head += "".join(f" {n + ' error':>10}" for n in NORMS)
    head += "".join(f" {'p ' + n:>8}" for n in NORMS) + f" {'p succ L2':>9}  status"
    j2 = list(ds.norm.values).index("L2")
    for f in ds.field.values:
        lines += ["", f"field {f}", head]
        for k in range(ds.sizes[axis]):
            c = ds[axis].values[k]
            left = (f"{labels[k]:>{width}} {ds.dx.values[k]:>10.4g}" if axis == "cells"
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
        head = f"{'':14}" + "".join(f" {str(c):>13}" for c in
                                     (labels if axis == "cells" else ds[axis].values))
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
        ax.set_xticks(h, [f"{dx:.3g}\n({n})" for dx, n in zip(h, _grid_labels(ds))])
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
