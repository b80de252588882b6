"""The default BCRE system written in py-pde: the peer of the speed comparisons.

This is what a Python user would write with the generic PDE package: a
:class:`pde.PDEBase` subclass for the two fields ``R`` (rolling) and ``S`` (static),
the Alamino-Prado exchange (eq. FV) with Boutreux's shielding (eq. MV2), conservative
rolling (eq. MC) and a constant velocity (the ``avalanche`` example):

    dS/dt = E = c(R) [gamma (rho_s tan_theta_r - |dS/dx|) + kappa d2S/dx2]
    dR/dt = -v dR/dx - E,          c(R) = R+ xi / (R+ + xi)

Its rate is numba-compiled from py-pde's own operators, in one of two schemes:

``upwind``   ``d_dx_backward`` for the advection (``v > 0``) and the monotone Godunov
             form of ``|dS/dx|`` from ``d_dx_backward`` / ``d_dx_forward`` (bcre-mol's
             ``numerics.slope = "upwind"``): the same semi-discrete system as bcre-mol's
             ``numerics.advection = "upwind1"`` (first order).
``central``  py-pde's ``d_dx`` (central differences, second order) for both ``dR/dx``
             and ``dS/dx``: what py-pde's expression syntax (``d_dx(R)``) gives.

``laplace`` gives ``d2S/dx2`` in both.  Boundaries as bcre-mol's defaults for this case:
no grains enter at the left (``R = 0`` on the face), ``S`` keeps the pile's slope at
both ends (py-pde's numba "curvature" condition did not reproduce its numpy one here,
so it is not used; ``R`` is ~0 at both ends until long after ``t = 1``).

py-pde is an optional dependency (the ``benchmarks`` extra: ``pip install -e
.[benchmarks]``).  Compile time is kept out of the timings: a stepper is compiled, run
once, then timed (:func:`timed_run`).  py-pde freezes the tolerance of its adaptive
steppers into the compiled code, so every (solver, tolerance) is a compilation of a few
seconds; the rate of a grid is compiled once and shared (:class:`BCREPDE`).
"""
from __future__ import annotations

import time

import numpy as np

try:  # py-pde is an optional dependency (the ``benchmarks`` extra)
    import pde
    from pde import CartesianGrid, FieldCollection, PDEBase, ScalarField
except ImportError:  # pragma: no cover - reported by the caller
    pde = None

#: the two spatial schemes of :class:`BCREPDE`
SCHEMES = ("upwind", "central")

#: py-pde's adaptive solvers: (label, solver class name, options).  The tolerance is
#: py-pde's ``tolerance`` (the absolute max-norm local error per step) for its own
#: steppers and ``rtol = atol = tolerance`` for ``ScipySolver`` (``solve_ivp``).
SOLVERS = (
    ("euler adaptive", "EulerSolver", {"adaptive": True}),
    ("runge-kutta adaptive", "RungeKuttaSolver", {"adaptive": True}),
    ("scipy RK45", "ScipySolver", {"method": "RK45"}),
)


def available() -> bool:
    return pde is not None


if pde is not None:

    class BCREPDE(PDEBase):
        """The avalanche system of bcre-mol's default example (module doc)."""

        def __init__(self, *, scheme="upwind", gamma=1.0, kappa=0.0, xi=0.1, rho_s=1.0,
                     tan_theta_r=0.5, v=1.0, slope=-0.55):
            super().__init__()
            if scheme not in SCHEMES:
                raise ValueError(f"scheme {scheme!r}: must be one of {', '.join(SCHEMES)}")
            self.scheme = scheme
            self.gamma, self.kappa, self.xi = gamma, kappa, xi
            self.rho_s, self.tan_theta_r, self.v = rho_s, tan_theta_r, v
            # R: nothing enters at the left face; a zero gradient at the right.
            # S: the pile's own slope at both ends (R ~ 0 there: S is unchanged).
            self.bc_R = [{"value": 0.0}, {"derivative": 0.0}]
            self.bc_S = {"derivative": slope}
            self._rates = {}

        # numpy rate (py-pde's reference for its numba one; used by the tests)
        def evolution_rate(self, state, t=0):
            R, S = state
            grid = state.grid
            if self.scheme == "upwind":
                dR = R.apply_operator("d_dx_backward", self.bc_R).data
                pm = S.apply_operator("d_dx_backward", self.bc_S).data
                pp = S.apply_operator("d_dx_forward", self.bc_S).data
                absdS = np.maximum(np.maximum(pm, 0.0), -np.minimum(pp, 0.0))
            else:
                dR = R.apply_operator("d_dx", self.bc_R).data
                absdS = np.abs(S.apply_operator("d_dx", self.bc_S).data)
            d2S = S.laplace(self.bc_S).data
            Rp = np.maximum(R.data, 0.0)
            c = Rp * self.xi / (Rp + self.xi)
            E = c * (self.gamma * (self.rho_s * self.tan_theta_r - absdS) + self.kappa * d2S)
            return FieldCollection([ScalarField(grid, -self.v * dR - E),
                                    ScalarField(grid, E)])

        def make_evolution_rate(self, state, backend="numba"):
            if backend == "numpy" or getattr(backend, "name", "") == "numpy":
                return super().make_evolution_rate(state, backend)
            key = state.grid.shape
            if key not in self._rates:   # one compilation per grid, shared by solvers
                self._rates[key] = self._compile_rate(state.grid, backend)
            return self._rates[key]

        def _compile_rate(self, grid, backend):
            import numba

            upwind = self.scheme == "upwind"
            op = lambda name, bc: grid.make_operator(name, bc=bc, backend=backend)  # noqa: E731
            d_R = op("d_dx_backward" if upwind else "d_dx", self.bc_R)
            d_S = op("d_dx_backward" if upwind else "d_dx", self.bc_S)
            d_S_forward = op("d_dx_forward", self.bc_S) if upwind else d_S
            laplace_S = op("laplace", self.bc_S)
            gamma, kappa, xi = self.gamma, self.kappa, self.xi
            e0 = self.rho_s * self.tan_theta_r
            v = self.v
            n = grid.shape[0]

            @numba.njit(cache=False)
            def rate(state_data, t=0.0):
                R = state_data[0]
                S = state_data[1]
                dR = np.empty(n)
                pm = np.empty(n)
                pp = np.empty(n)
                d2S = np.zeros(n)
                d_R(R, dR)
                d_S(S, pm)
                if upwind:
                    d_S_forward(S, pp)
                if kappa != 0.0:
                    laplace_S(S, d2S)
                out = np.empty_like(state_data)
                for i in range(n):
                    if upwind:
                        absdS = max(max(pm[i], 0.0), -min(pp[i], 0.0))
                    else:
                        absdS = abs(pm[i])
                    Rp = max(R[i], 0.0)
                    c = Rp * xi / (Rp + xi)
                    E = c * (gamma * (e0 - absdS) + kappa * d2S[i])
                    out[0, i] = -v * dR[i] - E
                    out[1, i] = E
                return out

            return rate


