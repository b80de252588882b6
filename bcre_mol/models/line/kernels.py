"""The compiled cell loops of the semi-discrete system: right-hand side, Jacobian and
diagnostics, one pass over the faces and cells each.

They apply the laws of :mod:`bcre_mol.laws.exchange` and :mod:`bcre_mol.laws.velocity` (through
their dispatch functions) to the stencils and reconstructions of :mod:`bcre_mol.discretisation`;
no law and no stencil is written here.  Finite volumes, for cell ``i``::

    dR_i/dt = (F_i - F_{i+1}) / dx - phi E_i + s^R_i           (eq. MC; eq. B1: phi = 1/rho_s)
    dS_i/dt = E_i + s^S_i                                       (the exchange law)
    F_f     = v_f R*_f - D (R_f - R_{f-1}) / dx                 (face f between cells f-1, f)

with ``R*_f`` the face state upwinded by the sign of the face velocity ``v_f``, and ``v_f``
the velocity law at face values (``R`` the face mean, ``dR/dx``, ``dS/dx`` face
differences, ``d2S/dx2`` the mean of the neighbours' second differences).  ``E_i`` is
the exchange law at the cell, with ``dS/dx`` and ``|dS/dx|`` upwinded (forward difference,
Godunov), central, or upwinded to second order (``eno2``: the ENO2 forward difference and
Godunov form of Osher and Shu 1991, reading two cells each way) by ``slope``,
``d2S/dx2`` central, and, for the thermodynamic law, the cell velocity.  Boundary faces: ``wall`` ``F = 0``, ``inflow`` ``F = inflow_flux``;
``outflow`` and ``periodic`` use the stencil on the ghost cells.

Arguments are packed into one float and one int work array (see
:class:`bcre_mol.models.line.system.SemiDiscreteSystem`): a call from Python costs well under a
microsecond of dispatch whatever the number of settings.
"""
from __future__ import annotations

import functools
from typing import NamedTuple

from bcre_mol.discretisation.boundaries import INFLOW, INFLOW_UP, NO_FLUX, OUTFLOW, edge_face
from bcre_mol.discretisation.ghost import GHOST_SLOTS, I_N, fill_packed_ghosts
from bcre_mol.discretisation.jit import jit
from bcre_mol.discretisation.reconstruction import cell_slope, face_states
from bcre_mol.discretisation.stencils import (SLOPES, central, face_difference, face_mean,
                                              face_second, second, slope_abs,
                                              slope_difference)
from bcre_mol.discretisation.workspace import Slots

from bcre_mol.laws.exchange import exchange_rate
from bcre_mol.laws.parameters import Parameters
from bcre_mol.laws.velocity import DESCENT, velocity

G = 2                      # ghost cells per side (MUSCL and face_second read two)
#: fields per cell in the state, ``y[NF * i + k]`` field ``k`` of cell ``i`` (the order of
#: :data:`bcre_mol.models.line.system.FIELDS`), then the scalar states ``Q_out, Q_in, Q_src``
NF = 2


class Variant(NamedTuple):
    """The discrete choices of a run, which select the code of its kernels: law numbers,
    reconstruction, limiter, slope stencil, boundary kinds, sources."""

    exchange: int
    velocity: int
    scheme: int
    limiter: int
    slope: int
    left: int
    right: int
    thermodynamic: bool     # the exchange reads the cell velocity
    source_R: bool
    source_S: bool


