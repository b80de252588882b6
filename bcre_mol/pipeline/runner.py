"""The one way through a run: config -> problem -> semi-discrete system -> CVODE ->
Dataset (-> netCDF file).

:func:`run` is the single pipeline.  :func:`simulate`, the command line (``bcre-mol
run``), the members of a study and the cross-checks all call it, so a feature of a run
(the memory check, checkpoints, interrupts, progress, history) exists once:

1. the config is read and validated (a path, TOML text, a mapping, a
   :class:`~bcre_mol.config.schema.Config` or the name of a bundled example), overrides applied;
2. a run that cannot fit in memory, or an output path that cannot be written, is
   refused before anything is built (:class:`ConfigError`);
3. the problem is built (grid, ghost cells, semi-discrete system, initial state,
   output times) and integrated by CVODE under a :class:`~bcre_mol.pipeline.control.RunControl`:
   the first SIGINT / SIGTERM stops after the current step, checkpoints rewrite the
   output every ``checkpoint_every`` seconds;
4. the result becomes the output Dataset (``docs/model.md``, "Output"), written
   atomically when an ``output`` path is given.

How a run ends: it returns the Dataset (``status = "ok"``), or raises
:class:`IntegrationError` (the integrator stopped; ``.dataset`` is the partial result,
also written), :class:`Interrupted` (a signal; ``.dataset`` and the file hold the result
so far), :class:`OutputError` (the result could not be written at all), or
:class:`~bcre_mol.pipeline.control.Aborted` (a second signal: stopped at once).
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import xarray as xr

from bcre_mol.discretisation.jit import CompileClock
from bcre_mol.config.schema import Config, load_config
from bcre_mol.errors import ConfigError, one_line
from bcre_mol.integrators.arkode import METHODS as ARKODE_METHODS, integrate_arkode
from bcre_mol.integrators.arkode import available as arkode_available
from bcre_mol.integrators.base import joined, max_steps_message
from bcre_mol.integrators.cvode import IntegrationResult, integrate
from bcre_mol.io.dataset import history_line, write_netcdf
from bcre_mol.pipeline.auto import (Estimate, decide, estimate, recheck_indices,
                                    spectral_radius, worth_rechecking)
from bcre_mol.pipeline.problem import Problem, choose_max_order
from bcre_mol.pipeline.resources import check_output_path
from bcre_mol.pipeline.variants import variant_of
from bcre_mol.pipeline.control import (DEFAULT_CHECKPOINT_EVERY, Aborted, ProgressBar, RunControl,
                         exit_status, signal_name)

__all__ = ["IntegrationError", "Interrupted", "OutputError", "run", "simulate", "solve",
           "to_dataset", "write_result"]

Monitor = Callable[[float, int, Callable[[], IntegrationResult]], bool]
Progress = Callable[[float, int], None]


class IntegrationError(RuntimeError):
    """The integrator stopped before ``t_end``; the message is the solver's.

    ``.dataset`` holds what was computed (``status = "failed"``), ``.path`` the file it
    was written to (or ``None``), ``.note`` why only the last state was written (``""``
    when all was), ``.reached_end`` whether the run did reach ``t_end`` (then only the
    writing fell short)."""

    def __init__(self, message: str, dataset: xr.Dataset, path: Path | None = None, *,
                 note: str = "", reached_end: bool = False):
        super().__init__(message)
        self.dataset = dataset
        self.path = path
        self.note = note
        self.reached_end = reached_end


class Interrupted(IntegrationError):
    """SIGINT or SIGTERM stopped the run after a step; ``.dataset`` (and the file at
    ``.path``) hold every output reached plus the state it stopped at, ``status =
    "interrupted"`` (``"ok"`` when the signal came after the last step: ``.complete``).
    ``.signum`` is the signal, ``.exit_status`` the shell's code for it (130, 143)."""

    def __init__(self, message: str, dataset: xr.Dataset, path: Path | None, signum: int, *,
                 note: str = "", complete: bool = False):
        super().__init__(message, dataset, path, note=note)
        self.signum = signum
        self.exit_status = exit_status(signum)
        self.complete = complete


class OutputError(RuntimeError):
    """The result could not be written at all (the message says what is left: the
    last checkpoint, or nothing)."""


