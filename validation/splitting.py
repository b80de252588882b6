"""Operator-splitting reference solver: the paper's appendix, as written.

``simulate(config, dt, splitting="lie" | "strang")`` takes the same config as
:func:`bcre_mol.simulate` and returns the same Dataset layout
(``attrs["method"] = "splitting"``), so ``mol - split`` is one line of xarray.  It
shares with the method-of-lines solver only the config, the ghost-cell builder
(:func:`bcre_mol.pipeline.problem.ghost_cells`), the stencils of :mod:`bcre_mol.discretisation`, the
initial state, the sources and the output writer; the time integration is the
appendix's, not CVODE.

Variables
---------
The appendix writes the split in heights ``r`` and ``h``; this module steps the mass
variables ``R = rho_r r`` and ``S = rho_s h`` of the main solver, so the state, the
exchange laws and the mass balance are literally the same.  The change of variables
only rescales coefficients (``r_t = f r_x + g r_xx + q / rho_r + rho_r k r_x^2``,
``h_t = a h_xx + b h_x + e0 / rho_s``): ``f, g, a, b`` are the same in both, and for
``rho_s = rho_r = 1`` the two coincide.

The split
---------
With the static phase ``S`` frozen, the rolling equation
``dR/dt = -d(vR)/dx + D d2R/dx2 - phi E + s_R`` (``phi = 1`` conservative, MC;
``phi = 1/rho_s`` and ``D`` for the original ``bcre`` rolling, B1) is split into::

    L1 = f(R) dR/dx      L2 = g(R) d2R/dx2      L3 = q(R, x, t)      L4 = k (dR/dx)^2

and, with ``R`` frozen, the static equation ``dS/dt = E + s_S`` into::

    L1 = a d2S/dx2       L2 = b dS/dx           L3 = e0(x) + s_S(x, t)

``e0`` is what the appendix leaves unsplit (the constant exchange part
``C gamma rho_s tan_theta_r``, or the whole exchange when it does not involve ``S``);
it goes with ``L3``.  Below ``C(R) = R+`` for ``bcre``, ``c(R) = R+ xi /
(R+ + xi)`` for the shielded laws (``R+ = max(R, 0)``), and, with ``S`` frozen,
``B(x) = gamma (dS/dx + rho_s tan_theta_r) + kappa d2S/dx2`` (``bcre``, ``boutreux``)
or ``B(x) = gamma (rho_s tan_theta_r - |dS/dx|) + kappa d2S/dx2`` (``alamino-prado``).

Velocity law (the flux ``-d(vR)/dx``), eq. IS1 and the end of section 5:

==============  ==============================  ===========  ======  ==================
``velocity``    f                               g            k       q
==============  ==============================  ===========  ======  ==================
``constant``    ``-v``                          0            0       0
``gradient``    ``-(2 beta R + delta)``         ``-alpha R`` ``-alpha``  0
``equivalent``  ``-w xi / (R+ + xi)^2``         0            0       ``-w_x R+ / (R+ + xi)``
``slope``       not expressible: ConfigError (below)
==============  ==============================  ===========  ======  ==================

with, for ``equivalent``, ``v = w(x) / (R+ + xi)``, ``w = -(xi / beta_e) B_AP(x)``
(``B_AP`` the ``alamino-prado`` bracket of the frozen ``S``) and ``w_x`` its derivative:
``-d(vR)/dx = f dR/dx + q`` exactly.  ``rolling = "bcre"`` adds ``D`` to ``g``.

Exchange law ``E = dS/dt`` (``-phi E`` in the rolling equation):

===================================  =======================  ====================================  ==========================
``exchange``                         rolling: f, q            static: a, b                          static: e0
===================================  =======================  ====================================  ==========================
``bcre``                             ``q = -phi R+ B``        ``a = kappa R+``, ``b = gamma R+``    ``gamma R+ rho_s tan``
``boutreux``                         ``q = -phi c B``         ``a = kappa c``, ``b = gamma c``      ``gamma c rho_s tan``
``alamino-prado``                    ``q = -phi c B``         ``a = kappa c``,                      ``gamma c rho_s tan``
                                                              ``b = -gamma c sign(dS/dx)``
``thermodynamic``, ``constant``      ``q = phi beta_e v R+``  0, 0                                  ``-beta_e v R+``
``thermodynamic``, ``gradient``      ``f += phi beta_e alpha R+``,   0, 0                           ``-beta_e (alpha R_x + beta R
                                     ``q = phi beta_e (beta R + delta) R+``                         + delta) R+``
``thermodynamic``, ``equivalent``    as ``alamino-prado``     as ``alamino-prado``                  as ``alamino-prado``
===================================  =======================  ====================================  ==========================

(``thermodynamic`` uses the erosion sign ``E = -beta_e v R+`` of
:func:`bcre_mol.laws.exchange.thermodynamic`; with the ``equivalent`` velocity it *is* the
``alamino-prado`` law term for term, which is how it is split.)  ``sign(dS/dx)`` is
frozen over the ``L2`` sub-step, as the appendix's constant ``b``.

What cannot be split: ``velocity = "slope"`` jumps from the gradient law to ``v_s``
where ``dh/dx`` changes sign, so ``d(vR)/dx`` carries a concentrated term
``R [v] delta(x - x_s)`` that piles grains up against the barrier (figure 5).  No
``f(r) dr/dx + g d2r/dx2 + q(r) + k (dr/dx)^2`` with coefficients that are functions of
``r`` expresses it; the appendix's form would advect ``R`` at two speeds and converge to
another, mass-losing solution, so the config is rejected with a :class:`ConfigError`.

Sub-step schemes (vectorised; no loop over cells)
-------------------------------------------------
* ``L1``, ``L2`` of the rolling equation: linearised Crank-Nicolson.  The coefficients of
  the linear system are frozen at the start of the sub-step, as the Jacobian of the
  operator there, ``(I - tau/2 J(u^n)) (u^{n+1} - u^n) = tau L(u^n)`` with
  ``J = f(u^n) D0 + diag(f'(u^n) D0 u^n)`` (Beam-Warming linearisation).  It is one
  tridiagonal solve, like the Picard variant ``f(u^n) D0 (u^n + u^{n+1}) / 2``, but its
  local error is ``O(tau^3)`` even when ``f`` or ``g`` depend on ``R`` (the Picard one is
  ``O(tau^2)``, which would cap Strang splitting at first order).  ``D0``, ``D2`` are the
  central differences of :mod:`bcre_mol.discretisation.stencils`.
* ``L3``: classical RK4, pointwise.
* ``L4``: FTCS (forward Euler, ``D0``) for Lie; for Strang two FTCS stages (explicit
  midpoint rule), since forward Euler alone has local error ``O(tau^2)`` and would make
  Strang first order whenever ``alpha != 0``.
* static ``L1``: Crank-Nicolson (exact for the linear ``a d2S/dx2``, ``a`` frozen since
  ``R`` is).  Static ``L2``: two-step (Richtmyer) Lax-Wendroff,
  ``S_{f}^{1/2} = mean + tau/2 b_f D S``, ``S_i += tau b_i (S_{i+1/2} - S_{i-1/2}) / dx``,
  second order for variable ``b(x)``; stable for ``max |b| tau / dx <= 1``
  (``attrs["cfl_lax_wendroff"]``).  Its ``tau^2`` term is the compact
  ``b (b S_x)_x`` stencil, not the square of the semi-discrete ``b D0``, so against the
  main solver *on the same grid* it adds ``O(dt dx^2)`` to the ``O(dt^2)`` of Strang:
  first order in ``dt`` with a ``dx^2`` coefficient, visible only when ``dt`` is small
  and ``b`` large (it is ``O(dx^3)`` when ``dt ~ dx``).  Static ``L3``: RK4, exact here
  (its right-hand side does not depend on ``S``).

Tridiagonal systems are solved by :func:`scipy.linalg.solve_banded`; with periodic
boundaries the matrix is cyclic and is solved by Sherman-Morrison on two banded solves.

Space: every derivative is central and second order (``D0``, ``D2``; ``|dS/dx|`` is
``|D0 S|``), including the ``dS/dx`` in ``B`` and in ``w``, so that as ``dt -> 0`` the
static step's ``a D2 S + b D0 S + e0`` (Lax-Wendroff tends to ``b D0 S``) is exactly the
``E`` the rolling step removed.  ``numerics.advection``, ``limiter`` and ``slope`` are
options of the main solver and are ignored here; on smooth data the main solver with
``muscl`` and ``slope = "central"`` approximates the same PDE to the same order.
The ``v`` and ``exchange`` output fields are evaluated from the state by the main
solver's system with ``slope = "central"``.

Order of the operators
----------------------
Lie: one step ``dt`` is rolling ``L1, L2, L3, L4`` (static phase frozen) then static
``L1, L2, L3`` (rolling phase frozen), the appendix's order.  Strang: the same sequence
over ``dt/2``, the last operator over ``dt``, then the sequence backwards over ``dt/2``.
Operators that vanish identically for the chosen laws are skipped.  Sub-steps that read
the time (sources) run over their own time interval.  The step is ``dt`` reduced so that
every output interval holds a whole number of steps (``attrs["dt_used"]``).

Boundaries
----------
Ghost values come from :func:`bcre_mol.pipeline.problem.ghost_cells`, as in the main solver
(``outflow``: zero-gradient, ``periodic``, the static ``free`` / ``fixed``).  The main
solver imposes ``wall`` and ``inflow`` as face *fluxes* (0, ``inflow_flux``); the
non-conservative split has no face flux, so where the velocity at such a face points
into the domain the face value ``R_b = F_b / v_b`` is imposed instead (odd ghosts about
``R_b``, :class:`discretisation.GhostCells`), with ``v_b`` the face velocity at the start
of the sub-step (first order).  Where it points out of the domain (grains running into a
wall) the concentrated layer the wall would hold is not expressible either: the ghosts
of ``ghost_cells`` are used and the grains that leave show up in ``mass_error``.

Mass balance and its error
--------------------------
``source`` is accumulated exactly as the RK4 sub-steps add it (Simpson's rule on each
sub-step); ``inflow`` is the prescribed ``inflow_flux (t - t0)``; ``outflow`` is the
right-face flux ``v_b R_{n-1}`` (the main solver's upwind flux with the zero-gradient
ghost), by the trapezoidal rule on each step.  ``mass_error`` is then what the scheme
itself does not conserve, and it is *not* round-off:

1. the exchange is applied twice, with ``S`` frozen in the rolling step and with ``R``
   frozen in the static step, at different intermediate states: ``O(dt)`` for Lie,
   ``O(dt^2)`` for Strang, plus for both the ``O(dt dx^2)`` by which Lax-Wendroff's
   ``tau^2`` term departs from the rolling step's ``b D0 S`` (above);
2. the rolling flux divergence is spread over ``L1, L2, L4`` (``-alpha (R R_x)_x`` is
   ``L2 + L4``), integrated at different intermediate states: same orders;
3. non-conservative central differences ``f_i D0 R_i``, ``g_i D2 R_i`` with variable
   ``f, g`` are not telescoping sums: ``O(dx^2)`` on smooth data and independent of
   ``dt`` (zero for constant ``f`` and ``g``, i.e. ``constant`` velocity with
   periodic boundaries);
4. boundary faces: the imposed ``R_b`` and the extrapolated outflow let through a mass
   that differs from the recorded ``inflow`` / ``outflow`` at ``O(dx)``.

On a periodic case with constant velocity only items 1-2 remain and ``mass_error``
shrinks with ``dt`` at the splitting's order (``tests/test_splitting.py``).
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import xarray as xr
from scipy.linalg import solve_banded

from bcre_mol.config.schema import load_config
from bcre_mol.errors import ConfigError
from bcre_mol.laws.exchange import positive_part_array as positive_part, shielding_array as shielding
from bcre_mol.integrators.cvode import IntegrationResult
from bcre_mol.laws.parameters import Parameters
from bcre_mol.pipeline.problem import Problem, build_problem, ghost_cells
from bcre_mol.pipeline.runner import IntegrationError, to_dataset
from bcre_mol.models.line.system import GHOSTS as G
from bcre_mol.laws.velocity import VELOCITY_LAWS
from bcre_mol.discretisation import GhostCells, stencils

__all__ = ["simulate", "SPLITTINGS", "SplitScheme", "crank_nicolson", "rk4", "ftcs",
           "lax_wendroff", "cyclic_tridiagonal_solve"]

SPLITTINGS = ("lie", "strang")
#: the cumulative masses of the state, in the order of ``SplitScheme.Q``
MASSES = ("Q_in", "Q_out", "Q_src")


# ---------------------------------------------------------------------- linear algebra
def cyclic_tridiagonal_solve(lo, di, up, rhs):
    """Solve ``A x = rhs`` with ``A[i, i-1] = lo[i]``, ``A[i, i] = di[i]``,
    ``A[i, i+1] = up[i]``, indices modulo ``n`` (``lo[0]``, ``up[-1]`` are the corners).

    Sherman-Morrison: ``A = T + u v^T`` with ``T`` tridiagonal, two banded solves at once.
    """
    n = di.shape[0]
    alpha, beta = up[-1], lo[0]            # A[n-1, 0], A[0, n-1]
    gam = -di[0] if di[0] != 0.0 else -1.0
    ab = np.zeros((3, n))
    ab[0, 1:] = up[:-1]
    ab[1] = di
    ab[2, :-1] = lo[1:]
    ab[1, 0] -= gam
    ab[1, -1] -= alpha * beta / gam
    u = np.zeros(n)
    u[0], u[-1] = gam, alpha
    sol = solve_banded((1, 1), ab, np.column_stack([rhs, u]), check_finite=False)
    x, z = sol[:, 0], sol[:, 1]
    vx = x[0] + beta / gam * x[-1]
    vz = z[0] + beta / gam * z[-1]
    return x - (vx / (1.0 + vz)) * z


@lru_cache(maxsize=64)
def _fold_rules(n: int, g: int, left: str, right: str):
    """How the first ghost on each side depends on the interior: ``[(m, w), ...]``.

    A 3-point operator on the extended array becomes an ``n x n`` matrix on the
    interior by adding ``coefficient * w`` to column ``m``; the rules depend only on the
    ghost kinds (the affine constants do not enter a Jacobian).
    """
    Gm, _ = GhostCells(n, g, left, right).matrix()
    Gm = Gm.tocsr()

    def row(j):
        lo, hi = Gm.indptr[j], Gm.indptr[j + 1]
        return tuple(zip(Gm.indices[lo:hi].tolist(), Gm.data[lo:hi].tolist()))

    return row(g - 1), row(g + n)


def _solve_implicit(ghost: GhostCells, lo, di, up, rhs):
    """Solve ``A x = rhs`` where ``A`` is the 3-point operator ``(lo, di, up)`` on the
    extended array (coefficients of ``u_{i-1}, u_i, u_{i+1}``) folded through the
    ghost cells: tridiagonal, or cyclic for periodic boundaries."""
    n = ghost.n
    left, right = _fold_rules(n, ghost.g, ghost.left, ghost.right)
    lo, di, up = lo.copy(), di.copy(), up.copy()
    c0, cn = lo[0], up[-1]
    lo[0] = up[-1] = 0.0
    corner_lo = corner_up = 0.0
    for m, w in left:
        if m == 0:
            di[0] += c0 * w
        elif m == 1:
            up[0] += c0 * w
        elif m == n - 1:
            corner_lo += c0 * w
        else:  # pragma: no cover - ghost kinds are 3-point local
            raise ValueError("ghost rule outside the tridiagonal band")
    for m, w in right:
        if m == n - 1:
            di[-1] += cn * w
        elif m == n - 2:
            lo[-1] += cn * w
        elif m == 0:
            corner_up += cn * w
        else:  # pragma: no cover
            raise ValueError("ghost rule outside the tridiagonal band")
    if corner_lo != 0.0 or corner_up != 0.0 or ghost.left == "periodic":
        lo[0], up[-1] = corner_lo, corner_up
        return cyclic_tridiagonal_solve(lo, di, up, rhs)
    ab = np.empty((3, n))
    ab[0, 0] = 0.0
    ab[0, 1:] = up[:-1]
    ab[1] = di
    ab[2, :-1] = lo[1:]
    ab[2, -1] = 0.0
    return solve_banded((1, 1), ab, rhs, check_finite=False)


# ------------------------------------------------------------------ sub-step operators
def crank_nicolson(u, ghost: GhostCells, dx: float, tau: float, *, first=None, dfirst=None,
                   second=None, dsecond=None):
    """One linearised Crank-Nicolson step of ``du/dt = first(u) du/dx + second(u) d2u/dx2``.

    ``first``, ``second`` (arrays or scalars) are the coefficients at the start of the
    sub-step and ``dfirst``, ``dsecond`` their derivatives with respect to ``u`` (0 for
    coefficients that do not depend on ``u``); the system matrix is frozen there:
    ``(I - tau/2 J) du = tau L(u)``, ``J`` the Jacobian of ``L`` at ``u`` (module doc).
    For constant coefficients this is exactly Crank-Nicolson.  Central differences,
    ghosts from ``ghost`` (affine, so fixed boundary values are honoured).
    """
    ue, g = ghost.extend(u), ghost.g
    n = u.shape[0]
    L = np.zeros(n)
    lo, di, up = np.zeros(n), np.zeros(n), np.zeros(n)
    if first is not None:
        d1 = stencils.arrays.central(ue, g, dx)
        L += first * d1
        c = np.broadcast_to(np.asarray(first, float) * (0.5 / dx), (n,))
        lo -= c
        up += c
        if dfirst is not None:
            di += dfirst * d1
    if second is not None:
        d2 = stencils.arrays.second(ue, g, dx)
        L += second * d2
        c = np.broadcast_to(np.asarray(second, float) / (dx * dx), (n,))
        lo += c
        up += c
        di -= 2.0 * c
        if dsecond is not None:
            di += dsecond * d2
    h = 0.5 * tau
    du = _solve_implicit(ghost, -h * lo, 1.0 - h * di, -h * up, tau * L)
    return u + du


def rk4(u, t: float, tau: float, q):
    """Classical Runge-Kutta step of the pointwise ODE ``du/dt = q(u, t)``."""
    k1 = q(u, t)
    k2 = q(u + 0.5 * tau * k1, t + 0.5 * tau)
    k3 = q(u + 0.5 * tau * k2, t + 0.5 * tau)
    k4 = q(u + tau * k3, t + tau)
    return u + (tau / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def ftcs(u, ghost: GhostCells, dx: float, tau: float, k: float, stages: int = 1):
    """FTCS step of ``du/dt = k (du/dx)^2`` (forward in time, central ``D0``).

    ``stages = 2`` takes two FTCS stages (explicit midpoint rule, second order in time).
    """
    def L(w):
        return k * stencils.arrays.central(ghost.extend(w), ghost.g, dx) ** 2

    if stages == 1:
        return u + tau * L(u)
    return u + tau * L(u + 0.5 * tau * L(u))


def lax_wendroff(u, ghost: GhostCells, dx: float, tau: float, b_ext):
    """Two-step (Richtmyer) Lax-Wendroff step of ``du/dt = b(x) du/dx``.

    ``b_ext`` holds ``b`` at cells ``-1 .. n`` (one ghost each side), frozen over the step;
    face values of ``b`` are the means of their two cells.  Second order in space and
    time for variable ``b``; stable for ``max |b| tau / dx <= 1``.
    """
    ue, g = ghost.extend(u), ghost.g
    bf = 0.5 * (b_ext[:-1] + b_ext[1:])                       # faces 0 .. n
    half = stencils.arrays.face_mean(ue, g) + 0.5 * tau * bf * stencils.arrays.face_difference(ue, g, dx)
    return u + tau * b_ext[1:-1] * (half[1:] - half[:-1]) / dx


# ------------------------------------------------------------------- the split scheme
@dataclass
class _Counters:
    substeps: int = 0
    solves: int = 0
    cfl_lw: float = 0.0


class SplitScheme:
    """The appendix's split for one config: operators, coefficients and time stepping."""

    def __init__(self, problem: Problem, splitting: str = "lie") -> None:
        cfg = problem.config
        m, b = cfg.model, cfg.boundary
        self.problem = problem
        self.p: Parameters = problem.params
        self.grid = problem.grid
        self.n, self.dx = self.grid.cells, self.grid.dx
        self.splitting = splitting
        self.rolling, self.velocity = m.rolling, m.velocity
        exchange = m.exchange
        _check_expressible(self.velocity)
        # thermodynamic + equivalent is the alamino-prado law term for term (docs/model.md)
        if exchange == "thermodynamic" and self.velocity == "equivalent":
            exchange = "alamino-prado"
        self.exchange = exchange
        self.phi = 1.0 if self.rolling == "conservative" else 1.0 / self.p.rho_s
        self.D = self.p.diffusion if self.rolling == "bcre" else 0.0
        self.ghost_R, self.ghost_S = ghost_cells(cfg, self.n)
        self.left, self.right = b.left, b.right
        self.inflow_flux = b.inflow_flux
        self.source_R = problem.system.source_R
        self.source_S = problem.system.source_S
        self.count = _Counters()
        self.Q = [0.0, 0.0, 0.0]      # cumulative inflow, outflow, source
        p = self.p
        gradient = self.velocity == "gradient"
        s_dependent = exchange in ("bcre", "boutreux", "alamino-prado")
        ops = [("R", self._rolling_advection)]
        if self.D != 0.0 or (gradient and p.alpha != 0.0):
            ops.append(("R", self._rolling_diffusion))
        ops.append(("R", self._rolling_source))
        if gradient and p.alpha != 0.0:
            ops.append(("R", self._rolling_gradient_square))
        if s_dependent and p.kappa != 0.0:
            ops.append(("S", self._static_curvature))
        if s_dependent and p.gamma != 0.0:
            ops.append(("S", self._static_slope))
        ops.append(("S", self._static_source))
        self.ops = ops
        self.operator_names = [op.__name__.lstrip("_") for _, op in ops]

    # ------------------------------------------------------------- frozen fields
    def _static_fields(self, S):
        """What the rolling step reads from the frozen ``S``: ``B`` at the cells and,
        for the ``equivalent`` velocity, ``w`` and ``w_x``."""
        p, dx = self.p, self.dx
        Se = self.ghost_S.extend(S)
        out = {}
        if self.exchange in ("bcre", "boutreux"):
            out["B"] = (p.gamma * (stencils.arrays.central(Se, G, dx) + p.rho_s * p.tan_theta_r)
                        + p.kappa * stencils.arrays.second(Se, G, dx))
        elif self.exchange == "alamino-prado":
            out["B"] = self._bracket_ap(Se, G)
        if self.velocity == "equivalent":
            w = -(p.xi / p.beta_e) * self._bracket_ap(Se, 1)          # cells -1 .. n
            out["w"] = w[1:-1]
            out["w_x"] = stencils.arrays.central(w, 1, dx)
        return out

    def _bracket_ap(self, Se, g):
        p, dx = self.p, self.dx
        return (p.gamma * (p.rho_s * p.tan_theta_r - stencils.arrays.central_abs(Se, g, dx))
                + p.kappa * stencils.arrays.second(Se, g, dx))

    def _shield(self, R):
        """``C(R)`` of the exchange law and ``dC/dR``."""
        if self.exchange == "bcre":
            return positive_part(R)
        return shielding(R, self.p.xi)

    # ---------------------------------------------------------------- boundaries
    def face_velocity(self, R, S):
        """Velocity at the faces ``0 .. n`` by the main solver's law and face stencils."""
        law = VELOCITY_LAWS[self.velocity]
        Re, Se = self.ghost_R.extend(R), self.ghost_S.extend(S)
        q = {"like": np.empty(self.n + 1)}
        if "R" in law.needs:
            q["R"] = stencils.arrays.face_mean(Re, G)
        if "dRdx" in law.needs:
            q["dRdx"] = stencils.arrays.face_difference(Re, G, self.dx)
        if "absdS" in law.needs:
            q["absdS"] = np.abs(stencils.arrays.face_difference(Se, G, self.dx))
        if "d2S" in law.needs:
            q["d2S"] = stencils.arrays.face_second(Se, G, self.dx)
        return law(self.p, **q)

    def rolling_ghosts(self, R, S) -> GhostCells:
        """Ghosts of ``R`` for a rolling sub-step (module doc, "Boundaries")."""
        gR = self.ghost_R
        if self.left == "periodic":
            return gR
        v = self.face_velocity(R, S)
        left, value, right = gR.left, 0.0, gR.right
        if self.left in ("wall", "inflow") and v[0] > 0.0:
            flux = self.inflow_flux if self.left == "inflow" else 0.0
            left, value = "odd", flux / v[0]
        if self.right == "wall" and v[-1] < 0.0:
            right = "odd"            # held at 0: nothing enters through a wall
        if left == gR.left and right == gR.right:
            return gR
        return GhostCells(self.n, G, left, right, value, 0.0)

    def outflow_flux(self, R, S) -> float:
        """The main solver's flux through an ``outflow`` face: ``v_b R_{n-1}``."""
        if self.right != "outflow":
            return 0.0
        return float(self.face_velocity(R, S)[-1] * R[-1])

    # ---------------------------------------------------------- rolling operators
    def _rolling_advection(self, R, ctx, t, tau):
        """``L1 = f(R) dR/dx`` by linearised Crank-Nicolson."""
        p = self.p
        if self.velocity == "constant":
            f, df = np.full(self.n, -p.v), None
        elif self.velocity == "gradient":
            f, df = -(2.0 * p.beta * R + p.delta), np.full(self.n, -2.0 * p.beta)
        else:  # equivalent: -(w R/(R + xi))_x = f R_x + q
            Rp, ind = positive_part(R)
            s = Rp + p.xi
            f = -ctx["w"] * p.xi / s ** 2
            df = 2.0 * ctx["w"] * p.xi / s ** 3 * ind
        if self.exchange == "thermodynamic" and self.velocity == "gradient":
            Rp, ind = positive_part(R)
            f = f + self.phi * p.beta_e * p.alpha * Rp
            df = df + self.phi * p.beta_e * p.alpha * ind
        self.count.solves += 1
        return crank_nicolson(R, self.rolling_ghosts(R, ctx["S"]), self.dx, tau,
                              first=f, dfirst=df)

    def _rolling_diffusion(self, R, ctx, t, tau):
        """``L2 = g(R) d2R/dx2``, ``g = D - alpha R``, by linearised Crank-Nicolson."""
        p = self.p
        g, dg = np.full(self.n, self.D), None
        if self.velocity == "gradient":
            g = g - p.alpha * R
            dg = np.full(self.n, -p.alpha)
        self.count.solves += 1
        return crank_nicolson(R, self.rolling_ghosts(R, ctx["S"]), self.dx, tau,
                              second=g, dsecond=dg)

    def _rolling_q(self, R, ctx):
        """The pointwise part ``q(R, x)`` (without sources)."""
        p = self.p
        if self.exchange == "thermodynamic":
            Rp, _ = positive_part(R)
            if self.velocity == "constant":
                q = self.phi * p.beta_e * p.v * Rp
            else:  # gradient (equivalent was mapped to alamino-prado)
                q = self.phi * p.beta_e * (p.beta * R + p.delta) * Rp
        else:
            C, _ = self._shield(R)
            q = -self.phi * C * ctx["B"]
        if self.velocity == "equivalent":
            Rp, _ = positive_part(R)
            q = q - ctx["w_x"] * Rp / (Rp + p.xi)
        return q

    def _rolling_source(self, R, ctx, t, tau):
        """``L3 = q(R, x) + s_R(x, t)`` by RK4; the source mass is booked here."""
        sR = self.source_R
        if sR is None:
            return rk4(R, t, tau, lambda u, s: self._rolling_q(u, ctx))
        self._book_source(sR, t, tau)
        return rk4(R, t, tau, lambda u, s: self._rolling_q(u, ctx) + sR(s))

    def _rolling_gradient_square(self, R, ctx, t, tau):
        """``L4 = k (dR/dx)^2``, ``k = -alpha``, by FTCS."""
        stages = 1 if self.splitting == "lie" else 2
        return ftcs(R, self.rolling_ghosts(R, ctx["S"]), self.dx, tau, -self.p.alpha, stages)

    # ----------------------------------------------------------- static operators
    def _static_curvature(self, S, ctx, t, tau):
        """``L1 = a d2S/dx2``, ``a = kappa C(R)``, by Crank-Nicolson."""
        self.count.solves += 1
        return crank_nicolson(S, self.ghost_S, self.dx, tau, second=self.p.kappa * ctx["C"])

    def _static_slope(self, S, ctx, t, tau):
        """``L2 = b dS/dx`` by two-step Lax-Wendroff, ``b`` frozen over the sub-step."""
        p = self.p
        Ce = ctx["C_ext"]
        if self.exchange == "alamino-prado":
            slope = stencils.arrays.central(self.ghost_S.extend(S), 1, self.dx)   # cells -1 .. n
            b_ext = -p.gamma * Ce * np.sign(slope)
        else:
            b_ext = p.gamma * Ce
        self.count.cfl_lw = max(self.count.cfl_lw, float(np.max(np.abs(b_ext))) * tau / self.dx)
        return lax_wendroff(S, self.ghost_S, self.dx, tau, b_ext)

    def _static_source(self, S, ctx, t, tau):
        """``L3 = e0(x) + s_S(x, t)`` by RK4 (exact: no dependence on ``S``)."""
        out = S + tau * ctx["e0"]
        sS = self.source_S
        if sS is not None:
            out = out + self._book_source(sS, t, tau) / self.dx
        return out

    def _book_source(self, s, t, tau):
        """Simpson's rule on the sub-step (what RK4 adds for a term of ``t`` alone);
        adds its mass to the cumulative source and returns the per-cell increment."""
        inc = (tau / 6.0) * (s(t) + 4.0 * s(t + 0.5 * tau) + s(t + tau)) * self.dx
        self.Q[2] += float(np.sum(inc))
        return inc

    def _static_context(self, R):
        """What the static step reads from the frozen ``R``."""
        p = self.p
        ctx = {}
        if self.exchange == "thermodynamic":
            Re = self.ghost_R.extend(R)
            Rp, _ = positive_part(R)
            if self.velocity == "constant":
                v = p.v
            else:
                v = p.alpha * stencils.arrays.central(Re, G, self.dx) + p.beta * R + p.delta
            ctx["e0"] = -p.beta_e * v * Rp
            return ctx
        C_ext, _ = self._shield(stencils.cell_view(self.ghost_R.extend(R), 1, 0))  # -1 .. n
        ctx["C_ext"] = C_ext
        ctx["C"] = C_ext[1:-1]
        ctx["e0"] = p.gamma * ctx["C"] * p.rho_s * p.tan_theta_r
        return ctx

    # --------------------------------------------------------------- stepping
    def _sequence(self, t: float, h: float):
        """``(equation, operator, start time, duration)`` for one step."""
        ops = self.ops
        if self.splitting == "lie":
            return [(eq, op, t, h) for eq, op in ops]
        half = 0.5 * h
        seq = [(eq, op, t, half) for eq, op in ops[:-1]]
        seq.append((ops[-1][0], ops[-1][1], t, h))
        seq += [(eq, op, t + half, half) for eq, op in reversed(ops[:-1])]
        return seq

    def step(self, R, S, t: float, h: float):
        """Advance ``(R, S)`` from ``t`` by one split step ``h``."""
        seq = self._sequence(t, h)
        i = 0
        while i < len(seq):
            eq = seq[i][0]
            if eq == "R":
                ctx = self._static_fields(S)
                ctx["S"] = S
            else:
                ctx = self._static_context(R)
            while i < len(seq) and seq[i][0] == eq:
                _, op, ts, tau = seq[i]
                if eq == "R":
                    R = op(R, ctx, ts, tau)
                else:
                    S = op(S, ctx, ts, tau)
                self.count.substeps += 1
                i += 1
        return R, S

    def run(self, dt: float) -> tuple[IntegrationResult, float]:
        """Integrate through the problem's output times; returns the result and the
        step actually used."""
        pr = self.problem
        system = pr.system
        R, S = (np.array(system.fields(pr.y0)[name], copy=True) for name in ("R", "S"))
        t_out = pr.t_out
        t0 = float(t_out[0])
        self.Q = [0.0, 0.0, 0.0]
        ys, ts = [system.pack({"R": R, "S": S}, dict(zip(MASSES, self.Q)))], [t0]
        start = _time.perf_counter()
        steps, success, message, h_used = 0, True, "reached the final time", 0.0
        F_out = self.outflow_flux(R, S)
        t = t0
        for k in range(1, len(t_out)):
            span = float(t_out[k] - t_out[k - 1])
            m = max(1, math.ceil(span / dt - 1e-9))
            h = span / m
            h_used = max(h_used, h)
            for j in range(m):
                R, S = self.step(R, S, t, h)
                steps += 1
                t = float(t_out[k - 1]) + (j + 1) * h
                F_new = self.outflow_flux(R, S)
                self.Q[1] += 0.5 * h * (F_out + F_new)
                F_out = F_new
                if not (np.all(np.isfinite(R)) and np.all(np.isfinite(S))):
                    success = False
                    message = (f"the split state became non-finite at t = {t:.6g} "
                               f"(dt = {h:.3g} too large for the explicit sub-steps?)")
                    break
            if not success:
                break
            t = float(t_out[k])
            if self.left == "inflow":
                self.Q[0] = self.inflow_flux * (t - t0)
            ys.append(system.pack({"R": R, "S": S}, dict(zip(MASSES, self.Q))))
            ts.append(t)
        wall = _time.perf_counter() - start
        result = IntegrationResult(
            t=np.asarray(ts), y=np.asarray(ys), success=success, message=message,
            steps=steps, wall_time_s=wall,
            linear_solver=("cyclic tridiagonal (Sherman-Morrison, solve_banded)"
                           if self.left == "periodic" else "tridiagonal (solve_banded)"),
        )
        return result, h_used


