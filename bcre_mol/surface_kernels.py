"""The compiled cell loops of the model on a surface: right-hand side, Jacobian blocks
and diagnostics on a :class:`~discretisation.grid.SurfaceGrid`.

Finite volumes on cells ``(i, j)`` of widths ``dx``, ``dy`` (``docs/model.md``,
"Surfaces")::

    dR/dt = (F_{i} - F_{i+1}) / dx + (G_{j} - G_{j+1}) / dy - phi E + s^R   (eq. MC in 2-D)
    dS/dt = E + s^S

``F`` (``x`` faces) and ``G`` (``y`` faces) are the 1-D face flux of
:func:`bcre_mol.kernels.face_flux` applied along each row and each column: the velocity
law at the face from face differences (``descent``: ``v_n = -mu dh/dn``; ``constant``:
``v`` on ``x`` faces, ``v_y`` on ``y`` faces), the rolling state upwinded by the sign of
the face velocity (``upwind1`` or MUSCL along the axis), ``-D dR/dn`` for ``rolling =
"bcre"``.  No stencil is written here: rows and columns of the ghosted arrays are the
lines the 1-D stencils read, and the ghost cells of each axis come from the one ghost
builder (:func:`discretisation.ghost.fill_ghosts`).

The exchange ``E`` is the 1-D law (:func:`bcre_mol.exchange.exchange_rate`) with its local
quantities in their 2-D form:

* ``|dS/dx|`` becomes ``|grad S| = sqrt(g_x^2 + g_y^2)`` with ``g_x``, ``g_y`` the monotone
  Godunov forms of each axis (Rouy-Tourin; ``numerics.slope = "central"``: the modulus
  of the central differences);
* ``d2S/dx2`` becomes the Laplacian (the sum of the axes' central second differences);
* ``dS/dx`` (``bcre``, ``boutreux``) becomes the slope along the flow ``v_hat . grad S``:
  ``-|grad S|`` for ``descent`` (the flow runs down the steepest slope), and for the
  constant vector ``(v, v_y)`` the sum of ``v_hat_k`` times the forward difference along
  axis ``k`` where ``v_hat_k >= 0``, the backward one where it is negative (upwind for the
  Hamilton-Jacobi equation of ``S``, whose characteristics run against the flow);
* ``v`` (``thermodynamic``) becomes the speed ``|v|`` at the cell, from the law along each
  axis with the cell differences of the slope stencil.

With data independent of ``y`` and ``v > 0`` each of these is the 1-D quantity, bit for
bit in the fluxes: rows reproduce the 1-D system.

Tables (``grid.table``): cells off the table keep ``dR/dt = dS/dt = 0`` (``R = 0``, ``S``
at the rim value): a flux into one leaves the domain and is counted in ``Q_out``.

Boundary edges: ``wall`` no flux, ``inflow`` the flux ``inflow_flux`` per unit length
into the domain, ``outflow`` and ``periodic`` the face stencil on the ghost cells.

The Jacobian kernel writes, for each cell, the partials of its two equations with
respect to the cross of cells it reads (:class:`discretisation.sparsity2d.
SurfaceJacobianAssembler`), and :func:`outflow_jacobian` the row of ``Q_out`` (the
partials of the faces that leave the table): with the exact row the mass balance holds
to round-off through CVODE's Newton iterations, as on a line.
"""
from __future__ import annotations

import math

from discretisation.ghost import fill_ghosts
from discretisation.jit import jit
from discretisation.reconstruction import cell_slope
from discretisation.stencils import (backward, central, central_abs, forward, godunov_abs,
                                     second)

from .exchange import exchange_rate
from .kernels import face_flux
from .velocity import DESCENT, velocity

G = 2                       # ghost cells per side along each axis
NF = 2                      # fields per cell: R, s

# edge kinds of the rolling phase
OUTFLOW, WALL, INFLOW, PERIODIC = 0, 1, 2, 3
EDGE_KINDS = {"outflow": OUTFLOW, "wall": WALL, "inflow": INFLOW, "periodic": PERIODIC}
SLOPE_UPWIND = 0

