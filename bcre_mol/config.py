"""The run configuration: schema with defaults, strict validation, TOML in and out.

A config is a TOML file (read with :mod:`tomllib`) whose sections and keys are those of
the schema below, listed with their types, defaults and allowed values in
``docs/config.md`` (generated from the schema by :func:`reference_markdown`); every key has
a default, so an empty file is a valid run. Validation is
strict: unknown sections or keys, wrong types, out-of-range or non-finite numbers and
bad expressions raise :class:`ConfigError` with one line naming the dotted key and what
is allowed. The result, :class:`Config`, holds the fully resolved config (every default
filled in, ``repose_angle_deg`` turned into ``tan_theta_r``, a relative restart path
made absolute) and writes it back as TOML that loads to an equal config.
"""

from __future__ import annotations

import ast
import copy
import math
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from bcre_mol import examples
from bcre_mol.errors import ConfigError
from bcre_mol.expressions import compile_expression

__all__ = ["Config", "ConfigError", "DEFAULTS", "load_config", "parse_set_option",
           "reference_markdown"]


@dataclass(frozen=True)
class _Field:
    """One config key: its kind, default (``None``: optional, no default), limits and a
    one-line meaning (``doc``, shown in ``docs/config.md``)."""

    kind: str  # "float" | "int" | "choice" | "outputs"
    default: Any = None
    choices: tuple[str, ...] = ()
    lower: float | None = None
    lower_open: bool = False  # lower bound excluded
    upper: float | None = None
    upper_open: bool = False  # upper bound excluded
    why: str = ""  # appended to the range message
    doc: str = ""  # what the key means, one line


def _float(default, **limits) -> _Field:
    return _Field("float", default, **limits)


def _choice(default: str, *choices: str, doc: str = "") -> _Field:
    return _Field("choice", default, choices=choices, doc=doc)


_NONNEGATIVE = {"lower": 0.0}
_POSITIVE = {"lower": 0.0, "lower_open": True}

