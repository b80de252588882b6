"""The JSON Schema of a config (``bcre-mol schema``): a valid draft 2020-12 schema that every
bundled example satisfies, that refuses the usual mistakes, and whose verdict on a sample
of configs is the verdict of :func:`bcre_mol.load_config`, except where JSON cannot say
what bcre-mol checks (the gaps listed in ``docs/config.md``, pinned at the end)."""
from __future__ import annotations

import copy
import dataclasses
import importlib.util
import json
import math
import tomllib

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bcre_mol.cli import main
from bcre_mol.config.schema import FIELDS, SECTIONS, ConfigError, load_config
from bcre_mol.config.docs import json_schema
from bcre_mol.examples import example_path, example_text, list_examples

#: whether this Python has ARKODE (sundials4py): the one rule that depends on the Python,
#: not on the file, so the schema cannot state it (a config with an ARKODE method is valid
#: against the schema everywhere, and load_config refuses it on Python 3.11)
ARKODE = importlib.util.find_spec("sundials4py") is not None
EXPLICIT = SECTIONS["solver"].EXPLICIT
SCHEMA = json_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def schema_accepts(raw) -> bool:
    return VALIDATOR.is_valid(raw)


def config_accepts(raw) -> bool:
    try:
        load_config(raw)
    except ConfigError:
        return False
    return True


def test_the_schema_is_a_valid_draft_2020_12_schema():
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert json.loads(json.dumps(SCHEMA)) == SCHEMA             # plain JSON


def test_the_schema_has_every_key_with_its_default_and_meaning():
    assert set(SCHEMA["properties"]) == {"title", *SECTIONS}
    assert SCHEMA["additionalProperties"] is False
    for section, fields in FIELDS.items():
        table = SCHEMA["properties"][section]
        assert table["additionalProperties"] is False and table["description"]
        assert list(table["properties"]) == list(fields)
        for key, field in fields.items():
            prop = table["properties"][key]
            assert prop["description"] == field.doc
            assert prop.get("default") == field.default
    grid = SCHEMA["properties"]["grid"]["properties"]
    assert grid["cells"]["oneOf"][0] == {"type": "integer", "minimum": 3}
    assert grid["cells"]["oneOf"][1]["minItems"] == grid["cells"]["oneOf"][1]["maxItems"] == 2
    assert grid["cells"]["default"] == 400
    parameters = SCHEMA["properties"]["parameters"]["properties"]
    assert parameters["xi"]["exclusiveMinimum"] == 0.0
    assert parameters["alpha"]["maximum"] == 0.0
    assert (parameters["repose_angle_deg"]["minimum"],
            parameters["repose_angle_deg"]["exclusiveMaximum"]) == (0.0, 90.0)
    assert SCHEMA["properties"]["model"]["properties"]["exchange"]["enum"] == [
        "bcre", "boutreux", "alamino-prado", "thermodynamic", "capture"]


@pytest.mark.parametrize("name", list_examples())
def test_every_bundled_example_satisfies_the_schema(name):
    raw = tomllib.loads(example_text(name))
    assert raw, name
    VALIDATOR.validate(raw)


def test_the_defaults_satisfy_the_schema():
    VALIDATOR.validate({})
    VALIDATOR.validate(load_config().to_dict())


