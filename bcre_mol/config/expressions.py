"""Safe numeric expressions from config files: ``ast`` whitelist, numpy evaluation.

An expression such as ``"0.3 * exp(-((x - 2) / 0.3)**2)"`` is parsed with :mod:`ast`,
checked node by node against a whitelist and compiled once into a tree of Python
closures over numpy functions. The text itself is never passed to ``eval`` or
``compile``.

Allowed: int and float literals, the variable names given by the caller (``x``, and
``t`` for sources), the constant ``pi``, the operators ``+ - * / ** %`` and unary
``+ -``, comparisons ``< <= > >= == !=`` (chained allowed; they give booleans for
``where``), and calls of the bare names in :data:`ALLOWED_FUNCTIONS` with positional
arguments. Anything else is refused with a :class:`ConfigError` naming the config key
and the offending part.
"""

from __future__ import annotations

import ast
import math
from typing import Callable

import numpy as np

from bcre_mol.errors import ConfigError

__all__ = ["ALLOWED_FUNCTIONS", "ALLOWED_CONSTANTS", "Expression", "compile_expression"]

MAX_LENGTH = 1000
MAX_DEPTH = 50
MAX_LITERAL_EXPONENT = 1000.0

# name -> (numpy function, number of positional arguments)
_FUNCTIONS: dict[str, tuple[Callable, int]] = {
    "exp": (np.exp, 1),
    "log": (np.log, 1),
    "sqrt": (np.sqrt, 1),
    "sin": (np.sin, 1),
    "cos": (np.cos, 1),
    "tan": (np.tan, 1),
    "tanh": (np.tanh, 1),
    "abs": (np.abs, 1),
    "minimum": (np.minimum, 2),
    "maximum": (np.maximum, 2),
    "where": (np.where, 3),
    "clip": (np.clip, 3),
}
ALLOWED_FUNCTIONS: tuple[str, ...] = tuple(_FUNCTIONS)
_CONSTANTS = {"pi": np.float64(np.pi)}
ALLOWED_CONSTANTS: tuple[str, ...] = tuple(_CONSTANTS)

_BINARY = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.true_divide,
    ast.Pow: np.power,
    ast.Mod: np.mod,
}
_UNARY = {ast.UAdd: np.positive, ast.USub: np.negative}
_COMPARE = {
    ast.Lt: np.less,
    ast.LtE: np.less_equal,
    ast.Gt: np.greater,
    ast.GtE: np.greater_equal,
    ast.Eq: np.equal,
    ast.NotEq: np.not_equal,
}

# What to call a refused node in a message, and a hint.
_NODE_NAMES = {
    ast.Attribute: ("attribute access", ""),
    ast.Subscript: ("subscript", ""),
    ast.Lambda: ("lambda", ""),
    ast.ListComp: ("comprehension", ""),
    ast.SetComp: ("comprehension", ""),
    ast.DictComp: ("comprehension", ""),
    ast.GeneratorExp: ("comprehension", ""),
    ast.List: ("list", ""),
    ast.Tuple: ("tuple", ""),
    ast.Set: ("set", ""),
    ast.Dict: ("dict", ""),
    ast.Starred: ("starred argument", ""),
    ast.IfExp: ("conditional expression", " (use where(condition, a, b))"),
    ast.BoolOp: ("'and' / 'or'", " (use where or a chained comparison such as 1 < x < 2)"),
    ast.NamedExpr: ("assignment expression", ""),
    ast.JoinedStr: ("f-string", ""),
    ast.Await: ("await", ""),
    ast.Yield: ("yield", ""),
    ast.YieldFrom: ("yield", ""),
    ast.Slice: ("slice", ""),
}
_OPERATOR_SYMBOLS = {
    ast.FloorDiv: "//", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
    ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>", ast.Not: "not",
    ast.Invert: "~", ast.Is: "is", ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in",
}
_ALLOWED_OPERATORS = "+ - * / ** %, unary + -, comparisons < <= > >= == !="

Evaluator = Callable[[dict], object]


class Expression:
    """A compiled expression of the variables ``variables``.

    Call it with the variables as keyword arguments (numpy arrays or scalars); the
    result is a float array of the broadcast shape of all the arguments given, so a
    constant expression evaluated with ``x=x`` gives an array like ``x``. Evaluation
    runs under ``np.errstate(all="ignore")``: checking that the result is finite is the
    caller's job.
    """

    __slots__ = ("text", "key", "variables", "_names", "_evaluate")

    def __init__(self, text: str, key: str, variables: tuple[str, ...],
                 names: frozenset[str], evaluate: Evaluator):
        self.text = text
        self.key = key
        self.variables = variables
        self._names = names
        self._evaluate = evaluate

    def depends_on(self, name: str) -> bool:
        """Whether the variable ``name`` appears in the expression."""
        return name in self._names

    def __call__(self, **arrays) -> np.ndarray:
        unknown = [name for name in arrays if name not in self.variables]
        if unknown:
            raise TypeError(f"{self.key}: unknown variable {unknown[0]!r} "
                            f"(expression variables: {', '.join(self.variables)})")
        missing = sorted(self._names - arrays.keys())
        if missing:
            raise TypeError(f"{self.key}: the expression {self.text!r} needs the "
                            f"variable {missing[0]!r}")
        env = {name: np.asarray(value, dtype=float) for name, value in arrays.items()}
        shape = np.broadcast_shapes(*(value.shape for value in env.values()))
        with np.errstate(all="ignore"):
            result = self._evaluate(env)
        return np.array(np.broadcast_to(np.asarray(result, dtype=float), shape))

    def __repr__(self) -> str:
        return f"Expression({self.text!r}, key={self.key!r}, variables={self.variables!r})"


