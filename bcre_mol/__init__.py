"""bcre-mol: the BCRE family of granular surface-flow models by the method of lines.

A rolling layer ``R`` flows over a static pile ``S`` (Bouchaud, Cates, Ravi &
Edwards 1994; Alamino & Prado).  The equations are discretised by finite volumes
(:mod:`discretisation`) and integrated by SUNDIALS CVODE (BDF) through
scikit-sundae.  Start with :func:`simulate`; read results with :func:`open_dataset`.

The model, its discretisation and the output are described in the repository's
``docs/model.md``, every config key in ``docs/config.md``.
"""
from .config import Config, load_config
from .errors import ConfigError
from .output import open_dataset
from .simulation import IntegrationError, simulate

try:  # pragma: no cover - metadata is there once installed
    from importlib.metadata import version as _version
    __version__ = _version("bcre-mol")
except Exception:  # pragma: no cover
    __version__ = "0.0.0+unknown"

__all__ = ["simulate", "load_config", "Config", "ConfigError", "IntegrationError",
           "open_dataset", "__version__"]
