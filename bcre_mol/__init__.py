"""bcre-mol: the BCRE family of granular surface-flow models by the method of lines.

A rolling layer ``R`` flows over a static pile ``S`` (Bouchaud, Cates, Ravi &
Edwards 1994; Alamino & Prado).  The equations are discretised by finite volumes
(:mod:`bcre_mol.discretisation`) and integrated by SUNDIALS CVODE (BDF) through
scikit-sundae.  Start with :func:`run` (a config to a Dataset, or to a file with
checkpoints and interrupts) or :func:`simulate` (a config to a Dataset); read results
with :func:`open_dataset`.

The model, its discretisation and the output are described in the repository's
``docs/model.md``, every config key in ``docs/config.md``.

The names below are imported when first used (PEP 562), so that ``import bcre_mol``
and the command line's ``--help`` do not load the solver, xarray or the compiled
kernels.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: public name -> the module that defines it
_EXPORTS = {
    "run": "pipeline.runner",
    "simulate": "pipeline.runner",
    "IntegrationError": "pipeline.runner",
    "Interrupted": "pipeline.runner",
    "load_config": "config.schema",
    "Config": "config.schema",
    "ConfigError": "errors",
    "open_dataset": "io.dataset",
}

__all__ = [*_EXPORTS, "__version__"]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and editors
    from bcre_mol.config.schema import Config, load_config
    from bcre_mol.errors import ConfigError
    from bcre_mol.io.dataset import open_dataset
    from bcre_mol.pipeline.runner import IntegrationError, Interrupted, run, simulate


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version
        try:
            value = version("bcre-mol")
        except PackageNotFoundError:  # pragma: no cover - a source tree, not installed
            value = "0.0.0+unknown"
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public API only (``__all__``), not the helpers this module imports."""
    return sorted(__all__)