# int work array ``iw``
I_NX, I_NY, I_EX, I_VEL, I_SCH, I_LIM, I_SLOPE = 0, 1, 2, 3, 4, 5, 6
I_LEFT, I_RIGHT, I_BOTTOM, I_TOP, I_THERMO, I_SR, I_SS = 7, 8, 9, 10, 11, 12, 13
NI = 14
# float work array ``fw``
F_DX, F_DY, F_EPSX, F_EPSY, F_FLOOR, F_PHI, F_D, F_INFLOW, F_VHX, F_VHY = range(10)
NFW = 10


@jit(inline="always")
def _extend(y, Re, Se, S_ref, nx, ny, rules):
    """Fill the ghosted ``(ny + 2G, nx + 2G)`` arrays of ``R`` and ``S = S_ref + s``: the
    interior from the state, then the ghosts of every row (``x`` rules) and of every
    column (``y`` rules); the corners are never read."""
    rxR, rxS, ryR, ryS = rules
    for j in range(ny):
        for i in range(nx):
            c = j * nx + i
            Re[j + G, i + G] = y[NF * c]
            Se[j + G, i + G] = S_ref[c] + y[NF * c + 1]
    for j in range(ny):
        fill_ghosts(Re[j + G], nx, G, rxR[0], rxR[1], rxR[2], rxR[3])
        fill_ghosts(Se[j + G], nx, G, rxS[0], rxS[1], rxS[2], rxS[3])
    for i in range(nx):
        fill_ghosts(Re[:, i + G], ny, G, ryR[0], ryR[1], ryR[2], ryR[3])
        fill_ghosts(Se[:, i + G], ny, G, ryS[0], ryS[1], ryS[2], ryS[3])


@jit(inline="always")
def line_flux(Rl, Sl, f, n, d, p, vel, sch, lim, eps, floor, lo, hi, D, inflow):
    """Flux through face ``f`` of a line (a ghosted row or column ``Rl``, ``Sl`` of ``n``
    cells), with its partials by the line's cells ``f-2 .. f+1``: the 1-D face flux,
    or the edge's own flux at a ``wall`` or ``inflow`` edge (positive along the axis)."""
    z4 = (0.0, 0.0, 0.0, 0.0)
    if f == 0:
        if lo == WALL:
            return 0.0, z4, z4
        if lo == INFLOW:
            return inflow, z4, z4
    if f == n:
        if hi == WALL:
            return 0.0, z4, z4
        if hi == INFLOW:
            return -inflow, z4, z4
    e = G + f
    sl = cell_slope(sch, lim, eps, floor, Rl[e - 2], Rl[e - 1], Rl[e])
    sr = cell_slope(sch, lim, eps, floor, Rl[e - 1], Rl[e], Rl[e + 1])
    # codes 2 / 0 of the 1-D kernel: the stencil on the ghosts at both ends
    return face_flux(f, Rl, Sl, p, sl, sr, vel, sch, 2, 0, n, d, D, inflow)


@jit(inline="always")
def _flow_difference(um, u0, up, d, vh, slope):
    """The difference along one axis that the slope along the flow uses (module doc)."""
    if slope != SLOPE_UPWIND:
        return central(um, u0, up, d)
    if vh >= 0.0:
        return forward(um, u0, up, d)
    return backward(um, u0, up, d)


