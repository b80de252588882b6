"""Manufactured solutions for every exchange law x velocity law x rolling equation.

The method: pick smooth exact fields ``R(x, t) > 0`` and ``S(x, t)``, write the model of
``docs/model.md`` for them with sympy, and take the residuals as sources::

    s_R = dR/dt - rhs_R(R, S)        rhs_R = -d(vR)/dx - E                 (conservative)
                                     rhs_R = -d(vR)/dx + D d2R/dx2 - E/rho_s  (bcre, eq. B1)
    s_S = dS/dt - E(R, S)

The sources are printed into the config's expression language (:func:`to_expression`)
and reach the solver through the public ``[source]`` table, the initial state through
``[initial]``: the study runs exactly what a user runs.  The formulas here are written
from ``docs/model.md`` and do not import :mod:`bcre_mol`'s laws, so they check them.

Exact solutions (domain ``[0, 1]``, ``t`` in ``[0, t_end]``):

``open`` (boundaries ``inflow-outflow``, ``inflow-outflow-free``, ``inflow-outflow-fixed``)::

    R = 1 + a(t) (1 - cos(pi x)),           a(t) = 3/10 + sin(2 t)/10
    S = 1 - 6/5 x + b(t) sin(pi x)^4,        b(t) = (1 + t)/20

  ``dS/dx`` lies in ``[-1.5, -0.9]`` (one sign: ``|dS/dx|`` is smooth and the ``slope``
  velocity stays on its downhill branch), ``R`` is monotone in ``x`` (no interior
  extremum for the MUSCL limiter to clip) and every velocity law is positive.  Why the
  boundaries keep the order:

  * rolling, left ``inflow``: ``R(0, t) = 1`` and ``dR/dx(0, t) = 0`` for all ``t``,
    and ``v(0, t)`` is constant (for ``equivalent`` because ``dS/dx(0) = -6/5`` and
    ``d2S/dx2(0) = 0`` at all times), so the exact flux through ``x = 0`` is the
    constant ``inflow_flux = v(0) R(0)`` that the config prescribes (the diffusive
    flux ``-D dR/dx`` vanishes there).
  * rolling, right ``outflow``: the ghost copies the last cell; ``R`` is even about
    ``x = 1`` (``dR/dx(1) = 0``), so the first ghost equals the exact value and the
    upwind face state is second order.
  * static phase: ``sin(pi x)^4`` vanishes to fourth order at both ends, so ``S`` is
    linear there up to ``O(dx^4)``: the ``free`` ghosts (linear extrapolation) are
    exact to that order, and ``S(0, t) = 1``, ``S(1, t) = -1/5`` at all times are the
    ``fixed`` face values.  The exchange laws make ``S`` obey a Hamilton-Jacobi
    equation whose characteristics run *uphill* (to ``-x``): ``x = 1`` is where they
    enter, so a well-posed problem holds ``S`` there.  ``inflow-outflow`` is that
    problem: static ``free`` on the left, where characteristics leave, and ``fixed``
    on the right.  ``inflow-outflow-free`` (``free`` on both sides) gives no data at
    the entry end; with the curvature term ``kappa`` it still converges at the formal
    order for the laws run with it here, but without diffusion in ``R``
    (``bcre``/``equivalent``/``conservative``) the errors made at the downhill end
    accumulate there and the order drops to 1: a property of that boundary
    condition, not of the scheme.  ``inflow-outflow-fixed`` holds both ends.

``periodic``::

    R = 1 + 3/10 sin(2 pi x - t),            S = (1 + t/2)/5 cos(2 pi x)

  used for the laws that stay smooth on a periodic ``S`` (which must change slope
  sign): exchanges ``bcre``, ``boutreux``, ``thermodynamic`` with velocities
  ``constant``, ``gradient``.  ``alamino-prado`` and ``equivalent`` (``|dS/dx|``) and
  ``slope`` (switching branch at ``dh/dx = 0``) are not smooth there and are verified
  on ``open``.

Schemes: ``first`` = ``upwind1`` advection + ``upwind`` slope (formal order 1),
``second`` = ``muscl`` (the default limiter) + ``central`` slope (formal order 2).  Initial state
and sources are evaluated at the cell centres and compared with the exact solution
there: point values for cell averages, an ``O(dx^2)`` difference consistent with both.
"""
from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import sympy as sp
from sympy.printing.str import StrPrinter

