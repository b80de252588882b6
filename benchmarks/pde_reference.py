"""The default BCRE system written in py-pde, for the speed comparison of the benchmarks.

This is what a Python user would write with the generic PDE package: a
:class:`pde.PDEBase` subclass for the two fields ``R`` (rolling) and ``S`` (static),
the Alamino-Prado exchange with Boutreux shielding and a constant velocity (the
``avalanche`` example):

    dS/dt = E = c(R) [gamma (rho_s tan_theta_r - |dS/dx|) + kappa d2S/dx2]
    dR/dt = -v dR/dx - E,          c(R) = R+ xi / (R+ + xi)

Its rate is numba-compiled from py-pde's own operators: ``gradient`` with
``method="backward"`` for the upwind advection (``v > 0``), ``backward`` and
``forward`` gradients for the Godunov ``|dS/dx|`` (as bcre-mol's
``numerics.slope = "upwind"``) and ``laplace`` for ``d2S/dx2``.  Boundaries as
bcre-mol's defaults for this case: no grains enter at the left (``R = 0`` on the face),
``S`` keeps the pile's slope at both ends.  The advection is first-order
upwind (py-pde has no limited reconstruction), so the spatial scheme is not
bcre-mol's MUSCL one: the comparison is of the cost of the time integration of the
same PDE on the same grid, each at its own accuracy.

py-pde goes in the ``benchmarks`` extra only (``pip install -e .[benchmarks]``).
"""
from __future__ import annotations

import time

import numpy as np

try:  # py-pde is an optional dependency (the ``benchmarks`` extra)
    import pde
    from pde import CartesianGrid, FieldCollection, PDEBase, ScalarField
except ImportError:  # pragma: no cover - reported by the caller
    pde = None

#: py-pde's solvers that the comparison runs: (label, solver class name, options)
SOLVERS = (
    ("euler adaptive", "EulerSolver", {"adaptive": True}),
    ("runge-kutta adaptive", "RungeKuttaSolver", {"adaptive": True}),
    ("scipy solve_ivp", "ScipySolver", {}),
)


def available() -> bool:
    return pde is not None


if pde is not None:

    class BCREPDE(PDEBase):
        """The avalanche system of bcre-mol's default example (module doc)."""

        def __init__(self, *, gamma=1.0, kappa=0.0, xi=0.1, rho_s=1.0, tan_theta_r=0.5,
                     v=1.0, slope=-0.55):
            super().__init__()
            self.gamma, self.kappa, self.xi = gamma, kappa, xi
            self.rho_s, self.tan_theta_r, self.v = rho_s, tan_theta_r, v
            # R: nothing enters at the left face; the right ghost is not read by the
            # backward (upwind) gradient.  S: the pile's own slope at both ends, which is
            # bcre-mol's linear extrapolation for this case (R ~ 0 at the ends: S is
            # unchanged there).  py-pde's numba "curvature" condition did not reproduce its
            # numpy one here (the left end eroded), so it is not used.
            self.bc_R = [{"value": 0.0}, {"derivative": 0.0}]
            self.bc_S = {"derivative": slope}

        # numpy rate (py-pde checks the numba one against it)
        def evolution_rate(self, state, t=0):
            R, S = state
            grid = state.grid
            dRb = R.apply_operator("gradient", self.bc_R, method="backward")
            pm = S.apply_operator("gradient", self.bc_S, method="backward").data[0]
            pp = S.apply_operator("gradient", self.bc_S, method="forward").data[0]
            absdS = np.maximum(np.maximum(pm, 0.0), -np.minimum(pp, 0.0))
            d2S = S.laplace(self.bc_S).data
            Rp = np.maximum(R.data, 0.0)
            c = Rp * self.xi / (Rp + self.xi)
            E = c * (self.gamma * (self.rho_s * self.tan_theta_r - absdS) + self.kappa * d2S)
            out = FieldCollection([ScalarField(grid, -self.v * dRb.data[0] - E),
                                   ScalarField(grid, E)])
            return out

        def make_evolution_rate(self, state, backend="numba"):
            import numba

            grid = state.grid
            if backend == "numpy" or getattr(backend, "name", "") == "numpy":
                return super().make_evolution_rate(state, backend)
            grad_b_R = grid.make_operator("gradient", bc=self.bc_R, backend=backend,
                                          method="backward")
            grad_b_S = grid.make_operator("gradient", bc=self.bc_S, backend=backend,
                                          method="backward")
            grad_f_S = grid.make_operator("gradient", bc=self.bc_S, backend=backend,
                                          method="forward")
            laplace_S = grid.make_operator("laplace", bc=self.bc_S, backend=backend)
            gamma, kappa, xi = self.gamma, self.kappa, self.xi
            e0 = self.rho_s * self.tan_theta_r
            v = self.v
            n = grid.shape[0]

            @numba.njit(cache=False)
            def rate(state_data, t=0.0):
                R = state_data[0]
                S = state_data[1]
                # write into preallocated arrays (the operators' ``out`` argument)
                g1 = np.empty((1, n))
                g2 = np.empty((1, n))
                g3 = np.empty((1, n))
                d2S = np.zeros(n)
                grad_b_R(R, g1)
                grad_b_S(S, g2)
                grad_f_S(S, g3)
                if kappa != 0.0:
                    laplace_S(S, d2S)
                dRb, pm, pp = g1[0], g2[0], g3[0]
                out = np.empty_like(state_data)
                for i in range(n):
                    a = max(pm[i], 0.0)
                    b = -min(pp[i], 0.0)
                    absdS = max(a, b)
                    Rp = max(R[i], 0.0)
                    c = Rp * xi / (Rp + xi)
                    E = c * (gamma * (e0 - absdS) + kappa * d2S[i])
                    out[0, i] = -v * dRb[i] - E
                    out[1, i] = E
                return out

            return rate


