"""The compiled cell loops of the model on a surface: right-hand side, Jacobian blocks
and diagnostics on a :class:`~bcre_mol.discretisation.grid.SurfaceGrid`.

Finite volumes on cells ``(i, j)`` of widths ``dx``, ``dy`` (``docs/model.md``,
"Surfaces")::

    dR/dt = (F_{i} - F_{i+1}) / dx + (G_{j} - G_{j+1}) / dy - phi E + s^R   (eq. MC in 2-D)
    dS/dt = E + s^S

``F`` (``x`` faces) and ``G`` (``y`` faces) are the 1-D face flux of
:func:`bcre_mol.models.line.kernels.face_flux` applied along each row and each column: the velocity
law at the face from face differences (``descent``: ``v_n = -mu dh/dn``; ``constant``:
``v`` on ``x`` faces, ``v_y`` on ``y`` faces), the rolling state upwinded by the sign of
the face velocity (``upwind1`` or MUSCL along the axis), ``-D dR/dn`` for ``rolling =
"bcre"``.  No stencil is written here: rows and columns of the ghosted arrays are the
lines the 1-D stencils read, and the ghost cells of each axis come from the one ghost
builder (:func:`bcre_mol.discretisation.ghost.fill_ghosts`).

The exchange ``E`` is the 1-D law (:func:`bcre_mol.laws.exchange.exchange_rate`) with its local
quantities in their 2-D form:

* ``|dS/dx|`` becomes ``|grad S| = sqrt(g_x^2 + g_y^2)`` with ``g_x``, ``g_y`` the monotone
  Godunov forms of each axis (Rouy-Tourin; ``numerics.slope = "central"``: the modulus
  of the central differences; ``"eno2"``: the Godunov form with the second-order ENO
  one-sided differences ``p^- = D^- S + dx/2 minmod(D^-D^+ S_i, D^-D^+ S_{i-1})``,
  ``p^+ = D^+ S - dx/2 minmod(D^-D^+ S_i, D^-D^+ S_{i+1})`` of Osher and Shu 1991, as in
  the Godunov Hamiltonians of Jiang and Peng 2000, which read two cells each way);
* ``d2S/dx2`` becomes the Laplacian (the sum of the axes' central second differences);
* ``dS/dx`` (``bcre``, ``boutreux``) becomes the slope along the flow ``v_hat . grad S``:
  ``-|grad S|`` for ``descent`` (the flow runs down the steepest slope), and for the
  constant vector ``(v, v_y)`` the sum of ``v_hat_k`` times the forward difference along
  axis ``k`` where ``v_hat_k >= 0``, the backward one where it is negative (upwind for the
  Hamilton-Jacobi equation of ``S``, whose characteristics run against the flow; with
  ``eno2`` the ENO2 ``p^+`` and ``p^-``: every one-sided difference of a run is of the
  same order);
* ``v`` (``thermodynamic``) becomes the speed ``|v|`` at the cell, from the law along each
  axis with the cell differences of the slope stencil.

With data independent of ``y`` and ``v > 0`` each of these is the 1-D quantity, bit for
bit in the fluxes: rows reproduce the 1-D system.

Tables (``grid.table``): cells off the table keep ``dR/dt = dS/dt = 0`` (``R = 0``, ``S``
at the rim value): a flux into one leaves the domain and is counted in ``Q_out``.  No
stencil reads their stored values: the rim is an ``outflow`` edge with the static phase
``fixed`` at the rim value, on the face between the last table cell and the first off
it.  Every stencil reads a *window* (:func:`window`): the values at the cells it spans,
seen from a table cell, with a cell beyond an end of that cell's run of table cells
(along the line) replaced by the ghost cell of that end, by the ghost builder's rules
(:func:`resolve`): the rim's, or the domain edge's where the run reaches it.  The
right-hand side, the Jacobian (a partial by a ghost value goes to the cells the ghost
is made of, with the rule's weights), the ``Q_out`` row and the diagnostics read the
same windows, so a rim on a cell face gives the numbers of a domain edge there, bit for
bit.  A run shorter than a stencil's reach (one cell) has the rule applied again at its
other end (the mirror of the mirror).

Boundary edges: ``wall`` no flux, ``inflow`` the flux ``inflow_flux`` per unit length
into the domain, ``outflow`` and ``periodic`` the face stencil on the ghost cells.

The Jacobian kernel writes, for each cell, the partials of its two equations with
respect to the cross of cells it reads (:class:`bcre_mol.discretisation.sparsity2d.
SurfaceJacobianAssembler`), and :func:`outflow_jacobian` the row of ``Q_out`` (the
partials of the faces that leave the table): with the exact row the mass balance holds
to round-off through CVODE's Newton iterations, as on a line.
"""
from __future__ import annotations

import math

import numpy as np

from bcre_mol.discretisation.boundaries import (INFLOW, INFLOW_DOWN, INFLOW_UP, INTERIOR_HIGH,
                                                INTERIOR_LOW, NO_FLUX, OUTFLOW, PERIODIC,
                                                edge_face)
from bcre_mol.discretisation.ghost import fill_ghosts
from bcre_mol.discretisation.jit import jit
from bcre_mol.discretisation.reconstruction import MUSCL, cell_slope
from bcre_mol.discretisation.stencils import SLOPES, second, slope_abs, slope_difference
from bcre_mol.discretisation.workspace import Slots

from bcre_mol.laws.exchange import exchange_rate
from bcre_mol.models.line.kernels import face_flux
from bcre_mol.laws.velocity import DESCENT, velocity

G = 2                       # ghost cells per side along each axis
NF = 2                      # fields per cell: R, s

#: ``numerics.slope`` as the kernels read it (:data:`~bcre_mol.discretisation.stencils.
#: SLOPES`): the ENO2 stencils read two cells each way
SLOPE_ENO2 = SLOPES.index("eno2")

