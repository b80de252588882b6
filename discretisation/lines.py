"""Line relaxation: a preconditioner for ``A = I - gamma J`` of a multi-field state on a
:class:`~bcre_mol.discretisation.grid.SurfaceGrid`, in memory and work linear in the cells.

The state is ordered as in :mod:`bcre_mol.discretisation.sparsity2d` (cells row by row, ``c = j nx
+ i``, ``nfields`` fields interleaved, then a few scalar states that no cell equation
reads).  A cell equation reads a cross of cells, so along a grid line (a row of cells,
an *x-line*, or a column, a *y-line*) the part of ``A`` that couples the line to itself
is a band matrix of half-width ``w = nfields (reach + 1) - 1``.  Its LU factors
(partial pivoting, LAPACK's ``gbtf2`` in compiled form) cost ``O(w^2)`` per unknown and
are what :meth:`LineRelaxation.setup` computes for both orientations, with the values
of the entries off the bands in the order the sweeps read them (their columns found
once).  The columns' sweeps run on copies of the vectors in column order, so that
every line, rows and columns alike, is contiguous in memory.

:meth:`LineRelaxation.solve` applies one *alternating symmetric line Gauss-Seidel*
iteration from zero: x-lines bottom to top, then top to bottom, then y-lines left to
right and right to left; each line is solved exactly with the other lines' latest
values.  For transport along a line this is the exact inverse; for transport across
the lines one of the two sweeps of that orientation runs with the flow and is exact for
it too, so the iteration is a good preconditioner of GMRES at any Courant number, where
an approximate factorisation ``(I - gamma J_x)(I - gamma J_y)`` errs by
``gamma^2 J_x J_y`` and fails (measured on the Hadeler-Kuttler pile: 1-3 GMRES
iterations per solve near the steady state, against 5-9 for the exact LU of the
first-order Jacobian).  Entries of a line beyond its band (the wrap of a periodic edge)
are taken with their latest values, like the neighbouring lines'.  The scalar states
come last, by forward substitution.

The matrix is read in the CSC form of :class:`~bcre_mol.discretisation.sparsity2d.
SurfaceJacobianAssembler`; the factors take ``2 (3 w + 1)`` numbers per unknown, each
entry off a band a value and an integer.
"""
from __future__ import annotations

import numpy as np

from .jit import jit

__all__ = ["LineRelaxation", "band_factor", "band_solve"]


@jit
def band_factor(ab, ipiv) -> int:
    """LU factorisation with partial pivoting of a band matrix in place (LAPACK ``gbtf2``).

    ``ab[j, kv + i - j]`` holds ``A[i, j]`` (``kv = kl + ku``; one column per row of
    ``ab``, ``2 kl + ku + 1`` entries, the first ``kl`` for the fill-in), with ``kl = ku =
    (ab.shape[1] - 1) // 3``.  The diagonal of ``U`` is stored as its reciprocals (the
    solve multiplies).  Returns 0, or ``j + 1`` for the first zero pivot."""
    n, ld = ab.shape
    kl = (ld - 1) // 3
    ku = kl
    kv = kl + ku
    info = 0
    ju = 0
    for j in range(n):
        km = min(kl, n - 1 - j)
        jp = 0
        big = abs(ab[j, kv])
        for p in range(1, km + 1):
            if abs(ab[j, kv + p]) > big:
                big = abs(ab[j, kv + p])
                jp = p
        ipiv[j] = j + jp
        if big == 0.0:
            if info == 0:
                info = j + 1
            continue
        ju = max(ju, min(j + ku + jp, n - 1))
        if jp != 0:
            for c in range(j, ju + 1):
                a = ab[c, kv + j + jp - c]
                ab[c, kv + j + jp - c] = ab[c, kv + j - c]
                ab[c, kv + j - c] = a
        inv = 1.0 / ab[j, kv]
        for p in range(1, km + 1):
            ab[j, kv + p] *= inv
        for c in range(j + 1, ju + 1):
            a = ab[c, kv + j - c]
            if a != 0.0:
                for p in range(1, km + 1):
                    ab[c, kv + j + p - c] -= ab[j, kv + p] * a
        ab[j, kv] = inv
    return info


@jit
def band_solve(ab, ipiv, b) -> None:
    """Solve ``A x = b`` in place with the factors of :func:`band_factor`."""
    n, ld = ab.shape
    kl = (ld - 1) // 3
    kv = 2 * kl
    for j in range(n - 1):
        km = min(kl, n - 1 - j)
        m = ipiv[j]
        if m != j:
            t = b[m]
            b[m] = b[j]
            b[j] = t
        bj = b[j]
        if bj != 0.0:
            for p in range(1, km + 1):
                b[j + p] -= ab[j, kv + p] * bj
    for j in range(n - 1, -1, -1):
        bj = b[j] * ab[j, kv]
        b[j] = bj
        if bj != 0.0:
            for i in range(max(0, j - kv), j):
                b[i] -= ab[j, kv + i - j] * bj


