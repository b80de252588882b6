"""The semi-discrete BCRE system ``dy/dt = f(t, y)`` and its analytic Jacobian.

State, ordered cell by cell so that the Jacobian is banded (``docs/model.md``)::

    y = [R_0, s_0, R_1, s_1, ..., R_{n-1}, s_{n-1}, Q_out, Q_in, Q_src]

``s_i = S_i - S_ref,i`` is the change of the static phase since the start
(:meth:`SemiDiscreteSystem.set_reference`, the initial state).  CVODE weighs each error
by ``rtol |y_i| + atol``: with ``S`` itself (heights of a few units) the error allowed in
``S`` would be ``rtol |S|``, as large on a fine grid as the change of ``S`` across a cell,
so ``dS/dx`` inside the exchange law would carry errors of order one (measured: on
``10^6`` cells the default run crawls at steps 10x smaller from ``t ~ 0.1``).  With the
change ``s`` the error is held to ``atol`` where the pile has not moved.

``Q_in``, ``Q_out``, ``Q_src`` are the cumulative masses that entered through the
left face, left through the right face, and came from the sources; integrating
them as ODE states gives the mass balance to solver accuracy.  ``Q_out`` comes first:
it reads the last cells, so next to them it keeps the lower half-bandwidth at the
stencil's (4 instead of 5: a smaller band LU and one difference quotient less per
Jacobian).

The finite-volume equations are those of :mod:`bcre_mol.models.line.kernels`, whose compiled loops
evaluate them in one pass over the cells (right-hand side, Jacobian blocks,
diagnostics).  This class packs a variant's settings into the kernels' work arrays,
derives the Jacobian's sparsity structure from the local quantities its laws read
(``law.needs``) and the stencils' reach, and folds the Jacobian blocks through the
ghost cells into CSC order (:class:`discretisation.JacobianAssembler`).  The derivative
of ``max``, ``abs``, the upwind switch and the TVD limiters is taken on the branch that
is active (exact away from the kinks).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from bcre_mol.discretisation import GhostCells, JacobianAssembler, StateLayout, UniformGrid
from bcre_mol.discretisation.boundaries import codes
from bcre_mol.discretisation.ghost import GHOST_SLOTS, pack_ghost_rules
from bcre_mol.discretisation.jit import compile_notice, specialised_kernels
from bcre_mol.discretisation.reconstruction import LIMITERS_SMOOTH, limiter_index, scheme_index
from bcre_mol.discretisation.sparsity import Block
from bcre_mol.discretisation.workspace import WorkArrays

import bcre_mol.models.line.kernels as K
from bcre_mol.laws.exchange import EXCHANGE_LAWS
from bcre_mol.laws.parameters import Parameters
from bcre_mol.laws.rolling import rolling_law
from bcre_mol.laws.velocity import VELOCITY_LAWS
from bcre_mol.models.base import ModelSystem, read_only

#: the fields of a cell, in the order of the state (the compiled kernels read them so:
#: field ``k`` of cell ``i`` at ``y[NF * i + k]``), and the scalar states after the cells
FIELDS = ("R", "s")
EXTRAS = ("Q_out", "Q_in", "Q_src")
NONNEGATIVE = ("R",)            # kept >= 0 by CVODE's constraints
RFIELD, SFIELD = FIELDS.index("R"), FIELDS.index("s")
assert len(FIELDS) == K.NF and EXTRAS[0] == "Q_out", "the kernels' state layout"
GHOSTS = K.G

#: the smooth limiters' threshold is ``eps = (LIMITER_THRESHOLD * dx)^2``: one-sided
#: differences below ``LIMITER_THRESHOLD * dx`` (slopes below it) are smooth data, whatever
#: the grid, so on smooth data the limiter is as (in)active on every grid
LIMITER_THRESHOLD = 5.0
#: noise level of the smooth limiters' positivity cap (the default absolute tolerance)
POSITIVITY_FLOOR = 1e-9

#: the boundary codes of a line's edges (:mod:`bcre_mol.discretisation.boundaries`)
LEFT_KINDS = codes("wall", "inflow", "periodic")
RIGHT_KINDS = codes("outflow", "wall", "periodic")
_SLOPE = K.SLOPE_CODES


@dataclass(frozen=True)
class Boundaries:
    """Flux boundaries of the rolling phase (the ghost kinds are in the GhostCells)."""

    left: str              # wall | inflow | periodic
    right: str             # outflow | wall | periodic
    inflow_flux: float = 0.0


def _face_reach(advection: str, needs: tuple[str, ...], diffusion: float):
    """Cells ``f - 1 + m`` that the flux at face ``f`` reads: ``({m} of R, {m} of S)``."""
    r = {"upwind1": {0, 1}, "central": {0, 1}, "muscl": {-1, 0, 1, 2}}[advection]
    r = set(r)
    s: set[int] = set()
    if "R" in needs or "dRdx" in needs or diffusion:
        r |= {0, 1}
    if "dhdx" in needs or "absdS" in needs:
        s |= {0, 1}
    if "d2S" in needs:
        s |= {-1, 0, 1, 2}
    return r, s


def _cell_reach(needs: tuple[str, ...], slope: str):
    """Cells ``i + k`` that a law at cell ``i`` reads through its local quantities."""
    r: set[int] = set()
    s: set[int] = set()
    diff = {"upwind": {0, 1}, "central": {-1, 1}, "eno2": {-1, 0, 1, 2}}[slope]
    absd = {"upwind": {-1, 0, 1}, "central": {-1, 1}, "eno2": {-2, -1, 0, 1, 2}}[slope]
    if "R" in needs:
        r |= {0}
    if "dRdx" in needs:
        r |= {-1, 1}
    if "dSdx" in needs or "dhdx" in needs:
        s |= diff
    if "absdS" in needs:
        s |= absd
    if "d2S" in needs:
        s |= {-1, 0, 1}
    return r, s


class JacobianStructure(NamedTuple):
    """Which Jacobian entries can be non-zero, whatever the grid: the cell blocks
    ``(a, b, k)`` (row field ``a`` of cell ``i`` reads field ``b`` of cell ``i + k``,
    numbered as :data:`bcre_mol.models.line.kernels.CELL_BLOCKS`) and, for each field ``b``, the
    offsets ``m`` of the cells ``n - 1 + m`` that the ``Q_out`` row reads."""

    cells: frozenset
    q_out: tuple[frozenset, frozenset]


@functools.lru_cache(maxsize=None)
def jacobian_structure(*, exchange: str, velocity: str, advection: str, slope: str,
                       diffusion: float, right: str) -> JacobianStructure:
    """The :class:`JacobianStructure` of a variant: from the local quantities its
    laws read (``law.needs``) and the reach of the stencils that compute them."""
    vel, ex = VELOCITY_LAWS[velocity].needs, EXCHANGE_LAWS[exchange].needs
    fr, fs = _face_reach(advection, vel, diffusion)
    er, es = _cell_reach(ex, slope)
    if velocity == "descent" and "dSdx" in ex:     # the slope along the flow, -|dS/dx|
        es = es | _cell_reach(("absdS",), slope)[1]
    if "v" in ex:                                  # the cell velocity
        vr, vs = _cell_reach(vel, slope)
        er, es = er | vr, es | vs
    face = {RFIELD: fr, SFIELD: fs}
    cell = {RFIELD: er, SFIELD: es}
    used = set()
    for b in (RFIELD, SFIELD):
        for k in {m - 1 for m in face[b]} | set(face[b]) | cell[b]:
            used.add((RFIELD, b, k))
        for k in cell[b]:
            used.add((SFIELD, b, k))
    outflow = right == "outflow"
    return JacobianStructure(frozenset(used), tuple(frozenset(face[b] if outflow else ())
                                                    for b in (RFIELD, SFIELD)))


@functools.lru_cache(maxsize=256)
def jacobian_shape(structure: JacobianStructure, ghost_R: GhostCells,
                   ghost_S: GhostCells) -> tuple[int, int, int]:
    """``(lower, upper, nnz)`` of the Jacobian pattern of ``structure`` on ``ghost_R.n``
    cells with these ghost cells: what :attr:`SemiDiscreteSystem.assembler` reports
    once built, computed without building it.

    Cell ``i`` of an interior row (all its blocks inside the grid) holds one entry per
    block ``(a, b, k)``, at ``(NF i + a, NF (i + k) + b)``; the rows of the cells next
    to the ends, and the ``Q_out`` row, read ghost cells, which fold onto the interior
    cells of their rule (:meth:`discretisation.GhostCells.rules`): those few rows are
    counted entry by entry, as the assembler does.  The cost does not depend on the
    number of cells."""
    n, nf = ghost_R.n, K.NF
    folds = []
    for gh in (ghost_R, ghost_S):
        dst, src, w, _ = gh.rules()
        folds.append({int(d) - gh.g: tuple(int(c) for c, wt in zip(row, wrow) if wt != 0.0)
                      for d, row, wrow in zip(dst, src, w)})

    def cells(b: int, j: int) -> tuple[int, ...]:
        return (j,) if 0 <= j < n else folds[b][j]

    reach = max((abs(k) for _, _, k in structure.cells), default=0)
    edge = sorted(set(range(min(reach, n))) | set(range(max(n - reach, 0), n)))
    entries = {(nf * i + a, nf * c + b) for i in edge for a, b, k in structure.cells
               for c in cells(b, i + k)}
    q_row = nf * n + EXTRAS.index("Q_out")
    entries |= {(q_row, nf * c + b) for b, offsets in enumerate(structure.q_out)
                for m in offsets for c in cells(b, n - 1 + m)}
    interior = n - len(edge)
    offsets = [(a - b - nf * k) for a, b, k in structure.cells] if interior else []
    lower = max([r - c for r, c in entries] + offsets, default=0)
    upper = max([c - r for r, c in entries] + [-o for o in offsets], default=0)
    return lower, upper, len(entries) + interior * len(structure.cells)


class SemiDiscreteSystem(ModelSystem):
    """``dy/dt`` and its Jacobian for one BCRE variant on one grid (see module doc)."""

    STATIC = {"s": "S"}
    DIAGNOSTICS = ("v", "E")
    NONNEGATIVE = NONNEGATIVE

    def __init__(self, *, grid: UniformGrid, params: Parameters, rolling: str, exchange: str,
                 velocity: str, advection: str, limiter: str, slope: str,
                 ghost_R: GhostCells, ghost_S: GhostCells, boundaries: Boundaries,
                 source_R: Callable[[float], np.ndarray] | None = None,
                 source_S: Callable[[float], np.ndarray] | None = None,
                 limiter_threshold: float | None = None,
                 positivity_floor: float = POSITIVITY_FLOOR) -> None:
        self._init_kwargs = {k: v for k, v in locals().items() if k not in ("self", "n")}
        self.grid, self.p = grid, Parameters(*map(float, params))
        self.n = n = grid.cells
        self.cell_shape = (n,)
        self.dx = dx = grid.dx
        self.rolling = rolling_law(rolling, self.p)
        self.exchange_law = EXCHANGE_LAWS[exchange]
        self.velocity_law = VELOCITY_LAWS[velocity]
        self.advection, self.limiter, self.slope = advection, limiter, slope
        self.ghost_R, self.ghost_S = ghost_R, ghost_S
        self.bc = boundaries
        self.source_R, self.source_S = source_R, source_S
        self.layout = StateLayout(FIELDS, n, EXTRAS)
        self.size = self.layout.size
        thr = LIMITER_THRESHOLD if limiter_threshold is None else float(limiter_threshold)
        self.eps = (thr * dx) ** 2 if limiter in LIMITERS_SMOOTH else 0.0
        self.floor = float(positivity_floor)
        self._assembler: JacobianAssembler | None = None
        self._jacobian_ready = False
        self._structure = self._reach()
        self.variant = K.Variant(
            exchange=self.exchange_law.kind, velocity=self.velocity_law.kind,
            scheme=scheme_index(advection), limiter=limiter_index(limiter),
            slope=_SLOPE[slope], left=LEFT_KINDS[boundaries.left], right=RIGHT_KINDS[boundaries.right],
            thermodynamic="v" in self.exchange_law.needs,
            source_R=source_R is not None, source_S=source_S is not None)
        self._fw, self._iw = self._pack()
        self._rhs_k = (K.rhs_kernel(*K.law_key(self.variant)) if specialised_kernels()
                       else K.rhs_generic)
        self.set_sources([("R", source_R), ("S", source_S)])

    # ------------------------------------------------------------- packing
    def _pack(self):
        """The work arrays ``(fw, iw)`` of the kernels, by the names of their slots
        (:data:`bcre_mol.models.line.kernels.IW`, :data:`~bcre_mol.models.line.kernels.FW`)."""
        n = self.n
        work = WorkArrays(ints=(GHOST_SLOTS, K.IW), floats=K.FW)
        work.set_floats(params=tuple(self.p), dx=self.dx, eps=self.eps,
                        phi=self.rolling.exchange_factor, D=self.rolling.diffusion,
                        inflow=self.bc.inflow_flux, floor=self.floor)
        work.set_ints(**self.variant._asdict())
        pack_ghost_rules((self.ghost_R, self.ghost_S), work)
        slot, qslot, nused = self._slots()
        work.append_ints("o_slot", slot)
        work.append_ints("o_qslot", qslot)
        work.set_ints(nused=nused)
        m = n + 2 * GHOSTS
        for name, length in (("o_Re", m), ("o_Se", m), ("o_sR", n), ("o_sS", n),
                             ("o_Sref", n)):
            work.append_floats(name, length)
        return work.arrays()

    @property
    def S_ref(self) -> np.ndarray:
        """The static reference: the state holds ``S - S_ref`` (module doc)."""
        o = self._iw[K.I_O_SREF]
        return self._fw[o:o + self.n]

    def reference(self, stored: str) -> np.ndarray:
        """The reference of ``s``: :attr:`S_ref`."""
        return self.S_ref

    def _source_view(self, name: str) -> np.ndarray:
        o = self._iw[K.I_O_SR if name == "R" else K.I_O_SS]
        return self._fw[o:o + self.n]

    def _reach(self) -> JacobianStructure:
        """Which Jacobian blocks can be non-zero (:func:`jacobian_structure`)."""
        kw = self._init_kwargs
        return jacobian_structure(
            exchange=kw["exchange"], velocity=kw["velocity"], advection=self.advection,
            slope=self.slope, diffusion=self.rolling.diffusion, right=self.bc.right)

    @property
    def structure(self) -> JacobianStructure:
        """The blocks of the Jacobian that can be non-zero (:func:`jacobian_structure`)."""
        return self._structure

    def _slots(self):
        used, qout = self._structure
        slot, nused = [], 0
        for key in K.CELL_BLOCKS:
            if key in used:
                slot.append(nused)
                nused += 1
            else:
                slot.append(-1)
        qslot, nq = [], 0
        for b in (RFIELD, SFIELD):
            for m in range(-1, 3):
                if m in qout[b]:
                    qslot.append(nq)
                    nq += 1
                else:
                    qslot.append(-1)
        return slot, qslot, nused

    def warm_up(self, jacobian: bool = False) -> None:
        """Load (or, the first time this variant runs, compile) the right-hand side and
        the diagnostics, and with ``jacobian`` the analytic Jacobian, before the clock
        starts; a compilation says so in one line on stderr
        (:func:`bcre_mol.discretisation.jit.compile_notice`).  Not done on construction: a system
        built only for its structure or pattern never runs, and a copy without sources
        is another compiled variant."""
        with compile_notice("the line kernels"):
            y = read_only(self.pack({"R": np.zeros(self.n), "S": np.zeros(self.n)}))
            self.diagnostics(y)
            self._rhs_k(0.0, y, np.empty(self.size), self._fw, self._iw)
            if jacobian:
                self.jacobian(0.0, y, np.empty(self.assembler.nnz))

    # ------------------------------------------------------------ jacobian
    @property
    def assembler(self) -> JacobianAssembler:
        """The fixed sparsity pattern, built once from the structure of the laws."""
        if self._assembler is None:
            used, qout = self._structure
            n = self.n
            i = np.arange(n)
            lay = self.layout
            blocks = [Block(rows=lay.rows(FIELDS[a], i), field=b, j=i + k)
                      for (a, b, k) in K.CELL_BLOCKS if (a, b, k) in used]
            row = np.array([lay.extra_index("Q_out")])
            blocks += [Block(rows=row, field=b, j=np.array([n - 1 + m]))
                       for b in (RFIELD, SFIELD) for m in range(-1, 3) if m in qout[b]]
            self._assembler = JacobianAssembler(n, lay.nfields, [self.ghost_R, self.ghost_S],
                                                blocks, size=self.size)
        return self._assembler

    def bandwidths(self) -> tuple[int, int]:
        """``(lower, upper)`` half-bandwidths of :meth:`pattern`, without building the
        pattern (the band solver never needs it): :func:`jacobian_shape`, or the built
        pattern's when it exists."""
        if self._assembler is not None:
            return self._assembler.lower, self._assembler.upper
        return jacobian_shape(self._structure, self.ghost_R, self.ghost_S)[:2]

    def jacobian(self, t: float, y: np.ndarray, JJ: np.ndarray) -> None:
        """Write the analytic Jacobian ``df/dy`` into ``JJ`` (CSC data of :meth:`pattern`)."""
        asm = self.assembler
        y = read_only(y)
        if self._jacobian_ready:
            K.jacobian_blocks(float(t), y, asm.flat_values, self._fw, self._iw)
        else:                                  # the first call loads or compiles it
            with compile_notice("the analytic Jacobian kernel"):
                K.jacobian_blocks(float(t), y, asm.flat_values, self._fw, self._iw)
            self._jacobian_ready = True
        asm.assemble(out=JJ)

    # --------------------------------------------------------- diagnostics
    def oscillation_rate(self, t: float, y: np.ndarray) -> float:
        """``max |v| / dx``: the frequency of the fastest advected grid mode, an estimate of
        the largest imaginary part of the Jacobian's eigenvalues (the driver caps the BDF
        order with it).  The constant velocity law needs no pass over the cells."""
        if not self.velocity_law.needs:
            return abs(self.p.v) / self.dx
        v = self.diagnostics(y)["v"]
        return float(np.max(np.abs(v), initial=0.0)) / self.dx

    def diagnose(self, y: np.ndarray, v: np.ndarray, E: np.ndarray) -> None:
        """Velocity at cell centres ``v`` and exchange ``E = dS/dt`` (without sources) of
        one state (the protocol's :meth:`diagnostics` names them ``v``, ``E``)."""
        K.diagnostics(read_only(y), v, E, self._fw, self._iw)
