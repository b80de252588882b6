"""Rolling equations: how the exchange ``E = dS/dt`` and diffusion enter ``dR/dt``.

``conservative`` (eqs. MC / FBE1): ``dR/dt + d(vR)/dx = -dS/dt``: what the static
phase loses the rolling phase gains, so ``R + S`` is conserved for any ``v``.

``bcre`` (eq. B1): ``dR/dt = -d(vR)/dx + d(D dR/dx)/dx - dh/dt`` with
``h = S / rho_s``: the rolling *mass* gains what the static phase loses in
*height*, so ``d(R + S)/dt = (1 - 1/rho_s) E``: total mass is not conserved
unless ``rho_s = 1`` (the paper's section 2).
"""
from __future__ import annotations

from dataclasses import dataclass

from bcre_mol.laws.parameters import Parameters


@dataclass(frozen=True)
class RollingLaw:
    """A rolling equation as its two coefficients: ``dR/dt`` contains
    ``-exchange_factor * E`` (1 for eq. MC; ``1 / rho_s`` for eq. B1, the height ``dh/dt``)
    and the diffusion flux ``-diffusion * dR/dx`` (eq. B1's ``D``; 0 for eq. MC)."""

    name: str
    exchange_factor: float   # dR/dt contains -exchange_factor * E
    diffusion: float         # D of the flux -D dR/dx


def rolling_law(name: str, p: Parameters) -> RollingLaw:
    """The rolling equation ``name`` for parameters ``p``."""
    if name == "conservative":
        return RollingLaw(name, 1.0, 0.0)
    if name == "bcre":
        return RollingLaw(name, 1.0 / p.rho_s, p.diffusion)
    raise ValueError(f"unknown rolling equation {name!r}")


ROLLING_LAWS = ("conservative", "bcre")
