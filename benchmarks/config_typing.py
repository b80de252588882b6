"""Typed config sections: frozen dataclasses (``bcre_mol.config.schema``) against pydantic v2 models,
side by side in one run.

    pip install -e .[benchmarks]                  # pydantic (imported by this script only)
    python benchmarks/config_typing.py            # --repeats N, --json FILE

Both designs are built from the same field table (``bcre_mol.config.schema.FIELDS``) and check the
same things: types (an integer is a number, a float is never an integer, a boolean is
neither), ranges, finiteness, choices, unknown keys, the exclusive pairs, the expressions
(with the same ``compile_expression``) and the rules between keys. The pydantic models are
the ones :func:`pydantic_models` builds (strict, ``extra="forbid"``, frozen), with
:func:`translate` turning pydantic's error into bcre-mol's one-line message. Measured:

- import: the best wall time of a fresh ``python`` that imports ``bcre_mol.config.schema`` (and,
  for pydantic, imports pydantic and builds the models), the variants interleaved; once
  with the package's ``__init__`` (today it imports the whole solver, xarray, numba) and
  once without it (the config module by itself, as a light command line would import
  it); and the cumulative import times of ``python -X importtime``;
- validate: one config (each bundled example, and the defaults) from its parsed TOML to a
  typed object, best of ``--repeats`` batches, in this process;
- messages: each design's message for a set of bad configs, with or without translation;
- lines: the source lines of each design's machinery (the field table is shared).

Wall times on a shared machine carry its load: the ratios, measured one after the other in
the same run, are the figures that count. Nothing here is asserted; ``tests`` check only that
the two designs give the same verdicts.
"""
from __future__ import annotations

import argparse
import inspect
import json
import os
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# --------------------------------------------------------------------------------------
# the pydantic design, from the same field table
# --------------------------------------------------------------------------------------
def pydantic_models():
    """``{section: model}`` and the config model, built from ``bcre_mol.config.schema.FIELDS``."""
    from types import SimpleNamespace
    from typing import Annotated, Literal, Optional, Union

    from pydantic import AfterValidator, BaseModel, ConfigDict, create_model, model_validator
    from pydantic import Field as PydanticField

    from bcre_mol.config.schema import FIELDS, SECTIONS, TITLE, ConfigError
    from bcre_mol.config.expressions import compile_expression

    strict = ConfigDict(strict=True, extra="forbid", frozen=True)

    def annotation(dotted: str, field):
        limits = {("gt" if field.lower_open else "ge"): field.lower} if field.lower is not None \
            else {}
        if field.upper is not None:
            limits["lt" if field.upper_open else "le"] = field.upper
        if field.kind == "float":
            return Annotated[float, PydanticField(allow_inf_nan=False, **limits)]
        if field.kind == "int":
            return Annotated[int, PydanticField(**limits)]
        if field.kind == "choice":
            return Literal[field.choices]
        if field.kind == "outputs":
            def increasing(times):
                if any(not b > a for a, b in zip(times, times[1:])):
                    raise ValueError("the output times must be strictly increasing")
                return tuple(times)
            return Union[Annotated[int, PydanticField(ge=2)], Annotated[
                list[Annotated[float, PydanticField(allow_inf_nan=False)]],
                PydanticField(min_length=1), AfterValidator(increasing)]]
        if field.kind == "cells":                 # n cells on a line, [nx, ny] on a surface
            size = Annotated[int, PydanticField(**limits)]
            return Annotated[Union[size, Annotated[list[size], PydanticField(
                min_length=2, max_length=2)]], AfterValidator(
                    lambda v: tuple(v) if isinstance(v, list) else v)]
        if field.kind == "table":
            return Annotated[str, AfterValidator(
                lambda v, k=dotted: compile_expression(v, key=k, variables=("x", "y")).text)]
        if field.kind == "expression":
            return Annotated[Union[str, int, float], AfterValidator(
                lambda v, k=dotted, f=field: compile_expression(
                    v, key=k, variables=f.variables).text)]
        if field.kind == "path":
            return Annotated[str, PydanticField(pattern=r"\S"), AfterValidator(
                lambda v: os.path.normpath(os.path.join(os.getcwd(), os.path.expanduser(v))))]
        return Annotated[str, PydanticField(pattern=r"\S")]

    def section_model(name: str, cls):
        fields = {key: (Optional[annotation(f"{name}.{key}", field)], field.default
                        if field.default is not None and not any(key in p[:2]
                                                                for p in cls.PAIRS)
                        else None)
                  for key, field in FIELDS[name].items()}
        fields = {("from_" if key == "from" else key): spec for key, spec in fields.items()}

        def before(cls_, data):          # the exclusive pairs and repose_angle_deg
            if isinstance(data, dict):
                data = {("from_" if k == "from" else k): v for k, v in data.items()}
                for a, b, why in cls.PAIRS:
                    a, b = ("from_" if a == "from" else a), ("from_" if b == "from" else b)
                    if data.get(a) is not None and data.get(b) is not None:
                        raise ValueError(f"{name}.{a} and {name}.{b}: give at most one of "
                                         f"the two ({why})")
                if data.get("repose_angle_deg") is not None:
                    import math
                    angle = data.pop("repose_angle_deg")
                    if isinstance(angle, (int, float)) and not isinstance(angle, bool) \
                            and 0 <= angle < 90:
                        data["tan_theta_r"] = math.tan(math.radians(angle))
                    else:
                        data["repose_angle_deg"] = angle
            return data

        def after(self):                 # the pairs' defaults and the section's rules
            values = {k: getattr(self, "from_" if k == "from" else k)
                      for k in FIELDS[name]}
            for key, field in FIELDS[name].items():
                if values[key] is None and field.default is not None:
                    if not any(key in p[:2] and any(values[o] is not None for o in p[:2])
                               for p in cls.PAIRS):
                        object.__setattr__(self, key, field.default)
                        values[key] = field.default
            # the same rule code as the dataclasses', on an instance of the section class
            # whose fields are set without its validation (its properties and helpers work)
            plain = object.__new__(cls)
            for key, value in values.items():
                object.__setattr__(plain, cls.ATTRIBUTE.get(key, key) if hasattr(
                    cls, "ATTRIBUTE") else ("restart" if key == "from" else key), value)
            cls.check(plain)
            return self

        return create_model(
            f"{cls.__name__}Model", __config__=strict,
            __validators__={"before": model_validator(mode="before")(classmethod(before)),
                            "after": model_validator(mode="after")(after)},
            **fields)

    models = {name: section_model(name, cls) for name, cls in SECTIONS.items()}

    def config_after(self):
        model, parameters = self.model, self.parameters
        if model.rolling != "bcre" and parameters.diffusion != 0.0:
            raise ConfigError(f"parameters.diffusion = {parameters.diffusion!r}: only used "
                              f"by model.rolling = 'bcre'")
        if model.velocity == "equivalent" and parameters.beta_e == 0.0:
            raise ConfigError("parameters.beta_e = 0.0: must be > 0 with model.velocity = "
                              "'equivalent'")
        return self

    config = create_model(
        "ConfigModel", __config__=strict,
        __validators__={"after": model_validator(mode="after")(config_after)},
        title=(Annotated[str, PydanticField(pattern=r"\S")], TITLE.default),
        **{name: (model, model()) for name, model in models.items()})
    return models, config