def compile_expression(text: str | int | float, *, key: str,
                       variables: tuple[str, ...] = ("x",)) -> Expression:
    """Parse, check and compile ``text`` (the value of config key ``key``).

    A number is accepted and becomes its ``repr``. Raises :class:`ConfigError` naming
    ``key`` for anything that is not a whitelisted expression of ``variables``.
    """
    variables = tuple(variables)
    for name in variables:
        if not name.isidentifier() or name in _FUNCTIONS or name in _CONSTANTS:
            raise ValueError(f"bad expression variable name {name!r}")
    text = _as_text(text, key)
    if len(text) > MAX_LENGTH:
        raise ConfigError(f"{key}: expression is too long ({len(text)} characters, "
                          f"at most {MAX_LENGTH})")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{key}: cannot parse expression {text!r}: {exc.msg}") from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ConfigError(f"{key}: cannot parse expression {text!r}: "
                          f"{exc or type(exc).__name__}") from None
    depth = _depth(tree.body)
    if depth > MAX_DEPTH:
        raise ConfigError(f"{key}: expression is nested too deeply (depth {depth}, "
                          f"at most {MAX_DEPTH})")
    compiler = _Compiler(text.strip(), key, variables)
    evaluate = compiler.number(tree.body)
    return Expression(text, key, variables, frozenset(compiler.names), evaluate)


def _as_text(text, key: str) -> str:
    if isinstance(text, bool):
        raise ConfigError(f"{key} = {str(text).lower()}: must be an expression "
                          f"(a string) or a number, not a boolean")
    if isinstance(text, (int, float)):
        if not math.isfinite(text):
            raise ConfigError(f"{key} = {text!r}: must be a finite number")
        return repr(text)
    if not isinstance(text, str):
        raise ConfigError(f"{key}: must be an expression (a string) or a number, "
                          f"not {type(text).__name__}")
    return text


def _depth(root: ast.AST) -> int:
    """Longest chain of expression nodes below and including ``root`` (no recursion)."""
    deepest = 0
    stack = [(root, 1)]
    while stack:
        node, level = stack.pop()
        deepest = max(deepest, level)
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.expr):
                stack.append((child, level + 1))
            else:  # operators, keywords, comprehension clauses: look through them
                stack.append((child, level))
    return deepest


