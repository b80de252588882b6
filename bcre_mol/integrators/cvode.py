"""CVODE (BDF, Adams) driver.  It knows nothing of the model: it takes ``rhs``, an
optional analytic ``jac`` (CSC data of ``pattern``), the pattern's bandwidths and
``y0``; the inputs every integrator shares, the progress / monitor protocol and the
:class:`~.base.IntegrationResult` are in :mod:`.base`.

Linear solvers
--------------
``band``    SUNDIALS' band solver with its own banded difference-quotient Jacobian
            (``lband + uband + 1`` RHS calls per Jacobian).  scikit-sundae allocates an
            ``N x N`` array when ``band`` is combined with a ``jacfn`` or a ``sparsity``
            argument, so this driver passes neither: memory stays ``O(N * bandwidth)``.
``sparse``  SuperLU_MT on the CSC pattern, with the analytic Jacobian (``jac``) or,
            without one, scikit-sundae's column-grouped difference quotients.
``gmres``   matrix-free Newton-Krylov (SPGMR); with ``jac`` given, left-preconditioned
            by an incomplete-free sparse LU of ``I - gamma J`` (scipy ``splu``),
            refactorised only when CVODE asks for it.  GMRES stops at
            :data:`LINEAR_TOLERANCE` times the Newton tolerance, a tenth of CVODE's
            default (:data:`CVLS_EPLIN`; see there for why).

The driver steps with CVODE's one-step mode and a stop time at every output time,
so it counts steps, reports progress after each one and, when a step fails,
still returns every output reached plus the last state computed.

After every call of the step function a ``monitor(t, steps, snapshot)``, if given,
may stop the run (it returns True: ``status = "interrupted"``) or save what has been
computed so far: ``snapshot()`` builds, only when called, the
:class:`IntegrationResult` of every output reached plus the current state.  What
stops a run and what is saved when is the caller's business (signals, checkpoints).
"""
from __future__ import annotations

import time as _time
import warnings
from collections.abc import Sequence
from typing import Callable

import numpy as np
import scipy.sparse as sp

from bcre_mol.integrators.base import (IntegrationResult, Monitor, Outputs, Progress,
                                     callback_failure_message, max_steps_message,
                                     stopped_message)

LINEAR_SOLVERS = ("band", "sparse", "gmres")

#: BDF orders the automatic cap steps through, highest first
BDF_ORDERS = (5, 3, 2)
#: largest ``h * oscillation_rate`` at which each BDF order keeps a smooth advection run
#: stable (measured on the default example over its grid and tolerance ladders, 10^3 to
#: 10^6 cells): BDF5 loses it beyond ~2; BDF3's unstable lobe next to the imaginary axis
#: is small (``|h lambda| < 1.94``, ``Re h lambda > -0.083``), so large steps leave it
#: (but see :data:`TRAPPED`); BDF1-2 are A-stable
STABLE_OSCILLATION = {5: 2.0, 4: 3.0, 3: float("inf"), 2: float("inf"), 1: float("inf")}
#: BDF3 trapped in its lobe: weakly damped modes of a few cells' wavelength grow slowly
#: there, the error test cuts the step, which puts more modes into the lobe (the default
#: example at 2 x 10^4 cells from t ~ 2 on: the step falls from 4.4e-3 to ~4e-4).  The
#: cap goes from 3 to 2 when the mean step of a window of RATE_EVERY steps is below
#: ``TRAPPED[3]`` in ``h * rate`` *and* below ``TRAP_FALL`` times the best window
#: at that order since it settled.  TRAP_FALL is about the ratio of BDF2's step to
#: BDF3's at the same tolerance (1.4e-3 / 4.4e-3 on the default example, ``rtol^(1/12)``:
#: nearly independent of it), so the cap drops only when BDF2 takes larger steps
#: (at 10^4 cells the fall is to 0.23 of the best, at 4 x 10^3 cells to 0.41: kept)
TRAPPED = {3: 2.0}
TRAP_FALL = 1.0 / 3.0
#: steps between two evaluations of the oscillation rate (a window of the trap test),
#: and the steps a restarted solver takes before its windows count
RATE_EVERY = 20


