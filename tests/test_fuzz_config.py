"""Fuzzing whole configs: every key of the schema gets valid and invalid values, initial
states and sources get random expressions from inside and outside the whitelist.  Each
config is either refused with one clean ``ConfigError`` line that names a key, or runs to
a Dataset whose ``status`` says how it ended (and that can be written); never any other
exception.

Runs are kept tiny (at most 24 cells, ``t_end <= 0.5``, ``max_steps <= 200``) and the
number of examples bounded; ``BCRE_MOL_FUZZ_EXAMPLES=2000`` runs a longer campaign.
"""
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import bcre_mol
from bcre_mol.config.schema import FIELDS, SECTIONS, Config, load_config, toml_value
from bcre_mol.errors import ConfigError
from bcre_mol.config.expressions import ALLOWED_FUNCTIONS
from bcre_mol.io.dataset import open_dataset, write_netcdf
from bcre_mol.pipeline.runner import IntegrationError

EXAMPLES = int(os.environ.get("BCRE_MOL_FUZZ_EXAMPLES", "60"))
STATUSES = ("ok", "failed", "interrupted")
MAX_CELLS, MAX_T_END, MAX_STEPS = 24, 0.5, 200

# every name a refusal may point at
KEYS = ({f"{section}.{key}" for section, fields in FIELDS.items() for key in fields}
        | set(SECTIONS) | {"title", "config"})
# the sections of plain values (expressions and the restart file are drawn separately)
_PLAIN = {section: fields for section, fields in FIELDS.items()
           if section not in ("initial", "source")}


# ------------------------------------------------------------------ expressions
_NUMBERS = st.one_of(st.integers(0, 20).map(str),
                     st.floats(-10, 10, allow_nan=False).map(lambda v: f"{v!r}"),
                     st.sampled_from(["0.5", "1e-300", "1e300", "2.5e-3"]))
_ODD_NUMBERS = st.sampled_from(["1e400", "0x1F", "1_000", "007", "1j", "True", "None", "'s'",
                                "b'b'", "...", "[]", "()", "{}"])
_GOOD_BINARY = ["+", "-", "*", "/", "**", "%"]
_BAD_BINARY = ["//", "@", "&", "|", "^", "<<", "and", "or", "if x else", "in", "is"]
_COMPARE = ["<", "<=", ">", ">=", "==", "!="]
_ARITY = {"minimum": 2, "maximum": 2, "where": 3, "clip": 3}


def _grammar(variables, bad):
    """Expressions of ``variables`` from the whitelist (``bad``: and outside it)."""
    atoms = st.one_of(st.sampled_from(list(variables) + ["pi"]), _NUMBERS)
    if bad:
        atoms = st.one_of(atoms, _ODD_NUMBERS,
                          st.sampled_from(["t", "y", "e", "np", "__builtins__", "exp"]))

    def extend(children):
        ops = _GOOD_BINARY + (_BAD_BINARY + _COMPARE if bad else [])
        binary = st.tuples(children, st.sampled_from(ops), children).map(
            lambda p: f"({p[0]} {p[1]} {p[2]})")
        unary = st.tuples(st.sampled_from(["-", "+"] + (["not ", "~"] if bad else [])),
                          children).map("".join)
        names = [f for f in ALLOWED_FUNCTIONS if f != "where"]
        call = st.sampled_from(names).flatmap(lambda f: st.lists(
            children, min_size=_ARITY.get(f, 1), max_size=_ARITY.get(f, 1)).map(
            lambda args: f"{f}({', '.join(args)})"))
        where = st.tuples(children, st.sampled_from(_COMPARE), children, children,
                          children).map(lambda p: f"where({p[0]} {p[1]} {p[2]}, {p[3]}, {p[4]})")
        options = [binary, binary, unary, call, call, where]
        if bad:
            wrong_call = st.tuples(
                st.sampled_from(list(ALLOWED_FUNCTIONS) + ["eval", "open", "__import__",
                                                           "getattr", "max", "np.exp",
                                                           "exp.__call__"]),
                st.lists(children, max_size=4)).map(lambda p: f"{p[0]}({', '.join(p[1])})")
            odd = st.sampled_from(["{}[0]", "{}.real", "lambda: {}", "[{}]", "f'{{{}}}'",
                                   "(y := {})", "exp(x=({}))", "{} <", "*{}"])
            options += [wrong_call, st.tuples(odd, children).map(lambda p: p[0].format(p[1]))]
        return st.one_of(options)

    return st.recursive(atoms, extend, max_leaves=8)


