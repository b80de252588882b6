"""The study engine: members run as Dask tasks on worker processes.

A study is a list of independent runs ("members").  They are submitted to a
``dask.distributed`` cluster: a :class:`~distributed.LocalCluster` of worker
*processes* (one thread each) started for the study, or an existing cluster reached by
its scheduler address.  A member is an ordinary run: :func:`run_member` loads the
member's config text and calls :func:`bcre_mol.simulate` in the worker, so a member is
exactly the run ``bcre-mol run`` would make of that config.  Whatever goes wrong in one
member (the integrator stops, an exception, a lost worker) is recorded as its outcome;
the others go on.
"""
from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import xarray as xr

from bcre_mol.errors import ConfigError
from bcre_mol.pipeline.runner import IntegrationError, run

__all__ = ["CONNECT_TIMEOUT", "Outcome", "call_member", "client_for", "cluster", "run_member",
           "run_tasks"]

#: seconds to wait for an existing scheduler before giving up (an unreachable
#: address must fail fast: it is a bad argument, not a long wait)
CONNECT_TIMEOUT = 2.0

#: glibc's trim threshold in the workers.  Dask's default (64 KiB) hands freed memory
#: back to the OS at once, which suits workers holding data for long; a member frees and
#: allocates the same temporaries at every right-hand side call, and the page faults
#: cost it 20-30 % more CPU (default example, 4000 cells, t_end = 1: 0.51-0.55 s per
#: member with 32 MiB or glibc's own dynamic threshold, 0.63-0.98 s with 64 KiB).
#: A value set in the environment wins.
WORKER_MALLOC_TRIM_THRESHOLD = 32 * 1024 * 1024

#: member outcomes: ``ok`` reached t_end; ``failed`` the integrator stopped (the
#: partial result is kept); ``error`` an exception or a lost worker (no result);
#: ``not-run`` the study was interrupted before the member finished
STATUSES = ("ok", "failed", "error", "not-run")


@dataclass
class Outcome:
    """What one member produced (picklable: it travels back from the worker)."""

    status: str
    message: str
    dataset: xr.Dataset | None
    wall_time_s: float          # in the worker: config, build, integration, Dataset
    cpu_time_s: float = float("nan")    # CPU time of the worker process over the same

    @property
    def finished(self) -> bool:
        """A result that does not change when run again (``ok`` or ``failed``)."""
        return self.status in ("ok", "failed")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def call_member(solver: Callable[..., xr.Dataset], *args) -> Outcome:
    """``solver(*args)`` (a function returning an output Dataset) as an :class:`Outcome`.

    Never raises: an :class:`~bcre_mol.IntegrationError` gives ``failed`` with the
    partial Dataset, any other exception ``error`` with its message.  ``solver`` must be
    importable by the workers (a module-level function).
    """
    start, cpu = time.perf_counter(), time.process_time()
    try:
        ds = solver(*args)
        status, message = "ok", str(ds.attrs.get("message", ""))
    except IntegrationError as exc:
        ds, status, message = exc.dataset, "failed", " ".join(str(exc).split())
    except Exception as exc:  # noqa: BLE001 - a member's failure is data, not a crash
        ds, status, message = None, "error", _one_line(exc)
    return Outcome(status, message, ds, time.perf_counter() - start,
                   time.process_time() - cpu)


def run_member(config_toml: str) -> Outcome:
    """One member in a worker: :func:`bcre_mol.run` of the config text, exactly the run
    ``bcre-mol run`` makes of it, without a file (see :func:`call_member`)."""
    return call_member(_simulate_text, config_toml)


def _simulate_text(config_toml: str) -> xr.Dataset:
    return run(config_toml, notify=None)


def _check_workers(workers: int | None) -> int:
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers {workers!r}: must be an integer >= 1")
    return workers


@contextlib.contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None, *,
            timeout: float = CONNECT_TIMEOUT) -> Iterator[Any]:
    """A ``distributed.Client`` for a study, closed (with its cluster) on exit.

    ``scheduler``: the address of a running scheduler (``tcp://host:port``); an address
    that does not answer within ``timeout`` seconds raises :class:`ConfigError` and
    nothing is started.  Otherwise a ``LocalCluster`` of ``workers`` worker processes
    (default: the number of cores), one thread each, their HTTP server on a free port.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise ConfigError(f"--scheduler {scheduler!r}: expected an address such as "
                              f"tcp://host:8786")
        try:
            client = Client(scheduler, timeout=timeout, set_as_default=False)
        except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, protocol errors
            raise ConfigError(f"--scheduler {scheduler}: cannot connect within "
                              f"{timeout:g} s ({_one_line(exc)})") from None
        try:
            yield client
        finally:
            client.close()
        return
    import dask

    n = _check_workers(workers)
    # CRITICAL: the workers' own logs (e.g. a heartbeat cut off while the cluster
    # closes) are noise here; what happens to a member comes back through its future
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_":
                          WORKER_MALLOC_TRIM_THRESHOLD}):
        local = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                             dashboard_address=":0", silence_logs=logging.CRITICAL)
    try:
        client = Client(local, set_as_default=False)
        try:
            yield client
        finally:
            client.close()
    finally:
        local.close()


@contextlib.contextmanager
def client_for(client=None, workers: int | None = None,
               scheduler: str | None = None) -> Iterator[Any]:
    """``client`` itself if given (left open), else a new :func:`cluster`."""
    if client is not None:
        yield client
    else:
        with cluster(workers, scheduler) as new:
            yield new


def _progress_bar(total: int, desc: str, enabled: bool | None):
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled or total == 0:
        return None
    from tqdm.auto import tqdm     # a widget in a Jupyter kernel, the text bar elsewhere
    return tqdm(total=total, desc=desc, unit="member", file=sys.stderr, dynamic_ncols=True)


def run_tasks(client, tasks: Sequence[tuple[Callable, tuple]], *,
              progress: bool | None = None, desc: str = "members",
              ) -> Iterator[tuple[int, Any]]:
    """Submit ``function(*args)`` for each task; yield ``(index, result)`` as they finish.

    A task whose future fails (its worker died three times, it was cancelled, its
    result could not be sent back) yields an ``Outcome("error", ...)`` instead.  On
    ``KeyboardInterrupt`` the remaining tasks are cancelled and the interrupt goes on.
    ``progress``: a tqdm bar over the tasks on stderr (``None``: when it is a terminal); in
    a Jupyter kernel a widget (``tqdm.auto``).
    """
    from distributed import as_completed

    tag = uuid.uuid4().hex[:8]
    futures = [client.submit(fn, *args, key=f"{getattr(fn, '__name__', 'task')}-{tag}-{i}",
                             pure=False)
               for i, (fn, args) in enumerate(tasks)]
    index = {f.key: i for i, f in enumerate(futures)}
    bar = _progress_bar(len(futures), desc, progress)
    bad = 0
    try:
        for future in as_completed(futures, loop=client.loop):
            i = index[future.key]
            try:
                result = future.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, CancelledError, ...
                result = Outcome("error", f"lost in the cluster: {_one_line(exc)}", None, 0.0)
            future.release()
            if bar is not None:
                if getattr(result, "status", "ok") != "ok":
                    bad += 1
                    bar.set_postfix_str(f"not ok: {bad}", refresh=False)
                bar.update(1)
            yield i, result
    except (KeyboardInterrupt, GeneratorExit):
        client.cancel([f for f in futures if not f.done()])
        raise
    finally:
        if bar is not None:
            bar.close()
