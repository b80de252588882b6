"""ARKODE (explicit Runge-Kutta) driver, through the official SUNDIALS bindings
``sundials4py`` (Python >= 3.12).  It knows nothing of the model: the inputs, the
progress / monitor protocol and the result are those of :mod:`.base`, as for
:func:`.cvode.integrate`.

Methods
-------
``erk``  ERKStep with an embedded pair, Dormand-Prince 5(4) unless told (``table``: any
         ``ARKODE_ERKTableID`` name, e.g. ``"ARKODE_BOGACKI_SHAMPINE_4_2_3"``).  Chosen by
         measurement: on the advection-held runs it took the fewest right-hand sides of
         the pairs ARKODE ships, and its error was the smallest (docs/model.md, "Time
         integration").
``ssp``  LSRKStep's strong-stability-preserving SSP(4,3) (``ssp_stages``: a square >= 4):
         a convex combination of forward-Euler steps, so the TVD advection stays TVD.

``R >= 0`` (``nonnegative``) is kept by ``positivity``: ``"constraints"``
(``ARKodeSetConstraints``: a step whose result violates them is redone smaller) or
``"none"``.  Default: ``"constraints"`` for ``ssp`` (SSP(4,3) never violated them in the
measured runs), ``"none"`` for ``erk``: Dormand-Prince undershoots by ~10 ``atol`` in the
tails of ``R``, which fails the constraint on up to half of the attempts (1.5-3.7x the
time), while the laws use ``max(R, 0)`` anyway; clipping after each step instead would add
mass (the undershoots recur every step).  So with ``erk`` the returned ``R`` may be
slightly negative (bounded in the tests).

The driver steps with ``ARK_ONE_STEP`` and a stop time at every output time, so it
counts steps, reports progress and calls the monitor after each one and, when a step
fails or the monitor stops it, returns every output reached plus the last state.  An
exception of ``rhs`` cannot cross into C: the callback keeps it and tells ARKODE to stop
(``-1``), and the driver re-raises it after ``ARKodeEvolve`` returns (an ``Exception``
ends the run as failed, a ``KeyboardInterrupt`` propagates, as with CVODE).

When ``sundials4py`` is missing (Python 3.11) this module still imports; using it raises
:class:`ArkodeUnavailable`.
"""
from __future__ import annotations

import os
import traceback

import time as _time
from typing import Callable

import numpy as np

from bcre_mol.integrators.base import (IntegrationResult, Monitor, Outputs, Progress,
                                       callback_failure_message, max_steps_message,
                                       stopped_message)

try:
    from sundials4py import arkode as ark
    from sundials4py import core as sun
except ImportError:          # Python 3.11: no wheel; the methods are refused at use
    ark = sun = None

#: ARKODE's methods: config name -> what it is
METHODS = {"erk": "explicit Runge-Kutta (ERKStep), Dormand-Prince 5(4)",
           "ssp": "strong-stability-preserving Runge-Kutta (LSRKStep), SSP(4,3)"}
#: the ERK pair ``erk`` uses unless told (measured: docs/model.md, "Time integration")
DEFAULT_ERK_TABLE = "ARKODE_DORMAND_PRINCE_7_4_5"
#: stages of ``ssp``'s SSP(s,3) unless told (a square >= 4; 4 was the fastest measured)
DEFAULT_SSP_STAGES = 4
#: ``R >= 0`` by default: ARKODE's constraints for ``ssp``, none for ``erk`` (module doc)
DEFAULT_POSITIVITY = {"erk": "none", "ssp": "constraints"}
POSITIVITY = ("constraints", "none")


class ArkodeUnavailable(RuntimeError):
    """ARKODE was asked for on a Python without ``sundials4py``."""


def available() -> bool:
    """Whether ``sundials4py`` (ARKODE) is importable here."""
    return ark is not None


class _Callback:
    """ARKODE's ``f(t, y, ydot, user_data) -> int`` around the in-place
    ``rhs(t, y, ydot)``: zero-copy numpy views of the N_Vectors (``y`` read-only, as CVODE
    hands it: the compiled kernels are specialised for read-only states), the calls
    counted, and an exception kept (ARKODE is told ``-1``, unrecoverable) for the driver
    to report or re-raise once ``ARKodeEvolve`` has returned."""

    def __init__(self, rhs: Callable):
        self.rhs = rhs
        self.view = sun.N_VGetArrayPointer
        self.calls = 0
        self.error: BaseException | None = None

    def __call__(self, t, yv, ydv, _user_data) -> int:
        self.calls += 1
        try:
            y = self.view(yv)
            y.flags.writeable = False
            self.rhs(t, y, self.view(ydv))
        except BaseException as exc:          # noqa: BLE001 - re-raised by the driver
            self.error = exc
            return -1
        return 0


