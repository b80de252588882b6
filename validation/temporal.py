"""The observed temporal order of every ``solver.method``, the spatial error taken out.

The problem is the semi-discrete system of one manufactured study (:data:`CASE`: the BCRE
exchange, constant velocity, conservative rolling, inflow and outflow, the second-order
scheme; its sources depend on ``t``) on :data:`CELLS` cells to ``t = 0.5`` (ARKODE's
ladders: 20, whose stability limit leaves room for the fixed steps; CVODE's: 40).  The error of
a run is the max-norm difference of its final state from the *same* semi-discrete system
integrated by BDF at ``rtol = 1e-14``, ``atol = 1e-16`` (:data:`REFERENCE`): what is left
is the time error alone (the spatial error of 20 cells, ~1e-3, would swamp it).

Two ladders, because the bindings allow a fixed step for one package only:

- ``erk``, ``ssp`` (ARKODE): a **fixed-step** ladder (``ARKodeSetFixedStep``): the slope of
  log error against log step is the method's order itself, no controller in between.
  The steps stay above the stability limit of the 20-cell system below (Dormand-Prince
  diverges at 24 steps to ``t = 0.5``) and the errors above the reference's (~1e-14).
- ``bdf``, ``adams`` (CVODE): a **tolerance** ladder at a fixed order cap, the order the
  slope of log error against log *steps*.  CVODE's step cannot be usefully fixed:
  ``min_step = max_step`` leaves its order ramp (it starts at order 1 and raises the
  order one step at a time), whose first steps' errors would dominate the global error.
  The cap is the design order (BDF 2 and 5, Adams 4: Adams' own maximum, 12, is never
  reached on a problem this smooth and short).  ``rtol`` runs from 1e-5 to 1e-10.

The tolerances of the check (:data:`TOLERANCE`): a fixed-step order may be 0.3 below the
design order (an order below by one fails) and up to 1.0 above it (measured: Dormand-
Prince 5.6-5.9 on this problem, its leading error coefficient small against the next; 5.15
on the rotation of tests/test_arkode.py); a tolerance-ladder order 0.5 either way (the
a tolerance-ladder order 0.5 below and 2.0 above: over a ladder of 40-2000 steps the
controller changes the order and the distribution of the steps with the tolerance, so the
error is only roughly a power of the steps, and above the order it overshoots (measured
on 40 cells: BDF2 2.04 and 2.07 on two ranges of ``rtol``, BDF5 5.54 and 6.39, Adams4 5.13
and 5.21; 20 cells: BDF5 6.3-6.7, Adams4 4.2-6.8).  The lower bound is what a defect
breaks: a method that falls back to order 1, or a time error that does not fall (a
floor), gives a slope near 1 or 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bcre_mol.config.schema import Config
from bcre_mol.integrators import arkode
from bcre_mol.integrators.arkode import integrate_arkode
from bcre_mol.pipeline.runner import solve
from bcre_mol.pipeline.variants import variant_of
from bcre_mol.validation.manufactured import manufactured_case

#: the study whose semi-discrete system is integrated
CASE = ("bcre", "constant", "conservative")
CELLS = {"arkode": 20, "cvode": 40}
#: the reference run's tolerances
REFERENCE = {"rtol": 1e-14, "atol": 1e-16}
#: fixed-step ladders: steps to t_end
FIXED_STEPS = {"erk": (48, 64, 96, 128, 192), "ssp": (32, 64, 128, 256)}
#: the tolerance ladder (``atol = rtol / 100``)
RTOLS = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
#: the ladders: (label, method, order cap, design order)
LADDERS = (("erk", "erk", None, 5), ("ssp", "ssp", None, 3), ("bdf, order <= 2", "bdf", 2, 2),
           ("bdf, order <= 5", "bdf", 5, 5), ("adams, order <= 4", "adams", 4, 4))
#: allowed observed - design order: ``{kind: (below, above)}`` (module doc)
TOLERANCE = {"fixed step": (0.3, 1.0), "tolerance": (0.5, 2.0)}


@dataclass(frozen=True)
class OrderResult:
    """One ladder: its ``label``, ``method``, ``kind`` (``"fixed step"`` or
    ``"tolerance"``), the rungs (``steps``, ``errors``), the ``observed`` order (least-
    squares slope), the ``design`` order and whether it ``passed``; ``skipped`` says why a
    method was not run (no ARKODE)."""

    label: str
    method: str
    kind: str
    steps: tuple[int, ...]
    errors: tuple[float, ...]
    observed: float
    design: int
    passed: bool
    skipped: str = ""


def _problem(package: str, **solver):
    d = manufactured_case(*CASE).config(CELLS[package])
    d.setdefault("solver", {}).update(solver)
    d["time"]["outputs"] = 2
    cfg = Config(d)
    return variant_of(cfg).build_problem(cfg)


def _error(problem, y: np.ndarray, reference: np.ndarray) -> float:
    """Max-norm difference over the fields (the cumulative masses left out)."""
    cells = problem.system.layout.indices
    idx = np.concatenate([cells(name) for name in problem.system.layout.fields])
    return float(np.max(np.abs(np.asarray(y)[idx] - reference[idx])))


def _verdict(kind: str, observed: float, design: int) -> bool:
    below, above = TOLERANCE[kind]
    return bool(design - below <= observed <= design + above)


def temporal_orders() -> list[OrderResult]:
    """Every ladder of :data:`LADDERS` (module doc); an ARKODE method without
    sundials4py is reported as skipped.  About 5 s."""
    references = {package: np.asarray(solve(_problem(package, **REFERENCE),
                                             method="bdf").y[-1]) for package in CELLS}
    base = _problem("arkode")
    T = float(base.t_out[-1] - base.t_out[0])
    out = []
    for label, method, cap, design in LADDERS:
        if method in arkode.METHODS:
            kind = "fixed step"
            if not arkode.available():
                out.append(OrderResult(label, method, kind, (), (), float("nan"), design,
                                       True, "no sundials4py (Python >= 3.12)"))
                continue
            steps = FIXED_STEPS[method]
            errors = [_error(base, integrate_arkode(
                base.system.rhs_function(), base.y0, base.t_out, method=method,
                fixed_step=T / n).y[-1], references["arkode"]) for n in steps]
        else:
            kind = "tolerance"
            steps, errors = [], []
            for rtol in RTOLS:
                p = _problem("cvode", method=method, max_order=cap, rtol=rtol,
                             atol=rtol / 100)
                r = solve(p)
                steps.append(r.steps)
                errors.append(_error(p, r.y[-1], references["cvode"]))
        observed = float(-np.polyfit(np.log(steps), np.log(errors), 1)[0])
        out.append(OrderResult(label, method, kind, tuple(int(n) for n in steps),
                               tuple(errors), observed, design,
                               _verdict(kind, observed, design)))
    return out