# ------------------------------------------------------------------------- the parts
def solve(problem: Problem, progress: Progress | None = None,
          monitor: Monitor | None = None, *, method: str | None = None,
          max_steps: int | None = None) -> IntegrationResult:
    """Integrate a built problem with the solver settings of its config.

    ``progress`` and ``monitor`` go to :func:`bcre_mol.integrators.cvode.integrate` (a monitor
    may stop the run or checkpoint it: :mod:`bcre_mol.pipeline.control`).  ``method`` and
    ``max_steps`` replace ``solver.method`` and ``solver.max_steps``.  With ``auto`` the
    method is chosen first, and an explicit one again on the way (:func:`_solve_auto`);
    the result's ``stats`` then hold ``solver_method_requested = "auto"`` and
    ``auto_reason``.  A kernel compiled after
    the warm-up (by the preconditioner's set-up, or first called during the integration)
    is timed apart: its seconds are the result's ``compile_time_s``, and those spent
    inside the integration are taken out of its ``wall_time_s``."""
    s = problem.config.solver
    method = method or s.method
    max_steps = max_steps or s.max_steps
    if method == "auto":
        return _solve_auto(problem, progress, monitor, max_steps)
    system = problem.system
    if integrator(method) is integrate_arkode:   # explicit: no Jacobian, no linear solver
        with CompileClock() as during:
            result = integrate_arkode(
                system.rhs_function(), problem.y0, problem.t_out, method=method,
                rtol=s.rtol, atol=s.atol, nonnegative=system.nonnegative(),
                max_steps=max_steps, progress=progress, monitor=monitor)
        return _compile_apart(result, 0.0, during.seconds)
    variant = variant_of(problem.config)
    linsolver = variant.linear_solver(problem.config, s.linear_solver)
    band = linsolver == "band"    # the band only: no full-size pattern (memory at 10^6 cells)
    with CompileClock() as before:
        setup = variant.preconditioning(problem, linsolver)
    pre, factor = setup.system, setup.factor
    with CompileClock() as during:
        result = integrate(
            system.rhs_function(), problem.y0, problem.t_out,
            jac=pre.jacobian if (s.jacobian == "analytic" and not band) else None,
            pattern=None if band or factor is not None else pre.assembler.pattern(),
            bandwidth=system.bandwidths() if band else None, linear_solver=linsolver,
            rtol=s.rtol, atol=s.atol, nonnegative=system.nonnegative(),
            max_steps=max_steps, progress=progress, monitor=monitor, method=method,
            max_order=choose_max_order(problem.config),
            oscillation_rate=system.oscillation_rate, preconditioner=factor,
            **setup.options,
        )
    return _compile_apart(result, before.seconds, during.seconds)


def _solve_auto(problem: Problem, progress: Progress | None, monitor: Monitor | None,
                max_steps: int) -> IntegrationResult:
    """``solver.method = "auto"`` (:mod:`bcre_mol.pipeline.auto`): the method chosen
    before the run; an explicit one is looked at again at the output times of
    :func:`~bcre_mol.pipeline.auto.recheck_indices`: the estimate from the state reached
    chooses again for the rest of the run (BDF, once chosen, runs to the end: its steps
    grow by themselves).  One
    result (:func:`~bcre_mol.integrators.base.joined`): its ``stats`` hold
    ``solver_method_requested = "auto"`` and ``auto_reason`` (every choice, with its
    numbers), and so does every checkpoint."""
    first = estimate_of(problem, max_steps) if arkode_available() else None
    choice = decide(first, explicit_available=first is not None)
    reasons = [choice.reason]
    t_out = problem.t_out
    stops = [*recheck_indices(t_out), t_out.size - 1] if choice.method != "bdf" else [
        t_out.size - 1]
    parts: list[IntegrationResult] = []
    start, method, y0 = 0, choice.method, problem.y0

    def tags() -> dict:
        return {"solver_method_requested": "auto", "auto_reason": "; then ".join(reasons)}

    for stop in stops:
        if stop <= start:
            continue
        if method == "bdf":
            stop = t_out.size - 1                  # BDF runs on to the end
        done = parts[:]
        steps_before = sum(p.steps for p in done)

        def part_progress(t: float, steps: int) -> None:
            progress(t, steps_before + steps)

        def part_monitor(t: float, steps: int,
                         snapshot: Callable[[], IntegrationResult]) -> bool:
            def joined_snapshot() -> IntegrationResult:    # a checkpoint says it too
                res = joined([*done, snapshot()])
                res.stats.update(tags())
                return res
            return monitor(t, steps_before + steps, joined_snapshot)

        part = solve(dataclasses.replace(problem, t_out=t_out[start:stop + 1], y0=y0),
                     part_progress if progress is not None else None,
                     part_monitor if monitor is not None else None,
                     method=method, max_steps=max_steps - steps_before)
        if (steps_before and part.status == "failed"            # the run's budget spent
                and part.steps >= max_steps - steps_before):
            part = dataclasses.replace(part, message=max_steps_message(
                max_steps, float(part.t[-1]), float(t_out[-1])))
        parts.append(part)
        if part.status != "ok" or stop == t_out.size - 1:
            break
        length = float(t_out[stop] - t_out[start])
        start, y0 = stop, np.array(part.y[-1])
        # an explicit method keeps R >= 0 to within its tolerances; CVODE's constraints
        # refuse a first state below 0 by round-off
        keep = problem.system.nonnegative()
        y0[keep] = np.maximum(y0[keep], 0.0)
        rho = spectral_radius(problem.system, float(t_out[start]), y0)
        rest_work = part.rhs_evals * float(t_out[-1] - t_out[start]) / length
        if not worth_rechecking(method, rho, length / max(part.steps, 1), rest_work,
                                first.work_of_estimate):
            continue
        rest = dataclasses.replace(problem, t_out=t_out[start:], y0=y0)
        again = decide(estimate_of(rest, max_steps - sum(p.steps for p in parts)),
                       explicit_available=True)
        if again.method != method:
            reasons.append(f"at t = {float(t_out[start]):.6g}: {again.method} "
                           f"({again.reason})")
            method = again.method
    result = joined(parts)
    result.stats.update(tags())
    return result


