"""The semi-discrete two-species system ``dy/dt = f(t, y)`` and its analytic Jacobian.

State, ordered cell by cell through :class:`discretisation.StateLayout`::

    y = [R1_0, R2_0, s1_0, s2_0, phi_0, R1_1, ..., Q_out1, Q_out2, Q_in1, Q_in2,
         Q_src1, Q_src2]

``s_a = S_a - S_a(0)`` the change of species ``a``'s static phase (for the reason given in
:mod:`bcre_mol.models.line.system`), ``phi`` the fraction of species 1 in the static surface layer,
and the cumulative masses of each species through the left and right faces and from
the sources (each species' mass balance, integrated as ODE states).

The equations are those of :mod:`bcre_mol.models.mixture.kernels`: the rolling form
``conservative`` (eq. MC for each species with the one velocity of the mixture) or
``makse`` (eq. Mak), the capture exchange of :mod:`bcre_mol.laws.capture`.  This class packs a
run's settings into the kernels' work arrays, derives the Jacobian's structure from the
stencils' reach, and folds the blocks through the ghost cells into CSC order
(:class:`discretisation.JacobianAssembler`), as :class:`bcre_mol.models.line.system.SemiDiscreteSystem`
does for one species.  ``source_static``, sources of ``S_1``, ``S_2`` and ``phi`` (three
functions of ``t``), serves manufactured solutions; a config has the rolling sources only.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from bcre_mol.discretisation import GhostCells, JacobianAssembler, StateLayout, UniformGrid
from bcre_mol.discretisation.ghost import GHOST_SLOTS, pack_ghost_rules
from bcre_mol.discretisation.jit import compile_notice, specialised_kernels
from bcre_mol.discretisation.reconstruction import LIMITERS_SMOOTH, limiter_index, scheme_index
from bcre_mol.discretisation.sparsity import Block
from bcre_mol.discretisation.workspace import WorkArrays

import bcre_mol.models.mixture.kernels as K
from bcre_mol.laws.capture import MixtureParameters
from bcre_mol.models.line.kernels import SLOPE_CENTRAL, SLOPE_UPWIND
from bcre_mol.laws.parameters import Parameters
from bcre_mol.models.base import ModelSystem, read_only
from bcre_mol.models.line.system import (GHOSTS, LEFT_KINDS, LIMITER_THRESHOLD, POSITIVITY_FLOOR,
                                         RIGHT_KINDS)
from bcre_mol.laws.velocity import VELOCITY_LAWS

FIELDS = ("R1", "R2", "s1", "s2", "phi")
EXTRAS = ("Q_out1", "Q_out2", "Q_in1", "Q_in2", "Q_src1", "Q_src2")
NONNEGATIVE = ("R1", "R2")
#: the number of species of this system (its laws and kernels are written for two)
SPECIES = 2
assert len(FIELDS) == K.NF and len(EXTRAS) == K.NEXTRA, "the kernels' state layout"
assert [FIELDS.index(f) for f in ("R1", "R2", "s1", "s2", "phi")] == [K.R1, K.R2, K.S1,
                                                                         K.S2, K.PHI]
ROLLING_FORMS = ("conservative", "makse")

_SLOPE = {"upwind": SLOPE_UPWIND, "central": SLOPE_CENTRAL}


@dataclass(frozen=True)
class MixtureBoundaries:
    """Flux boundaries of the rolling phase and the inflow's composition."""

    left: str
    right: str
    inflow_flux: float = 0.0
    inflow_fraction: float = 0.5


def _structure(rolling: str, velocity_needs: tuple[str, ...], advection: str, slope: str,
               kappa: float, right: str):
    """The Jacobian blocks that can be non-zero: ``(cell blocks {(a, b, k)}, Q_out
    blocks {(a, b, m)})`` (numbering of :mod:`bcre_mol.models.mixture.kernels`)."""
    own = {"upwind1": {0, 1}, "central": {0, 1}, "muscl": {-1, 0, 1, 2}}[advection]
    # face offsets m (cell f - 1 + m) of the other species: its share in the slopes of
    # muscl (bcre_mol.models.mixture.kernels.species_slope), the velocity of the total
    cross: set[int] = {0, 1} if advection == "muscl" else set()
    fs: set[int] = set()
    if rolling == "conservative":
        if "R" in velocity_needs or "dRdx" in velocity_needs:
            cross |= {0, 1}
        if "dhdx" in velocity_needs or "absdS" in velocity_needs:
            fs |= {0, 1}
        if "d2S" in velocity_needs:
            fs |= {-1, 0, 1, 2}
    es = {0, 1} if slope == "upwind" else {-1, 1}
    if kappa != 0.0:
        es |= {-1, 0, 1}

    def cells(face):                       # face offsets -> cell offsets of both faces
        return {m - 1 for m in face} | set(face)

    used = set()
    rows_e = (K.S1, K.S2, K.PHI)
    for row in (K.R1, K.R2) + rows_e:
        for b in (K.R1, K.R2, K.PHI):
            used.add((row, b, 0))
        for b in (K.S1, K.S2):
            used |= {(row, b, k) for k in es}
    for a in (K.R1, K.R2):
        other = K.R2 if a == K.R1 else K.R1
        used |= {(a, a, k) for k in cells(own | cross)}
        used |= {(a, other, k) for k in cells(cross)}
        used |= {(a, b, k) for b in (K.S1, K.S2) for k in cells(fs)}
    qout = set()
    if right == "outflow":
        for a in (0, 1):
            field = (K.R1, K.R2)[a]
            other = K.R2 if a == 0 else K.R1
            qout |= {(a, field, m + 1) for m in own | cross}
            qout |= {(a, other, m + 1) for m in cross}
            qout |= {(a, b, m + 1) for b in (K.S1, K.S2) for m in fs}
    return used, qout


