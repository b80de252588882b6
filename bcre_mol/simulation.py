"""``simulate``: config -> problem -> semi-discrete system -> CVODE -> Dataset."""
from __future__ import annotations

from typing import Callable

import numpy as np
import xarray as xr

from .config import Config, load_config
from .errors import ConfigError
from .integrator import IntegrationResult, integrate
from .output import build_dataset, history_line
from .problem import Problem, build_problem


class IntegrationError(RuntimeError):
    """The integrator stopped before ``t_end``; ``.dataset`` holds what was computed."""

    def __init__(self, message: str, dataset: xr.Dataset):
        super().__init__(message)
        self.dataset = dataset


def choose_linear_solver(problem: Problem | Config, requested: str) -> str:
    """Resolve ``solver.linear_solver`` for a problem (or its config).

    ``auto``: ``band`` (SUNDIALS' banded difference quotients, no Jacobian
    assembly, ``O(N)`` memory) unless the boundaries are periodic, whose
    wrap-around makes the band as wide as the grid; then ``gmres`` preconditioned
    by the sparse LU of ``I - gamma J`` with the analytic Jacobian.  Measured
    (default example, t_end = 1): band 0.77 s vs sparse 2.1 s vs gmres 1.7 s at
    4000 cells; periodic MUSCL advection at 400 cells, rtol 1e-10: gmres 3.4 s vs
    sparse (SuperLU_MT) 11.3 s.  ``benchmarks/run.py`` re-measures the choice.
    """
    cfg = problem.config if isinstance(problem, Problem) else problem
    periodic = cfg["boundary"]["left"] == "periodic"
    if requested == "auto":
        return "gmres" if periodic else "band"
    if requested == "band" and periodic:
        raise ConfigError("solver.linear_solver = 'band': not with periodic boundaries "
                          "(the wrap-around couples the first and last cells, so the band "
                          "would be as wide as the grid); use sparse, gmres or auto")
    return requested


def choose_max_order(problem: Problem) -> int | None:
    """``solver.max_order``, or ``None`` when it is absent: then the driver chooses the BDF
    order cap from the advection frequency of the system (:func:`bcre_mol.integrator.
    order_cap`), and Adams runs up to its own maximum."""
    s = problem.config["solver"]
    if "max_order" in s:
        return int(s["max_order"])
    return None


Monitor = Callable[[float, int, Callable[[], IntegrationResult]], bool]


def solve(problem: Problem, progress: Callable[[float, int], None] | None = None,
          monitor: Monitor | None = None) -> IntegrationResult:
    """Integrate a built problem with the solver settings of its config.

    ``progress`` and ``monitor`` go to :func:`bcre_mol.integrator.integrate` (a monitor
    may stop the run or checkpoint it: :mod:`bcre_mol.runcontrol`)."""
    s = problem.config["solver"]
    system = problem.system
    linsolver = choose_linear_solver(problem, s["linear_solver"])
    analytic = s["jacobian"] == "analytic"
    asm = system.assembler if linsolver != "band" else None
    bandwidth = None
    if linsolver == "band":   # the band only: no full-size pattern (memory at 10^6 cells)
        bandwidth = system.bandwidths()
    return integrate(
        system.rhs_function(), problem.y0, problem.t_out,
        jac=system.jacobian if (analytic and linsolver != "band") else None,
        pattern=asm.pattern() if asm is not None else None,
        bandwidth=bandwidth, linear_solver=linsolver,
        rtol=float(s["rtol"]), atol=float(s["atol"]),
        nonnegative=np.arange(0, 2 * system.n, 2), max_steps=int(s["max_steps"]),
        progress=progress, monitor=monitor, method=s["method"],
        max_order=choose_max_order(problem), oscillation_rate=system.oscillation_rate,
    )


def to_dataset(problem: Problem, result: IntegrationResult, *, method: str = "mol-cvode-bdf",
               extra_attrs: dict | None = None, history: str | None = None) -> xr.Dataset:
    """The output Dataset (layout in ``docs/model.md``, "Output") for one integration
    (``result.y`` rows are interleaved states with the three mass-balance states at the
    end). ``history`` is the command or call that made it (default: the Python call
    ``bcre_mol.simulate(<config 'title'>)``); a time stamp is put in front."""
    system, grid, p = problem.system, problem.grid, problem.params
    n = system.n
    Y = result.y
    R, S = system.split(Y)
    v, exchange = np.empty((Y.shape[0], n)), np.empty((Y.shape[0], n))
    for k, y in enumerate(Y):          # filled row by row: no list of per-row arrays
        v[k], exchange[k] = system.diagnostics(y)
    cfg = problem.config
    attrs = {
        "title": cfg["title"],
        "history": history_line(history or f"bcre_mol.simulate(<config {cfg['title']!r}>)"),
        "config": cfg.to_toml(),
        "status": result.status, "message": result.message,
        "method": method, "linear_solver": result.linear_solver,
        "steps": result.steps, "rhs_evals": result.rhs_evals, "jac_evals": result.jac_evals,
        "linear_setups": result.linear_setups, "wall_time_s": result.wall_time_s,
        "max_order": ",".join(str(q) for q in result.order_caps),
        **(extra_attrs or {}),
    }
    return build_dataset(
        x=grid.centres, x_edges=grid.edges, t=result.t, R=R, S=S,
        v=v, exchange=exchange,
        **dict(zip(("inflow", "outflow", "source"), system.mass_states(Y))),
        rho_s=p.rho_s, rho_r=p.rho_r, dx=grid.dx, attrs=attrs,
    )


def simulate(config: str | dict | Config | None = None, *,
             progress: Callable[[float, int], None] | None = None,
             monitor: Monitor | None = None) -> xr.Dataset:
    """Run one simulation and return its Dataset (layout in ``docs/model.md``, "Output").

    ``config`` is a path, a TOML string, a dict or a :class:`Config` (``None``: the
    default example).  Raises :class:`ConfigError` for bad input, including a run
    too big for the available memory (:func:`bcre_mol.resources.check_memory`), and
    :class:`IntegrationError` (carrying the partial Dataset, whose ``status`` is
    ``"failed"`` or ``"interrupted"``) if the run stopped before ``t_end``.
    ``progress(t, steps)`` and ``monitor(t, steps, snapshot)``: see
    :func:`bcre_mol.integrator.integrate`.
    """
    from .resources import check_memory

    cfg = load_config(config)
    check_memory(cfg)
    problem = build_problem(cfg)
    result = solve(problem, progress, monitor)
    ds = to_dataset(problem, result)
    if not result.success:
        raise IntegrationError(result.message, ds)
    return ds