_PYDANTIC_KINDS = {"int_type": "an integer", "float_type": "a number", "string_type": "a string",
                   "bool_type": "a boolean", "list_type": "a list"}


def translate(exc, models) -> str:
    """bcre-mol's one-line message for a pydantic ``ValidationError`` (its first error)."""
    error = exc.errors()[0]
    loc = [str(p) for p in error["loc"] if isinstance(p, str)
           and not re.match(r"(int|list|str|float)\b|constrained|function", p)]
    loc = ["from" if p == "from_" else p for p in loc]
    dotted, kind, value = ".".join(loc), error["type"], error.get("input")
    ctx = error.get("ctx", {})
    from bcre_mol.config.schema import did_you_mean    # (the same hint as the dataclasses')
    if kind == "extra_forbidden":
        if len(loc) == 1:
            hint = did_you_mean(loc[0], ("title", *models))
            return (f"unknown section '{dotted}'{':' if hint else ''}{hint} (allowed: title, "
                    f"{', '.join(models)})")
        allowed = ["from" if k == "from_" else k for k in models[loc[0]].model_fields]
        hint = did_you_mean(loc[-1], allowed)
        return (f"unknown key '{dotted}'{':' if hint else ''}{hint} (allowed in [{loc[0]}]: "
                f"{', '.join(allowed)})")
    if kind == "value_error":
        return " ".join(str(ctx.get("error", error["msg"])).split())
    if kind == "literal_error":
        choices = re.findall(r"'([^']*)'", ctx["expected"])
        hint = did_you_mean(value, choices)
        return (f"{dotted} = {value!r}:{hint} (must be one of {', '.join(choices)})" if hint
                else f"{dotted} = {value!r}: must be one of {', '.join(choices)}")
    bounds = {"greater_than_equal": (">=", "ge"), "greater_than": (">", "gt"),
              "less_than_equal": ("<=", "le"), "less_than": ("<", "lt")}
    if kind in bounds:
        sign, key = bounds[kind]
        return f"{dotted} = {value!r}: must be {sign} {ctx[key]:g}"
    if kind == "finite_number":
        return f"{dotted} = {value!r}: must be a finite number"
    if kind in _PYDANTIC_KINDS or kind.endswith("_type"):
        return (f"{dotted} = {value!r}: must be {_PYDANTIC_KINDS.get(kind, kind)}, "
                f"not {type(value).__name__}")
    return f"{dotted}: {error['msg']}"