@jit
def _place(u, nf, nx, orient):
    """``(line, position along it)`` of unknown ``u`` (``orient`` 0: x-lines, 1: y-lines)."""
    c = u // nf
    a = u - c * nf
    j = c // nx
    i = c - j * nx
    if orient == 0:
        return j, i * nf + a
    return i, j * nf + a


@jit
def off_band(indptr, indices, nf, nx, ny, orient, w, slots, cols) -> None:
    """The entries off the band, by rows in line order (row position ``p = line m +
    loc``).  With ``cols`` empty: count them, ``slots[p] += 1``; else write the column of
    each (as a line position) at ``cols[slots[p]]`` and advance ``slots[p]`` (``slots``
    the row starts from the counts)."""
    ncn = nf * nx * ny
    m = (nx if orient == 0 else ny) * nf
    count = cols.shape[0] == 0
    for v in range(ncn):
        lv, jv = _place(v, nf, nx, orient)
        for k in range(indptr[v], indptr[v + 1]):
            u = indices[k]
            if u >= ncn:
                continue
            lu, iu = _place(u, nf, nx, orient)
            if not (lu == lv and abs(iu - jv) <= w):
                p = lu * m + iu
                if not count:
                    cols[slots[p]] = lv * m + jv
                slots[p] += 1


@jit
def line_setup(indptr, indices, data, gamma, nf, nx, ny, orient, ab, ipiv, ptr, vals,
               fill) -> int:
    """Fill and factor the band of every line of one orientation of ``I - gamma J`` and
    the values ``vals`` of the entries off it (in the order of :func:`off_band`;
    ``fill`` a work array of ``len(ptr) - 1``); returns the first failed line's ``info``
    (0 if none)."""
    ncn = nf * nx * ny
    nl, m, ld = ab.shape
    w = (ld - 1) // 3
    kv = 2 * w
    ab[:] = 0.0
    fill[:] = ptr[:-1]
    for line in range(nl):
        for j in range(m):
            ab[line, j, kv] = 1.0
    for v in range(ncn):
        lv, jv = _place(v, nf, nx, orient)
        for k in range(indptr[v], indptr[v + 1]):
            u = indices[k]
            if u >= ncn:
                continue
            lu, iu = _place(u, nf, nx, orient)
            if lu == lv and abs(iu - jv) <= w:
                ab[lv, jv, kv + iu - jv] -= gamma * data[k]
            else:
                p = lu * m + iu
                vals[fill[p]] = -gamma * data[k]
                fill[p] += 1
    worst = 0
    for line in range(nl):
        info = band_factor(ab[line], ipiv[line])
        if info != 0 and worst == 0:
            worst = info
    return worst


@jit
def line_sweep(forward, ab, ipiv, ptr, cols, vals, r, z, b) -> None:
    """One Gauss-Seidel sweep over the lines of one orientation, in place on ``z``
    (``forward``: lines in increasing order): each line solved with the latest values
    of the entries off its band.  ``r`` and ``z`` are in the orientation's line order
    (``line m + loc``), so every line is contiguous."""
    nl, m, ld = ab.shape
    for step in range(nl):
        line = step if forward else nl - 1 - step
        p0 = line * m
        for loc in range(m):
            p = p0 + loc
            acc = r[p]
            for e in range(ptr[p], ptr[p + 1]):
                acc -= vals[e] * z[cols[e]]
            b[loc] = acc
        band_solve(ab[line], ipiv[line], b)
        for loc in range(m):
            z[p0 + loc] = b[loc]


@jit
def scalar_rows(ncn, rows, cols, src, diag, data, gamma, r, z) -> None:
    """The scalar states after the cells: ``z_e = (r_e + gamma sum_c J_ec z_c) /
    (1 - gamma J_ee)`` (no cell equation reads them; ``rows``, ``cols``, ``src``: their
    entries in the cells' columns, ``diag[e]`` the CSC index of ``J_ee`` or -1)."""
    size = r.shape[0]
    for e in range(ncn, size):
        z[e] = r[e]
    for q in range(rows.shape[0]):
        z[rows[q]] += gamma * data[src[q]] * z[cols[q]]
    for e in range(ncn, size):
        k = diag[e - ncn]
        z[e] /= 1.0 - (gamma * data[k] if k >= 0 else 0.0)


