"""The run configuration: typed sections, one validator, TOML in and out.

A config is a TOML file: a top-level ``title`` and the sections ``[grid] [model]
[parameters] [boundary] [initial] [source] [time] [numerics] [solver]``, each a frozen
dataclass below whose fields are its keys, declared with a :class:`Field` (kind, default,
limits, meaning). That table is the one source of the defaults, the checks and their
messages, ``docs/config.md`` and the JSON Schema (:mod:`bcre_mol.config.docs`). Every key has
a default, so an empty file is a valid run. A section is validated once, when it is built:
a bad key or value raises :class:`ConfigError`, one line naming the dotted key and what is
allowed. A :class:`Config` holds the sections as attributes of their final type
(``cfg.grid.cells`` an int, ``cfg.parameters.gamma`` a float, ``initial.from`` made
absolute as ``cfg.initial.restart``), is immutable and hashable, and writes itself back as
TOML that loads to an equal config.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import importlib.util
import inspect
import math
import os
import re
import sys
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, ClassVar, Iterable, Mapping

from bcre_mol.errors import ConfigError
from bcre_mol.config.expressions import compile_expression

__all__ = ["Config", "ConfigError", "DEFAULTS", "FIELDS", "Field", "SECTIONS", "TITLE",
           "Section", "GridSection", "ModelSection", "ParametersSection", "BoundarySection",
           "InitialSection", "SourceSection", "TimeSection", "NumericsSection",
           "SolverSection", "did_you_mean", "load_config", "parse_set_option", "slug",
           "toml_value"]


# --------------------------------------------------------------------------------------
# the description of one key
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Field:
    """One config key: its ``kind``, ``default`` (``None``: optional, absent unless given),
    limits and ``doc``, its meaning in one line (``docs/config.md``, the JSON Schema).

    Kinds: ``float`` (a finite number, kept as a float), ``int``, ``choice`` (one of
    ``choices``), ``outputs`` (an integer >= 2 or increasing times), ``expression`` (text
    in the variables ``variables``, or a number), ``path`` (a file path) and ``text`` (a
    non-empty string), ``cells`` (an integer, or ``[nx, ny]``: a surface), ``table`` (a
    boolean or numeric expression of ``x`` and ``y``), ``numbers`` (a non-empty list of
    numbers, one per species, each within the limits) and ``matrix`` (a square list of such
    lists: row ``a``, column ``b``). ``why`` is appended to the message of a value out of
    range.
    """

    kind: str
    default: Any = None
    choices: tuple[str, ...] = ()
    lower: float | None = None
    lower_open: bool = False  # lower bound excluded
    upper: float | None = None
    upper_open: bool = False  # upper bound excluded
    why: str = ""
    doc: str = ""
    variables: tuple[str, ...] = ()


def _key(kind: str, default: Any = None, doc: str = "", *, toml: str | None = None,
         **spec) -> Any:
    """A section's field of ``kind``; ``toml``: its TOML key when not the attribute name.
    The dataclass default is ``None`` (not given): the section fills in ``default``."""
    return dataclasses.field(default=None, metadata={
        "field": Field(kind, default, doc=doc, **spec), "key": toml})


def _number(default, doc, **limits) -> Any:
    return _key("float", default, doc, **limits)


def _choice(default: str, choices: tuple[str, ...], doc: str) -> Any:
    return _key("choice", default, doc, choices=choices)


_NONNEGATIVE = {"lower": 0.0}
_POSITIVE = {"lower": 0.0, "lower_open": True}
_ANGLE = {"lower": 0.0, "lower_open": True, "upper": 90.0, "upper_open": True}


# --------------------------------------------------------------------------------------
# the checks of one value, by kind: the value as it is kept, or a one-line ConfigError
# --------------------------------------------------------------------------------------
def _show(value: Any) -> str:
    """A value as it would be written in TOML, for messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _closest(given: Any, allowed: Iterable[str]) -> str | None:
    """The one of ``allowed`` closest to the misspelt ``given`` (ignoring case), if any is
    close enough (:func:`difflib.get_close_matches`)."""
    if not isinstance(given, str) or not given:
        return None
    names: dict[str, str] = {}
    for name in allowed:
        names.setdefault(name.lower(), name)
    close = difflib.get_close_matches(given.lower(), list(names), n=1, cutoff=0.6)
    return names[close[0]] if close else None


def did_you_mean(given: Any, allowed: Iterable[str]) -> str:
    """``" did you mean 'gamma'?"`` when one of ``allowed`` is close to the misspelt
    ``given``, else ``""``: the hint every message about an unknown name or a choice not
    allowed gives right after the name, before the list of what is allowed."""
    close = _closest(given, allowed)
    return f" did you mean '{close}'?" if close else ""


def _kind_of(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    for types, name in ((str, "a string"), (int, "an integer"), (float, "a float"),
                        ((list, tuple), "a list"), (Mapping, "a table")):
        if isinstance(value, types):
            return name
    return type(value).__name__


def _range_text(field: Field) -> str:
    if field.lower is not None and field.upper is not None:
        return (f"in {'(' if field.lower_open else '['}{field.lower:g}, "
                f"{field.upper:g}{')' if field.upper_open else ']'}")
    if field.lower is not None:
        return f"{'>' if field.lower_open else '>='} {field.lower:g}"
    return f"{'<' if field.upper_open else '<='} {field.upper:g}"


def _check_float(name: str, value: Any, field: Field) -> float:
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


def _check_int(name: str, value: Any, field: Field) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} = {_show(value)}: must be an integer, "
                          f"not {_kind_of(value)}")
    if field.lower is not None and value < field.lower:
        raise ConfigError(f"{name} = {value}: must be an integer >= {field.lower:g}")
    if field.upper is not None and value > field.upper:
        raise ConfigError(f"{name} = {value}: must be an integer in "
                          f"[{field.lower:g}, {field.upper:g}]")
    return value


def _check_choice(name: str, value: Any, field: Field) -> str:
    if not isinstance(value, str) or value not in field.choices:
        allowed = f"must be one of {', '.join(field.choices)}"
        hint = did_you_mean(value, field.choices)
        raise ConfigError(f"{name} = {_show(value)}:{hint} ({allowed})" if hint
                          else f"{name} = {_show(value)}: {allowed}")
    return value


def _check_outputs(name: str, value: Any, field: Field) -> int | tuple[float, ...]:
    allowed = "must be an integer >= 2 (the number of output times) or a list of times"
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 2:
            raise ConfigError(f"{name} = {value}: {allowed}")
        return value
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{name} = {_show(value)}: {allowed}, not {_kind_of(value)}")
    if not value:
        raise ConfigError(f"{name} = []: the list of output times must not be empty")
    for item in value:
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise ConfigError(f"{name}: output time {_show(item)} must be a number, "
                              f"not {_kind_of(item)}")
        if not math.isfinite(item):
            raise ConfigError(f"{name}: output time {_show(item)} must be finite")
    times = tuple(float(item) for item in value)
    for before, after in zip(times, times[1:]):
        if not after > before:
            raise ConfigError(f"{name}: the output times must be strictly increasing "
                              f"({after!r} follows {before!r})")
    return times


def _check_expression(name: str, value: Any, field: Field) -> str:
    return compile_expression(value, key=name, variables=field.variables).text


def _check_path(name: str, value: Any, field: Field) -> str:
    """A non-empty path, made absolute against the current folder."""
    if not isinstance(value, (str, os.PathLike)) or not os.fspath(value).strip():
        raise ConfigError(f"{name} = {_show(value)}: must be a file path "
                          f"(a non-empty string)")
    return os.path.normpath(os.path.join(os.getcwd(),
                                         os.path.expanduser(os.fspath(value))))


def _check_text(name: str, value: Any, field: Field) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"{name} = {_show(value)}: must be a non-empty string")
    if "\0" in value:   # a netCDF attribute would end there
        raise ConfigError(f"{name} = {_show(value)}: must not contain NUL characters")
    return value


def _check_cells(name: str, value: Any, field: Field) -> int | tuple[int, int]:
    """An integer (a line) or a list ``[nx, ny]`` of two integers (a surface), each at
    least ``field.lower``; a surface is kept as a tuple."""
    if isinstance(value, (list, tuple)):
        if len(value) != 2 or any(isinstance(v, bool) or not isinstance(v, int)
                                  for v in value):
            raise ConfigError(f"{name} = {_show(list(value))}: a surface needs a list of two "
                              f"integers [nx, ny]")
        if min(value) < field.lower:
            raise ConfigError(f"{name} = {_show(list(value))}: each number of cells must be "
                              f"an integer >= {field.lower:g}")
        return tuple(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} = {_show(value)}: must be an integer or a list [nx, ny] "
                          f"of integers, not {_kind_of(value)}")
    return _check_int(name, value, field)


