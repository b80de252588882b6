"""Face reconstructions for upwind fluxes: ``upwind1``, limited-linear ``muscl`` and
``central``, each written once as a compiled scalar function with its partials.

MUSCL: in cell ``j`` the slope ``sigma_j = phi(u_j - u_{j-1}, u_{j+1} - u_j)``; the state
left of face ``j+1/2`` is ``u_j + sigma_j / 2`` and the state right of it
``u_{j+1} - sigma_{j+1} / 2``.  A limiter ``phi(a, b, eps)`` of the two one-sided
differences returns ``(sigma, dsigma/da, dsigma/db)``.

TVD limiters (Sweby's region; ``sigma = 0`` when ``a b <= 0``): ``minmod``, ``vanleer``,
``mc``, ``superbee``.  They are not differentiable at extrema, where ``a b`` changes
sign: an implicit integrator's Newton iteration and error test then see a kink in the
right-hand side every time an extremum crosses a cell.

Smooth limiter: ``vanalbada``, van Albada's slope with a threshold ``eps``::

    sigma = (a (b^2 + eps) + b (a^2 + eps)) / (a^2 + b^2 + 2 eps)

a rational function with a positive denominator, so it is differentiable everywhere.
Where ``a^2, b^2 >> eps`` it limits like a TVD limiter (``sigma -> 0`` beside a jump);
where ``a^2, b^2 << eps`` it is the unlimited centred slope ``(a + b) / 2``.  With
``eps = (K dx)^2`` smooth extrema, whose one-sided differences are ``O(dx^2)``, are not
clipped (second order, no kink), slopes below ``K`` are left alone on every grid, and
jumps (``O(1)`` differences) are limited on every grid.  (Venkatakrishnan's ``(K dx)^3``
limits ever more of a smooth profile as the grid is refined: measured, Newton's
iteration of the implicit integrator then fails where the bump moves many cells per
step, 1326 steps instead of 440 at ``10^5`` cells.)

``central``: both states at face ``j+1/2`` are the mean ``(u_j + u_{j+1}) / 2``, so the
upwind choice is void and the flux difference is the central ``D0`` of a constant-speed
flux: second order, not monotone (it oscillates at steep fronts), the same stencil as
the operator-splitting reference's advection.
"""
from __future__ import annotations

import numpy as np

from .jit import jit
from .stencils import face_view, minmod as minmod2

LIMITERS_TVD = ("minmod", "vanleer", "mc", "superbee")
LIMITERS_SMOOTH = ("vanalbada",)
LIMITER_NAMES = LIMITERS_TVD + LIMITERS_SMOOTH
SCHEMES = ("upwind1", "muscl", "central")


@jit
def minmod(a, b, eps):
    """``minmod(a, b)``: the smaller one-sided slope, 0 at extrema (TVD); the stencils'
    :func:`~bcre_mol.discretisation.stencils.minmod` (``eps`` is the smooth limiters'
    and unused here)."""
    return minmod2(a, b)


@jit
def vanleer(a, b, eps):
    """van Leer's harmonic mean ``2 a b / (a + b)``, 0 at extrema (TVD)."""
    if a * b <= 0.0:
        return 0.0, 0.0, 0.0
    s = a + b
    return 2.0 * a * b / s, 2.0 * b * b / (s * s), 2.0 * a * a / (s * s)


@jit
def mc(a, b, eps):
    """Monotonised central ``minmod(2a, 2b, (a + b)/2)`` (TVD)."""
    if a * b <= 0.0:
        return 0.0, 0.0, 0.0
    sgn = 1.0 if a > 0.0 else -1.0
    c1, c2, c3 = 2.0 * abs(a), 2.0 * abs(b), 0.5 * abs(a + b)
    if c1 <= c2 and c1 <= c3:
        return sgn * c1, 2.0, 0.0
    if c2 <= c3:
        return sgn * c2, 0.0, 2.0
    return sgn * c3, 0.5, 0.5


@jit
def superbee(a, b, eps):
    """Roe's superbee ``maxmod(minmod(2a, b), minmod(a, 2b))`` (TVD, most compressive)."""
    if a * b <= 0.0:
        return 0.0, 0.0, 0.0
    sgn = 1.0 if a > 0.0 else -1.0
    aa, ab = abs(a), abs(b)
    s1 = min(2.0 * aa, ab)
    s2 = min(aa, 2.0 * ab)
    if s1 >= s2:
        if 2.0 * aa <= ab:
            return sgn * s1, 2.0, 0.0
        return sgn * s1, 0.0, 1.0
    if aa <= 2.0 * ab:
        return sgn * s2, 1.0, 0.0
    return sgn * s2, 0.0, 2.0


