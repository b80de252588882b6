"""Sparsity pattern and CSC assembly of the Jacobian of an interleaved multi-field state.

The state is ordered cell by cell, ``y = [u0_0, u1_0, u0_1, u1_1, ...]`` for
``nfields`` fields, optionally followed by a few scalar states.  A cell equation
that reads its neighbours up to ``r`` cells away then has a Jacobian of
half-bandwidth ``nfields * r + (nfields - 1)``; field-by-field ordering would make
it ``n``.

The Jacobian is described by *blocks*: a block says "rows ``rows[e]`` depend on
field ``b`` at extended cell index ``j[e]``" (``j`` may lie in the ghost region,
``-g <= j < n + g``).  Ghost dependencies are folded back onto the interior
through the ghost maps ``G`` of :mod:`bcre_mol.discretisation.ghost`.  Values are written
by the caller into :attr:`JacobianAssembler.values` (one view per block) and
:meth:`JacobianAssembler.assemble` returns them summed into CSC order of the
fixed pattern, the 1-D layout SUNDIALS' sparse matrices (and scikit-sundae's
``jacfn``) expect.  Memory is linear in ``n``: nothing ``n x n`` is formed.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from .ghost import GhostCells
from .jit import jit


@jit(inline="never")
def scatter_values(values, pos, g_pos, g_w, g_src, data) -> None:
    """``data = sum of values[k] at pos[k]``, then ``data[g_pos[t]] += g_w[t] values[
    g_src[t]]``, each in order (the sums of ``np.bincount`` and ``np.add.at``, bit for
    bit).  A value whose ``pos`` is ``len(data)`` or more (one that reaches the matrix
    only through ghost cells) is left out of the first sum."""
    m = data.shape[0]
    data[:] = 0.0
    for k in range(pos.shape[0]):
        q = pos[k]
        if q < m:
            data[q] += values[k]
    for t in range(g_pos.shape[0]):
        data[g_pos[t]] += g_w[t] * values[g_src[t]]


@dataclass(frozen=True)
class Block:
    """The non-zeros of one dependency pattern of the Jacobian: for each entry ``l``, the
    row ``rows[l]`` depends on field ``field`` of the extended cell ``j[l]`` (ghost cells
    included, resolved to real cells by the ghost-cell builder when assembled)."""

    rows: np.ndarray   # (L,) row of the full Jacobian
    field: int         # which field the dependency is on
    j: np.ndarray      # (L,) extended cell index, interior-relative (-g .. n+g-1)


def cell_blocks(n: int, nfields: int, offsets: dict[tuple[int, int], Sequence[int]]):
    """Blocks for cell equations: ``offsets[(a, b)]`` lists the ``k`` with
    ``d f_a,i / d u_b,i+k != 0``.  Returns ``(keys, blocks)`` with keys ``(a, b, k)``."""
    i = np.arange(n)
    keys, blocks = [], []
    for (a, b), ks in sorted(offsets.items()):
        for k in sorted(ks):
            keys.append((a, b, k))
            blocks.append(Block(rows=nfields * i + a, field=b, j=i + k))
    return keys, blocks


class AssembledJacobian:
    """What the line's and the surface's assemblers share: a fixed CSC pattern
    (``indices``, ``indptr``, ``nnz``, ``size``) and the map that sums the block values a
    kernel writes (:attr:`flat_values`) into its data.  A subclass builds the pattern and
    hands the map to :meth:`_set_map`: ``pos`` the CSC position of every value (``nnz``
    for a value that only reaches the matrix through ghost cells: left out of the sum),
    and the ghost terms ``data[g_pos] += g_w * values[g_src]``."""

    nnz: int
    size: int
    indices: np.ndarray
    indptr: np.ndarray

    def _set_map(self, pos, g_pos, g_w, g_src, nvalues: int) -> None:
        self._pos_main, self._g_pos = pos, np.asarray(g_pos, np.int64)
        self._g_w, self._g_src = np.asarray(g_w, float), np.asarray(g_src, np.int64)
        self._values = np.zeros(nvalues)

    @property
    def flat_values(self) -> np.ndarray:
        """All block values in one array: what a compiled Jacobian kernel writes into."""
        return self._values

    def pattern(self) -> sp.csc_matrix:
        """The sparsity pattern as a CSC matrix of ones (``size x size``)."""
        return sp.csc_matrix((np.ones(self.nnz), self.indices, self.indptr),
                             shape=(self.size, self.size))

    def assemble(self, out: np.ndarray | None = None) -> np.ndarray:
        """Sum the block values (already written into :attr:`flat_values`) into CSC data
        (:func:`scatter_values`): into ``out`` itself when it is a contiguous float array
        of ``nnz`` values (no copy of the matrix is kept: its values are 200-230 bytes
        per cell on a surface), else into a new array that is copied into ``out``."""
        direct = (out is not None and out.dtype == np.float64 and out.ndim == 1
                  and out.shape[0] == self.nnz and out.flags.c_contiguous
                  and out.flags.writeable)
        data = out if direct else np.empty(self.nnz)
        scatter_values(self._values, self._pos_main, self._g_pos, self._g_w, self._g_src,
                       data)
        if out is None or direct:
            return data
        out[:] = data
        return out

    def matrix(self) -> sp.csc_matrix:
        """The current values as a CSC matrix (for tests and preconditioners)."""
        return sp.csc_matrix((self.assemble(), self.indices, self.indptr),
                             shape=(self.size, self.size))


class JacobianAssembler(AssembledJacobian):
    """Fixed CSC pattern plus a vectorised ``values -> CSC data`` map (see module doc)."""

    def __init__(self, n: int, nfields: int, ghosts: Sequence[GhostCells],
                 blocks: Sequence[Block], size: int | None = None) -> None:
        self.n, self.nfields = n, nfields
        self.size = size if size is not None else nfields * n
        g = ghosts[0].g
        mats = [gh.matrix()[0] for gh in ghosts]
        lengths = [len(b.rows) for b in blocks]
        starts = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        total = int(starts[-1])
        # interior entries: one (row, col) each, weight 1, value index = entry index
        rows_all = np.concatenate([b.rows for b in blocks]).astype(np.int64)
        j_all = np.concatenate([b.j for b in blocks]).astype(np.int64)
        f_all = np.concatenate([np.full(len(b.rows), b.field) for b in blocks]).astype(np.int64)
        inner = (j_all >= 0) & (j_all < n)
        cols_inner = nfields * j_all[inner] + f_all[inner]
        # ghost entries: expand through the ghost maps (few: only near the ends)
        gidx = np.flatnonzero(~inner)
        g_rows, g_cols, g_w, g_src = [], [], [], []
        for e in gidx:
            G = mats[f_all[e]]
            r = j_all[e] + g
            lo, hi = G.indptr[r], G.indptr[r + 1]
            for m, w in zip(G.indices[lo:hi], G.data[lo:hi]):
                g_rows.append(rows_all[e]); g_cols.append(nfields * m + f_all[e])
                g_w.append(w); g_src.append(e)
        g_rows = np.asarray(g_rows, np.int64); g_cols = np.asarray(g_cols, np.int64)
        keys_inner = cols_inner * self.size + rows_all[inner]
        keys_ghost = g_cols * self.size + g_rows
        ukeys, inv = np.unique(np.concatenate([keys_inner, keys_ghost]), return_inverse=True)
        self.nnz = int(ukeys.size)
        itype = np.int32 if self.nnz < 2**31 - 1 else np.int64
        pos_main = np.full(total, self.nnz, dtype=itype)     # ghost entries: left out
        pos_main[inner] = inv[:keys_inner.size]
        self._set_map(pos_main, inv[keys_inner.size:], g_w, g_src, total)
        cols = ukeys // self.size
        rows = ukeys - cols * self.size
        indptr = np.zeros(self.size + 1, np.int64)
        np.add.at(indptr, cols + 1, 1)
        self.indptr = np.cumsum(indptr)
        self.indices = rows
        self.values = [self.flat_values[starts[k]:starts[k + 1]] for k in range(len(blocks))]
        self.lower = int(np.max(rows - cols)) if self.nnz else 0
        self.upper = int(np.max(cols - rows)) if self.nnz else 0
