"""``solver.method = "auto"``: BDF or an explicit method, chosen before the run and, for
an explicit one, again on the way.

An explicit step is held by stability, ``h <= beta / rho`` (``rho`` the spectral radius of
the Jacobian, ``beta`` the method's stability interval), or by accuracy; BDF's step by
accuracy (and, on advection, by its order cap).  :func:`decide` predicts the work of each
method over the run, in right-hand-side evaluations, from an :class:`Estimate` of the
built problem:

``rho``     ``|lambda|_max`` of the Jacobian by a power iteration on central
            differences of the right-hand side (:func:`spectral_radius`) at the end of
            the trial (the Gershgorin bound of the analytic Jacobian is no
            substitute: on a surface the coupling of ``R`` to the slope of ``S`` makes it
            100 times too large; ARPACK took up to 5 s);
``h_bdf``   BDF's mean step over the second half of a short trial from the initial state
            (CVODE with the run's own linear solver): its step with its order cap;
``h_acc``   the largest step of that trial but its last (cut by the trial's end): the
            accuracy-held step of the run's time scale.

The trial covers the first output interval, at most :data:`TRIAL_FRACTION` of the run and
:data:`TRIAL_STEPS` steps; its cost (a few percent of a BDF run) is in the reason, and it
is not reused.  The predicted work over the run's length ``T``:

- ``bdf``: ``T / h_bdf`` steps of :data:`WORK_PER_STEP` ``["bdf"]`` right-hand sides (its
  Newton iterations, Jacobians and factorisations, in the time of right-hand sides);
- ``erk``, ``ssp``: ``T / min(a h_acc, beta / rho)`` steps (:data:`ACCURACY`,
  :data:`BETA`) of their stages.

The least wins, BDF on a tie.  Neither the estimate nor :func:`decide` needs ARKODE;
without it (Python 3.11) ``auto`` is ``bdf`` and nothing is estimated.

What the first output interval cannot show, a run that settles later (the pile on a
table, whose BDF steps then grow) or a fast transient that is all the trial sees (a large
``gamma``), is caught on the way: an explicit run stops at the output times of
:func:`recheck_indices` (past a tenth and three tenths of the run), and where its steps
are held by stability and its rest is worth it (:func:`worth_rechecking`), a new estimate
from the state reached chooses the method of the rest.  BDF, once chosen, runs to the end
(its steps grow by themselves).  The run is then one result of its parts
(:func:`bcre_mol.integrators.base.joined`), its ``method`` naming each
(``mol-arkode-erk+mol-cvode-bdf``) and its reason every choice.  The constants are
measured (``benchmarks/methods.py``, ``tests/test_auto.py``; docs/model.md, "Time
integration").
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bcre_mol.integrators.base import IntegrationResult
from bcre_mol.pipeline.problem import Problem

#: stability interval of each explicit method against ``rho``, ``h <= beta / rho``
#: (measured from the stability-held step counts: Dormand-Prince 3.17-3.28 on the default
#: avalanche at 800 and 3200 cells and at kappa = 0.05 on 2000 and 10^4 cells; SSP(4,3)
#: 5.15 at kappa = 0.05 on 10^4 cells)
BETA = {"erk": 3.2, "ssp": 5.15}
#: right-hand sides per step (Dormand-Prince: 6 stages and FSAL, with its rejected steps
#: 7.2-8.4 measured; SSP(4,3): 4; BDF: its wall time per step over that of one right-hand
#: side, 4.5-7 measured on a line and 5-11 on a surface)
WORK_PER_STEP = {"bdf": 6.0, "erk": 7.5, "ssp": 4.0}
#: accuracy-held step of each explicit method over ``h_acc`` (measured at rtol 1e-6:
#: Dormand-Prince 3.5-4 on the default avalanche at 200 and 400 cells; SSP(4,3) 0.6-0.65
#: on the avalanche at 800-3200 cells, where it took about 1 200 steps whatever the grid)
ACCURACY = {"erk": 4.0, "ssp": 0.62}
#: the trial covers at most this fraction of the run ...
TRIAL_FRACTION = 0.05
#: ... and at most this many steps
TRIAL_STEPS = 40
#: products of the power iteration (two right-hand sides each)
POWER_ITERATIONS = 40
#: an explicit run is looked at again at the first output time past each of these
#: fractions of the run (:func:`recheck_indices`) ...
RECHECKS = (0.1, 0.3)
#: ... when its steps are held by stability, at least this fraction of ``beta / rho`` ...
STABILITY_HELD = 0.7
#: ... and its rest, at the pace so far, would cost at least this many times the estimate
#: made before the run, in right-hand sides (a recheck costs at most about a tenth of what
#: it may save)
RECHECK_WORTH = 10.0
#: the methods ``auto`` chooses among, BDF first (it wins a tie)
CANDIDATES = ("bdf", "erk", "ssp")

#: a trial: ``trial(problem, method, progress, max_steps) -> result`` of the problem cut to
#: the trial's times, ``progress(t, steps)`` told of every step
Trial = Callable[[Problem, str, Callable[[float, int], None], int], IntegrationResult]


@dataclass(frozen=True)
class Estimate:
    """What :func:`decide` reads (module doc): ``rho``, ``h_bdf``, ``h_acc``, ``T`` (the
    run's length), the trial's ``steps`` and ``t`` (its end), and ``wall_s`` (its cost,
    with the power iteration)."""

    rho: float
    h_bdf: float
    h_acc: float
    T: float
    steps: int = 0
    t: float = 0.0
    wall_s: float = 0.0

    @property
    def stiffness(self) -> float:
        """``rho * h_acc``: the accuracy-held step in units of the explicit stability
        limit (order one: not stiff)."""
        return self.rho * self.h_acc

    def step(self, method: str) -> float:
        """The predicted mean step of ``method`` over the run (module doc)."""
        if method == "bdf":
            return self.h_bdf
        limit = BETA[method] / self.rho if self.rho > 0 else math.inf
        return min(ACCURACY[method] * self.h_acc, limit)

    @property
    def work_of_estimate(self) -> float:
        """What the estimate cost, in right-hand sides: its BDF trial steps at
        :data:`WORK_PER_STEP` and the power iteration's products (two each)."""
        return WORK_PER_STEP["bdf"] * self.steps + 2 * POWER_ITERATIONS

    def work(self, method: str) -> float:
        """The predicted right-hand sides of ``method`` over the run (module doc)."""
        h = self.step(method)
        return WORK_PER_STEP[method] * self.T / h if h > 0 else math.inf


@dataclass(frozen=True)
class Choice:
    """The method ``auto`` runs, and why (one line, with the estimate's numbers)."""

    method: str
    reason: str


def spectral_radius(system, t: float, y: np.ndarray, iterations: int = POWER_ITERATIONS
                    ) -> float:
    """``|lambda|_max`` of the Jacobian at ``(t, y)`` by the power iteration: the geometric
    mean growth of ``|J^k x|`` over the second half of ``iterations`` products from a
    fixed random ``x``, each product the central difference of the right-hand side

        J x ~ (f(y + d x) - f(y - d x)) / (2 d),    d = eps^(1/3) (1 + max |y|) sqrt(N)

    (``|x| = 1``: a change of ``eps^(1/3)`` times the state's scale per component).  No
    Jacobian is assembled: a run whose linear solver does without the analytic one (the
    band) neither compiles nor stores it for the estimate.  Where a law switches (``R+``
    at ``R = 0``) the central difference takes the mean of the two sides' slopes, a
    linear map still.  Measured against the power iteration on the analytic Jacobian at
    the trial's end: the same to 1e-3 on eight cases (lines, mixtures, surfaces), 5 %
    below it on the 200-cell avalanche; 1-78 ms (within 1-3 % of ARPACK's)."""
    y = np.ascontiguousarray(y, dtype=float)
    n = y.size
    x = np.random.default_rng(0).standard_normal(n)
    x /= np.linalg.norm(x)
    d = float(np.cbrt(np.finfo(float).eps)) * (1.0 + float(np.abs(y).max(initial=0.0))) \
        * math.sqrt(n)
    plus, minus = np.empty(n), np.empty(n)
    logs = []
    for _ in range(iterations):
        system.rhs(t, y + d * x, plus)
        system.rhs(t, y - d * x, minus)
        x = (plus - minus) / (2.0 * d)
        norm = float(np.linalg.norm(x))
        if not norm > 0.0:
            return 0.0
        logs.append(math.log(norm))
        x /= norm
    return math.exp(float(np.mean(logs[iterations // 2:])))


def trial_times(t_out: np.ndarray) -> np.ndarray:
    """``[t0, t1]``: the trials' interval (module doc)."""
    t0, t_end = float(t_out[0]), float(t_out[-1])
    return np.array([t0, min(float(t_out[1]), t0 + TRIAL_FRACTION * (t_end - t0))])


def recheck_indices(t_out: np.ndarray) -> list[int]:
    """The output indices at which an explicit ``auto`` run is estimated again: the first
    output time past each fraction of :data:`RECHECKS` of the run, neither the first nor
    the last."""
    t_out = np.asarray(t_out, float)
    t0, length = float(t_out[0]), float(t_out[-1] - t_out[0])
    found = {int(np.searchsorted(t_out, t0 + f * length)) for f in RECHECKS}
    return sorted(k for k in found if 0 < k < t_out.size - 1)


def worth_rechecking(method: str, rho: float, mean_step: float, rest_work: float,
                     estimate_work: float) -> bool:
    """Whether an explicit ``method`` run is estimated again at a recheck: its mean step
    so far ``mean_step`` is held by stability (at least :data:`STABILITY_HELD` of
    ``beta / rho``, ``rho`` at the state reached: only then may BDF's steps be much
    longer), and ``rest_work``, the right-hand sides of the rest of the run at its pace
    so far, is at least :data:`RECHECK_WORTH` times ``estimate_work``, those of an
    estimate (:attr:`Estimate.work_of_estimate`).  Counts, not seconds: the same run
    decides the same way on a loaded machine."""
    held = rho > 0 and mean_step >= STABILITY_HELD * BETA[method] / rho
    return held and rest_work >= RECHECK_WORTH * estimate_work


def _steps_of(trial: Trial, problem: Problem, method: str, max_steps: int):
    """``(result, step sizes)`` of one trial."""
    reached: list[float] = []
    result = trial(problem, method, lambda t, _steps: reached.append(t), max_steps)
    return result, np.diff(np.concatenate([[problem.t_out[0]], reached]))


def _mean_of_second_half(dh: np.ndarray) -> float:
    half = dh[dh.size // 2:]
    return float(half.mean()) if half.size else 0.0


def estimate(problem: Problem, trial: Trial, max_steps: int = TRIAL_STEPS) -> Estimate:
    """The :class:`Estimate` of a built problem; ``trial`` integrates a short problem with
    BDF (:func:`bcre_mol.pipeline.runner.solve`) in at most ``max_steps`` steps (and
    :data:`TRIAL_STEPS`: a run's ``solver.max_steps`` bounds its trial too).  The problem
    is not changed."""
    start = time.perf_counter()
    system, t_out = problem.system, problem.t_out
    short = dataclasses.replace(problem, t_out=trial_times(t_out))
    result, dh = _steps_of(trial, short, "bdf", max(1, min(TRIAL_STEPS, max_steps)))
    h_acc = float(dh[:-1].max()) if dh.size > 1 else float(dh.max(initial=0.0))
    rho = spectral_radius(system, float(result.t[-1]), np.asarray(result.y[-1], float))
    return Estimate(rho=rho, h_bdf=_mean_of_second_half(dh), h_acc=h_acc,
                    T=float(t_out[-1] - t_out[0]), steps=int(dh.size),
                    t=float(result.t[-1]), wall_s=time.perf_counter() - start)


def decide(est: Estimate | None, explicit_available: bool) -> Choice:
    """The method of ``auto`` from an estimate (module doc); ``est`` may be ``None``
    when ARKODE is not available (then nothing is estimated)."""
    if not explicit_available:
        return Choice("bdf", "no ARKODE here (sundials4py needs Python >= 3.12)")
    if est is None:
        raise ValueError("decide: an estimate is needed when ARKODE is available")
    work = {m: est.work(m) for m in CANDIDATES}
    best = min(CANDIDATES, key=lambda m: work[m])       # the first of equals: bdf
    steps = ", ".join(f"{m} {est.step(m):.3g}" for m in CANDIDATES)
    return Choice(best, (
        "predicted right-hand sides " + ", ".join(f"{m} {work[m]:.3g}" for m in CANDIDATES)
        + f" (mean steps {steps}); rho = {est.rho:.3g}, rho*h = {est.stiffness:.3g} with h "
        f"= {est.h_acc:.3g} BDF's largest trial step; trials to t = {est.t:.3g} in "
        f"{est.wall_s:.2g} s"))
