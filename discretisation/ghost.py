"""Ghost cells: the one place where boundaries become extra cell values.

Every stencil in this project reads an *extended* array ``ue`` of length
``n + 2 g``: ``ue[g:g+n]`` is the interior, ``ue[:g]`` and ``ue[g+n:]`` the
ghosts.  Each boundary kind makes the ghosts an affine function of the
interior values, ``ue = G @ u + c``; :meth:`GhostCells.extend` applies it and
:meth:`GhostCells.matrix` returns ``G`` (sparse, at most two entries per ghost
row) so that Jacobians can be folded back onto the interior unknowns.

Kinds (mirrored on the right side, ``k = 1 .. g`` counts outward):

``periodic``  ``u_{-k} = u_{n-k}``
``even``      mirror about the face, ``u_{-k} = u_{k-1}``  (zero normal derivative)
``constant``  ``u_{-k} = u_0``  (zero-order extrapolation)
``linear``    ``u_{-k} = u_0 + k (u_0 - u_1)``  (zero curvature: linear extrapolation)
``odd``       antisymmetric about the face value ``b``: ``u_{-k} = 2 b - u_{k-1}``,
              so the face value (mean of the two neighbours) is held at ``b``
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .jit import jit
from .workspace import Slots, WorkArrays

KINDS = ("periodic", "even", "constant", "linear", "odd")


@dataclass(frozen=True)
class GhostCells:
    """Affine ghost-cell builder for one field on ``n`` cells with ``g`` ghosts per side."""

    n: int
    g: int
    left: str
    right: str
    left_value: float = 0.0
    right_value: float = 0.0

    def __post_init__(self) -> None:
        for side, kind in (("left", self.left), ("right", self.right)):
            if kind not in KINDS:
                raise ValueError(f"unknown ghost kind {side}={kind!r}; allowed {KINDS}")
        if (self.left == "periodic") != (self.right == "periodic"):
            raise ValueError("periodic ghosts must be periodic on both sides")
        if self.n < self.g or self.n < 2:
            raise ValueError(f"need at least max(2, g={self.g}) cells, got {self.n}")
        object.__setattr__(self, "_rules", self._build_rules())
        # the rules as index arrays: ghost j = sum_t w[j, t] u[src[j, t]] + c[j]
        width = max(len(terms) for _, terms, _ in self._rules)
        dst = np.array([j for j, _, _ in self._rules], dtype=np.intp)
        src = np.zeros((len(self._rules), width), dtype=np.intp)
        w = np.zeros((len(self._rules), width))
        for r, (_, terms, _) in enumerate(self._rules):
            for t, (m, wt) in enumerate(terms):
                src[r, t], w[r, t] = m, wt
        const = np.array([c for _, _, c in self._rules], dtype=float)
        object.__setattr__(self, "_vec", (dst, src, w, const, width == 1 and not const.any()
                                          and bool(np.all(w == 1.0))))

    def _rule(self, kind: str, k: int, value: float):
        """Rule for ghost ``k`` (1-based outward) on the *left* side, in left-side indices."""
        n = self.n
        if kind == "periodic":
            return [(n - k, 1.0)], 0.0
        if kind == "even":
            return [(k - 1, 1.0)], 0.0
        if kind == "constant":
            return [(0, 1.0)], 0.0
        if kind == "linear":
            return [(0, 1.0 + k), (1, -float(k))], 0.0
        # odd
        return [(k - 1, -1.0)], 2.0 * value

    def _build_rules(self):
        """List of (ext_index, [(interior_index, weight), ...], constant)."""
        n, g = self.n, self.g
        rules = []
        for k in range(1, g + 1):
            terms, c = self._rule(self.left, k, self.left_value)
            rules.append((g - k, terms, c))
            terms, c = self._rule(self.right, k, self.right_value)
            # mirror: left index m  <->  right index n - 1 - m (periodic is its own mirror)
            if self.right == "periodic":
                terms = [(k - 1, 1.0)]
            else:
                terms = [(n - 1 - m, w) for m, w in terms]
            rules.append((g + n - 1 + k, terms, c))
        return rules

    @property
    def size(self) -> int:
        """The length of an extended array: the ``n`` cells and ``g`` ghosts on each side."""
        return self.n + 2 * self.g

    def extend(self, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Return the extended array ``G @ u + c`` (written into ``out`` if given)."""
        if out is None:
            out = np.empty(self.size + 0, dtype=np.result_type(u, float))
        g, n = self.g, self.n
        out[g:g + n] = u
        dst, src, w, const, copy_only = self._vec
        if copy_only:                    # periodic, even, constant: plain copies
            out[dst] = u[src[:, 0]]
        else:
            out[dst] = (w * u[src]).sum(axis=1) + const
        return out

    def rules(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The ghost rules as arrays ``(dst, src, w, const)`` for :func:`extend_strided`:
        ghost ``dst[r]`` of the extended array is ``sum_t w[r, t] u[src[r, t]] + const[r]``."""
        dst, src, w, const, _ = self._vec
        return dst.copy(), src.copy(), w.copy(), const.copy()


    def matrix(self) -> tuple[sp.csr_matrix, np.ndarray]:
        """``(G, c)`` with ``extend(u) == G @ u + c``; ``G`` is ``(n + 2g, n)`` CSR."""
        g, n = self.g, self.n
        rows = list(range(g, g + n))
        cols = list(range(n))
        vals = [1.0] * n
        const = np.zeros(self.size)
        for j, terms, c in self._rules:
            const[j] = c
            for m, w in terms:
                rows.append(j)
                cols.append(m)
                vals.append(w)
        G = sp.coo_matrix((vals, (rows, cols)), shape=(self.size, n)).tocsr()
        G.sum_duplicates()
        return G, const


@jit
def fill_ghosts(out, n, g, dst, src, w, const):
    """Compiled :meth:`GhostCells.extend` on an extended array ``out`` (length ``n + 2 g``)
    whose interior ``out[g:g+n]`` is filled: the ghosts by the rules of
    :meth:`GhostCells.rules`."""
    for r in range(dst.shape[0]):
        acc = const[r]
        for t in range(src.shape[1]):
            acc += w[r, t] * out[g + src[r, t]]
        out[dst[r]] = acc


# --- ghost rules packed into a kernel's work arrays --------------------------------------
#: The ghost header: the first slots of a kernel's integer work array ``iw`` (a line's or
#: a mixture's), which say where the ghost rules of its two fields are (0: the rolling
#: phase, every rolling species alike; 1: the static phase): the cells, the ghost rules
#: per field, the terms per rule, and per field the offsets of its rules (in ``iw``) and
#: of their weights (in ``fw``).  A kernel's own slots follow from :data:`GHOST_HEADER`
#: on (``GHOST_SLOTS.then(...)``).
GHOST_SLOTS = Slots(start=0, slots=(("n", 1), ("nrule", 1), ("rwidth", 1),
                                    ("o_rules", 2), ("o_weights", 2)))
I_N, I_NRULE, I_RWIDTH = GHOST_SLOTS["n"], GHOST_SLOTS["nrule"], GHOST_SLOTS["rwidth"]
I_O_RULES = GHOST_SLOTS["o_rules"]        # + field: offset (in iw) of the field's rules
I_O_WEIGHTS = GHOST_SLOTS["o_weights"]    # + field: offset (in fw) of their weights
GHOST_HEADER = GHOST_SLOTS.size


def pack_ghost_rules(ghosts: tuple[GhostCells, GhostCells], work: WorkArrays) -> None:
    """Write the ghost header (:data:`GHOST_SLOTS`) of ``work`` and append the rules of
    both fields' ghosts (rolling, static) to its ``iw`` (positions, padded to one width)
    and ``fw`` (weights, then constants), for :func:`fill_packed_ghosts`."""
    rules = [gh.rules() for gh in ghosts]
    nr = rules[0][0].size
    if rules[1][0].size != nr:
        raise ValueError("both fields need the same number of ghost cells")
    width = max(r[1].shape[1] for r in rules)
    work.set_ints(n=ghosts[0].n, nrule=nr, rwidth=width)
    for field, (dst, src, w, const) in enumerate(rules):
        pad = np.zeros((nr, width), dtype=np.int64)
        pad[:, :src.shape[1]] = src
        wpad = np.zeros((nr, width))
        wpad[:, :w.shape[1]] = w
        work.append_ints("o_rules", [int(d) for d in dst] + [int(s) for s in pad.ravel()],
                         at=field)
        work.append_floats("o_weights", [float(x) for x in wpad.ravel()]
                           + [float(c) for c in const], at=field)


@jit(inline="always")
def fill_packed_ghosts(ue, g, field, fw, iw):
    """:func:`fill_ghosts` of the extended array ``ue`` (``g`` ghosts per side) of field
    ``field`` (0 rolling, 1 static) by the rules :func:`pack_ghost_rules` put in ``iw``
    and ``fw``."""
    n, nr, width = iw[I_N], iw[I_NRULE], iw[I_RWIDTH]
    oi, of = iw[I_O_RULES + field], iw[I_O_WEIGHTS + field]
    dst = iw[oi:oi + nr]
    src = iw[oi + nr:oi + nr + nr * width].reshape((nr, width))
    w = fw[of:of + nr * width].reshape((nr, width))
    const = fw[of + nr * width:of + nr * width + nr]
    fill_ghosts(ue, n, g, dst, src, w, const)


@jit
def extend_strided(y, stride, offset, n, g, dst, src, w, const, out):
    """Compiled :meth:`GhostCells.extend` of the field ``u_i = y[offset + stride i]`` of an
    interleaved state into ``out`` (length ``n + 2 g``), with the rules of
    :meth:`GhostCells.rules`."""
    for i in range(n):
        out[g + i] = y[offset + stride * i]
    fill_ghosts(out, n, g, dst, src, w, const)