#: the int work array ``iw``: the cells along each axis, the law numbers, reconstruction,
#: limiter and slope stencil, the boundary kinds of the four edges, whether the exchange
#: reads the cell velocity and which sources there are
IW = Slots(start=0, slots=(
    ("nx", 1), ("ny", 1),
    ("exchange", 1), ("velocity", 1), ("scheme", 1), ("limiter", 1), ("slope", 1),
    ("left", 1), ("right", 1), ("bottom", 1), ("top", 1),
    ("thermodynamic", 1), ("source_R", 1), ("source_S", 1),
))
I_NX, I_NY = IW["nx"], IW["ny"]
I_EX, I_VEL, I_SCH, I_LIM = IW["exchange"], IW["velocity"], IW["scheme"], IW["limiter"]
I_SLOPE = IW["slope"]
I_LEFT, I_RIGHT, I_BOTTOM, I_TOP = IW["left"], IW["right"], IW["bottom"], IW["top"]
I_THERMO, I_SR, I_SS = IW["thermodynamic"], IW["source_R"], IW["source_S"]
NI = IW.size
#: the float work array ``fw``: the cell widths, the smooth limiters' thresholds along
#: each axis, the positivity cap's floor, the exchange factor ``phi``, the diffusion ``D``,
#: the inflow flux and the direction ``v_hat`` of the constant velocity
FW = Slots(start=0, slots=(
    ("dx", 1), ("dy", 1), ("eps_x", 1), ("eps_y", 1), ("floor", 1), ("phi", 1), ("D", 1),
    ("inflow", 1), ("vhat_x", 1), ("vhat_y", 1),
))
F_DX, F_DY, F_EPSX, F_EPSY = FW["dx"], FW["dy"], FW["eps_x"], FW["eps_y"]
F_FLOOR, F_PHI, F_D, F_INFLOW = FW["floor"], FW["phi"], FW["D"], FW["inflow"]
F_VHX, F_VHY = FW["vhat_x"], FW["vhat_y"]
NFW = FW.size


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


# the ends of a run of table cells along a line (:func:`table_runs`)
DOMAIN, RIM, FAR = 0, 1, 2
REACH = G + 1               # how far along a line a run's ends are looked for
W = 2                       # terms per ghost rule (``linear`` has two)
STACK = 16                  # the rule resolution's stack (depth <= 3, W terms each)


@jit(inline="never")
def table_runs(on, iw, runs):
    """For every cell on the table and each axis, the ends of the run of table cells of
    its line that holds it, looked for up to :data:`REACH` cells away:
    ``runs[axis, c] = (s, kind_s, e, kind_e)``, the distances back to the first and on to
    the last cell of the run and what lies beyond them: ``RIM`` (a cell off the table),
    ``DOMAIN`` (the domain's edge; never on a periodic axis, where the run goes on through
    the periodic neighbour) or ``FAR`` (nothing within reach)."""
    nx, ny = iw[I_NX], iw[I_NY]
    for axis in range(2):
        n, m = (nx, ny) if axis == 0 else (ny, nx)
        step = 1 if axis == 0 else nx
        periodic = iw[I_LEFT if axis == 0 else I_BOTTOM] == PERIODIC
        for line in range(m):
            base = line * nx if axis == 0 else line
            for r in range(n):
                c = base + r * step
                if on[c] != 1:
                    continue
                for side in range(2):
                    sgn = -1 if side == 0 else 1
                    dist, kind = REACH, FAR
                    for k in range(1, REACH + 1):
                        q = r + sgn * k
                        if (q < 0 or q >= n) and not periodic:
                            dist, kind = k - 1, DOMAIN
                            break
                        if on[base + (q % n) * step] != 1:
                            dist, kind = k - 1, RIM
                            break
                    runs[axis, c, 2 * side] = dist
                    runs[axis, c, 2 * side + 1] = kind


@jit(inline="always")
def resolve(q, s, ks, e, ke, axis, field, c, nrim, edge, work, out_q, out_w):
    """The value a stencil reads at position ``q`` of a line, for a cell of the run
    ``s .. e`` (:func:`table_runs`), as ``const + sum_t out_w[t] u[out_q[t]]`` over
    positions of the run (periodic ghost positions included): returns ``(count,
    const)``.

    A position beyond an end of the run is that end's ghost cell: the domain's ghost rule
    (``DOMAIN``) or the table rim's (``RIM``: the ghosts of an ``outflow`` edge with the
    static phase ``fixed`` at the rim value), ``edge = (m, w, const)`` indexed ``[axis,
    field, kind, side, k - 1]`` for ghost ``k`` outward (:meth:`bcre_mol.models.surface.system.
    SurfaceSystem.edge_rules`: inward offsets from the end and weights of the rule's
    terms, and its constant).  A term beyond the run's other end (a run shorter than the
    stencil) is resolved again at that end: the mirror of the mirror.

    The static phase's first ghost beyond a ``RIM`` end is the ghost-fluid value of
    the true rim (:mod:`bcre_mol.discretisation.cutcells`): ``const + w S_end`` with
    ``(w, const) = edge[4][edge[3][axis, c, side]]`` of the stencil's cell ``c`` (a row
    of the distinct rim rows, by the cell's index into them), which puts the
    rim value at the rim's crossing of the line instead of on the face (``(-1, 2
    S_rim)`` there: the rule of the table).  With ``nrim = 2`` (the cell stencils, whose
    ENO2 differences read two cells each way) the second ghost is the ghost-fluid value
    too: ``const2 + w2 S_{end-1}``, ``(w2, const2) = edge[4][edge[3][axis, c, side], 2:]`` (the
    line through the cell before the end and the rim value at the crossing, read two
    cells beyond the end: :func:`~bcre_mol.discretisation.cutcells.
    second_ghost_weights`; ``(-1, 2 S_rim)`` on the face: the table's mirror again).  The
    face stencils (``nrim = 1``) read the table's rule there."""
    rm, rw, rc, rim_index, rim = edge[0], edge[1], edge[2], edge[3], edge[4]
    stack_q, stack_w = work[0], work[1]
    stack_q[0] = q
    stack_w[0] = 1.0
    top = 1
    count = 0
    const = 0.0
    while top > 0:
        top -= 1
        p, a = stack_q[top], stack_w[top]
        if p < s:
            side, k, end, sgn, kind = 0, s - p, s, 1, ks
        elif p > e:
            side, k, end, sgn, kind = 1, p - e, e, -1, ke
        else:
            out_q[count] = p
            out_w[count] = a
            count += 1
            continue
        if kind == RIM and field == 1 and k == 1:    # the ghost-fluid rim value
            row = rim_index[axis, c, side]
            const += a * rim[row, 1]
            stack_q[top] = end
            stack_w[top] = a * rim[row, 0]
            top += 1
            continue
        if kind == RIM and field == 1 and k == 2 and nrim == 2:   # and the second one
            row = rim_index[axis, c, side]
            const += a * rim[row, 3]
            stack_q[top] = end + sgn
            stack_w[top] = a * rim[row, 2]
            top += 1
            continue
        const += a * rc[axis, field, kind, side, k - 1]
        for t in range(W - 1, -1, -1):           # pushed backwards: resolved in order
            wt = rw[axis, field, kind, side, k - 1, t]
            if wt != 0.0:
                stack_q[top] = end + sgn * rm[axis, field, kind, side, k - 1, t]
                stack_w[top] = a * wt
                top += 1
    return count, const