def _check_table(name: str, value: Any, field: Field) -> str:
    """An expression of ``field.variables`` (``x`` and ``y``): boolean (true on the
    table) or numeric (positive on the table, its zero set the rim).  Its values are
    checked where the grid is built (finite, real)."""
    return compile_expression(value, key=name, variables=field.variables).text


def _check_numbers(name: str, value: Any, field: Field) -> tuple[float, ...]:
    """A non-empty list of numbers, each as :func:`_check_float` (kept as a tuple)."""
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(f"{name} = {_show(value)}: must be a non-empty list of numbers "
                          f"(one per species), not {_kind_of(value)}")
    return tuple(_check_float(f"{name}[{k}]", item, field) for k, item in enumerate(value))


def _check_matrix(name: str, value: Any, field: Field) -> tuple[tuple[float, ...], ...]:
    """A square list of lists of numbers (row ``a``, column ``b``), each as
    :func:`_check_float` (kept as a tuple of tuples)."""
    square = (isinstance(value, (list, tuple)) and value
              and all(isinstance(row, (list, tuple)) and len(row) == len(value)
                      for row in value))
    if not square:
        raise ConfigError(f"{name} = {_show(value)}: must be a square list of lists of "
                          f"numbers, a row per species ([[a11, a12], [a21, a22]] for two)")
    return tuple(tuple(_check_float(f"{name}[{a}][{b}]", item, field)
                       for b, item in enumerate(row)) for a, row in enumerate(value))


def _check_expressions(name: str, value: Any, field: Field) -> tuple[str, ...]:
    """A non-empty list of expressions (one per species), each as
    :func:`_check_expression` under the name ``name[k]`` (kept as a tuple of texts)."""
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(f"{name} = {_show(value)}: must be a non-empty list of expressions "
                          f"(one per species), not {_kind_of(value)}")
    return tuple(_check_expression(f"{name}[{k}]", item, field)
                 for k, item in enumerate(value))


_CHECKERS: dict[str, Callable[[str, Any, Field], Any]] = {
    "float": _check_float, "int": _check_int, "choice": _check_choice,
    "outputs": _check_outputs, "expression": _check_expression, "path": _check_path,
    "text": _check_text, "cells": _check_cells, "table": _check_table,
    "numbers": _check_numbers, "matrix": _check_matrix, "expressions": _check_expressions}


# --------------------------------------------------------------------------------------
# sections
# --------------------------------------------------------------------------------------
class Section:
    """A config section: a frozen dataclass whose fields are declared with a :class:`Field`.

    Building one validates it: a value given is checked and kept in its final type (an
    integer given for a number becomes a float), a value not given (``None``) takes its
    default unless the other key of its pair was given, then :meth:`check` tests the rules
    between keys. :meth:`from_table` builds one from a TOML table.
    """

    NAME: ClassVar[str]
    #: pairs of TOML keys of which at most one may be given: ``(a, b, why)``
    PAIRS: ClassVar[tuple[tuple[str, str, str], ...]] = ()
    #: TOML keys given instead of a field and converted into it:
    #: ``{key: (attribute, Field, conversion)}``, each listed after its attribute
    INSTEAD: ClassVar[dict[str, tuple[str, Field, Callable[[float], float]]]] = {}
    #: the rules of :meth:`check`, in words (``docs/config.md``)
    RULES: ClassVar[tuple[str, ...]] = ()

    @classmethod
    @functools.cache
    def key_fields(cls) -> Mapping[str, Field]:
        """``{TOML key: Field}`` of every key the section accepts, in order."""
        keys = {}
        for name, key, field, _ in _layout(cls):
            keys[key] = field
            keys.update((other, spec) for other, (attribute, spec, _) in cls.INSTEAD.items()
                        if attribute == name)
        return MappingProxyType(keys)

    def __post_init__(self):
        layout = _layout(type(self))
        given = {key for name, key, _, _ in layout if getattr(self, name) is not None}
        self._check_pairs(given)
        for name, key, field, excludes in layout:
            value = getattr(self, name)
            if value is not None:
                value = _CHECKERS[field.kind](f"{self.NAME}.{key}", value, field)
            elif excludes & given:
                continue                    # the other key of its pair was given
            else:
                value = field.default       # (valid: a test checks every default)
            object.__setattr__(self, name, value)
        self.check()

    @classmethod
    def _check_pairs(cls, given) -> None:
        for a, b, why in cls.PAIRS:
            if a in given and b in given:
                raise ConfigError(f"{cls.NAME}.{a} and {cls.NAME}.{b}: give at most one of "
                                  f"the two ({why})")

    def check(self) -> None:
        """The rules between this section's keys (:attr:`RULES`); none by default."""

    @classmethod
    def from_table(cls, table: Mapping, base_dir: str | os.PathLike | None = None):
        """The section of a TOML table; a relative path is taken from ``base_dir`` (the
        config file's folder; ``None``: the current folder)."""
        if not isinstance(table, Mapping):
            raise ConfigError(f"{cls.NAME} = {_show(table)}: must be a table "
                              f"([{cls.NAME}]), not {_kind_of(table)}")
        fields = cls.key_fields()
        for key in table:
            if key not in fields:
                hint = did_you_mean(key, fields)
                raise ConfigError(f"unknown key '{cls.NAME}.{key}'{':' if hint else ''}"
                                  f"{hint} (allowed in [{cls.NAME}]: {', '.join(fields)})")
        if not table:
            return _default(cls)
        cls._check_pairs(set(table))
        names = {key: name for name, key, _, _ in _layout(cls)}
        values = {}
        for key, value in table.items():
            field, dotted = fields[key], f"{cls.NAME}.{key}"
            if value is None:           # not TOML, but a mapping may hold it: refused
                _CHECKERS[field.kind](dotted, value, field)
            if key in cls.INSTEAD:
                name, _, convert = cls.INSTEAD[key]
                values[name] = convert(_CHECKERS[field.kind](dotted, value, field))
            elif field.kind == "path" and base_dir is not None and isinstance(
                    value, (str, os.PathLike)) and os.fspath(value).strip():
                values[names[key]] = os.path.join(base_dir, os.path.expanduser(value))
            else:
                values[names[key]] = value
        return cls(**values)

    def to_dict(self) -> dict:
        """``{TOML key: value}`` of the keys that have a value (lists for tuples)."""
        out = {}
        for name, key, _, _ in _layout(type(self)):
            value = getattr(self, name)
            if value is not None:
                out[key] = _lists(value)
        return out


def _lists(value: Any) -> Any:
    """``value`` with its tuples (nested ones too) as lists, as TOML writes them."""
    return [_lists(item) for item in value] if isinstance(value, tuple) else value


@functools.cache
def _layout(cls: type[Section]) -> tuple[tuple[str, str, Field, frozenset[str]], ...]:
    """``(attribute, TOML key, Field, the keys it excludes)`` of each dataclass field of a
    section, in order."""
    layout = []
    for f in dataclasses.fields(cls):
        key = f.metadata["key"] or f.name
        pairs = [pair[:2] for pair in cls.PAIRS if key in pair[:2]]
        layout.append((f.name, key, f.metadata["field"],
                       frozenset(k for pair in pairs for k in pair) - {key}))
    return tuple(layout)


@functools.cache
def _default(cls: type[Section]) -> Section:
    """The section of an empty table (immutable, so one for all)."""
    return cls()


