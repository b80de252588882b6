"""Grids, ghost cells, reconstructions, stencils and sparsity patterns.

No physics lives here: nothing in this package knows about sand, rolling grains
or the BCRE parameters.  :mod:`bcre_mol` builds the model on top of it.  Stencils,
limiters and the ghost-cell builder are compiled scalar functions (:mod:`.jit`) that
the model's cell loops call; each also has an array form for tests and for the
splitting reference.
"""
from .ghost import GhostCells, KINDS as GHOST_KINDS, extend_strided, fill_ghosts
from .grid import Axis, SurfaceGrid, UniformGrid
from .layout import StateLayout
from .reconstruction import (LIMITER_NAMES, LIMITERS, LIMITERS_SMOOTH, LIMITERS_TVD, SCHEMES,
                             face_states_array)
from .sparsity import Block, JacobianAssembler, cell_blocks
from . import stencils

__all__ = [
    "Axis", "SurfaceGrid", "UniformGrid", "StateLayout", "GhostCells", "GHOST_KINDS", "extend_strided", "fill_ghosts", "face_states_array",
    "LIMITERS", "LIMITER_NAMES", "LIMITERS_TVD", "LIMITERS_SMOOTH", "SCHEMES",
    "Block", "JacobianAssembler", "cell_blocks", "stencils",
]