WRONG = {
    "unknown key": {"grid": {"cellz": 10}},
    "unknown section": {"gird": {"cells": 10}},
    "unknown top-level key": {"name": "run"},
    "wrong type": {"grid": {"cells": "many"}},
    "a boolean for a number": {"parameters": {"gamma": True}},
    "a non-integral float for an integer": {"grid": {"cells": 10.5}},
    "a section that is not a table": {"grid": 5},
    "out of range": {"parameters": {"gamma": -1.0}},
    "open bound": {"parameters": {"xi": 0.0}},
    "upper bound": {"parameters": {"alpha": 0.5}},
    "integer below its minimum": {"grid": {"cells": 2}},
    "bad choice": {"model": {"exchange": "foo"}},
    "choice of the wrong case": {"numerics": {"limiter": "VanLeer"}},
    "both tan_theta_r and repose_angle_deg": {"parameters": {"tan_theta_r": 0.5,
                                                             "repose_angle_deg": 20.0}},
    "both S and h": {"initial": {"S": "1", "h": "1"}},
    "both R and r": {"initial": {"R": "1", "r": "1"}},
    "from with an expression": {"initial": {"from": "run.nc", "S": "1"}},
    "from that is not a string": {"initial": {"from": 3}},
    "an empty expression": {"initial": {"R": ""}},
    "an expression that is a boolean": {"initial": {"R": True}},
    "an empty title": {"title": "  "},
    "periodic on one side": {"boundary": {"left": "periodic"}},
    "periodic on the other side": {"boundary": {"right": "periodic"}},
    "inflow flux without inflow": {"boundary": {"inflow_flux": 1.0}},
    "diffusion without the bcre rolling equation": {"parameters": {"diffusion": 0.1}},
    "beta_e = 0 with the equivalent velocity": {"model": {"velocity": "equivalent"},
                                                 "parameters": {"beta_e": 0.0}},
    "BDF order above 5": {"solver": {"max_order": 6}},
    "Adams order above 12": {"solver": {"method": "adams", "max_order": 13}},
    "too few outputs": {"time": {"outputs": 1}},
    "no output times": {"time": {"outputs": []}},
    "an output time that is text": {"time": {"outputs": [0.0, "one"]}},
    "t_end = 0": {"time": {"t_end": 0}},
    "a surface key on a line": {"grid": {"y_min": 0.0}},
    "an edge of a surface on a line": {"boundary": {"top": "wall"}},
    "an outflow at x_min of a line": {"boundary": {"left": "outflow"}},
    "a law without a direction on a surface": {"grid": {"cells": [8, 8]},
                                               "model": {"velocity": "gradient"}},
    "a surface of a size below 3": {"grid": {"cells": [2, 8]}},
    "periodic at the bottom alone": {"grid": {"cells": [8, 8]},
                                     "boundary": {"bottom": "periodic"}},
    "a linear solver with erk": {"solver": {"method": "erk", "linear_solver": "band"}},
    "an order cap with ssp": {"solver": {"method": "ssp", "max_order": 3}},
    "fd Jacobians with erk": {"solver": {"method": "erk", "jacobian": "fd"}},
    # auto takes CVODE's options for its BDF parts, and BDF's order cap
    "an Adams order cap with auto": {"solver": {"method": "auto", "max_order": 6}},
    "the matrix of angles and a numbered angle": {
        "model": {"species": 2},
        "parameters": {"repose": [[28, 30], [32, 34]], "repose_12": 30.0}},
    "a row too many for two species": {
        "model": {"species": 2}, "parameters": {"repose": [[28, 30], [32, 34], [1, 1]]}},
    "a ragged matrix of angles": {
        "model": {"species": 2}, "parameters": {"repose": [[28, 30], [32]]}},
    "an angle of the matrix out of range": {
        "model": {"species": 2}, "parameters": {"repose": [[28, 95], [32, 34]]}},
    "a speed per species without makse": {
        "model": {"species": 2}, "parameters": {"speeds": [1.0, 2.0]}},
    "one fraction for two species": {
        "model": {"species": 2}, "boundary": {"inflow_fractions": [1.0]}},
    "per-species lists with one species": {"parameters": {"repose": [[28.0]]}},
}


@pytest.mark.parametrize("what", list(WRONG))
def test_the_schema_refuses_what_load_config_refuses(what):
    raw = WRONG[what]
    assert not schema_accepts(raw), what
    assert not config_accepts(raw), what


RIGHT = [
    {"model": {"species": 2}, "parameters": {"repose": [[28, 30], [32, 34]]},
     "boundary": {"left": "inflow", "inflow_flux": 0.1, "inflow_fractions": [0.4, 0.6]}},
    {"model": {"species": 2, "rolling": "makse"}, "parameters": {"speeds": [1.0, 0.5]}},
    {"model": {"rolling": "bcre"}, "parameters": {"diffusion": 0.1}},
    {"boundary": {"left": "periodic", "right": "periodic"}},
    {"boundary": {"left": "inflow", "inflow_flux": 0.5}},
    {"boundary": {"inflow_flux": 0}},
    {"parameters": {"repose_angle_deg": 30}},
    {"initial": {"h": "1 - 0.1 * x", "r": 0.05}},
    {"initial": {"from": "earlier.nc"}},
    {"solver": {"method": "adams", "max_order": 12}},
    {"solver": {"method": "auto", "jacobian": "analytic", "rtol": 1e-5}},   # the default
    {"solver": {"method": "auto", "jacobian": "fd"}},          # for the parts run by BDF
    {"solver": {"method": "auto", "linear_solver": "band", "max_order": 3}},
    *([{"solver": {"method": "erk", "linear_solver": "auto"}},
       {"solver": {"method": "ssp", "rtol": 1e-4}}] if ARKODE else []),
    {"model": {"velocity": "equivalent"}, "parameters": {"beta_e": 0.5}},
    {"time": {"outputs": [0.0, 1.0, 2.5]}},
    {"parameters": {"gamma": 2}},                     # an integer for a number
    {"grid": {"cells": [8, 6], "y_max": 2.0, "table": "x**2 + y**2 < 4"},
     "model": {"velocity": "descent"},
     "boundary": {"left": "outflow", "bottom": "inflow", "inflow_flux": 0.1}},
]