@jit(inline="always")
def cell_exchange2d(j, i, Re, Se, px, py, ex, vel, slope, dx, dy, vhx, vhy, thermo):
    """Exchange ``E`` at cell ``(i, j)`` with its partials, and the cell velocity::

        (E, dE/dR_c, (dE/dS at x-1, c, x+1, y-1, y+1), v_x, v_y)
    """
    gj, gi = j + G, i + G
    r0 = Re[gj, gi]
    sxm, s0, sxp = Se[gj, gi - 1], Se[gj, gi], Se[gj, gi + 1]
    sym, syp = Se[gj - 1, gi], Se[gj + 1, gi]
    if slope == SLOPE_UPWIND:
        ax, ax0, ax1, ax2 = godunov_abs(sxm, s0, sxp, dx)
        ay, ay0, ay1, ay2 = godunov_abs(sym, s0, syp, dy)
        dSx, fx0, fx1, fx2 = forward(sxm, s0, sxp, dx)
        dSy, fy0, fy1, fy2 = forward(sym, s0, syp, dy)
    else:
        ax, ax0, ax1, ax2 = central_abs(sxm, s0, sxp, dx)
        ay, ay0, ay1, ay2 = central_abs(sym, s0, syp, dy)
        dSx, fx0, fx1, fx2 = central(sxm, s0, sxp, dx)
        dSy, fy0, fy1, fy2 = central(sym, s0, syp, dy)
    # |grad S| (Rouy-Tourin): partials (x-1, centre, x+1, y-1, y+1)
    gsq = ax * ax + ay * ay
    if gsq > 0.0:
        gn = math.sqrt(gsq)
        cx, cy = ax / gn, ay / gn
    else:
        gn, cx, cy = 0.0, 0.0, 0.0
    g_p = (cx * ax0, cx * ax1 + cy * ay1, cx * ax2, cy * ay0, cy * ay2)
    lx, lx0, lx1, lx2 = second(sxm, s0, sxp, dx)
    ly, ly0, ly1, ly2 = second(sym, s0, syp, dy)
    lap = lx + ly
    l_p = (lx0, lx1 + ly1, lx2, ly0, ly2)
    # the slope along the flow
    if vel == DESCENT:
        fs = -gn
        f_p = (-g_p[0], -g_p[1], -g_p[2], -g_p[3], -g_p[4])
    else:
        qx, qx0, qx1, qx2 = _flow_difference(sxm, s0, sxp, dx, vhx, slope)
        qy, qy0, qy1, qy2 = _flow_difference(sym, s0, syp, dy, vhy, slope)
        fs = vhx * qx + vhy * qy
        f_p = (vhx * qx0, vhx * qx1 + vhy * qy1, vhx * qx2, vhy * qy0, vhy * qy2)
    # the cell velocity (constant and descent read only the slope of h)
    vx, dvx = velocity(vel, px, r0, 0.0, dSx / px.rho_s, ax, lx)
    vy, dvy = velocity(vel, py, r0, 0.0, dSy / py.rho_s, ay, ly)
    speed = 0.0
    s_p = (0.0, 0.0, 0.0, 0.0, 0.0)
    if thermo:
        ssq = vx * vx + vy * vy
        if ssq > 0.0:
            speed = math.sqrt(ssq)
            hx = vx / speed * dvx[2] / px.rho_s
            hy = vy / speed * dvy[2] / py.rho_s
            s_p = (hx * fx0, hx * fx1 + hy * fy1, hx * fx2, hy * fy0, hy * fy2)
    E, dE = exchange_rate(ex, px, r0, fs, gn, lap, speed)
    dS = (dE[1] * f_p[0] + dE[2] * g_p[0] + dE[3] * l_p[0] + dE[4] * s_p[0],
          dE[1] * f_p[1] + dE[2] * g_p[1] + dE[3] * l_p[1] + dE[4] * s_p[1],
          dE[1] * f_p[2] + dE[2] * g_p[2] + dE[3] * l_p[2] + dE[4] * s_p[2],
          dE[1] * f_p[3] + dE[2] * g_p[3] + dE[3] * l_p[3] + dE[4] * s_p[3],
          dE[1] * f_p[4] + dE[2] * g_p[4] + dE[3] * l_p[4] + dE[4] * s_p[4])
    return E, dE[0], dS, vx, vy


