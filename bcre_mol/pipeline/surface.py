"""From a validated surface config (``grid.cells = [nx, ny]``) to a ready-to-integrate
problem, its linear solver, its memory estimate and its output Dataset.

The counterpart of :mod:`bcre_mol.pipeline.problem` for surfaces (``docs/model.md``, "Surfaces"):
the grid and its table, the ghost cells of each edge, the
:class:`~bcre_mol.models.surface.system.SurfaceSystem`, the initial state (expressions of ``x, y`` or a
surface restart file), and the output Dataset (:mod:`bcre_mol.io.surface`).  Cells off
the table start (and stay) at ``R = 0`` and ``S = 0``, the rim value.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from bcre_mol.discretisation import SurfaceGrid
from bcre_mol.discretisation.cutcells import rim_crossings, volume_fractions

from bcre_mol.config.schema import Config
from bcre_mol.errors import ConfigError
from bcre_mol.config.expressions import compile_expression
from bcre_mol.integrators.cvode import IntegrationResult
from bcre_mol.pipeline.problem import (Problem, check_rolling, initial_phase, output_times,
                                       parameters_of, restart_rolling, source_function,
                                       timed_warm_up)
from bcre_mol.pipeline.resources import MEMORY_FRACTION, available_memory
from bcre_mol.models.surface.system import RIM_VALUE, SurfaceSystem
from bcre_mol.io.surface import build_surface_dataset, last_surface_state

__all__ = ["surface_grid", "table_predicate", "build_surface_system", "build_surface_problem",
           "surface_linear_solver", "surface_preconditioner", "estimate_surface_memory",
           "check_surface_memory", "surface_dataset", "RIM_VALUE", "SURFACE_KRYLOV_DIM"]

def surface_grid(cfg: Config) -> SurfaceGrid:
    """The grid of ``[grid]``, with the cells of ``grid.table`` on the table."""
    g = cfg.grid
    nx, ny = g.cells
    y_min, y_max = g.y_bounds()
    grid = SurfaceGrid(g.x_min, g.x_max, y_min, y_max, nx, ny)
    table = g.table
    if table is None:
        return grid
    expr = compile_expression(table, key="grid.table", variables=("x", "y"))

    def inside(x, y):
        return table_predicate(expr, table, x, y)

    X, Y = grid.mesh()
    on = np.broadcast_to(inside(X, Y), X.shape)
    if not on.any():
        raise ConfigError(f"grid.table = {table!r}: no cell of the grid is on the table "
                          f"(the expression is false at every cell centre)")
    ax, ay = grid.axes
    rim = rim_crossings(ax.centres, ay.centres, on, inside)
    fraction = volume_fractions(ax.edges, ay.edges, on, inside)
    return SurfaceGrid(g.x_min, g.x_max, y_min, y_max, nx, ny, table=on, rim=rim,
                       fraction=fraction)


def table_predicate(expr, text: str, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether the points ``(x, y)`` are on the table ``grid.table = text`` (compiled as
    ``expr``): a boolean expression where it is true, a numeric one where it is positive
    (its zero set is the rim).  A value that is not finite, or neither boolean nor a
    number, is a :class:`ConfigError` naming the key."""
    value = np.asarray(expr(x=x, y=y))
    if value.dtype == bool:
        return value
    if not np.issubdtype(value.dtype, np.number) or np.iscomplexobj(value):
        raise ConfigError(f"grid.table = {text!r}: the expression gives {value.dtype} "
                          f"values; allowed: a boolean (true on the table) or a real "
                          f"number (positive on the table)")
    if not np.all(np.isfinite(value)):
        raise ConfigError(f"grid.table = {text!r}: the expression is not finite at some "
                          f"points of the grid; it must be finite everywhere on the "
                          f"rectangle")
    return value > 0


def _mesh(grid: SurfaceGrid) -> dict[str, np.ndarray]:
    """The cell centres of a surface, ``{"x": X, "y": Y}`` (``(ny, nx)`` arrays)."""
    return dict(zip(("x", "y"), grid.mesh()))


