"""What the pictures show, not only that they are written: the 3-D view of a surface draws
the pile ``h`` (the rolling layer as its colour), every map of an animation has a colour
bar, and every line is named in a legend.  Built on synthetic Datasets: nothing is solved.
"""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.axes3d import Axes3D

from bcre_mol.plotting import figures
from bcre_mol.plotting.figures import plot_comparison, plot_dataset
from test_plotting import synthetic


def _surface(m: int = 3, nx: int = 8, ny: int = 6) -> xr.Dataset:
    """A pyramid ``h`` (up to 0.24) under a rolling layer up to 1.0, four times thicker: the
    case where a view of ``h + r`` hides the pile."""
    xe, ye = np.linspace(0.0, 1.0, nx + 1), np.linspace(0.0, 1.0, ny + 1)
    x, y = 0.5 * (xe[1:] + xe[:-1]), 0.5 * (ye[1:] + ye[:-1])
    t = np.linspace(0.0, 1.0, m)
    X, Y = np.meshgrid(x, y)
    pile = 0.48 * np.minimum(np.minimum(X, 1 - X), np.minimum(Y, 1 - Y))
    h = t[:, None, None] * pile[None]
    r = np.broadcast_to(np.sin(np.pi * X) ** 8 * np.sin(np.pi * Y) ** 8, h.shape) * 1.0
    dims = ("t", "y", "x")
    return xr.Dataset(
        {"R": (dims, r.copy()), "S": (dims, h.copy()), "h": (dims, h.copy()),
         "rolling_height": (dims, r.copy()), "mass_error": ("t", np.zeros(m)),
         "mass": ("t", np.ones(m))},
        coords={"t": t, "x": x, "y": y, "x_edges": ("x_face", xe),
                "y_edges": ("y_face", ye)},
        attrs={"title": "synthetic surface"})


def _mixture(m: int = 4, n: int = 12) -> xr.Dataset:
    xe = np.linspace(0.0, 1.0, n + 1)
    x = 0.5 * (xe[1:] + xe[:-1])
    t = np.linspace(0.0, 1.0, m)
    h = 0.1 + t[:, None] * (1.0 - x)[None, :] * 0.5
    r = 0.02 * np.ones((m, n))
    frac = np.broadcast_to(x[None, :], (m, n)).copy()
    dims = ("t", "x")
    return xr.Dataset(
        {"R": (dims, r), "S": (dims, h), "h": (dims, h), "rolling_height": (dims, r),
         "S1": (dims, h * frac), "S2": (dims, h * (1 - frac)),
         "deposit_fraction": (dims, frac), "mass_error": ("t", np.zeros(m)),
         "mass_error_1": ("t", np.zeros(m)), "mass_error_2": ("t", np.zeros(m)),
         "mass": ("t", 1.0 + t)},
        coords={"t": t, "x": x, "x_edges": ("x_face", xe)}, attrs={"title": "mixture"})


def _lines_are_named(fig):
    """Every line of every axes of ``fig`` is in a legend of its axes (or of its twin), or
    drawn exactly like one that is; the zero line of a mass balance excepted."""
    for ax in fig.axes:
        lines = [ln for ln in ax.get_lines() if not (list(ln.get_xdata()) == [0, 1]
                                                    and len(set(ln.get_ydata())) == 1)]
        if not lines:
            continue
        legends = [a.get_legend() for a in fig.axes
                   if a.get_legend() is not None and a.bbox.bounds == ax.bbox.bounds]
        assert legends, f"no legend on the axes {ax.get_title()!r}"
        named = {text.get_text() for legend in legends for text in legend.get_texts()}
        labelled = [ln for ln in lines if not ln.get_label().startswith("_")]
        assert all(ln.get_label() in named for ln in labelled), ax.get_title()
        styles = {(str(ln.get_color()), ln.get_linewidth()) for ln in labelled}
        for ln in lines:
            assert (not ln.get_label().startswith("_")
                    or (str(ln.get_color()), ln.get_linewidth()) in styles), (
                ax.get_title(), ln.get_label())


def test_the_3d_view_draws_the_pile_and_colours_it_by_the_rolling_layer(tmp_path,
                                                                        monkeypatch):
    ds = _surface()
    drawn = []
    real = Axes3D.plot_surface

    def spy(self, X, Y, Z, *args, **kwargs):
        drawn.append((np.array(Z), kwargs))
        return real(self, X, Y, Z, *args, **kwargs)

    monkeypatch.setattr(Axes3D, "plot_surface", spy)
    plot_dataset(ds, tmp_path / "s.png")
    (Z, kwargs), = drawn
    np.testing.assert_array_equal(Z, ds["h"].values[-1])            # h, not h + r
    colours = np.asarray(kwargs["facecolors"])
    assert colours.shape == (*Z.shape, 4)
    r = ds["rolling_height"].values[-1]
    thick, thin = np.unravel_index(r.argmax(), r.shape), np.unravel_index(r.argmin(),
                                                                         r.shape)
    assert not np.allclose(colours[thick], colours[thin])           # r is the colour


def test_the_surface_picture_has_a_colour_bar_of_r_and_a_legend(monkeypatch, tmp_path):
    kept = []
    real_clear = Figure.clear

    def keep_then_clear(fig, *args, **kwargs):     # the picture as written, then cleared
        kept.append([(ax.get_label(), ax.get_ylabel(), ax.get_legend() is not None,
                      len(ax.get_lines())) for ax in fig.axes])
        return real_clear(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "clear", keep_then_clear)
    plot_dataset(_surface(), tmp_path / "s.png")
    axes = kept[-1]                                  # (a new Figure clears itself too)
    bars = [label for name, label, _, _ in axes if name == "<colorbar>"]
    assert sorted(bars) == ["R", "h", "r on the pile"]
    assert all(legend for _, _, legend, lines in axes if lines)


@pytest.mark.parametrize("make, bars", [
    (_surface, ["R", "h"]),
    (_mixture, ["fraction of species 1 in the deposit"]),
])
def test_every_animated_map_has_a_colour_bar(make, bars):
    fig, anim = figures._animation(make(), None, 10.0)
    for frame in (0, 2):
        anim._func(frame)
        fig.canvas.draw()
        labels = sorted(ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>")
        assert labels == bars                       # one each, not one more per frame
        maps = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"
                and (ax.collections or ax.images)]
        assert maps and len(maps) == len(bars)


@pytest.mark.parametrize("make", [synthetic, _mixture], ids=["line", "mixture"])
def test_every_line_of_a_picture_is_named_in_a_legend(make, monkeypatch, tmp_path):
    kept = []
    real = figures.save_figure

    def keep(fig, path):
        fig.canvas.draw()
        _lines_are_named(fig)
        kept.append(fig)
        return real(fig, path)

    monkeypatch.setattr(figures, "save_figure", keep)
    plot_dataset(make(), tmp_path / "p.png")
    plot_comparison({"a": synthetic(), "b": synthetic(shift=1.0)}, tmp_path / "c.png")
    assert len(kept) == 2


def test_the_stratigraphy_names_its_free_surface():
    fig, anim = figures._animation(_mixture(), None, 10.0)
    anim._func(1)
    fig.canvas.draw()
    _lines_are_named(fig)
    ax = next(ax for ax in fig.axes if ax.get_lines())
    assert any("h + r" in text.get_text() for text in ax.get_legend().get_texts())


def test_every_frame_of_a_line_animation_names_its_lines():
    fig, anim = figures._animation(synthetic(), None, 10.0)
    anim._func(1)
    fig.canvas.draw()
    _lines_are_named(fig)