@dataclass(frozen=True)
class GridSection(Section):
    """``[grid]``: the uniform finite-volume grid of ``cells`` cells on ``[x_min, x_max]``."""

    NAME = "grid"
    #: cell widths the stencils can use: ``1 / dx**2`` finite and non-zero, and cells that
    #: can be told apart from their position (``dx`` at least ``DX_RELATIVE |x|``)
    DX_RANGE, DX_RELATIVE = (1e-100, 1e100), 1e-12
    RULES = (f"`grid.x_max` > `grid.x_min`, and cells of a width the stencils can use: in "
             f"[{DX_RANGE[0]:g}, {DX_RANGE[1]:g}] and at least {DX_RELATIVE:g} times |x|.",
             "A surface (`grid.cells = [nx, ny]`): `grid.y_max` > `grid.y_min` (defaults 0 "
             "and 1), cells of a usable width along y too; `y_min`, `y_max`, `table` only on "
             "a surface.")
    #: the ends of ``y`` of a surface when ``y_min``, ``y_max`` are not given
    Y_DEFAULTS = (0.0, 1.0)

    x_min: float = _number(0.0, "left end of the domain (the top of the pile)")
    x_max: float = _number(10.0, "right end of the domain; the pile slopes down towards +x")
    cells: int | tuple[int, int] = _key("cells", 400, "number of finite-volume cells; a list "
                                        "[nx, ny] makes the run a surface (x, y)", lower=3)
    # a surface's (grid.cells = [nx, ny]); absent: Y_DEFAULTS, the whole rectangle
    y_min: float | None = _number(None, "surface: lower end of y (default 0)")
    y_max: float | None = _number(None, "surface: upper end of y (default 1)")
    table: str | None = _key("table", None, "surface: the table's shape, an expression "
                             "of x and y, boolean (true on the table) or numeric (positive "
                             "on the table); the rim is where it changes, found between "
                             "the cell centres", variables=("x", "y"))

    @property
    def surface(self) -> bool:
        """Whether the grid is a surface (``cells = [nx, ny]``)."""
        return isinstance(self.cells, tuple)

    def y_bounds(self) -> tuple[float, float]:
        """``(y_min, y_max)`` of a surface, the defaults filled in."""
        lo, hi = self.Y_DEFAULTS
        return (lo if self.y_min is None else self.y_min,
                hi if self.y_max is None else self.y_max)

    def _check_width(self, lo: float, hi: float, cells: int, names) -> None:
        dx = (hi - lo) / cells                          # inf when the width overflows
        (low, high), scale = self.DX_RANGE, max(abs(lo), abs(hi))
        if not (low <= dx <= high and dx >= self.DX_RELATIVE * scale):
            raise ConfigError(
                f"{names[0]} = {lo!r}, {names[1]} = {hi!r}, {names[2]} = {cells}: cells of "
                f"width {dx:.3g}; the width must be in [{low:g}, {high:g}] and at least "
                f"{self.DX_RELATIVE:g} times |x|")

    def check(self) -> None:
        """The rules between this section's keys (:attr:`RULES`): a :class:`ConfigError`
        naming the first one broken."""
        if not self.x_max > self.x_min:
            raise ConfigError(f"grid.x_max = {self.x_max!r}: must be greater than "
                              f"grid.x_min = {self.x_min!r}")
        if not self.surface:
            for key in ("y_min", "y_max", "table"):
                if getattr(self, key) is not None:
                    raise ConfigError(f"grid.{key}: only on a surface (grid.cells = [nx, "
                                      f"ny]); grid.cells is {self.cells}")
            self._check_width(self.x_min, self.x_max, self.cells,
                              ("grid.x_min", "grid.x_max", "grid.cells"))
            return
        self._check_width(self.x_min, self.x_max, self.cells[0],
                          ("grid.x_min", "grid.x_max", "grid.cells[0]"))
        y_min, y_max = self.y_bounds()
        if not y_max > y_min:
            raise ConfigError(f"grid.y_max = {y_max!r}: must be greater than grid.y_min = "
                              f"{y_min!r}")
        self._check_width(y_min, y_max, self.cells[1],
                          ("grid.y_min", "grid.y_max", "grid.cells[1]"))


@dataclass(frozen=True)
class ModelSection(Section):
    """``[model]``: which equations: the rolling equation, the exchange and velocity laws."""

    NAME = "model"
    RULES = ("`model.species = 2` (a mixture): `model.exchange = \"capture\"` (its default "
             "there), `model.rolling` `conservative` or `makse` (`makse` with `velocity = "
             "\"constant\"`); `makse` and `capture` only with `species = 2`.",)

    species: int = _key("int", 1, "kinds of grain: 1, or 2 for a mixture (R1, R2, S1, S2, "
                        "phi; docs/model.md, Mixtures)", lower=1, upper=2)
    rolling: str = _choice("conservative", ("conservative", "bcre", "makse"), "rolling "
                           "equation: mass-conserving (eq. MC), the original BCRE one (eq. "
                           "B1), or for a mixture eq. Mak (makse: a constant speed per "
                           "species)")
    exchange: str = _choice("alamino-prado", ("bcre", "boutreux", "alamino-prado",
                                              "thermodynamic", "capture"),
                            "exchange law dS/dt (eqs. EE, MV2, FV, EE2); capture: the "
                            "two-species law, the default with species = 2")
    velocity: str = _choice("constant", ("constant", "gradient", "slope", "equivalent",
                                         "descent"),
                            "velocity law of the rolling phase (constant, eq. IS1, eq. velo, "
                            "the equivalent velocity of section 5, descent v = -mu grad h)")

    def __post_init__(self):
        if self.species == 2 and self.exchange is None:     # the mixture's own default
            object.__setattr__(self, "exchange", "capture")
        super().__post_init__()

    def check(self) -> None:
        """The rules between this section's keys (:attr:`RULES`): a :class:`ConfigError`
        naming the first one broken."""
        if self.species == 1:
            for key, value in (("rolling", "makse"), ("exchange", "capture")):
                if getattr(self, key) == value:
                    raise ConfigError(f"model.{key} = '{value}': only with model.species = "
                                      f"2 (a mixture; model.species is 1)")
            return
        if self.exchange != "capture":
            raise ConfigError(f"model.exchange = '{self.exchange}': model.species = 2 needs "
                              f"'capture' (the two-species law)")
        if self.rolling == "bcre":
            raise ConfigError("model.rolling = 'bcre': not with model.species = 2 (use "
                              "'conservative' or 'makse')")
        if self.rolling == "makse" and self.velocity != "constant":
            raise ConfigError(f"model.velocity = '{self.velocity}': model.rolling = 'makse' "
                              f"has the constant speeds v_1, v_2 of eq. Mak; use velocity = "
                              f"'constant'")


