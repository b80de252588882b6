"""A mixture (``model.species = 2``) from config to problem, and its result to a Dataset.

The counterpart of :mod:`bcre_mol.pipeline.problem` for two species: the system
(:func:`build_mixture_system`), the problem (:func:`build_mixture_problem`), what the memory
estimate needs (:func:`mixture_sizes`) and the Dataset (:func:`mixture_dataset`); the
registry (:mod:`bcre_mol.pipeline.variants`) hands them to the run.

The mixture's Dataset (:func:`mixture_dataset`) holds everything a single-species result
holds, for the totals ``R = R_1 + R_2``, ``S = S_1 + S_2`` (so plots, sweeps and
convergence studies read it as they read one species), plus ``R1, R2, S1, S2, phi``,
``deposit_fraction`` on ``(t, x)`` and each species' mass balance on ``t``.
"""
from __future__ import annotations


import numpy as np
import xarray as xr

from bcre_mol.discretisation import UniformGrid

from bcre_mol.laws.capture import MixtureParameters, repose_slopes
from bcre_mol.config.schema import Config
from bcre_mol.errors import ConfigError
from bcre_mol.models.mixture.system import SPECIES, MixtureBoundaries, MixtureSystem
from bcre_mol.integrators.cvode import IntegrationResult
from bcre_mol.io.dataset import build_dataset, last_state, open_dataset
from bcre_mol.pipeline.resources import StateSizes
from bcre_mol.pipeline.problem import (Problem, check_rolling, ghost_cells, grid_of,
                                       initial_field, output_times, parameters_of,
                                       restart_rolling, source_function, timed_warm_up)

__all__ = ["build_mixture_problem", "build_mixture_system", "deposit_fraction",
           "mixture_dataset", "mixture_parameters", "mixture_sizes",
           "DEPOSIT_THRESHOLD"]

#: ``deposit_fraction`` is left undefined (NaN) where a cell's deposit over an output
#: interval is below this fraction of the interval's largest deposit: a layer that thin
#: is not drawn, and its composition would be the solver's noise
DEPOSIT_THRESHOLD = 1e-4


def mixture_parameters(cfg: Config) -> MixtureParameters:
    """The :class:`MixtureParameters` of ``[parameters]`` (angles as repose slopes)."""
    p = cfg.parameters
    angles = [angle for row in p.repose_angles(SPECIES) for angle in row]
    return MixtureParameters(*repose_slopes(angles, p.rho_s),
                             *(p.mixture_value(key) for key in ("active_layer", "switch_width")),
                             *p.species_speeds(SPECIES))


def inflow_fraction(cfg: Config) -> float:
    """The fraction of species 1 in the inflow (``boundary.inflow_fraction`` or the first
    of ``boundary.inflow_fractions``), default an even mixture."""
    return cfg.boundary.inflow_composition(SPECIES)[0]


def build_mixture_system(cfg: Config, grid: UniformGrid, *, sources: bool = True,
                         ) -> MixtureSystem:
    """The two-species system of ``cfg`` on ``grid`` (``sources=False``: a structural
    copy, as :func:`bcre_mol.pipeline.problem.build_system`)."""
    gR, gS = ghost_cells(cfg, grid.cells)
    b, m, num = cfg.boundary, cfg.model, cfg.numerics
    return MixtureSystem(
        grid=grid, params=parameters_of(cfg), mixture=mixture_parameters(cfg),
        rolling=m.rolling, velocity=m.velocity, advection=num.advection,
        limiter=num.limiter, slope=num.slope, ghost_R=gR, ghost_S=gS,
        boundaries=MixtureBoundaries(b.left, b.right, b.inflow_flux, inflow_fraction(cfg)),
        **({f"source_R{a}": source_function(cfg, key, {"x": grid.centres}, text)
            if sources else None
            for a, (key, text) in enumerate(cfg.source.rolling_entries(SPECIES), start=1)}))


