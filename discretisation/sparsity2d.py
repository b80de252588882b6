"""Sparsity pattern and CSC assembly of the Jacobian of an interleaved multi-field state
on a :class:`~bcre_mol.discretisation.grid.SurfaceGrid`.

The state is ordered cell by cell (cells row by row, ``c = j nx + i``), fields
interleaved: ``y[nfields c + a]`` is field ``a`` of cell ``c``, then a few scalar
states.  The stencils act along one axis at a time, so a cell equation reads a *cross*
of cells: the cell itself and ``(i + k, j)``, ``(i, j + k)`` for a few offsets ``k``.

A *block* ``(a, b, axis, k)`` says "the equation of field ``a`` of every cell depends on
field ``b`` of the cell ``k`` steps along ``axis``" (``axis`` 0 is ``x``, 1 is ``y``;
``axis = None`` and ``k = 0`` is the cell itself).  A compiled kernel writes one value per
cell and block into :attr:`SurfaceJacobianAssembler.flat_values`, cell after cell
(``values[c * nblocks + block]``); :meth:`~SurfaceJacobianAssembler.assemble` sums them
into the CSC data of the fixed pattern.  A neighbour beyond an edge is a ghost cell: it
is folded back onto the interior cells of the same row (``x``) or column (``y``) through
the ghost map ``G`` of that axis and field (:meth:`bcre_mol.discretisation.ghost.GhostCells.matrix`),
as :class:`bcre_mol.discretisation.sparsity.JacobianAssembler` does on a line.  The bandwidth of
such a pattern is about ``nfields nx`` whatever the ordering, so it is meant for sparse
LU and Krylov solvers, never for a band solver.  Memory is linear in the number of
cells: nothing ``N x N`` is formed.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .ghost import GhostCells
from .sparsity import AssembledJacobian

Block2D = tuple  # (a, b, axis | None, k)


class SurfaceJacobianAssembler(AssembledJacobian):
    """Fixed CSC pattern and a ``values -> CSC data`` map for a surface (module doc).

    ``ghosts[axis][field]`` is the :class:`GhostCells` of ``field`` along ``axis``;
    ``size`` the length of the state (cells times fields plus the scalar states, whose
    diagonal entries are kept in the pattern with value 0)."""

    def __init__(self, nx: int, ny: int, nfields: int,
                 ghosts: Sequence[Sequence[GhostCells]], blocks: Sequence[Block2D],
                 size: int | None = None, line_entries=None) -> None:
        self.nx, self.ny, self.nfields = nx, ny, nfields
        ncell = nx * ny
        self.size = size if size is not None else nfields * ncell
        self.blocks = tuple(blocks)
        nb = len(self.blocks)
        mats = [[gh.matrix()[0] for gh in axis] for axis in ghosts]
        c = np.arange(ncell, dtype=np.int64)
        ci, cj = c % nx, c // nx
        inner_keys = np.full(nb * ncell, -1, dtype=np.int64)
        g_keys, g_w, g_src = [], [], []
        for bi, (a, b, axis, k) in enumerate(self.blocks):
            rows = nfields * c + a
            src = c * nb + bi
            if axis is None:
                inner_keys[src] = (nfields * c + b) * self.size + rows
                continue
            n, along = (nx, ci) if axis == 0 else (ny, cj)
            step = 1 if axis == 0 else nx
            pos = along + k
            inside = (pos >= 0) & (pos < n)
            inner_keys[src[inside]] = ((nfields * (c[inside] + k * step) + b) * self.size
                                       + rows[inside])
            G = mats[axis][b]
            g = ghosts[axis][b].g
            for p in np.unique(pos[~inside]):
                sel = np.flatnonzero(pos == p)
                lo, hi = G.indptr[p + g], G.indptr[p + g + 1]
                base = c[sel] - along[sel] * step          # the line's first cell
                for m, w in zip(G.indices[lo:hi], G.data[lo:hi]):
                    g_keys.append((nfields * (base + m * step) + b) * self.size + rows[sel])
                    g_w.append(np.full(sel.size, w))
                    g_src.append(src[sel])
        nline = 0
        if line_entries is not None:
            # single entries: row ``r`` by field ``b`` of the cell at position ``pos`` of
            # the line (``axis``) whose first cell is ``base``; their values follow the
            # blocks' in :attr:`flat_values`
            r, axis_e, base_e, pos_e, b_e = (np.asarray(a, np.int64) for a in line_entries)
            nline = r.size
            src_e = nb * ncell + np.arange(nline)
            for axis in (0, 1):
                n = nx if axis == 0 else ny
                step = 1 if axis == 0 else nx
                for b in range(nfields):
                    sel = np.flatnonzero((axis_e == axis) & (b_e == b))
                    p = pos_e[sel]
                    inside = (p >= 0) & (p < n)
                    k = sel[inside]
                    g_keys.append((nfields * (base_e[k] + p[inside] * step) + b) * self.size
                                  + r[k])
                    g_w.append(np.ones(k.size))
                    g_src.append(src_e[k])
                    G = mats[axis][b]
                    g = ghosts[axis][b].g
                    for q in np.unique(p[~inside]):
                        kk = sel[p == q]
                        lo, hi = G.indptr[q + g], G.indptr[q + g + 1]
                        for m, w in zip(G.indices[lo:hi], G.data[lo:hi]):
                            g_keys.append((nfields * (base_e[kk] + m * step) + b)
                                          * self.size + r[kk])
                            g_w.append(np.full(kk.size, w))
                            g_src.append(src_e[kk])
        extra = np.arange(nfields * ncell, self.size, dtype=np.int64)
        g_keys.append(extra * self.size + extra)           # diagonal of the scalar states
        g_w.append(np.zeros(extra.size))
        g_src.append(np.zeros(extra.size, dtype=np.int64))
        g_keys = np.concatenate(g_keys)
        has = inner_keys >= 0
        ukeys, inv = np.unique(np.concatenate([inner_keys[has], g_keys]), return_inverse=True)
        self.nnz = int(ukeys.size)
        itype = np.int32 if self.nnz < 2**31 - 1 else np.int64
        pos_main = np.full(nb * ncell + nline, self.nnz, dtype=itype)  # ghost only: left out
        pos_main[:nb * ncell][has] = inv[:int(has.sum())]
        self._set_map(pos_main, inv[int(has.sum()):], np.concatenate(g_w),
                      np.concatenate(g_src), nb * ncell + nline)
        cols = ukeys // self.size
        self.indices = (ukeys - cols * self.size).astype(itype)
        indptr = np.zeros(self.size + 1, np.int64)
        np.add.at(indptr, cols + 1, 1)
        self.indptr = np.cumsum(indptr)
        self.nblock_values = nb * ncell

    def table(self, nfields_rows: int | None = None, reach: int = 2) -> np.ndarray:
        """``T[a, b, axis, k + reach]``: the block number of ``(a, b, axis, k)`` (``k = 0``:
        the cell itself, on both axes), ``-1`` where there is no such block: how a
        compiled kernel finds the slot of a partial."""
        nf = self.nfields
        T = np.full((nf, nf, 2, 2 * reach + 1), -1, dtype=np.int64)
        for bi, (a, b, axis, k) in enumerate(self.blocks):
            if axis is None:
                T[a, b, :, reach] = bi
            else:
                T[a, b, axis, k + reach] = bi
        return T
