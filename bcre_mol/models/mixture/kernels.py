"""The compiled cell loops of the two-species system: right-hand side, Jacobian blocks
and diagnostics, one pass over the faces and cells each.

Finite volumes for cell ``i`` and species ``a = 1, 2`` (``docs/model.md``, "Mixtures")::

    dR_a,i/dt = (F_a,i - F_a,i+1) / dx - E_a,i + s^R_a,i
    dS_a,i/dt = E_a,i
    dphi_i/dt = (E_1,i - phi_i (E_1,i + E_2,i)) / L_a
    F_a,f     = v_f R*_a,f          (conservative, eq. MC: one velocity for the mixture)
    F_a,f     = v_a R*_a,f          (makse, eq. Mak: a constant speed per species)

``R*_a,f`` is species ``a``'s face state (reconstructed from its own cell values)
upwinded by the sign of the face velocity; for ``conservative`` ``v_f`` is the velocity
law of :mod:`bcre_mol.laws.velocity` at the face values of the *total* ``R = R_1 + R_2`` and
``S = S_1 + S_2``.  ``E_a`` is the capture law of :mod:`bcre_mol.laws.capture` at the cell,
with ``sigma = -dS/dx`` of the total static phase (``slope``: forward or central
difference) and ``d2S/dx2`` central.  Boundary faces: ``wall`` ``F = 0``, ``inflow``
``F_1 = f Q``, ``F_2 = (1 - f) Q`` (``inflow_fraction`` ``f``); ``outflow`` and
``periodic`` use the stencil on the ghost cells.  The ghost cells of ``R_1`` and ``R_2``
follow the rolling boundary, those of the *total* static phase the static one (a fixed
face value holds ``S``, not each species).

No law and no stencil is written here: the stencils, reconstructions and ghost filling
are :mod:`bcre_mol.discretisation`'s, the velocity law :mod:`bcre_mol.laws.velocity`'s, the exchange
:mod:`bcre_mol.laws.capture`'s.  Arguments are packed into one float and one int work array
(:class:`bcre_mol.models.mixture.system.MixtureSystem`).
"""
from __future__ import annotations

import functools
from typing import NamedTuple

from bcre_mol.discretisation.ghost import GHOST_SLOTS, I_N, fill_packed_ghosts
from bcre_mol.discretisation.jit import jit
from bcre_mol.discretisation.reconstruction import MUSCL, cell_slope, face_states
from bcre_mol.discretisation.stencils import (central, face_difference, face_mean, face_second,
                                     forward, second)
from bcre_mol.discretisation.workspace import Slots

from bcre_mol.laws.capture import MixtureParameters, capture, surface_layer
from bcre_mol.discretisation.boundaries import INFLOW, INFLOW_UP, NO_FLUX, OUTFLOW, edge_face
from bcre_mol.models.line.kernels import G, SLOPE_UPWIND
from bcre_mol.models.line.kernels import params as base_params
from bcre_mol.laws.parameters import Parameters
from bcre_mol.laws.velocity import velocity

#: fields per cell: ``R_1, R_2, s_1, s_2, phi`` (``s_a = S_a - S_a(0)``), then the scalar
#: states ``Q_out1, Q_out2, Q_in1, Q_in2, Q_src1, Q_src2``
NF = 5
R1, R2, S1, S2, PHI = 0, 1, 2, 3, 4
NEXTRA = 6


class Variant(NamedTuple):
    """The discrete choices of a mixture run, which select its compiled right-hand side."""

    velocity: int
    scheme: int
    limiter: int
    slope: int
    left: int
    right: int
    makse: bool
    source_1: bool
    source_2: bool
    source_static: bool     # sources of S_1, S_2 and phi (manufactured solutions)