def initial_mixture(cfg: Config, grid: UniformGrid):
    """``(R1, R2, S1, S2, phi)`` of ``[initial]``: ``S1``, ``S2`` given, or ``S`` split
    by ``phi`` (``S_1 = phi S``)."""
    x = grid.centres
    mesh = {"x": x}
    rolling = cfg.initial.rolling_entries(SPECIES)
    R1, R2 = (initial_field(cfg, key, mesh, text) for key, text in rolling)
    phi = initial_field(cfg, "phi", mesh)
    for (key, _), R in zip(rolling, (R1, R2)):
        check_rolling(key, R, mesh)
    if np.any((phi < 0) | (phi > 1)):
        bad = x[np.argmax((phi < 0) | (phi > 1))]
        raise ConfigError(f"initial.phi: a fraction must be in [0, 1], but is "
                          f"{phi[np.argmax((phi < 0) | (phi > 1))]:.3g} at x = {bad:.6g}")
    static = cfg.initial.static_entries(SPECIES)
    if static is not None:
        S1, S2 = (initial_field(cfg, key, mesh, text) for key, text in static)
    else:
        S = initial_field(cfg, "S", mesh)
        S1, S2 = phi * S, (1.0 - phi) * S
    return R1, R2, S1, S2, phi


MIXTURE_FIELDS = ("R1", "R2", "S1", "S2", "phi")


def last_mixture_state(path, grid: UniformGrid):
    """``(t, R1, R2, S1, S2, phi)`` at the last time of a mixture's result file, for
    ``initial.from`` (the file and its grid checked as for one species)."""
    t0, _, _ = last_state(path, x_expected=grid.centres)
    ds = open_dataset(path)
    missing = [name for name in MIXTURE_FIELDS if name not in ds.variables]
    if missing:
        raise ConfigError(f"initial.from: '{path}' is not the result of a mixture (it has "
                          f"no {', '.join(missing)}); model.species = 2 restarts from one")
    fields = [np.array(ds[name].values[-1], dtype=float) for name in MIXTURE_FIELDS]
    if not all(np.all(np.isfinite(f)) for f in fields):
        raise ConfigError(f"initial.from: the last state in '{path}' is not finite")
    return (t0, *fields)


def build_mixture_problem(cfg: Config) -> Problem:
    """Everything a mixture run integrates, from a validated config."""
    grid = grid_of(cfg)
    system = build_mixture_system(cfg, grid)
    if cfg.initial.restart is not None:
        t0, R1, R2, S1, S2, phi = last_mixture_state(cfg.initial.restart, grid)
        R1, R2 = (restart_rolling(cfg, R, {"x": grid.centres}) for R in (R1, R2))
    else:
        t0 = 0.0
        R1, R2, S1, S2, phi = initial_mixture(cfg, grid)
    t_out = output_times(cfg, t0)
    for source in (system.source_R1, system.source_R2):
        if source is not None:
            source(t0)
    system.set_reference({"S1": S1, "S2": S2})
    warm = timed_warm_up(system)
    return Problem(cfg, grid, system.p, system, system.pack({"R1": R1, "R2": R2, "S1": S1, "S2": S2,
                                                     "phi": phi}), t_out, warm)


#: cells of the copies of a two-species system that give its band and density
_SMALL_CELLS = 16


def _small_system_shape(cfg: Config) -> tuple[tuple[int, int], float]:
    """``((lower, upper), non-zeros per state)`` of a two-species Jacobian, read off copies
    of the system on 16 and 32 cells (the single-species shape is a formula,
    :func:`bcre_mol.pipeline.problem.jacobian_shape_of`): the band of a non-periodic system does not depend on the
    number of cells, and its non-zeros grow linearly with it (the slope between the two
    copies leaves out the ends)."""
    shapes = []
    for cells in (_SMALL_CELLS, 2 * _SMALL_CELLS):
        grid = UniformGrid(cfg.grid.x_min, cfg.grid.x_max, cells)
        system = build_mixture_system(cfg, grid, sources=False)
        a = system.assembler
        shapes.append(((int(a.lower), int(a.upper)), a.nnz, system.size))
    (band, nnz0, size0), (_, nnz1, size1) = shapes
    return band, (nnz1 - nnz0) / (size1 - size0)


def mixture_sizes(cfg: Config) -> StateSizes:
    """What the memory estimate needs of a mixture: 5 fields per cell, 6 masses, 13 Dataset
    arrays per output time, the Jacobian's band and density read off small copies."""
    (lower, upper), density = _small_system_shape(cfg)
    return StateSizes(5, 6, 13, lower, upper, int(density * (5 * cfg.grid.cells + 6)) + 1)