def build_surface_system(cfg: Config, grid: SurfaceGrid, *, sources: bool = True
                         ) -> SurfaceSystem:
    """The semi-discrete system of a surface config on ``grid``."""
    b, m, num = cfg.boundary, cfg.model, cfg.numerics
    edges = {"left": b.left, "right": b.right, "bottom": b.edge("bottom"),
             "top": b.edge("top")}
    static = {"left": (b.static_left, b.static_left_value),
              "right": (b.static_right, b.static_right_value),
              **{e: (b.edge(f"static_{e}"), b.edge(f"static_{e}_value"))
                 for e in ("bottom", "top")}}
    return SurfaceSystem(
        grid=grid, params=parameters_of(cfg), rolling=m.rolling, exchange=m.exchange,
        velocity=m.velocity, advection=num.advection, limiter=num.limiter,
        slope=num.slope, edges=edges, static=static, inflow_flux=b.inflow_flux,
        source_R=source_function(cfg, "R", _mesh(grid)) if sources else None,
        source_S=source_function(cfg, "S", _mesh(grid)) if sources else None)


def surface_initial_state(cfg: Config, grid: SurfaceGrid, params):
    """``(t0, R, S)`` as ``(ny, nx)`` arrays, off-table cells at ``R = 0``, ``S`` at the
    rim value."""
    if cfg.initial.restart is not None:
        t0, R, S = last_surface_state(cfg.initial.restart, x_expected=grid.axes[0].centres,
                                      y_expected=grid.axes[1].centres)
        R, key = restart_rolling(cfg, R, _mesh(grid)), "from"
    else:
        t0 = 0.0
        R, key = initial_phase(cfg, _mesh(grid), "R", "r", params.rho_r)
        S, _ = initial_phase(cfg, _mesh(grid), "S", "h", params.rho_s)
    on = grid.on_table
    R = np.where(on, R, 0.0)
    S = np.where(on, S, RIM_VALUE)
    check_rolling(key, R, _mesh(grid))
    return t0, R, S


def build_surface_problem(cfg: Config) -> Problem:
    """Everything a surface run integrates, built from a validated config."""
    surface_linear_solver(cfg)                   # refused now, not after the set-up
    grid = surface_grid(cfg)
    system = build_surface_system(cfg, grid)
    t0, R, S = surface_initial_state(cfg, grid, system.p)
    t_out = output_times(cfg, t0)
    for source in (system.source_R, system.source_S):
        if source is not None:
            source(t0)
    system.set_reference({"S": S})
    warm = timed_warm_up(system)
    return Problem(cfg, grid, system.p, system, system.pack({"R": R, "S": S}), t_out, warm)


#: the linear solver ``auto`` picks on a surface: GMRES (SPGMR) preconditioned by the
#: line relaxation of ``I - gamma J`` (:func:`surface_preconditioner`); SuperLU_MT
#: (``sparse``) factorises the whole 2-D Jacobian, whose LU fills in many times its
#: non-zeros (benchmarks/README.md, "Surfaces")
AUTO_LINEAR_SOLVER = "gmres"
#: the preconditioner ``auto`` picks on a surface: the alternating line Gauss-Seidel of
#: :class:`bcre_mol.discretisation.lines.LineRelaxation` on the Jacobian of the first-order twin.
#: Measured on the Hadeler-Kuttler pile to t = 20 (benchmarks/README.md, "Surfaces"),
#: against the sparse LU of the same matrix: 64^2 cells 0.92 s against 3.38 s, 128^2
#: 4.9 s against 48.6 s, with the same steps; it needs ``O(N)`` memory and work
AUTO_PRECONDITIONER = "lines"
#: the Krylov dimension of GMRES on a surface (SPGMR's ``maxl``; it allocates that many
#: vectors of the state's size): with the line relaxation a Newton iteration takes one
#: to three Krylov iterations; on the Hadeler-Kuttler pile (128^2, kappa 0 and 0.05) and
#: the three surface examples 5 gives the steps and solves of 20, 3 lost steps with
#: curvature (357 against 247): 8 leaves a margin and saves 12 vectors of 20
SURFACE_KRYLOV_DIM = 8