# --- the work arrays -------------------------------------------------------------------
#: the int work array ``iw``: the ghost header (cells, where the ghost rules are), the
#: offsets (in ``fw``) of the extended arrays, of the rolling sources, of the static
#: references and of the local Jacobian block (5 x 5 x 5), the Jacobian's block slots,
#: blocks used and ``Q_out`` slots (offsets in ``iw``), the :class:`Variant`'s fields and
#: the offsets (in ``fw``) of the sources of ``S_1``, ``S_2`` and ``phi``
IW = GHOST_SLOTS.then((
    ("o_R1e", 1), ("o_R2e", 1), ("o_Se", 1),
    ("o_sR1", 1), ("o_sR2", 1), ("o_ref1", 1), ("o_ref2", 1),
    ("o_JL", 1),
    ("o_slot", 1), ("nused", 1), ("o_qslot", 1),
    *((name, 1) for name in Variant._fields),
    ("o_sS1", 1), ("o_sS2", 1), ("o_sphi", 1),
))
I_O_R1E, I_O_R2E, I_O_SE = IW["o_R1e"], IW["o_R2e"], IW["o_Se"]
I_O_SR1, I_O_SR2, I_O_REF1, I_O_REF2 = IW["o_sR1"], IW["o_sR2"], IW["o_ref1"], IW["o_ref2"]
I_O_JL = IW["o_JL"]
I_O_SLOT, I_NUSED, I_O_QSLOT = IW["o_slot"], IW["nused"], IW["o_qslot"]
I_VELOCITY, I_SCHEME, I_LIMITER = IW["velocity"], IW["scheme"], IW["limiter"]
I_SLOPE, I_LEFT, I_RIGHT, I_MAKSE = IW["slope"], IW["left"], IW["right"], IW["makse"]
I_SOURCE_1, I_SOURCE_2 = IW["source_1"], IW["source_2"]
I_SOURCE_STATIC = IW["source_static"]
I_O_SS1, I_O_SS2, I_O_SPHI = IW["o_sS1"], IW["o_sS2"], IW["o_sphi"]
I_HEADER = IW.size
#: the float work array ``fw``: the :class:`Parameters`, the :class:`MixtureParameters`,
#: the cell width, the smooth limiters' threshold, the positivity cap's floor, the inflow
#: flux and its fraction of species 1; the arrays of ``IW``'s offsets follow
NP = len(Parameters._fields)
NM = len(MixtureParameters._fields)
FW = Slots(start=0, slots=(("params", NP), ("mixture", NM), ("dx", 1), ("eps", 1),
                           ("floor", 1), ("inflow", 1), ("fraction", 1)))
F_PARAMS, F_MIXTURE = FW["params"], FW["mixture"]
F_DX, F_EPS, F_FLOOR = FW["dx"], FW["eps"], FW["floor"]
F_INFLOW, F_FRACTION = FW["inflow"], FW["fraction"]
F_HEADER = FW.size

#: the Jacobian blocks of a cell: ``(row field a, column field b, offset k)``, numbered
#: ``(a NF + b) 5 + k + 2``
CELL_BLOCKS = tuple((a, b, k) for a in range(NF) for b in range(NF) for k in range(-2, 3))
#: the ``Q_out`` rows' partials: ``(species a, field b, m)`` by cell ``n - 2 + m``
QOUT_BLOCKS = tuple((a, b, m) for a in range(2) for b in range(NF) for m in range(4))


@jit(inline="always")
def mixture_params(fw):
    """The :class:`MixtureParameters` stored in the slot ``mixture`` of ``fw`` (:data:`FW`)."""
    o = F_MIXTURE
    return MixtureParameters(fw[o], fw[o + 1], fw[o + 2], fw[o + 3], fw[o + 4], fw[o + 5],
                             fw[o + 6], fw[o + 7])


# both parameter sets read whole and in order from their slots (the line's reader of the
# Parameters included: its slot must be where this declaration puts it)
FW.check_reader("params", base_params)
FW.check_reader("mixture", mixture_params)


@jit(inline="always")
def extend_fields(y, fw, iw):
    """The extended arrays of ``R_1``, ``R_2`` and the total ``S = S_1 + S_2``."""
    n = iw[I_N]
    m = n + 2 * G
    R1e = fw[iw[I_O_R1E]:iw[I_O_R1E] + m]
    R2e = fw[iw[I_O_R2E]:iw[I_O_R2E] + m]
    Se = fw[iw[I_O_SE]:iw[I_O_SE] + m]
    ref1 = fw[iw[I_O_REF1]:iw[I_O_REF1] + n]
    ref2 = fw[iw[I_O_REF2]:iw[I_O_REF2] + n]
    for i in range(n):
        R1e[G + i] = y[NF * i + R1]
        R2e[G + i] = y[NF * i + R2]
        Se[G + i] = ref1[i] + ref2[i] + y[NF * i + S1] + y[NF * i + S2]
    fill_packed_ghosts(R1e, G, 0, fw, iw)
    fill_packed_ghosts(R2e, G, 0, fw, iw)
    fill_packed_ghosts(Se, G, 1, fw, iw)
    return R1e, R2e, Se