# --- layout of the work arrays ----------------------------------------------------------
#: the int work array ``iw``: the ghost header (cells, where the ghost rules are), the
#: offsets (in ``fw``) of the scratch arrays and the sources, the Jacobian's block slots,
#: blocks used and ``Q_out`` slots (offsets in ``iw``), the :class:`Variant`'s fields (for
#: the generic kernels) and the offset (in ``fw``) of the static reference ``S_ref``
IW = GHOST_SLOTS.then((
    ("o_Re", 1), ("o_Se", 1), ("o_sR", 1), ("o_sS", 1),
    ("o_slot", 1), ("nused", 1), ("o_qslot", 1),
    *((name, 1) for name in Variant._fields),
    ("o_Sref", 1),
))
I_O_RE, I_O_SE, I_O_SR, I_O_SS = IW["o_Re"], IW["o_Se"], IW["o_sR"], IW["o_sS"]
I_O_SLOT, I_NUSED, I_O_QSLOT = IW["o_slot"], IW["nused"], IW["o_qslot"]
I_EXCHANGE, I_VELOCITY, I_SCHEME = IW["exchange"], IW["velocity"], IW["scheme"]
I_LIMITER, I_SLOPE, I_LEFT, I_RIGHT = IW["limiter"], IW["slope"], IW["left"], IW["right"]
I_THERMODYNAMIC = IW["thermodynamic"]
I_SOURCE_R, I_SOURCE_S = IW["source_R"], IW["source_S"]
I_O_SREF = IW["o_Sref"]
I_HEADER = IW.size
#: the float work array ``fw``: the :class:`Parameters`, the cell width, the smooth
#: limiters' threshold, the exchange factor ``phi``, the diffusion ``D``, the inflow flux
#: and the positivity cap's floor; the scratch arrays, the sources and ``S_ref`` follow
NP = len(Parameters._fields)
FW = Slots(start=0, slots=(("params", NP), ("dx", 1), ("eps", 1), ("phi", 1), ("D", 1),
                           ("inflow", 1), ("floor", 1)))
F_PARAMS = FW["params"]
F_DX, F_EPS, F_PHI, F_D = FW["dx"], FW["eps"], FW["phi"], FW["D"]
F_INFLOW, F_FLOOR = FW["inflow"], FW["floor"]
F_HEADER = FW.size

#: ``numerics.slope`` as the kernels read it: its index in
#: :data:`bcre_mol.discretisation.stencils.SLOPES`
SLOPE_CODES = {name: k for k, name in enumerate(SLOPES)}
SLOPE_UPWIND, SLOPE_CENTRAL = SLOPE_CODES["upwind"], SLOPE_CODES["central"]

# Jacobian blocks of one cell: (row field a, column field b, offset k); both rows read
# offsets -2..2 (row S: with the ENO2 slope; their index here is the block number of the
# kernel)
CELL_BLOCKS = tuple((a, b, k) for a in (0, 1) for b in (0, 1) for k in range(-2, 3))


@jit(inline="always")
def params(fw):
    """The :class:`Parameters` stored in the slot ``params`` of ``fw`` (:data:`FW`)."""
    o = F_PARAMS
    return Parameters(fw[o], fw[o + 1], fw[o + 2], fw[o + 3], fw[o + 4], fw[o + 5],
                      fw[o + 6], fw[o + 7], fw[o + 8], fw[o + 9], fw[o + 10], fw[o + 11],
                      fw[o + 12], fw[o + 13], fw[o + 14], fw[o + 15])


# every field of the Parameters read, in order, from its slot: a new parameter must be
# read here too (its default would be taken silently)
FW.check_reader("params", params)


@jit(inline="always")
def _extend_fields(y, fw, iw):
    """The extended arrays of ``R`` and ``S = S_ref + s`` (the state holds the change ``s``
    of the static phase, see :class:`bcre_mol.models.line.system.SemiDiscreteSystem`)."""
    n = iw[I_N]
    m = n + 2 * G
    Re = fw[iw[I_O_RE]:iw[I_O_RE] + m]
    Se = fw[iw[I_O_SE]:iw[I_O_SE] + m]
    S_ref = fw[iw[I_O_SREF]:iw[I_O_SREF] + n]
    for i in range(n):
        Re[G + i] = y[NF * i]
        Se[G + i] = S_ref[i] + y[NF * i + 1]
    fill_packed_ghosts(Re, G, 0, fw, iw)
    fill_packed_ghosts(Se, G, 1, fw, iw)
    return Re, Se


