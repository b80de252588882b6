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
from __future__ import annotations

import importlib
from typing import Any

#: public name -> the module of this package that defines it; loaded when first used
#: (PEP 562), so that the command line, which registers the studies' sub-commands, does
#: not import Dask, xarray or the solver to print its help
_EXPORTS = {
    "converge": "convergence", "error_norms": "convergence", "restrict": "convergence",
    "Outcome": "engine", "call_member": "engine", "client_for": "engine",
    "cluster": "engine", "run_member": "engine", "run_tasks": "engine",
    "DEFAULT_FUNCTIONALS": "functionals", "FUNCTIONALS": "functionals",
    "Functionals": "functionals",
    "SweepInterrupted": "sweeps", "member": "sweeps", "parse_vary": "sweeps",
    "plan_sweep": "sweeps", "read_sweep": "sweeps", "sweep": "sweeps",
    "write_sweep": "sweeps",
}

__all__ = ["sweep", "converge", "cluster", "client_for", "member", "read_sweep",
           "write_sweep", "plan_sweep", "parse_vary", "SweepInterrupted", "run_member",
           "call_member", "run_tasks", "Outcome", "restrict", "error_norms", "FUNCTIONALS",
           "DEFAULT_FUNCTIONALS", "Functionals"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