# --------------------------------------------------------------------------------------
# measurements
# --------------------------------------------------------------------------------------
def _best(fn, repeats: int, number: int = 1) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


#: the processes timed for import: ``(design, alone)``; ``alone``: the package's
#: ``__init__`` (which imports the whole solver, xarray and numba) is not run, so that
#: ``bcre_mol.config.schema`` is measured by itself, as a light command line would import it
VARIANTS = [("python", False), ("dataclass", False), ("pydantic", False),
            ("dataclass", True), ("pydantic", True)]


def _child(design: str, alone: bool) -> None:
    """The process timed for import: import the config, and build pydantic's models."""
    if design == "python":
        return
    if alone:
        import types
        package = types.ModuleType("bcre_mol")
        package.__path__ = [os.path.join(ROOT, "bcre_mol")]
        sys.modules["bcre_mol"] = package
    import bcre_mol.config.schema  # noqa: F401
    if design == "pydantic":
        t0 = time.perf_counter()
        import pydantic.main  # noqa: F401
        t1 = time.perf_counter()
        pydantic_models()
        print(json.dumps({"import pydantic": t1 - t0, "first build": time.perf_counter() - t1}))


def _walls(repeats: int) -> dict[tuple[str, bool], float]:
    """Best wall time of a fresh interpreter for each variant, the variants interleaved
    (each round runs every one, in turn) so that a change of load hits them alike."""
    best = {variant: float("inf") for variant in VARIANTS}
    inside = {}                 # pydantic's import and first build, timed in the child
    for _ in range(repeats):
        for design, alone in VARIANTS:
            argv = [sys.executable, os.path.abspath(__file__), "--child", design]
            t0 = time.perf_counter()
            out = subprocess.run(argv + (["--alone"] if alone else []), check=True,
                                 capture_output=True, text=True).stdout
            best[design, alone] = min(best[design, alone], time.perf_counter() - t0)
            for name, t in (json.loads(out) if out.strip() else {}).items():
                inside[name] = min(inside.get(name, t), t)
    return best, inside


def _importtime(code: str, repeats: int) -> dict[str, float]:
    """The smallest cumulative import time (s) of each module over ``repeats`` runs."""
    best: dict[str, float] = {}
    for _ in range(repeats):
        err = subprocess.run([sys.executable, "-X", "importtime", "-c", code],
                             capture_output=True, text=True, check=True).stderr
        for line in err.splitlines():
            match = re.match(r"import time:\s+\d+ \|\s+(\d+) \|\s+(\S+)", line)
            if match:
                name, cumulative = match.group(2), int(match.group(1)) * 1e-6
                best[name] = min(best.get(name, cumulative), cumulative)
    return best


def _build_time(repeats: int) -> float:
    """Best time to build the pydantic models once pydantic is imported."""
    import pydantic.main  # noqa: F401
    return _best(pydantic_models, repeats)


BAD = [
    "[grid]\ncellz = 10",
    "[gird]\ncells = 10",
    "[grid]\ncells = 10.0",
    '[model]\nexchange = "foo"',
    "[parameters]\nxi = 0.0",
    "[parameters]\ngamma = true",
    "[parameters]\nkappa = inf",
    "[parameters]\ntan_theta_r = 0.5\nrepose_angle_deg = 20",
    "[parameters]\nalpha = 0.5",
    '[initial]\nR = "os"',
    '[boundary]\nleft = "periodic"',
    "[time]\noutputs = [0.0, 2.0, 1.0]",
]


def _messages(models, config_model) -> list[dict]:
    import tomllib

    from pydantic import ValidationError

    from bcre_mol.config.schema import ConfigError, load_config
    rows = []
    for text in BAD:
        raw = tomllib.loads(text)
        try:
            load_config(raw)
            ours = None
        except ConfigError as exc:
            ours = str(exc)
        try:
            config_model.model_validate(raw)
            default = translated = None
        except ValidationError as exc:
            default, translated = str(exc), translate(exc, models)
        rows.append({"config": text.replace("\n", "; "), "dataclass": ours,
                     "pydantic": default, "pydantic translated": translated})
    return rows


def _code_lines(source: str) -> int:
    """Lines of ``source`` that are neither blank nor comments nor docstrings."""
    source = re.sub(r'"""(?:.|\n)*?"""', '""', source)
    return sum(1 for line in source.splitlines()
               if line.strip() and not line.strip().startswith("#"))