@jit(inline="always")
def window(line, r, c, first, size, axis, field, slot, nrim, runs, edge, work):
    """Fill row ``slot`` of the window arrays of ``work`` (:func:`work_arrays`) with the
    values of ``line`` (a ghosted row or column, field ``field``) that a stencil of cell
    ``r`` of the line (state index ``c``, on the table) reads at positions ``first ..
    first + size - 1``, each by :func:`resolve`, and with the positions and weights each
    value is made of (the Jacobian folds a partial by the value onto them).  ``nrim``:
    the ghosts of the static phase beyond the rim that are ghost-fluid values
    (:func:`resolve`)."""
    s = r - runs[axis, c, 0]
    ks = runs[axis, c, 1]
    e = r + runs[axis, c, 2]
    ke = runs[axis, c, 3]
    vals, out_q, out_w, out_n = work[2][slot], work[3][slot], work[4][slot], work[5][slot]
    if s <= first and first + size - 1 <= e:    # inside the run: the cells themselves
        for t in range(size):
            vals[t] = line[G + first + t]
            out_q[t, 0] = first + t
            out_w[t, 0] = 1.0
            out_n[t] = 1
        return
    for t in range(size):
        qt, wt = out_q[t], out_w[t]
        count, acc = resolve(first + t, s, ks, e, ke, axis, field, c, nrim, edge, work,
                             qt, wt)
        for u in range(count):
            acc += wt[u] * line[G + qt[u]]
        vals[t] = acc
        out_n[t] = count


@jit(inline="always")
def face_side(f, n, on, base, step, axis, runs):
    """The table cell beside face ``f`` of a line whose windows the face reads
    (:func:`fill_face_window`): ``f - 1`` if it is on the table, else ``f``.  Returns
    ``(r, c, inside)``: its position (-1 when neither is on the table), its state index
    and whether the four cells ``f-2 .. f+1`` are all in its run (then the line itself is
    the window)."""
    on_l = f > 0 and on[base + (f - 1) * step] == 1
    on_r = f < n and on[base + f * step] == 1
    if not (on_l or on_r):
        return -1, 0, False
    r = f - 1 if on_l else f
    c = base + r * step
    return r, c, runs[axis, c, 0] >= r - f + 2 and runs[axis, c, 2] >= f + 1 - r


@jit(inline="never")
def fill_face_window(Rl, Sl, r, c, f, axis, runs, edge, work):
    """The windows of face ``f`` of a line seen from its table cell ``r`` (state index
    ``c``, :func:`face_side`): :func:`window` of ``R`` into slot 0 and of ``S`` into
    slot 1, cells ``f-2 .. f+1`` (not inlined: the loops that call it run fastest
    without its code)."""
    window(Rl, r, c, f - 2, 4, axis, 0, 0, 1, runs, edge, work)
    window(Sl, r, c, f - 2, 4, axis, 1, 1, 1, runs, edge, work)


@jit(inline="always")
def cell_reach(slope):
    """How far along each axis the cell stencils of ``numerics.slope`` read: 2 for
    ``eno2``, else 1."""
    return 2 if slope == SLOPE_ENO2 else 1


@jit(inline="always")
def cell_inside(c, runs, reach):
    """Whether the cell stencils of cell ``c`` (on the table), reading ``reach`` cells
    each way (:func:`cell_reach`), read only cells of its runs (else they read
    :func:`fill_cell_windows`)."""
    return runs[0, c, 0] >= reach and runs[0, c, 2] >= reach and runs[1, c, 0] >= reach \
        and runs[1, c, 2] >= reach


@jit(inline="always")
def cell_values(Se, gj, gi):
    """The static phase the cell stencils of the cell at ``(gi, gj)`` of the ghosted
    array read when it is inside its runs (:func:`cell_inside`), in the order of
    :func:`fill_cell_windows`."""
    return (Se[gj, gi - 2], Se[gj, gi - 1], Se[gj, gi], Se[gj, gi + 1], Se[gj, gi + 2],
            Se[gj - 2, gi], Se[gj - 1, gi], Se[gj + 1, gi], Se[gj + 2, gi])


@jit(inline="never")
def fill_cell_windows(j, i, c, Se, runs, edge, work, reach):
    """The static phase the cell stencils of cell ``(i, j)`` (state index ``c``, on the
    table) read, ``(S at x-2, x-1, c, x+1, x+2, y-2, y-1, y+1, y+2)``, from its
    :func:`window` along ``x`` (slot 2) and along ``y`` (slot 3), cells ``-reach ..
    reach`` (:func:`cell_reach`; with reach 1 the values two cells away are the cell's
    own, read by no stencil; with reach 2 the static phase two cells beyond the rim is
    its second ghost-fluid value, ``nrim = 2`` of :func:`resolve`).  Not inlined, as
    :func:`fill_face_window`."""
    window(Se[j + G], i, c, i - reach, 2 * reach + 1, 0, 1, 2, 2, runs, edge, work)
    window(Se[:, i + G], j, c, j - reach, 2 * reach + 1, 1, 1, 3, 2, runs, edge, work)
    wx, wy = work[2][2], work[2][3]
    if reach == 2:
        return wx[0], wx[1], wx[2], wx[3], wx[4], wy[0], wy[1], wy[3], wy[4]
    return wx[1], wx[0], wx[1], wx[2], wx[1], wx[1], wy[0], wy[2], wx[1]


def work_arrays():
    """The scratch of the windows, allocated once per system: the resolution's stack,
    then per slot (``R`` and ``S`` of a face, ``S`` of a cell along ``x`` and ``y``) the
    values (four of a face, up to five of a cell), their terms' positions and weights,
    and their counts; last the values of an interior ``y`` face (:func:`column_values`)."""
    return (np.empty(STACK, np.int64), np.empty(STACK), np.empty((4, 5)),
            np.empty((4, 5, STACK), np.int64), np.empty((4, 5, STACK)),
            np.empty((4, 5), np.int64), np.empty((2, 4)))