_SCHEMA: dict[str, dict[str, _Field]] = {
    "grid": {
        "x_min": _float(0.0, doc="left end of the domain (the top of the pile)"),
        "x_max": _float(10.0, doc="right end of the domain; the pile slopes down towards +x"),
        "cells": _Field("cells", 400, lower=3, doc="number of finite-volume cells; a "
                        "list [nx, ny] makes the run a surface (x, y)"),
        # surfaces (2-D): present with a list of cells
        "y_min": _float(None, doc="surface: lower end of y (default 0 with a list of "
                                  "cells)"),
        "y_max": _float(None, doc="surface: upper end of y (default 1 with a list of "
                                  "cells)"),
        "table": _Field("table", None, doc="surface: the table's shape, a boolean "
                                           "expression of x and y; the cells where it "
                                           "holds are on the table"),
    },
    "model": {
        "rolling": _choice("conservative", "conservative", "bcre",
                           doc="rolling equation: mass-conserving (eq. MC) or the original "
                               "BCRE one (eq. B1)"),
        "exchange": _choice("alamino-prado", "bcre", "boutreux", "alamino-prado",
                            "thermodynamic",
                            doc="exchange law dS/dt (eqs. EE, MV2, FV, EE2)"),
        "velocity": _choice("constant", "constant", "gradient", "slope", "equivalent",
                            "descent",
                            doc="velocity law of the rolling phase (constant, eq. IS1, "
                                "eq. velo, the equivalent velocity of section 5, descent "
                                "v = -mu grad h)"),
    },
    "parameters": {
        "gamma": _float(1.0, **_NONNEGATIVE, doc="exchange rate gamma"),
        "kappa": _float(0.0, **_NONNEGATIVE, doc="curvature coefficient kappa of the "
                                                  "exchange"),
        "xi": _float(0.1, **_POSITIVE, doc="shielding thickness xi' of c(R) = R xi' / "
                                            "(R + xi') (boutreux, alamino-prado, "
                                            "equivalent)"),
        "rho_s": _float(1.0, **_POSITIVE, doc="static density: h = S / rho_s (eq. Sfim)"),
        "rho_r": _float(1.0, **_POSITIVE, doc="rolling density: r = R / rho_r (eq. Rfim)"),
        "tan_theta_r": _float(0.5, **_NONNEGATIVE, doc="tangent of the angle of repose"),
        "repose_angle_deg": _float(None, lower=0.0, upper=90.0, upper_open=True,
                                   doc="angle of repose in degrees, instead of "
                                       "tan_theta_r (give one of the two)"),
        "diffusion": _float(0.0, **_NONNEGATIVE, doc="diffusion D of the rolling phase "
                                                      "(model.rolling = 'bcre' only)"),
        "v": _float(1.0, doc="velocity of the constant law (positive: downhill)"),
        "alpha": _float(0.0, upper=0.0, why=(
            " (with v = alpha dR/dx the rolling equation gets -alpha R d2R/dx2: "
            "backward diffusion, ill-posed, for alpha > 0)"),
            doc="gradient and slope laws: v = alpha dR/dx + beta R + delta; alpha > 0 "
                "would be backward diffusion"),
        "beta": _float(0.0, doc="gradient and slope laws: coefficient of R in v"),
        "delta": _float(1.0, doc="gradient and slope laws: constant part of v"),
        "v_s": _float(0.1, doc="slope law: velocity where dh/dx > 0 (up a barrier)"),
        "slope_switch_width": _float(0.0, **_NONNEGATIVE,
                                     doc="slope law: width in dh/dx of a smoothed switch "
                                         "between the two branches (0: the sharp switch)"),
        "beta_e": _float(1.0, **_NONNEGATIVE, doc="thermodynamic exchange coefficient: "
                                                   "dS/dt = -beta_e v R (> 0 with the "
                                                   "equivalent velocity)"),
        "mu": _float(1.0, **_NONNEGATIVE, doc="descent law: v = -mu grad h"),
        "v_y": _float(0.0, doc="constant law on a surface: the y component of the velocity "
                               "(v, v_y)"),
    },
    "boundary": {
        "left": _choice("wall", "wall", "inflow", "periodic", "outflow",
                        doc="rolling phase at x_min: no flux, a prescribed inflow, or "
                            "periodic (outflow: surfaces only)"),
        "right": _choice("outflow", "outflow", "wall", "periodic", "inflow",
                         doc="rolling phase at x_max: grains leave freely, no flux, or "
                             "periodic (inflow: surfaces only)"),
        "bottom": _Field("choice", None, choices=("outflow", "wall", "inflow", "periodic"),
                         doc="surface: rolling phase at y_min (default wall)"),
        "top": _Field("choice", None, choices=("outflow", "wall", "inflow", "periodic"),
                      doc="surface: rolling phase at y_max (default wall)"),
        "inflow_flux": _float(0.0, **_NONNEGATIVE,
                              doc="mass flux entering at x_min (boundary.left = 'inflow')"),
        "static_left": _choice("free", "free", "fixed",
                               doc="static phase at x_min: zero curvature, or the face "
                                   "value held at static_left_value"),
        "static_right": _choice("free", "free", "fixed",
                                doc="static phase at x_max: zero curvature, or the face "
                                    "value held at static_right_value"),
        "static_left_value": _float(0.0, doc="S at the left face when static_left = "
                                             "'fixed'"),
        "static_right_value": _float(0.0, doc="S at the right face when static_right = "
                                              "'fixed' (0: the edge of a table)"),
        "static_bottom": _Field("choice", None, choices=("free", "fixed"),
                                doc="surface: static phase at y_min (default free)"),
        "static_top": _Field("choice", None, choices=("free", "fixed"),
                             doc="surface: static phase at y_max (default free)"),
        "static_bottom_value": _float(None, doc="surface: S at y_min when static_bottom = "
                                                "'fixed' (default 0)"),
        "static_top_value": _float(None, doc="surface: S at y_max when static_top = "
                                             "'fixed' (default 0)"),
    },
    "time": {
        "t_end": _float(5.0, **_POSITIVE, doc="end time (absolute: with initial.from the "
                                              "run starts at the file's last time)"),
        "outputs": _Field("outputs", 51, doc="number of evenly spaced output times from "
                                             "the start to t_end, or a list of times"),
    },
    "numerics": {
        "advection": _choice("muscl", "upwind1", "muscl", "central",
                             doc="face states of the rolling flux: first-order upwind, "
                                 "limited linear reconstruction (second order) or the face "
                                 "mean (central, second order, no upwinding)"),
        "limiter": _choice("vanalbada", "minmod", "vanleer", "mc", "superbee", "vanalbada",
                           doc="slope limiter of muscl: smooth (vanalbada: differentiable "
                               "everywhere, positivity-capped) or TVD (minmod, vanleer, mc, "
                               "superbee: kinks at extrema)"),
        "slope": _choice("upwind", "upwind", "central",
                         doc="dS/dx inside the exchange: upwind (Godunov form of |dS/dx|) "
                             "or central"),
    },
    "solver": {
        "rtol": _float(1e-6, lower=0.0, lower_open=True, upper=1.0, upper_open=True,
                       doc="relative tolerance of CVODE"),
        "atol": _float(1e-9, **_POSITIVE, doc="absolute tolerance of CVODE"),
        "linear_solver": _choice("auto", "auto", "band", "sparse", "gmres",
                                 doc="linear solver of the Newton iteration (auto: band, "
                                     "or gmres for periodic grids)"),
        "jacobian": _choice("analytic", "analytic", "fd",
                            doc="analytic: the exact Jacobian for sparse and as gmres' "
                                "preconditioner; fd: difference quotients (gmres without "
                                "preconditioner); band always uses difference quotients"),
        "max_steps": _Field("int", 1_000_000, lower=1, doc="most CVODE steps before the "
                                                           "run is stopped as failed"),
        "method": _choice("bdf", "bdf", "adams",
                          doc="CVODE's linear multistep method: BDF (stiff) or Adams"),
        "max_order": _Field("int", None, lower=1,
                            doc="highest order of the method (BDF 1..5, Adams 1..12); "
                                "chosen automatically when absent"),
    },
}
_TITLE_DEFAULT = "avalanche on a heap"
# [initial]: expressions of x, one of each pair, or a restart file
_INITIAL_PAIRS = (("S", "h"), ("R", "r"))
_INITIAL_DEFAULTS = {"S": "0.55 * (10 - x)", "R": "0.3 * exp(-((x - 2) / 0.3)**2)"}
_INITIAL_KEYS = ("S", "h", "R", "r", "from")
# [source]: optional expressions of x and t
_SOURCE_KEYS = ("R", "S")