def _check(flag: int, what: str) -> None:
    if flag < 0:
        raise RuntimeError(f"{what} failed: {ark.ARKodeGetReturnFlagName(flag)} ({flag})")


def create_stepper(method: str, f: _Callback, t0: float, y0v, ctx, *,
                   table: str | None = None, ssp_stages: int | None = None):
    """``(ARKODE memory, what it is)`` of ``method`` (module doc)."""
    if method == "erk":
        mem = ark.ERKStepCreate(f, t0, y0v, ctx)
        name = table or DEFAULT_ERK_TABLE
        if not hasattr(ark, name):
            raise ValueError(f"unknown ERK table {name!r}")
        _check(ark.ERKStepSetTableNum(mem.get(), getattr(ark, name)), "ERKStepSetTableNum")
        return mem, f"ERK {name.removeprefix('ARKODE_')}"
    if method == "ssp":
        s = int(ssp_stages or DEFAULT_SSP_STAGES)
        mem = ark.LSRKStepCreateSSP(f, t0, y0v, ctx)
        _check(ark.LSRKStepSetSSPMethod(mem.get(), ark.ARKODE_LSRK_SSP_S_3),
               "LSRKStepSetSSPMethod")
        _check(ark.LSRKStepSetNumSSPStages(mem.get(), s), "LSRKStepSetNumSSPStages")
        return mem, f"SSP({s},3)"
    raise ValueError(f"unknown method {method!r}; allowed {tuple(METHODS)}")


