"""From a validated :class:`~bcre_mol.config.schema.Config` to a ready-to-integrate problem:
the grid, the ghost cells of each boundary kind, the semi-discrete system, the
initial state (expressions or a restart file) and the output times.
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bcre_mol.discretisation import GhostCells, UniformGrid

from bcre_mol.config.schema import Config
from bcre_mol.errors import ConfigError
from bcre_mol.config.expressions import compile_expression
from bcre_mol.integrators.cvode import IntegrationResult
from bcre_mol.io.dataset import build_dataset, last_state
from bcre_mol.laws.parameters import Parameters
from bcre_mol.laws.rolling import rolling_law
from bcre_mol.models.line.system import (GHOSTS, Boundaries, SemiDiscreteSystem,
                                        jacobian_shape, jacobian_structure)
from bcre_mol.pipeline.resources import StateSizes

#: ghost kind of the rolling phase for each boundary name (``bcre_mol.discretisation.ghost``)
ROLLING_GHOSTS = {"wall": "even", "inflow": "constant", "outflow": "constant",
                  "periodic": "periodic"}
#: ghost kind of the static phase: ``free`` = zero curvature, ``fixed`` = face value held
STATIC_GHOSTS = {"free": "linear", "fixed": "odd"}


@dataclass
class Problem:
    """What a run integrates: a config made ready to integrate, with its grid, its physical
    parameters, the semi-discrete system of its variant, the initial state ``y0`` (in the
    system's layout) and the output times ``t_out``.  ``compile_time_s``: the seconds the
    system's warm-up took (loading its kernels from the cache, or compiling them the first
    time), before the integrator's clock starts."""

    config: Config
    grid: UniformGrid
    params: Parameters
    system: SemiDiscreteSystem
    y0: np.ndarray
    t_out: np.ndarray
    compile_time_s: float = 0.0


def ghost_cells(cfg: Config, n: int) -> tuple[GhostCells, GhostCells]:
    """Ghost-cell builders ``(rolling, static)`` for the ``[boundary]`` of ``cfg``."""
    b = cfg.boundary
    gR = GhostCells(n, GHOSTS, ROLLING_GHOSTS[b.left], ROLLING_GHOSTS[b.right])
    if b.left == "periodic":
        gS = GhostCells(n, GHOSTS, "periodic", "periodic")
    else:
        gS = GhostCells(n, GHOSTS, STATIC_GHOSTS[b.static_left], STATIC_GHOSTS[b.static_right],
                        b.static_left_value, b.static_right_value)
    return gR, gS


def _where(mesh: Mapping[str, np.ndarray], k: int) -> str:
    """``"x = .., y = .."``: the coordinates of the cell of flat index ``k``."""
    return ", ".join(f"{axis} = {c.flat[k]:.6g}" for axis, c in mesh.items())


def source_function(cfg: Config, name: str, mesh: Mapping[str, np.ndarray],
                    text: str | None = None):
    """``s(t) -> array`` at the cell centres ``mesh`` for ``source.<name>``, or ``None``
    (``text``: the expression, when ``name`` is an entry of a list such as
    ``rolling[0]``; else the key's).

    ``mesh`` maps each axis to the coordinates of the cell centres (``{"x": x}`` on a line,
    ``{"x": X, "y": Y}`` on a surface): the expression's variables are the axes and ``t``.
    A source that does not depend on ``t`` is evaluated once and marked ``constant``, so
    that the system hands CVODE its bare compiled kernel."""
    text = getattr(cfg.source, name) if text is None else text
    if text is None:
        return None
    expr = compile_expression(text, key=f"source.{name}", variables=(*mesh, "t"))
    shape = next(iter(mesh.values())).shape

    def evaluate(t: float) -> np.ndarray:
        val = np.broadcast_to(expr(**mesh, t=np.float64(t)), shape).astype(float)
        if not np.all(np.isfinite(val)):
            k = int(np.argmax(~np.isfinite(val).ravel()))
            raise ConfigError(f"source.{name}: not finite at {_where(mesh, k)}, t = {t:.6g}")
        return val

    if not expr.depends_on("t"):
        cached = evaluate(0.0)
        fn = lambda t, _c=cached: _c            # noqa: E731 - a constant source
        fn.constant = True
        return fn
    return evaluate


