"""discretisation/: ghost cells, stencils, limiters, reconstruction, Jacobian assembly."""
import numpy as np
import pytest
import scipy.sparse as sp

from bcre_mol.discretisation import GhostCells, JacobianAssembler, UniformGrid, stencils
from bcre_mol.discretisation.reconstruction import LIMITERS, LIMITERS_TVD
from bcre_mol.discretisation.reconstruction import face_states_array as face_states
from bcre_mol.discretisation.sparsity import cell_blocks


def test_grid_centres_edges():
    g = UniformGrid(-1.0, 3.0, 8)
    assert g.dx == pytest.approx(0.5)
    assert g.edges[0] == -1.0 and g.edges[-1] == 3.0
    np.testing.assert_allclose(g.centres, np.linspace(-0.75, 2.75, 8))


@pytest.mark.parametrize("kind,left,right", [
    ("periodic", [7, 8], [1, 2]),          # u = 1..8 ; wrap
    ("even", [2, 1], [8, 7]),
    ("constant", [1, 1], [8, 8]),
    ("linear", [-1, 0], [9, 10]),          # exact for a linear profile
])
def test_ghost_kinds(kind, left, right):
    u = np.arange(1.0, 9.0)
    ue = GhostCells(8, 2, kind, kind).extend(u)
    np.testing.assert_allclose(ue[:2], left)
    np.testing.assert_allclose(ue[-2:], right)


def test_ghost_odd_holds_face_value():
    u = np.array([1.0, 2.0, 4.0, 7.0])
    ue = GhostCells(4, 2, "odd", "odd", left_value=0.5, right_value=-3.0).extend(u)
    assert 0.5 * (ue[1] + ue[2]) == pytest.approx(0.5)      # face value at x_min
    assert 0.5 * (ue[-3] + ue[-2]) == pytest.approx(-3.0)   # face value at x_max


@pytest.mark.parametrize("kinds", [("even", "constant"), ("linear", "odd"), ("periodic", "periodic")])
def test_ghost_matrix_is_the_same_affine_map(kinds):
    gh = GhostCells(7, 2, *kinds, left_value=0.3, right_value=1.1)
    u = np.random.default_rng(1).random(7)
    G, c = gh.matrix()
    np.testing.assert_allclose(G @ u + c, gh.extend(u), rtol=0, atol=1e-15)


def test_ghost_rejects_one_sided_periodic():
    with pytest.raises(ValueError):
        GhostCells(5, 2, "periodic", "even")


def _ext(f, n=20, g=2):
    x = (np.arange(-g, n + g) + 0.5) / n
    return x, f(x)


def test_stencils_exact_on_quadratics():
    """Central/second differences are exact for quadratics; one-sided for linears."""
    g, n = 2, 20
    dx = 1.0 / n
    x, ue = _ext(lambda x: 3 * x**2 - x + 2)
    xc = x[g:-g]
    np.testing.assert_allclose(stencils.arrays.central(ue, g, dx), 6 * xc - 1, atol=1e-12)
    np.testing.assert_allclose(stencils.arrays.second(ue, g, dx), 6.0, atol=1e-9)
    xf = np.arange(n + 1) / n
    np.testing.assert_allclose(stencils.arrays.face_difference(ue, g, dx), 6 * xf - 1, atol=1e-12)
    np.testing.assert_allclose(stencils.arrays.face_second(ue, g, dx), 6.0, atol=1e-9)
    _, lin = _ext(lambda x: 2 - 5 * x)
    np.testing.assert_allclose(stencils.arrays.forward(lin, g, dx), -5, atol=1e-12)
    np.testing.assert_allclose(stencils.arrays.backward(lin, g, dx), -5, atol=1e-12)


def test_godunov_abs_is_upwind_and_monotone_at_a_crater():
    """At a V-shaped crater bottom the Godunov |du/dx| is 0 (no accretion signal from
    the kink) and at a ridge it takes the full slope; |central| gets both wrong."""
    g, dx = 2, 1.0
    crater = np.array([4, 3, 2, 1, 0, 1, 2, 3, 4], float)   # cells 2..6 interior (n = 5)
    ridge = -crater
    gc = stencils.arrays.godunov_abs(crater, g, dx)
    gr = stencils.arrays.godunov_abs(ridge, g, dx)
    assert gc[2] == 0.0 and stencils.arrays.central_abs(crater, g, dx)[2] == 0.0
    assert gr[2] == 1.0 and stencils.arrays.central_abs(ridge, g, dx)[2] == 0.0
    np.testing.assert_allclose(gc[[0, 1, 3, 4]], 1.0)


@pytest.mark.parametrize("fn", [stencils.arrays.forward, stencils.arrays.backward, stencils.arrays.central,
                                stencils.arrays.second, stencils.arrays.godunov_abs, stencils.arrays.central_abs,
                                stencils.arrays.face_difference, stencils.arrays.face_second])