def _expressions(variables):
    """(valid, invalid) strategies for an expression key of ``variables``."""
    good = st.one_of(_grammar(variables, bad=False), st.integers(-5, 5),
                     st.floats(-1e3, 1e3, allow_nan=False))
    bad = st.one_of(_grammar(variables, bad=True), st.text(max_size=30), st.booleans(),
                    st.lists(st.integers(), max_size=2), st.just(math.nan),
                    st.just("x" * 1200), st.just("(" * 60 + "x" + ")" * 60))  # long, deep
    return good, bad


_INITIAL_GOOD, _INITIAL_BAD = _expressions(("x",))
_SOURCE_GOOD, _SOURCE_BAD = _expressions(("x", "t"))
# rolling states that are often >= 0 and finite, so that many configs run
_ROLLING_GOOD = st.one_of(_INITIAL_GOOD.map(lambda e: f"abs({e})"), st.sampled_from(
    ["0.3 * exp(-((x - 2) / 0.3)**2)", "0", "0.1", "where(x < 1, 0.2, 0)", "maximum(0, sin(x))"]))


# ------------------------------------------------------------------ values by kind
_WRONG_TYPES = st.one_of(st.text(max_size=8), st.booleans(), st.lists(st.integers(), max_size=2),
                         st.dictionaries(st.sampled_from("ab"), st.integers(), max_size=1))


def _float_values(field):
    lo = field.lower if field.lower is not None else -1e6
    hi = field.upper if field.upper is not None else 1e6
    valid = st.one_of(
        st.floats(lo, hi, exclude_min=field.lower_open, exclude_max=field.upper_open,
                  allow_nan=False),
        st.sampled_from([v for v in (0.0, 1.0, 0.5, 1e-300, 1e300, -1.0, 2)
                         if (field.lower is None or v > lo or (v == lo and not field.lower_open))
                         and (field.upper is None or v < hi
                              or (v == hi and not field.upper_open))] or [lo]),
    )
    invalid = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf]), _WRONG_TYPES)
    if field.lower is not None:
        invalid = st.one_of(invalid, st.just(field.lower - 1.0),
                            st.just(field.lower) if field.lower_open else st.nothing())
    if field.upper is not None:
        invalid = st.one_of(invalid, st.just(field.upper + 1.0),
                            st.just(field.upper) if field.upper_open else st.nothing())
    return valid, invalid