class LineRelaxation:
    """Alternating symmetric line Gauss-Seidel for ``I - gamma J`` (module doc).

    ``indptr``, ``indices``: the CSC pattern of ``J`` (``size x size``, the cell
    unknowns first: ``nfields nx ny`` of them); ``reach``: how many cells each way a cell
    equation reads along an axis (2 for MUSCL faces, 1 for first-order ones)."""

    name = "lines"

    def __init__(self, indptr, indices, *, nx: int, ny: int, nfields: int, reach: int,
                 size: int | None = None) -> None:
        self.indptr = np.ascontiguousarray(indptr)
        self.indices = np.ascontiguousarray(indices)
        self.nx, self.ny, self.nf = int(nx), int(ny), int(nfields)
        ncn = self.ncn = self.nf * self.nx * self.ny
        self.size = size if size is not None else self.indptr.size - 1
        if self.size != self.indptr.size - 1 or self.size < ncn:
            raise ValueError(f"pattern of size {self.indptr.size - 1} for {ncn} cell "
                             f"unknowns and size {self.size}")
        cols_of = np.repeat(np.arange(self.size), np.diff(self.indptr))
        if np.any((cols_of >= ncn) & (self.indices != cols_of)):
            raise ValueError("a cell equation reads a scalar state: the scalar states "
                             "must come last and be read by none")
        self.w = w = self.nf * (int(reach) + 1) - 1
        ld = 3 * w + 1
        itype = self.indices.dtype
        self.ab, self.ipiv, self.off = [], [], []
        for orient, (nl, n_along) in enumerate(((self.ny, self.nx), (self.nx, self.ny))):
            m = n_along * self.nf
            self.ab.append(np.zeros((nl, m, ld)))
            self.ipiv.append(np.zeros((nl, m), np.int32))
            counts = np.zeros(ncn, np.int64)
            off_band(self.indptr, self.indices, self.nf, self.nx, self.ny, orient, w,
                     counts, np.zeros(0, itype))
            ptr = np.zeros(ncn + 1, np.int64)
            np.cumsum(counts, out=ptr[1:])
            cols = np.zeros(ptr[-1], itype)
            off_band(self.indptr, self.indices, self.nf, self.nx, self.ny, orient, w,
                     ptr[:-1].copy(), cols)
            self.off.append((ptr.astype(itype), cols, np.zeros(cols.size)))
        k = np.flatnonzero((self.indices >= ncn) & (cols_of < ncn))
        self.scalar = (self.indices[k].astype(np.int64), cols_of[k], k)
        diag = np.full(self.size - ncn, -1, np.int64)
        k = np.flatnonzero((cols_of >= ncn) & (self.indices == cols_of))
        diag[cols_of[k] - ncn] = k
        self.diag = diag
        self._b = np.zeros(max(self.nx, self.ny) * self.nf)
        self._rt, self._zt = np.zeros(ncn), np.zeros(ncn)
        self._fill = np.zeros(ncn, self.off[0][0].dtype)
        self.data = np.zeros(self.indices.size)
        self.gamma = 0.0

    @property
    def nnz(self) -> int:
        """The non-zeros of the pattern (the length of the ``data`` of :meth:`setup`)."""
        return int(self.indices.size)

    @property
    def nbytes(self) -> int:
        """Bytes held by the factors and the entries off the bands."""
        arrays = (self.ab + self.ipiv + [a for off in self.off for a in off]
                  + [self._b, self._rt, self._zt, self._fill])
        return int(sum(a.nbytes for a in arrays))

    def setup(self, data: np.ndarray, gamma: float) -> None:
        """Factor the lines of ``I - gamma J`` (``data``: the CSC values of ``J``, kept by
        reference for the entries off the bands: do not change them before the next
        setup)."""
        self.data = np.ascontiguousarray(data, float)
        self.gamma = float(gamma)
        for orient in (0, 1):
            ptr, cols, vals = self.off[orient]
            info = line_setup(self.indptr, self.indices, self.data, self.gamma, self.nf,
                              self.nx, self.ny, orient, self.ab[orient], self.ipiv[orient],
                              ptr, vals, self._fill)
            if info:
                raise ZeroDivisionError(f"line relaxation: a line's band of I - gamma J "
                                        f"is singular (gamma = {gamma:g})")

    def solve(self, r: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        """``z ~ (I - gamma J)^{-1} r``: four line sweeps from zero, then the scalar
        states."""
        r = np.ascontiguousarray(r, float)
        if z is None:
            z = np.empty(self.size)
        ncn = self.ncn
        cells = z[:ncn]
        cells[:] = 0.0
        ptr, cols, vals = self.off[0]                       # x-lines: the natural order
        for forward in (True, False):
            line_sweep(forward, self.ab[0], self.ipiv[0], ptr, cols, vals, r, cells, self._b)
        # y-lines: r and z in column order, each column contiguous
        shape = (self.ny, self.nx, self.nf)
        rt, zt = self._rt, self._zt
        rt.reshape(self.nx, self.ny, self.nf)[:] = r[:ncn].reshape(shape).transpose(1, 0, 2)
        zt.reshape(self.nx, self.ny, self.nf)[:] = cells.reshape(shape).transpose(1, 0, 2)
        ptr, cols, vals = self.off[1]
        for forward in (True, False):
            line_sweep(forward, self.ab[1], self.ipiv[1], ptr, cols, vals, rt, zt, self._b)
        cells.reshape(shape)[:] = zt.reshape(self.nx, self.ny, self.nf).transpose(1, 0, 2)
        rows, cols, k = self.scalar
        scalar_rows(self.ncn, rows, cols, k, self.diag, self.data, self.gamma, r, z)
        return z
