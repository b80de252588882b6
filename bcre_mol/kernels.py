"""The compiled cell loops of the semi-discrete system: right-hand side, Jacobian and
diagnostics, one pass over the faces and cells each.

They apply the laws of :mod:`bcre_mol.exchange` and :mod:`bcre_mol.velocity` (through
their dispatch functions) to the stencils and reconstructions of :mod:`discretisation`;
no law and no stencil is written here.  Finite volumes, for cell ``i``::

    dR_i/dt = (F_i - F_{i+1}) / dx - phi E_i + s^R_i           (eq. MC; eq. B1: phi = 1/rho_s)
    dS_i/dt = E_i + s^S_i                                       (the exchange law)
    F_f     = v_f R*_f - D (R_f - R_{f-1}) / dx                 (face f between cells f-1, f)

with ``R*_f`` the face state upwinded by the sign of the face velocity ``v_f``, and ``v_f``
the velocity law at face values (``R`` the face mean, ``dR/dx``, ``dS/dx`` face
differences, ``d2S/dx2`` the mean of the neighbours' second differences).  ``E_i`` is
the exchange law at the cell, with ``dS/dx`` and ``|dS/dx|`` upwinded (forward difference,
Godunov) or central (``slope``), ``d2S/dx2`` central, and, for the thermodynamic law, the
cell velocity.  Boundary faces: ``wall`` ``F = 0``, ``inflow`` ``F = inflow_flux``;
``outflow`` and ``periodic`` use the stencil on the ghost cells.

Arguments are packed into one float and one int work array (see
:class:`bcre_mol.system.SemiDiscreteSystem`): a call from Python costs well under a
microsecond of dispatch whatever the number of settings.
"""
from __future__ import annotations

from discretisation.ghost import extend_strided
from discretisation.jit import jit
from discretisation.reconstruction import face_states
from discretisation.stencils import (central, central_abs, face_difference, face_mean,
                                     face_second, forward, godunov_abs, second)

from .exchange import exchange_rate
from .parameters import Parameters
from .velocity import velocity

G = 2                      # ghost cells per side (MUSCL and face_second read two)

# --- layout of the int work array ``iw`` -------------------------------------------------
I_N, I_EX, I_VEL, I_SCHEME, I_LIM, I_SLOPE, I_LEFT, I_RIGHT = 0, 1, 2, 3, 4, 5, 6, 7
I_SRC_R, I_SRC_S, I_NRULE, I_RWIDTH, I_THERMO = 8, 9, 10, 11, 12
I_O_RULES_R, I_O_RULES_S = 13, 14           # offsets (in iw) of the ghost rules
I_O_WR, I_O_WS = 15, 16                     # offsets (in fw) of the rule weights
I_O_RE, I_O_SE, I_O_SR, I_O_SS = 17, 18, 19, 20   # offsets (in fw) of scratch and sources
I_O_SLOT, I_NUSED = 21, 22                  # Jacobian: block slots (in iw), blocks used
I_O_QSLOT = 23
I_HEADER = 24
# --- layout of the float work array ``fw`` -----------------------------------------------
NP = len(Parameters._fields)
F_DX, F_EPS, F_PHI, F_D, F_INFLOW = NP, NP + 1, NP + 2, NP + 3, NP + 4
F_HEADER = NP + 5

# boundary kinds (rolling phase)
LEFT_WALL, LEFT_INFLOW, LEFT_PERIODIC = 0, 1, 2
RIGHT_OUTFLOW, RIGHT_WALL, RIGHT_PERIODIC = 0, 1, 2
SLOPE_UPWIND, SLOPE_CENTRAL = 0, 1

# Jacobian blocks of one cell: (row field a, column field b, offset k); row R reads
# offsets -2..2, row S -1..1 (their index here is the block number of the kernel)
CELL_BLOCKS = tuple([(0, b, k) for b in (0, 1) for k in range(-2, 3)]
                    + [(1, b, k) for b in (0, 1) for k in range(-1, 2)])


@jit
def params(fw):
    """The :class:`Parameters` stored at the start of ``fw``."""
    return Parameters(fw[0], fw[1], fw[2], fw[3], fw[4], fw[5], fw[6], fw[7], fw[8],
                      fw[9], fw[10], fw[11], fw[12], fw[13])


@jit
def _extend_fields(y, fw, iw):
    n, nr, width = iw[I_N], iw[I_NRULE], iw[I_RWIDTH]
    m = n + 2 * G
    Re = fw[iw[I_O_RE]:iw[I_O_RE] + m]
    Se = fw[iw[I_O_SE]:iw[I_O_SE] + m]
    for field in range(2):
        oi = iw[I_O_RULES_R] if field == 0 else iw[I_O_RULES_S]
        of = iw[I_O_WR] if field == 0 else iw[I_O_WS]
        dst = iw[oi:oi + nr]
        src = iw[oi + nr:oi + nr + nr * width].reshape((nr, width))
        w = fw[of:of + nr * width].reshape((nr, width))
        const = fw[of + nr * width:of + nr * width + nr]
        extend_strided(y, 2, field, n, G, dst, src, w, const, Re if field == 0 else Se)
    return Re, Se