# the order of the top level, as written by to_toml
_SECTIONS = ("title", "grid", "model", "parameters", "boundary", "initial", "source",
             "time", "numerics", "solver")

# the keys outside _SCHEMA, for the reference: dotted key -> (type, allowed, meaning)
_OTHER_KEYS: dict[str, tuple[str, str, str]] = {
    "title": ("string", "non-empty", "name of the run, stored in the output"),
    "initial.S": ("string", "expression of x", "initial static phase, mass per length "
                  "(or give initial.h)"),
    "initial.h": ("string", "expression of x", "initial static height, S = rho_s h"),
    "initial.R": ("string", "expression of x, >= 0", "initial rolling phase, mass per "
                  "length (or give initial.r)"),
    "initial.r": ("string", "expression of x, >= 0", "initial rolling height, "
                  "R = rho_r r"),
    "initial.from": ("string", "a bcre-mol output file on the same grid",
                     "restart: R, S and the start time from the file's last time, instead "
                     "of the expressions; relative to the config file's folder"),
    "source.R": ("string", "expression of x and t", "mass source of the rolling phase "
                 "(per length and time)"),
    "source.S": ("string", "expression of x and t", "mass source of the static phase "
                 "(per length and time)"),
}


def _defaults() -> dict:
    data: dict[str, Any] = {"title": _TITLE_DEFAULT}
    for section in _SECTIONS[1:]:
        if section == "initial":
            data[section] = dict(_INITIAL_DEFAULTS)
        elif section == "source":
            data[section] = {}
        else:
            data[section] = {key: field.default for key, field in _SCHEMA[section].items()
                             if field.default is not None}
    return data


DEFAULTS: dict = _defaults()
"""The default config, fully resolved (a copy: changing it changes nothing)."""


# --------------------------------------------------------------------------------------
# the reference of every key (docs/config.md)
# --------------------------------------------------------------------------------------
_KIND_NAMES = {"float": "number", "int": "integer", "choice": "string",
               "outputs": "integer or list", "cells": "integer or list",
               "table": "string"}


def _allowed_text(field: _Field) -> str:
    """What values a field admits, for the reference."""
    if field.kind == "choice":
        return ", ".join(f"`{choice}`" for choice in field.choices)
    if field.kind == "outputs":
        return "integer >= 2, or strictly increasing times <= t_end"
    if field.kind == "cells":
        return "integer >= 3, or [nx, ny] with each >= 3 (a surface)"
    if field.kind == "table":
        return "boolean expression of x and y"
    if field.lower is None and field.upper is None:
        return f"any finite {_KIND_NAMES.get(field.kind, field.kind)}"
    if field.lower is not None and field.upper is not None:
        return (f"{'(' if field.lower_open else '['}{field.lower:g}, "
                f"{field.upper:g}{')' if field.upper_open else ']'}")
    return _range_text(field)


def _default_text(field: _Field) -> str:
    if field.default is None:
        return "none (optional)"
    return f"`{_toml_value(field.default)}`"


def _cell(text: str) -> str:
    """Text for one markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")


def reference_markdown(schema: Mapping[str, Mapping[str, _Field]] | None = None) -> str:
    """The config reference, ``docs/config.md``: every key of every section with its type,
    default, allowed values and meaning, from the schema of this module (``schema``, for
    tests: the same layout as ``_SCHEMA``) and the special keys of ``[initial]``,
    ``[source]`` and ``title``. Regenerate the file with
    ``python -m bcre_mol.configdoc -o docs/config.md``."""
    from bcre_mol.expressions import ALLOWED_CONSTANTS, ALLOWED_FUNCTIONS

    schema = _SCHEMA if schema is None else schema
    header = "| key | type | default | allowed | meaning |\n|---|---|---|---|---|"

    def row(key, kind, default, allowed, meaning):
        return "| " + " | ".join(_cell(c) for c in (f"`{key}`", kind, default, allowed,
                                                     meaning)) + " |"

    def other(prefix: str, defaults: Mapping[str, str]):
        rows = []
        for dotted, (kind, allowed, meaning) in _OTHER_KEYS.items():
            if dotted == prefix or dotted.startswith(prefix + "."):
                name = dotted.split(".")[-1]
                default = (f"`{_toml_value(defaults[name])}`" if name in defaults
                           else "none (optional)")
                rows.append(row(dotted, kind, default, allowed, meaning))
        return rows

    lines = [
        "# Config reference",
        "",
        "<!-- generated from the schema in bcre_mol/config.py by",
        "     `python -m bcre_mol.configdoc -o docs/config.md`: edit the schema, not this file -->",
        "",
        "A run is described by a TOML file. Every key has a default, so an empty file is a "
        "valid run (the `avalanche` example); unknown sections and keys are errors. A bad "
        "value is refused with one line naming the dotted key and what is allowed. On the "
        "command line `--set section.key=VALUE` overrides one key (the value read as TOML). "
        "The equations behind the keys are in [the model](model.md).",
        "",
        "Expressions (`[initial]`, `[source]`) are text parsed against a whitelist, never "
        "evaluated as code: numbers, the variables `x` (and `t` in sources), the constants "
        f"{', '.join(f'`{c}`' for c in ALLOWED_CONSTANTS)}, arithmetic `+ - * / ** %`, "
        "comparisons `< <= > >= == !=` (for `where`) and the functions "
        f"{', '.join(f'`{f}`' for f in ALLOWED_FUNCTIONS)}.",
        "",
        "## title",
        "",
        header,
        *other("title", {"title": _TITLE_DEFAULT}),
    ]
    for section in _SECTIONS[1:]:
        lines += ["", f"## [{section}]", ""]
        if section == "initial":
            lines += ["One of `S` / `h` and one of `R` / `r`, or `from` alone.", ""]
            lines += [header, *other("initial", _INITIAL_DEFAULTS)]
            continue
        if section == "source":
            lines += ["Optional; absent keys mean no source.", ""]
            lines += [header, *other("source", {})]
            continue
        lines.append(header)
        for key, field in schema.get(section, {}).items():
            lines.append(row(f"{section}.{key}", _KIND_NAMES.get(field.kind, field.kind),
                             _default_text(field), _allowed_text(field), field.doc))
    for section in schema:
        if section not in _SECTIONS:
            raise ValueError(f"reference_markdown: section [{section}] is not in _SECTIONS")
    lines += ["", "## Rules between keys", ""]
    lines += [f"- {rule}" for rule in _RULES]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
def _show(value: Any) -> str:
    """A value as it would be written in TOML, for messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_float(name: str, value: Any, field: _Field) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} = {_show(value)}: must be a number, "
                          f"not {_kind_of(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name} = {_show(value)}: must be a finite number")
    low_ok = (field.lower is None or value > field.lower
              or (value == field.lower and not field.lower_open))
    high_ok = (field.upper is None or value < field.upper
               or (value == field.upper and not field.upper_open))
    if not (low_ok and high_ok):
        raise ConfigError(f"{name} = {_show(value)}: must be {_range_text(field)}"
                          f"{field.why}")
    return value