@dataclass(frozen=True)
class ParametersSection(Section):
    """``[parameters]``: the physical parameters (the names of
    :class:`bcre_mol.laws.parameters.Parameters`); ``repose_angle_deg`` may be given instead of
    ``tan_theta_r`` and is kept as its tangent."""

    NAME = "parameters"
    PAIRS = (("tan_theta_r", "repose_angle_deg",
              "the tangent of the angle of repose or the angle in degrees"),
             *(("repose", f"repose_{ab}", "the matrix of angles or its numbered entries")
               for ab in ("11", "12", "21", "22")),
             *(("speeds", f"v_{a}", "the list of speeds or its numbered entries")
               for a in ("1", "2")))
    INSTEAD = {"repose_angle_deg": ("tan_theta_r", Field(
        "float", None, lower=0.0, upper=90.0, upper_open=True,
        doc="angle of repose in degrees, instead of tan_theta_r (give one of the two)"),
        lambda degrees: math.tan(math.radians(degrees)))}

    gamma: float = _number(1.0, "exchange rate gamma", **_NONNEGATIVE)
    kappa: float = _number(0.0, "curvature coefficient kappa of the exchange", **_NONNEGATIVE)
    xi: float = _number(0.1, "shielding thickness xi' of c(R) = R xi' / (R + xi') (boutreux, "
                             "alamino-prado, equivalent)", **_POSITIVE)
    rho_s: float = _number(1.0, "static density: h = S / rho_s (eq. Sfim)", **_POSITIVE)
    rho_r: float = _number(1.0, "rolling density: r = R / rho_r (eq. Rfim)", **_POSITIVE)
    tan_theta_r: float = _number(0.5, "tangent of the angle of repose", **_NONNEGATIVE)
    diffusion: float = _number(0.0, "diffusion D of the rolling phase (model.rolling = 'bcre' "
                                    "only)", **_NONNEGATIVE)
    v: float = _number(1.0, "velocity of the constant law (positive: downhill)")
    alpha: float = _number(0.0, "gradient and slope laws: v = alpha dR/dx + beta R + delta; "
                                "alpha > 0 would be backward diffusion", upper=0.0,
                           why=" (with v = alpha dR/dx the rolling equation gets -alpha R "
                               "d2R/dx2: backward diffusion, ill-posed, for alpha > 0)")
    beta: float = _number(0.0, "gradient and slope laws: coefficient of R in v")
    delta: float = _number(1.0, "gradient and slope laws: constant part of v")
    v_s: float = _number(0.1, "slope law: velocity where dh/dx > 0 (up a barrier)")
    slope_switch_width: float = _number(0.0, "slope law: width in dh/dx of a smoothed switch "
                                             "between the two branches (0: the sharp switch)",
                                        **_NONNEGATIVE)
    beta_e: float = _number(1.0, "thermodynamic exchange coefficient: dS/dt = -beta_e v R "
                                 "(> 0 with the equivalent velocity)", **_NONNEGATIVE)
    mu: float = _number(1.0, "descent law: v = -mu grad h", **_NONNEGATIVE)
    v_y: float = _number(0.0, "constant law on a surface: the y component of the velocity "
                              "(v, v_y)")
    # a mixture's (model.species = 2); absent: the defaults of MIXTURE_DEFAULTS
    repose_11: float | None = _number(None, "species = 2: repose angle (degrees) of rolling "
                                      "species 1 on static species 1; default the angle of "
                                      "tan_theta_r", **_ANGLE)
    repose_12: float | None = _number(None, "species = 2: repose angle (degrees) of rolling "
                                      "species 1 on static species 2; default as repose_11",
                                      **_ANGLE)
    repose_21: float | None = _number(None, "species = 2: repose angle (degrees) of rolling "
                                      "species 2 on static species 1; default as repose_11",
                                      **_ANGLE)
    repose_22: float | None = _number(None, "species = 2: repose angle (degrees) of rolling "
                                      "species 2 on static species 2; default as repose_11",
                                      **_ANGLE)
    active_layer: float | None = _number(None, "species = 2: mass per length L_a of the "
                                         "static surface layer whose composition is phi "
                                         "(default 0.01)", **_POSITIVE)
    switch_width: float | None = _number(None, "species = 2: width eps (a slope) of the "
                                         "smoothed switch p(z) = (z + sqrt(z^2 + eps^2)) / 2 "
                                         "of the capture law (default 0.001)", **_POSITIVE)
    v_1: float | None = _number(None, "species = 2, rolling = 'makse': speed of species 1 "
                                "(default v)")
    v_2: float | None = _number(None, "species = 2, rolling = 'makse': speed of species 2 "
                                "(default v)")
    repose: tuple[tuple[float, ...], ...] | None = _key(
        "matrix", None, "species = 2: the repose angles (degrees) as one matrix, row a the "
        "rolling species and column b the static one, [[repose_11, repose_12], [repose_21, "
        "repose_22]]; instead of the numbered keys", **_ANGLE)
    speeds: tuple[float, ...] | None = _key(
        "numbers", None, "species = 2, rolling = 'makse': the speed of each species as one "
        "list, [v_1, v_2]; instead of the numbered keys")

    #: the defaults of the mixture's keys that are absent (the angles: that of tan_theta_r;
    #: v_1, v_2: v)
    MIXTURE_DEFAULTS: ClassVar[dict[str, float]] = {"active_layer": 0.01,
                                                    "switch_width": 1e-3}

    def mixture_value(self, name: str) -> float:
        """A mixture's key ``name`` (``model.species = 2``) with its default when absent:
        ``active_layer`` and ``switch_width`` those of :attr:`MIXTURE_DEFAULTS` (the
        angles and speeds: :meth:`repose_angles`, :meth:`species_speeds`)."""
        value = getattr(self, name)
        return self.MIXTURE_DEFAULTS[name] if value is None else value

    def repose_angles(self, species: int) -> tuple[tuple[float, ...], ...]:
        """The repose angles (degrees) of rolling species ``a`` (row) on static species
        ``b`` (column), ``species x species``: ``repose`` when given, else the numbered
        ``repose_ab``, each absent one the angle of ``tan_theta_r``."""
        if self.repose is not None:
            return self.repose
        angle = math.degrees(math.atan(self.tan_theta_r))
        return tuple(tuple(angle if (v := getattr(self, f"repose_{a}{b}", None)) is None
                           else v for b in range(1, species + 1))
                     for a in range(1, species + 1))

    def species_speeds(self, species: int) -> tuple[float, ...]:
        """The speed of each species (``rolling = 'makse'``): ``speeds`` when given, else
        the numbered ``v_a``, each absent one the speed ``v``."""
        if self.speeds is not None:
            return self.speeds
        return tuple(self.v if (v := getattr(self, f"v_{a}", None)) is None else v
                     for a in range(1, species + 1))


@dataclass(frozen=True)
class BoundarySection(Section):
    """``[boundary]``: the boundary conditions of the rolling and of the static phase."""

    NAME = "boundary"
    PAIRS = (("inflow_fraction", "inflow_fractions",
              "the fraction of species 1 or the list of every species' fraction"),)
    RULES = ("`boundary.left = \"periodic\"` if and only if `boundary.right = \"periodic\"` "
             "(then both phases are periodic and `static_*` are not used); on a surface the "
             "same for `bottom` and `top`.",
             "`boundary.inflow_flux` != 0 only with `boundary.left = \"inflow\"` (on a "
             "surface: with an inflow edge).",
             "On a line `left` is not `outflow` and `right` not `inflow`; `bottom`, `top`, "
             "`static_bottom`, `static_top` and their values only on a surface.")
    #: the defaults of a surface's edges when they are not given
    SURFACE_DEFAULTS = {"bottom": "wall", "top": "wall", "static_bottom": "free",
                        "static_top": "free", "static_bottom_value": 0.0,
                        "static_top_value": 0.0}
    #: the kinds of a surface's edge (a line's edges take the subsets of `left`, `right`);
    #: those of bcre_mol.discretisation.boundaries (a test holds them equal: the config
    #: does not load the compiled code)
    EDGES = ("outflow", "wall", "inflow", "periodic")

    left: str = _choice("wall", ("wall", "inflow", "periodic", "outflow"),
                        "rolling phase at x_min: no flux, a prescribed inflow, or periodic "
                        "(outflow: surfaces only)")
    right: str = _choice("outflow", ("outflow", "wall", "periodic", "inflow"),
                         "rolling phase at x_max: grains leave freely, no flux, or periodic "
                         "(inflow: surfaces only)")
    inflow_flux: float = _number(0.0, "mass flux entering at x_min (boundary.left = 'inflow')",
                                 **_NONNEGATIVE)
    static_left: str = _choice("free", ("free", "fixed"), "static phase at x_min: zero "
                               "curvature, or the face value held at static_left_value")
    static_right: str = _choice("free", ("free", "fixed"), "static phase at x_max: zero "
                                "curvature, or the face value held at static_right_value")
    static_left_value: float = _number(0.0, "S at the left face when static_left = 'fixed'")
    static_right_value: float = _number(0.0, "S at the right face when static_right = 'fixed' "
                                             "(0: the edge of a table)")
    inflow_fraction: float | None = _number(None, "species = 2: fraction of species 1 in the "
                                            "inflow (default 0.5)", lower=0.0, upper=1.0)
    inflow_fractions: tuple[float, ...] | None = _key(
        "numbers", None, "species = 2: the composition of the inflow as one list, a "
        "fraction per species summing to 1, [inflow_fraction, 1 - inflow_fraction]; instead "
        "of inflow_fraction", lower=0.0, upper=1.0)
    # a surface's edges (grid.cells = [nx, ny]); absent: SURFACE_DEFAULTS
    bottom: str | None = _key("choice", None, "surface: rolling phase at y_min (default "
                              "wall)", choices=EDGES)
    top: str | None = _key("choice", None, "surface: rolling phase at y_max (default wall)",
                           choices=EDGES)
    static_bottom: str | None = _key("choice", None, "surface: static phase at y_min "
                                     "(default free)", choices=("free", "fixed"))
    static_top: str | None = _key("choice", None, "surface: static phase at y_max (default "
                                  "free)", choices=("free", "fixed"))
    static_bottom_value: float | None = _number(None, "surface: S at y_min when "
                                                "static_bottom = 'fixed' (default 0)")
    static_top_value: float | None = _number(None, "surface: S at y_max when static_top = "
                                             "'fixed' (default 0)")

    #: the default of a mixture's inflow composition when it is not given: an even mixture
    MIXTURE_DEFAULTS = {"inflow_fraction": 0.5}

    def edge(self, name: str):
        """A surface's edge key ``name`` with the default of :attr:`SURFACE_DEFAULTS`."""
        value = getattr(self, name)
        return self.SURFACE_DEFAULTS[name] if value is None else value

    def inflow_composition(self, species: int) -> tuple[float, ...]:
        """The fraction of each species in the inflow: ``inflow_fractions`` when given,
        else ``inflow_fraction`` (species 1; default :attr:`MIXTURE_DEFAULTS`) and the
        rest for species 2."""
        if self.inflow_fractions is not None:
            return self.inflow_fractions
        first = self.inflow_fraction
        first = self.MIXTURE_DEFAULTS["inflow_fraction"] if first is None else first
        return (first, 1.0 - first)

    def check(self) -> None:
        """The rules between this section's keys (:attr:`RULES`): a :class:`ConfigError`
        naming the first one broken."""
        if (self.left == "periodic") != (self.right == "periodic"):
            raise ConfigError(f"boundary.left = '{self.left}', boundary.right = "
                              f"'{self.right}': periodic on one side needs periodic on the "
                              f"other (set both to 'periodic' or neither)")
        if (self.edge("bottom") == "periodic") != (self.edge("top") == "periodic"):
            raise ConfigError(f"boundary.bottom = '{self.edge('bottom')}', boundary.top = "
                              f"'{self.edge('top')}': periodic on one edge needs periodic on "
                              f"the opposite one")