from bcre_mol.config.expressions import compile_expression

__all__ = [
    "EXCHANGES", "VELOCITIES", "ROLLINGS", "SCHEMES", "BOUNDARIES", "PARAMETERS",
    "ManufacturedCase", "manufactured_case", "all_cases", "quick_cases", "to_expression",
    "check_expression", "model_terms",
]

x, t = sp.symbols("x t", real=True)

EXCHANGES = ("bcre", "boutreux", "alamino-prado", "thermodynamic")
VELOCITIES = ("constant", "gradient", "slope", "equivalent")
ROLLINGS = ("conservative", "bcre")
#: scheme name -> (numerics.advection, numerics.slope, formal order)
SCHEMES = {"first": ("upwind1", "upwind", 1), "second": ("muscl", "central", 2)}
#: boundary name -> (static_left, static_right); "periodic" is periodic for both fields
BOUNDARIES = {"inflow-outflow": ("free", "fixed"), "inflow-outflow-free": ("free", "free"),
              "inflow-outflow-fixed": ("fixed", "fixed"), "periodic": None}
#: laws that stay smooth on a periodic domain (see the module docstring)
PERIODIC_EXCHANGES = ("bcre", "boutreux", "thermodynamic")
PERIODIC_VELOCITIES = ("constant", "gradient")

#: parameters as exact rationals: the same numbers go into sympy and (as floats) the config
PARAMETERS = {
    "gamma": sp.Integer(1), "kappa": sp.Rational(1, 20), "xi": sp.Rational(1, 2),
    "rho_s": sp.Integer(2), "rho_r": sp.Integer(1), "tan_theta_r": sp.Rational(1, 5),
    "v": sp.Integer(1), "alpha": sp.Rational(-1, 10), "beta": sp.Rational(1, 5),
    "delta": sp.Integer(1), "v_s": sp.Rational(1, 10), "beta_e": sp.Integer(1),
}
DIFFUSION = sp.Rational(1, 20)   # D of the bcre rolling equation
X_MIN, X_MAX = 0.0, 1.0
T_END = 0.5
CELLS = (20, 40, 80, 160)
RTOL, ATOL = 1e-10, 1e-12