class MixtureSystem(ModelSystem):
    """``dy/dt`` and its Jacobian for a two-species run on one grid (module doc)."""

    STATIC = {"s1": "S1", "s2": "S2"}
    DIAGNOSTICS = ("v", "E1", "E2")
    NONNEGATIVE = NONNEGATIVE

    species = 2

    def __init__(self, *, grid: UniformGrid, params: Parameters,
                 mixture: MixtureParameters, rolling: str, velocity: str, advection: str,
                 limiter: str, slope: str, ghost_R: GhostCells, ghost_S: GhostCells,
                 boundaries: MixtureBoundaries,
                 source_R1: Callable[[float], np.ndarray] | None = None,
                 source_R2: Callable[[float], np.ndarray] | None = None,
                 source_static: tuple[Callable[[float], np.ndarray], ...] | None = None,
                 limiter_threshold: float | None = None,
                 positivity_floor: float = POSITIVITY_FLOOR) -> None:
        if rolling not in ROLLING_FORMS:
            raise ValueError(f"unknown rolling form {rolling!r}; allowed {ROLLING_FORMS}")
        self.grid = grid
        self.p = Parameters(*map(float, params))
        self.m = MixtureParameters(*map(float, mixture))
        self.n = n = grid.cells
        self.cell_shape = (n,)
        self.dx = dx = grid.dx
        self.rolling = rolling
        self.velocity_law = VELOCITY_LAWS[velocity]
        self.advection, self.limiter, self.slope = advection, limiter, slope
        self.ghost_R, self.ghost_S = ghost_R, ghost_S
        # phi is read at its own cell only: its ghosts are never used
        self.ghost_phi = GhostCells(n, GHOSTS, "constant", "constant")
        self.bc = boundaries
        self.source_R1, self.source_R2 = source_R1, source_R2
        self.layout = StateLayout(FIELDS, n, EXTRAS)
        self.size = self.layout.size
        thr = LIMITER_THRESHOLD if limiter_threshold is None else float(limiter_threshold)
        self.eps = (thr * dx) ** 2 if limiter in LIMITERS_SMOOTH else 0.0
        self.floor = float(positivity_floor)
        self._structure = _structure(rolling, self.velocity_law.needs, advection, slope,
                                     self.p.kappa, boundaries.right)
        self._assembler: JacobianAssembler | None = None
        self.variant = K.Variant(
            velocity=self.velocity_law.kind, scheme=scheme_index(advection),
            limiter=limiter_index(limiter), slope=_SLOPE[slope],
            left=LEFT_KINDS[boundaries.left], right=RIGHT_KINDS[boundaries.right],
            makse=rolling == "makse", source_1=source_R1 is not None,
            source_2=source_R2 is not None, source_static=source_static is not None)
        self._fw, self._iw = self._pack()
        self._rhs_k = (K.rhs_kernel(*K.law_key(self.variant)) if specialised_kernels()
                       else K.rhs_generic)
        sources = [("o_sR1", source_R1), ("o_sR2", source_R2)]
        if source_static is not None:
            sources += list(zip(("o_sS1", "o_sS2", "o_sphi"), source_static))
        self.set_sources(sources)

    # ------------------------------------------------------------- packing
    def _pack(self):
        """The work arrays ``(fw, iw)`` of the kernels, by the names of their slots
        (:data:`bcre_mol.models.mixture.kernels.IW`,
        :data:`~bcre_mol.models.mixture.kernels.FW`)."""
        n = self.n
        work = WorkArrays(ints=(GHOST_SLOTS, K.IW), floats=K.FW)
        work.set_floats(params=tuple(self.p), mixture=tuple(self.m), dx=self.dx,
                        eps=self.eps, floor=self.floor, inflow=self.bc.inflow_flux,
                        fraction=self.bc.inflow_fraction)
        pack_ghost_rules((self.ghost_R, self.ghost_S), work)
        used, qout = self._structure
        slot, nused = [], 0
        for key in K.CELL_BLOCKS:
            slot.append(nused if key in used else -1)
            nused += key in used
        qslot, nq = [], 0
        for key in K.QOUT_BLOCKS:
            qslot.append(nq if key in qout else -1)
            nq += key in qout
        work.append_ints("o_slot", slot)
        work.append_ints("o_qslot", qslot)
        work.set_ints(nused=nused, **self.variant._asdict())
        m = n + 2 * GHOSTS
        for name, length in (("o_R1e", m), ("o_R2e", m), ("o_Se", m), ("o_sR1", n),
                             ("o_sR2", n), ("o_ref1", n), ("o_ref2", n),
                             ("o_JL", K.NF * K.NF * 5), ("o_sS1", n), ("o_sS2", n),
                             ("o_sphi", n)):
            work.append_floats(name, length)
        return work.arrays()

    def _view(self, name: str) -> np.ndarray:
        """The ``n`` values of ``fw`` from the offset in the slot ``name`` of ``iw``
        (:data:`bcre_mol.models.mixture.kernels.IW`)."""
        o = self._iw[K.IW[name]]
        return self._fw[o:o + self.n]

    _source_view = _view

    @property
    def S_ref(self) -> tuple[np.ndarray, np.ndarray]:
        """The static references ``(S_1(0), S_2(0))``: the state holds the changes."""
        return self._view("o_ref1"), self._view("o_ref2")

    def reference(self, stored: str) -> np.ndarray:
        """The reference of ``s1`` or ``s2`` (a view of the kernels' work array)."""
        return self.S_ref[("s1", "s2").index(stored)]

    def warm_up(self) -> None:
        """Load (or, the first time this variant runs, compile) the kernels before the
        clock starts; a compilation says so in one line on stderr."""
        with compile_notice("the two-species kernels"):
            z = np.zeros(self.n)
            ref1, ref2 = self.S_ref
            y = read_only(self.pack({"R1": z, "R2": z, "S1": ref1, "S2": ref2,
                                     "phi": np.full(self.n, 0.5)}))
            self.diagnostics(y)
            self._rhs_k(0.0, y, np.empty(self.size), self._fw, self._iw)

    # ------------------------------------------------------------ jacobian
    @property
    def assembler(self) -> JacobianAssembler:
        """The fixed sparsity pattern, built once from the stencils' reach."""
        if self._assembler is None:
            used, qout = self._structure
            n, lay = self.n, self.layout
            i = np.arange(n)
            blocks = [Block(rows=lay.rows(FIELDS[a], i), field=b, j=i + k)
                      for (a, b, k) in K.CELL_BLOCKS if (a, b, k) in used]
            for (a, b, m) in K.QOUT_BLOCKS:
                if (a, b, m) in qout:
                    row = np.array([lay.extra_index(EXTRAS[a])])
                    blocks.append(Block(rows=row, field=b, j=np.array([n - 2 + m])))
            ghosts = [self.ghost_R, self.ghost_R, self.ghost_S, self.ghost_S,
                      self.ghost_phi]
            self._assembler = JacobianAssembler(n, lay.nfields, ghosts, blocks,
                                                size=self.size)
        return self._assembler

    def bandwidths(self) -> tuple[int, int]:
        """``(lower, upper)`` half-bandwidths of :meth:`pattern`."""
        a = self.assembler
        return a.lower, a.upper

    def jacobian(self, t: float, y: np.ndarray, JJ: np.ndarray) -> None:
        """Write the analytic Jacobian into ``JJ`` (CSC data of :meth:`pattern`)."""
        asm = self.assembler
        K.jacobian_blocks(float(t), read_only(y), asm.flat_values, self._fw, self._iw)
        asm.assemble(out=JJ)

    # --------------------------------------------------------- diagnostics
    def oscillation_rate(self, t: float, y: np.ndarray) -> float:
        """``max |v| / dx`` (the driver's BDF order cap, as for one species)."""
        if self.rolling == "makse":
            return max(abs(self.m.v_1), abs(self.m.v_2)) / self.dx
        if not self.velocity_law.needs:
            return abs(self.p.v) / self.dx
        v = self.diagnostics(y)["v"]
        return float(np.max(np.abs(v), initial=0.0)) / self.dx

    def diagnose(self, y: np.ndarray, v: np.ndarray, E1: np.ndarray, E2: np.ndarray) -> None:
        """Velocity at the cell centres and the exchanges ``E_1``, ``E_2`` of one state."""
        K.diagnostics(read_only(y), v, E1, E2, self._fw, self._iw)
