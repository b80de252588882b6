"""Face reconstructions for upwind fluxes: ``upwind1``, limited-linear ``muscl`` and
``central`` (no upwinding).

MUSCL: in cell ``j`` the limited slope ``sigma_j = phi(u_j - u_{j-1}, u_{j+1} - u_j)``;
the state left of face ``j+1/2`` is ``u_j + sigma_j / 2`` and the state right of it
``u_{j+1} - sigma_{j+1} / 2``.  Limiters are written as functions of the two
one-sided differences ``(a, b)`` and return ``(sigma, dsigma/da, dsigma/db)``; all
are TVD (Sweby region) and vanish when ``a b <= 0``.

Central: both states at face ``j+1/2`` are the mean ``(u_j + u_{j+1}) / 2``, so the
upwind choice is void and the flux difference is the central ``D0`` of a constant-speed
flux: second order, not monotone (it oscillates at steep fronts), the same stencil as
the operator-splitting reference's advection.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .stencils import face_mean, face_view


def _agree(a, b):
    return (a * b) > 0.0


def minmod(a, b):
    """``minmod(a, b)``: the smaller one-sided slope, 0 at extrema."""
    ok = _agree(a, b)
    take_a = ok & (np.abs(a) <= np.abs(b))
    take_b = ok & ~take_a
    sig = np.where(take_a, a, np.where(take_b, b, 0.0))
    return sig, take_a.astype(float), take_b.astype(float)


def vanleer(a, b):
    """van Leer's harmonic mean ``2 a b / (a + b)`` (smooth, 0 at extrema)."""
    ok = _agree(a, b)
    s = np.where(ok, a + b, 1.0)
    sig = np.where(ok, 2.0 * a * b / s, 0.0)
    da = np.where(ok, 2.0 * b * b / (s * s), 0.0)
    db = np.where(ok, 2.0 * a * a / (s * s), 0.0)
    return sig, da, db


def mc(a, b):
    """Monotonised central: ``minmod(2a, 2b, (a+b)/2)``."""
    ok = _agree(a, b)
    sgn = np.sign(a)
    c1, c2, c3 = 2.0 * np.abs(a), 2.0 * np.abs(b), 0.5 * np.abs(a + b)
    m = np.minimum(np.minimum(c1, c2), c3)
    sig = np.where(ok, sgn * m, 0.0)
    t1 = ok & (c1 <= c2) & (c1 <= c3)
    t2 = ok & ~t1 & (c2 <= c3)
    t3 = ok & ~t1 & ~t2
    da = np.where(t1, 2.0, 0.0) + np.where(t3, 0.5, 0.0)
    db = np.where(t2, 2.0, 0.0) + np.where(t3, 0.5, 0.0)
    return sig, da, db


def superbee(a, b):
    """Roe's superbee: ``maxmod(minmod(2a, b), minmod(a, 2b))`` (most compressive)."""
    ok = _agree(a, b)
    sgn = np.sign(a)
    aa, ab = np.abs(a), np.abs(b)
    s1 = np.minimum(2.0 * aa, ab)
    s2 = np.minimum(aa, 2.0 * ab)
    first = s1 >= s2
    sig = np.where(ok, sgn * np.maximum(s1, s2), 0.0)
    # branch derivatives: s1 = 2|a| -> da 2 ; s1 = |b| -> db 1 ; s2 = |a| -> da 1 ; s2 = 2|b| -> db 2
    da = np.where(first, np.where(2.0 * aa <= ab, 2.0, 0.0), np.where(aa <= 2.0 * ab, 1.0, 0.0))
    db = np.where(first, np.where(2.0 * aa <= ab, 0.0, 1.0), np.where(aa <= 2.0 * ab, 0.0, 2.0))
    return sig, np.where(ok, da, 0.0), np.where(ok, db, 0.0)


LIMITERS: dict[str, Callable] = {
    "minmod": minmod, "vanleer": vanleer, "mc": mc, "superbee": superbee,
}


# --- value-only forms (the right-hand side needs no partials) -------------------------
# Each returns exactly the ``sigma`` of its limiter above (same arithmetic, same order),
# with fewer temporaries; ``face_states(jac=False)`` uses them.

def _minmod_value(a, b):
    ok = _agree(a, b)
    return np.where(ok & (np.abs(a) <= np.abs(b)), a, np.where(ok, b, 0.0))


def _vanleer_value(a, b):
    p = a * b
    ok = p > 0.0
    num = 2.0 * a
    num *= b
    return np.divide(num, a + b, out=np.zeros_like(num), where=ok)


def _mc_value(a, b):
    return mc(a, b)[0]


def _superbee_value(a, b):
    return superbee(a, b)[0]


LIMITER_VALUES: dict[str, Callable] = {
    "minmod": _minmod_value, "vanleer": _vanleer_value, "mc": _mc_value,
    "superbee": _superbee_value,
}
SCHEMES = ("upwind1", "muscl", "central")


def face_states(ue: np.ndarray, g: int, scheme: str = "muscl", limiter: str = "vanleer",
                jac: bool = False):
    """States ``(u_left, u_right)`` at every face ``f = 0 .. n``.

    With ``jac=True`` also the partials ``({m: du_left/du_{f-1+m}}, {m: du_right/du_{f-1+m}})``.
    ``muscl`` needs ``g >= 2``.
    """
    if scheme == "upwind1":
        uL, uR = face_view(ue, g, 0), face_view(ue, g, 1)
        return (uL, uR, {0: 1.0}, {1: 1.0}) if jac else (uL, uR)
    if scheme == "central":
        mean = face_mean(ue, g)
        return (mean, mean, {0: 0.5, 1: 0.5}, {0: 0.5, 1: 0.5}) if jac else (mean, mean)
    if scheme != "muscl":
        raise ValueError(f"unknown reconstruction {scheme!r}; allowed {SCHEMES}")
    if g < 2:
        raise ValueError("muscl needs two ghost cells")
    # slopes for cells f-2 .. f+1 relative to each face are slices of one slope array
    n = ue.shape[0] - 2 * g
    d = np.diff(ue)                      # d[j] = ue[j+1] - ue[j]
    a, b = d[:-1], d[1:]                 # backward/forward differences of ext cells 1 .. n+2g-2
    # ext cell e has slope index e-1 ; face f: left cell ext g-1+f, right cell ext g+f
    lo = g - 2
    if not jac:
        # only the slopes of ext cells g-1 .. g+n are read
        sig = LIMITER_VALUES[limiter](a[lo:lo + n + 2], b[lo:lo + n + 2])
        sig *= 0.5
        uL = face_view(ue, g, 0) + sig[:n + 1]
        uR = face_view(ue, g, 1) - sig[1:]
        return uL, uR
    sig, sa, sb = LIMITERS[limiter](a, b)
    sL, sR = sig[lo:lo + n + 1], sig[lo + 1:lo + n + 2]
    uL = face_view(ue, g, 0) + 0.5 * sL
    uR = face_view(ue, g, 1) - 0.5 * sR
    aL, bL = sa[lo:lo + n + 1], sb[lo:lo + n + 1]
    aR, bR = sa[lo + 1:lo + n + 2], sb[lo + 1:lo + n + 2]
    # sigma_j depends on u_{j-1} (-a'), u_j (a' - b'), u_{j+1} (b')
    dL = {-1: -0.5 * aL, 0: 1.0 + 0.5 * (aL - bL), 1: 0.5 * bL}
    dR = {0: 0.5 * aR, 1: 1.0 - 0.5 * (aR - bR), 2: -0.5 * bR}
    return uL, uR, dL, dR