def initial_field(cfg: Config, key: str, mesh: Mapping[str, np.ndarray],
                  text: str | None = None) -> np.ndarray:
    """``initial.<key>`` at the cell centres ``mesh`` (as :func:`source_function`;
    ``text``, the expression of a list's entry ``key``)."""
    expr = compile_expression(getattr(cfg.initial, key) if text is None else text,
                              key=f"initial.{key}", variables=tuple(mesh))
    shape = next(iter(mesh.values())).shape
    val = np.broadcast_to(expr(**mesh), shape).astype(float)
    if not np.all(np.isfinite(val)):
        k = int(np.argmax(~np.isfinite(val).ravel()))
        raise ConfigError(f"initial.{key}: not finite at {_where(mesh, k)} (NaN or inf)")
    return val


def initial_phase(cfg: Config, mesh: Mapping[str, np.ndarray], mass: str, height: str,
                  rho: float) -> tuple[np.ndarray, str]:
    """A phase of ``[initial]`` as a mass: ``initial.<mass>``, or ``rho`` times
    ``initial.<height>``; and the key it came from."""
    key = mass if getattr(cfg.initial, mass) is not None else height
    val = initial_field(cfg, key, mesh)
    return (val if key == mass else rho * val), key


def check_rolling(key: str, R: np.ndarray, mesh: Mapping[str, np.ndarray]) -> None:
    """Refuse (one line naming ``initial.<key>``) a rolling phase with a negative value."""
    if np.any(R < 0):
        k = int(np.argmax((R < 0).ravel()))
        raise ConfigError(f"initial.{key}: the rolling phase must be >= 0, but is "
                          f"{R.min():.3g} at {_where(mesh, k)}")


#: a restart's rolling phase may undershoot 0 by this many times ``solver.atol``: the
#: explicit methods keep ``R >= 0`` only to within their tolerances (measured: -0.23
#: atol in the tail of the default example under ``erk``), and such a state is clipped
#: at 0 (:func:`restart_rolling`); a deeper one is refused
RESTART_UNDERSHOOT = 100.0


def restart_rolling(cfg: Config, R: np.ndarray, mesh: Mapping[str, np.ndarray]
                    ) -> np.ndarray:
    """The rolling phase read from ``initial.from``, its undershoots of at most
    :data:`RESTART_UNDERSHOOT` ``solver.atol`` below 0 clipped at 0 (what an explicit
    method leaves within its tolerance; CVODE's ``R >= 0`` constraint refuses a first
    state below 0); a deeper one is refused in one line (:func:`check_rolling`)."""
    R = np.asarray(R, float)
    if np.all(R >= -RESTART_UNDERSHOOT * cfg.solver.atol):
        return np.maximum(R, 0.0)
    check_rolling("from", R, mesh)
    return R


def initial_state(cfg: Config, grid: UniformGrid, params: Parameters):
    """``(t0, R, S)``: from the expressions, or from the last time of ``initial.from``."""
    mesh = {"x": grid.centres}
    if cfg.initial.restart is not None:
        t0, R, S = last_state(cfg.initial.restart, x_expected=grid.centres)
        R, key_R = restart_rolling(cfg, R, mesh), "from"
    else:
        t0 = 0.0
        R, key_R = initial_phase(cfg, mesh, "R", "r", params.rho_r)
        S, _ = initial_phase(cfg, mesh, "S", "h", params.rho_s)
    check_rolling(key_R, R, mesh)
    return t0, R, S


def output_times(cfg: Config, t0: float) -> np.ndarray:
    """Output times from ``t0`` to ``time.t_end``: evenly spaced, or the given list
    (with ``t0`` and ``t_end`` added when missing)."""
    t_end, outputs = cfg.time.t_end, cfg.time.outputs
    if t_end <= t0:
        raise ConfigError(f"time.t_end = {t_end:g}: must be after the start time t = {t0:g}"
                          + (" of initial.from" if cfg.initial.restart is not None else ""))
    if isinstance(outputs, int):
        times = np.linspace(t0, t_end, outputs)
    else:
        times = np.asarray(outputs, float)
        if times[0] < t0:
            raise ConfigError(f"time.outputs: times must be >= the start time t = {t0:g}")
        if times[0] > t0:
            times = np.concatenate([[t0], times])
        if times[-1] < t_end:
            times = np.concatenate([times, [t_end]])
    _check_spacing(cfg, times)
    return times