@dataclass(frozen=True)
class InitialSection(Section):
    """``[initial]``: the initial state, as expressions of ``x`` (one of ``S`` / ``h`` and
    one of ``R`` / ``r``; a pair not given takes the default of its first), or a restart
    from the last time of a result file (TOML key ``from``, attribute ``restart``)."""

    NAME = "initial"
    PAIRS = (("S", "h", "mass per length S or height h"),
             ("R", "r", "mass per length R or height r"),
             *(("from", key, "a restart takes R and S from the file") for key in "ShRr"),
             *((a, b, "a mixture's static phase as S1 and S2, or S and phi")
               for a in ("S", "h") for b in ("S1", "S2")),
             *((a, b, "a mixture rolls as R1 and R2, or the list rolling")
               for a in ("R", "r") for b in ("R1", "R2", "rolling")),
             *(("from", key, "a restart takes the mixture from the file")
               for key in ("R1", "R2", "S1", "S2", "phi", "rolling", "static")),
             *(("rolling", key, "the rolling mass of every species as one list or its "
                "numbered entries") for key in ("R1", "R2")),
             *(("static", key, "the static mass of every species as one list, its numbered "
                "entries, or S and phi") for key in ("S1", "S2", "S", "h")))
    #: a mixture's initial keys, and the defaults it takes for those not given
    MIXTURE_KEYS = ("R1", "R2", "S1", "S2", "S", "h", "phi", "from", "rolling", "static")
    MIXTURE_DEFAULTS = {"R1": "0.15 * exp(-((x - 2) / 0.3)**2)",
                        "R2": "0.15 * exp(-((x - 2) / 0.3)**2)", "phi": "0.5"}

    S: str | None = _key("expression", "0.55 * (10 - x)", "initial static phase, mass per "
                         "length (or give initial.h); of x and y on a surface",
                         variables=("x", "y"))
    h: str | None = _key("expression", None, "initial static height, S = rho_s h",
                         variables=("x", "y"))
    R: str | None = _key("expression", "0.3 * exp(-((x - 2) / 0.3)**2)", "initial rolling "
                         "phase, mass per length, >= 0 (or give initial.r)",
                         variables=("x", "y"))
    r: str | None = _key("expression", None, "initial rolling height, R = rho_r r, >= 0",
                         variables=("x", "y"))
    restart: str | None = _key("path", None, "restart: R, S and the start time from the last "
                               "time of a bcre-mol output file on the same grid, instead of "
                               "the expressions; relative to the config file's folder",
                               toml="from")
    R1: str | None = _key("expression", None, "species = 2: initial rolling mass of species "
                          "1, >= 0 (default half the default R)", variables=("x",))
    R2: str | None = _key("expression", None, "species = 2: initial rolling mass of species "
                          "2, >= 0 (default half the default R)", variables=("x",))
    S1: str | None = _key("expression", None, "species = 2: initial static mass of species 1 "
                          "(with S2; or give S and phi)", variables=("x",))
    S2: str | None = _key("expression", None, "species = 2: initial static mass of species 2 "
                          "(with S1)", variables=("x",))
    phi: str | None = _key("expression", None, "species = 2: fraction of species 1 in the "
                           "static surface layer, in [0, 1]; with S also that of the whole "
                           "static phase (default 0.5)", variables=("x",))
    rolling: tuple[str, ...] | None = _key(
        "expressions", None, "species = 2: the initial rolling mass of each species as one "
        "list, [R1, R2], each >= 0; instead of the numbered keys", variables=("x",))
    static: tuple[str, ...] | None = _key(
        "expressions", None, "species = 2: the initial static mass of each species as one "
        "list, [S1, S2]; instead of the numbered keys or S and phi", variables=("x",))

    def check(self) -> None:
        """The rules between this section's keys (:attr:`RULES`): a :class:`ConfigError`
        naming the first one broken."""
        if (self.S1 is None) != (self.S2 is None):
            raise ConfigError("initial.S1 and initial.S2: give both (or initial.S and phi)")

    @classmethod
    def mixture_table(cls, table: Mapping) -> dict:
        """The ``[initial]`` table of a mixture: its keys only (``R`` and ``r`` are
        refused), the defaults of :attr:`MIXTURE_DEFAULTS` added unless it restarts."""
        if not isinstance(table, Mapping):
            return table                        # refused by from_table
        for key in table:
            if key in cls.key_fields() and key not in cls.MIXTURE_KEYS:
                raise ConfigError(f"initial.{key}: not with model.species = 2 (a mixture "
                                  f"starts from initial.R1, R2, S1, S2 or S, and phi, or "
                                  f"from a file)")
        if "from" in table:
            return dict(table)
        defaults = {key: value for key, value in cls.MIXTURE_DEFAULTS.items()
                    if not (key.startswith("R") and "rolling" in table)}
        return {**defaults, **table}

    def rolling_entries(self, species: int) -> tuple[tuple[str, str], ...]:
        """``(key, expression)`` of each species' initial rolling mass: ``rolling[k]``
        when the list is given, else the numbered ``R1, R2, ...`` (their defaults filled
        in by :meth:`mixture_table`)."""
        if self.rolling is not None:
            return tuple((f"rolling[{k}]", text) for k, text in enumerate(self.rolling))
        return tuple((f"R{a}", getattr(self, f"R{a}")) for a in range(1, species + 1))

    def static_entries(self, species: int) -> tuple[tuple[str, str], ...] | None:
        """``(key, expression)`` of each species' initial static mass (``static[k]`` or
        the numbered ``S1, S2, ...``), or ``None`` when the static phase is ``S`` (or
        ``h``) split by ``phi``."""
        if self.static is not None:
            return tuple((f"static[{k}]", text) for k, text in enumerate(self.static))
        if self.S1 is None:
            return None
        return tuple((f"S{a}", getattr(self, f"S{a}")) for a in range(1, species + 1))


@dataclass(frozen=True)
class SourceSection(Section):
    """``[source]``: optional mass sources, expressions of ``x`` and ``t``."""

    NAME = "source"

    R: str | None = _key("expression", None, "mass source of the rolling phase (per length "
                         "and time); of x, y and t on a surface", variables=("x", "y", "t"))
    S: str | None = _key("expression", None, "mass source of the static phase (per length "
                         "and time)", variables=("x", "y", "t"))
    R1: str | None = _key("expression", None, "species = 2: mass source of rolling species 1 "
                          "(per length and time)", variables=("x", "t"))
    R2: str | None = _key("expression", None, "species = 2: mass source of rolling species 2 "
                          "(per length and time)", variables=("x", "t"))
    rolling: tuple[str, ...] | None = _key(
        "expressions", None, "species = 2: the mass source of each rolling species as one "
        "list, [R1, R2]; instead of the numbered keys", variables=("x", "t"))

    PAIRS = tuple(("rolling", key, "the source of every rolling species as one list or its "
                   "numbered entries") for key in ("R1", "R2"))

    def rolling_entries(self, species: int) -> tuple[tuple[str, str | None], ...]:
        """``(key, expression or None)`` of each rolling species' source: ``rolling[k]``
        when the list is given, else the numbered ``R1, R2, ...``."""
        if self.rolling is not None:
            return tuple((f"rolling[{k}]", text) for k, text in enumerate(self.rolling))
        return tuple((f"R{a}", getattr(self, f"R{a}")) for a in range(1, species + 1))