@pytest.mark.parametrize("raw", RIGHT, ids=lambda raw: json.dumps(raw))
def test_the_schema_accepts_what_load_config_accepts(raw):
    assert schema_accepts(raw) and config_accepts(raw)


# --------------------------------------------------------------------------------------
# the same verdict on a sample of configs
# --------------------------------------------------------------------------------------
_WRONG_TYPES = st.sampled_from(["text", True, [1.0], {"a": 1}])
_FINITE = {"allow_nan": False, "allow_infinity": False}


def _values(section: str, key: str, field):
    """(valid, invalid) values of one key, outside the gaps of the schema."""
    if section == "grid":                # keep the cells of a width the stencils can use
        valid = {"x_min": st.sampled_from([-1.0, 0, 0.5]),
                 "x_max": st.sampled_from([2.0, 10]),
                 "cells": st.sampled_from([3, 400, 10_000]),
                 # a surface's keys on a line: refused by both
                 "y_min": st.sampled_from([0.0, 1.0]), "y_max": st.sampled_from([2.0]),
                 "table": st.sampled_from(["x < 1"])}[key]
        invalid = st.one_of(_WRONG_TYPES, st.sampled_from([2, 10.5]) if key == "cells"
                            else st.nothing())
        return valid, invalid
    if field.kind == "float":
        lo = -1e6 if field.lower is None else field.lower
        hi = 1e6 if field.upper is None else field.upper
        valid = st.floats(lo, hi, exclude_min=field.lower_open, exclude_max=field.upper_open,
                          **_FINITE)
        edges = [v for v in (0.0, field.lower, field.upper, 2) if v is not None
                 and (lo < v < hi or (v == field.lower and not field.lower_open)
                      or (v == field.upper and not field.upper_open))]
        if edges:                                            # 2: an integer for a number
            valid = st.one_of(valid, st.sampled_from(edges))
        outside = []
        if field.lower is not None:
            outside += [field.lower - 1.0] + ([field.lower] if field.lower_open else [])
        if field.upper is not None:
            outside += [field.upper + 1.0] + ([field.upper] if field.upper_open else [])
        return valid, st.one_of(_WRONG_TYPES, st.sampled_from(outside or ["text"]))
    if field.kind == "int":
        lower = int(field.lower or 0)
        return (st.integers(lower, lower + 12),
                st.one_of(_WRONG_TYPES, st.just(lower - 1), st.just(lower + 0.5)))
    if field.kind == "choice":
        return (st.sampled_from(field.choices),
                st.one_of(_WRONG_TYPES, st.sampled_from(["", "none", field.choices[0].upper()])))
    if field.kind == "outputs":
        return (st.one_of(st.integers(2, 10), st.just([0.0])),
                st.one_of(st.sampled_from([1, 0, [], [0.0, "a"], "many"])))
    if field.kind == "expression":
        return (st.sampled_from(["0.1", "x", "where(x < 1, 0.2, 0)", 0.5, 2]),
                st.sampled_from(["", "  ", True, [1], {"a": 1}]))
    if field.kind == "path":
        return st.sampled_from(["run.nc", "/data/out.nc"]), st.sampled_from(["", " ", 3])
    if field.kind == "expressions":             # a mixture's per-species expressions
        expression, wrong = _values(section, key, dataclasses.replace(field,
                                                                      kind="expression"))
        return (st.lists(expression, min_size=2, max_size=2),
                st.one_of(st.sampled_from([[], ["0.1"], ["0.1", "0.2", "0.3"], "0.1"]),
                          wrong.map(lambda v: [v, v])))
    if field.kind in ("numbers", "matrix"):     # a mixture's per-species lists
        number, wrong = _values(section, key, dataclasses.replace(field, kind="float"))
        if key == "inflow_fractions":           # the sum is a gap: fractions summing to 1
            row = st.sampled_from([[0.5, 0.5], [0.25, 0.75], [1.0, 0.0]])
        else:
            row = st.lists(number, min_size=2, max_size=2)
        valid = st.lists(row, min_size=2, max_size=2) if field.kind == "matrix" else row
        sizes = [[], [1.0], [1.0, 1.0, 1.0]] + ([[[1.0], [1.0]]] if field.kind == "matrix"
                                                 else [[[1.0, 1.0]]])
        return valid, st.one_of(st.sampled_from(sizes), wrong.map(lambda v: [v, v]))
    raise AssertionError(f"no values for {section}.{key} ({field.kind})")