# ------------------------------------------------------------------------- output
def deposit_fraction(S1: np.ndarray, S2: np.ndarray,
                     threshold: float = DEPOSIT_THRESHOLD) -> np.ndarray:
    """The fraction of species 1 in what was deposited in each cell over each output
    interval: ``d_1 / (d_1 + d_2)`` with ``d_a = max(S_a(t_k) - S_a(t_{k-1}), 0)``; NaN
    at the first time and where ``d_1 + d_2`` is below ``threshold`` times the largest
    deposit of the interval (:data:`DEPOSIT_THRESHOLD`)."""
    S1, S2 = np.asarray(S1, float), np.asarray(S2, float)
    out = np.full(S1.shape, np.nan)
    if S1.shape[0] < 2:
        return out
    d1 = np.maximum(np.diff(S1, axis=0), 0.0)
    d2 = np.maximum(np.diff(S2, axis=0), 0.0)
    total = d1 + d2
    largest = total.max(axis=1, keepdims=True)
    keep = (total > threshold * largest) & (total > 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out[1:] = np.where(keep, d1 / np.where(keep, total, 1.0), np.nan)
    return out


def _attrs(long_name: str, description: str = "") -> dict:
    a = {"units": "1", "long_name": long_name}
    if description:
        a["description"] = description
    return a


def mixture_dataset(problem: Problem, result: IntegrationResult, attrs: dict) -> xr.Dataset:
    """The Dataset of a mixture run (module doc)."""
    system, grid, p = problem.system, problem.grid, problem.params
    Y, t = result.y, result.t
    f = system.fields(Y)
    d = system.diagnostics(Y)
    v, E = d["v"], d["E1"] + d["E2"]
    Q = system.mass_states(Y)
    ds = build_dataset(
        x=grid.centres, x_edges=grid.edges, t=t, R=f["R1"] + f["R2"], S=f["S1"] + f["S2"],
        v=v, exchange=E, inflow=Q["Q_in1"] + Q["Q_in2"],
        outflow=Q["Q_out1"] + Q["Q_out2"], source=Q["Q_src1"] + Q["Q_src2"],
        rho_s=p.rho_s, rho_r=p.rho_r, dx=grid.dx, attrs=attrs)
    tx = ("t", "x")
    for a in (1, 2):
        ds[f"R{a}"] = (tx, np.array(f[f"R{a}"]), _attrs(
            f"rolling mass per unit length of species {a}"))
        ds[f"S{a}"] = (tx, np.array(f[f"S{a}"]), _attrs(
            f"static mass per unit length of species {a}"))
    ds["phi"] = (tx, np.array(f["phi"]), _attrs(
        "fraction of species 1 in the static surface layer"))
    ds["deposit_fraction"] = (tx, deposit_fraction(f["S1"], f["S2"]), _attrs(
        "fraction of species 1 in the deposit of the output interval",
        f"d1 / (d1 + d2), d_a = max(S_a(t_k) - S_a(t_(k-1)), 0); NaN at the first time and "
        f"where the deposit is below {DEPOSIT_THRESHOLD:g} of the interval's largest"))
    for a in (1, 2):
        mass = np.sum(f[f"R{a}"] + f[f"S{a}"], axis=1) * grid.dx
        qi, qo, qs = Q[f"Q_in{a}"], Q[f"Q_out{a}"], Q[f"Q_src{a}"]
        ds[f"mass_{a}"] = ("t", mass, _attrs(f"mass of species {a}",
                                             f"sum_i (R{a}_i + S{a}_i) dx"))
        ds[f"inflow_{a}"] = ("t", np.array(qi), _attrs(
            f"cumulative mass of species {a} in through the left face"))
        ds[f"outflow_{a}"] = ("t", np.array(qo), _attrs(
            f"cumulative mass of species {a} out through the right face"))
        ds[f"source_{a}"] = ("t", np.array(qs), _attrs(
            f"cumulative mass of species {a} added by sources"))
        ds[f"mass_error_{a}"] = ("t", mass - mass[0] - qi + qo - qs, _attrs(
            f"mass balance error of species {a}",
            f"mass_{a}(t) - mass_{a}(t0) - inflow_{a}(t) + outflow_{a}(t) - source_{a}(t)"))
    return ds