#: a species' mass below which it has no share in :func:`species_slope` (its inverse
#: share would overflow)
TINY = 1e-100


@jit(inline="always")
def species_slope(scheme, lim, eps, floor, ue, oe, e):
    """The MUSCL slope of a species (extended array ``ue``; the other species ``oe``) at
    extended cell ``e``, with the limiter's threshold and the positivity cap's floor
    taken relative to the species' share ``w = u / (u + o)`` of the rolling phase there:
    ``w sigma(u / w)``, which is ``sigma(u)`` for the (1-homogeneous) TVD limiters and
    makes van Albada's ``eps`` and the cap's floor scale with the share, so that where
    the composition is uniform a species' slope is its share of the total's slope (a
    passive tracer stays one: no spurious banding).  Returns ``(sigma, d/du_{e-1},
    d/du_e, d/du_{e+1}, d/do_e)``; zero unless ``muscl``."""
    if scheme != MUSCL:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    um, u0, up = ue[e - 1], ue[e], ue[e + 1]
    o0 = oe[e]
    if u0 <= TINY:                   # no share: the slope of an empty cell, unscaled
        s, dm, d0, dp = cell_slope(scheme, lim, eps, floor, um, u0, up)
        return s, dm, d0, dp, 0.0
    b = o0 if o0 > 0.0 else 0.0
    ib = 1.0 if o0 > 0.0 else 0.0
    tot = u0 + b
    w = u0 / tot
    iw = tot / u0
    s, dm, d0, dp = cell_slope(scheme, lim, eps, floor, um * iw, u0 * iw, up * iw)
    sw = s - (dm * um + d0 * u0 + dp * up) * iw        # d(w sigma(u / w))/dw
    t2 = 1.0 / (tot * tot)
    return w * s, dm, d0 + sw * b * t2, dp, -sw * u0 * t2 * ib


@jit(inline="always")
def _four(sl):
    return (sl[0], sl[1], sl[2], sl[3])


@jit(inline="always")
def _species_state(v, scheme, u0, u1, sl, sr):
    """The upwind face state of a species by the sign of ``v``, its partials by its own
    cells ``f-2 .. f+1`` and by the other species' cells (through the share in
    :func:`species_slope`)."""
    uL, uR, dL, dR = face_states(scheme, u0, u1, _four(sl), _four(sr))
    if v >= 0.0:
        return uL, dL, (0.0, 0.5 * sl[4], 0.0, 0.0)
    return uR, dR, (0.0, 0.0, -0.5 * sr[4], 0.0)


