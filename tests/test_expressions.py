"""The ast-whitelist expression evaluator: values, broadcasting, refusals."""

import keyword

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bcre_mol.errors import ConfigError
from bcre_mol.config.expressions import ALLOWED_FUNCTIONS, compile_expression

X = np.linspace(-3.0, 5.0, 33)


def test_gaussian_bump_matches_numpy():
    expr = compile_expression("0.3*exp(-((x-2)/0.3)**2)", key="initial.R")
    assert expr(x=np.array([2.0]))[0] == pytest.approx(0.3, rel=1e-15)
    np.testing.assert_allclose(expr(x=X), 0.3 * np.exp(-(((X - 2) / 0.3) ** 2)), rtol=1e-14)


def test_where_clip_minimum_maximum_and_chained_comparison():
    got = compile_expression("where(1 < x <= 3, clip(x, 1.5, 2.5), minimum(x, 0) + maximum(x, 4))",
                             key="initial.S")(x=X)
    want = np.where((1 < X) & (X <= 3), np.clip(X, 1.5, 2.5), np.minimum(X, 0) + np.maximum(X, 4))
    np.testing.assert_array_equal(got, want)


def test_comparison_as_number_and_modulo_and_pi():
    got = compile_expression("(x > 1) * 2 - (x < 0) + x % 2 + pi", key="k")(x=X)
    want = (X > 1) * 2.0 - (X < 0) + np.mod(X, 2) + np.pi
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("text", ["0.5", 0.5, "2", 2, "-pi", "sqrt(4)"])
def test_constants_broadcast_to_the_shape_of_x(text):
    got = compile_expression(text, key="initial.R")(x=X)
    assert got.shape == X.shape
    assert got.dtype == np.float64
    assert np.all(got == got[0])
    got[0] = 99.0  # the result is a writable array of its own
    assert got[1] != 99.0


def test_source_in_x_and_t_and_depends_on():
    source = compile_expression("x * t", key="source.R", variables=("x", "t"))
    assert source.depends_on("t") and source.depends_on("x")
    np.testing.assert_array_equal(source(x=X, t=2.0), 2.0 * X)
    steady = compile_expression("exp(-x**2)", key="source.R", variables=("x", "t"))
    assert not steady.depends_on("t")
    assert steady(x=X, t=7.0).shape == X.shape
    assert compile_expression("1", key="k", variables=("x", "t")).depends_on("x") is False


def test_attributes_and_unknown_or_missing_variables():
    expr = compile_expression("x * t", key="source.S", variables=("x", "t"))
    assert (expr.text, expr.key, expr.variables) == ("x * t", "source.S", ("x", "t"))
    with pytest.raises(TypeError, match="'t'"):
        expr(x=X)
    with pytest.raises(TypeError, match="'y'"):
        expr(x=X, t=0.0, y=1.0)


def test_numbers_become_their_repr():
    assert compile_expression(0.1, key="k").text == "0.1"
    assert compile_expression(3, key="k").text == "3"
    with pytest.raises(ConfigError, match="k"):
        compile_expression(True, key="k")
    with pytest.raises(ConfigError, match="finite"):
        compile_expression(float("nan"), key="k")


def test_errors_are_ignored_in_evaluation():
    with np.errstate(all="raise"):
        got = compile_expression("log(x) + 1 / x + 9**9**9", key="k")(x=np.array([-1.0, 0.0]))
    assert not np.isfinite(got).any()


REFUSED = [
    ("__import__('os')", "'__import__'"),
    ("x.real", "x.real"),
    ("x[0]", "x[0]"),
    ("(lambda: 1)()", "lambda"),
    ("(lambda: 1)", "lambda"),
    ("open('f')", "'open'"),
    ('"a"', "string"),
    ("b'a'", "bytes"),
    ("1j", "complex"),
    ("True", "boolean"),
    ("exp(x, 2)", "exp"),
    ("minimum(x)", "minimum"),
    ("where(x, 1)", "where"),
    ("minimum(x, b=1)", "keyword"),
    ("exp(*x)", "*x"),
    ("e", "'e'"),
    ("exp", "'exp'"),
    ("os.system('ls')", "os.system"),
    ("[i for i in x]", "comprehension"),
    ("x if x else 1", "where"),
    ("x and 1", "and"),
    ("not x", "not"),
    ("~x", "~"),
    ("x // 2", "//"),
    ("x @ x", "@"),
    ("x is 1", "is"),
    ("(y := 1)", "assignment"),
    ("x ** 100000", "exponent"),
    ("x ** -1e9", "exponent"),
]