@jit(inline="always")
def line_flux(wR, wS, o, f, n, d, p, vel, sch, lim, eps, floor, lo, hi, D, inflow):
    """Flux through face ``f`` of a line of ``n`` cells from the values the face reads at
    cells ``f-2 .. f+1``, ``wR[o:o + 4]``, ``wS[o:o + 4]`` (its window,
    :func:`fill_face_window`, or the ghosted line itself with ``o = G + f - 2``), with its
    partials by those four values: the 1-D face flux, or the edge's own flux at a
    ``wall`` or ``inflow`` edge (positive along the axis)."""
    z4 = (0.0, 0.0, 0.0, 0.0)
    edge = edge_face(f, n, lo, hi)
    if edge == NO_FLUX:
        return 0.0, z4, z4
    if edge == INFLOW_UP:
        return inflow, z4, z4
    if edge == INFLOW_DOWN:
        return -inflow, z4, z4
    sl = cell_slope(sch, lim, eps, floor, wR[o], wR[o + 1], wR[o + 2])
    sr = cell_slope(sch, lim, eps, floor, wR[o + 1], wR[o + 2], wR[o + 3])
    # face o + 2 - G of the 1-D kernel on these arrays, as an interior face: the stencil
    return face_flux(o + 2 - G, wR, wS, p, sl, sr, vel, sch, INTERIOR_LOW, INTERIOR_HIGH, n, d,
                     D, inflow)


@jit(inline="always")
def _axis_partials(w, k0, k1, k2, k3, k4):
    """The partials ``(k0 .. k4)`` of a quantity by the ``x`` window (``w = 0``) or the
    ``y`` window (``w = 1``) of a cell as the nine partials of :func:`cell_exchange2d`
    (``x-2, x-1, c, x+1, x+2, y-2, y-1, y+1, y+2``)."""
    if w == 0:
        return (k0, k1, k2, k3, k4, 0.0, 0.0, 0.0, 0.0)
    return (0.0, 0.0, k2, 0.0, 0.0, k0, k1, k3, k4)


@jit(inline="always")
def _axes_sum(a, ka, b, kb):
    """``a ka + b kb`` of two nine-partial tuples (:func:`_axis_partials`)."""
    return (a * ka[0] + b * kb[0], a * ka[1] + b * kb[1], a * ka[2] + b * kb[2],
            a * ka[3] + b * kb[3], a * ka[4] + b * kb[4], a * ka[5] + b * kb[5],
            a * ka[6] + b * kb[6], a * ka[7] + b * kb[7], a * ka[8] + b * kb[8])


@jit(inline="always")
def cell_exchange2d(r0, sw, px, py, ex, vel, slope, dx, dy, vhx, vhy, thermo):
    """Exchange ``E`` at a cell of rolling value ``r0`` with its partials, and the cell
    velocity, from the static phase its stencils read, ``sw = (S at x-2, x-1, c, x+1,
    x+2, y-2, y-1, y+1, y+2)`` (:func:`fill_cell_windows`; the values two cells away
    are read by ``numerics.slope = "eno2"`` alone)::

        (E, dE/dR_c, (dE/dS at the nine cells of sw), v_x, v_y)

    ``|grad S| = sqrt(g_x^2 + g_y^2)`` with ``g_x``, ``g_y`` the slope stencil's
    ``|dS/dx|`` (:func:`bcre_mol.discretisation.stencils.slope_abs`: Godunov, central or
    ENO2 Godunov), the one-sided differences of the slope along the flow and of the
    cell velocity by the same stencil (:func:`~bcre_mol.discretisation.stencils.
    slope_difference`).
    """
    sxmm, sxm, s0, sxp, sxpp, symm, sym, syp, sypp = sw
    ax, ax0, ax1, ax2, ax3, ax4 = slope_abs(slope, sxmm, sxm, s0, sxp, sxpp, dx)
    ay, ay0, ay1, ay2, ay3, ay4 = slope_abs(slope, symm, sym, s0, syp, sypp, dy)
    dSx, fx0, fx1, fx2, fx3, fx4 = slope_difference(slope, True, sxmm, sxm, s0, sxp, sxpp,
                                                    dx)
    dSy, fy0, fy1, fy2, fy3, fy4 = slope_difference(slope, True, symm, sym, s0, syp, sypp,
                                                    dy)
    ax_p = _axis_partials(0, ax0, ax1, ax2, ax3, ax4)
    ay_p = _axis_partials(1, ay0, ay1, ay2, ay3, ay4)
    # |grad S| (Rouy-Tourin, or its ENO2 form)
    gsq = ax * ax + ay * ay
    if gsq > 0.0:
        gn = math.sqrt(gsq)
        cx, cy = ax / gn, ay / gn
    else:
        gn, cx, cy = 0.0, 0.0, 0.0
    g_p = _axes_sum(cx, ax_p, cy, ay_p)
    lx, lx0, lx1, lx2 = second(sxm, s0, sxp, dx)
    ly, ly0, ly1, ly2 = second(sym, s0, syp, dy)
    lap = lx + ly
    l_p = _axes_sum(1.0, _axis_partials(0, 0.0, lx0, lx1, lx2, 0.0), 1.0,
                    _axis_partials(1, 0.0, ly0, ly1, ly2, 0.0))
    # the slope along the flow: upwind for the Hamilton-Jacobi equation of S (module doc)
    if vel == DESCENT:
        fs = -gn
        f_p = _axes_sum(-1.0, g_p, 0.0, g_p)
    else:
        qx, qx0, qx1, qx2, qx3, qx4 = slope_difference(slope, vhx >= 0.0, sxmm, sxm, s0,
                                                       sxp, sxpp, dx)
        qy, qy0, qy1, qy2, qy3, qy4 = slope_difference(slope, vhy >= 0.0, symm, sym, s0,
                                                       syp, sypp, dy)
        fs = vhx * qx + vhy * qy
        f_p = _axes_sum(vhx, _axis_partials(0, qx0, qx1, qx2, qx3, qx4), vhy,
                        _axis_partials(1, qy0, qy1, qy2, qy3, qy4))
    # the cell velocity (constant and descent read only the slope of h)
    vx, dvx = velocity(vel, px, r0, 0.0, dSx / px.rho_s, ax, lx)
    vy, dvy = velocity(vel, py, r0, 0.0, dSy / py.rho_s, ay, ly)
    speed = 0.0
    s_p = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if thermo:
        ssq = vx * vx + vy * vy
        if ssq > 0.0:
            speed = math.sqrt(ssq)
            hx = vx / speed * dvx[2] / px.rho_s
            hy = vy / speed * dvy[2] / py.rho_s
            s_p = _axes_sum(hx, _axis_partials(0, fx0, fx1, fx2, fx3, fx4), hy,
                            _axis_partials(1, fy0, fy1, fy2, fy3, fy4))
    E, dE = exchange_rate(ex, px, r0, fs, gn, lap, speed)
    a, b, c, d = dE[1], dE[2], dE[3], dE[4]
    dS = (a * f_p[0] + b * g_p[0] + c * l_p[0] + d * s_p[0],
          a * f_p[1] + b * g_p[1] + c * l_p[1] + d * s_p[1],
          a * f_p[2] + b * g_p[2] + c * l_p[2] + d * s_p[2],
          a * f_p[3] + b * g_p[3] + c * l_p[3] + d * s_p[3],
          a * f_p[4] + b * g_p[4] + c * l_p[4] + d * s_p[4],
          a * f_p[5] + b * g_p[5] + c * l_p[5] + d * s_p[5],
          a * f_p[6] + b * g_p[6] + c * l_p[6] + d * s_p[6],
          a * f_p[7] + b * g_p[7] + c * l_p[7] + d * s_p[7],
          a * f_p[8] + b * g_p[8] + c * l_p[8] + d * s_p[8])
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


