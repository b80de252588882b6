"""Convergence studies: errors against an exact solution on a sequence of grids, the
observed orders between successive grids, and tolerance sweeps for the time error.

Norms of the error ``e_i`` at the cell centres (``dx`` the cell width)::

    L1 = sum |e_i| dx,    L2 = sqrt(sum e_i^2 dx),    Linf = max |e_i|

Observed order between grids ``n_1 < n_2``: ``log(err_1 / err_2) / log(n_2 / n_1)``.
"""
from __future__ import annotations

import time as _time
from typing import Callable, Sequence

import numpy as np
import xarray as xr

import bcre_mol

__all__ = ["NORMS", "FIELDS", "error_norms", "observed_order", "convergence",
           "tolerance_sweep"]

NORMS = ("L1", "L2", "Linf")
FIELDS = ("R", "S")
#: errors below this are round-off: no order is computed from them
ROUND_OFF = 1e-13


def error_norms(error: np.ndarray, dx: float) -> dict[str, float]:
    """``{"L1", "L2", "Linf"}`` of a cell-centred error (see the module doc)."""
    e = np.abs(np.asarray(error, float))
    return {"L1": float(e.sum() * dx), "L2": float(np.sqrt((e * e).sum() * dx)),
            "Linf": float(e.max(initial=0.0))}


def observed_order(errors: Sequence[float], cells: Sequence[int]) -> np.ndarray:
    """Orders between successive grids (``NaN`` where an error is at round-off)."""
    e = np.asarray(errors, float)
    n = np.asarray(cells, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        order = np.log(e[:-1] / e[1:]) / np.log(n[1:] / n[:-1])
    order[(e[:-1] < ROUND_OFF) | (e[1:] < ROUND_OFF)] = np.nan
    return order


def _config(config) -> bcre_mol.Config:
    return bcre_mol.load_config(config)


def _at_time(ds: xr.Dataset, time: float | None):
    if time is None:
        return ds.isel(t=-1)
    snap = ds.sel(t=time, method="nearest")
    if abs(float(snap.t) - time) > 1e-12 * max(1.0, abs(time)):
        raise ValueError(f"time {time} is not an output time of the run")
    return snap


def convergence(config, cells: Sequence[int],
                exact: Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray]], *,
                time: float | None = None, formal_order: float | None = None,
                name: str = "") -> xr.Dataset:
    """Run ``config`` on each grid of ``cells`` and measure the error against ``exact``.

    ``exact(x, t) -> (R, S)`` at cell centres ``x``; compared at ``time`` (an output
    time; default the last).  Returns a Dataset with ``error(field, norm, cells)``,
    ``order(field, norm, cells)`` (order from the previous grid to this one, ``NaN``
    for the first), ``dx(cells)``, ``wall_time_s``, ``steps``, ``rhs_evals`` (cells);
    attrs ``time``, ``formal_order``, ``name``, ``config`` (TOML of the finest run).
    """
    cfg = _config(config)
    cells = [int(n) for n in cells]
    if len(cells) < 2 or sorted(set(cells)) != cells:
        raise ValueError(f"cells must be at least two increasing grid sizes, got {cells}")
    err = np.empty((len(FIELDS), len(NORMS), len(cells)))
    dxs, wall, steps, rhs = [], [], [], []
    t_used = None
    toml = ""
    for k, n in enumerate(cells):
        run = cfg.with_overrides({"grid.cells": n})
        start = _time.perf_counter()
        ds = bcre_mol.simulate(run)
        wall.append(_time.perf_counter() - start)
        snap = _at_time(ds, time)
        t_used = float(snap.t)
        x = snap.x.values
        dx = float(ds.x_edges[1] - ds.x_edges[0])
        ex = dict(zip(FIELDS, exact(x, t_used)))
        for i, f in enumerate(FIELDS):
            norms = error_norms(snap[f].values - ex[f], dx)
            err[i, :, k] = [norms[m] for m in NORMS]
        dxs.append(dx)
        steps.append(int(ds.attrs.get("steps", -1)))
        rhs.append(int(ds.attrs.get("rhs_evals", -1)))
        toml = run.to_toml()
    order = np.full_like(err, np.nan)
    for i in range(len(FIELDS)):
        for j in range(len(NORMS)):
            order[i, j, 1:] = observed_order(err[i, j], cells)
    coords = {"field": list(FIELDS), "norm": list(NORMS), "cells": cells}
    return xr.Dataset(
        {"error": (("field", "norm", "cells"), err),
         "order": (("field", "norm", "cells"), order),
         "dx": ("cells", np.asarray(dxs)),
         "wall_time_s": ("cells", np.asarray(wall)),
         "steps": ("cells", np.asarray(steps)),
         "rhs_evals": ("cells", np.asarray(rhs))},
        coords=coords,
        attrs={"time": t_used, "formal_order": np.nan if formal_order is None
               else float(formal_order), "name": name, "config": toml},
    )