#: CVODE's default factor between the tolerance of an iterative linear solve and that of
#: the Newton iteration (SUNDIALS' ``CVLS_EPLIN``, ``CVodeSetEpsLin``; scikit-sundae 1.2
#: has no option for it)
CVLS_EPLIN = 0.05
#: the factor this driver solves to (:class:`_Preconditioner`).  At CVLS_EPLIN the error
#: GMRES leaves in each Newton correction enters CVODE's local-error estimate as a floor
#: that does not shrink with the step: on the Hadeler-Kuttler pile (64^2 cells, rtol 1e-6,
#: MUSCL faces preconditioned by their first-order twin) the weighted estimate stays at
#: 0.040 at a fixed step, 0.0050 at LINEAR_TOLERANCE = 0.005.  BDF5 lengthens its step
#: only when the estimate is below (2/3)^6 / 6 = 0.0146 (CVODE keeps ``h`` while the
#: factor it could grow by is under 1.5), so at 0.040 the step froze at 0.0163 from t ~ 1
#: to t = 20 with no failed step, while the solution came to rest: 1316 steps instead of
#: 311 (0.02: 397, 0.01: 306, 0.0005: 307)
LINEAR_TOLERANCE = 0.005


def order_cap(h_rate: float, cap: int) -> int:
    """The highest order of :data:`BDF_ORDERS`, not above ``cap``, whose stability limit
    (:data:`STABLE_OSCILLATION`) admits ``h * rate = h_rate``.

    BDF methods of order 3 and above are not A-stable: their stability regions leave out
    a sliver next to the imaginary axis, so eigenvalues ``lambda`` of a semi-discrete
    advection (close to that axis, ``|Im lambda|`` up to ~``|v| / dx``) are amplified
    once ``h |lambda|`` reaches into it.  CVODE's error test then holds the step near
    ``dx / |v|`` and the step count grows with the grid; capping the order before that
    keeps the step set by accuracy.
    """
    for q in BDF_ORDERS:
        if q <= cap and h_rate <= STABLE_OSCILLATION[q]:
            return q
    return BDF_ORDERS[-1]


def trapped(mean_h_rate: float, fall: float, cap: int) -> bool:
    """Whether order ``cap`` is trapped (:data:`TRAPPED`): its mean step over a window,
    ``mean_h_rate`` in ``h * rate``, has fallen to ``fall`` times the best window since
    the order settled."""
    return cap in TRAPPED and mean_h_rate < TRAPPED[cap] and fall < TRAP_FALL
#: CVODE's linear multistep methods: config name -> scikit-sundae's name
METHODS = {"bdf": "BDF", "adams": "Adams"}


class _Unconstrained(int):
    """The constraint type 0 ("no constraint"), in a form scikit-sundae accepts.

    scikit-sundae 1.2 allocates CVODE's constraints vector with ``N_VNew_Serial``
    (uninitialised memory) and writes only the listed indices, so every other entry
    holds whatever was in memory: random constraints on ``S`` and the mass states,
    or CVODE's "illegal values in constraints vector" (seen here, run to run).  So
    every index must be listed; but its validator admits only -2, -1, 1, 2.  This
    integer is 1 for that membership test (compared in C, with no Python-level
    ``__eq__``: the test runs once per unknown on every solver created) and converts
    to 0.0 when scikit-sundae stores it into the vector.
    """

    def __new__(cls):
        return super().__new__(cls, 1)

    def __float__(self) -> float:
        return 0.0

    def __repr__(self) -> str:
        return "_UNCONSTRAINED"


_UNCONSTRAINED = _Unconstrained()


class _ConstraintTypes(Sequence):
    """The constraint types as a lazy sequence: ``1`` where the mask is set, else
    :data:`_UNCONSTRAINED`.  A mask byte per entry instead of a list of references (16
    MB at 10^6 cells, kept for the solver's lifetime inside scikit-sundae's options)."""

    def __init__(self, mask: np.ndarray):
        self._mask = mask

    def __len__(self) -> int:
        return int(self._mask.size)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return 1 if self._mask[i] else _UNCONSTRAINED

    def __iter__(self):
        for start in range(0, self._mask.size, 65536):
            for flag in self._mask[start:start + 65536].tolist():
                yield 1 if flag else _UNCONSTRAINED


