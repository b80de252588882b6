"""The line relaxation of ``I - gamma J`` on a surface (bcre_mol.discretisation.lines).

Every check compares with an independent construction (dense or SuperLU solves of the
same matrices); the tolerances are round-off of solves of well-conditioned matrices of
a few hundred unknowns (1e-11 relative) unless stated otherwise.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from bcre_mol.discretisation.lines import LineRelaxation, band_factor, band_solve

RTOL = 1e-11


def band_storage(A: np.ndarray, w: int) -> np.ndarray:
    n = A.shape[0]
    kv = 2 * w
    ab = np.zeros((n, 3 * w + 1))
    for j in range(n):
        for i in range(max(0, j - w), min(n, j + w + 1)):
            ab[j, kv + i - j] = A[i, j]
    return ab


@pytest.mark.parametrize("w", [1, 3, 5])
def test_band_lu_solves_like_a_dense_solve_even_where_it_must_pivot(w):
    rng = np.random.default_rng(w)
    n = 40
    A = np.zeros((n, n))
    for i in range(n):
        for j in range(max(0, i - w), min(n, i + w + 1)):
            A[i, j] = rng.standard_normal()
    A[np.arange(0, n, 3), np.arange(0, n, 3)] = 0.0        # zero pivots: rows must swap
    b = rng.standard_normal(n)
    ab = band_storage(A, w)
    ipiv = np.zeros(n, np.int32)
    assert band_factor(ab, ipiv) == 0
    assert np.any(ipiv != np.arange(n))                    # it did pivot
    x = b.copy()
    band_solve(ab, ipiv, x)
    ref = np.linalg.solve(A, b)
    assert np.abs(x - ref).max() <= RTOL * np.abs(ref).max() * np.linalg.cond(A) / 10


def test_band_lu_reports_a_singular_band():
    A = np.diag([1.0, 2.0, 0.0, 4.0])
    ab = band_storage(A, 1)
    assert band_factor(ab, np.zeros(4, np.int32)) == 3


def cross_matrix(nx, ny, nf, reach, *, rng, vx=None, vy=None, extras=0, wrap_x=False):
    """``J`` of a cross stencil: random couplings of every field pair out to ``reach``
    cells along each axis, or (``vx``, ``vy`` given, ``nf = 1``) first-order upwind
    advection at those velocities; ``extras`` scalar rows reading every cell."""
    ncn = nf * nx * ny
    rows, cols, vals = [], [], []
    for j in range(ny):
        for i in range(nx):
            c = j * nx + i
            for a in range(nf):
                u = nf * c + a
                if vx is not None:
                    rows.append(u), cols.append(u), vals.append(-(abs(vx) + abs(vy)))
                    for d, v, step, along, n in ((1, vx, 1, i, nx), (1, vy, nx, j, ny)):
                        k = along - (1 if v > 0 else -1)
                        if 0 <= k < n:
                            rows.append(u), cols.append(u + (k - along) * step)
                            vals.append(abs(v))
                    continue
                for b in range(nf):
                    rows.append(u), cols.append(nf * c + b), vals.append(rng.normal(-3, 1))
                    for step, along, n in ((1, i, nx), (nx, j, ny)):
                        for k in range(-reach, reach + 1):
                            p = along + k
                            if k == 0:
                                continue
                            if not 0 <= p < n:
                                if not (wrap_x and step == 1):
                                    continue
                                p %= n
                            rows.append(u), cols.append(nf * (c + (p - along) * step) + b)
                            vals.append(rng.normal(0, 0.4))
    for e in range(extras):
        for u in range(0, ncn, 3):
            rows.append(ncn + e), cols.append(u), vals.append(rng.normal())
        rows.append(ncn + e), cols.append(ncn + e), vals.append(-0.5)
    size = ncn + extras
    J = sp.csc_matrix((vals, (rows, cols)), shape=(size, size))
    J.sum_duplicates()
    J.sort_indices()
    return J


def relaxation(J, nx, ny, nf, reach, gamma):
    lr = LineRelaxation(J.indptr, J.indices, nx=nx, ny=ny, nfields=nf, reach=reach)
    lr.setup(J.data, gamma)
    return lr


@pytest.mark.parametrize("vx, vy", [(1.0, 0.7), (-1.0, 0.7), (1.0, -0.7), (-1.0, -0.7)])
def test_upwind_advection_is_solved_exactly_in_every_direction(vx, vy):
    """First-order upwind transport is triangular in the cell order that follows the
    flow: one of the sweeps of each orientation runs with it, so one application is the
    exact inverse at any Courant number (here gamma |v| / dx = 50).  A sweep that ran
    the wrong way, or a sign slip in the off-band updates, leaves a residual of order 1."""
    nx, ny = 9, 7
    J = cross_matrix(nx, ny, 1, 1, rng=None, vx=vx / 0.02, vy=vy / 0.02)
    gamma = 1.0
    A = sp.identity(J.shape[0]) - gamma * J
    b = np.random.default_rng(0).standard_normal(J.shape[0])
    z = relaxation(J, nx, ny, 1, 1, gamma).solve(b)
    assert np.linalg.norm(A @ z - b) <= RTOL * np.linalg.norm(b) * 1e2


def test_couplings_along_x_only_are_solved_exactly():
    rng = np.random.default_rng(1)
    nx, ny, nf = 8, 5, 2
    J = cross_matrix(nx, ny, nf, 2, rng=rng)
    J = J.tocoo()
    cx = (J.row // nf) // nx == (J.col // nf) // nx             # same row of cells
    J = sp.csc_matrix((J.data[cx], (J.row[cx], J.col[cx])), shape=J.shape)
    J.sort_indices()
    A = sp.identity(J.shape[0]) - 0.3 * J
    b = rng.standard_normal(J.shape[0])
    z = relaxation(J, nx, ny, nf, 2, 0.3).solve(b)
    assert np.linalg.norm(A @ z - b) <= RTOL * np.linalg.norm(b)


def reference(A: sp.csc_matrix, nx, ny, nf, w):
    """The same alternating symmetric line Gauss-Seidel built from SuperLU solves of
    block triangular splittings ``(D + L) D^-1 (D + U)`` per orientation."""
    N = nf * nx * ny
    c = np.arange(N) // nf
    lines = ((c // nx, (c % nx) * nf + np.arange(N) % nf),
             (c % nx, (c // nx) * nf + np.arange(N) % nf))
    parts = []
    for line, loc in lines:
        coo = A.tocoo()
        r, k = coo.row, coo.col
        band = (line[r] == line[k]) & (np.abs(loc[r] - loc[k]) <= w)
        # the entries of a line off its band keep their old values in both sweeps
        same = (line[r] == line[k]) & ~band

        def part(mask):
            return sp.csc_matrix((coo.data[mask], (r[mask], k[mask])), shape=A.shape)
        parts.append((part(band), part(line[r] > line[k]), part(line[r] < line[k]),
                      part(same)))

    def solve(b):
        z = np.zeros(N)
        for D, L, U, W in parts:
            # forward sweep: (D + L) z_new = b - (U + W) z_old; backward: (D + U) z_new =
            # b - (L + W) z_old
            z = sla.spsolve((D + L).tocsc(), b - (U + W) @ z)
            z = sla.spsolve((D + U).tocsc(), b - (L + W) @ z)
        return z
    return solve


@pytest.mark.parametrize("wrap_x", [False, True])
def test_matches_a_superlu_construction_of_the_same_iteration(wrap_x):
    """Random couplings of two fields two cells each way (MUSCL's reach), with the wrap
    of a periodic x edge (entries off the band of a line, taken with old values)."""
    rng = np.random.default_rng(2)
    nx, ny, nf, reach = 7, 6, 2, 2
    J = cross_matrix(nx, ny, nf, reach, rng=rng, wrap_x=wrap_x)
    gamma = 0.4
    A = (sp.identity(J.shape[0]) - gamma * J).tocsc()
    b = rng.standard_normal(J.shape[0])
    z = relaxation(J, nx, ny, nf, reach, gamma).solve(b)
    ref = reference(A, nx, ny, nf, nf * (reach + 1) - 1)(b)
    assert np.abs(z - ref).max() <= RTOL * np.abs(ref).max()
    # and it is a preconditioner: the residual is well below that of z = b
    assert np.linalg.norm(A @ z - b) < 0.5 * np.linalg.norm(A @ b - b)


def test_scalar_states_come_last_by_forward_substitution():
    rng = np.random.default_rng(3)
    nx, ny, nf = 6, 5, 2
    J = cross_matrix(nx, ny, nf, 1, rng=rng, extras=3)
    ncn = nf * nx * ny
    gamma = 0.2
    A = (sp.identity(J.shape[0]) - gamma * J).tocsc()
    b = rng.standard_normal(J.shape[0])
    z = relaxation(J, nx, ny, nf, 1, gamma).solve(b)
    cells = relaxation(J[:ncn, :ncn].tocsc(), nx, ny, nf, 1, gamma).solve(b[:ncn])
    assert np.abs(z[:ncn] - cells).max() <= RTOL * np.abs(cells).max()
    resid = (A @ z - b)[ncn:]
    assert np.abs(resid).max() <= RTOL * np.abs(b).max() * 10


def test_a_cell_equation_reading_a_scalar_state_is_refused():
    rng = np.random.default_rng(4)
    J = cross_matrix(4, 4, 1, 1, rng=rng, extras=1).tolil()
    J[0, 16] = 1.0
    J = J.tocsc()
    with pytest.raises(ValueError, match="scalar state"):
        LineRelaxation(J.indptr, J.indices, nx=4, ny=4, nfields=1, reach=1)
