"""The two-species exchange law ``capture`` and the surface layer of a mixture.

A mixture of two kinds of grain (``model.species = 2``, ``docs/model.md``, "Mixtures")
rolls as ``R_1, R_2`` over a static phase ``S_1 + S_2`` whose surface layer holds the
fraction ``phi`` of species 1.  Grains are captured and released by the thin-flow rule
of Boutreux and de Gennes and of Makse, Cizeau and Stanley (capture and amplification),
written in this package's variables::

    E_a = gamma [ R_a sum_b phi_b p(t_ab - sigma) - phi_a sum_b R_b p(sigma - t_ba) ]
          + kappa R_a d2S/dx2

``E_a = dS_a/dt``; ``t_ab = rho_s tan(theta_ab)`` the repose slope of a rolling grain
``a`` on static grains ``b`` (``phi_1 = phi``, ``phi_2 = 1 - phi``); ``sigma = -dS/dx`` the
downhill slope of the total static phase along the flow (grains roll towards +x, the
paper's convention, so the flow direction is ``v_hat = +1``; signed, not its modulus:
see ``docs/model.md`` on the silo); ``R_a`` is taken as ``max(R_a, 0)``.  A rolling grain
``a`` settles on a surface of grains ``b`` flatter than ``t_ab`` and, where the surface is
steeper than ``t_ba``, knocks static grains ``b`` loose.  The coefficients (one rate
``gamma`` for capture and amplification, the curvature term in proportion to ``R_a``)
are this package's choice.

``p(z) = (z + sqrt(z^2 + eps^2)) / 2`` is ``max(z, 0)`` smoothed over ``|z| ~ eps``
(``parameters.switch_width``) so that Newton's iteration sees a smooth right-hand side;
``p(z) - p(-z) = z`` exactly, so with all four angles equal the sum ``E_1 + E_2`` is the
single-species ``bcre`` law (eq. EE with ``c(R) = R``) for any ``eps``.

Surface layer of mass ``L_a`` per length (``parameters.active_layer``)::

    L_a dphi/dt = E_1 - phi (E_1 + E_2)

deposition brings the deposit's composition, erosion takes grains in the layer's own
composition.  At ``phi = 0`` species 1 is not eroded (``E_1 >= 0``), at ``phi = 1``
species 2 is not, so ``phi`` stays in ``[0, 1]`` (without curvature term).

Each function returns its value and its partial derivatives (the compiled cell loops of
:mod:`bcre_mol.models.mixture.kernels` call them; :func:`capture_array` applies them to arrays).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bcre_mol.discretisation.jit import jit

from bcre_mol.laws.exchange import positive_part

__all__ = ["MixtureParameters", "smooth_positive", "capture", "surface_layer",
           "capture_array", "repose_slopes"]


class MixtureParameters(NamedTuple):
    """The parameters of a mixture beyond :class:`bcre_mol.laws.parameters.Parameters`.

    ``t11 .. t22`` the repose slopes ``rho_s tan(theta_ab)`` of rolling species ``a`` on
    static species ``b``; ``active_layer`` ``L_a``; ``switch_width`` the ``eps`` of
    :func:`smooth_positive`; ``v_1``, ``v_2`` the speeds of eq. Mak (``makse`` only).
    """

    t11: float = 0.5
    t12: float = 0.5
    t21: float = 0.5
    t22: float = 0.5
    active_layer: float = 0.01
    switch_width: float = 1e-3
    v_1: float = 1.0
    v_2: float = 1.0


def repose_slopes(angles_deg, rho_s: float) -> tuple[float, float, float, float]:
    """``rho_s tan(theta)`` of the four angles ``(theta_11, theta_12, theta_21,
    theta_22)`` in degrees."""
    return tuple(float(rho_s * math.tan(math.radians(a))) for a in angles_deg)


@jit
def smooth_positive(z, eps):
    """``p(z) = (z + sqrt(z^2 + eps^2)) / 2`` and ``dp/dz``: ``max(z, 0)`` smoothed over
    ``|z| ~ eps`` (``eps = 0``: the sharp ``max``), with ``p(z) - p(-z) = z``."""
    if eps == 0.0:
        if z > 0.0:
            return z, 1.0
        return 0.0, 0.0
    r = math.sqrt(z * z + eps * eps)
    return 0.5 * (z + r), 0.5 * (1.0 + z / r)


@jit
def capture(gamma, kappa, m, R1, R2, phi, sigma, d2S):
    """The capture-and-amplification exchange (module doc) of the two species::

        (E_1, E_2, (dE_1/dR_1, dE_1/dR_2, dE_1/dphi, dE_1/dsigma, dE_1/dd2S),
                   (dE_2/dR_1, dE_2/dR_2, dE_2/dphi, dE_2/dsigma, dE_2/dd2S))

    ``m`` is the :class:`MixtureParameters`; ``sigma = -dS/dx`` the downhill slope."""
    eps = m.switch_width
    r1, i1 = positive_part(R1)
    r2, i2 = positive_part(R2)
    f1 = phi
    f2 = 1.0 - phi
    # capture of rolling a on static b: p(t_ab - sigma)
    p11, d11 = smooth_positive(m.t11 - sigma, eps)
    p12, d12 = smooth_positive(m.t12 - sigma, eps)
    p21, d21 = smooth_positive(m.t21 - sigma, eps)
    p22, d22 = smooth_positive(m.t22 - sigma, eps)
    # static b knocked loose by rolling a: p(sigma - t_ab) = p(t_ab - sigma) - (t_ab -
    # sigma), its derivative by its argument 1 - p'(t_ab - sigma) (the identity of p)
    q11, e11 = p11 - (m.t11 - sigma), 1.0 - d11
    q12, e12 = p12 - (m.t12 - sigma), 1.0 - d12
    q21, e21 = p21 - (m.t21 - sigma), 1.0 - d21
    q22, e22 = p22 - (m.t22 - sigma), 1.0 - d22
    c1 = f1 * p11 + f2 * p12             # capture of species 1 on the surface layer
    c2 = f1 * p21 + f2 * p22
    a1 = r1 * q11 + r2 * q21             # release of static species 1 by the flow
    a2 = r1 * q12 + r2 * q22
    E1 = gamma * (r1 * c1 - f1 * a1) + kappa * r1 * d2S
    E2 = gamma * (r2 * c2 - f2 * a2) + kappa * r2 * d2S
    dE1 = (i1 * (gamma * (c1 - f1 * q11) + kappa * d2S),
           i2 * (-gamma * f1 * q21),
           gamma * (r1 * (p11 - p12) - a1),
           gamma * (-r1 * (f1 * d11 + f2 * d12) - f1 * (r1 * e11 + r2 * e21)),
           kappa * r1)
    dE2 = (i1 * (-gamma * f2 * q12),
           i2 * (gamma * (c2 - f2 * q22) + kappa * d2S),
           gamma * (r2 * (p21 - p22) + a2),
           gamma * (-r2 * (f1 * d21 + f2 * d22) - f2 * (r1 * e12 + r2 * e22)),
           kappa * r2)
    return E1, E2, dE1, dE2


@jit
def surface_layer(L, phi, E1, E2):
    """``dphi/dt = (E_1 - phi (E_1 + E_2)) / L_a`` and its partials
    ``(by E_1, by E_2, by phi at fixed E)``."""
    inv = 1.0 / L
    return ((1.0 - phi) * E1 - phi * E2) * inv, (1.0 - phi) * inv, -phi * inv, \
        -(E1 + E2) * inv


@jit
def _capture_map(gamma, kappa, m, R1, R2, phi, sigma, d2S, E1, E2, d1, d2):
    for i in range(R1.shape[0]):
        E1[i], E2[i], a, b = capture(gamma, kappa, m, R1[i], R2[i], phi[i], sigma[i],
                                     d2S[i])
        for k in range(5):
            d1[k, i] = a[k]
            d2[k, i] = b[k]


def capture_array(gamma: float, kappa: float, m: MixtureParameters, R1, R2, phi, sigma,
                  d2S=0.0, jac: bool = False):
    """:func:`capture` on arrays: ``(E_1, E_2)``, with ``jac=True`` also the partials as
    two ``(5, ...)`` arrays (order of :func:`capture`)."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                   for a in (R1, R2, phi, sigma, d2S)))
    shape = arrays[0].shape
    flat = [np.ascontiguousarray(a).ravel() for a in arrays]
    E1, E2 = np.empty(flat[0].size), np.empty(flat[0].size)
    d1, d2 = np.empty((5, E1.size)), np.empty((5, E1.size))
    _capture_map(float(gamma), float(kappa), MixtureParameters(*map(float, m)), *flat,
                 E1, E2, d1, d2)
    if not jac:
        return E1.reshape(shape), E2.reshape(shape)
    return (E1.reshape(shape), E2.reshape(shape), d1.reshape((5,) + shape),
            d2.reshape((5,) + shape))