def initial_state(cells: int, x_max: float = 10.0):
    """The avalanche example's initial state (point values at the cell centres, as
    bcre-mol's) on a py-pde grid of ``cells`` cells over ``[0, x_max]``."""
    grid = CartesianGrid([(0.0, x_max)], [cells])
    x = grid.axes_coords[0]
    R = ScalarField(grid, 0.3 * np.exp(-((x - 2.0) / 0.3) ** 2), label="R")
    S = ScalarField(grid, 0.55 * (10.0 - x), label="S")
    return FieldCollection([R, S])


def make_stepper(eq, state, solver: str, options: dict, tolerance: float | None = None):
    """``(stepper, solver object)``: py-pde's compiled stepping function for ``eq``."""
    import pde.solvers as solvers

    opts = dict(options)
    if tolerance is not None:
        if solver == "ScipySolver":
            opts.update(rtol=tolerance, atol=tolerance)
        else:
            opts["tolerance"] = tolerance
    obj = getattr(solvers, solver)(eq, backend="numba", **opts)
    # py-pde's adaptive steppers need a first step; solve_ivp chooses its own
    stepper = obj.make_stepper(state, dt=1e-5 if opts.get("adaptive") else None)
    return stepper, obj


def timed_run(stepper, obj, state, t_end: float, repeats: int = 3,
              budget_s: float = 60.0) -> dict:
    """Run ``stepper`` from ``state`` to ``t_end``: once to warm up (compilation), then
    ``repeats`` times on fresh copies; ``{"wall_s" (best warm), "first_s", "steps" (of
    one run; RHS calls for ``ScipySolver``), "R", "S"}``.  A warm-up run longer than
    ``budget_s`` is not repeated (its time is then ``wall_s``)."""
    walls, steps = [], None
    for k in range(1 + repeats):
        data = state.copy()
        s0 = obj.info.get("steps", 0)
        t0 = time.perf_counter()
        stepper(data, 0.0, t_end)
        walls.append(time.perf_counter() - t0)
        steps = obj.info.get("steps", 0) - s0
        if k == 0 and walls[0] > budget_s:
            break
    return {"wall_s": min(walls[1:] or walls), "first_s": walls[0], "steps": steps,
            "R": data[0].data.copy(), "S": data[1].data.copy()}


def time_solvers(cells: int, kappa: float, t_end: float = 1.0, repeats: int = 2,
                 budget_s: float = 60.0, only: tuple[str, ...] | None = None,
                 scheme: str = "upwind", tolerance: float | None = None):
    """Warm timings of every solver in :data:`SOLVERS` at one tolerance (py-pde's
    default when ``None``): ``{label: {"wall_s", "first_s", "make_stepper_s", "steps",
    "R", "S"}}``."""
    eq = BCREPDE(kappa=kappa, scheme=scheme)
    state = initial_state(cells)
    out = {}
    for label, solver, options in SOLVERS:
        if only and label not in only:
            continue
        t0 = time.perf_counter()
        stepper, obj = make_stepper(eq, state, solver, options, tolerance)
        compile_s = time.perf_counter() - t0
        out[label] = timed_run(stepper, obj, state, t_end, repeats, budget_s)
        out[label]["make_stepper_s"] = compile_s
    return out


if __name__ == "__main__":  # a quick look: python benchmarks/pde_reference.py [cells]
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    for sch in SCHEMES:
        for kap in (0.0, 0.3):
            for lab, e in time_solvers(n, kap, repeats=2, scheme=sch).items():
                print(f"cells {n} {sch:7s} kappa {kap}: {lab:22s} warm {e['wall_s']:.4f} s  "
                      f"first {e['first_s']:.3f} s  make_stepper {e['make_stepper_s']:.2f} s  "
                      f"steps {e['steps']}")