# the path each face and cell takes (:func:`stencil_plan`)
SKIP, FAST, GENERAL = 0, 1, 2


@jit(inline="never")
def stencil_plan(on, iw, runs, fx, fy, fc):
    """Which path each face and cell of the loops takes: ``fx[j, f]`` for face ``f`` of
    row ``j`` (the ``x`` faces), ``fy[f, i]`` for face ``f`` of column ``i`` (the ``y``
    faces, stored face row by face row: the loops run in memory order), ``fc[c]`` for
    cell ``c``.  :data:`SKIP`: no table cell beside the face, or the cell is off the
    table; :data:`FAST`: an interior face (not a domain edge) whose four cells ``f-2 ..
    f+1`` lie in the run of its cells (:func:`face_side`), or a cell whose cell stencils
    read only cells of its runs (:func:`cell_inside` at the reach of ``numerics.slope``,
    :func:`cell_reach`): the stencil reads the ghosted
    arrays themselves; :data:`GENERAL`: the rest (rim, domain edges), read through the
    windows of :func:`resolve`."""
    nx, ny = iw[I_NX], iw[I_NY]
    for j in range(ny):
        for f in range(nx + 1):
            r, _, inside = face_side(f, nx, on, j * nx, 1, 0, runs)
            fx[j, f] = SKIP if r < 0 else (FAST if inside and 0 < f < nx else GENERAL)
    for f in range(ny + 1):
        for i in range(nx):
            r, _, inside = face_side(f, ny, on, i, nx, 1, runs)
            fy[f, i] = SKIP if r < 0 else (FAST if inside and 0 < f < ny else GENERAL)
    reach = cell_reach(iw[I_SLOPE])
    for c in range(nx * ny):
        fc[c] = SKIP if on[c] != 1 else (FAST if cell_inside(c, runs, reach) else GENERAL)


def plan_arrays(on, iw, runs):
    """The arrays of :func:`stencil_plan` for a grid, filled, and the scratch of the
    per-column sums of what leaves and enters through the ``y`` faces and of the cells'
    slopes along ``x`` and ``y`` (:func:`cell_slopes`)."""
    nx, ny = int(iw[I_NX]), int(iw[I_NY])
    fx = np.zeros((ny, nx + 1), np.int8)
    fy = np.zeros((ny + 1, nx), np.int8)
    fc = np.zeros(nx * ny, np.int8)
    stencil_plan(on, iw, runs, fx, fy, fc)
    return fx, fy, fc, np.zeros((2, nx)), np.zeros((2, nx * ny))


@jit(inline="always")
def _axis_settings(axis, fw, iw):
    """``(n, d, length, lo, hi, eps)`` of the lines along ``axis``."""
    if axis == 0:
        return (iw[I_NX], fw[F_DX], fw[F_DY], iw[I_LEFT], iw[I_RIGHT], fw[F_EPSX])
    return (iw[I_NY], fw[F_DY], fw[F_DX], iw[I_BOTTOM], iw[I_TOP], fw[F_EPSY])


@jit(inline="never")
def general_face(Rl, Sl, base, step, axis, f, ydot, fw, iw, on, p, runs, edge, work):
    """Add the flux through face ``f`` of a line (a ghosted row or column, first cell
    ``base``, ``step`` between its cells), read through its windows
    (:func:`fill_face_window`), to ``ydot``: ``-F / d`` to the cell before it, ``+F /
    d`` to the cell after it, where they are on the table; returns what left and what
    came in through it, ``(out, in)``, times the face's length."""
    vel, sch, lim = iw[I_VEL], iw[I_SCH], iw[I_LIM]
    floor, D, inflow = fw[F_FLOOR], fw[F_D], fw[F_INFLOW]
    n, d, length, lo, hi, eps = _axis_settings(axis, fw, iw)
    r, c, _ = face_side(f, n, on, base, step, axis, runs)
    fill_face_window(Rl, Sl, r, c, f, axis, runs, edge, work)
    F = line_flux(work[2][0], work[2][1], 0, f, n, d, p, vel, sch, lim, eps, floor, lo,
                  hi, D, inflow)[0]
    cl = base + (f - 1) * step
    on_l = f > 0 and on[cl] == 1
    on_r = f < n and on[cl + step] == 1
    if on_l:
        ydot[NF * cl] -= F / d
    if on_r:
        ydot[NF * (cl + step)] += F / d
    first, last = on[base] == 1, on[base + (n - 1) * step] == 1
    o, q = _edge_out(F, f, n, lo, hi, on_l, on_r, first, last)
    return o * length, q * length


@jit(inline="always")
def fast_flux(Rl, Sl, f, n, d, p, vel, sch, lim, eps, floor, D, inflow):
    """:func:`line_flux` of an interior face ``f`` (:data:`FAST`) read from the ghosted
    line itself."""
    return line_flux(Rl, Sl, G + f - 2, f, n, d, p, vel, sch, lim, eps, floor,
                     INTERIOR_LOW, INTERIOR_HIGH, D, inflow)


@jit(inline="always")
def _slope_rows(Re, nx, ny, sch, lim, epsx, epsy, floor, sx, sy):
    """The loop of :func:`cell_slopes` (inlined with constant ``sch``, ``lim``)."""
    for j in range(ny):
        gj = j + G
        for i in range(nx):
            gi = i + G
            r0 = Re[gj, gi]
            sx[j * nx + i] = cell_slope(sch, lim, epsx, floor, Re[gj, gi - 1], r0,
                                        Re[gj, gi + 1])[0]
            sy[j * nx + i] = cell_slope(sch, lim, epsy, floor, Re[gj - 1, gi], r0,
                                        Re[gj + 1, gi])[0]


