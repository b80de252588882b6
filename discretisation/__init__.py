"""Grids, ghost cells, reconstructions, stencils and sparsity patterns.

No physics lives here: nothing in this package knows about sand, rolling grains
or the BCRE parameters.  :mod:`bcre_mol` builds the model on top of it.
"""
from .ghost import GhostCells, KINDS as GHOST_KINDS
from .grid import UniformGrid
from .reconstruction import LIMITERS, SCHEMES, face_states
from .sparsity import Block, JacobianAssembler, cell_blocks
from . import stencils

__all__ = [
    "UniformGrid", "GhostCells", "GHOST_KINDS", "face_states", "LIMITERS", "SCHEMES",
    "Block", "JacobianAssembler", "cell_blocks", "stencils",
]