@pytest.mark.parametrize("text, part", REFUSED)
def test_refused_with_key_and_offending_part(text, part):
    with pytest.raises(ConfigError) as info:
        compile_expression(text, key="initial.R")
    message = str(info.value)
    assert message.startswith("initial.R: ")
    assert part in message
    assert "\n" not in message


def test_name_message_lists_what_is_allowed():
    with pytest.raises(ConfigError, match=r"^initial.R: name 'os' is not allowed .*\(allowed: x, pi\)"):
        compile_expression("os", key="initial.R")
    with pytest.raises(ConfigError, match=r"^initial.S: function 'eval' is not allowed \(allowed: exp, log"):
        compile_expression("eval(x)", key="initial.S")


def test_t_is_not_allowed_in_initial_conditions():
    with pytest.raises(ConfigError, match="'t'"):
        compile_expression("x * t", key="initial.R")


def test_syntax_error_is_reported_as_cannot_parse():
    with pytest.raises(ConfigError, match=r"^initial.R: cannot parse expression 'x \+ \(':"):
        compile_expression("x + (", key="initial.R")
    with pytest.raises(ConfigError, match="cannot parse"):
        compile_expression("", key="initial.R")


def test_too_long_and_too_deep():
    with pytest.raises(ConfigError, match="too long"):
        compile_expression("x" + " + x" * 300, key="initial.R")
    with pytest.raises(ConfigError, match="too deeply"):
        compile_expression("exp(" * 60 + "x" + ")" * 60, key="initial.R")
    with pytest.raises(ConfigError, match="too deeply"):
        compile_expression("-" * 60 + "x", key="initial.R")
    # just inside the limits
    assert compile_expression("-" * 48 + "x", key="k")(x=X).shape == X.shape


# ---- property tests ------------------------------------------------------------------
WHITELIST = {"x", "pi", *ALLOWED_FUNCTIONS}
identifiers = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,12}", fullmatch=True).filter(
    lambda name: name not in WHITELIST and not keyword.iskeyword(name))


@given(identifiers)
def test_any_other_name_is_refused_and_named(name):
    with pytest.raises(ConfigError, match=f"'{name}'"):
        compile_expression(f"1 + {name}", key="initial.S")
    with pytest.raises(ConfigError, match=f"'{name}'"):
        compile_expression(f"{name}(x)", key="initial.S")


def _apply(function, *values):
    """The reference value of one node: numpy directly, errors ignored (inf / nan kept)."""
    with np.errstate(all="ignore"):
        return function(*values)


def _leaf():
    numbers = st.floats(min_value=-10, max_value=10, allow_nan=False).map(
        lambda v: (f"({v!r})", np.full_like(X, v)))
    return st.one_of(st.just(("x", X)), st.just(("pi", np.full_like(X, np.pi))), numbers)


def _extend(children):
    binary = st.tuples(st.sampled_from([("+", np.add), ("-", np.subtract),
                                        ("*", np.multiply), ("/", np.true_divide)]),
                       children, children).map(
        lambda t: (f"({t[1][0]} {t[0][0]} {t[2][0]})", _apply(t[0][1], t[1][1], t[2][1])))
    unary = st.tuples(st.sampled_from([("sin", np.sin), ("cos", np.cos), ("tanh", np.tanh),
                                       ("abs", np.abs), ("-", np.negative)]), children).map(
        lambda t: (f"{t[0][0]}({t[1][0]})", _apply(t[0][1], t[1][1])))
    square = children.map(lambda c: (f"({c[0]})**2", _apply(np.power, c[1], 2.0)))
    pair = st.tuples(st.sampled_from([("minimum", np.minimum), ("maximum", np.maximum)]),
                     children, children).map(
        lambda t: (f"{t[0][0]}({t[1][0]}, {t[2][0]})", _apply(t[0][1], t[1][1], t[2][1])))
    where = st.tuples(children, children, children, children).map(
        lambda t: (f"where({t[0][0]} < {t[1][0]}, {t[2][0]}, {t[3][0]})",
                   _apply(lambda a, b, c, d: np.where(a < b, c, d),
                          t[0][1], t[1][1], t[2][1], t[3][1])))
    return st.one_of(binary, unary, square, pair, where)


@settings(max_examples=200, deadline=None)
# each nesting level opens a parenthesis, a comparison adds one level more: fewer than 24
# parentheses keeps the depth under the evaluator's limit of 50
@given(st.recursive(_leaf(), _extend, max_leaves=12).filter(lambda t: t[0].count("(") < 24))
def test_random_arithmetic_trees_match_numpy_reference(tree):
    text, want = tree
    got = compile_expression(text, key="initial.R")(x=X)
    # the same numpy operations in the same order, computed independently above:
    # agreement to rtol 1e-12 (in practice bit for bit); inf and nan must match too
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0, equal_nan=True)
