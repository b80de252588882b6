"""The registry of the model's variants: the one place that tells them apart.

A variant is keyed by its number of axes (``grid.cells`` a number: 1, a list ``[nx, ny]``:
2) and of species (``model.species``).  Its :class:`Variant` entry hands the run everything
that differs between the variants: the system and the problem built from a config, the
memory estimate, the output Dataset and the solver policy (the linear solver ``auto``
means, the preconditioner of GMRES).  :func:`variant_of` looks a config's variant up; the
pipeline asks it once per run, and no module outside this one and :mod:`bcre_mol.models`
branches on the variant (a test reads the source to hold that).

A new combination is a system and its kernels (:mod:`bcre_mol.models`), its problem and
Dataset, and one entry of :data:`VARIANTS`.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import xarray as xr

from bcre_mol.config.schema import Config
from bcre_mol.errors import ConfigError
from bcre_mol.integrators.cvode import IntegrationResult
from bcre_mol.models.base import ModelSystem
from bcre_mol.pipeline.mixture import (build_mixture_problem, build_mixture_system,
                                       mixture_dataset, mixture_sizes)
from bcre_mol.pipeline.problem import (Problem, build_problem, build_system,
                                       choose_linear_solver, line_dataset, line_sizes)
from bcre_mol.pipeline.resources import MemoryEstimate, StateSizes, check_memory as check_sizes
from bcre_mol.pipeline.resources import estimate_memory as estimate_sizes
from bcre_mol.pipeline.surface import (SURFACE_KRYLOV_DIM, build_surface_problem,
                                       build_surface_system, check_surface_memory,
                                       estimate_surface_memory, surface_dataset,
                                       surface_linear_solver, surface_preconditioner)

__all__ = ["VARIANTS", "Preconditioning", "Variant", "check_memory", "estimate_memory",
           "variant_key", "variant_of"]


@dataclass(frozen=True)
class Preconditioning:
    """How the linear solver of a run is set up: the system whose Jacobian preconditions
    (or is) the Newton matrix, an optional preconditioner object (the line relaxation),
    and further options of the integrator (GMRES' Krylov dimension)."""

    system: ModelSystem
    factor: object | None = None
    options: dict = field(default_factory=dict)


def _direct(problem: Problem, linear_solver: str) -> Preconditioning:
    """A line's and a mixture's policy: the system's own Jacobian, whatever the solver."""
    return Preconditioning(problem.system)


def _surface_preconditioning(problem: Problem, linear_solver: str) -> Preconditioning:
    """A surface's policy: GMRES preconditioned with the Jacobian of the first-order twin
    (:meth:`~bcre_mol.models.surface.system.SurfaceSystem.preconditioner_system`),
    factorised or relaxed line by line (``solver.preconditioner``)."""
    if linear_solver != "gmres":
        return Preconditioning(problem.system)
    pre = problem.system.preconditioner_system()
    factor = (pre.line_relaxation() if surface_preconditioner(problem.config) == "lines"
              else None)
    return Preconditioning(pre, factor, {"krylov_dim": SURFACE_KRYLOV_DIM})


def _estimate(sizes: Callable[[Config], StateSizes]):
    def estimate(cfg: Config) -> MemoryEstimate:
        return estimate_sizes(cfg, sizes(cfg), choose_linear_solver(cfg))
    return estimate


def _check(sizes: Callable[[Config], StateSizes]):
    def check(cfg: Config, available: tuple[int, str] | None = None) -> MemoryEstimate:
        return check_sizes(estimate_sizes(cfg, sizes(cfg), choose_linear_solver(cfg)), cfg,
                           available)
    return check


@dataclass(frozen=True)
class Variant:
    """What the run needs of one variant (module doc)."""

    name: str
    axes: int
    species: int
    #: the semi-discrete system of a config on a grid (``sources=False``: a structural copy)
    build_system: Callable[..., ModelSystem]
    #: everything a run integrates, from a validated config
    build_problem: Callable[[Config], Problem]
    #: the estimated peak memory of a run (bytes, or a :class:`MemoryEstimate`)
    estimate_memory: Callable[[Config], object]
    #: refuse a run too big for the memory (one line naming the key), else its estimate
    check_memory: Callable[..., object]
    #: the output Dataset of a result, given the run's attributes
    dataset: Callable[[Problem, IntegrationResult, dict], xr.Dataset]
    #: ``solver.linear_solver`` (or the one requested) resolved for a config
    linear_solver: Callable[[Config, str | None], str]
    #: the Newton matrix's preconditioning for the resolved linear solver
    preconditioning: Callable[[Problem, str], Preconditioning]


LINE = Variant("line", 1, 1, build_system, build_problem, _estimate(line_sizes),
               _check(line_sizes), line_dataset, choose_linear_solver, _direct)
SURFACE = Variant("surface", 2, 1, build_surface_system, build_surface_problem,
                  estimate_surface_memory, check_surface_memory, surface_dataset,
                  surface_linear_solver, _surface_preconditioning)
MIXTURE = Variant("mixture", 1, 2, build_mixture_system, build_mixture_problem,
                  _estimate(mixture_sizes), _check(mixture_sizes), mixture_dataset,
                  choose_linear_solver, _direct)

#: (number of axes, number of species) -> the variant
VARIANTS: dict[tuple[int, int], Variant] = {
    (v.axes, v.species): v for v in (LINE, SURFACE, MIXTURE)}


def variant_key(cfg: Config) -> tuple[int, int]:
    """``(axes, species)`` of a config: 2 axes when ``grid.cells`` is ``[nx, ny]``."""
    return (2 if cfg.grid.surface else 1), cfg.model.species


def variant_of(cfg: Config) -> Variant:
    """The registered variant of a config; a combination that has none is refused in one
    line naming the keys."""
    key = variant_key(cfg)
    try:
        return VARIANTS[key]
    except KeyError:
        known = ", ".join(f"{a} axes x {s} species" for a, s in VARIANTS)
        raise ConfigError(f"grid.cells with {key[0]} axes and model.species = {key[1]}: "
                          f"not a variant of the model (there are {known})") from None


def estimate_memory(cfg: Config):
    """The estimated peak memory of running ``cfg`` (its variant's estimate)."""
    return variant_of(cfg).estimate_memory(cfg)


def check_memory(cfg: Config, available: tuple[int, str] | None = None):
    """Refuse a run of ``cfg`` too big for the memory (its variant's check)."""
    return variant_of(cfg).check_memory(cfg, available)