@jit(inline="always")
def face_flux(f, Re, Se, p, slope_l, slope_r, v_kind, scheme, left, right, n, dx, D,
              inflow):
    """Flux ``F_f`` at face ``f`` and its partials with respect to the rolling and static
    values of cells ``f-2 .. f+1`` (extended arrays ``Re``, ``Se``; ``slope_l``,
    ``slope_r`` the :func:`~bcre_mol.discretisation.reconstruction.cell_slope` of cells ``f-1``
    and ``f``)::

        (F, (dF/dR_{f-2}, ..., dF/dR_{f+1}), (dF/dS_{f-2}, ..., dF/dS_{f+1}))
    """
    z4 = (0.0, 0.0, 0.0, 0.0)
    edge = edge_face(f, n, left, right)
    if edge == NO_FLUX:
        return 0.0, z4, z4
    if edge == INFLOW_UP:
        return inflow, z4, z4
    e = f + G - 1                               # extended index of cell f - 1
    r0, r1, r2, r3 = Re[e - 1], Re[e], Re[e + 1], Re[e + 2]
    s0, s1, s2, s3 = Se[e - 1], Se[e], Se[e + 1], Se[e + 2]
    Rf, _, mR1, mR2, _ = face_mean(r0, r1, r2, r3, dx)
    dRdx, _, gR1, gR2, _ = face_difference(r0, r1, r2, r3, dx)
    dS, _, gS1, gS2, _ = face_difference(s0, s1, s2, s3, dx)
    d2S, c0, c1, c2, c3 = face_second(s0, s1, s2, s3, dx)
    sgn = 1.0 if dS > 0.0 else (-1.0 if dS < 0.0 else 0.0)
    v, dv = velocity(v_kind, p, Rf, dRdx, dS / p.rho_s, abs(dS), d2S)
    uL, uR, dL, dR = face_states(scheme, r1, r2, slope_l, slope_r)
    if v >= 0.0:
        Rs, q0, q1, q2, q3 = uL, dL[0], dL[1], dL[2], dL[3]
    else:
        Rs, q0, q1, q2, q3 = uR, dR[0], dR[1], dR[2], dR[3]
    F = v * Rs - D * dRdx
    # chain rule: v depends on R (face mean), dR/dx, dh/dx = dS/rho_s, |dS|, d2S
    vR1 = dv[0] * mR1 + dv[1] * gR1
    vR2 = dv[0] * mR2 + dv[1] * gR2
    vS = dv[2] / p.rho_s + dv[3] * sgn                 # per unit of dS/dx
    dR = (v * q0, Rs * vR1 + v * q1 - D * gR1, Rs * vR2 + v * q2 - D * gR2, v * q3)
    dSp = (Rs * dv[4] * c0, Rs * (vS * gS1 + dv[4] * c1), Rs * (vS * gS2 + dv[4] * c2),
           Rs * dv[4] * c3)
    return F, dR, dSp


