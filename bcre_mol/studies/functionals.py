"""Scalar functionals of an output Dataset at one time, for studies.

Each takes the snapshot at one output time (``ds.isel(t=k)`` or ``ds.sel(t=...)``) and the
cell width, and returns one number:

==================  ===============================================================
``rolling_mass``    ``sum_i R_i dx``, the mass of the rolling phase
``static_mass``     ``sum_i S_i dx``
``R_max``           ``max_i R_i``
``R_centroid``      ``sum_i x_i R_i / sum_i R_i``, where the rolling grains are
``surface_max``     ``max_i (h_i + r_i)``, the top of the free surface
``outflow``         cumulative mass out through the right face (``outflow(t)``)
==================  ===============================================================
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:   # annotations only: the command line's --help imports no xarray
    import xarray as xr

from ..errors import ConfigError

__all__ = ["FUNCTIONALS", "DEFAULT_FUNCTIONALS", "Functionals", "cell_width",
           "check_functionals"]


def cell_width(ds: xr.Dataset) -> float:
    """The (uniform) cell width of an output Dataset."""
    edges = np.asarray(ds["x_edges"].values, float)
    return float(edges[1] - edges[0])


def _rolling_mass(snap, dx):
    return float(np.sum(snap["R"].values) * dx)


def _static_mass(snap, dx):
    return float(np.sum(snap["S"].values) * dx)


def _r_max(snap, dx):
    return float(np.max(snap["R"].values))


def _r_centroid(snap, dx):
    R = np.asarray(snap["R"].values, float)
    total = float(np.sum(R))
    return float(np.sum(np.asarray(snap["x"].values) * R) / total) if total > 0 else np.nan


def _surface_max(snap, dx):
    return float(np.max(snap["h"].values + snap["r"].values))


def _outflow(snap, dx):
    return float(snap["outflow"].values)


FUNCTIONALS = {
    "rolling_mass": _rolling_mass, "static_mass": _static_mass, "R_max": _r_max,
    "R_centroid": _r_centroid, "surface_max": _surface_max, "outflow": _outflow,
}
DEFAULT_FUNCTIONALS = ("rolling_mass", "R_centroid", "R_max")


def check_functionals(names: Sequence[str], option: str = "--functionals") -> tuple[str, ...]:
    names = tuple(names)
    for name in names:
        if name not in FUNCTIONALS:
            raise ConfigError(f"{option} {name}: unknown functional (allowed: "
                              f"{', '.join(FUNCTIONALS)})")
    return names


@dataclass(frozen=True)
class Functionals:
    """``f(ds) -> {name: value}`` at the last output time (or at ``time``): a picklable
    ``scalars`` for :func:`bcre_mol.studies.sweep`."""

    names: tuple[str, ...] = DEFAULT_FUNCTIONALS
    time: float | None = None

    def __call__(self, ds: xr.Dataset) -> dict[str, float]:
        snap = ds.isel(t=-1) if self.time is None else ds.sel(t=self.time, method="nearest")
        dx = cell_width(ds)
        return {name: FUNCTIONALS[name](snap, dx) for name in self.names}