def _values(section, key, field):
    """(valid, invalid) strategies for one key; sizes kept tiny where they cost time."""
    name = f"{section}.{key}"
    if name == "grid.cells":            # a line, or a tiny surface [nx, ny]
        return (st.one_of(st.integers(3, MAX_CELLS),
                          st.lists(st.integers(3, 6), min_size=2, max_size=2)),
                st.one_of(st.integers(-3, 2), st.just(10**13), st.just(12.0),
                          st.just([2, 5]), st.just([4, 4.5]), st.just([4, 4, 4]),
                          st.just([10**7, 10**7]), _WRONG_TYPES))
    if field.kind == "table":
        return (st.sampled_from(["(x - 5)**2 + (y - 0.5)**2 < 9", "x < 7",
                                 "where(x < 5, y < 0.8, y > 0.1)"]),
                st.one_of(st.sampled_from(["x + y", "y > 1e9", "__import__('os') < 1",
                                           "z < 1", "x <"]), _WRONG_TYPES))
    if name == "solver.max_steps":
        return st.integers(1, MAX_STEPS), st.one_of(st.integers(-2, 0), st.just(5.0),
                                                    _WRONG_TYPES)
    if name == "model.species":         # 1, or 2 for a mixture
        return st.sampled_from([1, 1, 1, 2]), st.one_of(st.sampled_from([0, 3, 2.0]),
                                                        _WRONG_TYPES)
    if name == "solver.max_order":      # 1..5 for bdf, 1..12 for adams
        return st.integers(1, 5), st.one_of(st.integers(-1, 0), st.just(13), st.just(3.0),
                                            _WRONG_TYPES)
    if name == "time.t_end":
        return (st.floats(1e-6, MAX_T_END),
                st.one_of(st.just(0.0), st.just(-1.0), st.just(math.nan), _WRONG_TYPES))
    if name == "time.outputs":
        times = st.lists(st.floats(0, MAX_T_END), min_size=1, max_size=4, unique=True).map(sorted)
        return (st.one_of(st.integers(2, 6), times),
                st.one_of(st.integers(-1, 1), st.just([]), st.just([0.3, 0.1]),
                          st.just([0.1, math.nan]), st.just(["a"]), st.just(10**10),
                          st.lists(st.floats(0, 100), min_size=1, max_size=3), _WRONG_TYPES))
    if field.kind == "float":
        return _float_values(field)
    if field.kind == "choice":
        return (st.sampled_from(field.choices),
                st.one_of(st.sampled_from([c.upper() for c in field.choices] + ["", "none"]),
                          _WRONG_TYPES))
    if field.kind in ("numbers", "matrix"):     # a mixture's per-species lists
        number, wrong = _float_values(field)
        row = st.lists(number, min_size=1, max_size=3)
        valid = st.lists(row, min_size=2, max_size=2) if field.kind == "matrix" else row
        return (st.one_of(valid, st.just([[30.0, 32.0], [34.0, 36.0]] if field.kind == "matrix"
                                          else [0.5, 0.5])),
                st.one_of(st.lists(wrong, min_size=1, max_size=2), st.just([]), _WRONG_TYPES))
    raise AssertionError(f"no strategy for {name} ({field.kind})")   # a new kind: add one


def _fix_consistency(cfg):
    """Make the rules that tie keys together hold (so that more configs run)."""
    model, parameters = cfg["model"], cfg["parameters"]
    boundary, grid = cfg["boundary"], cfg["grid"]
    if not grid.get("x_max", 10.0) > grid.get("x_min", 0.0):
        grid.pop("x_min", None), grid.pop("x_max", None)
    if model.get("rolling") != "bcre":
        parameters.pop("diffusion", None)
    if "repose_angle_deg" in parameters:
        parameters.pop("tan_theta_r", None)
    if model.get("velocity") == "equivalent" and parameters.get("beta_e", 1.0) == 0:
        parameters["beta_e"] = 1.0
    if (boundary.get("left") == "periodic") != (boundary.get("right") == "periodic"):
        boundary.pop("left", None), boundary.pop("right", None)
    if isinstance(grid.get("cells"), list):               # a surface
        if model.get("velocity") in ("gradient", "slope", "equivalent"):
            model.pop("velocity")
        for lo, hi in (("left", "right"), ("bottom", "top")):
            if (boundary.get(lo) == "periodic") != (boundary.get(hi) == "periodic"):
                boundary.pop(lo, None), boundary.pop(hi, None)
        if not grid.get("y_max", 1.0) > grid.get("y_min", 0.0):
            grid.pop("y_min", None), grid.pop("y_max", None)
        if "inflow" not in [boundary.get(e) for e in ("left", "right", "bottom", "top")]:
            boundary.pop("inflow_flux", None)
        return _fix_outputs(cfg)
    for key in ("y_min", "y_max", "table"):
        grid.pop(key, None)
    for key in ("bottom", "top", "static_bottom", "static_top", "static_bottom_value",
                "static_top_value"):
        boundary.pop(key, None)
    if boundary.get("left") == "outflow" or boundary.get("right") == "inflow":
        boundary.pop("left", None), boundary.pop("right", None)
    if boundary.get("left") != "inflow":
        boundary.pop("inflow_flux", None)
    _fix_outputs(cfg)


def _fix_outputs(cfg):
    outputs = cfg["time"].get("outputs")
    if isinstance(outputs, list) and outputs and outputs[-1] > cfg["time"].get("t_end", 5.0):
        cfg["time"].pop("outputs")
    _fix_species(cfg)