@jit(inline="always")
def mixture_face(f, R1e, R2e, Se, p, sl1, sr1, sl2, sr2, v_kind, scheme, makse, left,
                 right, n, dx, inflow, frac, v1, v2):
    """Fluxes ``(F_1, F_2)`` at face ``f`` and their partials by the cells
    ``f-2 .. f+1`` (``sl*``, ``sr*``: the species' cell slopes of cells ``f-1``, ``f``)::

        (F_1, F_2, dF_1/dR_1, dF_1/dR_2, dF_1/dS, dF_2/dR_1, dF_2/dR_2, dF_2/dS)

    each partial a 4-tuple; ``dF/dS`` by the total static phase."""
    z4 = (0.0, 0.0, 0.0, 0.0)
    edge = edge_face(f, n, left, right)
    if edge == NO_FLUX:
        return 0.0, 0.0, z4, z4, z4, z4, z4, z4
    if edge == INFLOW_UP:
        return frac * inflow, (1.0 - frac) * inflow, z4, z4, z4, z4, z4, z4
    e = f + G - 1                               # extended index of cell f - 1
    a1, a2 = R1e[e], R1e[e + 1]
    b1, b2 = R2e[e], R2e[e + 1]
    if makse:
        Rs1, q1, x1 = _species_state(v1, scheme, a1, a2, sl1, sr1)
        Rs2, q2, x2 = _species_state(v2, scheme, b1, b2, sl2, sr2)
        return (v1 * Rs1, v2 * Rs2, (v1 * q1[0], v1 * q1[1], v1 * q1[2], v1 * q1[3]),
                (v1 * x1[0], v1 * x1[1], v1 * x1[2], v1 * x1[3]), z4,
                (v2 * x2[0], v2 * x2[1], v2 * x2[2], v2 * x2[3]),
                (v2 * q2[0], v2 * q2[1], v2 * q2[2], v2 * q2[3]), z4)
    t0 = R1e[e - 1] + R2e[e - 1]
    t1 = a1 + b1
    t2 = a2 + b2
    t3 = R1e[e + 2] + R2e[e + 2]
    s0, s1, s2, s3 = Se[e - 1], Se[e], Se[e + 1], Se[e + 2]
    Rf, _, mR1, mR2, _ = face_mean(t0, t1, t2, t3, dx)
    dRdx, _, gR1, gR2, _ = face_difference(t0, t1, t2, t3, dx)
    dS, _, gS1, gS2, _ = face_difference(s0, s1, s2, s3, dx)
    d2S, c0, c1, c2, c3 = face_second(s0, s1, s2, s3, dx)
    sgn = 1.0 if dS > 0.0 else (-1.0 if dS < 0.0 else 0.0)
    v, dv = velocity(v_kind, p, Rf, dRdx, dS / p.rho_s, abs(dS), d2S)
    vR = (0.0, dv[0] * mR1 + dv[1] * gR1, dv[0] * mR2 + dv[1] * gR2, 0.0)
    hS = dv[2] / p.rho_s + dv[3] * sgn
    vS = (dv[4] * c0, hS * gS1 + dv[4] * c1, hS * gS2 + dv[4] * c2, dv[4] * c3)
    Rs1, q1, x1 = _species_state(v, scheme, a1, a2, sl1, sr1)
    Rs2, q2, x2 = _species_state(v, scheme, b1, b2, sl2, sr2)
    return (v * Rs1, v * Rs2,
            (Rs1 * vR[0] + v * q1[0], Rs1 * vR[1] + v * q1[1], Rs1 * vR[2] + v * q1[2],
             Rs1 * vR[3] + v * q1[3]),
            (Rs1 * vR[0] + v * x1[0], Rs1 * vR[1] + v * x1[1], Rs1 * vR[2] + v * x1[2],
             Rs1 * vR[3] + v * x1[3]),
            (Rs1 * vS[0], Rs1 * vS[1], Rs1 * vS[2], Rs1 * vS[3]),
            (Rs2 * vR[0] + v * x2[0], Rs2 * vR[1] + v * x2[1], Rs2 * vR[2] + v * x2[2],
             Rs2 * vR[3] + v * x2[3]),
            (Rs2 * vR[0] + v * q2[0], Rs2 * vR[1] + v * q2[1], Rs2 * vR[2] + v * q2[2],
             Rs2 * vR[3] + v * q2[3]),
            (Rs2 * vS[0], Rs2 * vS[1], Rs2 * vS[2], Rs2 * vS[3]))


@jit(inline="always")
def mixture_cell(i, y, R1e, R2e, Se, p, m, slope, dx):
    """Exchange ``E_1, E_2`` and ``dphi/dt`` at cell ``i`` and their partials::

        (E_1, E_2, P, (dE_1/dR_1, dE_1/dR_2, dE_1/dphi), (... E_2), (... P),
         dE_1/dS, dE_2/dS, dP/dS)

    the last three by the total static phase at cells ``i-1 .. i+1``."""
    e = i + G
    sm, s0, sp = Se[e - 1], Se[e], Se[e + 1]
    if slope == SLOPE_UPWIND:
        dS, a0, a1, a2 = forward(sm, s0, sp, dx)
    else:
        dS, a0, a1, a2 = central(sm, s0, sp, dx)
    d2S, c0, c1, c2 = second(sm, s0, sp, dx)
    phi = y[NF * i + PHI]
    E1, E2, d1, d2 = capture(p.gamma, p.kappa, m, R1e[e], R2e[e], phi, -dS, d2S)
    e1 = (-d1[3] * a0 + d1[4] * c0, -d1[3] * a1 + d1[4] * c1, -d1[3] * a2 + d1[4] * c2)
    e2 = (-d2[3] * a0 + d2[4] * c0, -d2[3] * a1 + d2[4] * c1, -d2[3] * a2 + d2[4] * c2)
    P, g1, g2, gp = surface_layer(m.active_layer, phi, E1, E2)
    pl = (g1 * d1[0] + g2 * d2[0], g1 * d1[1] + g2 * d2[1], g1 * d1[2] + g2 * d2[2] + gp)
    pS = (g1 * e1[0] + g2 * e2[0], g1 * e1[1] + g2 * e2[1], g1 * e1[2] + g2 * e2[2])
    return (E1, E2, P, (d1[0], d1[1], d1[2]), (d2[0], d2[1], d2[2]), pl, e1, e2, pS)