@jit
def face_flux(f, Re, Se, p, fw, iw):
    """Flux ``F_f`` at face ``f`` and its partials with respect to the rolling and static
    values of cells ``f-2 .. f+1`` (extended arrays ``Re``, ``Se``)::

        (F, (dF/dR_{f-2}, ..., dF/dR_{f+1}), (dF/dS_{f-2}, ..., dF/dS_{f+1}))
    """
    n = iw[I_N]
    z4 = (0.0, 0.0, 0.0, 0.0)
    if f == 0:
        left = iw[I_LEFT]
        if left == LEFT_WALL:
            return 0.0, z4, z4
        if left == LEFT_INFLOW:
            return fw[F_INFLOW], z4, z4
    if f == n and iw[I_RIGHT] == RIGHT_WALL:
        return 0.0, z4, z4
    dx = fw[F_DX]
    e = f + G - 1                               # extended index of cell f - 1
    r0, r1, r2, r3 = Re[e - 1], Re[e], Re[e + 1], Re[e + 2]
    s0, s1, s2, s3 = Se[e - 1], Se[e], Se[e + 1], Se[e + 2]
    Rf, _, mR1, mR2, _ = face_mean(r0, r1, r2, r3, dx)
    dRdx, _, gR1, gR2, _ = face_difference(r0, r1, r2, r3, dx)
    dS, _, gS1, gS2, _ = face_difference(s0, s1, s2, s3, dx)
    d2S, c0, c1, c2, c3 = face_second(s0, s1, s2, s3, dx)
    sgn = 1.0 if dS > 0.0 else (-1.0 if dS < 0.0 else 0.0)
    v, dv = velocity(iw[I_VEL], p, Rf, dRdx, dS / p.rho_s, abs(dS), d2S)
    st = face_states(iw[I_SCHEME], iw[I_LIM], fw[F_EPS], r0, r1, r2, r3)
    if v >= 0.0:
        Rs, q0, q1, q2, q3 = st[0], st[2], st[3], st[4], st[5]
    else:
        Rs, q0, q1, q2, q3 = st[1], st[6], st[7], st[8], st[9]
    D = fw[F_D]
    F = v * Rs - D * dRdx
    # chain rule: v depends on R (face mean), dR/dx, dh/dx = dS/rho_s, |dS|, d2S
    vR1 = dv[0] * mR1 + dv[1] * gR1
    vR2 = dv[0] * mR2 + dv[1] * gR2
    vS = dv[2] / p.rho_s + dv[3] * sgn                 # per unit of dS/dx
    dR = (v * q0, Rs * vR1 + v * q1 - D * gR1, Rs * vR2 + v * q2 - D * gR2, v * q3)
    dSp = (Rs * dv[4] * c0, Rs * (vS * gS1 + dv[4] * c1), Rs * (vS * gS2 + dv[4] * c2),
           Rs * dv[4] * c3)
    return F, dR, dSp


@jit
def cell_exchange(i, Re, Se, p, fw, iw, with_velocity):
    """Exchange ``E_i`` at cell ``i``, its partials with respect to cells ``i-1 .. i+1``
    and, if asked or needed by the law, the cell velocity::

        (E, (dE/dR_{i-1}, dE/dR_i, dE/dR_{i+1}), (dE/dS_{i-1}, dE/dS_i, dE/dS_{i+1}), v)
    """
    dx = fw[F_DX]
    e = i + G
    rm, r0, rp = Re[e - 1], Re[e], Re[e + 1]
    sm, s0, sp = Se[e - 1], Se[e], Se[e + 1]
    if iw[I_SLOPE] == SLOPE_UPWIND:
        dS, a0, a1, a2 = forward(sm, s0, sp, dx)
        aS, b0, b1, b2 = godunov_abs(sm, s0, sp, dx)
    else:
        dS, a0, a1, a2 = central(sm, s0, sp, dx)
        aS, b0, b1, b2 = central_abs(sm, s0, sp, dx)
    d2S, c0, c1, c2 = second(sm, s0, sp, dx)
    v = 0.0
    vr = (0.0, 0.0, 0.0)
    vs = (0.0, 0.0, 0.0)
    if with_velocity or iw[I_THERMO] == 1:
        dR, g0, g1, g2 = central(rm, r0, rp, dx)
        v, dv = velocity(iw[I_VEL], p, r0, dR, dS / p.rho_s, aS, d2S)
        h = dv[2] / p.rho_s
        vr = (dv[1] * g0, dv[0] + dv[1] * g1, dv[1] * g2)
        vs = (h * a0 + dv[3] * b0 + dv[4] * c0, h * a1 + dv[3] * b1 + dv[4] * c1,
              h * a2 + dv[3] * b2 + dv[4] * c2)
    E, dE = exchange_rate(iw[I_EX], p, r0, dS, aS, d2S, v)
    er = (dE[4] * vr[0], dE[0] + dE[4] * vr[1], dE[4] * vr[2])
    es = (dE[1] * a0 + dE[2] * b0 + dE[3] * c0 + dE[4] * vs[0],
          dE[1] * a1 + dE[2] * b1 + dE[3] * c1 + dE[4] * vs[1],
          dE[1] * a2 + dE[2] * b2 + dE[3] * c2 + dE[4] * vs[2])
    return E, er, es, v