def _compile_apart(result: IntegrationResult, before: float,
                   during: float) -> IntegrationResult:
    """``result`` with the compilations ``before`` its clock started and ``during`` the
    integration in ``compile_time_s``, and ``during`` taken out of ``wall_time_s``."""
    if before == 0.0 and during == 0.0:
        return result
    return dataclasses.replace(
        result, wall_time_s=max(result.wall_time_s - during, 0.0),
        compile_time_s=result.compile_time_s + before + during)


def estimate_of(problem: Problem, max_steps: int | None = None) -> Estimate:
    """The estimate ``auto`` decides from (:func:`bcre_mol.pipeline.auto.estimate`, with
    CVODE: no ARKODE needed); its trial takes at most ``max_steps`` steps (default: the
    config's ``solver.max_steps``)."""
    def trial(short: Problem, method: str, progress: Progress, steps: int
              ) -> IntegrationResult:
        return solve(short, progress, method=method, max_steps=steps)

    return estimate(problem, trial, problem.config.solver.max_steps if max_steps is None
                    else max_steps)


def integrator(method: str) -> Callable[..., IntegrationResult]:
    """The integrator of ``solver.method``: CVODE's (:func:`bcre_mol.integrators.cvode.
    integrate`) for ``bdf`` and ``adams``, ARKODE's (:func:`bcre_mol.integrators.arkode.
    integrate_arkode`) for ``erk`` and ``ssp``."""
    return integrate_arkode if method in ARKODE_METHODS else integrate


def to_dataset(problem: Problem, result: IntegrationResult, *, method: str | None = None,
               extra_attrs: dict | None = None, history: str | None = None) -> xr.Dataset:
    """The output Dataset (layout in ``docs/model.md``, "Output") of one integration.
    ``history`` is the command or call that made it (default: the Python call
    ``bcre_mol.run(<config 'title'>)``); a time stamp is put in front."""
    cfg = problem.config
    attrs = {
        "title": cfg.title,
        "history": history_line(history or default_history(cfg)),
        "config": cfg.to_toml(),
        "status": result.status, "message": result.message,
        "method": method or result.method or "mol-cvode-bdf",
        "linear_solver": result.linear_solver,
        "preconditioner": result.preconditioner or "none",
        "preconditioner_solves": result.preconditioner_solves,
        "steps": result.steps, "rhs_evals": result.rhs_evals, "jac_evals": result.jac_evals,
        "linear_setups": result.linear_setups, "wall_time_s": result.wall_time_s,
        "compile_time_s": problem.compile_time_s + result.compile_time_s,
        "max_order": ",".join(str(q) for q in result.order_caps),
        "solver_method_requested": result.stats.get("solver_method_requested",
                                                    cfg.solver.method),
        **({"auto_reason": result.stats["auto_reason"]} if "auto_reason" in result.stats
           else {}),
        **(extra_attrs or {}),
    }
    return variant_of(cfg).dataset(problem, result, attrs)


