"""The physical parameters of a run, as one immutable record."""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable


@dataclass(frozen=True)
class Parameters:
    """Parameters of the BCRE family (names as in ``[parameters]`` of the config).

    ``gamma`` exchange rate, ``kappa`` curvature coefficient, ``xi`` shielding
    thickness xi', ``rho_s``/``rho_r`` static/rolling densities (eqs. Sfim, Rfim),
    ``tan_theta_r`` tangent of the angle of repose, ``diffusion`` D of eq. B1,
    ``v`` constant velocity, ``alpha, beta, delta`` of the gradient expansion
    ``v = alpha dR/dx + beta R + delta``, ``v_s`` velocity up a positive slope
    (eq. velo), ``slope_switch_width`` optional width (in ``dh/dx``) of a smoothed
    switch between the two branches of eq. velo (0: the paper's sharp switch),
    ``beta_e`` thermodynamic exchange coefficient (eq. EE2).
    """

    gamma: float = 1.0
    kappa: float = 0.0
    xi: float = 0.1
    rho_s: float = 1.0
    rho_r: float = 1.0
    tan_theta_r: float = 0.5
    diffusion: float = 0.0
    v: float = 1.0
    alpha: float = 0.0
    beta: float = 0.0
    delta: float = 1.0
    v_s: float = 0.1
    slope_switch_width: float = 0.0
    beta_e: float = 1.0

    @classmethod
    def from_mapping(cls, m) -> "Parameters":
        names = {f.name for f in fields(cls)}
        return cls(**{k: float(v) for k, v in m.items() if k in names})


def law_registry(registry: dict[str, Callable]):
    """Decorator factory: ``@register("name", needs=(...))`` stores a law under its config
    name in ``registry`` and records the local quantities it reads as ``law.needs``."""
    def register(name: str, needs: tuple[str, ...]):
        def deco(fn):
            fn.needs = needs
            fn.law_name = name
            registry[name] = fn
            return fn
        return deco
    return register