@jit(inline="always")
def _edge_out(F, f, n, lo, hi, on_l, on_r, on_first, on_last):
    """The part of flux ``F`` through face ``f`` of a line that leaves the table (along
    the axis: positive leaves through the high side), and the part that enters through an
    inflow edge: ``(out, in)`` per unit length."""
    if f == 0:
        if not on_r:
            return 0.0, 0.0
        if lo == OUTFLOW:
            return -F, 0.0
        if lo == INFLOW:
            return 0.0, F
        if lo == PERIODIC and not on_last:
            return -F, 0.0
        return 0.0, 0.0
    if f == n:
        if not on_l:
            return 0.0, 0.0
        if hi == OUTFLOW:
            return F, 0.0
        if hi == INFLOW:
            return 0.0, -F
        if hi == PERIODIC and not on_first:
            return F, 0.0
        return 0.0, 0.0
    if on_l and not on_r:
        return F, 0.0
    if on_r and not on_l:
        return -F, 0.0
    return 0.0, 0.0


@jit(inline="never")
def surface_rhs(y, ydot, fw, iw, Re, Se, S_ref, on, sR, sS, px, py, rules):
    """``ydot = f(t, y)`` on a surface (module doc); ``y = [R_0, s_0, ..., Q_out, Q_in,
    Q_src]`` with cells row by row."""
    nx, ny = iw[I_NX], iw[I_NY]
    ex, vel, sch, lim, slope = iw[I_EX], iw[I_VEL], iw[I_SCH], iw[I_LIM], iw[I_SLOPE]
    left, right, bottom, top = iw[I_LEFT], iw[I_RIGHT], iw[I_BOTTOM], iw[I_TOP]
    thermo, has_sr, has_ss = iw[I_THERMO] == 1, iw[I_SR] == 1, iw[I_SS] == 1
    dx, dy, epsx, epsy = fw[F_DX], fw[F_DY], fw[F_EPSX], fw[F_EPSY]
    floor, phi, D, inflow = fw[F_FLOOR], fw[F_PHI], fw[F_D], fw[F_INFLOW]
    vhx, vhy = fw[F_VHX], fw[F_VHY]
    _extend(y, Re, Se, S_ref, nx, ny, rules)
    N = nx * ny
    for k in range(NF * N):
        ydot[k] = 0.0
    qout = 0.0
    qin = 0.0
    for j in range(ny):                       # x faces, row by row
        Rl, Sl = Re[j + G], Se[j + G]
        first, last = on[j * nx] == 1, on[j * nx + nx - 1] == 1
        for f in range(nx + 1):
            F = line_flux(Rl, Sl, f, nx, dx, px, vel, sch, lim, epsx, floor, left, right,
                          D, inflow)[0]
            cl = j * nx + f - 1
            on_l = f > 0 and on[cl] == 1
            on_r = f < nx and on[cl + 1] == 1
            if on_l:
                ydot[NF * cl] -= F / dx
            if on_r:
                ydot[NF * (cl + 1)] += F / dx
            o, q = _edge_out(F, f, nx, left, right, on_l, on_r, first, last)
            qout += o * dy
            qin += q * dy
    for i in range(nx):                       # y faces, column by column
        Rl, Sl = Re[:, i + G], Se[:, i + G]
        first, last = on[i] == 1, on[(ny - 1) * nx + i] == 1
        for f in range(ny + 1):
            F = line_flux(Rl, Sl, f, ny, dy, py, vel, sch, lim, epsy, floor, bottom, top,
                          D, inflow)[0]
            cl = (f - 1) * nx + i
            on_l = f > 0 and on[cl] == 1
            on_r = f < ny and on[cl + nx] == 1
            if on_l:
                ydot[NF * cl] -= F / dy
            if on_r:
                ydot[NF * (cl + nx)] += F / dy
            o, q = _edge_out(F, f, ny, bottom, top, on_l, on_r, first, last)
            qout += o * dx
            qin += q * dx
    total = 0.0
    for j in range(ny):
        for i in range(nx):
            c = j * nx + i
            if on[c] != 1:
                continue
            E = cell_exchange2d(j, i, Re, Se, px, py, ex, vel, slope, dx, dy, vhx, vhy,
                                thermo)[0]
            dR = -phi * E
            dS = E
            if has_sr:
                dR += sR[c]
                total += sR[c]
            if has_ss:
                dS += sS[c]
                total += sS[c]
            ydot[NF * c] += dR
            ydot[NF * c + 1] = dS
    ydot[NF * N] = qout
    ydot[NF * N + 1] = qin
    ydot[NF * N + 2] = total * dx * dy


