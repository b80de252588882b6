"""Finite-difference stencils on extended (ghosted) arrays, with their partial derivatives.

Two families of locations:

* cells ``i = 0 .. n-1``; a cell stencil's offset ``k`` refers to cell ``i + k``;
* faces ``f = 0 .. n`` (face ``f`` lies between cells ``f-1`` and ``f``); a face
  stencil's offset ``m`` refers to cell ``f - 1 + m`` (``m = 0`` left neighbour,
  ``m = 1`` right neighbour).

Every function takes the extended array ``ue`` (see :mod:`discretisation.ghost`)
and the ghost width ``g``.  With ``jac=True`` it also returns the partial
derivatives as a dict ``{offset: coefficient}`` (scalar or array), which is
all the chain rule in the semi-discrete system needs.
"""
from __future__ import annotations

import numpy as np


def cell_view(ue: np.ndarray, g: int, k: int = 0) -> np.ndarray:
    """Values of cell ``i + k`` for every interior cell ``i`` (a view)."""
    n = ue.shape[0] - 2 * g
    return ue[g + k:g + k + n]


def face_view(ue: np.ndarray, g: int, m: int = 0) -> np.ndarray:
    """Values of cell ``f - 1 + m`` for every face ``f = 0 .. n`` (a view)."""
    n = ue.shape[0] - 2 * g
    return ue[g - 1 + m:g + n + m]


# --- cell-centred differences ------------------------------------------------------

def forward(ue, g, dx, jac=False):
    """Forward difference ``(u_{i+1} - u_i) / dx`` (first order)."""
    val = (cell_view(ue, g, 1) - cell_view(ue, g, 0)) / dx
    return (val, {0: -1.0 / dx, 1: 1.0 / dx}) if jac else val


def backward(ue, g, dx, jac=False):
    """Backward difference ``(u_i - u_{i-1}) / dx`` (first order)."""
    val = (cell_view(ue, g, 0) - cell_view(ue, g, -1)) / dx
    return (val, {-1: -1.0 / dx, 0: 1.0 / dx}) if jac else val


def central(ue, g, dx, jac=False):
    """Central first difference ``(u_{i+1} - u_{i-1}) / (2 dx)`` (second order)."""
    val = (cell_view(ue, g, 1) - cell_view(ue, g, -1)) / (2.0 * dx)
    return (val, {-1: -0.5 / dx, 1: 0.5 / dx}) if jac else val


def second(ue, g, dx, jac=False):
    """Central second difference ``(u_{i+1} - 2 u_i + u_{i-1}) / dx^2`` (second order)."""
    c = 1.0 / (dx * dx)
    val = (cell_view(ue, g, 1) - 2.0 * cell_view(ue, g, 0) + cell_view(ue, g, -1)) * c
    return (val, {-1: c, 0: -2.0 * c, 1: c}) if jac else val


def godunov_abs(ue, g, dx, jac=False):
    """Monotone (Godunov) approximation of ``|du/dx|`` for a Hamiltonian ``H(p) = |p|``.

    ``max(max(p_minus, 0), -min(p_plus, 0))`` with ``p_minus``/``p_plus`` the
    backward/forward differences: upwind for characteristics that leave a kink,
    so craters and ridges do not oscillate as with ``|central|``.
    """
    n = ue.shape[0] - 2 * g
    d = np.subtract(ue[g:g + n + 1], ue[g - 1:g + n])
    d /= dx
    pm, pp = d[:-1], d[1:]              # backward, forward differences (same arithmetic)
    if not jac:
        val = np.negative(pp)
        np.maximum(val, pm, out=val)
        return np.maximum(val, 0.0, out=val)
    a = np.maximum(pm, 0.0)
    b = -np.minimum(pp, 0.0)
    val = np.maximum(a, b)
    if not jac:
        return val
    use_pm = (a >= b) & (pm > 0.0)
    use_pp = (b > a)
    c = 1.0 / dx
    wm = np.where(use_pm, c, 0.0)
    wp = np.where(use_pp, c, 0.0)
    # d/du of pm = (u0 - u_-1)/dx ; of -pp = (u0 - u1)/dx
    return val, {-1: -wm, 0: wm + wp, 1: -wp}


def central_abs(ue, g, dx, jac=False):
    """``|central difference|`` (second order where smooth, oscillates at kinks)."""
    val, d = central(ue, g, dx, jac=True)
    s = np.sign(val)
    out = np.abs(val)
    return (out, {k: s * c for k, c in d.items()}) if jac else out


# --- face quantities ---------------------------------------------------------------

def face_difference(ue, g, dx, jac=False):
    """``(u_{f} - u_{f-1}) / dx`` at every face (second order at the face)."""
    val = (face_view(ue, g, 1) - face_view(ue, g, 0)) / dx
    return (val, {0: -1.0 / dx, 1: 1.0 / dx}) if jac else val


def face_mean(ue, g, jac=False):
    """Arithmetic mean of the two neighbours of each face."""
    val = 0.5 * (face_view(ue, g, 0) + face_view(ue, g, 1))
    return (val, {0: 0.5, 1: 0.5}) if jac else val


def face_second(ue, g, dx, jac=False):
    """Mean of the central second differences of the two neighbours of each face."""
    c = 0.5 / (dx * dx)
    val = (face_view(ue, g, -1) - face_view(ue, g, 0) - face_view(ue, g, 1)
           + face_view(ue, g, 2)) * c
    return (val, {-1: c, 0: -c, 1: -c, 2: c}) if jac else val