@jit(inline="always")
def _rhs(t, y, ydot, fw, iw, VEL, SCH, LIM, SLOPE, MAKSE):
    """``ydot = f(t, y)`` of the mixture (module doc) for the velocity law ``VEL``, the
    reconstruction ``SCH`` with limiter ``LIM``, the slope stencil ``SLOPE`` and ``MAKSE``;
    written once, called by :func:`rhs_kernel` with those switches as constants and by
    :func:`rhs_generic` with them read from ``iw``."""
    LEFT, RIGHT = iw[I_LEFT], iw[I_RIGHT]   # the boundaries and sources, read at run time
    HAS_1, HAS_2 = iw[I_SOURCE_1] == 1, iw[I_SOURCE_2] == 1
    HAS_S = iw[I_SOURCE_STATIC] == 1
    n = iw[I_N]
    p = base_params(fw)
    m = mixture_params(fw)
    dx, eps, floor = fw[F_DX], fw[F_EPS], fw[F_FLOOR]
    inflow, frac = fw[F_INFLOW], fw[F_FRACTION]
    R1e, R2e, Se = extend_fields(y, fw, iw)
    src1 = fw[iw[I_O_SR1]:iw[I_O_SR1] + n]
    src2 = fw[iw[I_O_SR2]:iw[I_O_SR2] + n]
    ss1 = fw[iw[I_O_SS1]:iw[I_O_SS1] + n]
    ss2 = fw[iw[I_O_SS2]:iw[I_O_SS2] + n]
    sphi = fw[iw[I_O_SPHI]:iw[I_O_SPHI] + n]
    inv_dx = 1.0 / dx
    tot1 = tot2 = 0.0
    F1_left = F2_left = F1_prev = F2_prev = 0.0
    sl1 = species_slope(SCH, LIM, eps, floor, R1e, R2e, G - 1)   # cell -1
    sl2 = species_slope(SCH, LIM, eps, floor, R2e, R1e, G - 1)
    for f in range(n + 1):
        e = G + f
        sr1 = species_slope(SCH, LIM, eps, floor, R1e, R2e, e)
        sr2 = species_slope(SCH, LIM, eps, floor, R2e, R1e, e)
        fl = mixture_face(f, R1e, R2e, Se, p, sl1, sr1, sl2, sr2, VEL, SCH, MAKSE,
                          LEFT, RIGHT, n, dx, inflow, frac, m.v_1, m.v_2)
        F1, F2 = fl[0], fl[1]
        sl1, sl2 = sr1, sr2
        if f == 0:
            F1_left, F2_left = F1, F2
        else:
            i = f - 1
            c = mixture_cell(i, y, R1e, R2e, Se, p, m, SLOPE, dx)
            E1, E2 = c[0], c[1]
            d1 = (F1_prev - F1) * inv_dx - E1
            d2 = (F2_prev - F2) * inv_dx - E2
            if HAS_1:
                d1 += src1[i]
                tot1 += src1[i]
            if HAS_2:
                d2 += src2[i]
                tot2 += src2[i]
            P = c[2]
            if HAS_S:
                E1 += ss1[i]
                E2 += ss2[i]
                P += sphi[i]
                tot1 += ss1[i]
                tot2 += ss2[i]
            k = NF * i
            ydot[k + R1] = d1
            ydot[k + R2] = d2
            ydot[k + S1] = E1
            ydot[k + S2] = E2
            ydot[k + PHI] = P
        F1_prev, F2_prev = F1, F2
    o = NF * n
    out = RIGHT == OUTFLOW
    ydot[o] = F1_prev if out else 0.0                  # Q_out1
    ydot[o + 1] = F2_prev if out else 0.0              # Q_out2
    ydot[o + 2] = F1_left if LEFT == INFLOW else 0.0
    ydot[o + 3] = F2_left if LEFT == INFLOW else 0.0
    ydot[o + 4] = tot1 * dx
    ydot[o + 5] = tot2 * dx


