"""The semi-discrete BCRE system ``dy/dt = f(t, y)`` and its analytic Jacobian.

State, ordered cell by cell so that the Jacobian is banded (``docs/model.md``)::

    y = [R_0, S_0, R_1, S_1, ..., R_{n-1}, S_{n-1}, Q_in, Q_out, Q_src]

``Q_in``, ``Q_out``, ``Q_src`` are the cumulative masses that entered through the
left face, left through the right face, and came from the sources; integrating
them as ODE states gives the mass balance to solver accuracy.

Finite volumes (cell averages ``R_i``, ``S_i``), for cell ``i``::

    dR_i/dt = -(F_{i+1/2} - F_{i-1/2}) / dx - phi E_i + s^R_i
    dS_i/dt = E_i + s^S_i
    F_{i+1/2} = v_{i+1/2} R*_{i+1/2} - D (R_{i+1} - R_i) / dx

``R*`` is the upwind state (``upwind1`` or limited ``muscl``) by the sign of the face
velocity ``v_{i+1/2}``, given by the velocity law at face values (``R`` the face
mean, ``dR/dx`` and ``dS/dx`` face differences, ``d2S/dx2`` the mean of the two
neighbouring cells).  ``E_i`` is the exchange law at the cell, with ``dS/dx``
upwinded or central (``numerics.slope``).  ``phi = 1`` for the conservative
rolling equation (MC), ``1 / rho_s`` for the original BCRE one (B1), where also
``D`` may be non-zero.  Boundary faces: ``wall`` has ``F = 0``, ``inflow``
``F = inflow_flux``; ``outflow`` and ``periodic`` use the stencil with ghost cells.

Every local quantity comes with its partial derivatives with respect to the
neighbouring cells (:mod:`discretisation.stencils`), every law with its partials
with respect to the local quantities (:mod:`bcre_mol.exchange`,
:mod:`bcre_mol.velocity`); the chain rule gives the Jacobian diagonals, which
:class:`discretisation.JacobianAssembler` folds through the ghost cells into CSC
order.  The derivative of ``max``, ``abs``, the upwind switch and the limiters is
taken on the branch that is active (exact away from the kinks).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from discretisation import GhostCells, JacobianAssembler, UniformGrid, face_states, stencils
from discretisation.sparsity import Block, cell_blocks

from .exchange import EXCHANGE_LAWS
from .parameters import Parameters
from .rolling import rolling_law
from .velocity import VELOCITY_LAWS

RFIELD, SFIELD = 0, 1
GHOSTS = 2
EXTRA = 3  # Q_in, Q_out, Q_src


def _axpy(acc: dict, s, lin: dict) -> dict:
    """``acc += s * lin`` for linear forms ``{(field, offset): coefficient}``."""
    for key, c in lin.items():
        acc[key] = acc[key] + s * c if key in acc else s * c
    return acc


def _lin(field: int, d: dict) -> dict:
    return {(field, k): c for k, c in d.items()}


def _chain(dlaw: dict, qlin: dict) -> dict:
    out: dict = {}
    for name, d in dlaw.items():
        _axpy(out, d, qlin[name])
    return out


@dataclass(frozen=True)
class Boundaries:
    """Flux boundaries of the rolling phase (the ghost kinds are in the GhostCells)."""

    left: str              # wall | inflow | periodic
    right: str             # outflow | wall | periodic
    inflow_flux: float = 0.0


class SemiDiscreteSystem:
    """``dy/dt`` and its Jacobian for one BCRE variant on one grid (see module doc)."""

    def __init__(self, *, grid: UniformGrid, params: Parameters, rolling: str, exchange: str,
                 velocity: str, advection: str, limiter: str, slope: str,
                 ghost_R: GhostCells, ghost_S: GhostCells, boundaries: Boundaries,
                 source_R: Callable[[float], np.ndarray] | None = None,
                 source_S: Callable[[float], np.ndarray] | None = None) -> None:
        self._init_kwargs = {k: v for k, v in locals().items() if k not in ("self", "n")}
        self.grid, self.p = grid, params
        self.n = n = grid.cells
        self.dx = grid.dx
        self.rolling = rolling_law(rolling, params)
        self.exchange_law = EXCHANGE_LAWS[exchange]
        self.velocity_law = VELOCITY_LAWS[velocity]
        self.advection, self.limiter, self.slope = advection, limiter, slope
        self.ghost_R, self.ghost_S = ghost_R, ghost_S
        self.bc = boundaries
        self.source_R, self.source_S = source_R, source_S
        self.size = 2 * n + EXTRA
        self._Re = np.empty(n + 2 * GHOSTS)
        self._Se = np.empty(n + 2 * GHOSTS)
        self._assembler: JacobianAssembler | None = None
        # a velocity law that reads no local quantity (``constant``) gives the same face
        # velocities at every call: evaluate it once (read-only, shared by rhs and jac)
        self._v_face = None
        if not self.velocity_law.needs:
            v = np.array(self.velocity_law(params, like=np.empty(n + 1)), dtype=float)
            v.flags.writeable = False
            self._v_face = v
            self._v_face_sign = 1 if np.all(v >= 0.0) else (-1 if np.all(v < 0.0) else 0)

    # ------------------------------------------------------------------ fields
    def split(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Views ``(R, S)`` of an interleaved state."""
        n = self.n
        return y[0:2 * n:2], y[1:2 * n:2]

    def pack(self, R: np.ndarray, S: np.ndarray, Q=(0.0, 0.0, 0.0)) -> np.ndarray:
        y = np.empty(self.size)
        y[0:2 * self.n:2], y[1:2 * self.n:2] = R, S
        y[2 * self.n:] = Q
        return y

    def _extend(self, y):
        R, S = self.split(y)
        return self.ghost_R.extend(R, out=self._Re), self.ghost_S.extend(S, out=self._Se)

    # ------------------------------------------------------- local quantities
    def _face_locals(self, Re, Se, jac):
        """Arguments of the velocity law at faces (and their linear forms)."""
        g, dx, needs = GHOSTS, self.dx, self.velocity_law.needs
        q, lin = {"like": np.empty(Re.shape[0] - 2 * g + 1)}, {}
        if not jac:
            return self._face_values(Re, Se, q)
        if "R" in needs:
            q["R"], d = stencils.face_mean(Re, g, jac=True); lin["R"] = _lin(RFIELD, d)
        if "dRdx" in needs:
            q["dRdx"], d = stencils.face_difference(Re, g, dx, jac=True)
            lin["dRdx"] = _lin(RFIELD, d)
        if "dhdx" in needs:
            dS, d = stencils.face_difference(Se, g, dx, jac=True)
            q["dhdx"] = dS / self.p.rho_s
            lin["dhdx"] = _lin(SFIELD, {k: c / self.p.rho_s for k, c in d.items()})
        if "absdS" in needs:
            dS, d = stencils.face_difference(Se, g, dx, jac=True)
            q["absdS"] = np.abs(dS)
            lin["absdS"] = _lin(SFIELD, {k: np.sign(dS) * c for k, c in d.items()})
        if "d2S" in needs:
            q["d2S"], d = stencils.face_second(Se, g, dx, jac=True); lin["d2S"] = _lin(SFIELD, d)
        return (q, lin) if jac else q

    def _face_values(self, Re, Se, q):
        """:meth:`_face_locals` without the linear forms (same values)."""
        g, dx, needs = GHOSTS, self.dx, self.velocity_law.needs
        if "R" in needs:
            q["R"] = stencils.face_mean(Re, g)
        if "dRdx" in needs:
            q["dRdx"] = stencils.face_difference(Re, g, dx)
        if "dhdx" in needs:
            q["dhdx"] = stencils.face_difference(Se, g, dx) / self.p.rho_s
        if "absdS" in needs:
            q["absdS"] = np.abs(stencils.face_difference(Se, g, dx))
        if "d2S" in needs:
            q["d2S"] = stencils.face_second(Se, g, dx)
        return q

    def _cell_values(self, Re, Se, names, q):
        """:meth:`_cell_locals` without the linear forms (same values)."""
        g, dx = GHOSTS, self.dx
        if "R" in names:
            q["R"] = stencils.cell_view(Re, g, 0)
        if "dRdx" in names:
            q["dRdx"] = stencils.central(Re, g, dx)
        if "dSdx" in names or "dhdx" in names:
            diff = stencils.forward if self.slope == "upwind" else stencils.central
            dS = diff(Se, g, dx)
            q["dSdx"] = dS
            q["dhdx"] = dS / self.p.rho_s
        if "absdS" in names:
            fn = stencils.godunov_abs if self.slope == "upwind" else stencils.central_abs
            q["absdS"] = fn(Se, g, dx)
        if "d2S" in names:
            q["d2S"] = stencils.second(Se, g, dx)
        return q

    def _cell_locals(self, Re, Se, names, jac):
        """Arguments of the exchange / velocity laws at cell centres."""
        g, dx = GHOSTS, self.dx
        q, lin = {"like": np.empty(Re.shape[0] - 2 * g)}, {}
        if not jac:
            return self._cell_values(Re, Se, names, q)
        if "R" in names:
            q["R"] = stencils.cell_view(Re, g, 0); lin["R"] = {(RFIELD, 0): 1.0}
        if "dRdx" in names:
            q["dRdx"], d = stencils.central(Re, g, dx, jac=True); lin["dRdx"] = _lin(RFIELD, d)
        if "dSdx" in names or "dhdx" in names:
            diff = stencils.forward if self.slope == "upwind" else stencils.central
            dS, d = diff(Se, g, dx, jac=True)
            q["dSdx"], lin["dSdx"] = dS, _lin(SFIELD, d)
            q["dhdx"] = dS / self.p.rho_s
            lin["dhdx"] = _lin(SFIELD, {k: c / self.p.rho_s for k, c in d.items()})
        if "absdS" in names:
            fn = stencils.godunov_abs if self.slope == "upwind" else stencils.central_abs
            q["absdS"], d = fn(Se, g, dx, jac=True); lin["absdS"] = _lin(SFIELD, d)
        if "d2S" in names:
            q["d2S"], d = stencils.second(Se, g, dx, jac=True); lin["d2S"] = _lin(SFIELD, d)
        return (q, lin) if jac else q

    def _cell_velocity(self, Re, Se, jac=False):
        law = self.velocity_law
        if not jac:
            return law(self.p, **self._cell_locals(Re, Se, law.needs, False))
        q, qlin = self._cell_locals(Re, Se, law.needs, True)
        v, dv = law(self.p, **q, jac=True)
        return v, _chain(dv, qlin)

    def _exchange(self, Re, Se, jac=False):
        law = self.exchange_law
        names = tuple(k for k in law.needs if k != "v")
        if not jac:
            q = self._cell_locals(Re, Se, names, False)
            if "v" in law.needs:
                q["v"] = self._cell_velocity(Re, Se)
            return law(self.p, **q)
        q, qlin = self._cell_locals(Re, Se, names, True)
        if "v" in law.needs:
            q["v"], qlin["v"] = self._cell_velocity(Re, Se, jac=True)
        E, dE = law(self.p, **q, jac=True)
        return E, _chain(dE, qlin)

    def _flux(self, Re, Se, jac=False):
        """Face fluxes ``F_f``, ``f = 0 .. n`` (and their linear forms)."""
        g, p = GHOSTS, self.p
        if not jac:
            return self._flux_value(Re, Se)
        q, qlin = self._face_locals(Re, Se, True)
        v, dv = self.velocity_law(p, **q, jac=True)
        uL, uR, dL, dR = face_states(Re, g, self.advection, self.limiter, jac=True)
        pos = v >= 0.0
        Rstar = np.where(pos, uL, uR)
        F = v * Rstar
        D = self.rolling.diffusion
        if D:
            F -= D * stencils.face_difference(Re, g, self.dx)
        self._flux_boundaries(F)
        Flin = _axpy({}, Rstar, _chain(dv, qlin))
        for m in sorted(set(dL) | set(dR)):
            _axpy(Flin, v, {(RFIELD, m): np.where(pos, dL.get(m, 0.0), dR.get(m, 0.0))})
        if D:
            _axpy(Flin, -D, _lin(RFIELD, {0: -1.0 / self.dx, 1: 1.0 / self.dx}))
        for key, c in Flin.items():
            c = np.array(np.broadcast_to(c, F.shape), dtype=float)
            if self.bc.left in ("wall", "inflow"):
                c[0] = 0.0
            if self.bc.right == "wall":
                c[-1] = 0.0
            Flin[key] = c
        return F, Flin

    def _flux_boundaries(self, F):
        if self.bc.left == "wall":
            F[0] = 0.0
        elif self.bc.left == "inflow":
            F[0] = self.bc.inflow_flux
        if self.bc.right == "wall":
            F[-1] = 0.0

    def _flux_value(self, Re, Se, first=True, last=True, f0=0):
        """Face fluxes only (the right-hand side): the same arithmetic as the Jacobian
        path, with fewer temporaries.  ``Re``, ``Se`` may be a chunk of the extended
        arrays (faces ``f0 ..``); ``first`` / ``last``: it holds the boundary face."""
        g = GHOSTS
        uL, uR = face_states(Re, g, self.advection, self.limiter)
        v = self._v_face
        if v is not None:
            v = v[f0:f0 + uL.shape[0]]
        if v is None:
            v = self.velocity_law(self.p, **self._face_locals(Re, Se, False))
            F = np.where(v >= 0.0, uL, uR)
        elif self._v_face_sign > 0:
            F = np.array(uL, dtype=float, copy=True) if uL.base is not None else uL
        elif self._v_face_sign < 0:
            F = np.array(uR, dtype=float, copy=True) if uR.base is not None else uR
        else:
            F = np.where(v >= 0.0, uL, uR)
        F *= v
        D = self.rolling.diffusion
        if D:
            F -= D * stencils.face_difference(Re, g, self.dx)
        if first and last:
            self._flux_boundaries(F)
        else:
            if first:
                if self.bc.left == "wall":
                    F[0] = 0.0
                elif self.bc.left == "inflow":
                    F[0] = self.bc.inflow_flux
            if last and self.bc.right == "wall":
                F[-1] = 0.0
        return F

    def _sources(self, t):
        sR = self.source_R(t) if self.source_R is not None else None
        sS = self.source_S(t) if self.source_S is not None else None
        return sR, sS

    # ----------------------------------------------------------------- rhs
    #: cells per block of the right-hand side: every temporary of a block fits in the
    #: L2 cache, and the peak memory of a call no longer grows with the grid
    CHUNK = 32768

    def rhs(self, t: float, y: np.ndarray, ydot: np.ndarray) -> None:
        """Write ``f(t, y)`` into ``ydot`` (in place, no allocation of state size).

        Large grids are evaluated in blocks of :attr:`CHUNK` cells (each block reads
        its stencil neighbours from the extended arrays): the laws are local, so the
        values are exactly those of one pass over the whole grid."""
        n, dx, g = self.n, self.dx, GHOSTS
        Re, Se = self._extend(y)
        phi = self.rolling.exchange_factor
        F_first = F_last = 0.0
        chunk = self.CHUNK if n > self.CHUNK else n
        for i0 in range(0, n, chunk):
            i1 = min(i0 + chunk, n)
            first, last = i0 == 0, i1 == n
            Rc, Sc = Re[i0:i1 + 2 * g], Se[i0:i1 + 2 * g]
            F = self._flux_value(Rc, Sc, first, last, i0)
            E = self._exchange(Rc, Sc)
            dR = ydot[2 * i0:2 * i1:2]
            np.subtract(F[:-1], F[1:], out=dR)
            dR /= dx
            if phi == 1.0:
                dR -= E
            else:
                dR -= phi * E
            ydot[2 * i0 + 1:2 * i1:2] = E
            if first:
                F_first = F[0]
            if last:
                F_last = F[-1]
        F = (F_first, F_last)
        sR, sS = self._sources(t)
        total = 0.0
        if sR is not None:
            ydot[0:2 * n:2] += sR
            total += sR.sum() * dx
        if sS is not None:
            ydot[1:2 * n:2] += sS
            total += sS.sum() * dx
        ydot[2 * n] = F[0] if self.bc.left == "inflow" else 0.0
        ydot[2 * n + 1] = F[-1] if self.bc.right == "outflow" else 0.0
        ydot[2 * n + 2] = total

    def __call__(self, t, y):
        out = np.empty_like(np.asarray(y, float))
        self.rhs(t, np.asarray(y, float), out)
        return out

    # ------------------------------------------------------------ jacobian
    def _jacobian_forms(self, y):
        """Linear forms of the cell equations: ``{(a, b, k): array(n)}`` and of ``Q_out``."""
        dx = self.dx
        Re, Se = self._extend(y)
        _, Flin = self._flux(Re, Se, jac=True)
        _, Elin = self._exchange(Re, Se, jac=True)
        rowR: dict = {}
        for (b, m), c in Flin.items():
            _axpy(rowR, -1.0 / dx, {(b, m): c[1:]})
            _axpy(rowR, 1.0 / dx, {(b, m - 1): c[:-1]})
        _axpy(rowR, -self.rolling.exchange_factor, Elin)
        forms = {}
        for (b, k), c in rowR.items():
            forms[(RFIELD, b, k)] = c
        for (b, k), c in Elin.items():
            forms[(SFIELD, b, k)] = c
        qout = {key: c[-1] for key, c in Flin.items()} if self.bc.right == "outflow" else {}
        return forms, qout

    @property
    def assembler(self) -> JacobianAssembler:
        """The fixed sparsity pattern, built once from the structure of the linear forms."""
        if self._assembler is None:
            probe = self.pack(np.linspace(0.3, 0.7, self.n), np.linspace(1.0, 0.2, self.n))
            forms, qout = self._jacobian_forms(probe)
            offsets: dict = {}
            for (a, b, k) in forms:
                offsets.setdefault((a, b), []).append(k)
            keys, blocks = cell_blocks(self.n, 2, offsets)
            self._keys = keys
            self._qout_keys = sorted(qout)
            row = 2 * self.n + 1
            blocks += [Block(rows=np.array([row]), field=b, j=np.array([self.n - 1 + m]))
                       for (b, m) in self._qout_keys]
            self._assembler = JacobianAssembler(self.n, 2, [self.ghost_R, self.ghost_S],
                                                blocks, size=self.size)
        return self._assembler

    def bandwidths(self) -> tuple[int, int]:
        """``(lower, upper)`` half-bandwidths of :meth:`pattern`, without building the
        pattern at full size (at 10^6 cells that costs ~0.5 GB and seconds, and the band
        solver never needs it).  The band of a non-periodic pattern does not depend on the
        number of cells (the stencil offsets, the ghost folding near the ends and the
        ``Q_out`` row are the same on every grid), so it is read off a 16-cell copy of
        this system; a periodic pattern (no useful band) or a built one is used as is."""
        small_n = 16
        if (self._assembler is not None or self.n <= 4 * small_n
                or self.ghost_R.left == "periodic" or self.ghost_S.left == "periodic"):
            a = self.assembler
            return a.lower, a.upper
        from dataclasses import replace

        kw = dict(self._init_kwargs)
        g = self.grid
        kw.update(grid=UniformGrid(g.x_min, g.x_max, small_n),
                  ghost_R=replace(self.ghost_R, n=small_n),
                  ghost_S=replace(self.ghost_S, n=small_n), source_R=None, source_S=None)
        a = SemiDiscreteSystem(**kw).assembler
        return a.lower, a.upper

    def jacobian(self, t: float, y: np.ndarray, JJ: np.ndarray) -> None:
        """Write the analytic Jacobian ``df/dy`` into ``JJ`` (CSC data of :meth:`pattern`)."""
        asm = self.assembler
        forms, qout = self._jacobian_forms(y)
        for view, key in zip(asm.values, self._keys):
            view[:] = forms[key]
        for view, key in zip(asm.values[len(self._keys):], self._qout_keys):
            view[:] = qout[key]
        asm.assemble(out=JJ)

    def jacobian_matrix(self, t: float, y: np.ndarray):
        """The analytic Jacobian as a scipy CSC matrix (tests, preconditioners)."""
        data = np.empty(self.assembler.nnz)
        self.jacobian(t, y, data)
        a = self.assembler
        return sp.csc_matrix((data, a.indices, a.indptr), shape=(self.size, self.size))

    def pattern(self):
        return self.assembler.pattern()

    # --------------------------------------------------------- diagnostics
    def diagnostics(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity at cell centres and exchange ``E = dS/dt`` (without sources)."""
        Re, Se = self._extend(y)
        return self._cell_velocity(Re, Se).copy(), self._exchange(Re, Se).copy()