@jit
def vanalbada(a, b, eps):
    """van Albada's smooth slope ``(a (b^2 + eps) + b (a^2 + eps)) / (a^2 + b^2 + 2 eps)``
    (differentiable everywhere for ``eps > 0``; see the module doc).  Differences below
    ``1e-100`` take the ``eps``-dominated limit ``(a + b) / 2`` directly: squaring them would
    produce subnormal numbers, which cost a hundred cycles each."""
    if abs(a) < 1e-100 and abs(b) < 1e-100 and eps > 1e-180:
        return 0.5 * (a + b), 0.5, 0.5
    d = a * a + b * b + 2.0 * eps
    if d == 0.0:
        return 0.0, 0.5, 0.5
    inv = 1.0 / d
    sigma = (a * (b * b + eps) + b * (a * a + eps)) * inv
    return (sigma, (b * b + eps + 2.0 * a * (b - sigma)) * inv,
            (a * a + eps + 2.0 * b * (a - sigma)) * inv)


@jit
def limiter(kind, a, b, eps):
    """The limiter number ``kind`` (its index in :data:`LIMITER_NAMES`)."""
    if kind == 0:
        return minmod(a, b, eps)
    if kind == 1:
        return vanleer(a, b, eps)
    if kind == 2:
        return mc(a, b, eps)
    if kind == 3:
        return superbee(a, b, eps)
    return vanalbada(a, b, eps)


UPWIND1, MUSCL, CENTRAL = 0, 1, 2
SMOOTH = len(LIMITERS_TVD)          # limiter numbers from here on are smooth


@jit
def positivity_cap(s, u0, floor):
    """``s 2 u0 / sqrt(4 u0^2 + s^2 + floor^2)`` and its partials by ``s`` and ``u0``:
    a slope of a cell of value ``u0 >= 0`` scaled so that both face values
    ``u0 +- s / 2`` stay positive (``|capped| < 2 u0``), a smooth function of ``(s, u0)``
    that leaves a slope much smaller than the cell value alone (relative change
    ``s^2 / (8 u0^2)``: second order where the data are smooth).  ``floor`` regularises
    the ratio at the noise level, where ``u0`` and ``s`` are both ``O(floor)``."""
    if u0 <= 0.0:
        return 0.0, 0.0, 0.0
    q = 4.0 * u0 * u0 + s * s + floor * floor
    rq = 1.0 / (q * q ** 0.5)
    return (2.0 * s * u0 / q ** 0.5, 2.0 * u0 * (4.0 * u0 * u0 + floor * floor) * rq,
            2.0 * s * (s * s + floor * floor) * rq)


@jit
def cell_slope(scheme, lim, eps, floor, um, u0, up):
    """Slope ``sigma_i = phi(u_i - u_{i-1}, u_{i+1} - u_i)`` of a cell and its partials
    ``(sigma, dsigma/du_{i-1}, dsigma/du_i, dsigma/du_{i+1})``; zero unless ``muscl``.
    ``scheme``, ``lim``: indices in :data:`SCHEMES` and :data:`LIMITER_NAMES`.

    The smooth limiters do not keep a positive field positive by themselves (beside a
    cell that empties, the centred slope reaches below zero): their slope is passed
    through :func:`positivity_cap` (``floor``: its noise level), which the TVD limiters,
    bounded by twice the smaller one-sided difference, do not need."""
    if scheme != MUSCL:
        return 0.0, 0.0, 0.0, 0.0
    s, da, db = limiter(lim, u0 - um, up - u0, eps)
    dm, d0, dp = -da, da - db, db
    if lim >= SMOOTH:
        c, cs, cu = positivity_cap(s, u0, floor)
        return c, cs * dm, cs * d0 + cu, cs * dp
    return s, dm, d0, dp


@jit
def face_states(scheme, u0, u1, left, right):
    """States left and right of the face between ``u0`` (cell ``f-1``) and ``u1`` (cell
    ``f``) from the two cells' :func:`cell_slope` tuples ``left`` and ``right``, with their
    partials with respect to cells ``f-2 .. f+1``::

        (uL, uR, (dL_0, dL_1, dL_2, dL_3), (dR_0, dR_1, dR_2, dR_3))

    ``upwind1`` (zero slopes): the cell values; ``muscl``: ``u0 + sigma_{f-1} / 2`` and
    ``u1 - sigma_f / 2``; ``central``: both the mean of ``u0`` and ``u1``.
    """
    if scheme == CENTRAL:
        m = 0.5 * (u0 + u1)
        return m, m, (0.0, 0.5, 0.5, 0.0), (0.0, 0.5, 0.5, 0.0)
    sL, lm, l0, lp = left
    sR, rm, r0, rp = right
    return (u0 + 0.5 * sL, u1 - 0.5 * sR, (0.5 * lm, 1.0 + 0.5 * l0, 0.5 * lp, 0.0),
            (0.0, -0.5 * rm, 1.0 - 0.5 * r0, -0.5 * rp))