@functools.lru_cache(maxsize=None)
def rhs_kernel(velocity: int, scheme: int, limiter: int, slope: int, makse: bool):
    """The right-hand side compiled for the laws and stencils of a :class:`Variant`
    (:func:`law_key`), its boundaries and sources read from ``iw`` at run time (as
    :func:`bcre_mol.models.line.kernels.rhs_kernel`); ``(t, y, ydot, fw, iw)``."""
    VEL, SCH, LIM, SLOPE, MAKSE = velocity, scheme, limiter, slope, makse

    @jit(inline="never")
    def rhs(t, y, ydot, fw, iw):
        """``ydot = f(t, y)`` of the mixture for one combination (:func:`_rhs`)."""
        _rhs(t, y, ydot, fw, iw, VEL, SCH, LIM, SLOPE, MAKSE)

    return rhs


@jit(inline="never")
def rhs_generic(t, y, ydot, fw, iw):
    """The right-hand side of every mixture :class:`Variant`, its switches read from
    ``iw`` at run time: one compilation for all, bit for bit :func:`rhs_kernel`'s result
    (as :func:`bcre_mol.models.line.kernels.rhs_generic`)."""
    _rhs(t, y, ydot, fw, iw, iw[I_VELOCITY], iw[I_SCHEME], iw[I_LIMITER], iw[I_SLOPE],
         iw[I_MAKSE] == 1)


def law_key(variant: "Variant") -> tuple:
    """The fields of a :class:`Variant` that :func:`rhs_kernel` is compiled for."""
    return (variant.velocity, variant.scheme, variant.limiter, variant.slope,
            variant.makse)



@jit(inline="always")
def _face_partial(fl, a, b):
    """``dF_a/d(field b)`` of a :func:`mixture_face` result (``a`` 0 or 1)."""
    if b == R1:
        return fl[2] if a == 0 else fl[5]
    if b == R2:
        return fl[3] if a == 0 else fl[6]
    if b == S1 or b == S2:
        return fl[4] if a == 0 else fl[7]
    return (0.0, 0.0, 0.0, 0.0)


@jit(inline="always")
def _local_rows(J, row, loc, dS, sign):
    """Add ``sign`` times a cell law's partials (``loc`` by ``R_1, R_2, phi`` of the cell,
    ``dS`` by the total static phase at cells ``i-1 .. i+1``) to row ``row`` of ``J``."""
    J[row, R1, 2] += sign * loc[0]
    J[row, R2, 2] += sign * loc[1]
    J[row, PHI, 2] += sign * loc[2]
    for k in range(3):
        J[row, S1, k + 1] += sign * dS[k]
        J[row, S2, k + 1] += sign * dS[k]


