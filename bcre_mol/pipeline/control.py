"""Stopping a run cleanly and saving it while it runs: signals and checkpoints.

The CVODE driver knows no files and no signals; it calls a *monitor* after every step
(:func:`bcre_mol.integrators.cvode.integrate`).  :class:`RunControl` is such a monitor:

- **Signals.**  Inside ``with RunControl(...)``, the first ``SIGINT`` or ``SIGTERM`` only
  records the signal; the monitor then stops the integration after the current step,
  with ``status = "interrupted"``, and the caller writes every output reached plus the
  current state.  A second signal raises :class:`Aborted` at once, wherever the program
  is (even while the result is being written: the atomic writers remove their temporary
  file); further signals are then ignored so that the clean-up finishes.
- **Checkpoints.**  With ``checkpoint`` given, the monitor passes the result so far to it
  every ``every`` seconds of wall time (the first once the run has lasted that long); at
  least ten times as long as the last checkpoint took goes by between two, so saving
  costs at most about a tenth of the run.  A checkpoint that fails is reported through
  ``on_error`` and the run goes on.

This lives in its own module, not in the command line, so that every way of running
(``bcre-mol run``, the Python API, studies) stops and saves in the same way.
"""
from __future__ import annotations

import math
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:  # only named in annotations: no solver import for the command line
    from bcre_mol.integrators.cvode import IntegrationResult

__all__ = ["Aborted", "DEFAULT_CHECKPOINT_EVERY", "ProgressBar", "RunControl", "exit_status",
           "signal_name"]

#: seconds of wall time between two checkpoints of ``bcre-mol run`` (``0``: none)
DEFAULT_CHECKPOINT_EVERY = 60.0
_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_COST_FACTOR = 10.0     # wait at least this many times the last checkpoint's duration


def signal_name(signum: int) -> str:
    """The name of signal ``signum`` (``"SIGINT"``), or ``"signal N"`` for a number that
    names none."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def exit_status(signum: int) -> int:
    """The shell's convention: 128 + the signal number (130 for SIGINT, 143 for SIGTERM)."""
    return 128 + int(signum)


class ProgressBar:
    """A tqdm bar on stderr over simulated time, with the solver's step count: a
    ``progress(t, steps)`` callback for :func:`bcre_mol.integrators.cvode.integrate`.
    ``tqdm.auto``: a widget in a Jupyter kernel (with ``ipywidgets``; without it tqdm warns
    once and draws the text bar), the text bar anywhere else."""

    def __init__(self, t0: float, t_end: float):
        from tqdm.auto import tqdm     # only when a bar is shown
        self.bar = tqdm(total=t_end - t0, unit="t", file=sys.stderr, dynamic_ncols=True,
                        bar_format="{l_bar}{bar}| t={n:.4g}/{total:.4g} "
                                   "[{elapsed}<{remaining}]{postfix}")
        self.last = t0

    def __call__(self, t: float, steps: int) -> None:
        self.bar.update(t - self.last)
        self.last = t
        if steps % 20 == 0:
            self.bar.set_postfix_str(f"steps={steps}", refresh=False)

    def close(self) -> None:
        """Close the bar (its line stays on stderr)."""
        self.bar.close()


class Aborted(BaseException):
    """A second signal: stop at once.  Not an :class:`Exception`, so that it passes
    through every ``except Exception`` (the driver's included) up to the caller."""

    def __init__(self, signum: int):
        super().__init__(f"aborted by a second {signal_name(signum)}")
        self.signum = signum
        self.exit_status = exit_status(signum)
        self.kept = ""          # what the run left behind (set by bcre_mol.pipeline.runner.run)


class RunControl:
    """A monitor for :func:`bcre_mol.integrators.cvode.integrate` that stops on signals and
    checkpoints (module doc).  Use it as a context manager around the integration *and*
    the writing of its result, then read :attr:`signal` (``None``, or the number of the
    signal that interrupted the run).

    ``checkpoint(result)`` saves an :class:`IntegrationResult` (``None``: no checkpoints);
    ``also(t, steps, snapshot)`` is another monitor, asked after every step;
    ``every`` seconds between two (``0``: none); ``on_error(exc)`` is told of a checkpoint
    that failed; ``clock`` is the wall clock (monotonic seconds).
    """

    def __init__(self, checkpoint: Callable[[IntegrationResult], None] | None = None, *,
                 every: float = DEFAULT_CHECKPOINT_EVERY,
                 on_error: Callable[[Exception], None] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 also: Callable[[float, int, Callable[[], IntegrationResult]], bool]
                 | None = None):
        every = float(every)
        if not (math.isfinite(every) and every >= 0.0):
            raise ValueError(f"every = {every!r}: must be a finite number of seconds >= 0")
        self.checkpoint, self.every, self.on_error, self.clock = checkpoint, every, on_error, clock
        self.also = also
        self.signal: int | None = None
        self.checkpoints = 0                  # how many were written
        self.checkpoint_t: float | None = None   # the simulated time of the last one
        self._aborting = False
        self._old: dict = {}
        self._due = math.inf

    # ------------------------------------------------------------------ signals
    def __enter__(self) -> "RunControl":
        if threading.current_thread() is threading.main_thread():
            for signum in _SIGNALS:
                self._old[signum] = signal.signal(signum, self._handle)
        self._due = (self.clock() + self.every
                     if self.checkpoint is not None and self.every > 0 else math.inf)
        return self

    def __exit__(self, *exc) -> None:
        for signum, old in self._old.items():
            signal.signal(signum, old)
        self._old.clear()

    def _handle(self, signum, frame) -> None:
        if self._aborting:
            return                           # the abort is under way: let it clean up
        if self.signal is None:
            self.signal = signum             # the monitor stops the run after this step
            return
        self._aborting = True
        raise Aborted(signum)

    # ------------------------------------------------------------------ monitor
    def monitor(self, t: float, steps: int,
                snapshot: Callable[[], IntegrationResult]) -> bool:
        """Stop (True) once a signal arrived or the caller's monitor (``also``) says so;
        checkpoint when one is due."""
        if self.signal is not None:
            return True
        if self.also is not None and self.also(t, steps, snapshot):
            return True
        if self.clock() >= self._due:
            start = self.clock()
            try:
                self.checkpoint(snapshot())
            except Exception as exc:         # a failed checkpoint does not end the run
                if self.on_error is not None:
                    self.on_error(exc)
            else:
                self.checkpoints += 1
                self.checkpoint_t = t
            took = self.clock() - start
            self._due = self.clock() + max(self.every, _COST_FACTOR * took)
        return self.signal is not None

    __call__ = monitor