@jit(inline="always")
def _put(values, T, nb, c, a, b, axis, k, val):
    t = T[a, b, axis, k + 2]
    if t >= 0:
        values[c * nb + t] += val


@jit(inline="never")
def surface_jacobian(y, values, nb, fw, iw, Re, Se, S_ref, on, T, px, py, rules):
    """The Jacobian blocks of every cell (:class:`discretisation.sparsity2d.
    SurfaceJacobianAssembler`, block numbers in ``T[a, b, axis, k + 2]``) written into
    ``values`` (``nb`` per cell; zeroed here); the rows of cells off the table stay 0."""
    nx, ny = iw[I_NX], iw[I_NY]
    ex, vel, sch, lim, slope = iw[I_EX], iw[I_VEL], iw[I_SCH], iw[I_LIM], iw[I_SLOPE]
    left, right, bottom, top = iw[I_LEFT], iw[I_RIGHT], iw[I_BOTTOM], iw[I_TOP]
    thermo = iw[I_THERMO] == 1
    dx, dy, epsx, epsy = fw[F_DX], fw[F_DY], fw[F_EPSX], fw[F_EPSY]
    floor, phi, D, inflow = fw[F_FLOOR], fw[F_PHI], fw[F_D], fw[F_INFLOW]
    vhx, vhy = fw[F_VHX], fw[F_VHY]
    _extend(y, Re, Se, S_ref, nx, ny, rules)
    for k in range(nb * nx * ny):
        values[k] = 0.0
    for axis in range(2):
        n, m = (nx, ny) if axis == 0 else (ny, nx)
        d = dx if axis == 0 else dy
        step = 1 if axis == 0 else nx
        for line in range(m):
            if axis == 0:
                Rl, Sl = Re[line + G], Se[line + G]
                base = line * nx
                lo, hi, p, eps = left, right, px, epsx
            else:
                Rl, Sl = Re[:, line + G], Se[:, line + G]
                base = line
                lo, hi, p, eps = bottom, top, py, epsy
            for f in range(n + 1):
                _, dFR, dFS = line_flux(Rl, Sl, f, n, d, p, vel, sch, lim, eps, floor, lo,
                                        hi, D, inflow)
                if f > 0:                      # the cell before the face: -F / d
                    c = base + (f - 1) * step
                    if on[c] == 1:
                        for q in range(4):
                            _put(values, T, nb, c, 0, 0, axis, q - 1, -dFR[q] / d)
                            _put(values, T, nb, c, 0, 1, axis, q - 1, -dFS[q] / d)
                if f < n:                      # the cell after it: +F / d
                    c = base + f * step
                    if on[c] == 1:
                        for q in range(4):
                            _put(values, T, nb, c, 0, 0, axis, q - 2, dFR[q] / d)
                            _put(values, T, nb, c, 0, 1, axis, q - 2, dFS[q] / d)
    for j in range(ny):
        for i in range(nx):
            c = j * nx + i
            if on[c] != 1:
                continue
            _, eR, eS, _, _ = cell_exchange2d(j, i, Re, Se, px, py, ex, vel, slope, dx, dy,
                                              vhx, vhy, thermo)
            for a in range(2):
                w = -phi if a == 0 else 1.0
                _put(values, T, nb, c, a, 0, 0, 0, w * eR)
                _put(values, T, nb, c, a, 1, 0, -1, w * eS[0])
                _put(values, T, nb, c, a, 1, 0, 0, w * eS[1])
                _put(values, T, nb, c, a, 1, 0, 1, w * eS[2])
                _put(values, T, nb, c, a, 1, 1, -1, w * eS[3])
                _put(values, T, nb, c, a, 1, 1, 1, w * eS[4])