def tolerance_sweep(config, rtols: Sequence[float], *,
                    exact: Callable | None = None, reference_rtol: float | None = None,
                    atol_ratio: float = 1e-2, name: str = "") -> xr.Dataset:
    """The time error as a function of the solver tolerance, on the grid of ``config``.

    Each run uses ``solver.rtol = r`` and ``solver.atol = atol_ratio * r``; the time
    error is the difference from a run at ``reference_rtol`` (default: the smallest
    ``rtol`` / 100) on the same grid, so the spatial error cancels.  Returns
    ``time_error(field, norm, rtol)``, ``slope(field, norm, rtol)`` (d log error /
    d log rtol from the previous tolerance), ``steps(rtol)``, ``wall_time_s(rtol)`` and,
    with ``exact``, ``error(field, norm, rtol)`` against the exact solution.
    """
    cfg = _config(config)
    rtols = sorted((float(r) for r in rtols), reverse=True)
    ref_rtol = float(reference_rtol) if reference_rtol else rtols[-1] / 100.0

    def run(r):
        c = cfg.with_overrides({"solver.rtol": r, "solver.atol": atol_ratio * r})
        start = _time.perf_counter()
        ds = bcre_mol.simulate(c)
        return ds.isel(t=-1), _time.perf_counter() - start, int(ds.attrs.get("steps", -1))

    ref, _, _ = run(ref_rtol)
    dx = float(ref.x_edges[1] - ref.x_edges[0])
    terr = np.empty((len(FIELDS), len(NORMS), len(rtols)))
    xerr = np.full_like(terr, np.nan)
    steps, wall = [], []
    ex = dict(zip(FIELDS, exact(ref.x.values, float(ref.t)))) if exact else None
    for k, r in enumerate(rtols):
        snap, w, s = run(r)
        steps.append(s)
        wall.append(w)
        for i, f in enumerate(FIELDS):
            n = error_norms(snap[f].values - ref[f].values, dx)
            terr[i, :, k] = [n[m] for m in NORMS]
            if ex is not None:
                n = error_norms(snap[f].values - ex[f], dx)
                xerr[i, :, k] = [n[m] for m in NORMS]
    slope = np.full_like(terr, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope[..., 1:] = (np.log(terr[..., :-1] / terr[..., 1:])
                          / np.log(np.asarray(rtols[:-1]) / np.asarray(rtols[1:])))
    data = {"time_error": (("field", "norm", "rtol"), terr),
            "slope": (("field", "norm", "rtol"), slope),
            "steps": ("rtol", np.asarray(steps)), "wall_time_s": ("rtol", np.asarray(wall))}
    if exact is not None:
        data["error"] = (("field", "norm", "rtol"), xerr)
    return xr.Dataset(data, coords={"field": list(FIELDS), "norm": list(NORMS), "rtol": rtols},
                      attrs={"reference_rtol": ref_rtol, "atol_ratio": atol_ratio,
                             "cells": cfg.grid.cells, "time": float(ref.t),
                             "name": name})