@jit(inline="always")
def cell_exchange(i, Re, Se, p, e_kind, v_kind, slope, dx, with_velocity):
    """Exchange ``E_i`` at cell ``i``, its partials with respect to the rolling phase of
    cells ``i-1 .. i+1`` and the static phase of cells ``i-2 .. i+2`` (the ENO2 slope
    alone reads two cells each way) and, if asked or needed by the law, the cell
    velocity::

        (E, (dE/dR_{i-1}, dE/dR_i, dE/dR_{i+1}), (dE/dS_{i-2}, ..., dE/dS_{i+2}), v)

    ``dS/dx`` is the slope stencil's difference towards ``+x`` and ``|dS/dx|`` its
    absolute value (:func:`~bcre_mol.discretisation.stencils.slope_difference`,
    :func:`~bcre_mol.discretisation.stencils.slope_abs`: forward and Godunov, central,
    or the ENO2 forward difference and ENO2 Godunov form).
    """
    e = i + G
    rm, r0, rp = Re[e - 1], Re[e], Re[e + 1]
    smm, sm, s0, sp, spp = Se[e - 2], Se[e - 1], Se[e], Se[e + 1], Se[e + 2]
    dS, a0, a1, a2, a3, a4 = slope_difference(slope, True, smm, sm, s0, sp, spp, dx)
    aS, b0, b1, b2, b3, b4 = slope_abs(slope, smm, sm, s0, sp, spp, dx)
    d2S, c1, c2, c3 = second(sm, s0, sp, dx)
    v = 0.0
    vr = (0.0, 0.0, 0.0)
    vs = (0.0, 0.0, 0.0, 0.0, 0.0)
    if with_velocity:
        dR, g0, g1, g2 = central(rm, r0, rp, dx)
        v, dv = velocity(v_kind, p, r0, dR, dS / p.rho_s, aS, d2S)
        h = dv[2] / p.rho_s
        vr = (dv[1] * g0, dv[0] + dv[1] * g1, dv[1] * g2)
        vs = (h * a0 + dv[3] * b0, h * a1 + dv[3] * b1 + dv[4] * c1,
              h * a2 + dv[3] * b2 + dv[4] * c2, h * a3 + dv[3] * b3 + dv[4] * c3,
              h * a4 + dv[3] * b4)
    if v_kind == DESCENT:
        # the slope along the flow: grains roll down the steepest slope, so
        # v_hat dS/dx = -|dS/dx| (docs/model.md, "Surfaces"; the same rule on a surface)
        dS, a0, a1, a2, a3, a4 = -aS, -b0, -b1, -b2, -b3, -b4
    E, dE = exchange_rate(e_kind, p, r0, dS, aS, d2S, v)
    er = (dE[4] * vr[0], dE[0] + dE[4] * vr[1], dE[4] * vr[2])
    es = (dE[1] * a0 + dE[2] * b0 + dE[4] * vs[0],
          dE[1] * a1 + dE[2] * b1 + dE[3] * c1 + dE[4] * vs[1],
          dE[1] * a2 + dE[2] * b2 + dE[3] * c2 + dE[4] * vs[2],
          dE[1] * a3 + dE[2] * b3 + dE[3] * c3 + dE[4] * vs[3],
          dE[1] * a4 + dE[2] * b4 + dE[4] * vs[4])
    return E, er, es, v


@jit(inline="always")
def _rhs(t, y, ydot, fw, iw, EX, VEL, SCH, LIM, SLOPE, THERMO):
    """``ydot = f(t, y)`` (module doc) for the laws ``EX``, ``VEL``, the reconstruction
    ``SCH`` with limiter ``LIM``, the slope stencil ``SLOPE`` and ``THERMO`` (the exchange
    reads the cell velocity); ``y = [R_0, S_0, ..., Q_out, Q_in, Q_src]``, the last three
    the cumulative masses out, in and from sources.  Written once: :func:`rhs_kernel`
    calls it with those switches as constants, :func:`rhs_generic` with them read from
    ``iw``."""
    LEFT, RIGHT = iw[I_LEFT], iw[I_RIGHT]   # the boundaries and sources, read at run time
    HAS_SR, HAS_SS = iw[I_SOURCE_R] == 1, iw[I_SOURCE_S] == 1
    n = iw[I_N]
    p = params(fw)
    dx, eps, phi, D, inflow = fw[F_DX], fw[F_EPS], fw[F_PHI], fw[F_D], fw[F_INFLOW]
    floor = fw[F_FLOOR]
    Re, Se = _extend_fields(y, fw, iw)
    sR = fw[iw[I_O_SR]:iw[I_O_SR] + n]
    sS = fw[iw[I_O_SS]:iw[I_O_SS] + n]
    inv_dx = 1.0 / dx
    total = 0.0
    F_left = F_prev = 0.0
    slope_l = cell_slope(SCH, LIM, eps, floor, Re[G - 2], Re[G - 1], Re[G])  # cell -1
    for f in range(n + 1):                  # face f, then cell f - 1
        e = G + f
        slope_r = cell_slope(SCH, LIM, eps, floor, Re[e - 1], Re[e], Re[e + 1])
        F = face_flux(f, Re, Se, p, slope_l, slope_r, VEL, SCH, LEFT, RIGHT, n, dx, D,
                      inflow)[0]
        slope_l = slope_r
        if f == 0:
            F_left = F
        else:
            i = f - 1
            E = cell_exchange(i, Re, Se, p, EX, VEL, SLOPE, dx, THERMO)[0]
            dR = (F_prev - F) * inv_dx - phi * E
            dS = E
            if HAS_SR:
                dR += sR[i]
                total += sR[i]
            if HAS_SS:
                dS += sS[i]
                total += sS[i]
            ydot[NF * i] = dR
            ydot[NF * i + 1] = dS
        F_prev = F
    ydot[NF * n] = F_prev if RIGHT == OUTFLOW else 0.0       # Q_out
    ydot[NF * n + 1] = F_left if LEFT == INFLOW else 0.0      # Q_in
    ydot[NF * n + 2] = total * dx                                  # Q_src


