"""The growing cone under a narrow source: is the pile the same in every direction?

A source of mass flux ``Q`` spread over a disc of radius ``~w`` at the centre of the unit
square (``source.R = Q / (pi w^2) exp(-r^2 / w^2)``, ``r`` the distance from the centre)
pours onto an empty table with the Hadeler-Kuttler laws (``exchange = "bcre"``,
``velocity = "descent"``, ``mu = 1``, ``tan_theta_r = 0.5``; ``docs/model.md``,
"Surfaces"). Where the exchange is fast (``gamma`` large) against the growth, the pile
is the quasi-static cone: its flank stands at ``|grad S| ~ tan_theta_r`` and the rolling
layer carries the whole flux outwards, ``2 pi r |v| R = Q`` with ``|v| = mu |grad h| ~
tan_theta_r``, so

    R = Q / (2 pi r tan_theta_r),

the same in every direction. The measures of :func:`cone_symmetry`, on the last state of
a run:

* the azimuthal spectrum of the radial flux ``r R`` over the ring ``r_lo < r < r_hi``
  (``sectors`` equal sectors, the mean of ``r R`` in each; ``|c_m| / c_0`` of its
  discrete Fourier series): ``m = 4`` is the grid's own anisotropy (axes against
  diagonals), any other mode comes from the data or from the model;
* the flank's slope along the axes and along the diagonals (a least-squares line of
  ``S`` against ``r`` over the cells of ``slope_lo < r < slope_hi`` within half a cell
  of each).

:func:`growing_cone` builds the run; ``seed > 0`` adds a smooth perturbation of the
initial ``S`` (:data:`SEED`, amplitude ``seed``) with no four-fold symmetry, to tell a
direction the grid picks from one the model picks. ``benchmarks/growing_cone.py`` prints
the table of docs/model.md; ``tests/test_growing_cone.py`` checks it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bcre_mol.config.schema import Config, load_config

#: the angle of repose's tangent of the problem
TAN_THETA = 0.5
#: a smooth field of order 1 with no four-fold symmetry about the centre (wavelengths
#: ~0.17 and ~0.24: resolved on 32^2 cells and finer), the shape of the seed
SEED = "(1 + sin(37.1*x + 11.3*y) * sin(23.7*y - 5.1*x + 0.3))"


def growing_cone(cells: int, *, gamma: float, slope: str = "upwind", kappa: float = 0.0,
                 seed: float = 0.0, flux: float = 0.02, width: float = 0.05,
                 t_end: float = 2.0) -> Config:
    """The growing cone (module doc) on ``cells x cells`` cells to ``t_end``: a source of
    mass flux ``flux`` and radius ``width`` at (0.5, 0.5), exchange rate ``gamma``,
    curvature ``kappa``, ``numerics.slope = slope``, every edge an outflow with ``S = 0``
    held there, the initial ``S`` the seed of amplitude ``seed`` (0: an empty table).
    The cone's foot reaches ``r = (3 flux t / (pi tan_theta_r))^(1/3)``: 0.42 at the
    defaults' ``t_end``, inside the square."""
    amplitude = flux / (math.pi * width * width)
    return load_config({
        "title": f"growing cone, gamma = {gamma:g}",
        "grid": {"x_min": 0.0, "x_max": 1.0, "y_min": 0.0, "y_max": 1.0,
                 "cells": [cells, cells]},
        "model": {"exchange": "bcre", "velocity": "descent"},
        "parameters": {"gamma": gamma, "kappa": kappa, "mu": 1.0,
                       "tan_theta_r": TAN_THETA},
        "boundary": {e: "outflow" for e in ("left", "right", "bottom", "top")}
        | {f"static_{e}": "fixed" for e in ("left", "right", "bottom", "top")},
        "initial": {"S": f"{seed!r} * {SEED}" if seed else "0", "R": "0"},
        "source": {"R": f"{amplitude!r} * exp(-((x - 0.5)**2 + (y - 0.5)**2) / "
                        f"{width * width!r})"},
        "numerics": {"slope": slope},
        "time": {"t_end": t_end, "outputs": 2},
    })


@dataclass(frozen=True)
class ConeSymmetry:
    """The measures of :func:`cone_symmetry` (module doc)."""

    #: ``|c_m| / c_0`` for ``m = 0 ... sectors / 2`` (``spectrum[0] = 1``)
    spectrum: np.ndarray
    #: the flank's fitted slope ``-dS/dr`` along the axes and along the diagonals
    slope_axes: float
    slope_diagonals: float

    @property
    def grid_mode(self) -> float:
        """``|c_4| / c_0``: the grid's four-fold anisotropy."""
        return float(self.spectrum[4])

    @property
    def dominant_mode(self) -> int:
        """The mode ``m >= 1`` of the largest amplitude."""
        return int(np.argmax(self.spectrum[1:]) + 1)

    @property
    def dominant(self) -> float:
        """The largest ``|c_m| / c_0`` over ``m >= 1``."""
        return float(self.spectrum[1:].max())

    @property
    def slope_difference(self) -> float:
        """``|slope_axes - slope_diagonals| / tan_theta_r``."""
        return abs(self.slope_axes - self.slope_diagonals) / TAN_THETA


def cone_symmetry(ds, *, r_lo: float = 0.1, r_hi: float = 0.25, sectors: int = 32,
                  slope_lo: float = 0.1, slope_hi: float = 0.3) -> ConeSymmetry:
    """The azimuthal spectrum of ``r R`` and the flank's slopes along the axes and the
    diagonals (module doc) of the last state of a :func:`growing_cone` run ``ds``."""
    x, y = ds.x.values, ds.y.values
    X, Y = np.meshgrid(x, y)
    u, w = X - 0.5, Y - 0.5
    r, angle = np.hypot(u, w), np.arctan2(w, u)
    R, S = ds.R.values[-1], ds.S.values[-1]
    ring = (r > r_lo) & (r < r_hi)
    sector = np.floor((angle + np.pi) / (2 * np.pi) * sectors).astype(int) % sectors
    flux = np.array([(r * R)[ring & (sector == k)].mean() for k in range(sectors)])
    c = np.abs(np.fft.rfft(flux))
    half = 0.5 * (x[1] - x[0]) * (1 + 1e-9)
    axes = np.minimum(np.abs(u), np.abs(w)) <= half
    diagonals = np.minimum(np.abs(u - w), np.abs(u + w)) / math.sqrt(2) <= half
    flank = (r > slope_lo) & (r < slope_hi)

    def slope(cells):
        return float(-np.polyfit(r[cells & flank], S[cells & flank], 1)[0])

    return ConeSymmetry(c / c[0], slope(axes), slope(diagonals))