#: output times closer than this (relative to their size, and absolutely) cannot be told
#: apart by CVODE's clock (it refuses a stop time too close to the current time)
MIN_RELATIVE_GAP, MIN_GAP = 1e-12, 1e-100


def _check_spacing(cfg: Config, times: np.ndarray) -> None:
    gaps = np.diff(times)
    limit = np.maximum(MIN_RELATIVE_GAP * np.maximum(abs(times[:-1]), abs(times[1:])), MIN_GAP)
    bad = np.flatnonzero(gaps < limit)
    if bad.size:
        k = int(bad[0])
        outputs = cfg.time.outputs
        where = ("time.t_end" if isinstance(outputs, int) and outputs == 2 else
                 f"time.outputs = {outputs}" if isinstance(outputs, int) else "time.outputs")
        a, b = float(times[k]), float(times[k + 1])
        raise ConfigError(f"{where}: output times {a!r} and {b!r} are too close to integrate "
                          f"between (they must be at least {MIN_RELATIVE_GAP:g} times their "
                          f"size and {MIN_GAP:g} apart)")


def grid_of(cfg: Config) -> UniformGrid:
    """The finite-volume grid of ``[grid]``."""
    return UniformGrid(cfg.grid.x_min, cfg.grid.x_max, cfg.grid.cells)


def parameters_of(cfg: Config) -> Parameters:
    """The :class:`Parameters` of ``[parameters]`` (the laws' named tuple)."""
    return Parameters(**{name: getattr(cfg.parameters, name) for name in Parameters._fields})


def build_system(cfg: Config, grid: UniformGrid, *, sources: bool = True,
                 ) -> SemiDiscreteSystem:
    """The semi-discrete system of ``cfg`` on ``grid`` (``sources=False``: without the
    sources, which add no Jacobian entry)."""
    params = parameters_of(cfg)
    gR, gS = ghost_cells(cfg, grid.cells)
    b, m, num = cfg.boundary, cfg.model, cfg.numerics
    return SemiDiscreteSystem(
        grid=grid, params=params, rolling=m.rolling, exchange=m.exchange,
        velocity=m.velocity, advection=num.advection, limiter=num.limiter,
        slope=num.slope, ghost_R=gR, ghost_S=gS,
        boundaries=Boundaries(b.left, b.right, b.inflow_flux),
        source_R=source_function(cfg, "R", {"x": grid.centres}) if sources else None,
        source_S=source_function(cfg, "S", {"x": grid.centres}) if sources else None,
    )


def build_problem(cfg: Config) -> Problem:
    """Everything :func:`bcre_mol.simulate` integrates, built from a validated config."""
    grid = grid_of(cfg)
    system = build_system(cfg, grid)
    params = system.p
    t0, R, S = initial_state(cfg, grid, params)
    t_out = output_times(cfg, t0)
    for source in (system.source_R, system.source_S):   # refused now, not at the first step
        if source is not None:
            source(t0)
    system.set_reference({"S": S})   # the state holds the change of S from here
    # the analytic Jacobian too where the linear solver uses it: loaded before the clock
    warm = timed_warm_up(system, jacobian=choose_linear_solver(cfg) != "band"
                         and cfg.solver.jacobian == "analytic")
    return Problem(cfg, grid, params, system, system.pack({"R": R, "S": S}), t_out, warm)


def timed_warm_up(system, **options) -> float:
    """Warm ``system`` up (``system.warm_up(**options)``: its kernels loaded from the
    cache or compiled) and return the seconds it took: the problem's ``compile_time_s``,
    the Dataset's attribute of that name."""
    start = time.perf_counter()
    system.warm_up(**options)
    return time.perf_counter() - start


