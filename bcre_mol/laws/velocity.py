"""Velocity laws ``v`` of the rolling phase (section 4 and the end of section 5).

Each law is a small compiled function of the parameters ``p`` and of the local
quantities (evaluated at faces for the flux, at cell centres for the output and for the
thermodynamic exchange), always in this order:

``R``      rolling mass per length,
``dRdx``   its gradient,
``dhdx``   slope of the static surface ``dh/dx = (dS/dx) / rho_s`` (``slope`` law),
``absdS``  ``|dS/dx|`` and ``d2S`` ``d2S/dx2`` (``equivalent`` law),

returning ``(v, (dv/dR, dv/ddRdx, dv/ddhdx, dv/dabsdS, dv/dd2S))``.  Downhill is +x, so a
positive ``v`` carries grains downhill.  Laws are looked up by config name in
:data:`VELOCITY_LAWS`; :func:`velocity` is the dispatch the compiled cell loops use.
"""
from __future__ import annotations

import math

from bcre_mol.discretisation.jit import jit

from bcre_mol.laws.exchange import positive_part
from bcre_mol.laws.parameters import LawFamily

VELOCITY_LAWS = LawFamily("velocity", ("R", "dRdx", "dhdx", "absdS", "d2S"))

CONSTANT, GRADIENT, SLOPE, EQUIVALENT, DESCENT = 0, 1, 2, 3, 4


@VELOCITY_LAWS.register("constant", kind=CONSTANT, needs=())
@jit
def constant(p, R, dRdx, dhdx, absdS, d2S):
    """Constant velocity ``v`` (BCRE, Makse's eq. Mak)."""
    return p.v, (0.0, 0.0, 0.0, 0.0, 0.0)


@VELOCITY_LAWS.register("gradient", kind=GRADIENT, needs=("R", "dRdx"))
@jit
def gradient(p, R, dRdx, dhdx, absdS, d2S):
    """Gradient expansion, profile (1) of section 4: ``v = alpha dR/dx + beta R + delta``.

    In the mass-conserving equation (MC) it gives eq. IS1:
    ``dR/dt + alpha (dR/dx)^2 + (2 beta R + delta) dR/dx + alpha R d2R/dx2 = ...``,
    a diffusion ``-alpha R`` (so ``alpha <= 0``) and, for ``beta != 0``, an advection
    speed growing with ``R`` that steepens one flank into a front.
    """
    return p.alpha * dRdx + p.beta * R + p.delta, (p.beta, p.alpha, 0.0, 0.0, 0.0)


@VELOCITY_LAWS.register("slope", kind=SLOPE, needs=("R", "dRdx", "dhdx"))
@jit
def slope(p, R, dRdx, dhdx, absdS, d2S):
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
        th = math.tanh(dhdx / eps)
        w = 0.5 * (1.0 - th)
        dw = -0.5 * (1.0 - th * th) / eps
    else:
        w = 1.0 if dhdx <= 0.0 else 0.0
        dw = 0.0
    v = w * vg + (1.0 - w) * p.v_s
    return v, (w * p.beta, w * p.alpha, dw * (vg - p.v_s), 0.0, 0.0)


@VELOCITY_LAWS.register("equivalent", kind=EQUIVALENT, needs=("R", "absdS", "d2S"))
@jit
def equivalent(p, R, dRdx, dhdx, absdS, d2S):
    """The velocity that makes the thermodynamic exchange equal the Alamino-Prado law
    (end of section 5, with the erosion sign of :func:`bcre_mol.laws.exchange.thermodynamic`):

    ``v = -(xi' / beta_e) / (R + xi') [gamma (rho_s tan theta_r - |dS/dx|) + kappa d2S/dx2]``.

    Faster where the pile is steeper than repose, slower under a thick rolling layer.
    """
    Rp, ind = positive_part(R)
    s = Rp + p.xi
    bracket = p.gamma * (p.rho_s * p.tan_theta_r - absdS) + p.kappa * d2S
    pref = -(p.xi / p.beta_e) / s
    return pref * bracket, (-pref / s * ind * bracket, 0.0, 0.0, -p.gamma * pref,
                            p.kappa * pref)


@VELOCITY_LAWS.register("descent", kind=DESCENT, needs=("dhdx",))
@jit
def descent(p, R, dRdx, dhdx, absdS, d2S):
    """Steepest descent ``v = -mu grad h`` (``mu >= 0``): grains roll down the slope of the
    static surface at a speed proportional to it; with the ``bcre`` exchange it gives the
    two-layer model of Hadeler and Kuttler (``docs/model.md``, "Surfaces").  Along one
    axis (a line, or the normal of a face of a surface) ``v = -mu dh/dx``."""
    return -p.mu * dhdx, (0.0, 0.0, -p.mu, 0.0, 0.0)


@jit
def velocity(kind, p, R, dRdx, dhdx, absdS, d2S):
    """The velocity law number ``kind`` (``VELOCITY_LAWS[name].kind``)."""
    if kind == CONSTANT:
        return constant(p, R, dRdx, dhdx, absdS, d2S)
    if kind == GRADIENT:
        return gradient(p, R, dRdx, dhdx, absdS, d2S)
    if kind == SLOPE:
        return slope(p, R, dRdx, dhdx, absdS, d2S)
    if kind == DESCENT:
        return descent(p, R, dRdx, dhdx, absdS, d2S)
    return equivalent(p, R, dRdx, dhdx, absdS, d2S)


@jit
def _array_map(kind, p, R, dRdx, dhdx, absdS, d2S, out, d):
    for i in range(out.shape[0]):
        v, dv = velocity(kind, p, R[i], dRdx[i], dhdx[i], absdS[i], d2S[i])
        out[i] = v
        for k in range(5):
            d[k, i] = dv[k]


VELOCITY_LAWS.array_map = _array_map
