"""The layout of a method-of-lines state vector: fields interleaved cell by cell.

A state holds ``len(fields)`` fields on ``cells`` cells, ordered cell by cell so that a
stencil of reach ``r`` gives a Jacobian of half-bandwidth ``nfields * r + nfields - 1``
(field by field it would be ``cells``), followed by a few scalar states (``extras``)::

    y = [u0_0, u1_0, ..., u0_1, u1_1, ..., e_0, e_1, ...]

This is the one place that knows the order; the assembler of the Jacobian
(:mod:`.sparsity`) takes the same ``nfields``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateLayout:
    """``fields`` interleaved on ``cells`` cells, then the scalar ``extras``."""

    fields: tuple[str, ...]
    cells: int
    extras: tuple[str, ...] = ()

    @property
    def nfields(self) -> int:
        """The number of fields per cell."""
        return len(self.fields)

    @property
    def size(self) -> int:
        """The length of a state: every cell's fields, then the extras."""
        return self.nfields * self.cells + len(self.extras)

    def offset(self, name: str) -> int:
        """Position of field ``name`` within a cell."""
        return self.fields.index(name)

    def rows(self, name: str, cells: np.ndarray) -> np.ndarray:
        """State indices of field ``name`` at ``cells``."""
        return self.nfields * np.asarray(cells) + self.offset(name)

    def field(self, y: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of a state, or of states in the rows of ``y`` (a view)."""
        k = self.offset(name)
        return y[..., k:self.nfields * self.cells:self.nfields]

    def extra_index(self, name: str) -> int:
        """The index of the scalar state ``name`` in a state."""
        return self.nfields * self.cells + self.extras.index(name)

    def extra(self, y: np.ndarray, name: str) -> np.ndarray:
        """Scalar state ``name`` of a state, or of states in the rows of ``y``."""
        return y[..., self.extra_index(name)]

    def indices(self, name: str) -> np.ndarray:
        """Every state index of field ``name``."""
        return self.rows(name, np.arange(self.cells))
