"""What every time integrator shares: the inputs' protocol, the result, the outputs.

An integrator is a function ``integrate(rhs, y0, t_out, *, rtol, atol, nonnegative,
max_steps, progress, monitor, ...) -> IntegrationResult`` (:func:`.cvode.integrate`,
:func:`.arkode.integrate_arkode`).  The common inputs:

``rhs(t, y, ydot)``   the right-hand side, written in place; ``y`` is read-only.
``y0``, ``t_out``     the initial state at ``t_out[0]`` and every output time.
``rtol``, ``atol``    the tolerances (``atol`` a scalar or one value per unknown).
``nonnegative``       indices of the unknowns kept ``>= 0`` (``R``).
``max_steps``         most steps before the run stops as failed.
``progress(t, steps)``  called after every internal step (:data:`Progress`).
``monitor(t, steps, snapshot)``  called after every step (:data:`Monitor`); a True
                      return stops the run (``status = "interrupted"``); ``snapshot()``
                      builds, only when called, the :class:`IntegrationResult` of every
                      output reached plus the current state (a view: use or copy it
                      before the monitor returns).

An exception of a callback ends the run with ``status = "failed"`` and its message;
``BaseException``s that are not ``Exception``s (``KeyboardInterrupt``, ``SystemExit``)
propagate.  What stops a run and what is saved when is the caller's business.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

STATUSES = ("ok", "failed", "interrupted")


@dataclass
class IntegrationResult:
    """Every output time reached (``t``, rows of ``y``), plus the last state computed
    when the run stopped between two output times.  ``status``: ``"ok"`` (reached the
    last output time), ``"failed"`` (the integrator, ``max_steps`` or an exception of a
    callback stopped it) or ``"interrupted"`` (the monitor stopped it); ``success``
    is ``status == "ok"``.  ``method`` names the integration (``"mol-cvode-bdf"``,
    ``"mol-arkode-erk"``, ...; ``""``: not said).  ``wall_time_s``: the seconds of the
    integration; ``compile_time_s``: the seconds of it that went into compiling kernels
    first used during the integration, which the caller moves out of ``wall_time_s``
    (:func:`bcre_mol.pipeline.runner.solve`; the integrators themselves leave it 0)."""

    t: np.ndarray
    y: np.ndarray                 # (len(t), size)
    success: bool
    message: str
    steps: int = 0
    rhs_evals: int = 0
    jac_evals: int = 0
    linear_setups: int = 0
    wall_time_s: float = 0.0      # the integration, without compile_time_s
    compile_time_s: float = 0.0   # kernels compiled during the integration (lazily)
    linear_solver: str = ""
    preconditioner: str = ""      # the factorisation preconditioning gmres ("" for none)
    preconditioner_solves: int = 0
    stats: dict = field(default_factory=dict)
    order_caps: tuple = ()        # the BDF order caps used, in order (automatic choice)
    status: str = ""              # derived from ``success`` when not given
    method: str = ""

    def __post_init__(self):
        if not self.status:
            self.status = "ok" if self.success else "failed"
        if self.status not in STATUSES:
            raise ValueError(f"status {self.status!r}: must be one of {STATUSES}")


def joined(parts: list[IntegrationResult]) -> IntegrationResult:
    """One result of consecutive integrations, each started at the state where the one
    before it stopped (a run whose method changes on the way): the outputs in order (each
    part's first output is the last of the part before it, kept once), the counts and the
    seconds summed, the status, message and ``stats`` of the last part; ``method``,
    ``linear_solver`` and ``preconditioner`` list each part's in order, once each
    (``"mol-arkode-erk+mol-cvode-bdf"``)."""
    if not parts:
        raise ValueError("joined: no parts")
    if len(parts) == 1:
        return parts[0]
    t = np.concatenate([parts[0].t] + [p.t[1:] for p in parts[1:]])
    y = np.concatenate([parts[0].y] + [p.y[1:] for p in parts[1:]])
    last = parts[-1]

    def names(attr: str) -> str:
        seen = dict.fromkeys(getattr(p, attr) for p in parts if getattr(p, attr))
        return "+".join(seen)

    def total(attr: str):
        return sum(getattr(p, attr) for p in parts)

    return IntegrationResult(
        t=t, y=y, success=last.success, message=last.message, status=last.status,
        steps=total("steps"), rhs_evals=total("rhs_evals"), jac_evals=total("jac_evals"),
        linear_setups=total("linear_setups"), wall_time_s=total("wall_time_s"),
        compile_time_s=total("compile_time_s"), linear_solver=names("linear_solver"),
        preconditioner=names("preconditioner"),
        preconditioner_solves=total("preconditioner_solves"), stats=dict(last.stats),
        order_caps=tuple(q for p in parts for q in p.order_caps), method=names("method"))


#: ``progress(t, steps)``
Progress = Callable[[float, int], None]
#: ``monitor(t, steps, snapshot) -> stop``
Monitor = Callable[[float, int, Callable[[], IntegrationResult]], bool]


class Outputs:
    """Every output time reached, in one preallocated array (no list + concatenation),
    and the current state."""

    def __init__(self, t_out: np.ndarray, y0: np.ndarray):
        self.Y = np.empty((t_out.size, y0.size))
        self.Y[0] = y0
        self.ts = [float(t_out[0])]
        self.t_now, self.y_now = float(t_out[0]), y0

    def reached(self, t: float) -> None:
        """Record the current state as the output at time ``t`` (the next output time)."""
        self.Y[len(self.ts)] = self.y_now
        self.ts.append(float(t))

    def arrays(self, complete: bool) -> tuple[np.ndarray, np.ndarray]:
        """``(t, y)``: the outputs reached plus, unless ``complete`` or not later, the
        current state.  No copy: the current state goes into the row of the next output
        time (overwritten when the run goes on), so ``y`` is a read-only view."""
        k = len(self.ts)
        if not complete and self.t_now > self.ts[-1]:
            self.Y[k] = self.y_now
            t, y = np.append(np.asarray(self.ts), self.t_now), self.Y[:k + 1]
        else:
            t, y = np.asarray(self.ts), self.Y[:k]
        y = y.view()
        y.flags.writeable = False
        return t, y


def stopped_message(t_now: float, steps: int, t_end: float) -> str:
    """The message of a run the monitor stopped."""
    return f"stopped at t = {t_now:.6g} after {steps} steps, before t_end = {t_end:.6g}"


def max_steps_message(max_steps: int, t_now: float, t_end: float) -> str:
    """The message of a run that reached ``solver.max_steps``."""
    return (f"reached solver.max_steps = {max_steps} at t = {t_now:.6g} before t_end = "
            f"{t_end:.6g}")


def callback_failure_message(t_now: float, exc: Exception) -> str:
    """The message of a run a callback's exception stopped."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return f"stopped at t = {t_now:.6g} by {type(exc).__name__}: {text}"