@jit(inline="never")
def cell_slopes(Re, fw, iw, slopes):
    """The MUSCL slope of every cell along ``x`` and ``y``, ``slopes[axis, c]``
    (:func:`~bcre_mol.discretisation.reconstruction.cell_slope` of the cell and its two
    neighbours in the ghosted array): what the :data:`FAST` faces beside the cell read,
    computed once per cell instead of once per face (their cells' neighbours lie in
    the runs, so the ghosted array holds the values their windows would).  The loop is
    compiled once per limiter, with the limiter a constant (read at run time, its branch
    in the loop costs about a fifth of the right-hand side)."""
    nx, ny = iw[I_NX], iw[I_NY]
    sch, lim = iw[I_SCH], iw[I_LIM]
    floor, epsx, epsy = fw[F_FLOOR], fw[F_EPSX], fw[F_EPSY]
    sx, sy = slopes[0], slopes[1]
    if sch != MUSCL:
        sx[:] = 0.0
        sy[:] = 0.0
    elif lim == 0:
        _slope_rows(Re, nx, ny, MUSCL, 0, epsx, epsy, floor, sx, sy)
    elif lim == 1:
        _slope_rows(Re, nx, ny, MUSCL, 1, epsx, epsy, floor, sx, sy)
    elif lim == 2:
        _slope_rows(Re, nx, ny, MUSCL, 2, epsx, epsy, floor, sx, sy)
    elif lim == 3:
        _slope_rows(Re, nx, ny, MUSCL, 3, epsx, epsy, floor, sx, sy)
    elif lim == 4:
        _slope_rows(Re, nx, ny, MUSCL, 4, epsx, epsy, floor, sx, sy)
    else:
        _slope_rows(Re, nx, ny, MUSCL, lim, epsx, epsy, floor, sx, sy)


@jit(inline="always")
def fast_flux_value(Rl, Sl, o, sl, sr, n, d, p, vel, sch, D, inflow):
    """The flux of an interior face (:data:`FAST`) from ``Rl[o:o + 4]``, ``Sl[o:o + 4]``
    (cells ``f-2 .. f+1``) and the slopes of its two cells (:func:`cell_slopes`): the
    value of :func:`line_flux` there, without its partials."""
    z3 = 0.0
    return face_flux(o + 2 - G, Rl, Sl, p, (sl, z3, z3, z3), (sr, z3, z3, z3), vel, sch,
                     INTERIOR_LOW, INTERIOR_HIGH, n, d, D, inflow)[0]


@jit(inline="always")
def column_values(Re, Se, f, i, wR, wS):
    """Copy the cells ``f-2 .. f+1`` of column ``i`` of the ghosted arrays into ``wR``,
    ``wS`` (the values an interior ``y`` face reads; a copy, not a view of the column:
    a view made per face costs two reference counts each)."""
    for t in range(4):
        wR[t] = Re[f - 2 + t, i + G]
        wS[t] = Se[f - 2 + t, i + G]


@jit(inline="always")
def _rhs_loops(ydot, fw, iw, Re, Se, on, vol, sR, sS, px, py, runs, edge, work, plan, vel):
    """The face and cell loops of :func:`surface_rhs` (inlined with ``vel`` a constant
    where it is one); returns ``(Q_out, Q_in, Q_src)`` rates."""
    nx, ny = iw[I_NX], iw[I_NY]
    ex, sch, slope = iw[I_EX], iw[I_SCH], iw[I_SLOPE]
    thermo, has_sr, has_ss = iw[I_THERMO] == 1, iw[I_SR] == 1, iw[I_SS] == 1
    dx, dy = fw[F_DX], fw[F_DY]
    phi, D, inflow = fw[F_PHI], fw[F_D], fw[F_INFLOW]
    vhx, vhy = fw[F_VHX], fw[F_VHY]
    fx, fy, fc, colq, slopes = plan
    sx, sy = slopes[0], slopes[1]
    wR, wS = work[6][0], work[6][1]
    qout = 0.0
    qin = 0.0
    for j in range(ny):                       # x faces, row by row
        Rl, Sl = Re[j + G], Se[j + G]
        base = j * nx
        ro = 0.0
        ri = 0.0
        for f in range(nx + 1):
            kind = fx[j, f]
            if kind == FAST:
                cl = base + f - 1
                F = fast_flux_value(Rl, Sl, G + f - 2, sx[cl], sx[cl + 1], nx, dx, px,
                                    vel, sch, D, inflow)
                ydot[NF * cl] -= F / dx
                ydot[NF * cl + NF] += F / dx
            elif kind == GENERAL:
                o, q = general_face(Rl, Sl, base, 1, 0, f, ydot, fw, iw, on, px, runs,
                                    edge, work)
                ro += o
                ri += q
        qout += ro
        qin += ri
    for i in range(nx):
        colq[0, i] = 0.0
        colq[1, i] = 0.0
    for f in range(ny + 1):                   # y faces, face row by face row
        for i in range(nx):
            kind = fy[f, i]
            if kind == FAST:
                cl = (f - 1) * nx + i
                column_values(Re, Se, f + G, i, wR, wS)
                F = fast_flux_value(wR, wS, 0, sy[cl], sy[cl + nx], ny, dy, py, vel, sch,
                                    D, inflow)
                ydot[NF * cl] -= F / dy
                ydot[NF * (cl + nx)] += F / dy
            elif kind == GENERAL:
                o, q = general_face(Re[:, i + G], Se[:, i + G], i, nx, 1, f, ydot, fw, iw,
                                    on, py, runs, edge, work)
                colq[0, i] += o
                colq[1, i] += q
    for i in range(nx):                       # the columns' sums in column order
        qout += colq[0, i]
        qin += colq[1, i]
    total = 0.0
    reach = cell_reach(slope)
    for j in range(ny):
        for i in range(nx):
            c = j * nx + i
            kind = fc[c]
            if kind == SKIP:
                continue
            gj, gi = j + G, i + G
            if kind == FAST:
                sw = cell_values(Se, gj, gi)
            else:
                sw = fill_cell_windows(j, i, c, Se, runs, edge, work, reach)
            E = cell_exchange2d(Re[gj, gi], sw, px, py, ex, vel, slope, dx, dy, vhx, vhy,
                                thermo)[0]
            dR = -phi * E
            dS = E
            if has_sr:
                dR += sR[c]
                total += sR[c] * vol[0, c]
            if has_ss:
                dS += sS[c]
                total += sS[c] * vol[0, c]
            ydot[NF * c] = ydot[NF * c] * vol[1, c] + dR
            ydot[NF * c + 1] = dS
    return qout, qin, total * dx * dy


