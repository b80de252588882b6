"""The config's documents, written from its schema (the sections of :mod:`bcre_mol.config.schema`):
the reference ``docs/config.md`` (:func:`reference_markdown`) and a JSON Schema (draft
2020-12, :func:`json_schema`) that editors use to complete and check a TOML config.

``python -m bcre_mol.config.docs -o docs/config.md`` regenerates the reference (without
``-o`` it goes to standard output; ``--check FILE`` exits 1 when ``FILE`` differs from what
the schema gives, a stale reference). ``bcre-mol schema -o bcre-mol.schema.json`` writes
the JSON Schema.
"""
from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from pathlib import Path
from typing import Any, Mapping

from bcre_mol.config.schema import FIELDS, SECTIONS, TITLE, Config, Field, toml_value
from bcre_mol.config.expressions import ALLOWED_CONSTANTS, ALLOWED_FUNCTIONS, MAX_LENGTH

__all__ = ["json_schema", "reference_markdown", "main"]

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def _intro(section: str) -> str:
    """The first paragraph of a section's docstring, as markdown, without its name."""
    text = " ".join(SECTIONS[section].__doc__.split("\n\n")[0].split())
    text = re.sub(r":\w+:`([^`]+)`", r"`\1`", text).replace("``", "`")
    text = re.sub(r"^`\[\w+\]`: ", "", text)
    return text[:1].upper() + text[1:]


def _pairs(section: str) -> list[tuple[str, str, str]]:
    return list(SECTIONS[section].PAIRS) if section in SECTIONS else []


# --------------------------------------------------------------------------------------
# the reference (docs/config.md)
# --------------------------------------------------------------------------------------
_KIND_NAMES = {"float": "number", "int": "integer", "choice": "string",
               "outputs": "integer or list", "expression": "string", "path": "string",
               "text": "string", "cells": "integer or list", "table": "string",
               "numbers": "list", "matrix": "list of lists", "expressions": "list"}


def _allowed_text(field: Field) -> str:
    """What values a field admits, for the reference."""
    if field.kind == "choice":
        return ", ".join(f"`{choice}`" for choice in field.choices)
    if field.kind == "outputs":
        return "integer >= 2, or strictly increasing times <= t_end"
    if field.kind == "expression":
        return "expression of " + " and ".join(field.variables)
    if field.kind == "expressions":
        return "an expression of " + " and ".join(field.variables) + " per species"
    if field.kind == "path":
        return "a file path"
    if field.kind == "cells":
        return f"integer >= {field.lower:g}, or [nx, ny] with each >= {field.lower:g} (a surface)"
    if field.kind == "table":
        return "boolean or numeric expression of " + " and ".join(field.variables)
    if field.kind == "text":
        return "non-empty"
    if field.kind in ("numbers", "matrix"):
        shape = "a number per species" if field.kind == "numbers" else (
            "a row of numbers per species, as many as the rows")
        return f"{shape}, each {_number_range(dataclasses.replace(field, kind='float'))}"
    return _number_range(field)


def _number_range(field: Field) -> str:
    """The range of a number field's values, for the reference."""
    if field.lower is None and field.upper is None:
        return f"any finite {_KIND_NAMES.get(field.kind, field.kind)}"
    if field.lower is not None and field.upper is not None:
        return (f"{'(' if field.lower_open else '['}{field.lower:g}, "
                f"{field.upper:g}{')' if field.upper_open else ']'}")
    if field.lower is not None:
        return f"{'>' if field.lower_open else '>='} {field.lower:g}"
    return f"{'<' if field.upper_open else '<='} {field.upper:g}"