def _range_text(field: _Field) -> str:
    if field.lower is not None and field.upper is not None:
        left = "(" if field.lower_open else "["
        right = ")" if field.upper_open else "]"
        return f"in {left}{field.lower:g}, {field.upper:g}{right}"
    if field.lower is not None:
        return f"{'>' if field.lower_open else '>='} {field.lower:g}"
    return f"{'<' if field.upper_open else '<='} {field.upper:g}"


def _check_int(name: str, value: Any, field: _Field) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} = {_show(value)}: must be an integer, "
                          f"not {_kind_of(value)}")
    if field.lower is not None and value < field.lower:
        raise ConfigError(f"{name} = {value}: must be an integer >= {field.lower:g}")
    return value


def _check_choice(name: str, value: Any, field: _Field) -> str:
    if not isinstance(value, str) or value not in field.choices:
        raise ConfigError(f"{name} = {_show(value)}: must be one of "
                          f"{', '.join(field.choices)}")
    return value


def _check_outputs(name: str, value: Any, field: _Field) -> int | list[float]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 2:
            raise ConfigError(f"{name} = {value}: must be an integer >= 2 (the number of "
                              f"output times) or a list of times")
        return value
    if not isinstance(value, list):
        raise ConfigError(f"{name} = {_show(value)}: must be an integer >= 2 (the number "
                          f"of output times) or a list of times, not {_kind_of(value)}")
    if not value:
        raise ConfigError(f"{name} = []: the list of output times must not be empty")
    times = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise ConfigError(f"{name}: output time {_show(item)} must be a number, "
                              f"not {_kind_of(item)}")
        if not math.isfinite(item):
            raise ConfigError(f"{name}: output time {_show(item)} must be finite")
        times.append(float(item))
    for before, after in zip(times, times[1:]):
        if not after > before:
            raise ConfigError(f"{name}: the output times must be strictly increasing "
                              f"({after!r} follows {before!r})")
    return times


def _check_cells(name: str, value: Any, field: _Field) -> int | list[int]:
    """An integer (a line) or a list ``[nx, ny]`` of two integers (a surface), each >= 3."""
    if isinstance(value, list):
        if len(value) != 2 or any(isinstance(v, bool) or not isinstance(v, int)
                                  for v in value):
            raise ConfigError(f"{name} = {_show(value)}: a surface needs a list of two "
                              f"integers [nx, ny]")
        if min(value) < field.lower:
            raise ConfigError(f"{name} = {_show(value)}: each number of cells must be an "
                              f"integer >= {field.lower:g}")
        return list(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} = {_show(value)}: must be an integer or a list [nx, ny] "
                          f"of integers, not {_kind_of(value)}")
    return _check_int(name, value, field)


def _is_boolean(node: ast.AST) -> bool:
    """Whether an expression's top node gives booleans: a comparison, or ``where`` of a
    condition and two booleans."""
    if isinstance(node, ast.Compare):
        return True
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == "where" and len(node.args) == 3
            and all(_is_boolean(arg) for arg in node.args[1:]))


def _check_table(name: str, value: Any, field: _Field) -> str:
    """A boolean expression of ``x`` and ``y``."""
    expression = compile_expression(value, key=name, variables=("x", "y"))
    if not _is_boolean(ast.parse(expression.text.strip(), mode="eval").body):
        raise ConfigError(f"{name} = {_show(value)}: must be a boolean expression of x and "
                          f"y (a comparison such as (x - 0.5)**2 + (y - 0.5)**2 < 0.25)")
    return expression.text