# ----------------------------------------------------------------------------- printer
class _WhitelistPrinter(StrPrinter):
    """sympy -> the config's expression language (``bcre_mol.config.expressions``).

    Floats keep all 17 digits, rationals stay ``p/q`` (one correctly rounded division),
    ``Abs Max Min Piecewise sign Heaviside Mod`` become ``abs maximum minimum where``
    and ``%``, hyperbolic and reciprocal trigonometric functions are rewritten with
    ``exp``/``sin``/``cos``; anything else (other symbols, other functions, complex
    numbers, infinities) raises ``ValueError``.  Long sums and products are printed
    as balanced trees so that the parse depth stays logarithmic.
    """

    _direct = {"exp", "log", "sin", "cos", "tan", "tanh"}

    def __init__(self, variables):
        super().__init__({"full_prec": True})
        self.variables = set(variables)

    def emptyPrinter(self, expr):
        raise ValueError(f"cannot express {expr!r} in the config expression language")

    def _print_Symbol(self, expr):
        if expr.name not in self.variables:
            raise ValueError(f"symbol {expr.name!r} is not one of {sorted(self.variables)}")
        return expr.name

    def _print_Float(self, expr):
        value = float(expr)
        if not np.isfinite(value):
            raise ValueError(f"non-finite number {expr}")
        return repr(value)

    def _print_Exp1(self, expr):
        return "exp(1)"

    def _print_Pi(self, expr):
        return "pi"

    def _refuse(self, expr):
        raise ValueError(f"cannot express {expr} in the config expression language")

    _print_ImaginaryUnit = _print_Infinity = _print_NegativeInfinity = _refuse
    _print_ComplexInfinity = _print_NaN = _print_Derivative = _print_Integral = _refuse
    _print_And = _print_Or = _print_Not = _print_BooleanTrue = _print_BooleanFalse = _refuse

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name in self._direct:
            return f"{name}({self._print(expr.args[0])})"
        rewritten = {"sinh": lambda a: (sp.exp(a) - sp.exp(-a)) / 2,
                     "cosh": lambda a: (sp.exp(a) + sp.exp(-a)) / 2,
                     "sec": lambda a: 1 / sp.cos(a), "csc": lambda a: 1 / sp.sin(a),
                     "cot": lambda a: sp.cos(a) / sp.sin(a)}.get(name)
        if rewritten is None:
            raise ValueError(f"function {name!r} is not in the expression whitelist")
        return self._print(rewritten(expr.args[0]))

    def _print_Abs(self, expr):
        return f"abs({self._print(expr.args[0])})"

    def _nest(self, name, args):
        args = list(args)
        if len(args) == 1:
            return self._print(args[0])
        half = len(args) // 2
        return f"{name}({self._nest(name, args[:half])}, {self._nest(name, args[half:])})"

    def _print_Max(self, expr):
        return self._nest("maximum", expr.args)

    def _print_Min(self, expr):
        return self._nest("minimum", expr.args)

    def _print_sign(self, expr):
        a = self._print(expr.args[0])
        return f"where(({a}) > 0, 1, where(({a}) < 0, -1, 0))"

    def _print_Heaviside(self, expr):
        a = self._print(expr.args[0])
        half = self._print(expr.args[1]) if len(expr.args) > 1 else "1/2"
        return f"where(({a}) > 0, 1, where(({a}) < 0, 0, {half}))"

    def _print_Mod(self, expr):
        a, b = expr.args
        return f"(({self._print(a)}) % ({self._print(b)}))"

    def _print_Relational(self, expr):
        ops = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "==": "==", "!=": "!="}
        op = ops.get(expr.rel_op)
        if op is None:
            self._refuse(expr)
        return f"({self._print(expr.lhs)}) {op} ({self._print(expr.rhs)})"

    def _print_Piecewise(self, expr):
        *pieces, (last, cond) = expr.args
        if cond is not sp.true:
            raise ValueError(f"{expr}: a Piecewise needs a final (value, True) branch")
        out = self._print(last)
        for value, condition in reversed(pieces):
            out = f"where({self._print(condition)}, {self._print(value)}, {out})"
        return out

    def _print_Add(self, expr, order=None):
        terms = list(expr.as_ordered_terms())
        if len(terms) <= 6:
            return super()._print_Add(expr, order=order)
        half = len(terms) // 2
        left = self._print(sp.Add(*terms[:half], evaluate=False))
        right = self._print(sp.Add(*terms[half:], evaluate=False))
        return f"({left}) + ({right})"

    def _print_Mul(self, expr):
        factors = list(expr.args)
        if len(factors) <= 6:
            return super()._print_Mul(expr)
        half = len(factors) // 2
        left = self._print(sp.Mul(*factors[:half], evaluate=False))
        right = self._print(sp.Mul(*factors[half:], evaluate=False))
        return f"({left}) * ({right})"


def to_expression(expr, variables=("x", "t")) -> str:
    """Print the sympy expression ``expr`` in the whitelist language of config files."""
    return _WhitelistPrinter(variables).doprint(sp.sympify(expr))