def surface_linear_solver(cfg: Config, requested: str | None = None) -> str:
    """``solver.linear_solver`` for a surface: ``auto`` is :data:`AUTO_LINEAR_SOLVER`;
    ``band`` is refused (the band of a surface is ``~2 nx`` wide in any ordering)."""
    requested = cfg.solver.linear_solver if requested is None else requested
    if requested == "auto":
        return AUTO_LINEAR_SOLVER
    if requested == "band":
        raise ConfigError("solver.linear_solver = 'band': not on a surface (its Jacobian's "
                          "band is about 2 nx wide in any cell ordering); use sparse, gmres "
                          "or auto")
    return requested


#: bytes per cell of a surface run, outputs aside: the peak resident memory of the
#: Hadeler-Kuttler pile above that of the loaded package, 2189, 2070, 2048 and 1944 bytes
#: per cell at 64^2, 128^2, 256^2 and 512^2 cells (benchmarks/README.md, "Surfaces"), with
#: a margin: CVODE's vectors and GMRES' 8 Krylov vectors (~420), the first-order
#: Jacobian, its assembler's maps and the copy the preconditioner evaluates into (~640),
#: the line relaxation's band factors, the values and index maps of the entries off the
#: bands and its column-order vectors (~640)
BYTES_PER_CELL = 2_400.0
#: bytes per cell and output time (the output array, then the Dataset's fields)
BYTES_PER_CELL_OUTPUT = 2 * 8 + 8 * 8


def surface_preconditioner(cfg: Config) -> str:
    """``solver.preconditioner`` on a surface: ``auto`` is :data:`AUTO_PRECONDITIONER`."""
    kind = cfg.solver.preconditioner
    return AUTO_PRECONDITIONER if kind == "auto" else kind


def estimate_surface_memory(cfg: Config) -> float:
    """Bytes a surface run needs (:data:`BYTES_PER_CELL`, :data:`BYTES_PER_CELL_OUTPUT`)."""
    nx, ny = cfg.grid.cells
    outputs = cfg.time.outputs
    m = outputs if isinstance(outputs, int) else len(outputs) + 2
    n = nx * ny
    return n * (BYTES_PER_CELL + m * BYTES_PER_CELL_OUTPUT)


def check_surface_memory(cfg: Config, available: tuple[int, str] | None = None) -> float:
    """Refuse (one line naming ``grid.cells``) a surface too large for the memory."""
    est = estimate_surface_memory(cfg)
    available = available if available is not None else available_memory()
    if available is None or est <= MEMORY_FRACTION * available[0]:
        return est
    nx, ny = cfg.grid.cells
    raise ConfigError(f"grid.cells = [{nx}, {ny}]: the surface would need about "
                      f"{est / 1e9:.3g} GB of memory, more than {MEMORY_FRACTION:.0%} of "
                      f"the {available[0] / 1e9:.3g} GB available ({available[1]}); use "
                      f"fewer grid.cells or time.outputs")


def surface_dataset(problem: Problem, result: IntegrationResult, attrs: dict
                    ) -> xr.Dataset:
    """The output Dataset of a surface run (:mod:`bcre_mol.io.surface`)."""
    system, grid, p = problem.system, problem.grid, problem.params
    Y = result.y
    f = system.fields(Y)
    d = system.diagnostics(Y)
    Q = system.mass_states(Y)
    ax, ay = grid.axes
    return build_surface_dataset(
        x=ax.centres, y=ay.centres, x_edges=ax.edges, y_edges=ay.edges, t=result.t,
        R=f["R"], S=f["S"], v_x=d["v_x"], v_y=d["v_y"], exchange=d["E"],
        table=grid.on_table, table_fraction=grid.table_fraction,
        cell_volume=system.cell_volume, inflow=Q["Q_in"], outflow=Q["Q_out"], source=Q["Q_src"],
        rho_s=p.rho_s, rho_r=p.rho_r, area=grid.area, attrs=attrs)