def _machinery(config) -> str:
    """The source of the dataclass design's machinery: ``bcre_mol/config/schema.py`` from
    :class:`Field` (its checks, :class:`Section`) up to the first section."""
    lines = inspect.getsource(config).splitlines(keepends=True)
    first = inspect.getsourcelines(config.Field)[1]            # (its decorator's line)
    last = inspect.getsourcelines(config.GridSection)[1]
    return "".join(lines[first - 1:last - 1])


def measure(repeats: int) -> dict:
    import tomllib

    from bcre_mol.config import schema as config
    from bcre_mol.config.schema import Config
    from bcre_mol.examples import example_text, list_examples

    models, config_model = pydantic_models()
    raws = {name: tomllib.loads(example_text(name)) for name in list_examples()}
    raws["defaults"] = {}
    validate = {}
    for name, raw in raws.items():
        ours = Config(raw)
        theirs = config_model.model_validate(raw)
        assert theirs.grid.cells == ours.grid.cells and theirs.title == ours.title, name
        dataclass_s = _best(lambda: Config(raw), repeats, number=50)
        pydantic_s = _best(lambda: config_model.model_validate(raw), repeats, number=50)
        validate[name] = {"dataclass_us": dataclass_s * 1e6, "pydantic_us": pydantic_s * 1e6,
                          "pydantic / dataclass": pydantic_s / dataclass_s}

    walls, inside = _walls(repeats)
    wall = {("alone" if alone else "package") + f" {design}": t
            for (design, alone), t in walls.items()}
    for where in ("package", "alone"):
        wall[f"{where} pydantic / dataclass"] = (wall[f"{where} pydantic"]
                                                 / wall[f"{where} dataclass"])
        wall[f"{where} pydantic - dataclass"] = (wall[f"{where} pydantic"]
                                                 - wall[f"{where} dataclass"])
    ours = _importtime("import bcre_mol.config.schema", repeats)
    theirs = _importtime("import pydantic.main", repeats)
    return {
        "import_wall_s": wall,
        "importtime_cumulative_s": {
            "bcre_mol.config.schema": ours["bcre_mol.config.schema"],
            "bcre_mol.config.expressions (numpy included)": ours["bcre_mol.config.expressions"],
            "pydantic.main": theirs["pydantic.main"],
            **{f"{name} (in a fresh process, timed inside)": t for name, t in inside.items()},
            "building the pydantic models again (warm)": _build_time(repeats)},
        "validate": validate,
        "messages": _messages(models, config_model),
        "lines": {"dataclass (Field, checks, Section)": _code_lines(_machinery(config)),
                  "pydantic (models from the table, message translation)": sum(
                      _code_lines(inspect.getsource(f)) for f in (pydantic_models, translate)),
                  "bcre_mol/config/schema.py": sum(1 for _ in open(config.__file__,
                                                             encoding="utf-8"))},
    }


def report(results: dict) -> str:
    out = []
    w = results["import_wall_s"]
    out.append("import: best wall time of a fresh python (python -c pass: "
               f"{w['package python']:.3f} s)")
    for where, what in (("package", "import bcre_mol.config.schema, the package's __init__ included"),
                        ("alone", "import bcre_mol.config.schema alone (the package's __init__ "
                                  "not run)")):
        out.append(f"  {what}")
        out.append(f"    dataclass {w[f'{where} dataclass']:.3f} s   pydantic (+ building its "
                   f"models) {w[f'{where} pydantic']:.3f} s   ratio "
                   f"{w[f'{where} pydantic / dataclass']:.2f}   difference "
                   f"{1e3 * w[f'{where} pydantic - dataclass']:.0f} ms")
    out.append("  cumulative import times (python -X importtime, best)")
    for name, t in results["importtime_cumulative_s"].items():
        out.append(f"    {name:50s} {1e3 * t:6.1f} ms")
    out.append("validate one config (parsed TOML -> typed object)")
    for name, v in results["validate"].items():
        out.append(f"  {name:16s} dataclass {v['dataclass_us']:7.1f} us   pydantic "
                   f"{v['pydantic_us']:7.1f} us   ratio {v['pydantic / dataclass']:.2f}")
    out.append("messages")
    for row in results["messages"]:
        out.append(f"  {row['config']}")
        for design in ("dataclass", "pydantic", "pydantic translated"):
            text = row[design]
            lines = 0 if text is None else len(text.splitlines())
            shown = "(accepted)" if text is None else text.replace("\n", " | ")
            out.append(f"    {design:20s} [{lines} line{'s' * (lines != 1)}] {shown}")
    out.append("lines of code (neither blank, comment nor docstring)")
    for name, n in results["lines"].items():
        out.append(f"  {name:55s} {n}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    parser.add_argument("--child", choices=("python", "dataclass", "pydantic"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--alone", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.child, args.alone)
        return 0
    results = measure(args.repeats)
    print(report(results))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
