"""The rim of a table where its expression puts it: crossings of the rim on the lines
between cell centres, found from the predicate itself.

A table is a set ``{(x, y): inside(x, y)}`` of the rectangle; the cells on it are those
whose centres are inside.  Between a cell on the table and a neighbour off it (along
``x`` or ``y``) the rim crosses the segment that joins their centres at a fraction
``theta`` of its length from the inside centre::

    inside(c + s e_k) for 0 <= s < theta dx_k,   not inside(c + theta dx_k e_k)

found by bisection of the predicate on the segment to round-off of its length
(:func:`rim_crossings`).  A difference of the static phase that reaches across the rim
then uses the distance ``theta dx`` to it (the ghost-fluid Dirichlet treatment of Gibou,
Fedkiw, Cheng and Kang, J. Comput. Phys. 176, 2002): with the rim value ``S_rim``, the
one-sided difference is ``(S_rim - S_i) / (theta dx)``, which a ghost value
``g = S_rim / theta + (1 - 1 / theta) S_i`` one cell beyond gives in the ordinary
stencil (:func:`ghost_fluid_weights`).  For a rim on the face between the two cells,
``theta = 1/2`` and ``g = 2 S_rim - S_i``: the mirror of a ``fixed`` edge, bit for bit.
A stencil that reads two cells beyond the rim (the ENO2 slope) reads there the line
through the cell before ``i`` and the rim value at the crossing, ``g_2 = 3 S_rim / (1 +
theta) + (1 - 3 / (1 + theta)) S_{i-1}`` (:func:`second_ghost_weights`): exact, as ``g``
is, for a static phase linear along the line, and ``2 S_rim - S_{i-1}`` on the face, the
mirror again.

``theta`` is bounded below by :data:`THETA_MIN`: a centre a hair from the rim would give
a difference of size ``1 / theta`` and a needlessly stiff system; the bound moves the
rim by less than ``THETA_MIN dx`` in those cells (an error of the order of the scheme's).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

#: the least fractional distance from a centre on the table to the rim (module doc)
THETA_MIN = 0.1
#: a crossing this close to the face between the two cells (a fraction of the segment)
#: is on the face: the bisection's round-off, so that a rim on cell faces gives the
#: numbers of a domain edge there
FACE_SNAP = 1e-10
#: bisection steps: 2^-60 of a segment is below the round-off of its length
BISECTIONS = 60

#: the least share of a cell's area a table cell holds (:func:`cell_volumes`)
VOLUME_MIN = 0.1
#: points per cell width of the sub-sampling of :func:`volume_fractions`
SUBSAMPLES = 32

__all__ = ["rim_crossings", "ghost_fluid_weights", "second_ghost_weights", "volume_fractions", "SUBSAMPLES",
           "cell_volumes", "VOLUME_MIN", "THETA_MIN", "BISECTIONS", "FACE_SNAP"]


def rim_crossings(x: np.ndarray, y: np.ndarray, on: np.ndarray,
                  inside: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
    """The fractional distances ``theta[axis, side, j, i]`` from the centre of each cell
    on the table (``on[j, i]``) to the rim, along ``axis`` (0: ``x``, 1: ``y``) towards
    ``side`` (0: the lower neighbour, 1: the upper one), where that neighbour lies in
    the rectangle and off the table; ``nan`` elsewhere.

    ``x`` (``nx``) and ``y`` (``ny``) are the cell centres; ``inside(X, Y)`` the table's
    predicate on arrays of points (boolean).  Each crossing is bisected
    :data:`BISECTIONS` times between the two centres: ``inside`` at the lower end of the
    bracket, not inside at the upper one; the crossing is the bracket's midpoint.  A
    segment whose predicate changes more than once gives one of its crossings."""
    on = np.asarray(on, bool)
    ny, nx = on.shape
    theta = np.full((2, 2) + on.shape, np.nan)
    X, Y = np.meshgrid(np.asarray(x, float), np.asarray(y, float))
    for axis in range(2):
        d = (x[1] - x[0] if nx > 1 else 1.0) if axis == 0 else (y[1] - y[0] if ny > 1 else 1.0)
        for side, sgn in ((0, -1), (1, 1)):
            nb = np.zeros_like(on)              # the neighbour exists and is off the table
            if axis == 0:
                if sgn > 0:
                    nb[:, :-1] = ~on[:, 1:]
                else:
                    nb[:, 1:] = ~on[:, :-1]
            else:
                if sgn > 0:
                    nb[:-1, :] = ~on[1:, :]
                else:
                    nb[1:, :] = ~on[:-1, :]
            cut = on & nb
            if not cut.any():
                continue
            x0, y0 = X[cut], Y[cut]
            lo, hi = np.zeros(x0.size), np.ones(x0.size)
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                px = x0 + sgn * mid * d if axis == 0 else x0
                py = y0 + sgn * mid * d if axis == 1 else y0
                ins = np.broadcast_to(np.asarray(inside(px, py), bool), mid.shape)
                lo = np.where(ins, mid, lo)
                hi = np.where(ins, hi, mid)
            theta[axis, side][cut] = 0.5 * (lo + hi)
    face = np.abs(theta - 0.5) < FACE_SNAP
    theta[face] = 0.5
    return theta


def ghost_fluid_weights(theta: np.ndarray, value: float, theta_min: float = THETA_MIN):
    """``(w, const)`` of the ghost value ``g = const + w S_i`` one cell beyond a cell
    whose centre lies ``theta`` cells from the rim held at ``value`` (module doc):
    ``w = 1 - 1 / theta``, ``const = value / theta``, with ``theta`` bounded below by
    ``theta_min``.  ``theta = 1/2`` gives ``(-1, 2 value)``: the mirror of a fixed
    edge."""
    t = np.maximum(np.asarray(theta, float), theta_min)
    return 1.0 - 1.0 / t, value / t


def second_ghost_weights(theta: np.ndarray, value: float, theta_min: float = THETA_MIN):
    """``(w2, const2)`` of the ghost value ``g_2 = const2 + w2 S_{i-1}`` two cells beyond
    a cell ``i`` whose centre lies ``theta`` cells from the rim held at ``value``, made
    of the cell ``i-1`` before it (module doc): the line through ``S_{i-1}`` at ``-1``
    and ``value`` at ``theta``, read at ``2``: ``w2 = 1 - 3 / (1 + theta)``, ``const2 = 3
    value / (1 + theta)``, with ``theta`` bounded below by ``theta_min`` as in
    :func:`ghost_fluid_weights` (the rim the first ghost sees).  ``theta = 1/2`` gives
    ``(-1, 2 value)``: the mirror of a fixed edge; ``|w2| <= 1.73`` for every ``theta >=
    0.1``, where the line through ``S_i`` would weigh it by ``1 - 2 / theta = -19``."""
    t = np.maximum(np.asarray(theta, float), theta_min)
    return 1.0 - 3.0 / (1.0 + t), 3.0 * value / (1.0 + t)


def volume_fractions(x_edges: np.ndarray, y_edges: np.ndarray, on: np.ndarray,
                     inside: Callable[[np.ndarray, np.ndarray], np.ndarray],
                     samples: int = SUBSAMPLES) -> np.ndarray:
    """The fraction ``kappa[j, i]`` of each cell's area that lies on the table: 1 inside,
    0 off it, between on the rim.  A cell is sampled (the midpoints of ``samples x
    samples`` equal sub-cells) where it or one of its eight neighbours differs from the
    others in ``on``, or where its own samples disagree; elsewhere it is ``on``.  The
    error of a cut cell's fraction is below ``1 / samples`` for a rim that is straight on
    the scale of a cell (a row of sub-cells), and the errors of neighbouring cut cells
    cancel in part."""
    on = np.asarray(on, bool)
    ny, nx = on.shape
    kappa = on.astype(float)
    pad = np.pad(on, 1, mode="edge")
    near = np.zeros_like(on)
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            near |= pad[1 + dj:1 + dj + ny, 1 + di:1 + di + nx] != on
    js, is_ = np.nonzero(near)
    if js.size == 0:
        return kappa
    u = (np.arange(samples) + 0.5) / samples
    x0, x1 = np.asarray(x_edges, float)[is_], np.asarray(x_edges, float)[is_ + 1]
    y0, y1 = np.asarray(y_edges, float)[js], np.asarray(y_edges, float)[js + 1]
    px = x0[:, None, None] + (x1 - x0)[:, None, None] * u[None, None, :]
    py = y0[:, None, None] + (y1 - y0)[:, None, None] * u[None, :, None]
    px, py = np.broadcast_arrays(px, py)
    ins = np.broadcast_to(np.asarray(inside(px, py), bool), px.shape)
    kappa[js, is_] = ins.mean(axis=(1, 2))
    return kappa


def cell_volumes(kappa: np.ndarray, on: np.ndarray, volume_min: float = VOLUME_MIN
                 ) -> np.ndarray:
    """The share of a cell's area ``dx dy`` that each table cell (``on``) holds, with the
    cut cells off the table merged into it: its own fraction ``kappa``, plus the
    fraction of every cell off the table (its centre off it, ``kappa > 0``) whose owner
    it is, bounded below by ``volume_min``; 0 off the table.

    The owner of a cell off the table is its neighbour on the table (along ``x`` or
    ``y``) of the largest fraction, else its diagonal neighbour of the largest
    fraction; a cell off the table with no neighbour on it (a part of the table between
    cell centres, thinner than a cell) has none, and its area is not on the model's
    table.  The bound keeps a cell whose centre lies a hair inside the rim from making
    the system needlessly stiff (its rolling equation divides the face fluxes by its
    area); it adds at most ``volume_min dx dy`` to such a cell's area."""
    kappa = np.asarray(kappa, float)
    on = np.asarray(on, bool)
    ny, nx = on.shape
    vol = np.where(on, kappa, 0.0)
    own = np.where(on, kappa, -1.0)
    pad = np.pad(own, 1, constant_values=-1.0)
    js, is_ = np.nonzero(~on & (kappa > 0))
    for j, i in zip(js, is_):
        for ring in (((0, -1), (0, 1), (-1, 0), (1, 0)),
                     ((-1, -1), (-1, 1), (1, -1), (1, 1))):
            best, where = -1.0, None
            for dj, di in ring:
                k = pad[j + 1 + dj, i + 1 + di]
                if k > best:
                    best, where = k, (j + dj, i + di)
            if best >= 0.0:
                vol[where] += kappa[j, i]
                break
    return np.where(on, np.maximum(vol, volume_min), 0.0)