class _Compiler:
    """Turns a checked AST into closures ``f(env) -> array``."""

    def __init__(self, text: str, key: str, variables: tuple[str, ...]):
        self.text = text
        self.key = key
        self.variables = variables
        self.names: set[str] = set()

    # -- messages ---------------------------------------------------------------
    def _segment(self, node: ast.AST) -> str:
        segment = ast.get_source_segment(self.text, node) or type(node).__name__
        return segment if len(segment) <= 60 else segment[:57] + "..."

    def _refuse(self, node: ast.AST, what: str | None = None, hint: str = "") -> ConfigError:
        if what is None:
            what, hint = _NODE_NAMES.get(type(node), (type(node).__name__, ""))
        return ConfigError(f"{self.key}: {what} {self._segment(node)!r} is not allowed "
                           f"in an expression{hint}")

    def _refuse_operator(self, node: ast.AST, op: ast.AST) -> ConfigError:
        symbol = _OPERATOR_SYMBOLS.get(type(op), type(op).__name__)
        return ConfigError(f"{self.key}: operator {symbol!r} in {self._segment(node)!r} "
                           f"is not allowed (allowed: {_ALLOWED_OPERATORS})")

    # -- compilation ------------------------------------------------------------
    def number(self, node: ast.AST) -> Evaluator:
        """Compile ``node`` for use as a number (a comparison becomes 0.0 / 1.0)."""
        evaluate, boolean = self.compile(node)
        if boolean:
            return lambda env: np.asarray(evaluate(env), dtype=float)
        return evaluate

    def compile(self, node: ast.AST) -> tuple[Evaluator, bool]:
        """Compile ``node``; the flag says whether the result is boolean."""
        if isinstance(node, ast.Constant):
            return self._constant(node), False
        if isinstance(node, ast.Name):
            return self._name(node), False
        if isinstance(node, ast.BinOp):
            return self._binary(node), False
        if isinstance(node, ast.UnaryOp):
            return self._unary(node), False
        if isinstance(node, ast.Compare):
            return self._compare(node), True
        if isinstance(node, ast.Call):
            return self._call(node), False
        raise self._refuse(node)

    def _constant(self, node: ast.Constant) -> Evaluator:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = {bool: "boolean", str: "string", bytes: "bytes",
                    complex: "complex number"}.get(type(value), type(value).__name__)
            raise self._refuse(node, f"{kind} literal")
        try:
            number = np.float64(float(value))
        except OverflowError:
            raise self._refuse(node, "number", " (too large for a float)") from None
        return lambda env: number

    def _name(self, node: ast.Name) -> Evaluator:
        name = node.id
        if name in _CONSTANTS:
            value = _CONSTANTS[name]
            return lambda env: value
        if name in self.variables:
            self.names.add(name)
            return lambda env: env[name]
        allowed = ", ".join(self.variables + ALLOWED_CONSTANTS)
        hint = " (it is a function: call it)" if name in _FUNCTIONS else ""
        raise ConfigError(f"{self.key}: name {name!r} is not allowed in an expression "
                          f"(allowed: {allowed}){hint}")

    def _binary(self, node: ast.BinOp) -> Evaluator:
        function = _BINARY.get(type(node.op))
        if function is None:
            raise self._refuse_operator(node, node.op)
        if isinstance(node.op, ast.Pow):
            exponent = _literal_value(node.right)
            if exponent is not None and abs(exponent) > MAX_LITERAL_EXPONENT:
                raise ConfigError(f"{self.key}: exponent in {self._segment(node)!r} is "
                                  f"too large (at most {MAX_LITERAL_EXPONENT:g} in size)")
        left, right = self.number(node.left), self.number(node.right)
        return lambda env: function(left(env), right(env))

    def _unary(self, node: ast.UnaryOp) -> Evaluator:
        function = _UNARY.get(type(node.op))
        if function is None:
            raise self._refuse_operator(node, node.op)
        operand = self.number(node.operand)
        return lambda env: function(operand(env))

    def _compare(self, node: ast.Compare) -> Evaluator:
        functions = []
        for op in node.ops:
            function = _COMPARE.get(type(op))
            if function is None:
                raise self._refuse_operator(node, op)
            functions.append(function)
        operands = [self.number(node.left)] + [self.number(c) for c in node.comparators]
        if len(functions) == 1:
            function, (left, right) = functions[0], operands
            return lambda env: function(left(env), right(env))

        def chained(env):
            values = [operand(env) for operand in operands]
            result = functions[0](values[0], values[1])
            for i, function in enumerate(functions[1:], start=1):
                result = np.logical_and(result, function(values[i], values[i + 1]))
            return result

        return chained

    def _call(self, node: ast.Call) -> Evaluator:
        allowed = ", ".join(ALLOWED_FUNCTIONS)
        if not isinstance(node.func, ast.Name):
            raise ConfigError(f"{self.key}: call {self._segment(node)!r} is not allowed: "
                              f"only the functions {allowed} may be called, by name")
        name = node.func.id
        if name not in _FUNCTIONS:
            raise ConfigError(f"{self.key}: function {name!r} is not allowed "
                              f"(allowed: {allowed})")
        if node.keywords:
            raise ConfigError(f"{self.key}: keyword arguments in {self._segment(node)!r} "
                              f"are not allowed (pass arguments by position)")
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                raise self._refuse(arg)
        function, arity = _FUNCTIONS[name]
        if len(node.args) != arity:
            plural = "s" if arity > 1 else ""
            raise ConfigError(f"{self.key}: function {name!r} takes {arity} argument"
                              f"{plural}, got {len(node.args)} in {self._segment(node)!r}")
        if name == "where":
            condition = self.compile(node.args[0])[0]
            a, b = self.number(node.args[1]), self.number(node.args[2])
            return lambda env: function(condition(env), a(env), b(env))
        args = [self.number(arg) for arg in node.args]
        if arity == 1:
            (a,) = args
            return lambda env: function(a(env))
        if arity == 2:
            a, b = args
            return lambda env: function(a(env), b(env))
        a, b, c = args
        return lambda env: function(a(env), b(env), c(env))


def _literal_value(node: ast.AST) -> float | None:
    """The value of a numeric literal, possibly signed; ``None`` for anything else."""
    sign = 1.0
    while isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        if isinstance(node.op, ast.USub):
            sign = -sign
        node = node.operand
    if (isinstance(node, ast.Constant) and isinstance(node.value, (int, float))
            and not isinstance(node.value, bool)):
        try:
            return sign * float(node.value)
        except OverflowError:
            return math.inf
    return None