def constraint_options(size: int, nonnegative) -> dict:
    """``constraints_idx``/``constraints_type`` for CVODE: ``>= 0`` on ``nonnegative``,
    explicitly unconstrained everywhere else (see :class:`_Unconstrained`).  Both are
    lazy (a ``range`` and a mask-backed sequence): scikit-sundae only iterates them."""
    mask = np.zeros(size, dtype=bool)
    mask[np.asarray(nonnegative, dtype=int)] = True
    return {"constraints_idx": range(size), "constraints_type": _ConstraintTypes(mask)}


class _Counted:
    """Wraps the user callbacks and counts their calls."""

    def __init__(self, rhs, jac):
        self.rhs_fn, self.jac_fn = rhs, jac
        self.nrhs = 0
        self.njac = 0
        self.nsetup = 0
        self.npsolve = 0
        self.preconditioner = ""

    def rhs(self, t, y, ydot):
        self.nrhs += 1
        self.rhs_fn(t, y, ydot)

    def jac(self, t, y, ydot, JJ):
        self.njac += 1
        self.jac_fn(t, y, JJ)


class SparseLU:
    """``I - gamma J`` factorised by SuperLU (``splu``, COLAMD ordering): the exact
    preconditioner of ``gmres``.  Any object with the same ``setup(data, gamma)`` and
    ``solve(r) -> z`` (e.g. :class:`bcre_mol.discretisation.lines.LineRelaxation`) can take its
    place (:func:`integrate`'s ``preconditioner``); ``name`` says which in the result."""

    name = "lu"

    def __init__(self, pattern: sp.spmatrix):
        from scipy.sparse.linalg import splu
        self._splu = splu
        self.pattern = sp.csc_matrix(pattern)
        self.eye = sp.identity(self.pattern.shape[0], format="csc")
        self.lu = None

    @property
    def nnz(self) -> int:
        """The number of non-zeros of the Jacobian's pattern."""
        return int(self.pattern.nnz)

    def setup(self, data: np.ndarray, gamma: float) -> None:
        """Factorise ``I - gamma J``, ``J`` the pattern with the values ``data``."""
        J = sp.csc_matrix((data, self.pattern.indices, self.pattern.indptr),
                          shape=self.pattern.shape)
        self.lu = self._splu((self.eye - gamma * J).tocsc(), permc_spec="COLAMD")

    def solve(self, r: np.ndarray) -> np.ndarray:
        """``z`` with ``(I - gamma J) z = r``, by the last factorisation."""
        return self.lu.solve(r)


class _Preconditioner:
    """CVODE's ``psetup``/``psolve`` over a factorisation of ``I - gamma J``: the
    analytic Jacobian is evaluated when CVODE asks (``jok`` false) and kept otherwise.

    ``psolve`` returns ``scale`` times the factorisation's solution: with left
    preconditioning GMRES stops when the norm of the preconditioned residual falls below
    ``CVLS_EPLIN`` times the Newton tolerance, so a preconditioner scaled by ``c`` makes it
    stop at ``1 / c`` of it, with the same Krylov iterates (GMRES does not see a scalar
    factor otherwise).  ``scale = CVLS_EPLIN / linear_tolerance`` sets the factor
    scikit-sundae does not expose (:data:`LINEAR_TOLERANCE`)."""

    def __init__(self, counted: _Counted, factor, linear_tolerance: float | None = None):
        if linear_tolerance is None:
            linear_tolerance = LINEAR_TOLERANCE
        if not linear_tolerance > 0.0:
            raise ValueError(f"linear_tolerance = {linear_tolerance!r}: must be > 0")
        self.c = counted
        self.data = np.zeros(factor.nnz)
        self.factor = factor
        self.scale = CVLS_EPLIN / float(linear_tolerance)

    def setup(self, t, y, yp, jok, jnew, gamma):
        if not jok:
            self.c.njac += 1
            self.c.jac_fn(t, y, self.data)
            jnew[0] = 1
        else:
            jnew[0] = 0
        self.c.nsetup += 1
        self.factor.setup(self.data, gamma)

    def solve(self, t, y, yp, rvec, zvec, gamma, delta, lr):
        self.c.npsolve += 1
        np.multiply(self.factor.solve(np.asarray(rvec)), self.scale, out=zvec)