@st.composite
def configs(draw):
    raw: dict = {}
    for section, fields in FIELDS.items():
        if draw(st.integers(0, 2)) == 0:
            continue
        table = raw.setdefault(section, {})
        for key, field in fields.items():
            roll = draw(st.integers(0, 99))        # (hypothesis favours small numbers)
            if roll == 99:
                table[key] = draw(_values(section, key, field)[1])
            elif roll >= 75:
                table[key] = draw(_values(section, key, field)[0])
        if draw(st.integers(0, 49)) == 49:
            table[draw(st.sampled_from(["cellz", "gama", "From", ""]))] = 1
    roll = draw(st.integers(0, 39))
    if roll == 39:
        raw["title"] = draw(st.sampled_from(["", " ", 5, ["t"]]))
    elif roll >= 35:
        raw["title"] = draw(st.text(min_size=1, max_size=10).filter(str.strip))
    elif roll == 34:
        raw[draw(st.sampled_from(["gird", "Grid", "solvers"]))] = {}
    return raw


@settings(max_examples=300, deadline=None)
@given(raw=configs())
def test_the_schema_and_load_config_agree_on_a_sample_of_configs(raw):
    errors = sorted(VALIDATOR.iter_errors(raw), key=lambda e: list(e.absolute_path))
    solver = raw.get("solver")
    if not ARKODE and isinstance(solver, dict) and solver.get("method") in EXPLICIT:
        assert not config_accepts(copy.deepcopy(raw))      # the gap pinned below
        return
    try:
        load_config(copy.deepcopy(raw))
        refusal = None
    except ConfigError as exc:
        refusal = str(exc)
    assert (not errors) == (refusal is None), (
        f"schema: {[e.message for e in errors][:3]}; load_config: {refusal}")


# --------------------------------------------------------------------------------------
# what JSON cannot say: accepted by the schema, refused by bcre-mol
# --------------------------------------------------------------------------------------
GAPS = {
    "a non-finite number": {"parameters": {"gamma": math.inf}},
    "a whole float for an integer": {"grid": {"cells": 10.0}},
    "a bad expression": {"initial": {"R": "exp(x"}},
    "x_max below x_min": {"grid": {"x_min": 5.0, "x_max": 1.0}},
    "output times out of order": {"time": {"outputs": [2.0, 1.0]}},
    "an inflow composition that does not sum to 1": {
        "model": {"species": 2}, "boundary": {"inflow_fractions": [0.5, 0.6]}},
    "an output time after t_end": {"time": {"t_end": 1.0, "outputs": [0.0, 2.0]}},
}


if not ARKODE:
    GAPS["an ARKODE method on a Python without sundials4py"] = {"solver": {"method": "erk"}}


@pytest.mark.parametrize("what", list(GAPS))
def test_what_only_bcre_mol_checks(what):
    """The gaps that docs/config.md lists: JSON Schema cannot state these rules."""
    assert schema_accepts(GAPS[what]) and not config_accepts(GAPS[what]), what


# --------------------------------------------------------------------------------------
# bcre-mol schema, and the #:schema line of a config
# --------------------------------------------------------------------------------------
def test_schema_command_prints_and_writes_the_schema(tmp_path, capsys):
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == SCHEMA
    out = tmp_path / "bcre-mol.schema.json"
    assert main(["schema", "-o", str(out)]) == 0
    assert json.loads(out.read_text(encoding="utf-8")) == SCHEMA
    assert str(out) in capsys.readouterr().out


def test_schema_command_refuses_a_path_it_cannot_write(tmp_path, capsys):
    assert main(["schema", "-o", str(tmp_path / "missing" / "s.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bcre-mol: error: -o ")


def test_a_config_with_a_schema_line_reads_as_without(tmp_path):
    text = example_text("fig4-front")
    path = tmp_path / "run.toml"
    path.write_text("#:schema ./bcre-mol.schema.json\n" + text, encoding="utf-8")
    assert tomllib.loads(path.read_text(encoding="utf-8")) == tomllib.loads(text)
    assert load_config(path) == load_config(example_path("fig4-front"))
