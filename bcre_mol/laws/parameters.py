"""The physical parameters of a run, and the registry of the laws that read them.

A law (an exchange law ``dS/dt = E``, a velocity law ``v``) is written once, as a small
compiled function of *local* quantities (floats) and the :class:`Parameters`, returning
its value and its partial derivatives.  The cell loops of :mod:`bcre_mol.models.line.kernels` call
these functions through a dispatch on the law's number; :class:`Law` also applies the
same function to numpy arrays (for diagnostics, tests and the splitting reference).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np


class Parameters(NamedTuple):
    """Parameters of the BCRE family (names as in ``[parameters]`` of the config).

    ``gamma`` exchange rate, ``kappa`` curvature coefficient, ``xi`` shielding
    thickness xi', ``rho_s``/``rho_r`` static/rolling densities (eqs. Sfim, Rfim),
    ``tan_theta_r`` tangent of the angle of repose, ``diffusion`` D of eq. B1,
    ``v`` constant velocity, ``alpha, beta, delta`` of the gradient expansion
    ``v = alpha dR/dx + beta R + delta``, ``v_s`` velocity up a positive slope
    (eq. velo), ``slope_switch_width`` optional width (in ``dh/dx``) of a smoothed
    switch between the two branches of eq. velo (0: the paper's sharp switch),
    ``beta_e`` thermodynamic exchange coefficient (eq. EE2), ``mu`` mobility of the
    ``descent`` law ``v = -mu grad h``, ``v_y`` the ``y`` component of the constant
    velocity on a surface.

    A named tuple of floats, so that compiled code reads ``p.gamma`` directly.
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
    mu: float = 1.0
    v_y: float = 0.0

    @classmethod
    def from_mapping(cls, m) -> "Parameters":
        """The parameters of a mapping (a config's ``[parameters]``), as floats; keys that
        are not parameters are ignored, missing ones take their defaults."""
        return cls(**{k: float(v) for k, v in m.items() if k in cls._fields})

    def as_array(self) -> np.ndarray:
        """The parameters as one float array, in field order: what the compiled laws take."""
        return np.array(self, dtype=float)


class Law:
    """One law of a family: its config ``name``, its number ``kind`` in the family's
    dispatch, the local quantities it ``needs``, and the compiled ``scalar`` function.

    Calling it applies the scalar function to arrays: ``law(p, R=..., absdS=..., jac=False)``
    returns the value (broadcast over the arguments), or with ``jac=True``
    ``(value, {name: partial})`` for the names in :attr:`needs`.
    """

    def __init__(self, family: "LawFamily", name: str, kind: int, needs: tuple[str, ...],
                 scalar: Callable):
        self.family, self.name, self.kind, self.needs = family, name, kind, needs
        self.scalar = scalar
        self.law_name = name
        self.__doc__ = scalar.__doc__
        self.__name__ = getattr(scalar, "__name__", name)

    def __call__(self, p: Parameters, *, jac: bool = False, like=None, **local):
        fam = self.family
        missing = [k for k in self.needs if k not in local]
        if missing:
            raise TypeError(f"{self.name}: missing local quantities {missing}")
        arrays = [np.asarray(local.get(k, 0.0), dtype=float) for k in fam.locals]
        if like is not None:
            arrays.append(np.asarray(like, dtype=float))
        shaped = np.broadcast_arrays(*arrays)
        shape = shaped[0].shape
        flat = [np.array(a, dtype=float).ravel() for a in shaped[:len(fam.locals)]]
        value = np.empty(flat[0].shape)
        partials = np.empty((len(fam.locals), flat[0].size))
        fam.array_map(self.kind, Parameters(*map(float, p)), *flat, value, partials)
        value = value.reshape(shape)
        if not jac:
            return value
        return value, {k: partials[fam.locals.index(k)].reshape(shape) for k in self.needs}

    def __repr__(self) -> str:
        return f"<{self.family.name} law {self.name!r} (needs {', '.join(self.needs) or '-'})>"


class LawFamily(dict):
    """The laws of one kind (``{config name: Law}``) with the family's local quantities
    (the argument order of every scalar law after ``p``) and its compiled array map
    ``array_map(kind, p, *locals, value, partials)``."""

    def __init__(self, name: str, local_names: tuple[str, ...]):
        super().__init__()
        self.name = name
        self.locals = local_names
        self.array_map = None

    def register(self, name: str, kind: int, needs: tuple[str, ...]):
        """Decorator: ``@family.register("name", kind=K, needs=(...))`` on a compiled law."""
        def deco(fn):
            if any(law.kind == kind for law in self.values()):
                raise ValueError(f"{self.name} law number {kind} is taken")
            self[name] = Law(self, name, kind, needs, fn)
            return fn
        return deco

    def kind(self, name: str) -> int:
        """The number of law ``name`` in the family's dispatch."""
        return self[name].kind