@functools.lru_cache(maxsize=None)
def rhs_kernel(exchange: int, velocity: int, scheme: int, limiter: int, slope: int,
               thermodynamic: bool):
    """The right-hand side compiled for the laws and the stencils of a :class:`Variant`
    (:func:`law_key`); the boundaries and the sources are read from ``iw`` at run time.

    The laws, the reconstruction, its limiter and the slope stencil are constants of the
    closure: numba compiles (and caches on disk, keyed by them) only the code a run uses,
    with no branch on them in the cell loop.  Read at run time (:func:`rhs_generic`) they
    cost 25-50 % of a call, whichever of them is left to run time (measured on the default
    avalanche at 10^5 cells).  The boundary kinds touch the first and last faces only
    and the sources one addition per cell: a branch on them costs nothing measurable, so
    another boundary or source compiles nothing.  It takes ``(t, y, ydot, fw, iw)``, the
    work arrays of :class:`bcre_mol.models.line.system.SemiDiscreteSystem`."""
    EX, VEL, SCH, LIM, SLOPE, THERMO = exchange, velocity, scheme, limiter, slope, thermodynamic

    @jit(inline="never")
    def rhs(t, y, ydot, fw, iw):
        """``ydot = f(t, y)`` for one combination of laws and stencils (:func:`_rhs`)."""
        _rhs(t, y, ydot, fw, iw, EX, VEL, SCH, LIM, SLOPE, THERMO)

    return rhs


@jit(inline="never")
def rhs_generic(t, y, ydot, fw, iw):
    """The right-hand side of every :class:`Variant`, its laws and stencils read from
    ``iw`` at run time: one compilation for all of them, each call 1.3-1.5x the time of
    :func:`rhs_kernel`'s, bit for bit the same result (the same operations in the same
    order).  Chosen by ``BCRE_MOL_KERNELS=generic``
    (:func:`bcre_mol.discretisation.jit.specialised_kernels`)."""
    _rhs(t, y, ydot, fw, iw, iw[I_EXCHANGE], iw[I_VELOCITY], iw[I_SCHEME], iw[I_LIMITER],
         iw[I_SLOPE], iw[I_THERMODYNAMIC] == 1)


def law_key(variant: "Variant") -> tuple:
    """The fields of a :class:`Variant` that :func:`rhs_kernel` is compiled for."""
    return (variant.exchange, variant.velocity, variant.scheme, variant.limiter,
            variant.slope, variant.thermodynamic)