def _cell(text: str) -> str:
    """Text for one markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _row(key: str, field: Field) -> str:
    default = "none (optional)" if field.default is None else f"`{toml_value(field.default)}`"
    cells = (f"`{key}`", _KIND_NAMES.get(field.kind, field.kind), default,
             _allowed_text(field), field.doc)
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def reference_markdown(fields: Mapping[str, Mapping[str, Field]] | None = None) -> str:
    """The config reference, ``docs/config.md``: every key of every section with its type,
    default, allowed values and meaning, and the rules between keys, from
    :data:`bcre_mol.config.schema.FIELDS` (``fields``, for tests: the same layout)."""
    fields = FIELDS if fields is None else fields
    for section in fields:
        if section not in SECTIONS:
            raise ValueError(f"reference_markdown: section [{section}] is not a section of "
                             f"the config")
    header = "| key | type | default | allowed | meaning |\n|---|---|---|---|---|"
    lines = [
        "# Config reference",
        "",
        "<!-- generated from the schema in bcre_mol/config/schema.py by",
        "     `python -m bcre_mol.config.docs -o docs/config.md`: edit the schema, not this file -->",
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
        "`bcre-mol schema -o bcre-mol.schema.json` writes the same schema as a JSON Schema "
        "(draft 2020-12); with `#:schema ./bcre-mol.schema.json` as the first line of a "
        "config, editors with a TOML language server (Taplo, Even Better TOML) complete the "
        "keys and check the values as you type. It holds the types, defaults, allowed "
        "values, limits and most rules between keys; bcre-mol itself also checks what JSON "
        "cannot say: finite numbers, whole integers (`cells = 10.0` is refused), the "
        "expressions, and the rules marked (*) below.",
        "",
        "## title",
        "",
        header,
        _row("title", TITLE),
    ]
    for section, cls in SECTIONS.items():
        lines += ["", f"## [{section}]", "", _intro(section), "", header]
        lines += [_row(f"{section}.{key}", field)
                  for key, field in fields.get(section, {}).items()]
    lines += ["", "## Rules between keys", ""]
    for section, cls in SECTIONS.items():
        excluded: dict[tuple[str, str], list[str]] = {}   # (key, why) -> the keys it excludes
        for a, b, why in _pairs(section):
            excluded.setdefault((a, why), []).append(f"`{section}.{b}`")
        for (a, why), others in excluded.items():
            lines.append(f"- `{section}.{a}` and {others[0]}: at most one of the two ({why})."
                         if len(others) == 1 else
                         f"- `{section}.{a}` with none of {', '.join(others)} ({why}).")
        lines += [f"- {rule}" + ("" if section in _RULE_SCHEMAS else " (*)")
                  for rule in cls.RULES]
    lines += [f"- {rule}" for rule in Config.RULES]
    lines += ["", "(*) checked by bcre-mol only: the JSON Schema cannot state it."]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------
# the JSON Schema
# --------------------------------------------------------------------------------------
_NOT_BLANK = "\\S"      # a character other than white space


def _property(field: Field) -> dict[str, Any]:
    """The JSON Schema of one key."""
    if field.kind == "float":
        schema: dict[str, Any] = {"type": "number"}
        if field.lower is not None:
            schema["exclusiveMinimum" if field.lower_open else "minimum"] = field.lower
        if field.upper is not None:
            schema["exclusiveMaximum" if field.upper_open else "maximum"] = field.upper
    elif field.kind == "int":
        schema = {"type": "integer"}
        if field.lower is not None:
            schema["minimum"] = int(field.lower)
        if field.upper is not None:
            schema["maximum"] = int(field.upper)
    elif field.kind == "choice":
        schema = {"type": "string", "enum": list(field.choices)}
    elif field.kind == "outputs":
        schema = {"oneOf": [{"type": "integer", "minimum": 2},
                            {"type": "array", "items": {"type": "number"}, "minItems": 1,
                             "uniqueItems": True}]}
    elif field.kind == "expression":
        schema = {"type": ["string", "number"], "pattern": _NOT_BLANK,
                  "maxLength": MAX_LENGTH}
    elif field.kind == "expressions":
        schema = {"type": "array", "minItems": 1,
                  "items": {"type": ["string", "number"], "pattern": _NOT_BLANK,
                            "maxLength": MAX_LENGTH}}
    elif field.kind == "path":
        schema = {"type": "string", "pattern": _NOT_BLANK}
    elif field.kind == "cells":
        low = int(field.lower)
        schema = {"oneOf": [{"type": "integer", "minimum": low},
                            {"type": "array", "items": {"type": "integer", "minimum": low},
                             "minItems": 2, "maxItems": 2}]}
    elif field.kind == "table":
        schema = {"type": "string", "pattern": _NOT_BLANK, "maxLength": MAX_LENGTH}
    elif field.kind == "text":
        schema = {"type": "string", "pattern": _NOT_BLANK, "not": {"pattern": "\\u0000"}}
    elif field.kind in ("numbers", "matrix"):
        number = _property(dataclasses.replace(field, kind="float", doc="", default=None))
        number.pop("description")
        schema = {"type": "array", "minItems": 1, "items": number}
        if field.kind == "matrix":      # square: checked where the config is read
            schema["items"] = {"type": "array", "minItems": 1, "items": number}
    else:
        raise ValueError(f"json_schema: no JSON Schema for fields of kind {field.kind!r}")
    schema["description"] = field.doc
    if field.default is not None:
        schema["default"] = field.default
    return schema


def _given(key: str, value: Any) -> dict[str, Any]:
    """A condition: ``key`` is given and equals ``value``."""
    return {"properties": {key: {"const": value}}, "required": [key]}


def _then(key: str, schema: dict[str, Any]) -> dict[str, Any]:
    return {"properties": {key: schema}}


def _sized(kind: str, n: int) -> dict[str, Any]:
    """A per-species list of ``n`` entries (``matrix``: of ``n`` rows of ``n``)."""
    size = {"minItems": n, "maxItems": n}
    return {**size, "items": size} if kind == "matrix" else size


def _none_of(keys) -> dict[str, Any]:
    """A condition on a table: none of ``keys`` is given."""
    return {"not": {"anyOf": [{"required": [key]} for key in keys]}}


#: the rules of the sections' ``check()`` methods, as JSON Schema (the sections missing
#: here have rules JSON cannot state: they are marked in the reference)
_RULE_SCHEMAS: dict[str, list[dict[str, Any]]] = {
    "boundary": [
        {"if": _given("left", "periodic"), "then": _given("right", "periodic")},
        {"if": _given("right", "periodic"), "then": _given("left", "periodic")},
    ],
    "solver": [
        {"if": _given("method", "adams"), "then": _then("max_order", {"maximum": 12}),
         "else": _then("max_order", {"maximum": 5})},
        {"if": {"properties": {"preconditioner": {"enum": ["lines", "lu"]}},
                "required": ["preconditioner"]},
         "then": _then("linear_solver", {"enum": ["gmres", "auto"]})},
        # an explicit method takes none of CVODE's options but at their defaults (auto
        # takes them for its BDF parts; that an explicit one needs sundials4py depends on
        # the Python, not on the file: not stated here)
        {"if": {"properties": {"method": {"enum": list(SECTIONS["solver"].EXPLICIT)}},
                "required": ["method"]},
         "then": {"allOf": [
             {"properties": {key: {"const": default}
                             for key, default in SECTIONS["solver"].IMPLICIT_ONLY.items()
                             if default is not None}},
             _none_of([key for key, default in SECTIONS["solver"].IMPLICIT_ONLY.items()
                       if default is None])]}},
    ],
    "model": [
        {"if": {"not": _given("species", 2)},
         "then": {"properties": {"rolling": {"not": {"const": "makse"}},
                                 "exchange": {"not": {"const": "capture"}}}}},
        {"if": _given("species", 2),
         "then": {"properties": {"rolling": {"not": {"const": "bcre"}},
                                 "exchange": {"const": "capture"}}}},
        {"if": {"allOf": [_given("species", 2), _given("rolling", "makse")]},
         "then": _then("velocity", {"const": "constant"})},
    ],
    "initial": [{"dependentRequired": {"S1": ["S2"], "S2": ["S1"]}}],
}


_MIXTURE = {"properties": {"model": _given("species", 2)}, "required": ["model"]}
_SURFACE = {"properties": {"grid": {"properties": {"cells": {"type": "array"}},
                                    "required": ["cells"]}}, "required": ["grid"]}
_MAKSE = {"properties": {"model": _given("rolling", "makse")}, "required": ["model"]}
#: the rules of :meth:`Config.check` (between sections)
_CONFIG_RULES: list[dict[str, Any]] = [
    {"if": {"not": {"properties": {"model": _given("rolling", "bcre")},
                    "required": ["model"]}},
     "then": _then("parameters", _then("diffusion", {"const": 0}))},
    {"if": {"properties": {"model": _given("velocity", "equivalent")}, "required": ["model"]},
     "then": _then("parameters", _then("beta_e", {"exclusiveMinimum": 0}))},
    # a mixture's keys only with model.species = 2, one species' keys only without it
    {"if": {"not": _MIXTURE},
     "then": {"properties": {section: _none_of(keys)
                             for section, keys in Config.MIXTURE_KEYS.items()}}},
    {"if": _MIXTURE,
     "then": {"properties": {"initial": _none_of(("R", "r")),
                             "source": _none_of(("R", "S"))}}},
    {"if": {"allOf": [_MIXTURE, {"not": _MAKSE}]},
     "then": _then("parameters", _none_of(("v_1", "v_2", "speeds")))},
    # the per-species lists: an entry per species (the angles: a row and a column)
    *({"if": {"properties": {"model": _given("species", n)}, "required": ["model"]},
       "then": {"properties": {section: {"properties": {
           key: _sized(FIELDS[section][key].kind, n) for key in keys
           if FIELDS[section][key].kind in ("numbers", "matrix", "expressions")}}
           for section, keys in Config.MIXTURE_KEYS.items()}}}
      for n in range(2, int(FIELDS["model"]["species"].upper) + 1)),
    # a line: no surface keys, its own edges; a surface: the laws with a direction
    {"if": {"not": _SURFACE},
     "then": {"properties": {
         "grid": _none_of(("y_min", "y_max", "table")),
         "boundary": {"allOf": [
             _none_of(Config.SURFACE_KEYS["boundary"]),
             {"properties": {"left": {"not": {"const": "outflow"}},
                             "right": {"not": {"const": "inflow"}}}},
             {"if": {"not": _given("left", "inflow")},
              "then": _then("inflow_flux", {"const": 0})}]},
         "solver": _then("preconditioner", {"not": {"const": "lines"}})}}},
    {"if": _SURFACE,
     "then": {"properties": {
         "model": {"properties": {"velocity": {"not": {"enum": list(Config.SURFACE_VELOCITY)}},
                                  "species": {"const": 1}}},
         "boundary": {"allOf": [
             {"if": _given("bottom", "periodic"), "then": _given("top", "periodic")},
             {"if": _given("top", "periodic"), "then": _given("bottom", "periodic")}]}}}},
]


def json_schema() -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of a config file: every section and key with its type,
    default, allowed values, limits and meaning, ``additionalProperties: false``
    everywhere, the exclusive pairs (``not`` both ``required``) and the rules between keys
    that JSON can state. A config that bcre-mol accepts is valid against it."""
    properties: dict[str, Any] = {"title": _property(TITLE)}
    for section, cls in SECTIONS.items():
        rules = [{"not": {"required": [a, b]}} for a, b, _ in _pairs(section)]
        properties[section] = {
            "type": "object", "description": _intro(section),
            "properties": {key: _property(field) for key, field in FIELDS[section].items()},
            "additionalProperties": False,
            **({"allOf": rules + _RULE_SCHEMAS.get(section, [])}
               if rules or section in _RULE_SCHEMAS else {})}
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "title": "bcre-mol config",
        "description": "A bcre-mol run (TOML). Every key has a default; unknown keys are "
                       "errors. Numbers must be finite. The full reference is "
                       "docs/config.md of bcre-mol.",
        "type": "object",
        "properties": properties,
        "additionalProperties": False,
        "allOf": _CONFIG_RULES,
    }


# --------------------------------------------------------------------------------------
# python -m bcre_mol.config.docs
# --------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    """``python -m bcre_mol.config.docs [-o FILE | --check FILE]``: write the config
    reference (:func:`reference_markdown`) to ``FILE`` or to standard output, or, with
    ``--check``, return 1 (and say so on stderr) when ``FILE`` is not up to date; else 0."""
    parser = argparse.ArgumentParser(prog="python -m bcre_mol.config.docs",
                                     description="write the config reference (markdown)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-o", "--output", help="file to write (default: standard output)")
    group.add_argument("--check", metavar="FILE", help="exit 1 if FILE is not up to date")
    args = parser.parse_args(argv)
    text = reference_markdown()
    if args.check:
        path = Path(args.check)
        current = path.read_text(encoding="utf-8") if path.is_file() else None
        if current != text:
            print(f"{path} is stale: run python -m bcre_mol.config.docs -o {path}",
                  file=sys.stderr)
            return 1
        return 0
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