def check_expression(expr, text: str, variables=("x", "t"), *, samples=None,
                     rtol: float = 1e-11) -> float:
    """Evaluate ``text`` with :mod:`bcre_mol.config.expressions` and ``expr`` with sympy's
    ``lambdify`` at ``samples`` (``{name: array}``, default a grid on the validation
    domain); raise ``AssertionError`` unless they agree to ``rtol`` (relative to the
    largest value); return the largest difference."""

    if samples is None:
        xs, ts = np.meshgrid(np.linspace(X_MIN, X_MAX, 41), np.linspace(0.0, T_END, 7))
        samples = {"x": xs.ravel(), "t": ts.ravel()}
    samples = {k: np.asarray(samples[k], float) for k in variables}
    ours = compile_expression(text, key="check", variables=tuple(variables))(**samples)
    symbols = [sp.Symbol(v, real=True) for v in variables]
    theirs = sp.lambdify(symbols, sp.sympify(expr).subs(
        {sp.Symbol(v): s for v, s in zip(variables, symbols)}), "numpy")(
        *(samples[v] for v in variables))
    theirs = np.broadcast_to(np.asarray(theirs, float), ours.shape)
    diff = float(np.max(np.abs(ours - theirs), initial=0.0))
    scale = max(1.0, float(np.max(np.abs(theirs), initial=0.0)))
    if not diff <= rtol * scale:
        raise AssertionError(f"printed expression differs from sympy by {diff:.3g}: {text}")
    return diff


# ------------------------------------------------------------------------- the model
def model_terms(R, S, exchange: str, velocity: str, rolling: str, p=None, D=None,
                resolve=None):
    """``(v, E, rhs_R)`` of ``docs/model.md`` for the fields ``R, S`` (sympy, in ``x, t``).

    ``rhs_R`` is ``dR/dt`` without sources.  ``R > 0`` is assumed (``max(R, 0) = R``).
    ``resolve`` (optional) maps ``v`` and ``E`` before ``rhs_R`` differentiates them,
    e.g. to replace ``|dS/dx|`` by ``-dS/dx`` where the slope has one sign.
    """
    p = PARAMETERS if p is None else p
    D = DIFFUSION if D is None else D
    resolve = resolve or (lambda e: e)
    Rx, Sx, Sxx = sp.diff(R, x), sp.diff(S, x), sp.diff(S, x, 2)
    shield = R * p["xi"] / (R + p["xi"])
    repose = p["gamma"] * (p["rho_s"] * p["tan_theta_r"] - sp.Abs(Sx)) + p["kappa"] * Sxx
    if velocity == "constant":
        v = p["v"]
    elif velocity == "gradient":
        v = p["alpha"] * Rx + p["beta"] * R + p["delta"]
    elif velocity == "slope":
        # downhill branch: the exact solutions keep dh/dx < 0 (checked by the builder)
        v = p["alpha"] * Rx + p["beta"] * R + p["delta"]
    elif velocity == "equivalent":
        v = -(p["xi"] / p["beta_e"]) / (R + p["xi"]) * repose
    else:
        raise ValueError(f"unknown velocity law {velocity!r}")
    slope = p["gamma"] * (Sx + p["rho_s"] * p["tan_theta_r"]) + p["kappa"] * Sxx
    if exchange == "bcre":
        E = R * slope
    elif exchange == "boutreux":
        E = shield * slope
    elif exchange == "alamino-prado":
        E = shield * repose
    elif exchange == "thermodynamic":
        E = -p["beta_e"] * v * R
    else:
        raise ValueError(f"unknown exchange law {exchange!r}")
    v, E = resolve(sp.sympify(v)), resolve(E)
    if rolling == "conservative":
        rhs = -sp.diff(v * R, x) - E
    elif rolling == "bcre":
        rhs = -sp.diff(v * R, x) + D * sp.diff(R, x, 2) - E / p["rho_s"]
    else:
        raise ValueError(f"unknown rolling equation {rolling!r}")
    return v, E, rhs