@jit(inline="never")
def jacobian_blocks(t, y, values, fw, iw):
    """The cell blocks ``d(row field a of cell i) / d(field b of cell i + k)`` (numbered as
    :data:`CELL_BLOCKS`), written at ``values[slot n + i]``, then the ``Q_out`` rows'
    partials (:data:`QOUT_BLOCKS`) at ``values[nused n + qslot]``.  Generic over the
    variant (read from ``iw``): it runs once per Newton setup."""
    n = iw[I_N]
    VEL, SCH, LIM, SLOPE = iw[I_VELOCITY], iw[I_SCHEME], iw[I_LIMITER], iw[I_SLOPE]
    LEFT, RIGHT, MAKSE = iw[I_LEFT], iw[I_RIGHT], iw[I_MAKSE] == 1
    p = base_params(fw)
    m = mixture_params(fw)
    dx, eps, floor = fw[F_DX], fw[F_EPS], fw[F_FLOOR]
    inflow, frac = fw[F_INFLOW], fw[F_FRACTION]
    inv_dx = 1.0 / dx
    R1e, R2e, Se = extend_fields(y, fw, iw)
    slot = iw[iw[I_O_SLOT]:iw[I_O_SLOT] + NF * NF * 5]
    qslot = iw[iw[I_O_QSLOT]:iw[I_O_QSLOT] + 2 * NF * 4]
    J = fw[iw[I_O_JL]:iw[I_O_JL] + NF * NF * 5].reshape((NF, NF, 5))
    sl1 = species_slope(SCH, LIM, eps, floor, R1e, R2e, G - 1)
    sl2 = species_slope(SCH, LIM, eps, floor, R2e, R1e, G - 1)
    prev = mixture_face(0, R1e, R2e, Se, p, sl1, sl1, sl2, sl2, VEL, SCH, MAKSE, LEFT,
                        RIGHT, n, dx, inflow, frac, m.v_1, m.v_2)
    for f in range(n + 1):
        e = G + f
        sr1 = species_slope(SCH, LIM, eps, floor, R1e, R2e, e)
        sr2 = species_slope(SCH, LIM, eps, floor, R2e, R1e, e)
        fl = mixture_face(f, R1e, R2e, Se, p, sl1, sr1, sl2, sr2, VEL, SCH, MAKSE, LEFT,
                          RIGHT, n, dx, inflow, frac, m.v_1, m.v_2)
        sl1, sl2 = sr1, sr2
        if f > 0:
            i = f - 1
            J[:, :, :] = 0.0
            for a in range(2):                       # the fluxes of the rolling rows
                for b in range(NF):
                    left = _face_partial(prev, a, b)     # face i: cells i-2 .. i+1
                    right = _face_partial(fl, a, b)      # face i+1: cells i-1 .. i+2
                    for q in range(4):
                        J[a, b, q] += left[q] * inv_dx
                        J[a, b, q + 1] -= right[q] * inv_dx
            c = mixture_cell(i, y, R1e, R2e, Se, p, m, SLOPE, dx)
            _local_rows(J, S1, c[3], c[6], 1.0)          # dS_1/dt = E_1
            _local_rows(J, R1, c[3], c[6], -1.0)         # dR_1/dt has -E_1
            _local_rows(J, S2, c[4], c[7], 1.0)
            _local_rows(J, R2, c[4], c[7], -1.0)
            _local_rows(J, PHI, c[5], c[8], 1.0)         # the surface layer
            for a in range(NF):
                for b in range(NF):
                    for k in range(5):
                        j = slot[(a * NF + b) * 5 + k]
                        if j >= 0:
                            values[j * n + i] = J[a, b, k]
        prev = fl
    base = iw[I_NUSED] * n
    for a in range(2):
        for b in range(NF):
            part = _face_partial(prev, a, b)          # face n: cells n-2 .. n+1
            for q in range(4):
                j = qslot[(a * NF + b) * 4 + q]
                if j >= 0:
                    values[base + j] = part[q] if RIGHT == OUTFLOW else 0.0


@jit(inline="never")
def diagnostics(y, v, E1, E2, fw, iw):
    """Velocity at the cell centres (the velocity law on the totals; for ``makse`` the
    mass-weighted mean ``(v_1 R_1 + v_2 R_2) / (R_1 + R_2)``) and the exchanges
    ``E_1``, ``E_2`` (without sources)."""
    n = iw[I_N]
    VEL, SLOPE, MAKSE = iw[I_VELOCITY], iw[I_SLOPE], iw[I_MAKSE] == 1
    p = base_params(fw)
    m = mixture_params(fw)
    dx = fw[F_DX]
    R1e, R2e, Se = extend_fields(y, fw, iw)
    for i in range(n):
        e = G + i
        c = mixture_cell(i, y, R1e, R2e, Se, p, m, SLOPE, dx)
        E1[i], E2[i] = c[0], c[1]
        if MAKSE:
            tot = R1e[e] + R2e[e]
            v[i] = ((m.v_1 * R1e[e] + m.v_2 * R2e[e]) / tot if tot > 0.0
                    else 0.5 * (m.v_1 + m.v_2))
        else:
            tR = R1e[e] + R2e[e]
            dR = 0.5 * (R1e[e + 1] + R2e[e + 1] - R1e[e - 1] - R2e[e - 1]) / dx
            dS = forward(Se[e - 1], Se[e], Se[e + 1], dx)[0]
            aS = abs(dS)
            d2S = second(Se[e - 1], Se[e], Se[e + 1], dx)[0]
            v[i] = velocity(VEL, p, tR, dR, dS / p.rho_s, aS, d2S)[0]
