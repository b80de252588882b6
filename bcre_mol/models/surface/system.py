"""The semi-discrete model on a surface ``(x, y)``: ``dy/dt = f(t, y)`` and its analytic
Jacobian in sparse form (``docs/model.md``, "Surfaces").

State, cells row by row (``c = j nx + i``) and fields interleaved as on a line::

    y = [R_0, s_0, R_1, s_1, ..., R_{N-1}, s_{N-1}, Q_out, Q_in, Q_src]

``s = S - S_ref`` as in :class:`bcre_mol.models.line.system.SemiDiscreteSystem`; ``Q_out`` is the
cumulative mass that left through every outflow edge and over the table's rim,
``Q_in`` what came in through inflow edges, ``Q_src`` what the sources added.

The equations are those of :mod:`bcre_mol.models.surface.kernels`: the rolling equation in flux
form (eq. MC, or eq. B1 with ``div(D grad R)`` and ``-dh/dt``), the exchange laws of
:mod:`bcre_mol.laws.exchange` with ``|grad S|``, the Laplacian and the slope along the flow in
place of their 1-D quantities, and the velocity laws that have a direction:

``constant``  the uniform vector ``(v, v_y)``;
``descent``   ``v = -mu grad h`` (with ``exchange = "bcre"``, ``gamma = rho_s = 1``,
              ``kappa = 0``: the Hadeler-Kuttler model of growing sandpiles on a table,
              ``S_t = (a - |grad S|) R``, ``R_t = div(R grad S) - (a - |grad S|) R + f``).

``gradient``, ``slope`` and ``equivalent`` are refused on a surface
(:data:`UNSUPPORTED_VELOCITY`): their 1-D formulas give a speed along ``+x`` and no
direction, and the paper gives no 2-D form.

The Jacobian of a surface has a bandwidth of about ``2 nx`` in any cell ordering, so it is
assembled in CSC form (:class:`bcre_mol.discretisation.sparsity2d.SurfaceJacobianAssembler`) for
SuperLU or for the preconditioner of GMRES; no band and nothing ``N x N``.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from bcre_mol.discretisation import GhostCells, StateLayout, SurfaceGrid
from bcre_mol.discretisation.boundaries import KINDS
from bcre_mol.discretisation.cutcells import (cell_volumes, ghost_fluid_weights,
                                              second_ghost_weights)
from bcre_mol.discretisation.jit import compile_notice
from bcre_mol.discretisation.lines import LineRelaxation
from bcre_mol.discretisation.reconstruction import LIMITERS_SMOOTH, limiter_index, scheme_index
from bcre_mol.discretisation.sparsity2d import SurfaceJacobianAssembler
from bcre_mol.discretisation.stencils import SLOPES
from bcre_mol.discretisation.workspace import WorkArrays

import bcre_mol.models.surface.kernels as K
from bcre_mol.laws.exchange import EXCHANGE_LAWS
from bcre_mol.laws.parameters import Parameters
from bcre_mol.laws.rolling import rolling_law
from bcre_mol.models.base import ModelSystem, read_only
from bcre_mol.models.line.system import LIMITER_THRESHOLD, POSITIVITY_FLOOR
from bcre_mol.laws.velocity import VELOCITY_LAWS

FIELDS = ("R", "s")
EXTRAS = ("Q_out", "Q_in", "Q_src")
NONNEGATIVE = ("R",)
EDGES = ("left", "right", "bottom", "top")
#: the velocity laws a surface refuses, and why (one line each)
UNSUPPORTED_VELOCITY = {
    "gradient": "its 1-D formula alpha dR/dx + beta R + delta gives a speed along +x, "
                "not a direction on a surface",
    "slope": "its 1-D formula switches on the sign of dh/dx and gives no direction on a "
             "surface",
    "equivalent": "it is derived from the 1-D laws along +x and gives no direction on a "
                  "surface",
}
#: ghost kinds (``bcre_mol.discretisation.ghost``) of each rolling edge and static kind
ROLLING_GHOSTS = {"wall": "even", "inflow": "constant", "outflow": "constant",
                  "periodic": "periodic"}
STATIC_GHOSTS = {"free": "linear", "fixed": "odd"}
#: the static phase off the table, and the value the table's rim holds it at
RIM_VALUE = 0.0
#: the ghost kinds of the table's rim, per field: an ``outflow`` edge with the static
#: phase ``fixed`` at :data:`RIM_VALUE`
RIM_GHOSTS = (ROLLING_GHOSTS["outflow"], STATIC_GHOSTS["fixed"])


def _blocks(rolling_reach=(1, 2), static_reach=(1,)):
    """The Jacobian's blocks ``(row field, column field, axis, offset)``: the rolling row
    reads two cells each way along each axis with MUSCL faces or the ENO2 slope (one with
    upwind1 or central faces and the upwind or central slope), the static row two with
    the ENO2 slope, else one."""
    blocks = []
    for a, reach in ((0, tuple(rolling_reach)), (1, tuple(static_reach))):
        for b in (0, 1):
            blocks.append((a, b, None, 0))
            for axis in (0, 1):
                for k in reach:
                    blocks += [(a, b, axis, -k), (a, b, axis, k)]
    return blocks


class SurfaceSystem(ModelSystem):
    """``dy/dt`` and its Jacobian for one model variant on one surface (module doc).

    ``edges`` maps ``left, right, bottom, top`` to the rolling edge kind (``outflow``,
    ``wall``, ``inflow``, ``periodic``); ``static`` to ``(kind, value)`` with kind
    ``free`` or ``fixed``.  ``source_R`` / ``source_S``: ``s(t) -> (ny, nx)`` arrays."""

    STATIC = {"s": "S"}
    DIAGNOSTICS = ("v_x", "v_y", "E")
    NONNEGATIVE = NONNEGATIVE

    def __init__(self, *, grid: SurfaceGrid, params: Parameters, rolling: str,
                 exchange: str, velocity: str, advection: str, limiter: str, slope: str,
                 edges: dict, static: dict, inflow_flux: float = 0.0,
                 source_R: Callable[[float], np.ndarray] | None = None,
                 source_S: Callable[[float], np.ndarray] | None = None,
                 limiter_threshold: float | None = None,
                 positivity_floor: float = POSITIVITY_FLOOR) -> None:
        self._init = {k: v for k, v in locals().items() if k != "self"}
        if velocity in UNSUPPORTED_VELOCITY:
            raise ValueError(f"velocity law {velocity!r} on a surface: "
                             f"{UNSUPPORTED_VELOCITY[velocity]}")
        self.grid, self.p = grid, Parameters(*map(float, params))
        self.nx, self.ny = nx, ny = grid.nx, grid.ny
        self.n = nx * ny
        self.cell_shape = (ny, nx)
        self.dx, self.dy = grid.dx, grid.dy
        self.rolling = rolling_law(rolling, self.p)
        self.exchange_law = EXCHANGE_LAWS[exchange]
        self.velocity_law = VELOCITY_LAWS[velocity]
        self.advection, self.limiter, self.slope = advection, limiter, slope
        self.edges = {e: edges[e] for e in EDGES}
        self.static = {e: static[e] for e in EDGES}
        for lo, hi in (("left", "right"), ("bottom", "top")):
            if (self.edges[lo] == "periodic") != (self.edges[hi] == "periodic"):
                raise ValueError(f"edges {lo} and {hi}: periodic on one needs periodic on "
                                 f"the other")
        self.ghosts = [[self._ghost(lo, hi, n, field) for field in (0, 1)]
                       for lo, hi, n in (("left", "right", nx), ("bottom", "top", ny))]
        self.layout = StateLayout(FIELDS, self.n, EXTRAS)
        self.size = self.layout.size
        self.source_R, self.source_S = source_R, source_S
        thr = LIMITER_THRESHOLD if limiter_threshold is None else float(limiter_threshold)
        smooth = limiter in LIMITERS_SMOOTH
        vv = math.hypot(self.p.v, self.p.v_y)
        vhx, vhy = (self.p.v / vv, self.p.v_y / vv) if vv > 0 else (0.0, 0.0)
        work = WorkArrays(ints=K.IW, floats=K.FW)
        work.set_floats(dx=self.dx, dy=self.dy,
                        eps_x=(thr * self.dx) ** 2 if smooth else 0.0,
                        eps_y=(thr * self.dy) ** 2 if smooth else 0.0,
                        floor=float(positivity_floor), phi=self.rolling.exchange_factor,
                        D=self.rolling.diffusion, inflow=float(inflow_flux),
                        vhat_x=vhx, vhat_y=vhy)
        work.set_ints(nx=nx, ny=ny, exchange=self.exchange_law.kind,
                      velocity=self.velocity_law.kind, scheme=scheme_index(advection),
                      limiter=limiter_index(limiter), slope=SLOPES.index(slope),
                      **{edge: KINDS[self.edges[edge]] for edge in EDGES},
                      thermodynamic="v" in self.exchange_law.needs,
                      source_R=source_R is not None, source_S=source_S is not None)
        self._fw, self._iw = work.arrays()
        iw = self._iw
        self._px = self.p
        self._py = self.p._replace(v=self.p.v_y)
        self._Re = np.zeros((ny + 2 * K.G, nx + 2 * K.G))
        self._Se = np.zeros((ny + 2 * K.G, nx + 2 * K.G))
        self._S_ref = np.zeros(self.n)
        self._on = grid.on_table.ravel().astype(np.int8)
        volume = cell_volumes(grid.table_fraction, grid.on_table).ravel()
        self._vol = np.ascontiguousarray(np.stack(
            [volume, np.where(volume > 0, 1.0 / np.where(volume > 0, volume, 1.0), 0.0)]))
        self._sR, self._sS = np.zeros(self.n), np.zeros(self.n)
        self._rules = tuple(self._rule_arrays(self.ghosts[axis][field])
                            for axis, field in ((0, 0), (0, 1), (1, 0), (1, 1)))
        self._runs = np.zeros((2, self.n, 4), np.int8)   # distances <= REACH, kinds
        K.table_runs(self._on, iw, self._runs)
        self._edge = self.edge_rules() + self.rim_rules()
        self._work = K.work_arrays()
        self._plan = K.plan_arrays(self._on, iw, self._runs)
        self._assembler: SurfaceJacobianAssembler | None = None
        self._T = None
        self.set_sources([("R", source_R), ("S", source_S)])

    # ------------------------------------------------------------- set-up
    def _ghost(self, lo: str, hi: str, n: int, field: int) -> GhostCells:
        if self.edges[lo] == "periodic":
            return GhostCells(n, K.G, "periodic", "periodic")
        if field == 0:
            return GhostCells(n, K.G, ROLLING_GHOSTS[self.edges[lo]],
                              ROLLING_GHOSTS[self.edges[hi]])
        (klo, vlo), (khi, vhi) = self.static[lo], self.static[hi]
        return GhostCells(n, K.G, STATIC_GHOSTS[klo], STATIC_GHOSTS[khi], float(vlo),
                          float(vhi))

    def edge_rules(self):
        """The ghost rules of the ends of a run of table cells, relative to the end:
        ``(m, w, const)`` indexed ``[axis, field, kind, side, k - 1]`` (``kind``
        ``K.DOMAIN``: the domain edge's :class:`~discretisation.GhostCells`, ``K.RIM``:
        the table rim's, :data:`RIM_GHOSTS` at :data:`RIM_VALUE`; ``side`` 0 the low
        end, 1 the high end; ghost ``k`` outward): ghost ``k`` is ``const + sum_t w[t]
        u[end -+ m[t]]`` (``m`` counts inward from the end).  The rules are the ghost
        builder's own, read off its rules on a line."""
        G, nw = K.G, K.W
        m = np.zeros((2, 2, 2, 2, G, nw), np.int64)
        w = np.zeros((2, 2, 2, 2, G, nw))
        c = np.zeros((2, 2, 2, 2, G))
        for axis in range(2):
            for field in range(2):
                rim = GhostCells(G, G, RIM_GHOSTS[field], RIM_GHOSTS[field], RIM_VALUE,
                                 RIM_VALUE)
                for kind, ghost in ((K.DOMAIN, self.ghosts[axis][field]), (K.RIM, rim)):
                    if ghost.left == "periodic":
                        continue                    # a periodic axis has no domain end
                    dst, src, wt, const = ghost.rules()
                    n = ghost.n
                    for r in range(dst.size):
                        if dst[r] < G:
                            side, k, inward = 0, G - dst[r], src[r]
                        else:
                            side, k, inward = 1, dst[r] - (G + n - 1), n - 1 - src[r]
                        inward = np.where(wt[r] != 0.0, inward, 0)   # padding terms
                        if np.any((inward < 0) | (inward >= G)) or src.shape[1] > nw:
                            raise AssertionError("a ghost rule reads beyond the reach")
                        t = slice(0, src.shape[1])
                        m[axis, field, kind, side, k - 1, t] = inward
                        w[axis, field, kind, side, k - 1, t] = wt[r]
                        c[axis, field, kind, side, k - 1] = const[r]
        return m, w, c

    def rim_rules(self) -> tuple[np.ndarray, np.ndarray]:
        """The static phase's first two ghosts beyond the table's rim, per cell and end
        of its runs, as ``(index, rows)``: ``rows[index[axis, c, side]] = (w, const, w2,
        const2)``, the ghost-fluid values ``const + w S_end`` and ``const2 + w2
        S_{end-1}`` (one cell in from the end) of
        :func:`~bcre_mol.discretisation.cutcells.ghost_fluid_weights` and
        :func:`~bcre_mol.discretisation.cutcells.second_ghost_weights` at the
        fractional distance ``theta`` of the run's end cell to the rim
        (``grid.rim``); ``theta = 1/2`` (the rim on the face: the table's rule, row 0)
        where the grid has no crossings or the run does not end at the rim.  The rows
        are the distinct ones (a few per rim cell), so the table costs 16 bytes per cell
        (the index) instead of the 128 of a row per cell and end.  The second ghost is
        read by the cell stencils of the ENO2 slope alone (kernels' ``resolve``)."""
        theta = np.full((2, self.n, 2), 0.5)
        crossings = self.grid.rim
        if crossings is not None:
            cells = np.arange(self.n)
            i, j = cells % self.nx, cells // self.nx
            for axis in range(2):
                n, pos = (self.nx, i) if axis == 0 else (self.ny, j)
                step = 1 if axis == 0 else self.nx
                for side, sgn in ((0, -1), (1, 1)):
                    dist = self._runs[axis, :, 2 * side].astype(np.int64)
                    rim = (self._runs[axis, :, 2 * side + 1] == K.RIM) & (self._on == 1)
                    end = (pos + sgn * dist) % n        # a run may go on through a periodic edge
                    endc = cells + (end - pos) * step
                    t = crossings[axis, side].ravel()[endc]
                    theta[axis, :, side] = np.where(rim & np.isfinite(t), t, 0.5)
        values, index = np.unique(np.concatenate([[0.5], theta.ravel()]),
                                  return_inverse=True)       # theta = 1/2 first: row 0
        index = index[1:]
        w, const = ghost_fluid_weights(values, RIM_VALUE)
        w2, const2 = second_ghost_weights(values, RIM_VALUE)
        rows = np.ascontiguousarray(np.stack([w, const, w2, const2], axis=-1))
        return (np.ascontiguousarray(index.reshape(theta.shape), dtype=np.int32), rows)

    @staticmethod
    def _rule_arrays(ghost: GhostCells):
        dst, src, w, const = ghost.rules()
        return (np.ascontiguousarray(dst, np.int64), np.ascontiguousarray(src, np.int64),
                np.ascontiguousarray(w, float), np.ascontiguousarray(const, float))

    @property
    def S_ref(self) -> np.ndarray:
        """The static reference the stored ``s = S - S_ref`` is measured from."""
        return self._S_ref

    def reference(self, stored: str) -> np.ndarray:
        """The reference of ``s`` (flat over the cells)."""
        return self._S_ref

    def _source_view(self, name: str) -> np.ndarray:
        return self._sR if name == "R" else self._sS

    def warm_up(self) -> None:
        """Load (or, the first time this variant runs, compile) the kernels before the
        clock starts; a compilation says so in one line on stderr."""
        with compile_notice("the surface kernels"):
            y = read_only(np.zeros(self.size))      # CVODE's states are read-only
            self.diagnostics(y)
            self.rhs(0.0, y, np.empty(self.size))

    # ------------------------------------------------------------ fields
    @property
    def cell_volume(self) -> np.ndarray:
        """``(ny, nx)``: the share of ``dx dy`` each cell holds (:func:`~bcre_mol.
        discretisation.cutcells.cell_volumes`: 1 inside the table, its part of the table
        with the cut cells merged into it on the rim, 0 off it)."""
        return self._vol[0].reshape(self.cell_shape)

    def mass(self, y: np.ndarray) -> float:
        """``sum (R + S) V_c dx dy`` over the cells on the table (``V_c`` the
        :attr:`cell_volume`)."""
        f = self.fields(y)
        on = (self._on == 1).reshape(self.cell_shape)
        weighted = (f["R"] + f["S"]) * self.cell_volume
        return float(np.sum(weighted[..., on], axis=-1) * self.grid.area)

    # --------------------------------------------------------------- rhs
    def kernel_call(self):
        """``f(t, y, ydot)`` as one call of the compiled surface kernel (its arrays bound)."""
        kernel = K.surface_rhs
        args = (self._fw, self._iw, self._Re, self._Se, self._S_ref, self._on, self._vol,
                self._sR, self._sS, self._px, self._py, self._rules, self._runs, self._edge,
                self._work, self._plan)

        def rhs(t, y, ydot):
            kernel(y, ydot, *args)

        return rhs

    # ---------------------------------------------------------- jacobian
    @property
    def assembler(self) -> SurfaceJacobianAssembler:
        """The sparse Jacobian's assembler (its pattern and index maps), built when first
        asked for."""
        if self._assembler is None:
            count = K.out_faces(self._on, self._iw, self.dx, self.dy, np.zeros((0, 4)))
            faces = np.zeros((count, 4))
            K.out_faces(self._on, self._iw, self.dx, self.dy, faces)
            self._out_faces = faces
            k, b, m = np.meshgrid(np.arange(count), np.arange(2), np.arange(4),
                                  indexing="ij")            # entry 8 k + 4 b + m
            axis = faces[k, 0].astype(np.int64)
            line = faces[k, 1].astype(np.int64)
            base = np.where(axis == 0, line * self.nx, line)
            pos = faces[k, 2].astype(np.int64) - 2 + m
            rows = np.full(k.shape, self.layout.extra_index("Q_out"))
            entries = tuple(a.ravel() for a in (rows, axis, base, pos, b))
            static = (1, 2) if self.slope == "eno2" else (1,)
            rolling = (1, 2) if self.advection == "muscl" else static
            self._assembler = SurfaceJacobianAssembler(
                self.nx, self.ny, len(FIELDS), self.ghosts, _blocks(rolling, static),
                self.size, line_entries=entries)
            self._T = self._assembler.table()
        return self._assembler

    def jacobian(self, t: float, y: np.ndarray, JJ: np.ndarray) -> None:
        """Write the analytic Jacobian into ``JJ`` (CSC data of :meth:`pattern`)."""
        asm = self.assembler
        y = read_only(np.asarray(y, float))
        K.surface_jacobian(y, asm.flat_values, len(asm.blocks),
                           self._fw, self._iw,
                           self._Re, self._Se, self._S_ref, self._on, self._vol, self._T,
                           self._px, self._py, self._rules, self._runs, self._edge,
                           self._work, self._plan)
        K.outflow_jacobian(y, asm.flat_values, asm.nblock_values,
                           self._out_faces, self._fw, self._iw, self._Re, self._Se,
                           self._S_ref, self._on, self._px, self._py, self._rules,
                           self._runs, self._edge, self._work)
        asm.assemble(out=JJ)

    def preconditioner_system(self) -> "SurfaceSystem":
        """The same system with first-order upwind faces, whose Jacobian preconditions
        GMRES (this package's choice): its rolling rows read one cell each way instead
        of two, so the sparse LU of ``I - gamma J`` fills in less and costs about half
        (measured on the Hadeler-Kuttler pile, 64^2 cells: 5.5 s against 10.9 s for the
        whole run, 242 against 236 steps); the Newton residuals stay those of the
        system itself.  It shares this system's static reference."""
        if self.advection == "upwind1":
            return self
        twin = SurfaceSystem(**{**self._init, "advection": "upwind1", "source_R": None,
                                "source_S": None})
        twin._S_ref = self._S_ref
        return twin

    def line_relaxation(self) -> LineRelaxation:
        """The line relaxation of ``I - gamma J`` on this system's Jacobian pattern
        (:class:`bcre_mol.discretisation.lines.LineRelaxation`): the preconditioner of GMRES that
        ``solver.preconditioner = "lines"`` selects."""
        asm = self.assembler
        wide = self.advection == "muscl" or self.slope == "eno2"
        return LineRelaxation(asm.indptr, asm.indices, nx=self.nx, ny=self.ny,
                              nfields=len(FIELDS), reach=2 if wide else 1, size=self.size)

    # ------------------------------------------------------- diagnostics
    def diagnose(self, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, E: np.ndarray) -> None:
        """``v_x``, ``v_y`` and the exchange ``E`` at the cell centres of one state (flat
        over the cells)."""
        K.surface_diagnostics(read_only(y), vx, vy, E, self._fw, self._iw, self._Re, self._Se,
                              self._S_ref, self._on, self._px, self._py, self._rules,
                              self._runs, self._edge, self._work)

    def oscillation_rate(self, t: float, y: np.ndarray) -> float:
        """``max(|v_x| / dx + |v_y| / dy)``: the fastest advected grid mode (the BDF order
        cap of :class:`bcre_mol.integrators.cvode.OrderControl`)."""
        if self.velocity_law.name == "constant":
            return abs(self.p.v) / self.dx + abs(self.p.v_y) / self.dy
        d = self.diagnostics(y)
        vx, vy = d["v_x"].ravel(), d["v_y"].ravel()
        return float(np.max(np.abs(vx) / self.dx + np.abs(vy) / self.dy, initial=0.0))
