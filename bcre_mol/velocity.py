"""Velocity laws ``v`` of the rolling phase (section 4 and the end of section 5).

Each law is a pure function of local quantities (evaluated at faces for the
flux and at cell centres for output and for the thermodynamic exchange):

``R``      rolling mass per length,
``dRdx``   its gradient,
``dhdx``   slope of the static surface ``dh/dx = (dS/dx) / rho_s`` (``slope`` law),
``absdS``  ``|dS/dx|`` and ``d2S`` ``d2S/dx2`` (``equivalent`` law),

returning ``v`` or, with ``jac=True``, ``(v, {name: dv/dname})``.  Downhill is +x,
so a positive ``v`` carries grains downhill.  Laws are looked up by config name
in :data:`VELOCITY_LAWS`.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .exchange import positive_part
from .parameters import Parameters, law_registry

VELOCITY_LAWS: dict[str, Callable] = {}


_register = law_registry(VELOCITY_LAWS)


@_register("constant", needs=())
def constant(p: Parameters, *, like, jac=False, **_):
    """Constant velocity ``v`` (BCRE, Makse's eq. Mak)."""
    v = np.full_like(like, p.v, dtype=float)
    return (v, {}) if jac else v


@_register("gradient", needs=("R", "dRdx"))
def gradient(p: Parameters, *, R, dRdx, jac=False, **_):
    """Gradient expansion, profile (1) of section 4: ``v = alpha dR/dx + beta R + delta``.

    In the mass-conserving equation (MC) it gives eq. IS1:
    ``dR/dt + alpha (dR/dx)^2 + (2 beta R + delta) dR/dx + alpha R d2R/dx2 = ...``,
    a diffusion ``-alpha R`` (so ``alpha <= 0``) and, for ``beta != 0``, an advection
    speed growing with ``R`` that steepens one flank into a front.
    """
    v = p.alpha * dRdx + p.beta * R + p.delta
    if not jac:
        return v
    return v, {"R": np.full_like(v, p.beta), "dRdx": np.full_like(v, p.alpha)}


@_register("slope", needs=("R", "dRdx", "dhdx"))
def slope(p: Parameters, *, R, dRdx, dhdx, jac=False, **_):
    """Slope-dependent velocity, profile (2) of section 4 (eq. velo):

    ``v = alpha dR/dx + beta R + delta`` where ``dh/dx <= 0`` (downhill),
    ``v = v_s`` where ``dh/dx > 0`` (grains climbing a barrier of static grains).

    The sharp switch makes ``dR/dt`` discontinuous in the state: where the static
    surface is flat and evolving (a crater bottom with exchange), ``dh/dx`` chatters
    around 0 and an implicit integrator crawls.  ``slope_switch_width = eps > 0``
    replaces the step by ``w = (1 - tanh(dh/dx / eps)) / 2``,
    ``v = w v_gradient + (1 - w) v_s`` (a regularisation of eq. velo; 0 keeps it exact).
    """
    vg = p.alpha * dRdx + p.beta * R + p.delta
    eps = p.slope_switch_width
    if eps > 0.0:
        th = np.tanh(dhdx / eps)
        w = 0.5 * (1.0 - th)
    else:
        w = (dhdx <= 0.0).astype(float)
    v = w * vg + (1.0 - w) * p.v_s
    if not jac:
        return v
    d = {"R": w * p.beta, "dRdx": w * p.alpha}
    if eps > 0.0:
        d["dhdx"] = -0.5 * (1.0 - th * th) / eps * (vg - p.v_s)
    return v, d


@_register("equivalent", needs=("R", "absdS", "d2S"))
def equivalent(p: Parameters, *, R, absdS, d2S, jac=False, **_):
    """The velocity that makes the thermodynamic exchange equal the Alamino-Prado law
    (end of section 5, with the erosion sign of :func:`bcre_mol.exchange.thermodynamic`):

    ``v = -(xi' / beta_e) / (R + xi') [gamma (rho_s tan theta_r - |dS/dx|) + kappa d2S/dx2]``.

    Faster where the pile is steeper than repose, slower under a thick rolling layer.
    """
    Rp, ind = positive_part(R)
    s = Rp + p.xi
    bracket = p.gamma * (p.rho_s * p.tan_theta_r - absdS) + p.kappa * d2S
    pref = -(p.xi / p.beta_e) / s
    v = pref * bracket
    if not jac:
        return v
    return v, {"R": -pref / s * ind * bracket, "absdS": -p.gamma * pref, "d2S": p.kappa * pref}