def default_history(cfg: Config) -> str:
    """The ``history`` of a result made from Python: the call, with the config's title."""
    return f"bcre_mol.run(<config {cfg.title!r}>)"


def write_result(problem: Problem, result: IntegrationResult, path, *,
                 extra_attrs: dict | None = None, history: str | None = None):
    """Build the Dataset of ``result`` and write it atomically to ``path``; return
    ``(dataset, note)``.

    If building or writing the whole result fails (no memory for the Dataset, a full
    disk), the last state alone is written instead, enough to continue the run with
    ``initial.from``, and ``note`` says why in one line (``""`` when all went well).  If
    that fails too, the original exception propagates.  ``history``: the command or call
    that made the file (the Dataset's ``history`` attribute).
    """
    try:
        ds = to_dataset(problem, result, extra_attrs=extra_attrs, history=history)
        write_netcdf(ds, path)
        return ds, ""
    except Exception as exc:
        first = exc
    note = (f"only the last state (t = {float(result.t[-1]):.6g}) was kept: writing the "
            f"whole result failed ({one_line(first)})")
    last = dataclasses.replace(
        result, t=result.t[-1:], y=result.y[-1:], success=False,
        status="failed" if result.status == "ok" else result.status,
        message=f"{result.message}; {note}")
    try:
        ds = to_dataset(problem, last, extra_attrs=extra_attrs, history=history)
        write_netcdf(ds, path)
    except Exception:
        raise first from None
    return ds, note


def _stderr(line: str) -> None:
    print(f"bcre-mol: {line}", file=sys.stderr, flush=True)


def _check_every(every: float) -> float:
    every = float(every)
    if not (math.isfinite(every) and every >= 0):
        raise ConfigError(f"checkpoint_every = {every:g}: must be a number of seconds >= 0 "
                          f"(0: no checkpoints)")
    return every


# ------------------------------------------------------------------------- the run
def run(config: str | os.PathLike | Mapping | Config | None = None, *,
        output: str | os.PathLike | None = None,
        overrides: Mapping[str, object] | None = None,
        progress: bool | Progress = False,
        checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY,
        monitor: Monitor | None = None,
        history: str | None = None,
        notify: Callable[[str], None] | None = _stderr,
        check_memory_first: bool = True) -> xr.Dataset:
    """Run a config to its result Dataset, and to a netCDF file when ``output`` is given.

    ``config``: a path, TOML text, a mapping, a :class:`Config`, the name of a bundled
    example, or ``None`` (the default example); ``overrides``: dotted keys replaced
    (``{"grid.cells": 800}``, as ``--set``).  ``output``: the file the result is written
    to, atomically; while the run goes on it is rewritten with the result so far every
    ``checkpoint_every`` seconds of wall time (default
    :data:`~bcre_mol.pipeline.control.DEFAULT_CHECKPOINT_EVERY`, 60; ``0``: never; at most
    a tenth of the run's time goes into checkpoints).  ``progress``: ``True`` for a progress bar
    on stderr (simulated time and steps), or a callable ``progress(t, steps)`` called
    after every step.  ``monitor(t, steps, snapshot)``: called after every step, may stop
    the run by returning True (:func:`bcre_mol.integrators.cvode.integrate`).  ``history``: the
    command or call recorded in the output (default ``bcre_mol.run(<config 'title'>)``).
    ``notify(line)``: told in one line when a signal is being handled or a checkpoint
    failed (default: printed to stderr; ``None``: silent).

    In the main thread, the first SIGINT (Ctrl-C) or SIGTERM stops the run after the
    current step and :class:`Interrupted` is raised, carrying the result so far (written
    to ``output`` first); a second one raises :class:`~bcre_mol.pipeline.control.Aborted` at
    once, leaving the last checkpoint.  Bad input (including a run too big for the
    memory, an output that cannot be written) raises :class:`ConfigError` before anything
    is computed or written; an integrator failure :class:`IntegrationError` with the
    partial result.  ``check_memory_first = False`` skips the memory check (for callers
    that have checked the same grid already).
    """
    cfg = load_config(config)
    if overrides:
        cfg = cfg.with_overrides(overrides)
    path = Path(output) if output is not None else None
    every = _check_every(DEFAULT_CHECKPOINT_EVERY if checkpoint_every is None
                         else checkpoint_every)
    if path is not None:
        check_output_path(path, "output")          # before any work: refused, not lost
    variant = variant_of(cfg)
    if check_memory_first:                         # grid.cells / time.outputs too big
        variant.check_memory(cfg)
    problem = variant.build_problem(cfg)           # every input error surfaces here
    history = history or default_history(cfg)
    bar = (ProgressBar(float(problem.t_out[0]), float(problem.t_out[-1]))
           if progress is True else None)
    step_hook = bar if bar is not None else (progress or None)
    control = _control(problem, path, every, history, notify, monitor)
    try:
        with control:
            try:
                result = solve(problem, step_hook, control.monitor)
            finally:
                if bar is not None:
                    bar.close()
            if control.signal is not None and path is not None and notify is not None:
                notify(f"{signal_name(control.signal)}: writing the result so far to "
                       f"{path} (send it again to abort)")
            ds, note = _finish(problem, result, path, history, control)
    except Aborted as exc:
        exc.kept = (f"{path} holds the last checkpoint (t = {control.checkpoint_t:.6g})"
                    if control.checkpoints else
                    f"{path} was not written" if path is not None else "nothing was kept")
        raise
    return _outcome(ds, result, note, path, control)


