"""Scalar functionals of an output Dataset at one time, for studies.

Each takes the snapshot at one output time (``ds.isel(t=k)`` or ``ds.sel(t=...)``) and the
cell measure (:func:`cell_measure`: the width ``dx`` of a line's cells, the area ``dx dy``
of a surface's), and returns one number.  On a surface the sums and maxima run over the
cells on the table (``table(y, x)``; the cells off it hold ``R = S = 0`` and are not part
of the state):

==================  ===============================================================
``rolling_mass``    ``sum_i R_i dx`` (a surface: ``sum R dx dy``), the rolling mass
``static_mass``     ``sum_i S_i dx`` (a surface: ``sum S dx dy``)
``R_max``           ``max_i R_i``
``R_centroid``      ``sum_i x_i R_i / sum_i R_i``, where the rolling grains are (a
                    surface: the ``x`` coordinate of the centre of mass of ``R``)
``surface_max``     ``max_i (h_i + r_i)``, the top of the free surface
``outflow``         cumulative mass out through the right face (a surface: over every
                    edge and the table's rim) (``outflow(t)``)
==================  ===============================================================
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:   # annotations only: the command line's --help imports no xarray
    import xarray as xr

from bcre_mol.config.schema import did_you_mean
from bcre_mol.errors import ConfigError

__all__ = ["FUNCTIONALS", "DEFAULT_FUNCTIONALS", "Functionals", "cell_width",
           "cell_sizes", "cell_measure", "table_of", "check_functionals"]


def cell_width(ds: xr.Dataset) -> float:
    """The (uniform) cell width ``dx`` of an output Dataset."""
    edges = np.asarray(ds["x_edges"].values, float)
    return float(edges[1] - edges[0])


def cell_sizes(ds: xr.Dataset) -> tuple[float, ...]:
    """``(dx,)`` of a line's Dataset, ``(dx, dy)`` of a surface's (edges ``y_edges``)."""
    if "y_edges" not in ds.variables:
        return (cell_width(ds),)
    edges = np.asarray(ds["y_edges"].values, float)
    return cell_width(ds), float(edges[1] - edges[0])


def cell_measure(ds: xr.Dataset) -> float:
    """The width ``dx`` of a line's cells, the area ``dx dy`` of a surface's."""
    return float(np.prod(cell_sizes(ds)))


def table_of(ds: xr.Dataset) -> np.ndarray | None:
    """The cells on the table of a surface's Dataset (booleans ``(ny, nx)``); ``None`` on
    a line (every cell counts)."""
    if "table" not in ds.variables:
        return None
    return np.asarray(ds["table"].values) != 0


def _cells(snap, name: str) -> np.ndarray:
    """The values of a field in the cells that count: every cell of a line, the cells on
    the table of a surface (flattened)."""
    u = np.asarray(snap[name].values, float)
    on = table_of(snap)
    return u if on is None else u[on]


def _rolling_mass(snap, measure):
    return float(np.sum(_cells(snap, "R")) * measure)


def _static_mass(snap, measure):
    return float(np.sum(_cells(snap, "S")) * measure)


def _r_max(snap, measure):
    return float(np.max(_cells(snap, "R")))


def _r_centroid(snap, measure):
    R = np.asarray(snap["R"].values, float)
    x = np.broadcast_to(np.asarray(snap["x"].values, float), R.shape)
    on = table_of(snap)
    if on is not None:
        R, x = R[on], x[on]
    total = float(np.sum(R))
    return float(np.sum(x * R) / total) if total > 0 else np.nan


def _surface_max(snap, measure):
    # the rolling height r is stored as rolling_height (CF names ignore case: not r)
    return float(np.max(_cells(snap, "h") + _cells(snap, "rolling_height")))


def _outflow(snap, measure):
    return float(snap["outflow"].values)


FUNCTIONALS = {
    "rolling_mass": _rolling_mass, "static_mass": _static_mass, "R_max": _r_max,
    "R_centroid": _r_centroid, "surface_max": _surface_max, "outflow": _outflow,
}
DEFAULT_FUNCTIONALS = ("rolling_mass", "R_centroid", "R_max")


def check_functionals(names: Sequence[str], option: str = "--functionals") -> tuple[str, ...]:
    """``names`` as a tuple, each one a key of :data:`FUNCTIONALS`; else a
    :class:`~bcre_mol.errors.ConfigError` naming ``option``, the unknown name and the
    closest known one."""
    names = tuple(names)
    for name in names:
        if name not in FUNCTIONALS:
            hint = did_you_mean(name, FUNCTIONALS)
            raise ConfigError(f"{option} {name}: unknown functional{';' if hint else ''}"
                              f"{hint} (allowed: {', '.join(FUNCTIONALS)})")
    return names


@dataclass(frozen=True)
class Functionals:
    """``f(ds) -> {name: value}`` at the last output time (or at ``time``): a picklable
    ``scalars`` for :func:`bcre_mol.studies.sweep`."""

    names: tuple[str, ...] = DEFAULT_FUNCTIONALS
    time: float | None = None

    def __call__(self, ds: xr.Dataset) -> dict[str, float]:
        snap = ds.isel(t=-1) if self.time is None else ds.sel(t=self.time, method="nearest")
        measure = cell_measure(ds)
        return {name: FUNCTIONALS[name](snap, measure) for name in self.names}