@jit(inline="never")
def surface_rhs(y, ydot, fw, iw, Re, Se, S_ref, on, vol, sR, sS, px, py, rules, runs,
                edge, work, plan):
    """``ydot = f(t, y)`` on a surface (module doc); ``y = [R_0, s_0, ..., Q_out, Q_in,
    Q_src]`` with cells row by row.  ``vol[0, c]`` is the share of ``dx dy`` that cell
    ``c`` holds (1 inside the table; its part of the table, with the cut cells merged
    into it, on the rim), ``vol[1, c]`` its inverse: the faces' fluxes into a cell are
    divided by its area, the sources count by it.

    Every loop runs in memory order: the ``x`` faces row by row, the ``y`` faces face row
    by face row (face ``f`` of every column: the faces between rows ``f - 1`` and
    ``f``), the cells row by row.  A face or cell takes the path of ``plan``
    (:func:`stencil_plan`): :data:`FAST` reads the ghosted arrays, :data:`GENERAL` calls
    :func:`general_face` or :func:`fill_cell_windows`.  Each cell receives its terms in
    the order of the faces along ``x``, then along ``y``; their sum is divided by its
    area (times ``vol[1, c]``, every path) before the exchange and the sources.  The
    loops are compiled twice, for ``descent`` and for the other velocity laws (the law
    read at run time in every face costs a tenth of the call)."""
    nx, ny = iw[I_NX], iw[I_NY]
    vel = iw[I_VEL]
    _extend(y, Re, Se, S_ref, nx, ny, rules)
    cell_slopes(Re, fw, iw, plan[4])
    N = nx * ny
    for k in range(NF * N):
        ydot[k] = 0.0
    if vel == DESCENT:
        qout, qin, qsrc = _rhs_loops(ydot, fw, iw, Re, Se, on, vol, sR, sS, px, py, runs,
                                     edge, work, plan, DESCENT)
    else:
        qout, qin, qsrc = _rhs_loops(ydot, fw, iw, Re, Se, on, vol, sR, sS, px, py, runs,
                                     edge, work, plan, vel)
    ydot[NF * N] = qout
    ydot[NF * N + 1] = qin
    ydot[NF * N + 2] = qsrc


@jit(inline="always")
def _put(values, T, nb, c, a, b, axis, k, val):
    t = T[a, b, axis, k + 2]
    if t >= 0:
        values[c * nb + t] += val


@jit(inline="always")
def _put_window(values, T, nb, c, pos, a, b, axis, slot, t, val, work):
    """``_put`` of the partial ``val`` by value ``t`` of window ``slot`` (:func:`window`)
    onto the cells that value is made of, for the equation of cell ``c`` at position
    ``pos`` of the line."""
    q, w = work[3][slot][t], work[4][slot][t]
    for u in range(work[5][slot][t]):
        k = q[u] - pos
        if -2 <= k <= 2:
            _put(values, T, nb, c, a, b, axis, k, val * w[u])


@jit(inline="never")
def general_face_jacobian(Rl, Sl, base, step, axis, f, values, T, nb, fw, iw, on, vol, p,
                          runs, edge, work):
    """The partials of the flux through face ``f`` of a line (as :func:`general_face`)
    in the rows of the cells beside it: ``-dF / (d V)`` before, ``+dF / (d V)`` after
    (``V = vol[0, c]`` the cell's area, :func:`surface_rhs`), each partial by a window
    value folded onto the cells it is made of (:func:`_put_window`)."""
    vel, sch, lim = iw[I_VEL], iw[I_SCH], iw[I_LIM]
    floor, D, inflow = fw[F_FLOOR], fw[F_D], fw[F_INFLOW]
    n, d, _, lo, hi, eps = _axis_settings(axis, fw, iw)
    r, c, _ = face_side(f, n, on, base, step, axis, runs)
    fill_face_window(Rl, Sl, r, c, f, axis, runs, edge, work)
    _, dFR, dFS = line_flux(work[2][0], work[2][1], 0, f, n, d, p, vel, sch, lim, eps,
                            floor, lo, hi, D, inflow)
    for side in range(2):                  # the cells before (-F / d), after (+F / d)
        pos = f - 1 + side
        if pos < 0 or pos >= n:
            continue
        c = base + pos * step
        if on[c] != 1:
            continue
        sgn = (1.0 / d if side == 1 else -1.0 / d) * vol[1, c]
        for q in range(4):
            _put_window(values, T, nb, c, pos, 0, 0, axis, 0, q, sgn * dFR[q], work)
            _put_window(values, T, nb, c, pos, 0, 1, axis, 1, q, sgn * dFS[q], work)


@jit(inline="always")
def _put_fast_face(values, T, nb, vol, base, step, axis, f, d, dFR, dFS):
    """The partials of a :data:`FAST` face's flux in the rows of the cells beside it
    (positions ``f - 1`` and ``f``; the four cells ``f-2 .. f+1`` are read directly),
    over the cells' areas as in :func:`general_face_jacobian`."""
    for side in range(2):
        pos = f - 1 + side
        c = base + pos * step
        sgn = (1.0 / d if side == 1 else -1.0 / d) * vol[1, c]
        for q in range(4):
            k = f - 2 + q - pos
            _put(values, T, nb, c, 0, 0, axis, k, sgn * dFR[q])
            _put(values, T, nb, c, 0, 1, axis, k, sgn * dFS[q])


