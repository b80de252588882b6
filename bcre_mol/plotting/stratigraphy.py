"""The stratigraphy of a mixture: its static phase drawn as the layers it was built from.

Between two successive output times a cell of the static phase grows from ``h(t_{k-1})``
to ``h(t_k)``; that layer is filled with the colour of its composition, the fraction of
species 1 in what was deposited (``deposit_fraction``), on a scale from species 2's
colour to species 1's.  The pile of the first time is filled with the composition of its
static phase, ``S1 / (S1 + S2)``.  Where a later time eroded the pile, the layers above
the eroded surface are cut off, so the picture at time ``t_k`` is the deposit as it
stands then.  Segregation shows as a change of colour along ``x``, stratification as
bands along the slope.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

__all__ = ["COMPOSITION_LABEL", "SPECIES_COLOURS", "composition_scale", "draw_stratigraphy",
           "is_mixture_dataset", "layers"]

#: species 1, species 2
SPECIES_COLOURS = ("tab:orange", "tab:blue")
#: the label of the colour bar of the compositions
COMPOSITION_LABEL = "fraction of species 1 in the deposit"


def composition_scale():
    """``(colormap, norm)`` of the deposit's composition: from species 2's colour at 0 to
    species 1's at 1 (one scale for a picture and every frame of an animation)."""
    from matplotlib.colors import LinearSegmentedColormap, Normalize

    return (LinearSegmentedColormap.from_list("species", SPECIES_COLOURS[::-1]),
            Normalize(0.0, 1.0))


def is_mixture_dataset(ds: xr.Dataset) -> bool:
    """Whether ``ds`` is the result of a mixture (``model.species = 2``): it has the
    species' static masses and the deposits' composition, what the stratigraphy draws."""
    return "deposit_fraction" in ds.variables and "S1" in ds.variables


def layers(ds: xr.Dataset, upto: int | None = None):
    """The quadrilaterals of the stratigraphy up to output ``upto`` (default the last):
    ``(polygons, fractions)``, each polygon the four corners of a cell's layer, the
    fraction of species 1 in it."""
    h = np.asarray(ds["h"].values, dtype=float)
    k_last = h.shape[0] - 1 if upto is None else int(upto)
    h = h[:k_last + 1]
    edges = np.asarray(ds["x_edges"].values, dtype=float)
    S1 = np.asarray(ds["S1"].values[0], dtype=float)
    S2 = np.asarray(ds["S2"].values[0], dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        first = np.where(S1 + S2 > 0, S1 / (S1 + S2), np.nan)
    frac = np.asarray(ds["deposit_fraction"].values[:k_last + 1], dtype=float)
    # the surface each layer is cut to: the lowest surface from its own time on
    lowest = np.minimum.accumulate(h[::-1], axis=0)[::-1]
    base = min(float(np.nanmin(h)), 0.0)
    polygons, fractions = [], []
    left, right = edges[:-1], edges[1:]

    def add(bottom, top, f):
        keep = (top > bottom) & np.isfinite(f)
        for i in np.flatnonzero(keep):
            polygons.append(((left[i], bottom[i]), (right[i], bottom[i]),
                             (right[i], top[i]), (left[i], top[i])))
            fractions.append(f[i])

    add(np.full(h.shape[1], base), lowest[0], first)
    for k in range(1, h.shape[0]):
        add(h[k - 1], lowest[k], frac[k])
    return polygons, np.asarray(fractions, dtype=float)


def draw_stratigraphy(ax, ds: xr.Dataset, upto: int | None = None, *, colorbar_of=None):
    """Draw the stratigraphy (module doc) into ``ax``, with the free surface ``h + r`` of
    time ``upto`` as a line named in a legend; ``colorbar_of``: the figure to put the scale
    of compositions on (:func:`composition_scale`)."""
    from matplotlib.collections import PolyCollection

    k = ds.sizes["t"] - 1 if upto is None else int(upto)
    cmap, norm = composition_scale()
    polygons, fractions = layers(ds, k)
    coll = PolyCollection(polygons, array=fractions, cmap=cmap, norm=norm,
                          edgecolors="none", linewidths=0)
    ax.add_collection(coll)
    x = np.asarray(ds["x"].values, dtype=float)
    h = np.asarray(ds["h"].values, dtype=float)
    r = np.asarray(ds["rolling_height"].values, dtype=float)
    ax.plot(x, h[k] + r[k], color="k", linewidth=1.0,
            label="h + r (the free surface)")
    lo = min(float(np.nanmin(h)), 0.0)
    hi = float(np.nanmax(h + r))
    ax.set_xlim(float(ds["x_edges"].values[0]), float(ds["x_edges"].values[-1]))
    ax.set_ylim(lo, hi + 0.05 * (hi - lo if hi > lo else 1.0))
    ax.set_xlabel("x")
    ax.set_ylabel("h: the deposit by its composition")
    ax.legend(loc="upper right", fontsize="small")
    if colorbar_of is not None:
        colorbar_of.colorbar(coll, ax=ax, label=COMPOSITION_LABEL)
    return coll