def choose_linear_solver(cfg: Config, requested: str | None = None) -> str:
    """Resolve ``solver.linear_solver`` (or ``requested``) for a config.

    ``auto``: ``band`` (SUNDIALS' banded difference quotients, no Jacobian
    assembly, ``O(N)`` memory) unless the boundaries are periodic, whose
    wrap-around makes the band as wide as the grid; then ``gmres`` preconditioned
    by the sparse LU of ``I - gamma J`` with the analytic Jacobian.  Measured
    (default example, t_end = 1): band 0.77 s vs sparse 2.1 s vs gmres 1.7 s at
    4000 cells; periodic MUSCL advection at 400 cells, rtol 1e-10: gmres 3.4 s vs
    sparse (SuperLU_MT) 11.3 s.  ``benchmarks/run.py`` re-measures the choice.
    """
    requested = cfg.solver.linear_solver if requested is None else requested
    periodic = cfg.boundary.left == "periodic"
    if requested == "auto":
        return "gmres" if periodic else "band"
    if requested == "band" and periodic:
        raise ConfigError("solver.linear_solver = 'band': not with periodic boundaries "
                          "(the wrap-around couples the first and last cells, so the band "
                          "would be as wide as the grid); use sparse, gmres or auto")
    return requested


def choose_max_order(cfg: Config) -> int | None:
    """``solver.max_order``, or ``None`` when it is absent: then the driver chooses the BDF
    order cap from the advection frequency of the system (:class:`bcre_mol.integrators.cvode.
    OrderControl`), and Adams runs up to its own maximum."""
    return cfg.solver.max_order


def line_dataset(problem: Problem, result: IntegrationResult, attrs: dict):
    """The output Dataset of a run on a line (``docs/model.md``, "Output")."""
    system, grid, p = problem.system, problem.grid, problem.params
    Y = result.y
    f, d, Q = system.fields(Y), system.diagnostics(Y), system.mass_states(Y)
    return build_dataset(
        x=grid.centres, x_edges=grid.edges, t=result.t, R=f["R"], S=f["S"],
        v=d["v"], exchange=d["E"], inflow=Q["Q_in"], outflow=Q["Q_out"],
        source=Q["Q_src"], rho_s=p.rho_s, rho_r=p.rho_r, dx=grid.dx, attrs=attrs)


def jacobian_shape_of(cfg: Config) -> tuple[int, int, int]:
    """``(lower, upper, nnz)`` of the Jacobian pattern of ``cfg``'s system, from the sizes
    and the structure alone (:func:`bcre_mol.models.line.system.jacobian_shape`): nothing is built.
    Remembered for the last configs seen (a sweep asks for the same shape again)."""
    m, num, b, p = cfg.model, cfg.numerics, cfg.boundary, cfg.parameters
    key = (m.exchange, m.velocity, m.rolling, num.advection, num.slope, p.diffusion,
           p.rho_s, b.left, b.right, b.static_left, b.static_right, b.static_left_value,
           b.static_right_value, cfg.grid.cells)
    shape = _SHAPES.get(key)
    if shape is None:
        structure = jacobian_structure(
            exchange=m.exchange, velocity=m.velocity, advection=num.advection,
            slope=num.slope, diffusion=rolling_law(m.rolling, parameters_of(cfg)).diffusion,
            right=b.right)
        shape = jacobian_shape(structure, *ghost_cells(cfg, cfg.grid.cells))
        if len(_SHAPES) >= 256:
            _SHAPES.clear()
        _SHAPES[key] = shape
    return shape


#: the shapes of the configs seen last (:func:`jacobian_shape_of`)
_SHAPES: dict[tuple, tuple[int, int, int]] = {}


def line_sizes(cfg: Config) -> StateSizes:
    """What the memory estimate needs of a line: 2 fields per cell (``R``, ``s``), 3 masses,
    5 Dataset arrays per output (``R``, ``S``, ``v``, ``exchange`` and one temporary), the
    Jacobian's shape (:func:`jacobian_shape_of`)."""
    return StateSizes(2, 3, 5, *jacobian_shape_of(cfg))