_CHECKERS = {"float": _check_float, "int": _check_int, "choice": _check_choice,
             "outputs": _check_outputs, "cells": _check_cells, "table": _check_table}


def _kind_of(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, Mapping):
        return "a table"
    return type(value).__name__


def _section_table(raw: Mapping, section: str) -> Mapping:
    table = raw.get(section, {})
    if not isinstance(table, Mapping):
        raise ConfigError(f"{section} = {_show(table)}: must be a table ([{section}]), "
                          f"not {_kind_of(table)}")
    return table


def _check_known(section: str, table: Mapping, allowed: tuple[str, ...]) -> None:
    for key in table:
        if key not in allowed:
            raise ConfigError(f"unknown key '{section}.{key}' (allowed in [{section}]: "
                              f"{', '.join(allowed)})")


def _validate(raw: Mapping, base_dir: str | os.PathLike | None = None) -> dict:
    """Check ``raw`` (a parsed TOML document) and return the resolved config dict.

    ``base_dir`` is where a relative ``initial.from`` path is taken from (the config
    file's folder); ``None`` means the current directory.
    """
    if not isinstance(raw, Mapping):
        raise ConfigError(f"config: must be a table of sections, not {_kind_of(raw)}")
    for section in raw:
        if section not in _SECTIONS:
            raise ConfigError(f"unknown section '{section}' (allowed: "
                              f"{', '.join(_SECTIONS)})")
    data: dict[str, Any] = {"title": _validate_title(raw.get("title", _TITLE_DEFAULT))}
    surface = False
    for section in _SECTIONS[1:]:
        table = _section_table(raw, section)
        if section == "initial":
            data[section] = _validate_initial(table, base_dir, surface)
        elif section == "source":
            data[section] = _validate_source(table, surface)
        else:
            data[section] = _validate_section(section, table)
        if section == "grid":
            surface = isinstance(data["grid"]["cells"], list)
    _check_consistency(data, raw)
    if surface:
        _resolve_surface(data)
    return data


def _validate_title(title: Any) -> str:
    if not isinstance(title, str) or not title.strip():
        raise ConfigError(f"title = {_show(title)}: must be a non-empty string")
    if "\0" in title:   # a netCDF attribute would end there
        raise ConfigError(f"title = {_show(title)}: must not contain NUL characters")
    return title


def _validate_section(section: str, table: Mapping) -> dict:
    schema = _SCHEMA[section]
    _check_known(section, table, tuple(schema))
    resolved = {}
    for key, field in schema.items():
        name = f"{section}.{key}"
        if key in table:
            resolved[key] = _CHECKERS[field.kind](name, table[key], field)
        elif field.default is not None:
            resolved[key] = field.default
    if section == "parameters":
        _resolve_repose_angle(resolved)
    return resolved


def _resolve_repose_angle(parameters: dict) -> None:
    """Keep only ``tan_theta_r``: ``repose_angle_deg`` (degrees) is converted."""
    if "repose_angle_deg" not in parameters:
        return
    # the default tan_theta_r was filled in only if the user did not give it
    angle = parameters.pop("repose_angle_deg")
    parameters["tan_theta_r"] = math.tan(math.radians(angle))


def _validate_expression(name: str, value: Any, variables: tuple[str, ...]) -> str:
    expression = compile_expression(value, key=name, variables=variables)
    return expression.text


def _validate_initial(table: Mapping, base_dir, surface: bool = False) -> dict:
    _check_known("initial", table, _INITIAL_KEYS)
    if "from" in table:
        for key in ("S", "h", "R", "r"):
            if key in table:
                raise ConfigError(f"initial.from cannot be combined with initial.{key}: "
                                  f"a restart takes R and S from the file")
        path = table["from"]
        if not isinstance(path, (str, os.PathLike)) or not os.fspath(path).strip():
            raise ConfigError(f"initial.from = {_show(path)}: must be a file path "
                              f"(a non-empty string)")
        path = os.fspath(path)
        base = os.fspath(base_dir) if base_dir is not None else os.getcwd()
        return {"from": os.path.normpath(os.path.join(base, os.path.expanduser(path)))}
    resolved = {}
    for pair in _INITIAL_PAIRS:
        given = [key for key in pair if key in table]
        if len(given) > 1:
            raise ConfigError(f"initial.{pair[0]} and initial.{pair[1]}: give at most one "
                              f"of the two (mass per length {pair[0]} or height {pair[1]})")
        key = given[0] if given else pair[0]
        value = table[key] if given else _INITIAL_DEFAULTS[key]
        resolved[key] = _validate_expression(f"initial.{key}", value,
                                             ("x", "y") if surface else ("x",))
    return resolved


def _validate_source(table: Mapping, surface: bool = False) -> dict:
    _check_known("source", table, _SOURCE_KEYS)
    names = ("x", "y", "t") if surface else ("x", "t")
    return {key: _validate_expression(f"source.{key}", table[key], names)
            for key in _SOURCE_KEYS if key in table}


