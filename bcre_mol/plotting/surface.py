"""Pictures of a surface result: maps of the static height ``h`` (with contours) and of the
rolling layer ``R`` at a few times, a 3-D view of the pile ``h`` at the last time coloured
by the rolling height ``r`` on it, and the mass balance; the animation plays the maps, each
with its colour bar.  :func:`bcre_mol.plotting.figures.plot_dataset` and
:func:`bcre_mol.plotting.figures.animation` hand a surface (fields on ``(t, y, x)``) to these.
"""
from __future__ import annotations

import os
import pathlib

import numpy as np
import xarray as xr

from bcre_mol.io.dataset import with_current_names
from bcre_mol.plotting.canvas import new_figure, save_figure

__all__ = ["plot_surface", "surface_animation"]

def _picks(n: int, wanted: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(wanted, n)).round().astype(int))


def _masked(ds: xr.Dataset, name: str) -> np.ndarray:
    """Field ``name`` on ``(t, y, x)`` with the cells off the table masked."""
    values = np.asarray(ds[name].values, float)
    if "table" in ds.variables:
        off = np.asarray(ds["table"].values) == 0
        values = np.where(off[None], np.nan, values)
    return values


#: the colour maps of the static height, the rolling layer, and the rolling height on the
#: 3-D pile (pale where nothing rolls)
H_CMAP, R_CMAP, ROLLING_CMAP = "terrain", "viridis", "YlOrRd"


def _scale(vmin: float, vmax: float, cmap: str):
    """A colour scale that is not an artist: the colour bar of every frame of a map."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    return ScalarMappable(Normalize(vmin, vmax), cmap)


def _pile_3d(fig, spec, ds, h, r):
    """The 3-D view of the last time: the pile ``h`` as the surface, the rolling height
    ``r`` as its colour (a layer up to a few times thicker than the pile would hide its
    shape if it were added to the height), with a colour bar of ``r``."""
    ax = fig.add_subplot(spec, projection="3d")
    X, Y = np.meshgrid(ds["x"].values, ds["y"].values)
    top = max(float(np.nanmax(r[-1])), 1e-300) if np.isfinite(r[-1]).any() else 1.0
    scale = _scale(0.0, top, ROLLING_CMAP)
    ax.plot_surface(X, Y, h[-1], facecolors=scale.to_rgba(r[-1]), shade=True, linewidth=0,
                    antialiased=False)
    fig.colorbar(scale, ax=ax, shrink=0.6, pad=0.15, label="r on the pile")
    ax.set_title(f"pile h coloured by r, t = {float(ds['t'].values[-1]):.4g}", fontsize=9)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("h")
    return ax


def _rim(ax, ds) -> None:
    """The table's true rim on a map: the contour at 1/2 of ``table_fraction`` (the cells
    cut by the rim hold the part of their area on the table), where the table has a rim
    inside the rectangle."""
    if "table_fraction" not in ds.variables:
        return
    kappa = np.asarray(ds["table_fraction"].values, float)
    if kappa.min() < 0.5 < kappa.max():
        ax.contour(ds["x"].values, ds["y"].values, kappa, levels=[0.5], colors="k",
                   linewidths=0.8, linestyles="--")


def _map(fig, ax, ds, field, k, vmin, vmax, cmap, contours: bool, label: str):
    x, y = ds["x_edges"].values, ds["y_edges"].values
    mesh = ax.pcolormesh(x, y, field[k], vmin=vmin, vmax=vmax, cmap=cmap, shading="flat")
    if contours and np.nanmax(field[k]) > np.nanmin(field[k]):
        ax.contour(ds["x"].values, ds["y"].values, field[k], levels=8, colors="k",
                   linewidths=0.5)
    _rim(ax, ds)
    ax.set_aspect("equal")
    ax.set_title(f"{label}, t = {float(ds['t'].values[k]):.4g}", fontsize=9)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    return mesh


def plot_surface(ds: xr.Dataset, path: str | os.PathLike, *, times: int = 3
                 ) -> pathlib.Path:
    """Maps of ``h`` (with contours) and ``R`` at ``times`` output times, a 3-D view of the
    pile ``h`` coloured by ``r`` at the last one and ``mass_error(t)``; written atomically
    as PNG."""
    ds = with_current_names(ds)
    h, R = _masked(ds, "h"), _masked(ds, "R")
    r = _masked(ds, "rolling_height")
    picks = _picks(ds.sizes["t"], times)
    cols = len(picks)
    fig = new_figure(3.2 * (cols + 1), 6.4)
    grid = fig.add_gridspec(2, cols + 1)
    hmin, hmax = np.nanmin(h), np.nanmax(h)
    Rmax = max(float(np.nanmax(R)), 1e-300)
    for c, k in enumerate(picks):
        m1 = _map(fig, fig.add_subplot(grid[0, c]), ds, h, k, hmin, hmax, H_CMAP, True,
                  "h")
        m2 = _map(fig, fig.add_subplot(grid[1, c]), ds, R, k, 0.0, Rmax, R_CMAP, False,
                  "R")
    fig.colorbar(m1, ax=fig.axes[0:2 * cols:2], shrink=0.8, label="h")
    fig.colorbar(m2, ax=fig.axes[1:2 * cols:2], shrink=0.8, label="R")
    _pile_3d(fig, grid[0, cols], ds, h, r)
    axm = fig.add_subplot(grid[1, cols])
    axm.plot(ds["t"].values, ds["mass_error"].values, "k-", label="mass_error")
    axm.set_xlabel("t")
    axm.set_title("mass_error", fontsize=9)
    axm.legend(loc="best", fontsize="small")
    title = str(ds.attrs.get("title", ""))
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def surface_animation(ds: xr.Dataset, picks, fps: float, size=(8.0, 4.5)):
    """``(figure, FuncAnimation)`` playing the maps of ``h`` and ``R`` at the output times
    ``picks``, each map with its colour bar (one scale for every frame)."""
    from matplotlib.animation import FuncAnimation

    ds = with_current_names(ds)
    h, R = _masked(ds, "h"), _masked(ds, "R")
    hmin, hmax = np.nanmin(h), np.nanmax(h)
    Rmax = max(float(np.nanmax(R)), 1e-300)
    fig = new_figure(*size)
    a1, a2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    fig.colorbar(_scale(hmin, hmax, H_CMAP), ax=a1, shrink=0.8, label="h")
    fig.colorbar(_scale(0.0, Rmax, R_CMAP), ax=a2, shrink=0.8, label="R")

    def draw(k: int):
        a1.cla()
        a2.cla()
        _map(fig, a1, ds, h, k, hmin, hmax, H_CMAP, True, "h")
        _map(fig, a2, ds, R, k, 0.0, Rmax, R_CMAP, False, "R")
        return []

    return fig, FuncAnimation(fig, draw, frames=[int(i) for i in picks],
                              init_func=lambda: [], interval=1000.0 / fps, repeat=True,
                              cache_frame_data=False)
