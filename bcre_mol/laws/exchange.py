"""Exchange laws ``dS/dt = E`` between the rolling phase R and the static phase S.

Sign convention (``docs/model.md``): ``E > 0`` accretion (rolling grains settle),
``E < 0`` erosion.  Each law is a small compiled function of the parameters ``p``
and of the *local* quantities

``R``      rolling mass per length (``max(R, 0)`` is used inside every law),
``dSdx``   signed slope of the static phase (``bcre``, ``boutreux``),
``absdS``  ``|dS/dx|`` (``alamino-prado``),
``d2S``    curvature ``d2S/dx2``,
``v``      rolling velocity (``thermodynamic``),

always in this order, returning ``(E, (dE/dR, dE/ddSdx, dE/dabsdS, dE/dd2S, dE/dv))``.
Laws are looked up by their config name in :data:`EXCHANGE_LAWS` (``law.needs`` lists
the quantities a law reads); :func:`exchange_rate` is the dispatch the compiled cell
loops use.
"""
from __future__ import annotations

import numpy as np

from bcre_mol.discretisation.jit import jit

from bcre_mol.laws.parameters import LawFamily

EXCHANGE_LAWS = LawFamily("exchange", ("R", "dSdx", "absdS", "d2S", "v"))

BCRE, BOUTREUX, ALAMINO_PRADO, THERMODYNAMIC = 0, 1, 2, 3


@jit
def positive_part(R):
    """``max(R, 0)`` and its derivative (0 for ``R <= 0``)."""
    if R > 0.0:
        return R, 1.0
    return 0.0, 0.0


@jit
def shielding(R, xi):
    """Boutreux shielding ``c(R) = R xi' / (R + xi')`` (eq. MV2), with ``R -> max(R, 0)``.

    ``c ~ R`` for a thin rolling layer, ``c -> xi'`` for a thick one.
    Returns ``(c, dc/dR)``.
    """
    Rp, ind = positive_part(R)
    s = Rp + xi
    return Rp * xi / s, ind * (xi / s) ** 2


@EXCHANGE_LAWS.register("bcre", kind=BCRE, needs=("R", "dSdx", "d2S"))
@jit
def bcre(p, R, dSdx, absdS, d2S, v):
    """Original BCRE exchange in mass variables (eq. EE, i.e. B2 with h~ = h + x tan theta_r):

    ``dS/dt = R [gamma (dS/dx + rho_s tan theta_r) + kappa d2S/dx2]``.

    A slope steeper than repose (``dS/dx < -rho_s tan theta_r``) erodes; but any
    positive slope accretes (the defect the paper's eq. FV corrects).
    """
    Rp, ind = positive_part(R)
    bracket = p.gamma * (dSdx + p.rho_s * p.tan_theta_r) + p.kappa * d2S
    return Rp * bracket, (ind * bracket, p.gamma * Rp, 0.0, p.kappa * Rp, 0.0)


@EXCHANGE_LAWS.register("boutreux", kind=BOUTREUX, needs=("R", "dSdx", "d2S"))
@jit
def boutreux(p, R, dSdx, absdS, d2S, v):
    """Boutreux's shielded exchange (eq. MV2):

    ``dS/dt = c(R) [gamma (dS/dx + rho_s tan theta_r) + kappa d2S/dx2]``,
    ``c(R) = R xi' / (R + xi')``.
    """
    c, dc = shielding(R, p.xi)
    bracket = p.gamma * (dSdx + p.rho_s * p.tan_theta_r) + p.kappa * d2S
    return c * bracket, (dc * bracket, p.gamma * c, 0.0, p.kappa * c, 0.0)


@EXCHANGE_LAWS.register("alamino-prado", kind=ALAMINO_PRADO, needs=("R", "absdS", "d2S"))
@jit
def alamino_prado(p, R, dSdx, absdS, d2S, v):
    """Alamino-Prado exchange (eqs. FV / FBE2), with the modulus of the slope:

    ``dS/dt = c(R) [gamma (rho_s tan theta_r - |dS/dx|) + kappa d2S/dx2]``.

    Steeper than repose in *either* direction erodes, so rolling grains no longer
    accrete on the uphill wall of a crater.
    """
    c, dc = shielding(R, p.xi)
    bracket = p.gamma * (p.rho_s * p.tan_theta_r - absdS) + p.kappa * d2S
    return c * bracket, (dc * bracket, 0.0, -p.gamma * c, p.kappa * c, 0.0)


@EXCHANGE_LAWS.register("thermodynamic", kind=THERMODYNAMIC, needs=("R", "v"))
@jit
def thermodynamic(p, R, dSdx, absdS, d2S, v):
    """Thermodynamic ("melting") exchange of section 5, with the *erosion* sign:

    ``dS/dt = -beta_e v R``,  ``beta_e = c mu g / (L xi) >= 0``.

    The paper prints eq. EE2 as ``dS/dt = +beta v R``, but its next result
    ``q = (beta v - dv/dx) R``, its picture (static grains receive energy, melt and
    start to roll) and its derived "equivalent" velocity all need the static phase
    to *lose* mass where grains roll downhill: we use ``-beta_e v R`` (``docs/model.md``,
    "Where the paper is wrong").
    """
    Rp, ind = positive_part(R)
    return -p.beta_e * v * Rp, (-p.beta_e * v * ind, 0.0, 0.0, 0.0, -p.beta_e * Rp)


@jit
def exchange_rate(kind, p, R, dSdx, absdS, d2S, v):
    """The exchange law number ``kind`` (``EXCHANGE_LAWS[name].kind``)."""
    if kind == BCRE:
        return bcre(p, R, dSdx, absdS, d2S, v)
    if kind == BOUTREUX:
        return boutreux(p, R, dSdx, absdS, d2S, v)
    if kind == ALAMINO_PRADO:
        return alamino_prado(p, R, dSdx, absdS, d2S, v)
    return thermodynamic(p, R, dSdx, absdS, d2S, v)


@jit
def _array_map(kind, p, R, dSdx, absdS, d2S, v, out, d):
    for i in range(out.shape[0]):
        E, dE = exchange_rate(kind, p, R[i], dSdx[i], absdS[i], d2S[i], v[i])
        out[i] = E
        for k in range(5):
            d[k, i] = dE[k]


EXCHANGE_LAWS.array_map = _array_map


@jit
def _shielding_map(R, xi, c, dc):
    for i in range(R.shape[0]):
        c[i], dc[i] = shielding(R[i], xi)


def shielding_array(R, xi: float):
    """:func:`shielding` on an array: ``(c, dc/dR)`` of the same shape as ``R``."""
    R = np.asarray(R, dtype=float)
    flat = np.ascontiguousarray(R).ravel()
    c, dc = np.empty_like(flat), np.empty_like(flat)
    _shielding_map(flat, float(xi), c, dc)
    return c.reshape(R.shape), dc.reshape(R.shape)


@jit
def _positive_map(R, Rp, ind):
    for i in range(R.shape[0]):
        Rp[i], ind[i] = positive_part(R[i])


def positive_part_array(R):
    """:func:`positive_part` on an array: ``(max(R, 0), 1 where R > 0 else 0)``."""
    R = np.asarray(R, dtype=float)
    flat = np.ascontiguousarray(R).ravel()
    Rp, ind = np.empty_like(flat), np.empty_like(flat)
    _positive_map(flat, Rp, ind)
    return Rp.reshape(R.shape), ind.reshape(R.shape)