@jit(inline="never")
def surface_jacobian(y, values, nb, fw, iw, Re, Se, S_ref, on, vol, T, px, py, rules,
                     runs, edge, work, plan):
    """The Jacobian blocks of every cell (:class:`bcre_mol.discretisation.sparsity2d.
    SurfaceJacobianAssembler`, block numbers in ``T[a, b, axis, k + 2]``) written into
    ``values`` (``nb`` per cell; zeroed here); the rows of cells off the table stay 0.
    The loops and paths of :func:`surface_rhs`; a partial by a value a window resolved
    (:func:`resolve`) goes to the cells it is made of, with the rule's weight."""
    nx, ny = iw[I_NX], iw[I_NY]
    ex, vel, sch, lim, slope = iw[I_EX], iw[I_VEL], iw[I_SCH], iw[I_LIM], iw[I_SLOPE]
    thermo = iw[I_THERMO] == 1
    dx, dy, epsx, epsy = fw[F_DX], fw[F_DY], fw[F_EPSX], fw[F_EPSY]
    floor, phi, D, inflow = fw[F_FLOOR], fw[F_PHI], fw[F_D], fw[F_INFLOW]
    vhx, vhy = fw[F_VHX], fw[F_VHY]
    fx, fy, fc = plan[0], plan[1], plan[2]
    wR, wS = work[6][0], work[6][1]
    _extend(y, Re, Se, S_ref, nx, ny, rules)
    for k in range(nb * nx * ny):
        values[k] = 0.0
    for j in range(ny):
        Rl, Sl = Re[j + G], Se[j + G]
        base = j * nx
        for f in range(nx + 1):
            kind = fx[j, f]
            if kind == FAST:
                _, dFR, dFS = fast_flux(Rl, Sl, f, nx, dx, px, vel, sch, lim, epsx, floor,
                                        D, inflow)
                _put_fast_face(values, T, nb, vol, base, 1, 0, f, dx, dFR, dFS)
            elif kind == GENERAL:
                general_face_jacobian(Rl, Sl, base, 1, 0, f, values, T, nb, fw, iw, on,
                                      vol, px, runs, edge, work)
    for f in range(ny + 1):
        for i in range(nx):
            kind = fy[f, i]
            if kind == FAST:
                column_values(Re, Se, f + G, i, wR, wS)
                _, dFR, dFS = line_flux(wR, wS, 0, f, ny, dy, py, vel, sch, lim, epsy,
                                        floor, INTERIOR_LOW, INTERIOR_HIGH, D, inflow)
                _put_fast_face(values, T, nb, vol, i, nx, 1, f, dy, dFR, dFS)
            elif kind == GENERAL:
                general_face_jacobian(Re[:, i + G], Se[:, i + G], i, nx, 1, f, values, T,
                                      nb, fw, iw, on, vol, py, runs, edge, work)
    reach = cell_reach(slope)
    for j in range(ny):
        for i in range(nx):
            c = j * nx + i
            kind = fc[c]
            if kind == SKIP:
                continue
            gj, gi = j + G, i + G
            if kind == FAST:
                sw = cell_values(Se, gj, gi)
            else:
                sw = fill_cell_windows(j, i, c, Se, runs, edge, work, reach)
            _, eR, eS, _, _ = cell_exchange2d(Re[gj, gi], sw, px, py, ex, vel, slope, dx, dy,
                                              vhx, vhy, thermo)
            for a in range(2):
                w = -phi if a == 0 else 1.0
                _put(values, T, nb, c, a, 0, 0, 0, w * eR)
                _put(values, T, nb, c, a, 1, 0, 0, w * eS[2])
                for t in range(2 * reach + 1):   # window value t: offset k = t - reach
                    k = t - reach
                    if k == 0:
                        continue
                    if kind == FAST:
                        _put(values, T, nb, c, a, 1, 0, k, w * eS[k + 2])
                        _put(values, T, nb, c, a, 1, 1, k, w * eS[7 + k if k < 0 else 6 + k])
                    else:
                        _put_window(values, T, nb, c, i, a, 1, 0, 2, t, w * eS[k + 2], work)
                        _put_window(values, T, nb, c, j, a, 1, 1, 3, t,
                                    w * eS[7 + k if k < 0 else 6 + k], work)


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
def outflow_jacobian(y, values, start, faces, fw, iw, Re, Se, S_ref, on, px, py, rules,
                     runs, edge, work):
    """``dQ_out/dt`` by the cells its faces read (the rows of ``faces`` from
    :func:`out_faces`): ``values[start + (8 k + 4 b + m)]`` the partial of face ``k`` by
    field ``b`` of cell ``f - 2 + m`` of its line (a value its window resolved folded
    onto the cells it is made of, as in :func:`surface_jacobian`)."""
    nx, ny = iw[I_NX], iw[I_NY]
    vel, sch, lim = iw[I_VEL], iw[I_SCH], iw[I_LIM]
    dx, dy, epsx, epsy = fw[F_DX], fw[F_DY], fw[F_EPSX], fw[F_EPSY]
    floor, D, inflow = fw[F_FLOOR], fw[F_D], fw[F_INFLOW]
    _extend(y, Re, Se, S_ref, nx, ny, rules)
    wR, wS = work[2][0], work[2][1]
    for k in range(faces.shape[0]):
        axis, line, f, w = int(faces[k, 0]), int(faces[k, 1]), int(faces[k, 2]), faces[k, 3]
        for m in range(8):
            values[start + 8 * k + m] = 0.0
        if axis == 0:
            n, step, base = nx, 1, line * nx
            lo, hi, d, p, eps = iw[I_LEFT], iw[I_RIGHT], dx, px, epsx
            Rl, Sl = Re[line + G], Se[line + G]
        else:
            n, step, base = ny, nx, line
            lo, hi, d, p, eps = iw[I_BOTTOM], iw[I_TOP], dy, py, epsy
            Rl, Sl = Re[:, line + G], Se[:, line + G]
        r, c, _ = face_side(f, n, on, base, step, axis, runs)
        if r < 0:
            continue
        fill_face_window(Rl, Sl, r, c, f, axis, runs, edge, work)
        _, dFR, dFS = line_flux(wR, wS, 0, f, n, d, p, vel, sch, lim, eps, floor, lo, hi, D,
                                inflow)
        for b in range(2):
            dF = dFR if b == 0 else dFS
            for q in range(4):
                pq, pw = work[3][b][q], work[4][b][q]
                for u in range(work[5][b][q]):
                    mm = pq[u] - (f - 2)
                    if 0 <= mm <= 3:
                        values[start + 8 * k + 4 * b + mm] += w * dF[q] * pw[u]


@jit(inline="never")
def surface_diagnostics(y, vx, vy, E, fw, iw, Re, Se, S_ref, on, px, py, rules, runs,
                        edge, work):
    """Velocity ``(v_x, v_y)`` at cell centres and the exchange ``E = dS/dt`` (without
    sources; 0 off the table)."""
    nx, ny = iw[I_NX], iw[I_NY]
    ex, vel, slope = iw[I_EX], iw[I_VEL], iw[I_SLOPE]
    dx, dy, vhx, vhy = fw[F_DX], fw[F_DY], fw[F_VHX], fw[F_VHY]
    _extend(y, Re, Se, S_ref, nx, ny, rules)
    for j in range(ny):
        for i in range(nx):
            c = j * nx + i
            E[c], vx[c], vy[c] = 0.0, 0.0, 0.0
            if on[c] != 1:
                continue
            sw = fill_cell_windows(j, i, c, Se, runs, edge, work, cell_reach(slope))
            E[c], _, _, vx[c], vy[c] = cell_exchange2d(
                Re[j + G, i + G], sw, px, py, ex, vel, slope, dx, dy, vhx, vhy,
                iw[I_THERMO] == 1)


__all__ = ["surface_rhs", "surface_jacobian", "surface_diagnostics", "out_faces",
           "outflow_jacobian", "line_flux", "table_runs", "resolve", "window",
           "face_side", "fill_face_window", "cell_inside", "cell_reach", "cell_values",
           "fill_cell_windows", "general_face", "general_face_jacobian", "stencil_plan",
           "plan_arrays", "cell_slopes", "SKIP", "FAST", "GENERAL", "work_arrays", "DOMAIN", "RIM", "FAR", "REACH",
           "W",
           "cell_exchange2d", "G", "NF", "SLOPE_ENO2"]