def _fix_species(cfg):
    """The rules of one species and of a mixture (Config.MIXTURE_KEYS)."""
    model = cfg["model"]
    if model.get("species") != 2:
        for section, keys in Config.MIXTURE_KEYS.items():
            for key in keys:
                cfg.get(section, {}).pop(key, None)
        if model.get("rolling") == "makse":
            model.pop("rolling")
        if model.get("exchange") == "capture":
            model.pop("exchange")
        return
    model.pop("exchange", None)                # capture, its default there
    if model.get("rolling") == "bcre":
        model.pop("rolling")
    if model.get("rolling") == "makse":
        model.pop("velocity", None)
    else:
        cfg["parameters"].pop("v_1", None), cfg["parameters"].pop("v_2", None)
    for key in ("R", "r", "from"):
        cfg.get("initial", {}).pop(key, None)
    for key in ("R", "S"):
        cfg.get("source", {}).pop(key, None)


@st.composite
def configs(draw, restart_files):
    """Most configs are valid (every key given or not), many have one bad value, a few
    have bad values anywhere."""
    mode = draw(st.sampled_from(["valid"] * 10 + ["one bad"] * 7 + ["anything"] * 3))
    cfg = {}
    slots = []                               # (table, key, invalid strategy)
    for section, fields in _PLAIN.items():
        table = cfg.setdefault(section, {})
        for key, field in fields.items():
            valid, invalid = _values(section, key, field)
            forced = f"{section}.{key}" in ("grid.cells", "solver.max_steps")  # runs tiny
            if mode == "anything" and draw(st.integers(0, 9)) == 5:
                table[key] = draw(invalid)
            elif forced or draw(st.integers(0, 2)) == 1:
                table[key] = draw(valid)
            slots.append((table, key, invalid))
    # [initial]: expressions, or a restart file
    initial = cfg.setdefault("initial", {})
    if draw(st.integers(0, 9)) == 5:
        initial["from"] = draw(st.sampled_from(restart_files + ["missing.nc", "", 3]))
        if initial["from"] == restart_files[0] and draw(st.booleans()):
            cfg["grid"].update(cells=12, x_min=0.0, x_max=10.0)      # the file's grid
    else:
        for pair, good, bad in ((("S", "h"), _INITIAL_GOOD, _INITIAL_BAD),
                                (("R", "r"), _ROLLING_GOOD, _INITIAL_BAD)):
            key = draw(st.sampled_from([None, pair[0], pair[1]]))
            if key is not None:
                initial[key] = draw(bad if mode == "anything" and draw(st.booleans())
                                    else good)
            slots.append((initial, key or pair[0], bad))
    source = cfg.setdefault("source", {})
    for key in ("R", "S"):
        if draw(st.integers(0, 4)) == 2:
            source[key] = draw(_SOURCE_GOOD)
        slots.append((source, key, _SOURCE_BAD))
    if mode != "anything" and draw(st.integers(0, 4)):
        _fix_consistency(cfg)
    if mode == "one bad":
        table, key, invalid = draw(st.sampled_from(slots))
        table[key] = draw(invalid)
    if draw(st.integers(0, 9)) == 5:
        cfg["title"] = draw(st.text(min_size=1, max_size=20) if mode == "valid"
                            else st.one_of(st.text(max_size=20), _WRONG_TYPES))
    if mode == "anything":
        if draw(st.booleans()):
            draw(st.sampled_from([cfg["grid"], cfg["solver"], cfg["initial"]]))[
                draw(st.sampled_from(["cellz", "gama", "Left", "t_End", "", "from "]))] = 1
        if draw(st.booleans()):
            cfg[draw(st.sampled_from(["gird", "Grid", "solvers"]))] = {}
        if draw(st.booleans()):
            cfg[draw(st.sampled_from(list(_PLAIN)))] = draw(_WRONG_TYPES)
    return cfg


# ------------------------------------------------------------------ the property
@pytest.fixture(scope="module")
def restart_files(tmp_path_factory):
    """A real result (12 cells), a folder, and a file that is not netCDF."""
    folder = tmp_path_factory.mktemp("fuzz")
    result = folder / "small.nc"
    write_netcdf(bcre_mol.simulate({"grid": {"cells": 12}, "time": {"t_end": 0.05,
                                                                     "outputs": 2}}), result)
    (folder / "junk.nc").write_text("not netCDF")
    return [str(result), str(folder), str(folder / "junk.nc")]


