"""Exchange laws ``dS/dt = E`` between the rolling phase R and the static phase S.

Sign convention (``docs/model.md``): ``E > 0`` accretion (rolling grains settle),
``E < 0`` erosion.  Each law is a small pure function of *local* quantities

``R``      rolling mass per length (``max(R, 0)`` is used inside every law),
``dSdx``   signed slope of the static phase (``bcre``, ``boutreux``),
``absdS``  ``|dS/dx|`` (``alamino-prado``),
``d2S``    curvature ``d2S/dx2``,
``v``      rolling velocity (``thermodynamic``),

and returns ``E`` or, with ``jac=True``, ``(E, {name: dE/dname})``.  Laws are looked
up by their config name in :data:`EXCHANGE_LAWS`; ``law.needs`` lists the local
quantities a law reads.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .parameters import Parameters, law_registry

EXCHANGE_LAWS: dict[str, Callable] = {}


_register = law_registry(EXCHANGE_LAWS)


def positive_part(R):
    """``max(R, 0)`` and its derivative (0 for ``R <= 0``)."""
    return np.maximum(R, 0.0), (R > 0.0).astype(float)


def shielding(R, xi: float):
    """Boutreux shielding ``c(R) = R xi' / (R + xi')`` (eq. MV2), with ``R -> max(R, 0)``.

    ``c ~ R`` for a thin rolling layer, ``c -> xi'`` for a thick one.
    Returns ``(c, dc/dR)``.
    """
    Rp, ind = positive_part(R)
    s = Rp + xi
    return Rp * xi / s, ind * (xi / s) ** 2


@_register("bcre", needs=("R", "dSdx", "d2S"))
def bcre(p: Parameters, *, R, dSdx, d2S, jac=False, **_):
    """Original BCRE exchange in mass variables (eq. EE, i.e. B2 with h~ = h + x tan theta_r):

    ``dS/dt = R [gamma (dS/dx + rho_s tan theta_r) + kappa d2S/dx2]``.

    A slope steeper than repose (``dS/dx < -rho_s tan theta_r``) erodes; but any
    positive slope accretes (the defect the paper's eq. FV corrects).
    """
    Rp, ind = positive_part(R)
    bracket = p.gamma * (dSdx + p.rho_s * p.tan_theta_r) + p.kappa * d2S
    E = Rp * bracket
    if not jac:
        return E
    return E, {"R": ind * bracket, "dSdx": p.gamma * Rp, "d2S": p.kappa * Rp}


@_register("boutreux", needs=("R", "dSdx", "d2S"))
def boutreux(p: Parameters, *, R, dSdx, d2S, jac=False, **_):
    """Boutreux's shielded exchange (eq. MV2):

    ``dS/dt = c(R) [gamma (dS/dx + rho_s tan theta_r) + kappa d2S/dx2]``,
    ``c(R) = R xi' / (R + xi')``.
    """
    c, dc = shielding(R, p.xi)
    bracket = p.gamma * (dSdx + p.rho_s * p.tan_theta_r) + p.kappa * d2S
    E = c * bracket
    if not jac:
        return E
    return E, {"R": dc * bracket, "dSdx": p.gamma * c, "d2S": p.kappa * c}


@_register("alamino-prado", needs=("R", "absdS", "d2S"))
def alamino_prado(p: Parameters, *, R, absdS, d2S, jac=False, **_):
    """Alamino-Prado exchange (eqs. FV / FBE2), with the modulus of the slope:

    ``dS/dt = c(R) [gamma (rho_s tan theta_r - |dS/dx|) + kappa d2S/dx2]``.

    Steeper than repose in *either* direction erodes, so rolling grains no longer
    accrete on the uphill wall of a crater.
    """
    c, dc = shielding(R, p.xi)
    bracket = p.gamma * (p.rho_s * p.tan_theta_r - absdS) + p.kappa * d2S
    E = c * bracket
    if not jac:
        return E
    return E, {"R": dc * bracket, "absdS": -p.gamma * c, "d2S": p.kappa * c}


@_register("thermodynamic", needs=("R", "v"))
def thermodynamic(p: Parameters, *, R, v, jac=False, **_):
    """Thermodynamic ("melting") exchange of section 5, with the *erosion* sign:

    ``dS/dt = -beta_e v R``,  ``beta_e = c mu g / (L xi) >= 0``.

    The paper prints eq. EE2 as ``dS/dt = +beta v R``, but its next result
    ``q = (beta v - dv/dx) R``, its picture (static grains receive energy, melt and
    start to roll) and its derived "equivalent" velocity all need the static phase
    to *lose* mass where grains roll downhill: we use ``-beta_e v R`` (``docs/model.md``,
    "Where the paper is wrong").
    """
    Rp, ind = positive_part(R)
    E = -p.beta_e * v * Rp
    if not jac:
        return E
    return E, {"R": -p.beta_e * v * ind, "v": -p.beta_e * Rp}