@jit
def rhs(t, y, ydot, fw, iw):
    """``ydot = f(t, y)`` (module doc); ``y = [R_0, S_0, ..., R_{n-1}, S_{n-1}, Q_in, Q_out,
    Q_src]``, the last three the cumulative masses in, out and from sources."""
    n = iw[I_N]
    p = params(fw)
    dx = fw[F_DX]
    phi = fw[F_PHI]
    Re, Se = _extend_fields(y, fw, iw)
    has_r, has_s = iw[I_SRC_R] == 1, iw[I_SRC_S] == 1
    sR = fw[iw[I_O_SR]:iw[I_O_SR] + n]
    sS = fw[iw[I_O_SS]:iw[I_O_SS] + n]
    F_left = face_flux(0, Re, Se, p, fw, iw)[0]
    F_prev = F_left
    total = 0.0
    inv_dx = 1.0 / dx
    for i in range(n):
        F_next = face_flux(i + 1, Re, Se, p, fw, iw)[0]
        E = cell_exchange(i, Re, Se, p, fw, iw, False)[0]
        dR = (F_prev - F_next) * inv_dx - phi * E
        dS = E
        if has_r:
            dR += sR[i]
            total += sR[i]
        if has_s:
            dS += sS[i]
            total += sS[i]
        ydot[2 * i] = dR
        ydot[2 * i + 1] = dS
        F_prev = F_next
    ydot[2 * n] = F_left if iw[I_LEFT] == LEFT_INFLOW else 0.0
    ydot[2 * n + 1] = F_prev if iw[I_RIGHT] == RIGHT_OUTFLOW else 0.0
    ydot[2 * n + 2] = total * dx


@jit
def jacobian_blocks(t, y, values, fw, iw):
    """The Jacobian's cell blocks ``d(dR_i/dt, dS_i/dt) / d(R_{i+k}, S_{i+k})`` (numbered as
    :data:`CELL_BLOCKS`) and ``dQ_out/dt`` by ``(R, S)`` at cells ``n-2 .. n+1``, written
    into ``values``: block number ``j`` at ``values[slot[j] n : (slot[j] + 1) n]`` when
    ``slot[j] >= 0``, then the ``Q_out`` partials at ``qslot``.  Ghost columns are folded
    onto interior cells by :class:`discretisation.JacobianAssembler`."""
    n = iw[I_N]
    p = params(fw)
    inv_dx = 1.0 / fw[F_DX]
    phi = fw[F_PHI]
    Re, Se = _extend_fields(y, fw, iw)
    slot = iw[iw[I_O_SLOT]:iw[I_O_SLOT] + 16]
    qslot = iw[iw[I_O_QSLOT]:iw[I_O_QSLOT] + 8]
    _, aR, aS = face_flux(0, Re, Se, p, fw, iw)       # face i:   cells i-2 .. i+1
    for i in range(n):
        _, bR, bS = face_flux(i + 1, Re, Se, p, fw, iw)   # face i+1: cells i-1 .. i+2
        _, er, es, _ = cell_exchange(i, Re, Se, p, fw, iw, False)
        for b in range(2):
            fa = aR if b == 0 else aS
            fb = bR if b == 0 else bS
            ee = er if b == 0 else es
            for k in range(-2, 3):
                val = 0.0
                if k <= 1:
                    val += fa[k + 2] * inv_dx
                if k >= -1:
                    val -= fb[k + 1] * inv_dx
                    if k <= 1:
                        val -= phi * ee[k + 1]
                s = slot[b * 5 + k + 2]
                if s >= 0:
                    values[s * n + i] = val
            for k in range(-1, 2):
                s = slot[10 + b * 3 + k + 1]
                if s >= 0:
                    values[s * n + i] = ee[k + 1]
        aR, aS = bR, bS
    base = iw[I_NUSED] * n
    out = iw[I_RIGHT] == RIGHT_OUTFLOW
    for b in range(2):
        fa = aR if b == 0 else aS                      # face n
        for m in range(4):
            s = qslot[b * 4 + m]
            if s >= 0:
                values[base + s] = fa[m] if out else 0.0


@jit
def diagnostics(y, v, E, fw, iw):
    """Velocity at cell centres and exchange ``E = dS/dt`` (without sources)."""
    n = iw[I_N]
    p = params(fw)
    Re, Se = _extend_fields(y, fw, iw)
    for i in range(n):
        E[i], _, _, v[i] = cell_exchange(i, Re, Se, p, fw, iw, True)


__all__ = ["rhs", "jacobian_blocks", "diagnostics", "face_flux", "cell_exchange", "params",
           "CELL_BLOCKS", "G"]
