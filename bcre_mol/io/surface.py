"""The output Dataset of a surface, and the restart reader of surface files.

Layout (``docs/model.md``, "Surfaces"): coordinates ``t``, ``y``, ``x`` (cell centres) and
the edges ``x_edges`` (dimension ``x_face``), ``y_edges`` (``y_face``); fields ``R, S, h,
rolling_height, v_x, v_y, exchange`` on ``(t, y, x)``; ``table(y, x)`` (1 on the table,
0 off it); the mass balance on ``t`` as on a line, with ``outflow`` summed over every
edge and the table's rim::

    mass(t)       = sum over the table of (R + S) dx dy
    mass_error(t) = mass(t) - mass(0) - inflow(t) + outflow(t) - source(t)

The attributes are those of :func:`bcre_mol.io.dataset.build_dataset` (CF-1.10, versions,
``history``, the resolved config).
"""
from __future__ import annotations

import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bcre_mol.errors import ConfigError
from bcre_mol.io.dataset import CONVENTIONS, netcdf_attr, open_dataset, versions

__all__ = ["build_surface_dataset", "last_surface_state", "is_surface_dataset"]

_NAMES = {
    "R": "rolling phase mass per unit area",
    "S": "static phase mass per unit area",
    "h": "static phase height",
    "rolling_height": "rolling phase height r",
    "v_x": "rolling velocity at cell centres, x component",
    "v_y": "rolling velocity at cell centres, y component",
    "exchange": "dS/dt, exchange rate (positive: accretion)",
}


def _attrs(long_name: str, **extra: str) -> dict[str, str]:
    return {"units": "1", "long_name": long_name, **extra}


def build_surface_dataset(*, x, y, x_edges, y_edges, t, R, S, v_x, v_y, exchange, table,
                          inflow, outflow, source, rho_s: float, rho_r: float, area: float,
                          attrs: Mapping[str, Any], table_fraction=None,
                          cell_volume=None) -> xr.Dataset:
    """Assemble the Dataset of a surface run: ``R, S, v_x, v_y, exchange`` of shape
    ``(m, ny, nx)``, ``table`` ``(ny, nx)`` booleans (the cells the model is solved on),
    ``table_fraction`` ``(ny, nx)`` the part of each cell's area on the table (default:
    ``table``), the cumulative masses ``(m,)``; ``cell_volume`` ``(ny, nx)`` the share of
    ``dx dy`` each cell of the table holds (default 1: the rim on the faces), which
    weighs the mass."""
    t = np.asarray(t, float)
    m, ny, nx = np.shape(R)
    fields = {}
    for name, value in (("R", R), ("S", S), ("v_x", v_x), ("v_y", v_y),
                        ("exchange", exchange)):
        value = np.asarray(value, float)
        if value.shape != (t.size, len(y), len(x)):
            raise ValueError(f"build_surface_dataset: {name} has shape {value.shape}, "
                             f"expected {(t.size, len(y), len(x))}")
        fields[name] = value
    on = np.asarray(table, bool)
    fraction = on.astype(float) if table_fraction is None else np.asarray(table_fraction,
                                                                           float)
    volume = on.astype(float) if cell_volume is None else np.asarray(cell_volume, float)
    mass = np.sum(np.where(on, (fields["R"] + fields["S"]) * volume, 0.0), axis=(1, 2)) * area
    inflow, outflow, source = (np.asarray(a, float) for a in (inflow, outflow, source))
    mass_error = mass - (mass[0] if m else 0.0) - inflow + outflow - source
    tyx = ("t", "y", "x")
    data_vars = {
        "R": (tyx, fields["R"], _attrs(_NAMES["R"])),
        "S": (tyx, fields["S"], _attrs(_NAMES["S"])),
        "h": (tyx, fields["S"] / rho_s, _attrs(_NAMES["h"],
                                               description=f"h = S / rho_s, rho_s = {rho_s!r}")),
        "rolling_height": (tyx, fields["R"] / rho_r, _attrs(
            _NAMES["rolling_height"], description=f"r = R / rho_r, rho_r = {rho_r!r}")),
        "v_x": (tyx, fields["v_x"], _attrs(_NAMES["v_x"])),
        "v_y": (tyx, fields["v_y"], _attrs(_NAMES["v_y"])),
        "exchange": (tyx, fields["exchange"], _attrs(_NAMES["exchange"])),
        "table": (("y", "x"), on.astype(np.int8), _attrs(
            "cells on the table", flag_values=np.array([0, 1], np.int8),
            flag_meanings="off_table on_table")),
        "table_fraction": (("y", "x"), fraction, _attrs(
            "fraction of the cell's area on the table",
            description="1 inside the table, 0 off it, between on its rim (the rim where "
                        "grid.table puts it); the model is solved on the cells of table")),
        "mass": ("t", mass, _attrs("total mass R+S on the table",
                                   description="mass(t) = sum over the table of (R + S) "
                                               f"V dx dy, dx dy = {area!r}, V the share "
                                               "of dx dy the cell holds (1 inside the "
                                               "table, its part of the table on the rim)")),
        "inflow": ("t", inflow, _attrs(
            "cumulative mass in through the inflow edges",
            description="inflow(t) = integral from t0 to t of the inflow fluxes times the "
                        "edge lengths")),
        "outflow": ("t", outflow, _attrs(
            "cumulative mass out over every edge and the table's rim",
            description="outflow(t) = integral from t0 to t of the rolling flux out of the "
                        "table through every outflow edge and over the rim")),
        "source": ("t", source, _attrs(
            "cumulative mass added by sources",
            description="source(t) = integral from t0 to t of the sources over the table")),
        "mass_error": ("t", mass_error, _attrs(
            "mass balance error",
            description="mass_error(t) = mass(t) - mass(t0) - inflow(t) + outflow(t) - "
                        "source(t)")),
    }
    data_vars["table"][2].pop("units")       # a flag, not a quantity
    coords = {
        "t": ("t", t, _attrs("time")),
        "x": ("x", np.asarray(x, float), _attrs("position x on the table")),
        "y": ("y", np.asarray(y, float), _attrs("position y on the table")),
        "x_edges": ("x_face", np.asarray(x_edges, float), _attrs("cell edges along x")),
        "y_edges": ("y_face", np.asarray(y_edges, float), _attrs("cell edges along y")),
    }
    ds = xr.Dataset(data_vars, coords=coords)
    ds.attrs = {key: netcdf_attr(value) for key, value in attrs.items()}
    ds.attrs.update(Conventions=CONVENTIONS, **versions())
    return ds