def integrate_arkode(rhs: Callable, y0: np.ndarray, t_out: np.ndarray, *,
                     method: str = "erk", rtol: float = 1e-6,
                     atol: float | np.ndarray = 1e-9,
                     nonnegative: np.ndarray | None = None, max_steps: int = 1_000_000,
                     progress: Progress | None = None, monitor: Monitor | None = None,
                     positivity: str | None = None, table: str | None = None,
                     ssp_stages: int | None = None, max_step: float | None = None,
                     first_step: float | None = None,
                     fixed_step: float | None = None) -> IntegrationResult:
    """Integrate ``dy/dt = rhs(t, y)`` from ``t_out[0]`` through every ``t_out`` with an
    explicit ARKODE method (module doc): the contract of :func:`.cvode.integrate` and
    :mod:`.base`, without a Jacobian or a linear solver.  ``stats`` of the result: the
    method, ARKODE's step attempts, error-test and constraint failures, first and last
    step.  ``fixed_step``: no adaptivity, every step of that size (the tolerances unused;
    for measuring the order)."""
    if not available():
        raise ArkodeUnavailable(f"solver.method = '{method}' needs sundials4py (SUNDIALS "
                                f"ARKODE), which needs Python >= 3.12")
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; allowed {tuple(METHODS)}")
    positivity = positivity or DEFAULT_POSITIVITY[method]
    if positivity not in POSITIVITY:
        raise ValueError(f"positivity {positivity!r}: one of {POSITIVITY}")
    t_out = np.asarray(t_out, float)
    y0 = np.ascontiguousarray(y0, dtype=float)
    n = y0.size
    flag, ctx = sun.SUNContext_Create(sun.SUN_COMM_NULL)
    _check(flag, "SUNContext_Create")
    # no SUNDIALS error lines on stderr: the driver reports a failure in its message.
    # SUNDIALS' own handler stays (with no handler at all, SUNContext_ClearErrHandlers,
    # an error corrupts the heap for a later run in the process); its log goes nowhere
    flag, logger = sun.SUNContext_GetLogger(ctx)
    _check(flag, "SUNContext_GetLogger")
    _check(sun.SUNLogger_SetErrorFilename(logger, os.devnull), "SUNLogger_SetErrorFilename")
    f = _Callback(rhs)
    y = y0.copy()                                 # the live state, shared with ARKODE
    yv = sun.N_VMake_Serial(n, y, ctx)            # zero copy: y *is* the N_Vector's data
    mem, what = create_stepper(method, f, float(t_out[0]), yv, ctx, table=table,
                               ssp_stages=ssp_stages)
    m = mem.get()
    keep = [yv]                                   # arrays and vectors ARKODE holds on to
    if np.ndim(atol) == 0:
        _check(ark.ARKodeSStolerances(m, float(rtol), float(atol)), "ARKodeSStolerances")
    else:
        av = np.ascontiguousarray(atol, dtype=float)
        keep += [av, sun.N_VMake_Serial(n, av, ctx)]
        _check(ark.ARKodeSVtolerances(m, float(rtol), keep[-1]), "ARKodeSVtolerances")
    _check(ark.ARKodeSetMaxNumSteps(m, -1), "ARKodeSetMaxNumSteps")   # the driver counts
    if positivity == "constraints" and nonnegative is not None and len(nonnegative):
        c = np.zeros(n)
        c[np.asarray(nonnegative, dtype=int)] = 1.0
        keep += [c, sun.N_VMake_Serial(n, c, ctx)]
        _check(ark.ARKodeSetConstraints(m, keep[-1]), "ARKodeSetConstraints")
    if max_step is not None:
        _check(ark.ARKodeSetMaxStep(m, float(max_step)), "ARKodeSetMaxStep")
    if first_step is not None:
        _check(ark.ARKodeSetInitStep(m, float(first_step)), "ARKodeSetInitStep")
    if fixed_step is not None:
        _check(ark.ARKodeSetFixedStep(m, float(fixed_step)), "ARKodeSetFixedStep")

    start = _time.perf_counter()
    out = Outputs(t_out, y0)
    out.y_now = y          # the live state: copied into the outputs when one is reached
    steps, status, message = 0, "ok", "reached the final time"

    def stats() -> dict:
        d = {"method": what, "positivity": positivity}
        for key, fn in (("step_attempts", ark.ARKodeGetNumStepAttempts),
                        ("error_test_fails", ark.ARKodeGetNumErrTestFails),
                        ("constraint_fails", ark.ARKodeGetNumConstrFails)):
            d[key] = int(fn(m)[1])
        _, _nst, h0, hlast, _hcur, _tcur = ark.ARKodeGetStepStats(m)
        d.update(first_step=float(h0), last_step=float(hlast))
        return d

    def result(status: str, message: str) -> IntegrationResult:
        t, Y = out.arrays(complete=status == "ok")
        return IntegrationResult(
            t=t, y=Y, success=status == "ok", status=status, message=message,
            steps=steps, rhs_evals=f.calls, wall_time_s=_time.perf_counter() - start,
            linear_solver="none", stats=stats(), method=f"mol-arkode-{method}")

    def snapshot() -> IntegrationResult:
        # valid until the monitor returns: its last row is the live current state
        return result("interrupted", stopped_message(out.t_now, steps, t_out[-1]))

    try:
        for t_next in t_out[1:]:
            _check(ark.ARKodeSetStopTime(m, float(t_next)), "ARKodeSetStopTime")
            while out.t_now < t_next:
                if steps >= max_steps:
                    status = "failed"
                    message = max_steps_message(max_steps, out.t_now, t_out[-1])
                    break
                flag, tret = ark.ARKodeEvolve(m, float(t_next), yv, ark.ARK_ONE_STEP)
                if f.error is not None:
                    error, f.error = f.error, None
                    # the callback's frames hold views of ARKODE's vectors: dropped now,
                    # not whenever the exception's traceback is collected
                    traceback.clear_frames(error.__traceback__)
                    raise error
                if flag < 0:
                    status = "failed"
                    message = (f"ARKODE failed at t = {out.t_now:.6g}: "
                               f"{ark.ARKodeGetReturnFlagName(flag)}")
                    break
                steps += 1
                out.t_now = float(t_next) if flag == ark.ARK_TSTOP_RETURN else float(tret)
                if progress is not None:
                    progress(out.t_now, steps)
                if monitor is not None and monitor(out.t_now, steps, snapshot):
                    status = "interrupted"
                    message = stopped_message(out.t_now, steps, t_out[-1])
                    break
            if status != "ok":
                break
            out.reached(t_next)
        res = result(status, message)
    except Exception as exc:       # a callback raised: keep what was computed
        res = result("failed", callback_failure_message(out.t_now, exc))
    finally:
        # ARKODE's memory, then its vectors, then the context they were made in, in that
        # order and now: left to the frame's teardown (or to a traceback that holds the
        # frame), the context could go first and its vectors be destroyed after it, a use
        # after free that corrupts the heap for a later run in the same process
        del mem
        del keep, yv
        del ctx
    return res
