"""Finite-difference stencils, each written once as a compiled scalar function with its
partial derivatives, and applied to whole (ghosted) arrays by compiled loops.

Two families of locations:

* cells ``i = 0 .. n-1``: a *cell stencil* reads ``(u_{i-1}, u_i, u_{i+1})`` and returns
  ``(value, d/du_{i-1}, d/du_i, d/du_{i+1})``;
* faces ``f = 0 .. n`` (face ``f`` lies between cells ``f-1`` and ``f``): a *face stencil*
  reads ``(u_{f-2}, u_{f-1}, u_f, u_{f+1})`` and returns the value and its four partials.

The scalar functions are what the compiled cell loops of :mod:`bcre_mol.models.line.kernels` call.
The array forms (``arrays.central(ue, g, dx)`` ...) take an *extended* array ``ue`` (interior
``ue[g:g+n]`` plus ``g`` ghost cells per side, see :mod:`bcre_mol.discretisation.ghost`) and, with
``jac=True``, also return the partials as ``{offset: array}``; a cell stencil's offset
``k`` refers to cell ``i + k``, a face stencil's offset ``m`` to cell ``f - 1 + m``.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .jit import jit

# --- cell stencils: (u_{i-1}, u_i, u_{i+1}, dx) -> (value, d_m, d_0, d_p) -----------------


@jit
def forward(um, u0, up, dx):
    """Forward difference ``(u_{i+1} - u_i) / dx`` (first order)."""
    c = 1.0 / dx
    return (up - u0) * c, 0.0, -c, c


@jit
def backward(um, u0, up, dx):
    """Backward difference ``(u_i - u_{i-1}) / dx`` (first order)."""
    c = 1.0 / dx
    return (u0 - um) * c, -c, c, 0.0


@jit
def central(um, u0, up, dx):
    """Central first difference ``(u_{i+1} - u_{i-1}) / (2 dx)`` (second order)."""
    c = 0.5 / dx
    return (up - um) * c, -c, 0.0, c


@jit
def second(um, u0, up, dx):
    """Central second difference ``(u_{i+1} - 2 u_i + u_{i-1}) / dx^2`` (second order)."""
    c = 1.0 / (dx * dx)
    return (up - 2.0 * u0 + um) * c, c, -2.0 * c, c


@jit
def godunov_abs(um, u0, up, dx):
    """Monotone (Godunov) approximation of ``|du/dx|`` for the Hamiltonian ``H(p) = |p|``:

    ``max(max(p_minus, 0), -min(p_plus, 0))`` with ``p_minus``, ``p_plus`` the backward
    and forward differences: upwind for characteristics that leave a kink, so craters and
    ridges do not oscillate as with ``|central|``.  Partials on the active branch.
    """
    c = 1.0 / dx
    pm = (u0 - um) * c
    pp = (up - u0) * c
    a = pm if pm > 0.0 else 0.0
    b = -pp if pp < 0.0 else 0.0
    if a >= b:
        if pm > 0.0:
            return a, -c, c, 0.0
        return a, 0.0, 0.0, 0.0
    return b, 0.0, c, -c


@jit
def central_abs(um, u0, up, dx):
    """``|central difference|`` (second order where smooth, oscillates at kinks)."""
    v, dm, d0, dp = central(um, u0, up, dx)
    if v < 0.0:
        return -v, -dm, -d0, -dp
    if v > 0.0:
        return v, dm, d0, dp
    return 0.0, 0.0, 0.0, 0.0


# --- wide cell stencils: (u_{i-2}, ..., u_{i+2}, dx) -> (value, 5 partials) --------------


@jit
def minmod(a, b):
    """``minmod(a, b)``: the one of smaller magnitude if ``a``, ``b`` have the same sign,
    else 0; with its partials ``(value, d/da, d/db)`` on the active branch."""
    if a * b <= 0.0:
        return 0.0, 0.0, 0.0
    if abs(a) <= abs(b):
        return a, 1.0, 0.0
    return b, 0.0, 1.0


@jit
def eno2_minus(umm, um, u0, up, upp, dx):
    """Second-order ENO backward difference (Osher and Shu, SIAM J. Numer. Anal. 28,
    1991)::

        p_minus = D^- u_i + dx/2 minmod(D^-D^+ u_i, D^-D^+ u_{i-1})

    ``D^-D^+ u_i = (u_{i+1} - 2 u_i + u_{i-1}) / dx^2``: the backward difference
    corrected by the smaller of the two second differences it could use, so that no
    stencil reaches across a kink.  Reads ``u_{i-2} .. u_{i+1}``."""
    c = 1.0 / dx
    h = 0.5 * c
    m, wa, wb = minmod(um - 2.0 * u0 + up, umm - 2.0 * um + u0)
    return ((u0 - um) * c + h * m, h * wb, -c + h * (wa - 2.0 * wb),
            c + h * (wb - 2.0 * wa), h * wa, 0.0)


@jit
def eno2_plus(umm, um, u0, up, upp, dx):
    """Second-order ENO forward difference (Osher and Shu 1991)::

        p_plus = D^+ u_i - dx/2 minmod(D^-D^+ u_i, D^-D^+ u_{i+1})

    Reads ``u_{i-1} .. u_{i+2}``."""
    c = 1.0 / dx
    h = 0.5 * c
    m, wa, wb = minmod(um - 2.0 * u0 + up, u0 - 2.0 * up + upp)
    return ((up - u0) * c - h * m, 0.0, -h * wa, -c - h * (wb - 2.0 * wa),
            c - h * (wa - 2.0 * wb), -h * wb)


@jit
def eno2_abs(umm, um, u0, up, upp, dx):
    """Second-order ENO Godunov approximation of ``|du/dx|`` (Osher and Shu 1991; Jiang
    and Peng, SIAM J. Sci. Comput. 21, 2000, with the ENO2 differences in place of
    WENO5's)::

        max(max(p_minus, 0), -min(p_plus, 0))

    the Godunov form of :func:`godunov_abs` with :func:`eno2_minus` and
    :func:`eno2_plus` for the one-sided differences: second order where ``u`` is smooth,
    still upwind at a kink.  Partials on the active branch."""
    pm, m0, m1, m2, m3, m4 = eno2_minus(umm, um, u0, up, upp, dx)
    pp, p0, p1, p2, p3, p4 = eno2_plus(umm, um, u0, up, upp, dx)
    a = pm if pm > 0.0 else 0.0
    b = -pp if pp < 0.0 else 0.0
    if a >= b:
        if pm > 0.0:
            return a, m0, m1, m2, m3, m4
        return a, 0.0, 0.0, 0.0, 0.0, 0.0
    return b, -p0, -p1, -p2, -p3, -p4


#: the slope stencils of the exchange laws (``numerics.slope``), in the order of
#: :func:`slope_abs` and :func:`slope_difference`
SLOPES = ("upwind", "central", "eno2")


@jit
def slope_abs(kind, umm, um, u0, up, upp, dx):
    """``|du/dx|`` by the slope stencil number ``kind`` (its index in :data:`SLOPES`):
    :func:`godunov_abs`, :func:`central_abs` or :func:`eno2_abs`, as a wide stencil
    (value and the partials by ``u_{i-2} .. u_{i+2}``)."""
    if kind == 2:
        return eno2_abs(umm, um, u0, up, upp, dx)
    if kind == 1:
        v, a, b, c = central_abs(um, u0, up, dx)
    else:
        v, a, b, c = godunov_abs(um, u0, up, dx)
    return v, 0.0, a, b, c, 0.0


@jit
def slope_difference(kind, forward_side, umm, um, u0, up, upp, dx):
    """``du/dx`` by the slope stencil number ``kind`` (:data:`SLOPES`), one-sided towards
    ``+x`` if ``forward_side`` else towards ``-x``: :func:`forward` / :func:`backward`,
    :func:`central` (both sides), :func:`eno2_plus` / :func:`eno2_minus`; value and the
    partials by ``u_{i-2} .. u_{i+2}``."""
    if kind == 2:
        if forward_side:
            return eno2_plus(umm, um, u0, up, upp, dx)
        return eno2_minus(umm, um, u0, up, upp, dx)
    if kind == 1:
        v, a, b, c = central(um, u0, up, dx)
    elif forward_side:
        v, a, b, c = forward(um, u0, up, dx)
    else:
        v, a, b, c = backward(um, u0, up, dx)
    return v, 0.0, a, b, c, 0.0


# --- face stencils: (u_{f-2}, u_{f-1}, u_f, u_{f+1}, dx) -> (value, 4 partials) ----------


@jit
def face_difference(um1, u0, u1, u2, dx):
    """``(u_f - u_{f-1}) / dx`` at a face (second order at the face)."""
    c = 1.0 / dx
    return (u1 - u0) * c, 0.0, -c, c, 0.0


@jit
def face_mean(um1, u0, u1, u2, dx):
    """Arithmetic mean of the two neighbours of a face."""
    return 0.5 * (u0 + u1), 0.0, 0.5, 0.5, 0.0


@jit
def face_second(um1, u0, u1, u2, dx):
    """Mean of the central second differences of the two neighbours of a face."""
    c = 0.5 / (dx * dx)
    return (um1 - u0 - u1 + u2) * c, c, -c, -c, c


# --- the array forms ---------------------------------------------------------------------

CELL_STENCILS = ("forward", "backward", "central", "second", "godunov_abs", "central_abs")
FACE_STENCILS = ("face_difference", "face_mean", "face_second")
# offsets that a stencil can depend on (the structure of its Jacobian)
_CELL_OFFSETS = {"forward": (0, 1), "backward": (-1, 0), "central": (-1, 1),
                 "second": (-1, 0, 1), "godunov_abs": (-1, 0, 1), "central_abs": (-1, 1)}
_FACE_OFFSETS = {"face_difference": (0, 1), "face_mean": (0, 1),
                 "face_second": (-1, 0, 1, 2)}


@jit
def cell_stencil(kind, um, u0, up, dx):
    """The cell stencil number ``kind`` (its index in :data:`CELL_STENCILS`)."""
    if kind == 0:
        return forward(um, u0, up, dx)
    if kind == 1:
        return backward(um, u0, up, dx)
    if kind == 2:
        return central(um, u0, up, dx)
    if kind == 3:
        return second(um, u0, up, dx)
    if kind == 4:
        return godunov_abs(um, u0, up, dx)
    return central_abs(um, u0, up, dx)


@jit
def face_stencil(kind, um1, u0, u1, u2, dx):
    """The face stencil number ``kind`` (its index in :data:`FACE_STENCILS`)."""
    if kind == 0:
        return face_difference(um1, u0, u1, u2, dx)
    if kind == 1:
        return face_mean(um1, u0, u1, u2, dx)
    return face_second(um1, u0, u1, u2, dx)


@jit
def _cell_map(kind, ue, g, dx, out, d):
    n = ue.shape[0] - 2 * g
    for i in range(n):
        e = g + i
        v, a, b, c = cell_stencil(kind, ue[e - 1], ue[e], ue[e + 1], dx)
        out[i] = v
        d[0, i] = a
        d[1, i] = b
        d[2, i] = c


@jit
def _face_map(kind, ue, g, dx, out, d):
    n = ue.shape[0] - 2 * g
    for f in range(n + 1):
        e = g - 1 + f                                   # extended index of cell f - 1
        lo = ue[e - 1] if e >= 1 else 0.0              # face_second alone reads u_{f-2},
        hi = ue[e + 2] if e + 2 < ue.shape[0] else 0.0  # u_{f+1}: absent with g = 1
        v, a, b, c, w = face_stencil(kind, lo, ue[e], ue[e + 1], hi, dx)
        out[f] = v
        d[0, f] = a
        d[1, f] = b
        d[2, f] = c
        d[3, f] = w


def _as_float(ue):
    return np.ascontiguousarray(ue, dtype=float)


def _cell(name: str, ue, g: int, dx: float, jac: bool):
    ue = _as_float(ue)
    n = ue.shape[0] - 2 * g
    out, d = np.empty(n), np.empty((3, n))
    _cell_map(CELL_STENCILS.index(name), ue, g, float(dx), out, d)
    if not jac:
        return out
    return out, {k: d[k + 1] for k in _CELL_OFFSETS[name]}


def _face(name: str, ue, g: int, dx: float, jac: bool):
    ue = _as_float(ue)
    if name == "face_second" and g < 2:
        raise ValueError("face_second needs two ghost cells")
    n = ue.shape[0] - 2 * g
    out, d = np.empty(n + 1), np.empty((4, n + 1))
    _face_map(FACE_STENCILS.index(name), ue, g, float(dx), out, d)
    if not jac:
        return out
    return out, {m: d[m + 1] for m in _FACE_OFFSETS[name]}


def cell_view(ue: np.ndarray, g: int, k: int = 0) -> np.ndarray:
    """Values of cell ``i + k`` for every interior cell ``i`` (a view)."""
    n = ue.shape[0] - 2 * g
    return ue[g + k:g + k + n]


def face_view(ue: np.ndarray, g: int, m: int = 0) -> np.ndarray:
    """Values of cell ``f - 1 + m`` for every face ``f = 0 .. n`` (a view)."""
    n = ue.shape[0] - 2 * g
    return ue[g - 1 + m:g + n + m]


def _array_form(name: str, family):
    def apply(ue, g, dx=1.0, jac=False):
        return family(name, ue, g, dx, jac)

    scalar = globals()[name]
    apply.__name__ = name
    apply.__doc__ = (f"Array form of :func:`{name}` (compiled) on an extended array "
                     f"``ue`` with ``g`` ghosts; ``jac=True`` adds ``{{offset: partial}}``."
                     f"\n\n{scalar.__doc__ or ''}")
    apply.scalar = scalar
    return apply


def _export():
    table = {}
    for name in CELL_STENCILS:
        table[name] = _array_form(name, _cell)
    for name in FACE_STENCILS:
        table[name] = _array_form(name, _face)
    return table


arrays = SimpleNamespace(**_export())
"""The array forms: ``stencils.arrays.central(ue, g, dx, jac=False)`` and so on for every
stencil above (the scalar function is ``stencils.arrays.central.scalar``)."""