def is_surface_dataset(ds: xr.Dataset) -> bool:
    """Whether a result holds a surface (fields on ``(t, y, x)``)."""
    return "R" in ds.variables and ds["R"].dims == ("t", "y", "x")


def last_surface_state(path, *, x_expected: np.ndarray, y_expected: np.ndarray):
    """``(t_last, R_last, S_last)`` (``(ny, nx)`` arrays) of a surface file, for
    ``initial.from``; one line naming ``initial.from`` if the file is missing, not a
    surface, or on another grid."""
    p = pathlib.Path(path)
    if not p.is_file():
        raise ConfigError(f"initial.from: restart file '{p}' does not exist")
    try:
        ds = open_dataset(p)
    except Exception as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"initial.from: cannot read '{p}' as netCDF ({reason})") from exc
    if "R" in ds.variables and ds["R"].dims == ("t", "x"):
        raise ConfigError(f"initial.from: '{p}' was made on a line (fields on (t, x)); "
                          f"the config is a surface (grid.cells = [nx, ny])")
    if not is_surface_dataset(ds) or "S" not in ds.variables:
        raise ConfigError(f"initial.from: '{p}' is not a bcre-mol surface file (needs "
                          f"R(t, y, x), S(t, y, x))")
    if ds.sizes["t"] == 0:
        raise ConfigError(f"initial.from: '{p}' holds no output times")
    for name, expected in (("x", x_expected), ("y", y_expected)):
        got = np.asarray(ds[name].values, float)
        span = float(np.ptp(expected)) or 1.0
        if got.shape != expected.shape or np.any(np.abs(got - expected) > 1e-12 * span):
            raise ConfigError(f"initial.from: '{p}' was made on another grid ({got.size} "
                              f"cells along {name}, the config has {expected.size})")
    R = np.array(ds["R"].values[-1], float)
    S = np.array(ds["S"].values[-1], float)
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(S))):
        raise ConfigError(f"initial.from: the last state in '{p}' is not finite")
    return float(ds["t"].values[-1]), R, S