#: the rules of :func:`_check_consistency`, for the reference
_RULES = (
    "`parameters.tan_theta_r` and `parameters.repose_angle_deg`: one of the two, not both.",
    "`grid.x_max` > `grid.x_min`.",
    "`parameters.diffusion` != 0 only with `model.rolling = \"bcre\"`.",
    "`parameters.beta_e` > 0 with `model.velocity = \"equivalent\"`.",
    "`boundary.left = \"periodic\"` if and only if `boundary.right = \"periodic\"` "
    "(then both phases are periodic and `static_*` are not used).",
    "`boundary.inflow_flux` != 0 only with `boundary.left = \"inflow\"`.",
    "`time.outputs` as a list: its last time <= `time.t_end`; the start time and `t_end` "
    "are added when missing.",
    "`time.t_end` after the start time (0, or the last time of `initial.from`).",
    "Surfaces (`grid.cells = [nx, ny]`): `grid.y_max` > `grid.y_min` (defaults 0 and 1); "
    "each edge `left`, `right`, `bottom`, `top` is `outflow`, `wall`, `inflow` or "
    "`periodic` (periodic in pairs); `model.velocity` is `constant` or `descent`; "
    "`[initial]` and `[source]` are expressions of `x`, `y` (and `t`). The surface keys "
    "are refused on a line.",
)


def _check_consistency(data: dict, raw: Mapping) -> None:
    """The rules that tie keys together."""
    grid, model, parameters = data["grid"], data["model"], data["parameters"]
    boundary, time = data["boundary"], data["time"]
    given = _section_table(raw, "parameters")
    if "tan_theta_r" in given and "repose_angle_deg" in given:
        raise ConfigError("parameters.tan_theta_r and parameters.repose_angle_deg: give "
                          "one of the two, not both")
    if isinstance(grid["cells"], list):
        _check_surface(data)
    else:
        _check_line(data)
    if not grid["x_max"] > grid["x_min"]:
        raise ConfigError(f"grid.x_max = {grid['x_max']!r}: must be greater than "
                          f"grid.x_min = {grid['x_min']!r}")
    _check_cell_width(grid)
    if model["rolling"] != "bcre" and parameters["diffusion"] != 0.0:
        raise ConfigError(f"parameters.diffusion = {parameters['diffusion']!r}: only used "
                          f"by model.rolling = 'bcre' (model.rolling is "
                          f"'{model['rolling']}'); set it to 0 or use rolling = 'bcre'")
    if model["velocity"] == "equivalent" and parameters["beta_e"] == 0.0:
        raise ConfigError("parameters.beta_e = 0.0: must be > 0 with model.velocity = "
                          "'equivalent' (v = -(xi / beta_e) / (R + xi) [...])")
    if isinstance(grid["cells"], list):
        pass                              # edges of a surface: _check_surface
    elif (boundary["left"] == "periodic") != (boundary["right"] == "periodic"):
        raise ConfigError(f"boundary.left = '{boundary['left']}', boundary.right = "
                          f"'{boundary['right']}': periodic on one side needs periodic "
                          f"on the other (set both to 'periodic' or neither)")
    if isinstance(grid["cells"], list):
        pass
    elif boundary["inflow_flux"] != 0.0 and boundary["left"] != "inflow":
        raise ConfigError(f"boundary.inflow_flux = {boundary['inflow_flux']!r}: only used "
                          f"with boundary.left = 'inflow' (boundary.left is "
                          f"'{boundary['left']}')")
    solver = data["solver"]
    top = 5 if solver["method"] == "bdf" else 12
    if "max_order" in solver and solver["max_order"] > top:
        raise ConfigError(f"solver.max_order = {solver['max_order']}: must be an integer in "
                          f"[1, {top}] for solver.method = '{solver['method']}'")
    outputs = time["outputs"]
    if isinstance(outputs, list) and outputs[-1] > time["t_end"]:
        raise ConfigError(f"time.outputs: output time {outputs[-1]!r} is after "
                          f"time.t_end = {time['t_end']!r}")


#: the keys of a surface, refused on a line
_SURFACE_KEYS = (("grid", ("y_min", "y_max", "table")),
                 ("boundary", ("bottom", "top", "static_bottom", "static_top",
                               "static_bottom_value", "static_top_value")))
#: velocity laws refused on a surface, and why (kept in step with bcre_mol.surface)
_SURFACE_VELOCITY = ("gradient", "slope", "equivalent")


def _check_line(data: dict) -> None:
    """A line (``grid.cells`` an integer): no surface keys, the 1-D edge kinds."""
    for section, keys in _SURFACE_KEYS:
        for key in keys:
            if key in data[section]:
                raise ConfigError(f"{section}.{key}: only on a surface (grid.cells = "
                                  f"[nx, ny]); grid.cells is {data['grid']['cells']}")
    boundary = data["boundary"]
    if boundary["left"] == "outflow":
        raise ConfigError("boundary.left = 'outflow': on a line the left end is wall, "
                          "inflow or periodic (outflow at x_min: surfaces only)")
    if boundary["right"] == "inflow":
        raise ConfigError("boundary.right = 'inflow': on a line the right end is outflow, "
                          "wall or periodic (inflow at x_max: surfaces only)")


