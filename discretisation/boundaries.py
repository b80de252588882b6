"""The kinds of a boundary edge, one integer code each, for every compiled kernel.

A line has two edges (``left``, ``right``), a surface four (``left``, ``right``,
``bottom``, ``top``); what each kind does to the rolling phase (the config's
``boundary.*`` keys, docs/model.md "Boundaries"):

- ``outflow``: grains leave freely (the flux through the edge is the upwind one);
- ``wall``: no flux through the edge;
- ``inflow``: a given flux enters through the edge;
- ``periodic``: the edge is glued to the opposite one.

The kernels read these codes from their integer work array at run time, so a line, a
mixture and a surface compare against the same names.  The codes of the edges a kernel
never treats specially (:data:`INTERIOR_LOW`, :data:`INTERIOR_HIGH`) are those that
impose nothing at a face: a face stencil evaluated away from the edges of its line.
"""
from __future__ import annotations

from .jit import jit

OUTFLOW, WALL, INFLOW, PERIODIC = 0, 1, 2, 3

#: the code of each kind, by its config name
KINDS = {"outflow": OUTFLOW, "wall": WALL, "inflow": INFLOW, "periodic": PERIODIC}

#: the codes a face stencil is given at the low and the high end of a line to treat its
#: faces as interior ones (no wall, no inflow at either end)
INTERIOR_LOW, INTERIOR_HIGH = PERIODIC, OUTFLOW


#: what :func:`edge_face` says a face carries: the face stencil's flux, no flux (a wall),
#: the inflow entering along the axis (at the low edge) or against it (at the high edge)
STENCIL, NO_FLUX, INFLOW_UP, INFLOW_DOWN = 0, 1, 2, 3


@jit(inline="always")
def edge_face(f, n, lo, hi):
    """What face ``f`` (``0 .. n``) of a line of ``n`` cells carries, the low edge of kind
    ``lo`` and the high one of kind ``hi``: :data:`NO_FLUX` at a wall, :data:`INFLOW_UP`
    / :data:`INFLOW_DOWN` at an inflow edge (the flux ``+q`` / ``-q`` of the prescribed
    inflow ``q``), else :data:`STENCIL` (an interior face, or an outflow or periodic edge:
    the face stencil on the ghosted values)."""
    if f == 0:
        if lo == WALL:
            return NO_FLUX
        if lo == INFLOW:
            return INFLOW_UP
    if f == n:
        if hi == WALL:
            return NO_FLUX
        if hi == INFLOW:
            return INFLOW_DOWN
    return STENCIL


def codes(*names: str) -> dict[str, int]:
    """``{name: code}`` for the kinds an edge allows (e.g. a line's left edge:
    ``codes("wall", "inflow", "periodic")``)."""
    return {name: KINDS[name] for name in names}


__all__ = ["OUTFLOW", "WALL", "INFLOW", "PERIODIC", "KINDS", "INTERIOR_LOW", "INTERIOR_HIGH",
           "STENCIL", "NO_FLUX", "INFLOW_UP", "INFLOW_DOWN", "edge_face", "codes"]