def scheme_index(scheme: str) -> int:
    """The number of the reconstruction ``scheme`` in :data:`SCHEMES`, the form the
    compiled face reconstruction takes; a ``ValueError`` for an unknown name."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown reconstruction {scheme!r}; allowed {SCHEMES}")
    return SCHEMES.index(scheme)


def limiter_index(name: str) -> int:
    """The number of the slope limiter ``name`` in :data:`LIMITER_NAMES`, the form the
    compiled face reconstruction takes; a ``ValueError`` for an unknown name."""
    if name not in LIMITER_NAMES:
        raise ValueError(f"unknown limiter {name!r}; allowed {LIMITER_NAMES}")
    return LIMITER_NAMES.index(name)


# --- the array forms ---------------------------------------------------------------------


@jit
def _limiter_map(kind, a, b, eps, sig, da, db):
    for i in range(a.shape[0]):
        sig[i], da[i], db[i] = limiter(kind, a[i], b[i], eps)


@jit
def _face_states_map(scheme, lim, eps, floor, ue, g, out):
    n = ue.shape[0] - 2 * g
    left = cell_slope(scheme, lim, eps, floor, ue[g - 2] if g >= 2 else 0.0, ue[g - 1],
                      ue[g])
    for f in range(n + 1):
        e = g + f                                       # extended index of cell f
        right = cell_slope(scheme, lim, eps, floor, ue[e - 1], ue[e],
                           ue[e + 1] if e + 1 < ue.shape[0] else 0.0)
        uL, uR, dL, dR = face_states(scheme, ue[e - 1], ue[e], left, right)
        out[0, f] = uL
        out[1, f] = uR
        for k in range(4):
            out[2 + k, f] = dL[k]
            out[6 + k, f] = dR[k]
        left = right


def _limiter_array(name: str):
    kind = limiter_index(name)

    def phi(a, b, eps=0.0):
        a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
        shape = a.shape
        a, b = np.ascontiguousarray(a).ravel(), np.ascontiguousarray(b).ravel()
        sig, da, db = np.empty_like(a), np.empty_like(a), np.empty_like(a)
        _limiter_map(kind, a, b, float(eps), sig, da, db)
        return sig.reshape(shape), da.reshape(shape), db.reshape(shape)

    phi.__name__ = name
    phi.__doc__ = f"Array form of the ``{name}`` limiter: ``(sigma, dsigma/da, dsigma/db)``."
    return phi


LIMITERS = {name: _limiter_array(name) for name in LIMITER_NAMES}
"""``{name: phi(a, b, eps=0) -> (sigma, dsigma/da, dsigma/db)}`` on arrays."""

_OFFSETS = {0: ((0,), (1,)), 1: ((-1, 0, 1), (0, 1, 2)), 2: ((0, 1), (0, 1))}


def face_states_array(ue: np.ndarray, g: int, scheme: str = "muscl",
                      limiter: str = "vanleer", jac: bool = False, eps: float = 0.0,
                      floor: float = 0.0):
    """States ``(u_left, u_right)`` at every face ``f = 0 .. n`` of an extended array.

    With ``jac=True`` also ``({m: du_left/du_{f-1+m}}, {m: du_right/du_{f-1+m}})``.
    ``muscl`` needs ``g >= 2``; ``eps`` is the smooth limiters' threshold and ``floor``
    the noise level of their positivity cap.
    """
    s = scheme_index(scheme)
    if s == 1 and g < 2:
        raise ValueError("muscl needs two ghost cells")
    ue = np.ascontiguousarray(ue, dtype=float)
    n = ue.shape[0] - 2 * g
    out = np.empty((10, n + 1))
    _face_states_map(s, limiter_index(limiter), float(eps), float(floor), ue, g, out)
    if not jac:
        return out[0], out[1]
    offL, offR = _OFFSETS[s]
    return (out[0], out[1], {m: out[2 + m + 1] for m in offL},
            {m: out[6 + m + 1] for m in offR})


__all__ = ["LIMITERS", "LIMITER_NAMES", "LIMITERS_TVD", "LIMITERS_SMOOTH", "SCHEMES",
           "minmod", "vanleer", "mc", "superbee", "vanalbada", "limiter", "cell_slope",
           "face_states",
           "face_states_array", "scheme_index", "limiter_index", "face_view"]