def _solution(name: str):
    """The exact ``(R, S)`` of the module docstring."""
    if name == "open":
        a = sp.Rational(3, 10) + sp.sin(2 * t) / 10
        b = (1 + t) / 20
        return (1 + a * (1 - sp.cos(sp.pi * x)),
                1 - sp.Rational(6, 5) * x + b * sp.sin(sp.pi * x) ** 4)
    if name == "periodic":
        return (1 + sp.Rational(3, 10) * sp.sin(2 * sp.pi * x - t),
                (1 + t / 2) / 5 * sp.cos(2 * sp.pi * x))
    raise ValueError(f"unknown manufactured solution {name!r}")


def _sample_grid(n=201, m=11):
    xs, ts = np.meshgrid(np.linspace(X_MIN, X_MAX, n), np.linspace(0.0, T_END, m))
    return xs.ravel(), ts.ravel()


def _numeric(expr):
    f = sp.lambdify((x, t), expr, "numpy")
    xs, ts = _sample_grid()
    return np.broadcast_to(np.asarray(f(xs, ts), float), xs.shape)


def _resolve_abs(expr):
    """Replace ``Abs(u)`` by ``u`` or ``-u`` where ``u`` has one strict sign over the
    sampled space-time domain (keeps the sources short and smooth); others stay."""
    for node in sorted(expr.atoms(sp.Abs), key=sp.count_ops):
        values = _numeric(node.args[0])
        if np.all(values > 0):
            expr = expr.subs(node, node.args[0])
        elif np.all(values < 0):
            expr = expr.subs(node, -node.args[0])
    return expr


def _short(expr):
    """The shortest of a few cheap equivalent printings (the config caps expressions
    at 1000 characters; ``simplify`` would be far too slow to run per study)."""
    candidates = [to_expression(expr)]
    for transform in (sp.factor_terms, sp.together):
        try:
            candidates.append(to_expression(transform(expr)))
        except ValueError:
            pass
    return min(candidates, key=len)


@dataclass(frozen=True)
class _Derived:
    R: object
    S: object
    v: object
    E: object
    source_R: str
    source_S: str
    initial_R: str
    initial_S: str
    inflow_flux: float
    static_values: tuple[float, float]
    exact: Callable = field(repr=False, compare=False)


@functools.lru_cache(maxsize=None)
def _derive(exchange: str, velocity: str, rolling: str, solution: str) -> _Derived:
    """Symbolic sources for one law combination and one exact solution, checked."""
    R, S = _solution(solution)
    v, E, rhs = model_terms(R, S, exchange, velocity, rolling, resolve=_resolve_abs)
    p = PARAMETERS
    # the assumptions behind the smooth exact solution, checked on a space-time sample
    if np.any(_numeric(R) <= 0):
        raise AssertionError("manufactured R must be positive")
    if np.any(_numeric(v + 0 * x) <= 0):
        raise AssertionError(f"velocity {velocity} must be positive for {solution}")
    if velocity == "slope" and np.any(_numeric(sp.diff(S, x) / p["rho_s"]) >= 0):
        raise AssertionError("slope velocity: dh/dx must stay < 0 (one branch)")
    sR = _resolve_abs(sp.diff(R, t) - rhs)
    sS = _resolve_abs(sp.diff(S, t) - E)
    texts = {"source.R": (sR, _short(sR)), "source.S": (sS, _short(sS)),
             "initial.R": (R.subs(t, 0), to_expression(R.subs(t, 0), ("x",))),
             "initial.S": (S.subs(t, 0), to_expression(S.subs(t, 0), ("x",)))}
    for key, (expr, text) in texts.items():
        if len(text) > 1000:
            raise AssertionError(f"{key}: {len(text)} characters, over the config limit")
        check_expression(expr, text, ("x", "t") if key.startswith("source") else ("x",))
    flux, edges = 0.0, (0.0, 0.0)
    if solution == "open":
        F0 = _resolve_abs((v * R - (DIFFUSION * sp.diff(R, x) if rolling == "bcre" else 0))
                          .subs(x, 0))
        values = sp.lambdify(t, F0, "numpy")(np.linspace(0, T_END, 11))
        values = np.broadcast_to(np.asarray(values, float), (11,))
        if np.ptp(values) > 1e-13 * max(1.0, abs(values[0])):
            raise AssertionError("the exact flux through x = 0 must be constant in time")
        flux = float(values[0])
        # the static face values held by a 'fixed' boundary must not change either
        ends = [sp.lambdify(t, S.subs(x, xe), "numpy")(np.linspace(0, T_END, 11))
                for xe in (X_MIN, X_MAX)]
        ends = [np.broadcast_to(np.asarray(e, float), (11,)) for e in ends]
        if max(np.ptp(e) for e in ends) > 1e-13:
            raise AssertionError("the exact S at the ends must be constant in time")
        edges = (float(ends[0][0]), float(ends[1][0]))
    fR, fS = sp.lambdify((x, t), R, "numpy"), sp.lambdify((x, t), S, "numpy")

    def exact(xv, tv):
        xv = np.asarray(xv, float)
        return (np.broadcast_to(fR(xv, tv), xv.shape).astype(float),
                np.broadcast_to(fS(xv, tv), xv.shape).astype(float))

    return _Derived(R, S, v, E, texts["source.R"][1], texts["source.S"][1],
                    texts["initial.R"][1], texts["initial.S"][1], flux, edges, exact)