@jit(inline="never")
def out_faces(on, iw, dx, dy, out):
    """The faces whose flux leaves the table (:func:`_edge_out`), written into the rows of
    ``out`` as ``(axis, line, face, weight)`` (``weight``: the sign times the face length);
    returns how many.  Called with ``out`` of 0 rows it only counts."""
    nx, ny = iw[I_NX], iw[I_NY]
    k = 0
    for axis in range(2):
        n, m = (nx, ny) if axis == 0 else (ny, nx)
        lo = iw[I_LEFT] if axis == 0 else iw[I_BOTTOM]
        hi = iw[I_RIGHT] if axis == 0 else iw[I_TOP]
        step = 1 if axis == 0 else nx
        length = dy if axis == 0 else dx
        for line in range(m):
            base = line * nx if axis == 0 else line
            first, last = on[base] == 1, on[base + (n - 1) * step] == 1
            for f in range(n + 1):
                on_l = f > 0 and on[base + (f - 1) * step] == 1
                on_r = f < n and on[base + f * step] == 1
                o = _edge_out(1.0, f, n, lo, hi, on_l, on_r, first, last)[0]
                if o != 0.0:
                    if k < out.shape[0]:
                        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = axis, line, f, o * length
                    k += 1
    return k


@jit(inline="never")
def outflow_jacobian(y, values, start, faces, fw, iw, Re, Se, S_ref, px, py, rules):
    """``dQ_out/dt`` by the cells its faces read (the rows of ``faces`` from
    :func:`out_faces`): ``values[start + (8 k + 4 b + m)]`` the partial of face ``k`` by
    field ``b`` of cell ``f - 2 + m`` of its line."""
    nx, ny = iw[I_NX], iw[I_NY]
    vel, sch, lim = iw[I_VEL], iw[I_SCH], iw[I_LIM]
    dx, dy, epsx, epsy = fw[F_DX], fw[F_DY], fw[F_EPSX], fw[F_EPSY]
    floor, D, inflow = fw[F_FLOOR], fw[F_D], fw[F_INFLOW]
    _extend(y, Re, Se, S_ref, nx, ny, rules)
    for k in range(faces.shape[0]):
        axis, line, f, w = int(faces[k, 0]), int(faces[k, 1]), int(faces[k, 2]), faces[k, 3]
        if axis == 0:
            _, dFR, dFS = line_flux(Re[line + G], Se[line + G], f, nx, dx, px, vel, sch,
                                    lim, epsx, floor, iw[I_LEFT], iw[I_RIGHT], D, inflow)
        else:
            _, dFR, dFS = line_flux(Re[:, line + G], Se[:, line + G], f, ny, dy, py, vel,
                                    sch, lim, epsy, floor, iw[I_BOTTOM], iw[I_TOP], D,
                                    inflow)
        for m in range(4):
            values[start + 8 * k + m] = w * dFR[m]
            values[start + 8 * k + 4 + m] = w * dFS[m]


@jit(inline="never")
def surface_diagnostics(y, vx, vy, E, fw, iw, Re, Se, S_ref, on, px, py, rules):
    """Velocity ``(v_x, v_y)`` at cell centres and the exchange ``E = dS/dt`` (without
    sources; 0 off the table)."""
    nx, ny = iw[I_NX], iw[I_NY]
    ex, vel, slope = iw[I_EX], iw[I_VEL], iw[I_SLOPE]
    dx, dy, vhx, vhy = fw[F_DX], fw[F_DY], fw[F_VHX], fw[F_VHY]
    _extend(y, Re, Se, S_ref, nx, ny, rules)
    for j in range(ny):
        for i in range(nx):
            c = j * nx + i
            e, _, _, a, b = cell_exchange2d(j, i, Re, Se, px, py, ex, vel, slope, dx, dy,
                                            vhx, vhy, iw[I_THERMO] == 1)
            on_c = on[c] == 1
            E[c] = e if on_c else 0.0
            vx[c] = a if on_c else 0.0
            vy[c] = b if on_c else 0.0


__all__ = ["surface_rhs", "surface_jacobian", "surface_diagnostics", "out_faces",
           "outflow_jacobian", "line_flux",
           "cell_exchange2d", "EDGE_KINDS", "G", "NF"]
