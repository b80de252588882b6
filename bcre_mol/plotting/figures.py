"""Figures of an output Dataset (``bcre-mol plot``), side-by-side comparisons and
animations (``bcre-mol animate``).

Profiles are drawn as in the paper's figures: the static phase ``h`` filled grey, the free
surface ``h + r`` (``r`` the rolling height) as a line on top. An animation draws that
profile once per output time, the time in the title, as the paper's program showed it while
it ran. Figures are built on matplotlib's Agg canvas directly (no pyplot), so nothing global
(backend, open figures) is touched; files are written atomically like the netCDF output.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Mapping

import numpy as np
import xarray as xr

from bcre_mol.errors import ConfigError
from bcre_mol.io.dataset import atomic_path, with_current_names
from bcre_mol.io.surface import is_surface_dataset
from bcre_mol.plotting.canvas import new_figure, save_figure
from bcre_mol.plotting.surface import plot_surface, surface_animation
from bcre_mol.plotting.stratigraphy import (COMPOSITION_LABEL, composition_scale,
                                            draw_stratigraphy, is_mixture_dataset)

__all__ = ["ANIMATION_FORMATS", "animate_dataset", "animation", "check_animation_path",
           "plot_comparison", "plot_dataset"]

_STATIC_GREY = "0.55"

#: animation file suffix -> what writes it
ANIMATION_FORMATS = {".gif": "Pillow", ".mp4": "ffmpeg", ".html": "JavaScript player"}
ANIMATION_DPI = 100
ANIMATION_SIZE = (8.0, 4.5)       # inches: 800 x 450 pixels at ANIMATION_DPI
MAX_FRAMES = 300                  # default cap on the number of frames


def _time_indices(n_times: int, wanted: int) -> np.ndarray:
    """Up to ``wanted`` evenly spread indices into ``n_times`` output times, first and last included."""
    wanted = max(1, min(wanted, n_times))
    return np.unique(np.round(np.linspace(0, n_times - 1, wanted)).astype(int))


def _vertical_range(surfaces: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float]:
    """Axis limits covering every ``h`` and ``h + r``, with a small margin."""
    lo = min(float(np.nanmin(h)) for h, _ in surfaces)
    hi = max(float(np.nanmax(h + r)) for h, r in surfaces)
    pad = 0.05 * (hi - lo) if hi > lo else 0.5 * max(abs(hi), 1.0)
    return lo - pad, hi + pad


def _profile(ax, x, h, r, *, base: float, colour, label: str, alpha: float,
             static_label: str = "h (static pile)") -> None:
    """Static phase filled grey from ``base`` up to ``h``; ``h + r`` as a line on top.
    ``static_label``: the legend's name of the grey line ``h`` (``"_nolegend_"`` for the
    second and later profiles of one panel, drawn alike)."""
    ax.fill_between(x, base, h, color=_STATIC_GREY, alpha=alpha, linewidth=0)
    ax.plot(x, h, color=_STATIC_GREY, linewidth=0.6, label=static_label)
    ax.plot(x, h + r, color=colour, linewidth=1.4, label=label)


def _t_edges(t: np.ndarray) -> np.ndarray:
    if t.size == 1:
        return np.array([t[0] - 0.5, t[0] + 0.5])
    mid = 0.5 * (t[1:] + t[:-1])
    return np.concatenate([[2 * t[0] - mid[0]], mid, [2 * t[-1] - mid[-1]]])


def _x_edges(ds: xr.Dataset) -> np.ndarray:
    if "x_edges" in ds.variables:
        return np.asarray(ds["x_edges"].values, dtype=float)
    return _t_edges(np.asarray(ds["x"].values, dtype=float))


def _title(ds: xr.Dataset) -> str:
    title = str(ds.attrs.get("title", ""))
    if str(ds.attrs.get("status", "")) == "failed":
        title = f"{title} (solver failed)" if title else "solver failed"
    return title


def plot_dataset(ds: xr.Dataset, path: str | os.PathLike, *, times: int = 4) -> pathlib.Path:
    """Profiles of ``h`` and ``h + r`` at ``times`` output times, a space-time map of ``R`` and
    the mass balance error ``mass_error(t)`` (with ``mass(t)`` when it changes); PNG at 120 dpi.
    """
    if is_surface_dataset(ds):                    # maps and a 3-D view (plotting.surface)
        return plot_surface(ds, path)
    ds = with_current_names(ds)
    x = np.asarray(ds["x"].values, dtype=float)
    t = np.asarray(ds["t"].values, dtype=float)
    if t.size == 0:
        raise ValueError("plot_dataset: the dataset holds no output times")
    from matplotlib import colormaps

    fig = new_figure(11.0, 8.0)
    grid = fig.add_gridspec(2, 2, height_ratios=[1.1, 1.0])
    ax_prof = fig.add_subplot(grid[0, :])
    ax_map = fig.add_subplot(grid[1, 0])
    ax_mass = fig.add_subplot(grid[1, 1])

    # (1) profiles, the paper's style; a mixture's deposit as the layers it was built from
    if is_mixture_dataset(ds):
        draw_stratigraphy(ax_prof, ds, colorbar_of=fig)
        ax_prof.set_title(f"stratigraphy at t = {t[-1]:.4g}: layers between the static "
                          f"profiles of the output times", fontsize="medium")
    else:
        picks = _time_indices(t.size, times)
        surfaces = [(ds["h"].values[i], ds["rolling_height"].values[i]) for i in picks]
        lo, hi = _vertical_range(surfaces)
        colours = colormaps["viridis"](np.linspace(0.0, 0.9, len(picks)))
        alpha = max(0.12, 0.5 / len(picks))
        for n, ((h, r), i, colour) in enumerate(zip(surfaces, picks, colours)):
            _profile(ax_prof, x, h, r, base=lo, colour=colour,
                     label=f"h + r, t = {t[i]:.4g}", alpha=alpha,
                     static_label="h (static pile)" if n == 0 else "_nolegend_")
        ax_prof.set_ylim(lo, hi)
        ax_prof.set_xlim(x[0], x[-1])
        ax_prof.set_xlabel("x")
        ax_prof.set_ylabel("h (grey), h + r (lines)")
        ax_prof.legend(loc="best", fontsize="small")

    # (2) space-time map of R
    mesh = ax_map.pcolormesh(_x_edges(ds), _t_edges(t), ds["R"].values, shading="flat",
                             cmap="viridis")
    fig.colorbar(mesh, ax=ax_map, label="R")
    ax_map.set_xlabel("x")
    ax_map.set_ylabel("t")
    ax_map.set_title("rolling phase R(x, t)", fontsize="medium")

    # (3) mass balance
    error = np.asarray(ds["mass_error"].values, dtype=float)
    ax_mass.axhline(0.0, color="0.7", linewidth=0.8)
    ax_mass.plot(t, error, color="tab:red", marker="." if t.size < 60 else None,
                 label="mass_error")
    for a in (1, 2) if is_mixture_dataset(ds) else ():
        ax_mass.plot(t, ds[f"mass_error_{a}"].values, linewidth=0.8, linestyle="--",
                     label=f"mass_error_{a}")
    ax_mass.set_xlabel("t")
    ax_mass.set_ylabel("mass_error", color="tab:red")
    ax_mass.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    ax_mass.set_title("mass_error = mass - mass(0) - inflow + outflow - source",
                      fontsize="medium")
    mass = np.asarray(ds["mass"].values, dtype=float)
    if np.ptp(mass) > 1e-9 * max(float(np.max(np.abs(mass))), 1e-300):
        ax_total = ax_mass.twinx()
        ax_total.plot(t, mass, color="tab:blue", linewidth=1.0, label="mass")
        ax_total.set_ylabel("mass = sum (R + S) dx", color="tab:blue")
        ax_total.tick_params(axis="y", colors="tab:blue")
        lines = ax_mass.get_lines()[1:] + ax_total.get_lines()   # (not the zero line)
        ax_total.legend(handles=lines, loc="best", fontsize="small")
    else:
        ax_mass.legend(handles=ax_mass.get_lines()[1:], loc="best", fontsize="small")
    ax_mass.tick_params(axis="y", colors="tab:red")

    fig.suptitle(_title(ds))
    return save_figure(fig, path)


def plot_comparison(
    datasets: Mapping[str, xr.Dataset],
    path: str | os.PathLike,
    *,
    time: float | None = None,
    title: str = "",
) -> pathlib.Path:
    """One panel per labelled dataset (the paper's figures 3-5), all at the output time nearest
    ``time`` (default: the last time every dataset reaches); shared axes, static phase grey,
    ``h + r`` on top. The time actually shown is in each panel's label.
    """
    if not datasets:
        raise ValueError("plot_comparison: no datasets given")
    if time is None:
        time = min(float(ds["t"].values[-1]) for ds in datasets.values())
    shown = {label: with_current_names(ds).sel(t=time, method="nearest")
             for label, ds in datasets.items()}
    surfaces = [(snap["h"].values, snap["rolling_height"].values) for snap in shown.values()]
    lo, hi = _vertical_range(surfaces)

    ncols = min(len(shown), 3)
    nrows = math.ceil(len(shown) / ncols)
    fig = new_figure(4.2 * ncols, 3.4 * nrows)
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False).ravel()
    for ax, (label, snap), (h, r) in zip(axes, shown.items(), surfaces):
        x = np.asarray(snap["x"].values, dtype=float)
        _profile(ax, x, h, r, base=lo, colour="k", label="h + r", alpha=0.6)
        ax.set_title(f"{label} (t = {float(snap['t']):.4g})", fontsize="medium")
        ax.set_xlabel("x")
        ax.legend(loc="best", fontsize="small")
    for ax in axes[len(shown):]:
        ax.set_visible(False)
    for ax in axes[::ncols]:
        ax.set_ylabel("h (grey), h + r")
    axes[0].set_ylim(lo, hi)
    xs = [np.asarray(ds["x"].values, dtype=float) for ds in datasets.values()]
    axes[0].set_xlim(min(x[0] for x in xs), max(x[-1] for x in xs))
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


# --------------------------------------------------------------------------------------
# animation
# --------------------------------------------------------------------------------------
def check_animation_path(path: str | os.PathLike, option: str = "-o") -> pathlib.Path:
    """The animation file ``path``, checked before anything is drawn: its suffix must be one
    of :data:`ANIMATION_FORMATS`, ``.mp4`` needs ``ffmpeg`` on ``PATH``, and the file must be
    creatable (not a folder; its nearest existing parent a writable folder). Otherwise a
    one-line :class:`ConfigError` that names ``option``."""
    target = pathlib.Path(path)
    suffix = target.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise ConfigError(f"{option} {target}: an animation is written as "
                          f"{', '.join(ANIMATION_FORMATS)} (from the file name's suffix), "
                          f"not '{target.suffix or '(no suffix)'}'")
    if suffix == ".mp4":
        from matplotlib.animation import FFMpegWriter

        if not FFMpegWriter.isAvailable():
            raise ConfigError(f"{option} {target}: MP4 needs ffmpeg on PATH, and it is not "
                              f"there; install ffmpeg or write .gif or .html")
    if target.is_dir():
        raise ConfigError(f"{option} {target}: is a folder; give a file name such as "
                          f"{target / ('animation' + suffix)}")
    folder = next(p for p in (target.absolute().parent, *target.absolute().parents)
                  if p.exists())
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {target}: cannot create a file in '{folder}' "
                          f"(not a writable folder)")
    return target


def animation(ds: xr.Dataset, *, frames: int | None = None, fps: float = 10.0):
    """A matplotlib ``FuncAnimation`` of the profile ``h`` (grey) and ``h + r`` at the output
    times of ``ds``, one frame per time (at most ``frames``, evenly spread; default all,
    capped at :data:`MAX_FRAMES`). In a notebook:
    ``IPython.display.HTML(animation(ds).to_jshtml())``.
    """
    return _animation(ds, frames, fps)[1]


def _animation(ds: xr.Dataset, frames: int | None, fps: float):
    """``(figure, FuncAnimation)`` of :func:`animation`."""
    from matplotlib.animation import FuncAnimation
    from matplotlib.cm import ScalarMappable

    ds = with_current_names(ds)
    t = np.asarray(ds["t"].values, dtype=float)
    if t.size == 0:
        raise ValueError("animation: the dataset holds no output times")
    if frames is not None and frames < 1:
        raise ValueError(f"animation: frames = {frames}: must be >= 1")
    picks = _time_indices(t.size, frames if frames is not None else MAX_FRAMES)
    if is_surface_dataset(ds):                    # the maps (plotting.surface)
        return surface_animation(ds, picks, fps, ANIMATION_SIZE)
    x = np.asarray(ds["x"].values, dtype=float)
    h, r = ds["h"].values, ds["rolling_height"].values
    lo, hi = _vertical_range([(h[picks], r[picks])])
    title = _title(ds)

    fig = new_figure(*ANIMATION_SIZE)
    ax = fig.add_subplot()

    mixture = is_mixture_dataset(ds)
    if mixture:                     # one scale of compositions for every frame
        cmap, norm = composition_scale()
        fig.colorbar(ScalarMappable(norm, cmap), ax=ax, label=COMPOSITION_LABEL)

    def draw(i: int):
        ax.cla()
        if mixture:                 # the deposit as it stands at t_i, layer by layer
            draw_stratigraphy(ax, ds, i)
        else:
            _profile(ax, x, h[i], r[i], base=lo, colour="k", label="h + r", alpha=0.6)
            ax.set_xlim(x[0], x[-1])
            ax.set_ylim(lo, hi)
            ax.set_xlabel("x")
            ax.set_ylabel("h (grey), h + r")
            ax.legend(loc="upper right", fontsize="small")
        ax.set_title(f"{title}   t = {t[i]:.4g}" if title else f"t = {t[i]:.4g}")
        return []

    return fig, FuncAnimation(fig, draw, frames=[int(i) for i in picks],
                              init_func=lambda: [], interval=1000.0 / fps, repeat=True,
                              cache_frame_data=False)


def animate_dataset(ds: xr.Dataset, path: str | os.PathLike, *, frames: int | None = None,
                    fps: float = 10.0) -> pathlib.Path:
    """Write the :func:`animation` of ``ds`` to ``path``: ``.gif`` (matplotlib's
    ``PillowWriter``), ``.mp4`` (``ffmpeg``) or ``.html`` (``to_jshtml``, a JavaScript player
    for a browser or a notebook); ``ANIMATION_SIZE`` at ``ANIMATION_DPI`` (800 x 450 pixels).
    The path is checked first (:func:`check_animation_path`); the file is written atomically.
    """
    import matplotlib
    from matplotlib.animation import FFMpegWriter, PillowWriter

    target = check_animation_path(path)
    suffix = target.suffix.lower()
    fig, anim = _animation(ds, frames, fps)
    try:
        # the temporary file keeps the suffix: Pillow and ffmpeg choose the format by it
        with atomic_path(target, f".tmp{suffix}") as tmp:
            if suffix == ".html":
                with matplotlib.rc_context({"animation.embed_limit": 1024.0}):  # MB
                    tmp.write_text(anim.to_jshtml(fps=fps), encoding="utf-8")
            else:
                writer = (PillowWriter(fps=fps) if suffix == ".gif"
                          else FFMpegWriter(fps=fps))
                anim.save(tmp, writer=writer, dpi=ANIMATION_DPI)
    finally:
        fig.clear()
    return target