def _check_expressible(velocity: str) -> None:
    if velocity == "slope":
        raise ConfigError(
            "model.velocity = 'slope': not expressible in the appendix's split; v jumps "
            "where dh/dx changes sign, so d(vR)/dx has a concentrated term R [v] "
            "delta(x - x_s) (grains piling up at the barrier) that no f(r) dr/dx + "
            "g d2r/dx2 + q(r) + k (dr/dx)^2 carries; use constant, gradient or equivalent")


def simulate(config, dt: float, splitting: str = "lie") -> xr.Dataset:
    """Solve ``config`` with the operator-splitting reference (module doc).

    ``config`` as for :func:`bcre_mol.simulate`; ``dt`` the largest step (reduced so
    that output times are hit exactly); ``splitting`` ``"lie"`` (the appendix) or
    ``"strang"``.  Returns the Dataset layout of the main solver with
    ``attrs["method"] = "splitting"``, ``attrs["splitting"]``, ``attrs["dt"]``,
    ``attrs["dt_used"]``, the operator sequence and ``attrs["cfl_lax_wendroff"]``.
    Raises :class:`ConfigError` for a bad config, a law the split cannot express, a bad
    ``dt`` or ``splitting``; :class:`bcre_mol.IntegrationError` (with the partial
    Dataset) if the state becomes non-finite.
    """
    if splitting not in SPLITTINGS:
        raise ConfigError(f"splitting = {splitting!r}: allowed {', '.join(SPLITTINGS)}")
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise ConfigError(f"dt = {dt!r}: must be a number > 0") from None
    if not (math.isfinite(dt) and dt > 0.0):
        raise ConfigError(f"dt = {dt!r}: must be finite and > 0")
    cfg = load_config(config)
    # the Dataset's v and exchange are evaluated with the same central slope as the split
    problem = build_problem(cfg.with_overrides({"numerics.slope": "central"}))
    problem = replace(problem, config=cfg)
    scheme = SplitScheme(problem, splitting)
    result, h_used = scheme.run(dt)
    call = (f"bcre_mol.validation.splitting.simulate(<config {cfg.title!r}>, dt={dt!r}, "
            f"splitting={splitting!r})")
    ds = to_dataset(problem, result, method="splitting", history=call, extra_attrs={
        "splitting": splitting, "dt": dt, "dt_used": h_used,
        "operators": " ".join(scheme.operator_names),
        "variables": "R, S (mass per length)",
        "spatial": "central second order (numerics.* of the main solver ignored)",
        "cfl_lax_wendroff": scheme.count.cfl_lw,
        "substeps": scheme.count.substeps, "tridiagonal_solves": scheme.count.solves,
    })
    if not result.success:
        raise IntegrationError(result.message, ds)
    return ds
