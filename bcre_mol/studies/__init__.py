"""Studies of any config, run on Dask: sweeps, grid and tolerance convergence.

* :func:`sweep` — every combination of some keys' values; an :class:`xarray.DataTree`
  with a summary (one dimension per varied key) and every member's Dataset.
* :func:`converge` — a grid ladder (or a tolerance ladder) of one config with no exact
  solution: errors against the finest member, observed orders, Richardson estimates of
  functionals; an :class:`xarray.Dataset`.
* :func:`cluster` — the ``distributed.Client`` they run on: a ``LocalCluster`` of worker
  processes, or an existing scheduler.  Pass ``client=`` to run several studies on one
  cluster.

The command line (``bcre-mol sweep``, ``bcre-mol converge``) is in
:mod:`bcre_mol.studies.cli`; the modules: :mod:`~bcre_mol.studies.engine` (Dask),
:mod:`~bcre_mol.studies.sweeps`, :mod:`~bcre_mol.studies.convergence`,
:mod:`~bcre_mol.studies.functionals`.
"""
from .convergence import converge, error_norms, restrict
from .engine import Outcome, call_member, client_for, cluster, run_member, run_tasks
from .functionals import DEFAULT_FUNCTIONALS, FUNCTIONALS, Functionals
from .sweeps import (SweepInterrupted, member, parse_vary, plan_sweep, read_sweep, sweep,
                     write_sweep)

__all__ = ["sweep", "converge", "cluster", "client_for", "member", "read_sweep",
           "write_sweep", "plan_sweep", "parse_vary", "SweepInterrupted", "run_member",
           "call_member", "run_tasks", "Outcome", "restrict", "error_norms", "FUNCTIONALS",
           "DEFAULT_FUNCTIONALS", "Functionals"]