@dataclass(frozen=True)
class TimeSection(Section):
    """``[time]``: the end time and the output times."""

    NAME = "time"
    RULES = ("`time.outputs` as a list: its last time <= `time.t_end`; the start time and "
             "`t_end` are added when missing.",
             "`time.t_end` after the start time (0, or the last time of `initial.from`).")

    t_end: float = _number(5.0, "end time (absolute: with initial.from the run starts at the "
                                "file's last time)", **_POSITIVE)
    outputs: int | tuple[float, ...] = _key("outputs", 51, "number of evenly spaced output "
                                            "times from the start to t_end, or a list of "
                                            "times")

    def check(self) -> None:
        """The rules between this section's keys (:attr:`RULES`): a :class:`ConfigError`
        naming the first one broken."""
        if isinstance(self.outputs, tuple) and self.outputs[-1] > self.t_end:
            raise ConfigError(f"time.outputs: output time {self.outputs[-1]!r} is after "
                              f"time.t_end = {self.t_end!r}")


@dataclass(frozen=True)
class NumericsSection(Section):
    """``[numerics]``: the spatial discretisation of the rolling flux and the exchange."""

    NAME = "numerics"

    advection: str = _choice("muscl", ("upwind1", "muscl", "central"), "face states of the "
                             "rolling flux: first-order upwind, limited linear reconstruction "
                             "(second order) or the face mean (central, second order, no "
                             "upwinding)")
    limiter: str = _choice("vanalbada", ("minmod", "vanleer", "mc", "superbee", "vanalbada"),
                           "slope limiter of muscl: smooth (vanalbada: differentiable "
                           "everywhere, positivity-capped) or TVD (minmod, vanleer, mc, "
                           "superbee: kinks at extrema)")
    slope: str = _choice("upwind", ("upwind", "central", "eno2"), "dS/dx inside the "
                         "exchange: upwind (first-order Godunov form of |dS/dx|, |grad S|), "
                         "central, or eno2 (the Godunov form with second-order ENO "
                         "one-sided differences, Osher-Shu; one species only)")


@dataclass(frozen=True)
class SolverSection(Section):
    """``[solver]``: the time integrator (CVODE or ARKODE), its tolerances and, for CVODE,
    its linear solver."""

    NAME = "solver"
    MAX_ORDERS = {"bdf": 5, "adams": 12}        # the highest order of each CVODE method
    #: ARKODE's explicit methods: no Newton iteration, so none of CVODE's options
    EXPLICIT = ("erk", "ssp")
    #: the keys only CVODE's methods take, with their defaults
    IMPLICIT_ONLY = {"linear_solver": "auto", "jacobian": "analytic",
                     "preconditioner": "auto", "max_order": None}
    RULES = ("`solver.max_order` <= 5 with `solver.method = \"bdf\"` or `\"auto\"`, <= 12 "
             "with `\"adams\"`.",
             "`solver.preconditioner` other than `auto` only with `solver.linear_solver` "
             "`gmres` or `auto`, and `lines` only on a surface.",
             "`solver.method = \"erk\"` or `\"ssp\"` (ARKODE) needs Python >= 3.12 (the "
             "`sundials4py` package) and takes none of `solver.linear_solver`, "
             "`solver.jacobian`, `solver.preconditioner`, `solver.max_order`.",
             "`solver.method = \"auto\"` (the default) takes them for the parts it runs "
             "with BDF (`max_order` <= 5); its explicit parts have no Newton iteration. On "
             "Python 3.11 it is `bdf`.")

    rtol: float = _number(1e-6, "relative tolerance of the integrator", lower=0.0,
                          lower_open=True, upper=1.0, upper_open=True)
    atol: float = _number(1e-9, "absolute tolerance of the integrator", **_POSITIVE)
    linear_solver: str = _choice("auto", ("auto", "band", "sparse", "gmres"), "linear solver "
                                 "of the Newton iteration (auto: band, or gmres for periodic "
                                 "grids)")
    jacobian: str = _choice("analytic", ("analytic", "fd"), "analytic: the exact Jacobian for "
                            "sparse and as gmres' preconditioner; fd: difference quotients "
                            "(gmres without preconditioner); band always uses difference "
                            "quotients")
    preconditioner: str = _choice("auto", ("auto", "lines", "lu"), "what factorises I - gamma "
                                  "J for gmres: lines (line relaxation, surfaces only), lu "
                                  "(sparse LU); auto: lines on a surface, lu on a line")
    max_steps: int = _key("int", 1_000_000, "most integrator steps before the run is stopped "
                          "as failed", lower=1)
    method: str = _choice("auto", ("auto", "bdf", "adams", "erk", "ssp"),
                          "time integration: bdf (stiff) or adams, CVODE's linear multistep "
                          "methods; erk (explicit Runge-Kutta, Dormand-Prince 5(4)) or ssp "
                          "(strong-stability-preserving SSP(4,3)), ARKODE's, on Python >= "
                          "3.12; auto: bdf or an explicit method, chosen before the run from "
                          "the Jacobian's spectral radius and a short BDF trial, and again "
                          "on the way while explicit (bdf where ARKODE is missing)")
    max_order: int | None = _key("int", None, "highest order of the method (BDF 1..5, Adams "
                                 "1..12); chosen automatically when absent", lower=1)

    def check(self) -> None:
        """The rules between this section's keys (:attr:`RULES`): a :class:`ConfigError`
        naming the first one broken."""
        if self.method in self.EXPLICIT:
            if importlib.util.find_spec("sundials4py") is None:
                raise ConfigError(f"solver.method = '{self.method}': needs SUNDIALS ARKODE "
                                  f"(the sundials4py package, Python >= 3.12; this is "
                                  f"Python {sys.version_info[0]}.{sys.version_info[1]}); "
                                  f"allowed here: 'bdf', 'adams'")
            for key, default in self.IMPLICIT_ONLY.items():
                if getattr(self, key) != default:
                    raise ConfigError(f"solver.{key} = {_show(getattr(self, key))}: not "
                                      f"taken by solver.method = '{self.method}' (an "
                                      f"explicit method has no Newton iteration); remove it "
                                      f"or use 'bdf' / 'adams'")
            return
        top = self.MAX_ORDERS["bdf" if self.method == "auto" else self.method]
        if self.max_order is not None and self.max_order > top:
            raise ConfigError(f"solver.max_order = {self.max_order}: must be an integer in "
                              f"[1, {top}] for solver.method = '{self.method}'")
        if self.preconditioner != "auto" and self.linear_solver not in ("gmres", "auto"):
            raise ConfigError(f"solver.preconditioner = '{self.preconditioner}': only with "
                              f"solver.linear_solver = 'gmres' or 'auto' (it is "
                              f"'{self.linear_solver}', which needs no preconditioner)")


#: the sections in the order of a written config: ``{name: section class}``
SECTIONS: Mapping[str, type[Section]] = MappingProxyType({cls.NAME: cls for cls in (
    GridSection, ModelSection, ParametersSection, BoundarySection, InitialSection,
    SourceSection, TimeSection, NumericsSection, SolverSection)})


def _document(cls: type[Section]) -> None:
    """Add each attribute and its meaning to a section's docstring (for ``help()``)."""
    cls.__doc__ = inspect.cleandoc(cls.__doc__) + "\n\nAttributes:\n\n" + "\n".join(
        f"- ``{name}``{'' if key == name else f' (TOML key ``{key}``)'}: {field.doc}"
        for name, key, field, _ in _layout(cls))


for _section in SECTIONS.values():
    _document(_section)
del _section

#: the top-level key ``title``
TITLE = Field("text", "avalanche on a heap", doc="name of the run, stored in the output")
#: every key of every section: ``{section: {TOML key: Field}}``
FIELDS: Mapping[str, Mapping[str, Field]] = MappingProxyType(
    {name: cls.key_fields() for name, cls in SECTIONS.items()})