def _control(problem: Problem, path: Path | None, every: float, history: str,
             notify: Callable[[str], None] | None, monitor: Monitor | None) -> RunControl:
    """The run's monitor: signals, checkpoints to ``path``, and a caller's monitor."""
    def checkpoint(res: IntegrationResult) -> None:
        write_result(problem, res, path, history=history, extra_attrs={"message": (
            f"checkpoint at t = {float(res.t[-1]):.6g} after {res.steps} steps; the run "
            f"was still going (continue it with initial.from)")})

    def checkpoint_failed(exc: Exception) -> None:
        if notify is not None:
            notify(f"warning: checkpoint to {path} failed ({one_line(exc)}); the run goes on")

    return RunControl(checkpoint if path is not None else None, every=every,
                      on_error=checkpoint_failed, also=monitor)


def _finish(problem: Problem, result: IntegrationResult, path: Path | None, history: str,
            control: RunControl) -> tuple[xr.Dataset, str]:
    """The Dataset of ``result``, written to ``path`` if given: ``(dataset, note)``."""
    if path is None:
        return to_dataset(problem, result, history=history), ""
    try:
        return write_result(problem, result, path, history=history)
    except Exception as exc:
        kept = (f"the last checkpoint (t = {control.checkpoint_t:.6g}) is in {path}"
                if control.checkpoints else "nothing was written")
        raise OutputError(f"cannot write the result to {path} ({one_line(exc)}); "
                          f"{kept}") from exc


def _outcome(ds: xr.Dataset, result: IntegrationResult, note: str, path: Path | None,
             control: RunControl) -> xr.Dataset:
    """Return ``ds``, or raise what says how the run ended (module doc)."""
    if control.signal is not None:       # (a signal after the last step: all is there)
        raise Interrupted(f"interrupted by {signal_name(control.signal)}", ds, path,
                          control.signal, note=note, complete=result.success)
    if not result.success:
        raise IntegrationError(result.message, ds, path, note=note)
    if note:
        raise IntegrationError(note, ds, path, note=note, reached_end=True)
    return ds


def simulate(config: str | os.PathLike | Mapping | Config | None = None, *,
             overrides: Mapping[str, object] | None = None,
             progress: bool | Progress = False,
             monitor: Monitor | None = None) -> xr.Dataset:
    """Run one simulation and return its Dataset: :func:`run` without an output file.

    ``config`` is a path, a TOML string, a dict, a :class:`Config` or the name of a
    bundled example (``None``: the default example); ``overrides``, ``progress`` and
    ``monitor`` are those of :func:`run`.  Raises :class:`ConfigError` for bad input
    (including a run too big for the available memory) and :class:`IntegrationError`
    (carrying the partial Dataset, whose ``status`` is ``"failed"`` or ``"interrupted"``)
    if the run stopped before ``t_end``.
    """
    cfg = load_config(config)
    return run(cfg, overrides=overrides, progress=progress, monitor=monitor,
               history=f"bcre_mol.simulate(<config {cfg.title!r}>)")