def _check_surface(data: dict) -> None:
    """A surface (``grid.cells = [nx, ny]``): its own rules."""
    grid, boundary = data["grid"], data["boundary"]
    y_min, y_max = grid.get("y_min", 0.0), grid.get("y_max", 1.0)
    if not y_max > y_min:
        raise ConfigError(f"grid.y_max = {y_max!r}: must be greater than grid.y_min = "
                          f"{y_min!r}")
    _check_cell_width({"x_min": y_min, "x_max": y_max, "cells": grid["cells"][1]},
                      names=("grid.y_min", "grid.y_max", "grid.cells[1]"))
    velocity = data["model"]["velocity"]
    if velocity in _SURFACE_VELOCITY:
        raise ConfigError(f"model.velocity = '{velocity}': not on a surface (its 1-D "
                          f"formula gives a speed along +x, no direction); use constant "
                          f"(the vector (v, v_y)) or descent (v = -mu grad h)")
    for lo, hi in (("left", "right"), ("bottom", "top")):
        klo, khi = boundary.get(lo, "wall"), boundary.get(hi, "wall")
        if (klo == "periodic") != (khi == "periodic"):
            raise ConfigError(f"boundary.{lo} = '{klo}', boundary.{hi} = '{khi}': periodic "
                              f"on one edge needs periodic on the opposite one")
    edges = [boundary.get(e, "wall") for e in ("left", "right", "bottom", "top")]
    if boundary["inflow_flux"] != 0.0 and "inflow" not in edges:
        raise ConfigError(f"boundary.inflow_flux = {boundary['inflow_flux']!r}: only used "
                          f"with an inflow edge (boundary.left/right/bottom/top = 'inflow')")


def _resolve_surface(data: dict) -> None:
    """Fill in the defaults of a surface's optional keys."""
    grid, boundary = data["grid"], data["boundary"]
    grid.setdefault("y_min", 0.0)
    grid.setdefault("y_max", 1.0)
    for key, default in (("bottom", "wall"), ("top", "wall"), ("static_bottom", "free"),
                         ("static_top", "free"), ("static_bottom_value", 0.0),
                         ("static_top_value", 0.0)):
        boundary.setdefault(key, default)


#: cell widths the stencils can use: ``1 / dx**2`` finite and non-zero, and cells that
#: can be told apart from their position (``dx`` at least ``1e-12 |x|``)
_DX_RANGE, _DX_RELATIVE = (1e-100, 1e100), 1e-12


def _check_cell_width(grid: dict, names=("grid.x_min", "grid.x_max", "grid.cells")) -> None:
    x_min, x_max, cells = grid["x_min"], grid["x_max"], grid["cells"]
    if isinstance(cells, list):
        cells = cells[0]
    dx = (x_max - x_min) / cells     # inf when the width overflows
    scale = max(abs(x_min), abs(x_max))
    if not (_DX_RANGE[0] <= dx <= _DX_RANGE[1] and dx >= _DX_RELATIVE * scale):
        raise ConfigError(
            f"{names[0]} = {x_min!r}, {names[1]} = {x_max!r}, {names[2]} = {cells}: cells "
            f"of width {dx:.3g}; the width must be in [{_DX_RANGE[0]:g}, {_DX_RANGE[1]:g}] "
            f"and at least {_DX_RELATIVE:g} times |x|")