# --------------------------------------------------------------------------------------
# the Config object
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, init=False)
class Config:
    """A validated, fully resolved config: ``title`` and one attribute per section.

    ``Config(data)`` validates ``data``, a mapping like a parsed TOML document (``{}``: the
    defaults); a relative ``initial.from`` is taken from ``base_dir`` (default: the current
    folder). Use :func:`load_config` to read files, TOML text or bundled examples.
    ``cfg["grid"]`` is a read-only mapping of a section (TOML keys), ``cfg["title"]`` the
    title.
    """

    title: str
    grid: GridSection
    model: ModelSection
    parameters: ParametersSection
    boundary: BoundarySection
    initial: InitialSection
    source: SourceSection
    time: TimeSection
    numerics: NumericsSection
    solver: SolverSection

    RULES: ClassVar[tuple[str, ...]] = (
        "`parameters.diffusion` != 0 only with `model.rolling = \"bcre\"`.",
        "`parameters.beta_e` > 0 with `model.velocity = \"equivalent\"`.",
        "The mixture's keys (`parameters.repose_11` ... `repose_22` or `repose`, "
        "`active_layer`, `switch_width`, `v_1`, `v_2` or `speeds`, "
        "`boundary.inflow_fraction` or `inflow_fractions`, `initial.R1`, `R2` or "
        "`rolling`, `S1`, `S2` or `static`, `phi`, `source.R1`, `R2` or `rolling`) only with "
        "`model.species = 2`; with it `initial.R`, `r` "
        "and `source.R`, `S` and `numerics.slope = \"eno2\"` are refused, and `v_1`, `v_2`, "
        "`speeds` need `model.rolling = \"makse\"`.",
        "The per-species lists have an entry per species: `parameters.speeds` and "
        "`boundary.inflow_fractions` one number each, `initial.rolling`, `initial.static` "
        "and `source.rolling` one expression each, `parameters.repose` a row of one angle "
        "per static species for each rolling species; the fractions of "
        "`boundary.inflow_fractions` sum to 1 (within 1e-9; the sum: checked by bcre-mol "
        "only).",
        "A surface (`grid.cells = [nx, ny]`): `model.velocity` is `constant` or `descent`, "
        "one species; `[initial]` and `[source]` are expressions of `x`, `y` (and `t`), on "
        "a line of `x` (and `t`) alone.")
    #: the keys of a surface, by section (absent unless given, see RULES)
    SURFACE_KEYS: ClassVar[dict[str, tuple[str, ...]]] = {
        "boundary": ("bottom", "top", "static_bottom", "static_top", "static_bottom_value",
                     "static_top_value")}
    #: velocity laws refused on a surface (kept in step with bcre_mol.models.surface.system)
    SURFACE_VELOCITY: ClassVar[tuple[str, ...]] = ("gradient", "slope", "equivalent")
    #: the keys of a mixture, by section (absent unless given, see RULES)
    MIXTURE_KEYS: ClassVar[dict[str, tuple[str, ...]]] = {
        "parameters": ("repose_11", "repose_12", "repose_21", "repose_22", "active_layer",
                       "switch_width", "v_1", "v_2", "repose", "speeds"),
        "boundary": ("inflow_fraction", "inflow_fractions"),
        "initial": ("R1", "R2", "S1", "S2", "phi", "rolling", "static"),
        "source": ("R1", "R2", "rolling")}

    def __init__(self, data: Mapping | None = None, base_dir: str | os.PathLike | None = None):
        data = {} if data is None else data
        if not isinstance(data, Mapping):
            raise ConfigError(f"config: must be a table of sections, not {_kind_of(data)}")
        for name in data:
            if name != "title" and name not in SECTIONS:
                hint = did_you_mean(name, ("title", *SECTIONS))
                raise ConfigError(f"unknown section '{name}'{':' if hint else ''}{hint} "
                                  f"(allowed: title, {', '.join(SECTIONS)})")
        object.__setattr__(self, "title", _check_text("title", data["title"], TITLE)
                           if "title" in data else TITLE.default)
        for name, cls in SECTIONS.items():
            table = data.get(name, {})
            if name == "initial" and self.model.species == 2:
                table = InitialSection.mixture_table(table)
            object.__setattr__(self, name, cls.from_table(table, base_dir))
        self.check()

    def check(self) -> None:
        """The rules between sections (:attr:`RULES`)."""
        model, parameters = self.model, self.parameters
        if model.rolling != "bcre" and parameters.diffusion != 0.0:
            raise ConfigError(f"parameters.diffusion = {parameters.diffusion!r}: only used "
                              f"by model.rolling = 'bcre' (model.rolling is "
                              f"'{model.rolling}'); set it to 0 or use rolling = 'bcre'")
        if model.velocity == "equivalent" and parameters.beta_e == 0.0:
            raise ConfigError("parameters.beta_e = 0.0: must be > 0 with model.velocity = "
                              "'equivalent' (v = -(xi / beta_e) / (R + xi) [...])")
        self._check_species()
        self._check_dimensions()

    def _check_dimensions(self) -> None:
        """The rules of a line and those of a surface (:attr:`RULES`)."""
        boundary = self.boundary
        if not self.grid.surface:
            for section, keys in self.SURFACE_KEYS.items():
                for key in keys:
                    if getattr(getattr(self, section), key) is not None:
                        raise ConfigError(f"{section}.{key}: only on a surface (grid.cells = "
                                          f"[nx, ny]); grid.cells is {self.grid.cells}")
            if self.solver.preconditioner == "lines":
                raise ConfigError("solver.preconditioner = 'lines': only on a surface "
                                  "(grid.cells = [nx, ny]); a line's Jacobian is a band, "
                                  "which 'lu' (or auto) factorises exactly")
            if boundary.left == "outflow":
                raise ConfigError("boundary.left = 'outflow': on a line the left end is "
                                  "wall, inflow or periodic (outflow at x_min: surfaces only)")
            if boundary.right == "inflow":
                raise ConfigError("boundary.right = 'inflow': on a line the right end is "
                                  "outflow, wall or periodic (inflow at x_max: surfaces only)")
            if boundary.inflow_flux != 0.0 and boundary.left != "inflow":
                raise ConfigError(f"boundary.inflow_flux = {boundary.inflow_flux!r}: only "
                                  f"used with boundary.left = 'inflow' (boundary.left is "
                                  f"'{boundary.left}')")
            for section, names in (("initial", ("x",)), ("source", ("x", "t"))):
                for key in ("S", "h", "R", "r") if section == "initial" else ("R", "S"):
                    text = getattr(getattr(self, section), key)
                    if text is not None:        # y is a surface's: refused as before
                        compile_expression(text, key=f"{section}.{key}", variables=names)
            return
        if self.model.velocity in self.SURFACE_VELOCITY:
            raise ConfigError(f"model.velocity = '{self.model.velocity}': not on a surface "
                              f"(its 1-D formula gives a speed along +x, no direction); use "
                              f"constant (the vector (v, v_y)) or descent (v = -mu grad h)")
        if self.model.species != 1:
            raise ConfigError(f"model.species = {self.model.species}: a surface has one "
                              f"species (grid.cells = [nx, ny])")
        edges = [boundary.left, boundary.right, boundary.edge("bottom"), boundary.edge("top")]
        if boundary.inflow_flux != 0.0 and "inflow" not in edges:
            raise ConfigError(f"boundary.inflow_flux = {boundary.inflow_flux!r}: only used "
                              f"with an inflow edge (boundary.left/right/bottom/top = "
                              f"'inflow')")

    def _check_species(self) -> None:
        """The mixture's keys with one species, and one species' keys with a mixture."""
        if self.model.species == 1:
            for section, keys in self.MIXTURE_KEYS.items():
                for key in keys:
                    if getattr(getattr(self, section), key) is not None:
                        raise ConfigError(f"{section}.{key}: only with model.species = 2 "
                                          f"(a mixture; model.species is 1)")
            return
        for key in ("R", "S"):
            if getattr(self.source, key) is not None:
                raise ConfigError(f"source.{key}: not with model.species = 2 (a mixture "
                                  f"has the sources source.R1, source.R2)")
        self._check_species_lists()
        if self.model.rolling != "makse":
            for key in ("v_1", "v_2", "speeds"):
                if getattr(self.parameters, key) is not None:
                    raise ConfigError(f"parameters.{key}: only with model.rolling = 'makse' "
                                      f"(model.rolling is '{self.model.rolling}'; the "
                                      f"conservative mixture has one velocity)")
        if self.numerics.slope == "eno2":
            raise ConfigError("numerics.slope = 'eno2': not with model.species = 2 (the "
                              "mixture's exchange has the upwind and central slopes)")

    #: tolerance of the inflow's composition: its fractions sum to 1 within it
    COMPOSITION_TOLERANCE: ClassVar[float] = 1e-9

    def _check_species_lists(self) -> None:
        """A mixture's per-species lists: one entry (a row and a column for the angles)
        per species, and an inflow composition that sums to 1."""
        n = self.model.species
        for section, key, shape in (("parameters", "repose", f"{n} x {n}"),
                                    ("parameters", "speeds", f"{n}"),
                                    ("boundary", "inflow_fractions", f"{n}"),
                                    ("initial", "rolling", f"{n}"),
                                    ("initial", "static", f"{n}"),
                                    ("source", "rolling", f"{n}")):
            value = getattr(getattr(self, section), key)
            if value is not None and len(value) != n:
                raise ConfigError(f"{section}.{key}: has {len(value)} rows, model.species = "
                                  f"{n} needs {shape} entries" if key == "repose" else
                                  f"{section}.{key}: has {len(value)} "
                                  f"entr{'y' if len(value) == 1 else 'ies'}, model.species "
                                  f"= {n} needs {shape} (one per species)")
        fractions = self.boundary.inflow_fractions
        if fractions is not None and abs(sum(fractions) - 1.0) > self.COMPOSITION_TOLERANCE:
            raise ConfigError(f"boundary.inflow_fractions = {_show(list(fractions))}: the "
                              f"fractions must sum to 1 (they sum to {sum(fractions):.12g})")

    def __getitem__(self, section: str):
        """A section as a read-only mapping of its TOML keys (``"title"``: the string)."""
        if section not in ("title", *SECTIONS):
            raise KeyError(section)
        return self.title if section == "title" else MappingProxyType(
            getattr(self, section).to_dict())

    def get(self, dotted: str, default: Any = None) -> Any:
        """The value at a dotted TOML key such as ``"parameters.gamma"``, or ``default``."""
        value: Any = self.to_dict()
        for part in dotted.split("."):
            if not isinstance(value, dict) or part not in value:
                return default
            value = value[part]
        return value

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """A new config with dotted keys replaced, validated again.

        Giving one key of an exclusive pair removes the other: ``repose_angle_deg``
        replaces ``tan_theta_r`` (and back), ``initial.h`` replaces ``initial.S``,
        ``initial.r`` replaces ``initial.R``, ``initial.from`` replaces the initial
        expressions and an expression replaces ``initial.from``. ``model.species``
        replaces the keys of the other number of species (:meth:`_drop_species_keys`):
        ``--set model.species=2`` turns any config into a mixture of its defaults.
        """
        data, keys = self.to_dict(), {}
        for dotted in overrides:
            if not isinstance(dotted, str):
                raise ConfigError(f"override key {dotted!r}: must be a dotted string")
            section, *key = dotted.split(".")
            keys[dotted] = (section, *key)
            if keys[dotted] != ("title",) and not (len(key) == 1 and section and key[0]):
                dotted_keys = {k: f"{name}.{k}" for name, cls in reversed(SECTIONS.items())
                               for k in cls.key_fields()} | {"title": "title"}
                close = _closest(dotted, dotted_keys) if not key else None
                hint = f" did you mean '{dotted_keys[close]}'?" if close else ""
                raise ConfigError(f"unknown key '{dotted}':{hint} expected 'section.key' or "
                                  f"'title'")
            if key and section not in SECTIONS:
                hint = did_you_mean(section, SECTIONS)
                raise ConfigError(f"unknown section '{section}' in '{dotted}'"
                                  f"{':' if hint else ''}{hint} (allowed: title, "
                                  f"{', '.join(SECTIONS)})")
        given = set(keys.values())
        for section, *key in given:
            for pair in SECTIONS[section].PAIRS if key else ():
                for other in pair[:2] if key[0] in pair[:2] else ():
                    if (section, other) not in given:
                        data[section].pop(other, None)
        if ("model", "species") in given:
            self._drop_species_keys(data, given)
        for dotted, (section, *key) in keys.items():
            (data[section] if key else data)[key[0] if key else "title"] = overrides[dotted]
        return Config(data)

    def _drop_species_keys(self, data: dict, given: set) -> None:
        """A change of ``model.species`` by an override drops the keys that are the other
        number of species' own (the exchange law, which has a default for each; a
        mixture's keys, or one species' initial ``R``, ``r``), unless they are given."""
        keep = lambda section, key: (section, key) in given        # noqa: E731
        if not keep("model", "exchange"):
            data["model"].pop("exchange", None)
        for section, keys in self.MIXTURE_KEYS.items():
            for key in keys:
                if not keep(section, key):
                    data[section].pop(key, None)
        for key in ("R", "r"):
            if not keep("initial", key):
                data["initial"].pop(key, None)

    def to_dict(self) -> dict:
        """The resolved config as a new nested dict of TOML keys (what ``to_toml`` writes)."""
        return {"title": self.title,
                **{name: getattr(self, name).to_dict() for name in SECTIONS}}

    def to_toml(self) -> str:
        """TOML text that :func:`load_config` reads back to an equal ``Config``."""
        lines = [f"title = {toml_value(self.title)}"]
        for name, table in self.to_dict().items():
            if name != "title":
                lines += ["", f"[{name}]", *(f"{key} = {toml_value(value)}"
                                             for key, value in table.items())]
        return "\n".join(lines) + "\n"