def cvode_options(size: int, counted: _Counted, *, linear_solver: str,
                  pattern: sp.spmatrix | None, bandwidth: tuple[int, int] | None,
                  rtol: float, atol: float | np.ndarray, nonnegative, max_steps: int,
                  method: str, max_order: int | None, preconditioner=None,
                  linear_tolerance: float | None = None, **extra) -> dict:
    """The keyword arguments of ``sksundae.cvode.CVODE`` for one run: tolerances, the
    method and its order cap, the constraints and the linear solver (module doc).  With
    ``band`` neither ``jacfn`` nor ``sparsity`` is passed (scikit-sundae would allocate
    an ``N x N`` array); ``gmres`` is preconditioned when ``counted`` has a Jacobian and
    ``pattern`` or ``preconditioner`` is given: by ``preconditioner`` (an object with
    ``nnz``, ``setup(data, gamma)`` and ``solve(r)``) or else by :class:`SparseLU` of
    ``pattern``, GMRES solving to ``linear_tolerance`` times the Newton tolerance
    (``None``: :data:`LINEAR_TOLERANCE`)."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; allowed {tuple(METHODS)}")
    opts = dict(method=METHODS[method], rtol=rtol, atol=atol,
                max_num_steps=max(int(max_steps), 1))
    if max_order is not None:
        opts["max_order"] = int(max_order)
    if nonnegative is not None and len(nonnegative):
        opts.update(constraint_options(size, nonnegative))
    if linear_solver == "band":
        if bandwidth is None:
            raise ValueError("the band solver needs the bandwidths")
        opts.update(linsolver="band", lband=int(bandwidth[0]), uband=int(bandwidth[1]))
    elif linear_solver == "sparse":
        if pattern is None:
            raise ValueError("the sparse solver needs the sparsity pattern")
        opts.update(linsolver="sparse", sparsity=sp.csc_matrix(pattern))
        if counted.jac_fn is not None:
            opts["jacfn"] = counted.jac
    elif linear_solver == "gmres":
        opts.update(linsolver="gmres", krylov_dim=extra.pop("krylov_dim", 20))
        if counted.jac_fn is not None and (pattern is not None or preconditioner is not None):
            from sksundae.cvode import CVODEPrecond
            factor = preconditioner if preconditioner is not None else SparseLU(pattern)
            pre = _Preconditioner(counted, factor, linear_tolerance)
            counted.preconditioner = getattr(factor, "name", type(factor).__name__)
            opts["precond"] = CVODEPrecond(pre.setup, pre.solve, side="left")
    else:
        raise ValueError(f"unknown linear solver {linear_solver!r}; allowed {LINEAR_SOLVERS}")
    opts.update(extra)
    return opts


class OrderControl:
    """The automatic BDF order cap of a run (:func:`order_cap`, :func:`trapped`).

    ``cap`` is the current cap (``None``: CVODE's own maximum, never changed),
    ``caps`` every cap used, in order.  :meth:`after_step` is told of every step and
    returns the lower cap to restart CVODE with, or ``None`` to go on.  With
    ``oscillation_rate`` ``None`` (or a fixed cap) it never lowers the cap.
    """

    def __init__(self, cap: int | None, oscillation_rate: Callable | None):
        self.adaptive = cap is None and oscillation_rate is not None
        self.cap = BDF_ORDERS[0] if self.adaptive else cap
        self.caps = [self.cap] if self.cap is not None else []
        self.oscillation_rate = oscillation_rate
        self.rate, self.rate_at, self.rate_t = 0.0, -1, 0.0
        self.restarted_at, self.best_h = 0, 0.0     # the trap test's windows

    def after_step(self, t: float, h: float, y: np.ndarray, steps: int) -> int | None:
        """Told of every step (time, step size, state, step count): the lower cap to
        restart CVODE with, or ``None`` to go on."""
        if not self.adaptive or self.cap <= BDF_ORDERS[-1]:
            return None
        cap = lower = self.cap
        if steps - self.rate_at >= RATE_EVERY or self.rate_at < 0:
            if self.rate_at >= self.restarted_at + RATE_EVERY:     # a settled window
                mean_h = (t - self.rate_t) / (steps - self.rate_at)
                self.best_h = max(self.best_h, mean_h)
                if trapped(mean_h * self.rate, mean_h / self.best_h, cap):
                    lower = BDF_ORDERS[BDF_ORDERS.index(cap) + 1]
            self.rate, self.rate_at, self.rate_t = (float(self.oscillation_rate(t, y)),
                                                    steps, t)
        lower = min(lower, order_cap(h * self.rate, cap))
        if lower >= cap:
            return None
        self.cap = lower
        self.caps.append(lower)
        self.restarted_at, self.best_h = steps, 0.0
        return lower


def integrate(rhs: Callable, y0: np.ndarray, t_out: np.ndarray, *,
              jac: Callable | None = None, pattern: sp.spmatrix | None = None,
              bandwidth: tuple[int, int] | None = None, linear_solver: str = "sparse",
              rtol: float = 1e-6, atol: float | np.ndarray = 1e-9,
              nonnegative: np.ndarray | None = None, max_steps: int = 1_000_000,
              progress: Progress | None = None, monitor: Monitor | None = None,
              method: str = "bdf", max_order: int | None = None,
              oscillation_rate: Callable[[float, np.ndarray], float] | None = None,
              preconditioner=None, linear_tolerance: float | None = None,
              **cvode_extra) -> IntegrationResult:
    """Integrate ``dy/dt = rhs(t, y)`` from ``t_out[0]`` through every ``t_out``.

    ``rhs(t, y, ydot)`` and ``jac(t, y, JJ)`` write in place.  ``nonnegative``
    lists indices kept ``>= 0`` by CVODE's inequality constraints.  ``progress(t,
    steps)`` is called after every internal step.  ``monitor(t, steps, snapshot)``
    is called after every call of the step function; ``snapshot()`` returns the
    result so far (every output reached plus the current state, built on demand,
    without copying the outputs: use or copy it before the monitor returns); a True
    return stops the run with ``status = "interrupted"``.  An exception of a
    callback (``rhs``, ``jac``, ``progress``, ``monitor``) ends the run with
    ``status = "failed"`` and its message; ``BaseException``s that are not
    ``Exception``s (``KeyboardInterrupt``, ``SystemExit``) propagate.  Extra keyword
    arguments go to ``sksundae.cvode.CVODE`` (e.g. ``max_step``).

    ``method``: ``"bdf"`` or ``"adams"``; ``max_order`` caps the method's order.  With
    BDF and no ``max_order``, ``oscillation_rate(t, y)`` (an estimate of the largest
    imaginary part of the Jacobian's eigenvalues, ``|v| / dx`` for advection) lets the
    driver choose the cap (:class:`OrderControl`).

    ``preconditioner``: what factorises ``I - gamma J`` for ``gmres`` (``nnz``, the
    length of ``jac``'s CSC values; ``setup(data, gamma)`` with those values; ``solve(r)
    -> z``); default :class:`SparseLU` of ``pattern``.  ``linear_tolerance``: GMRES'
    tolerance over the Newton iteration's, with a preconditioner (``None``:
    :data:`LINEAR_TOLERANCE`, read at the call; CVODE's own is :data:`CVLS_EPLIN`).

    ``jac_evals`` counts the Jacobians the linear solver used: CVODE's own count for
    ``band`` (its difference quotients) and ``sparse``, the analytic evaluations for
    the preconditioner of ``gmres``.
    """
    from sksundae.cvode import CVODE

    t_out = np.asarray(t_out, float)
    y0 = np.asarray(y0, float)
    counted = _Counted(rhs, jac)
    order = OrderControl(max_order, oscillation_rate if method == "bdf" else None)
    opts = cvode_options(y0.size, counted, linear_solver=linear_solver, pattern=pattern,
                         bandwidth=bandwidth, rtol=rtol, atol=atol, nonnegative=nonnegative,
                         max_steps=max_steps, method=method, max_order=order.cap,
                         preconditioner=preconditioner,
                         linear_tolerance=linear_tolerance, **cvode_extra)

    def new_solver(t0: float, y_start: np.ndarray, **extra):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = CVODE(counted.rhs, **{**opts, **extra})
        s.init_step(t0, y_start)
        return s

    start = _time.perf_counter()
    solver = new_solver(float(t_out[0]), y0)
    out = Outputs(t_out, y0)
    steps, status, message = 0, "ok", "reached the final time"
    cvode_jacs = [0, 0]      # Jacobians of the solvers before the current one, and of it

    def result(status: str, message: str) -> IntegrationResult:
        t, y = out.arrays(complete=status == "ok")
        njac = counted.njac if linear_solver == "gmres" else sum(cvode_jacs)
        return IntegrationResult(
            t=t, y=y, success=status == "ok", status=status, message=message,
            steps=steps, rhs_evals=counted.nrhs, jac_evals=njac,
            linear_setups=counted.nsetup, wall_time_s=_time.perf_counter() - start,
            linear_solver=linear_solver, preconditioner=counted.preconditioner,
            preconditioner_solves=counted.npsolve, order_caps=tuple(order.caps),
            method=f"mol-cvode-{method}")

    def stopped() -> str:
        return stopped_message(out.t_now, steps, t_out[-1])

    def snapshot() -> IntegrationResult:
        # valid until the monitor returns: its last row is the live current state
        return result("interrupted", stopped())

    try:
        for t_next in t_out[1:]:
            while out.t_now < t_next:
                if steps >= max_steps:
                    status = "failed"
                    message = max_steps_message(max_steps, out.t_now, t_out[-1])
                    break
                res = solver.step(float(t_next), method="onestep", tstop=float(t_next))
                if not res.success:
                    status = "failed"
                    message = f"CVODE failed at t = {out.t_now:.6g}: {res.message}"
                    break
                steps += 1
                cvode_jacs[1] = int(res.njev)
                h = float(res.t) - out.t_now
                out.t_now, out.y_now = float(res.t), res.y
                cap = order.after_step(out.t_now, h, out.y_now, steps)
                if cap is not None:                 # restart below the stability limit
                    opts["max_order"] = cap
                    cvode_jacs[0] += cvode_jacs[1]
                    cvode_jacs[1] = 0
                    solver = None           # free it first: one solver's memory at a time
                    solver = new_solver(out.t_now, out.y_now, first_step=0.1 * h)
                if progress is not None:
                    progress(out.t_now, steps)
                if monitor is not None and monitor(out.t_now, steps, snapshot):
                    status, message = "interrupted", stopped()
                    break
            if status != "ok":
                break
            out.reached(t_next)
    except Exception as exc:       # a callback raised: keep what was computed
        status = "failed"
        message = callback_failure_message(out.t_now, exc)
    except BaseException:          # KeyboardInterrupt, an abort: on to the caller
        if linear_solver == "sparse" and steps == 0:
            _set_up_before_free(solver, counted, y0.size)
        raise
    if linear_solver == "sparse" and steps == 0 and status == "failed":
        _set_up_before_free(solver, counted, y0.size)
    return result(status, message)


def _set_up_before_free(solver, counted: _Counted, size: int) -> None:
    """Take one step of ``dy/dt = 0`` from ``y = 0`` so that SuperLU_MT gets set up.

    scikit-sundae 1.2 with SUNDIALS' SuperLU_MT frees structures that were never
    allocated when a solver that never reached its first linear-solver setup is
    destroyed (CVODE failed at once: an exception in the first RHS calls, an unusable
    stop time): heap corruption, and the process aborts.  A solver that took one step
    is freed cleanly, so a failed run that never stepped takes this harmless step first.
    """
    counted.rhs_fn = lambda t, y, ydot: ydot.fill(0.0)
    if counted.jac_fn is not None:
        counted.jac_fn = lambda t, y, JJ: JJ.fill(0.0)
    try:
        solver.init_step(0.0, np.zeros(size))
        solver.step(1.0, method="onestep")
    except Exception:          # pragma: no cover - nothing else to do
        pass
