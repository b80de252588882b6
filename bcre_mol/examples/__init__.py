"""The bundled example configs (``bcre-mol examples``, ``bcre-mol example NAME``).

Each example is one TOML file in this package, a complete and commented config that runs
as it is:

``avalanche``       the default run: equal in effect to an empty config.
``open-table``      pouring onto an empty table whose edge holds ``S = 0``: a heap grows to
                    the repose slope.
``fig3-diffusion``  the paper's figure 3: ``v = alpha dR/dx + delta`` (eq. IS1) spreads and
                    lowers the bump, more for larger ``|alpha|``, vs a constant velocity.
``fig4-front``      figure 4: ``v = beta R + delta`` steepens the downhill flank into a front.
``fig5-barrier``    figure 5: the slope law (eq. velo) holds the grains against the uphill wall
                    of a crater, more for a smaller ``v_s``, vs a slope-independent velocity.
``silo-segregation``     a mixture of two species poured at a wall into a closed silo: the
                         species of the larger angles settles near the pouring point.
``silo-stratification``  the same silo with angles that favour layers (the model fills it
                         steadily, without layers: see the file).
``table-pile``      a surface: uniform rain on a square table grows the Hadeler-Kuttler
                    pyramid.
``round-table``     a surface: the same rain on a disc-shaped table grows a cone.
``surface-avalanche``  a surface: a rolling layer released on the flank of a channel turns
                    down the steepest slope.

The figure examples (and ``open-table``) are comparisons: the file is the first variant and
:data:`EXAMPLE_VARIANTS` lists the others as dotted-key overrides;
:func:`bcre_mol.examples.comparisons.run_comparison` runs them all.  This module only reads
the files (``bcre-mol examples`` imports no solver).
"""

from __future__ import annotations

import pathlib
from importlib import resources
from typing import Any

from bcre_mol.config.schema import Config, did_you_mean, load_config
from bcre_mol.errors import ConfigError

__all__ = ["DEFAULT", "EXAMPLE_VARIANTS", "describe_example", "example_path", "example_text",
           "list_examples", "load_example"]

DEFAULT = "avalanche"
"""The example run when no config is given (it equals the built-in defaults)."""

EXAMPLE_VARIANTS: dict[str, dict[str, dict[str, Any]]] = {
    # the paper's panels (a) constant velocity, (b), (c) gradient law with two alpha < 0;
    # the file is the larger |alpha|
    "fig3-diffusion": {
        "gradient, alpha = -1": {},
        "gradient, alpha = -0.25": {"parameters.alpha": -0.25},
        "constant v = 1": {"model.velocity": "constant"},
    },
    # beta > 0: the front forms on the downhill flank; beta = 0: the bump only diffuses;
    # beta < 0: the front forms on the uphill flank
    "fig4-front": {
        "beta = 2": {},
        "beta = 0": {"parameters.beta": 0.0},
        "beta = -1": {"parameters.beta": -1.0},
    },
    # panels (b), (c) slope law with two v_s; (a) the same gradient law everywhere
    "fig5-barrier": {
        "slope law, v_s = 0.05": {},
        "slope law, v_s = 0.25": {"parameters.v_s": 0.25},
        "slope-independent": {"model.velocity": "gradient"},
    },
    # the signed exchange law fills the heap up to the wall; the modulus law grows a tent
    "open-table": {
        "boutreux exchange": {},
        "alamino-prado exchange": {"model.exchange": "alamino-prado"},
    },
}
"""For each comparison example: ``{label: {dotted_key: value}}``; the first label is the
example file itself (no overrides)."""


def _folder():
    return resources.files(__name__)


def list_examples() -> list[str]:
    """The names of the bundled examples, sorted."""
    return sorted(entry.name[: -len(".toml")] for entry in _folder().iterdir()
                  if entry.name.endswith(".toml") and entry.is_file())


def _check(name: str) -> str:
    available = list_examples()
    if not isinstance(name, str) or name not in available:
        hint = did_you_mean(name, available)
        raise ConfigError(f"unknown example {name!r}{':' if hint else ''}{hint} (available: "
                          f"{', '.join(available)})")
    return name


def example_path(name: str) -> pathlib.Path:
    """The file of the example ``name`` (the package is installed as files, not zipped)."""
    return pathlib.Path(str(_folder() / f"{_check(name)}.toml"))


def example_text(name: str) -> str:
    """The TOML text of the example ``name``; :class:`ConfigError` if there is none."""
    return (_folder() / f"{_check(name)}.toml").read_text(encoding="utf-8")


def describe_example(name: str) -> str:
    """The one-line description of the example ``name``: the first paragraph of its file's
    leading comment, joined into one line, without the ``name:`` it starts with."""
    lines = []
    for line in example_text(name).splitlines():
        text = line.removeprefix("#").strip()
        if not line.startswith("#") or not text:
            break
        lines.append(text)
    return " ".join(lines).removeprefix(f"{name}:").strip()


def load_example(name: str) -> Config:
    """The example ``name`` as a validated :class:`bcre_mol.Config`."""
    return load_config(example_text(name))