def initial_state(cells: int, x_max: float = 10.0):
    """The avalanche example's initial state on a py-pde grid of ``cells`` cells."""
    grid = CartesianGrid([(0.0, x_max)], [cells])
    x = grid.axes_coords[0]
    R = ScalarField(grid, 0.3 * np.exp(-((x - 2.0) / 0.3) ** 2), label="R")
    S = ScalarField(grid, 0.55 * (10.0 - x), label="S")
    return FieldCollection([R, S])


def make_stepper(cells: int, kappa: float, solver: str, options: dict):
    """``(stepper, state, solver object)``: py-pde's compiled stepping function."""
    import pde.solvers as solvers

    eq = BCREPDE(kappa=kappa)
    state = initial_state(cells)
    obj = getattr(solvers, solver)(eq, backend="numba", **options)
    stepper = obj.make_stepper(state, dt=1e-5 if options.get("adaptive") else None)
    return stepper, state, obj


def time_solvers(cells: int, kappa: float, t_end: float = 1.0, repeats: int = 2,
                 budget_s: float = 60.0, only: tuple[str, ...] | None = None):
    """Warm timings of every solver in :data:`SOLVERS` (the stepper is compiled and run
    once, then timed on fresh copies of the initial state; compile time excluded):
    ``{label: {"wall_s", "first_s", "steps", "R", "S"}}``.  A first run longer than
    ``budget_s`` is not repeated."""
    out = {}
    for label, solver, options in SOLVERS:
        if only and label not in only:
            continue
        t0 = time.perf_counter()
        stepper, state, obj = make_stepper(cells, kappa, solver, options)
        compile_s = time.perf_counter() - t0
        data = state.copy()
        t0 = time.perf_counter()
        stepper(data, 0.0, t_end)
        first = time.perf_counter() - t0
        walls = [first]
        if first < budget_s:
            for _ in range(repeats):
                data = state.copy()
                t0 = time.perf_counter()
                stepper(data, 0.0, t_end)
                walls.append(time.perf_counter() - t0)
        out[label] = {"wall_s": min(walls[1:] or walls), "first_s": first,
                      "make_stepper_s": compile_s, "steps": obj.info.get("steps"),
                      "R": data[0].data.copy(), "S": data[1].data.copy()}
    return out


if __name__ == "__main__":  # a quick look: python benchmarks/pde_reference.py [cells]
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    for kap in (0.0, 0.3):
        for lab, e in time_solvers(n, kap, repeats=2).items():
            print(f"cells {n} kappa {kap}: {lab:22s} warm {e['wall_s']:.4f} s  first "
                  f"{e['first_s']:.3f} s  make_stepper {e['make_stepper_s']:.2f} s  "
                  f"steps {e['steps']}")