@jit(inline="never")
def jacobian_blocks(t, y, values, fw, iw):
    """The Jacobian's cell blocks ``d(dR_i/dt, dS_i/dt) / d(R_{i+k}, S_{i+k})`` (numbered
    as :data:`CELL_BLOCKS`) and ``dQ_out/dt`` by ``(R, S)`` at cells
    ``n-2 .. n+1``, written into ``values``: block ``j`` at ``values[slot[j] n :
    (slot[j] + 1) n]`` when ``slot[j] >= 0``, then the ``Q_out`` partials at ``qslot``.
    Ghost columns are folded onto interior cells by
    :class:`discretisation.JacobianAssembler`.

    Generic over the variant (its fields are read from ``iw``): compiled once for all
    variants, since it runs once per Newton setup, not once per step."""
    n = iw[I_N]
    EX, VEL, SCH, LIM = iw[I_EXCHANGE], iw[I_VELOCITY], iw[I_SCHEME], iw[I_LIMITER]
    SLOPE, LEFT, RIGHT = iw[I_SLOPE], iw[I_LEFT], iw[I_RIGHT]
    THERMO = iw[I_THERMODYNAMIC] == 1
    p = params(fw)
    dx, eps, phi, D, inflow = fw[F_DX], fw[F_EPS], fw[F_PHI], fw[F_D], fw[F_INFLOW]
    floor = fw[F_FLOOR]
    inv_dx = 1.0 / dx
    Re, Se = _extend_fields(y, fw, iw)
    slot = iw[iw[I_O_SLOT]:iw[I_O_SLOT] + len(CELL_BLOCKS)]
    qslot = iw[iw[I_O_QSLOT]:iw[I_O_QSLOT] + 8]
    z4 = (0.0, 0.0, 0.0, 0.0)
    aR, aS = z4, z4                         # face i: partials by cells i-2 .. i+1
    slope_l = cell_slope(SCH, LIM, eps, floor, Re[G - 2], Re[G - 1], Re[G])      # cell -1
    for f in range(n + 1):                  # face f, then the rows of cell f - 1
        e = G + f
        slope_r = cell_slope(SCH, LIM, eps, floor, Re[e - 1], Re[e], Re[e + 1])  # cell f
        _, bR, bS = face_flux(f, Re, Se, p, slope_l, slope_r, VEL, SCH, LEFT, RIGHT, n,
                              dx, D, inflow)
        slope_l = slope_r
        if f > 0:
            i = f - 1                       # face i+1 = f: partials by cells i-1 .. i+2
            _, er, es, _ = cell_exchange(i, Re, Se, p, EX, VEL, SLOPE, dx, THERMO)
            er5 = (0.0, er[0], er[1], er[2], 0.0)   # by R: one cell each way
            for b in range(2):
                fa = aR if b == 0 else aS
                fb = bR if b == 0 else bS
                ee = er5 if b == 0 else es
                for k in range(-2, 3):
                    val = 0.0
                    if k <= 1:
                        val += fa[k + 2] * inv_dx
                    if k >= -1:
                        val -= fb[k + 1] * inv_dx
                    ek = ee[k + 2]
                    val -= phi * ek
                    j = slot[b * 5 + k + 2]
                    if j >= 0:
                        values[j * n + i] = val
                    j = slot[10 + b * 5 + k + 2]
                    if j >= 0:
                        values[j * n + i] = ek
        aR, aS = bR, bS
    base = iw[I_NUSED] * n
    for b in range(2):
        fa = aR if b == 0 else aS                  # face n
        for m in range(4):
            j = qslot[b * 4 + m]
            if j >= 0:
                values[base + j] = fa[m] if RIGHT == OUTFLOW else 0.0

@jit(inline="never")
def diagnostics(y, v, E, fw, iw):
    """Velocity at cell centres and exchange ``E = dS/dt`` (without sources); generic over
    the variant like :func:`jacobian_blocks` (it runs once per output time)."""
    n = iw[I_N]
    EX, VEL, SLOPE = iw[I_EXCHANGE], iw[I_VELOCITY], iw[I_SLOPE]
    p = params(fw)
    Re, Se = _extend_fields(y, fw, iw)
    dx = fw[F_DX]
    for i in range(n):
        E[i], _, _, v[i] = cell_exchange(i, Re, Se, p, EX, VEL, SLOPE, dx, True)



__all__ = ["rhs_kernel", "rhs_generic", "law_key", "jacobian_blocks", "diagnostics", "Variant", "face_flux", "cell_exchange", "params", "CELL_BLOCKS", "G", "SLOPE_CODES"]