def _clean(exc: ConfigError) -> None:
    text = str(exc)
    assert text and "\n" not in text and len(text) < 1000, text
    assert any(key in text for key in KEYS), f"names no key: {text}"


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::RuntimeWarning")    # overflow of absurd values: expected
@settings(max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_config_is_refused_cleanly_or_runs_to_a_dataset_with_a_status(data,
                                                                             restart_files):
    raw = data.draw(configs(restart_files), label="config")
    try:
        cfg = load_config(raw)
    except ConfigError as exc:
        event("refused by the config")
        _clean(exc)
        return
    assert load_config(cfg.to_toml()) == cfg            # the written config reads back
    try:
        ds = bcre_mol.simulate(cfg)
    except ConfigError as exc:                          # found when building the problem
        event("refused when building the problem")
        _clean(exc)
        return
    except IntegrationError as exc:
        ds = exc.dataset
        assert ds.attrs["status"] in ("failed", "interrupted") and ds.attrs["message"]
        assert "\n" not in ds.attrs["message"]
    else:
        assert ds.attrs["status"] == "ok"
        assert float(ds.t[-1]) == pytest.approx(cfg["time"]["t_end"], rel=1e-12)
    assert ds.attrs["status"] in STATUSES
    event(f"ran: {ds.attrs['status']}")
    cells = cfg["grid"]["cells"]
    shape = ((ds.sizes["x"], ds.sizes["y"]) if isinstance(cells, list) else ds.sizes["x"])
    assert shape == (tuple(cells) if isinstance(cells, list) else cells)
    assert ds.sizes["t"] >= 1
    with tempfile.TemporaryDirectory() as folder:      # the CLI writes it: so must we
        out = Path(folder) / "out.nc"
        write_netcdf(ds, out)
        back = open_dataset(out)
        for name in ("status", "title", "config", "message"):
            assert back.attrs[name] == ds.attrs[name], name
        np.testing.assert_array_equal(back.R.values, ds.R.values)


# ------------------------------------------------------------------ the same through the CLI
def _toml(value) -> str:
    """Any generated value as TOML (tomllib reads nan and inf, mixed arrays, inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return toml_value(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{toml_value(k)} = {_toml(v)}" for k, v in value.items()) + "}"


def _toml_document(raw: dict) -> str:
    top = [f"{toml_value(k)} = {_toml(v)}" for k, v in raw.items() if not isinstance(v, dict)]
    tables = [f"[{toml_value(k)}]\n" + "".join(f"{toml_value(key)} = {_toml(val)}\n"
                                                  for key, val in v.items())
              for k, v in raw.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n" + "\n".join(tables)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(max_examples=max(EXAMPLES // 3, 10), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_the_cli_answers_every_config_with_exit_0_1_or_2_and_at_most_one_line(
        data, restart_files, capsys):
    """``bcre-mol run`` on the TOML text of the same configs: 0 and a result, 2 and one
    line and nothing written, or 1 with the integrator's line and the partial result;
    never the line of an unexpected exception."""
    from bcre_mol.cli import main
    raw = data.draw(configs(restart_files), label="config")
    with tempfile.TemporaryDirectory() as folder:
        cfg = Path(folder) / "fuzz.toml"
        cfg.write_text(_toml_document(raw), encoding="utf-8")
        out = Path(folder) / "out.nc"
        code = main(["run", str(cfg), "-o", str(out), "--quiet", "--checkpoint-every", "0"])
        err = capsys.readouterr().err.strip().splitlines()
        event(f"exit {code}")
        if code == 0:
            assert err == [] and open_dataset(out).attrs["status"] == "ok"
        elif code == 2:
            assert len(err) == 1 and err[0].startswith("bcre-mol: error: "), err
            assert sorted(p.name for p in Path(folder).iterdir()) == ["fuzz.toml"]
        else:
            assert code == 1 and len(err) == 1, (code, err)
            assert err[0].startswith("bcre-mol: integration failed: "), err
            assert open_dataset(out).attrs["status"] == "failed"