# ------------------------------------------------------------------------------ cases
@dataclass(frozen=True, eq=False)
class ManufacturedCase:
    """One manufactured-solution study: a variant, a boundary, a scheme.

    :meth:`config` gives the run's config dict on ``cells`` cells; :attr:`exact`
    ``(x, t) -> (R, S)`` the exact solution; :attr:`formal_order` what the observed
    order must reach.
    """

    exchange: str
    velocity: str
    rolling: str
    boundary: str
    scheme: str
    derived: _Derived = field(repr=False)
    cells: tuple[int, ...] = CELLS
    t_end: float = T_END

    @property
    def name(self) -> str:
        """``exchange/velocity/rolling``: the laws the case checks."""
        return f"{self.exchange}/{self.velocity}/{self.rolling}"

    @property
    def label(self) -> str:
        """The name with the boundary and the scheme, as the report prints it."""
        return f"{self.name} [{self.boundary}, {self.scheme}]"

    @property
    def advection(self) -> str:
        """The ``numerics.advection`` of the case's scheme."""
        return SCHEMES[self.scheme][0]

    @property
    def slope(self) -> str:
        """The ``numerics.slope`` of the case's scheme."""
        return SCHEMES[self.scheme][1]

    @property
    def formal_order(self) -> int:
        """The order the scheme should show on smooth data."""
        return SCHEMES[self.scheme][2]

    @property
    def exact(self) -> Callable:
        """``exact(x, t) -> (R, S)``: the manufactured solution."""
        return self.derived.exact

    @property
    def sources(self) -> dict[str, str]:
        """The sources ``R``, ``S`` (expressions of ``x`` and ``t``) that make
        :attr:`exact` the solution."""
        return {"R": self.derived.source_R, "S": self.derived.source_S}

    def config(self, cells: int | None = None) -> dict:
        """The config (a dict for :func:`bcre_mol.simulate`) of this study."""
        d = self.derived
        params = {k: float(v) for k, v in PARAMETERS.items()}
        params["diffusion"] = float(DIFFUSION) if self.rolling == "bcre" else 0.0
        if self.boundary == "periodic":
            boundary = {"left": "periodic", "right": "periodic"}
        else:
            static_left, static_right = BOUNDARIES[self.boundary]
            boundary = {"left": "inflow", "right": "outflow", "inflow_flux": d.inflow_flux,
                        "static_left": static_left, "static_right": static_right}
            if static_left == "fixed":
                boundary["static_left_value"] = d.static_values[0]
            if static_right == "fixed":
                boundary["static_right_value"] = d.static_values[1]
        return {
            "title": f"manufactured {self.label}",
            "grid": {"x_min": X_MIN, "x_max": X_MAX, "cells": int(cells or self.cells[-1])},
            "model": {"exchange": self.exchange, "velocity": self.velocity,
                      "rolling": self.rolling},
            "parameters": params,
            "boundary": boundary,
            "initial": {"R": d.initial_R, "S": d.initial_S},
            "source": {"R": d.source_R, "S": d.source_S},
            "time": {"t_end": self.t_end, "outputs": 2},
            "numerics": {"advection": self.advection, "slope": self.slope},  # default limiter
            # periodic: the wrap-around rules out 'band'; GMRES with the analytic
            # Jacobian as preconditioner is the faster of the other two here
            "solver": {"rtol": RTOL, "atol": ATOL,
                       "linear_solver": "gmres" if self.boundary == "periodic" else "auto"},
        }