def test_stencil_partials_match_finite_differences(fn):
    g, dx = 2, 0.1
    rng = np.random.default_rng(3)
    ue = np.cumsum(rng.normal(size=14))
    val, d = fn(ue, g, dx, jac=True)
    face = "face" in fn.__name__
    base = g - 1 if face else g
    for k, c in d.items():
        h = 1e-6
        num = np.zeros_like(val)
        for i in range(val.size):
            up, dn = ue.copy(), ue.copy()
            up[base + i + k] += h
            dn[base + i + k] -= h
            num[i] = (fn(up, g, dx)[i] - fn(dn, g, dx)[i]) / (2 * h)
        np.testing.assert_allclose(np.broadcast_to(c, val.shape), num, atol=1e-6)


@pytest.mark.parametrize("name", sorted(LIMITERS_TVD))
def test_limiters_tvd_and_symmetric(name):
    phi = LIMITERS[name]
    a = np.array([1.0, 1.0, 1.0, -2.0, 0.5, 3.0, 1.0])
    b = np.array([1.0, -1.0, 0.0, -1.0, 2.0, 0.1, 5.0])
    s, _, _ = phi(a, b)
    s2, _, _ = phi(b, a)
    np.testing.assert_allclose(s, s2)                       # symmetric in (a, b)
    assert s[0] == pytest.approx(1.0)                       # equal slopes kept
    assert s[1] == 0.0 and s[2] == 0.0                      # extrema: no slope
    ok = a * b > 0
    assert np.all(np.abs(s[ok]) <= 2 * np.minimum(np.abs(a[ok]), np.abs(b[ok])) + 1e-15)
    assert np.all(np.sign(s[ok]) == np.sign(a[ok]))


@pytest.mark.parametrize("name", sorted(LIMITERS))
def test_muscl_exact_for_linear_and_partials(name):
    g = 2
    ue = 0.5 + 0.3 * np.arange(12.0)
    uL, uR = face_states(ue, g, "muscl", name)
    faces = 0.5 * (ue[g - 1:g + 8] + ue[g:g + 9])         # face values of the line
    if name in LIMITERS_TVD:
        np.testing.assert_allclose(uL, faces, atol=1e-12)
        np.testing.assert_allclose(uR, faces, atol=1e-12)
    else:   # the positivity cap changes a slope s of a cell u by ~ s^2 / (8 u^2) of it
        rel = (0.3 / ue[g - 1:g + 8]) ** 2 / 8
        assert np.all(np.abs(uL - faces) <= 0.15 * rel + 1e-12)  # 1 - 1/sqrt(1+x) <= x/2
    rng = np.random.default_rng(5)
    w = np.cumsum(rng.random(12)) + np.sin(np.arange(12.0))
    uL, uR, dL, dR = face_states(w, g, "muscl", name, jac=True)
    h = 1e-7
    for states, d, idx in ((uL, dL, 0), (uR, dR, 1)):
        for m, c in d.items():
            num = np.zeros_like(states)
            for f in range(states.size):
                up, dn = w.copy(), w.copy()
                up[g - 1 + f + m] += h
                dn[g - 1 + f + m] -= h
                num[f] = (face_states(up, g, "muscl", name)[idx][f]
                          - face_states(dn, g, "muscl", name)[idx][f]) / (2 * h)
            np.testing.assert_allclose(np.broadcast_to(c, states.shape), num, atol=1e-5)


def test_assembler_folds_ghosts_and_is_banded():
    """Assembling diagonals through ghost maps equals the dense product  D_ext @ G."""
    n, nf = 6, 2
    ghosts = [GhostCells(n, 2, "even", "constant"), GhostCells(n, 2, "linear", "odd", 0, 1.0)]
    offsets = {(a, b): [-2, -1, 0, 1, 2] for a in range(nf) for b in range(nf)}
    keys, blocks = cell_blocks(n, nf, offsets)
    asm = JacobianAssembler(n, nf, ghosts, blocks)
    rng = np.random.default_rng(0)
    dense_ext = np.zeros((nf * n, nf * (n + 4)))
    for view, (a, b, k) in zip(asm.values, keys):
        view[:] = rng.normal(size=n)
        for i in range(n):
            dense_ext[nf * i + a, nf * (i + k + 2) + b] += view[i]
    # interleave the ghost maps into one matrix from interior state to extended state
    Gfull = np.zeros((nf * (n + 4), nf * n))
    for b, gh in enumerate(ghosts):
        G = gh.matrix()[0].toarray()
        Gfull[b::nf, b::nf] = G
    expected = dense_ext @ Gfull
    got = sp.csc_matrix((asm.assemble(), asm.indices, asm.indptr), shape=(nf * n, nf * n)).toarray()
    np.testing.assert_allclose(got, expected, atol=1e-14)
    assert asm.lower <= nf * 2 + 1 and asm.upper <= nf * 2 + 1
    assert asm.nnz <= (2 * (nf * 2 + 1) + 1) * nf * n          # linear in n