DEFAULTS: dict = Config().to_dict()
"""The default config, fully resolved (a copy: changing it changes nothing)."""


# --------------------------------------------------------------------------------------
# TOML writing
# --------------------------------------------------------------------------------------
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def toml_value(value: Any) -> str:
    """``value`` (a bool, int, finite float, str or a list of them) as TOML text that
    :mod:`tomllib` reads back to an equal value; ``TypeError`` for anything else."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # finite (validated); repr round-trips exactly
    if isinstance(value, str):
        return '"' + "".join(
            _ESCAPES.get(char) or (f"\\u{ord(char):04X}" if ord(char) < 0x20
                                   or ord(char) == 0x7F else char)
            for char in value) + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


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


def _load_example(name: str) -> Config:
    """The bundled example ``name``: ``bcre_mol/examples/<name>.toml``, found through
    :mod:`importlib.resources` (this module does not import :mod:`bcre_mol.examples`)."""
    folder = resources.files("bcre_mol") / "examples"
    if not (folder / f"{name}.toml").is_file():
        names = sorted(entry.name[:-5] for entry in folder.iterdir()
                       if entry.name.endswith(".toml"))
        hint = did_you_mean(name, names)
        raise ConfigError(f"config file '{name}' not found, nor a bundled example of that "
                          f"name{':' if hint else ''}{hint} (examples: {', '.join(names)})")
    text = (folder / f"{name}.toml").read_text(encoding="utf-8")
    return Config(_parse_toml(text, f"example '{name}'"))


def _load_file(path: str | os.PathLike) -> Config:
    shown = os.fspath(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"config file '{shown}' not found") from None
    except IsADirectoryError:
        raise ConfigError(f"config file '{shown}' is a directory") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file '{shown}': not UTF-8 text ({exc.reason})") from None
    except OSError as exc:
        raise ConfigError(f"config file '{shown}': cannot read it "
                          f"({exc.strerror or _one_line(exc)})") from None
    raw = _parse_toml(text, f"config file '{shown}'")
    return Config(raw, base_dir=os.path.dirname(os.path.abspath(shown)))


def load_config(source: str | os.PathLike | Mapping | Config | None = None) -> Config:
    """Read a config.

    ``None`` or ``""``: the defaults. A :class:`Config`: itself. A mapping: validated.
    An ``os.PathLike``: the file. A ``str``: TOML text if it contains a newline or
    ``=``, else a file path, or when no such file exists the name of a bundled example
    (``"avalanche"``, ``"fig4-front"``: ``bcre-mol examples``). A relative
    ``initial.from`` is taken from the config file's folder (from the current folder for
    text, mappings and examples).
    """
    if source is None:
        return Config()
    if isinstance(source, Config):
        return source
    if isinstance(source, os.PathLike):
        return _load_file(source)
    if isinstance(source, str):
        if not source.strip():
            return Config()
        if "\n" in source or "=" in source:
            return Config(_parse_toml(source, "config"))
        if re.fullmatch(r"[\w-]+", source) and not os.path.exists(source):
            return _load_example(source)
        return _load_file(source)
    if isinstance(source, Mapping):
        return Config(source)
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
    left. ``slug("avalanche on a heap")`` is ``"avalanche-on-a-heap"`` (the default output
    names of ``bcre-mol run`` and the studies)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.") or "bcre-mol"