def manufactured_case(exchange: str, velocity: str, rolling: str = "conservative", *,
                      boundary: str = "inflow-outflow", scheme: str = "second",
                      cells=CELLS) -> ManufacturedCase:
    """The study of one law combination on one boundary with one scheme."""
    if boundary not in BOUNDARIES:
        raise ValueError(f"unknown boundary {boundary!r}; allowed {BOUNDARIES}")
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; allowed {tuple(SCHEMES)}")
    solution = "periodic" if boundary == "periodic" else "open"
    if solution == "periodic" and (exchange not in PERIODIC_EXCHANGES
                                   or velocity not in PERIODIC_VELOCITIES):
        raise ValueError(f"{exchange}/{velocity} is not smooth on a periodic domain "
                         f"(|dS/dx| or the slope switch); use boundary='inflow-outflow'")
    derived = _derive(exchange, velocity, rolling, solution)
    return ManufacturedCase(exchange, velocity, rolling, boundary, scheme, derived,
                            tuple(int(n) for n in cells))


def all_cases() -> list[ManufacturedCase]:
    """Every study of the full report: all 64 law combinations x schemes on
    ``inflow-outflow``; ``inflow-outflow-free`` for each exchange law (constant
    velocity), ``inflow-outflow-fixed`` for ``alamino-prado`` with two velocities; the
    periodic-smooth laws on ``periodic``."""
    out = [manufactured_case(e, v, r, boundary="inflow-outflow", scheme=s)
           for e, v, r, s in itertools.product(EXCHANGES, VELOCITIES, ROLLINGS, SCHEMES)]
    out += [manufactured_case(e, "constant", "conservative", boundary="inflow-outflow-free",
                              scheme=s) for e, s in itertools.product(EXCHANGES, SCHEMES)]
    out += [manufactured_case("alamino-prado", v, "conservative",
                              boundary="inflow-outflow-fixed", scheme=s)
            for v, s in itertools.product(("constant", "equivalent"), SCHEMES)]
    out += [manufactured_case(e, v, r, boundary="periodic", scheme=s)
            for e, v, r, s in itertools.product(PERIODIC_EXCHANGES, PERIODIC_VELOCITIES,
                                                ROLLINGS, SCHEMES)]
    return out


def quick_cases() -> list[ManufacturedCase]:
    """A subset for ``--quick``: each exchange law and each velocity law once (paired
    diagonally, rolling alternating), both schemes, on ``inflow-outflow``; one case on
    each of the other boundaries."""
    pairs = [("bcre", "constant", "conservative"), ("boutreux", "gradient", "bcre"),
             ("alamino-prado", "slope", "conservative"), ("thermodynamic", "equivalent", "bcre")]
    out = [manufactured_case(e, v, r, scheme=s)
           for (e, v, r), s in itertools.product(pairs, SCHEMES)]
    out.append(manufactured_case("boutreux", "constant", "conservative",
                                 boundary="inflow-outflow-free", scheme="second"))
    out.append(manufactured_case("alamino-prado", "equivalent", "conservative",
                                 boundary="inflow-outflow-fixed", scheme="second"))
    out += [manufactured_case("boutreux", "gradient", "bcre", boundary="periodic", scheme=s)
            for s in SCHEMES]
    return out