# --------------------------------------------------------------------------------------
# TOML writing
# --------------------------------------------------------------------------------------
def _toml_string(text: str) -> str:
    """A TOML basic string (double quotes, escapes for quotes, backslash, controls)."""
    escapes = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n",
               "\f": "\\f", "\r": "\\r"}
    out = []
    for char in text:
        if char in escapes:
            out.append(escapes[char])
        elif ord(char) < 0x20 or ord(char) == 0x7F:
            out.append(f"\\u{ord(char):04X}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # finite (validated); repr round-trips exactly
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _to_toml(data: Mapping) -> str:
    lines = [f"title = {_toml_value(data['title'])}"]
    for section in _SECTIONS[1:]:
        lines += ["", f"[{section}]"]
        lines += [f"{key} = {_toml_value(value)}" for key, value in data[section].items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------
# the Config object
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Config:
    """A validated, fully resolved config.

    ``data`` is the nested dict ``{"title": str, "grid": {...}, ...}`` with every
    default filled in. Constructing a ``Config`` validates ``data``; use
    :func:`load_config` to read files or TOML text.
    """

    data: dict

    def __post_init__(self):
        object.__setattr__(self, "data", _validate(self.data))

    def __getitem__(self, section: str):
        """A section as a read-only mapping (``"title"`` gives the string)."""
        if section not in self.data:
            raise KeyError(section)
        value = self.data[section]
        if isinstance(value, dict):
            return MappingProxyType(copy.deepcopy(value))
        return value

    def __getattr__(self, name: str):
        """A section as an object with attributes (``cfg.grid.cells``); ``initial.from``
        is ``cfg.initial.restart``."""
        data = object.__getattribute__(self, "data")
        if name not in data:
            raise AttributeError(name)
        value = data[name]
        if not isinstance(value, dict):
            return value
        values = dict(value)
        if name == "initial":
            values = {k: values.get(k) for k in ("S", "h", "R", "r")} | {
                "restart": values.get("from")}
        if name == "source":
            values = {k: values.get(k) for k in ("R", "S")}
        if name == "solver":
            values.setdefault("max_order", None)
        if name == "time" and isinstance(values["outputs"], list):
            values["outputs"] = tuple(values["outputs"])
        from types import SimpleNamespace
        return SimpleNamespace(**values)

    def get(self, dotted: str, default: Any = None) -> Any:
        """The value at a dotted key such as ``"parameters.gamma"``, or ``default``."""
        value: Any = self.data
        for part in dotted.split("."):
            if not isinstance(value, dict) or part not in value:
                return default
            value = value[part]
        return copy.deepcopy(value)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """A new config with dotted keys replaced, validated again.

        Giving one key of an exclusive group replaces the others: ``repose_angle_deg``
        replaces ``tan_theta_r`` (and back), ``initial.h`` replaces ``initial.S``,
        ``initial.r`` replaces ``initial.R``, ``initial.from`` replaces the initial
        expressions and an expression replaces ``initial.from``.
        """
        data = self.to_dict()
        split = {}
        for dotted in overrides:
            if not isinstance(dotted, str):
                raise ConfigError(f"override key {dotted!r}: must be a dotted string")
            parts = dotted.split(".")
            if parts == ["title"]:
                split[dotted] = ("title", None)
            elif len(parts) == 2 and all(parts):
                if parts[0] not in _SECTIONS[1:]:
                    raise ConfigError(f"unknown section '{parts[0]}' in '{dotted}' "
                                      f"(allowed: {', '.join(_SECTIONS)})")
                split[dotted] = (parts[0], parts[1])
            else:
                raise ConfigError(f"unknown key '{dotted}': expected 'section.key' "
                                  f"or 'title'")
        given = set(split.values())
        for section, key in given:
            for other in _REPLACES.get((section, key), ()):
                if (section, other) not in given:
                    data[section].pop(other, None)
        for dotted, (section, key) in split.items():
            if key is None:
                data["title"] = overrides[dotted]
            else:
                data[section][key] = overrides[dotted]
        return Config(data)

    def to_toml(self) -> str:
        """TOML text that :func:`load_config` reads back to an equal ``Config``."""
        return _to_toml(self.data)

    def to_dict(self) -> dict:
        """A deep copy of the resolved config."""
        return copy.deepcopy(self.data)

    def __hash__(self) -> int:
        return hash(self.to_toml())


# key -> the keys of its exclusive group that an override of it removes
_REPLACES: dict[tuple[str, str], tuple[str, ...]] = {
    ("parameters", "repose_angle_deg"): ("tan_theta_r",),
    ("parameters", "tan_theta_r"): ("repose_angle_deg",),
    ("initial", "S"): ("h", "from"),
    ("initial", "h"): ("S", "from"),
    ("initial", "R"): ("r", "from"),
    ("initial", "r"): ("R", "from"),
    ("initial", "from"): ("S", "h", "R", "r"),
}


# --------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------
def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def _parse_toml(text: str, where: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: invalid TOML: {_one_line(exc)}") from None


def _load_file(path: str | os.PathLike) -> Config:
    shown = os.fspath(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        names = examples.list_examples()
        if shown in names:
            return _load_file(examples.example_path(shown))
        raise ConfigError(f"config file '{shown}' not found, nor a bundled example of that "
                          f"name (examples: {', '.join(names)})") from None
    except IsADirectoryError:
        raise ConfigError(f"config file '{shown}' is a directory") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file '{shown}': not UTF-8 text ({exc.reason})") from None
    except OSError as exc:
        raise ConfigError(f"config file '{shown}': cannot read it "
                          f"({exc.strerror or _one_line(exc)})") from None
    raw = _parse_toml(text, f"config file '{shown}'")
    base_dir = os.path.dirname(os.path.abspath(shown))
    return Config(_validate(raw, base_dir))


def load_config(source: str | os.PathLike | Mapping | Config | None = None) -> Config:
    """Read a config.

    ``None`` or ``""``: the defaults. A :class:`Config`: itself. A mapping: validated.
    An ``os.PathLike``: the file. A ``str``: TOML text if it contains a newline or
    ``=``, else a file path. A relative ``initial.from`` is taken from the config
    file's folder (from the current directory for text and mappings).
    """
    if source is None:
        return Config(_defaults())
    if isinstance(source, Config):
        return source
    if isinstance(source, os.PathLike):
        return _load_file(source)
    if isinstance(source, str):
        if not source.strip():
            return Config(_defaults())
        if "\n" in source or "=" in source:
            return Config(_validate(_parse_toml(source, "config")))
        return _load_file(source)
    if isinstance(source, Mapping):
        return Config(_validate(source))
    raise ConfigError(f"config: expected a file path, TOML text, a mapping or a Config, "
                      f"not {type(source).__name__}")


def parse_set_option(item: str) -> tuple[str, Any]:
    """Split a ``--set KEY=VALUE`` item; the value is read as TOML, else as a string.

    ``"parameters.gamma=2"`` gives ``("parameters.gamma", 2)``; ``"model.exchange=bcre"``
    gives ``("model.exchange", "bcre")`` since ``bcre`` is not a TOML value.
    """
    key, equals, text = item.partition("=")
    key = key.strip()
    if not equals or not key:
        raise ConfigError(f"--set {item}: expected KEY=VALUE")
    try:
        parsed = tomllib.loads("v = " + text)
    except tomllib.TOMLDecodeError:
        return key, text.strip()
    if list(parsed) != ["v"]:  # the value smuggled in more TOML: take it literally
        return key, text.strip()
    return key, parsed["v"]


def slug(text: str) -> str:
    """``text`` as a file name without spaces: every run of characters other than ASCII
    letters, digits, ``.``, ``_`` and ``-`` becomes one ``-``; ``bcre-mol`` if nothing is
    left. ``slug("avalanche on a heap")`` is ``"avalanche-on-a-heap"``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.") or "bcre-mol"
