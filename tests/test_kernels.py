"""The compiled kernels: one source for each law and stencil, compiled and interpreted
paths alike, a cache stamped with every kernel source, and linear cost in the cells."""
import ast
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import importlib

import bcre_mol
import bcre_mol.examples
from bcre_mol.pipeline.problem import build_problem
from bcre_mol.pipeline.variants import variant_of
from bcre_mol.discretisation import jit as jitmod

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: the variants compared between the compiled and the interpreted (NUMBA_DISABLE_JIT) path
VARIANTS = [
    {},
    {"model.exchange": "bcre", "model.velocity": "gradient", "numerics.slope": "central",
     "parameters.alpha": -0.2, "parameters.beta": 0.4},
    {"model.exchange": "thermodynamic", "model.velocity": "equivalent",
     "numerics.limiter": "vanleer", "boundary.left": "inflow", "boundary.inflow_flux": 0.2},
    {"model.exchange": "boutreux", "model.velocity": "slope", "numerics.advection": "upwind1",
     "parameters.slope_switch_width": 0.1, "model.rolling": "bcre", "parameters.rho_s": 1.5,
     "parameters.diffusion": 0.1},
    {"numerics.advection": "central", "boundary.left": "periodic", "boundary.right": "periodic"},
]

_EVALUATE = """
import json, sys
import numpy as np
import bcre_mol
from bcre_mol.pipeline.problem import build_problem
out = []
for over in json.loads(sys.argv[1]):
    pb = build_problem(bcre_mol.load_config(None).with_overrides({"grid.cells": 9, **over}))
    x = pb.grid.centres
    y = pb.system.pack({"R": 0.4 + 0.3 * np.sin(x), "S": 5 - 0.6 * x + 0.2 * np.cos(3 * x)},
                       {"Q_in": 0.1, "Q_out": 0.2, "Q_src": 0.3})
    d = pb.system.diagnostics(y)
    v, E = d["v"], d["E"]
    out.append({"rhs": pb.system(0.0, y).tolist(),
                "jac": pb.system.jacobian_matrix(0.0, y).toarray().tolist(),
                "v": v.tolist(), "E": E.tolist()})
print(json.dumps(out))
"""


def _evaluate(disable_jit: bool):
    env = dict(os.environ, NUMBA_DISABLE_JIT="1" if disable_jit else "0")
    p = subprocess.run([sys.executable, "-c", _EVALUATE, json.dumps(VARIANTS)], env=env,
                       capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_compiled_kernels_equal_the_interpreted_functions():
    """The same Python functions run compiled (numba) and interpreted
    (NUMBA_DISABLE_JIT=1): right-hand side, analytic Jacobian and diagnostics agree to
    round-off (1e-12 relative: the compiler may contract or reorder a few operations)."""
    compiled, interpreted = _evaluate(False), _evaluate(True)
    for over, a, b in zip(VARIANTS, compiled, interpreted):
        for key in ("rhs", "jac", "v", "E"):
            x, y = np.asarray(a[key]), np.asarray(b[key])
            scale = max(1.0, np.abs(y).max())
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * scale, err_msg=f"{over} {key}")


def test_every_module_with_compiled_functions_is_stamped():
    """An edit of any file that holds compiled code must reach the cache stamp (numba
    alone checks only the file of the cached function itself)."""
    using = set()
    for path in list((ROOT / "bcre_mol").rglob("*.py")) + list((ROOT / "discretisation").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef,)) and any(
                    (isinstance(d, ast.Name) and d.id == "jit") or
                    (isinstance(d, ast.Call) and getattr(d.func, "id", "") == "jit")
                    for d in node.decorator_list):
                rel = path.relative_to(ROOT).as_posix()        # as in the installed package
                using.add(rel.removeprefix("bcre_mol/"))
    assert using, "no compiled function found"
    assert using <= set(jitmod.KERNEL_SOURCES), using - set(jitmod.KERNEL_SOURCES)
    assert "laws/parameters.py" in jitmod.KERNEL_SOURCES   # the layout of Parameters
    assert all((jitmod._ROOT / rel).is_file() for rel in jitmod.KERNEL_SOURCES)


def test_kernel_stamp_follows_every_source(tmp_path, monkeypatch):
    """Changing one byte of one kernel source changes the stamp."""
    monkeypatch.setattr(jitmod, "_STAMP", None)
    before = jitmod.kernel_stamp()
    for rel in jitmod.KERNEL_SOURCES:
        target = tmp_path / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((ROOT / "bcre_mol" / rel).read_bytes())
    monkeypatch.setattr(jitmod, "_ROOT", tmp_path)
    monkeypatch.setattr(jitmod, "_STAMP", None)
    assert jitmod.kernel_stamp() == before
    law = tmp_path / "laws" / "exchange.py"
    law.write_bytes(law.read_bytes() + b"\n")
    monkeypatch.setattr(jitmod, "_STAMP", None)
    assert jitmod.kernel_stamp() != before


_ALLOCATION_PROBE = """
import json, tracemalloc
import numpy as np
import bcre_mol
from bcre_mol.pipeline.problem import build_problem
pb = build_problem(bcre_mol.load_config(None).with_overrides({"grid.cells": 100_000}))
f = pb.system.rhs_function()
y = pb.y0.copy()
ydot = np.empty_like(y)
f(0.0, y, ydot)
tracemalloc.start()
for _ in range(5):
    f(0.0, y, ydot)
peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
print(json.dumps({"peak": peak, "state": y.nbytes}))
"""


def test_rhs_allocates_nothing_per_call():
    """The compiled right-hand side writes in place: repeated calls allocate no array of
    the state's size (tracemalloc sees numpy's allocations).

    Measured in a fresh process: tracemalloc counts every thread of its process, and
    the dask cluster that the ``dask_client`` fixture keeps for the whole test run has
    an event loop and worker watchers in this one, which allocate tens to hundreds of
    kB at times (46 and 290 kB seen).  The bound, a sixteenth of the state (100 kB at
    10^5 cells), fails on any temporary of one field (800 kB)."""
    out = subprocess.run([sys.executable, "-c", _ALLOCATION_PROBE], capture_output=True,
                         text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["state"] == 16 * 100_000 + 8 * 3
    assert got["peak"] < got["state"] / 16, got


@pytest.mark.slow
def test_first_run_with_an_empty_cache_compiles_once_and_says_so(tmp_path):
    """With ``NUMBA_CACHE_DIR`` a new folder, a run compiles into it and says so in one
    line on stderr; the next process finds the kernels there and says nothing.  Other
    boundaries compile nothing (the right-hand side reads them at run time); another
    exchange law compiles its right-hand side, and says so in one line (with the
    specialised kernels, a user's default).  The generic right-hand side (the test
    suite's) compiles once, on its first run, and nothing for another law."""
    cache = tmp_path / "numba-cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "BCRE_MOL_COMPILE_NOTICE": "1",
           "BCRE_MOL_KERNELS": "specialised"}
    env.pop("NUMBA_DISABLE_JIT", None)
    lines = []
    generic = {**env, "BCRE_MOL_KERNELS": "generic"}
    for k, (extra, run_env) in enumerate([
            ([], env), ([], env), (["--set", "boundary.right='wall'"], env),
            (["--set", "model.exchange='bcre'"], env),
            (["--set", "model.exchange='bcre'"], env),
            (["--set", "model.exchange='boutreux'"], generic),
            (["--set", "model.exchange='thermodynamic'"], generic)]):
        p = subprocess.run([sys.executable, "-m", "bcre_mol", "run", "--quiet",
                            "--set", "grid.cells=40", "--set", "time.t_end=0.1", *extra,
                            "-o", str(tmp_path / f"run{k}.nc")],
                           capture_output=True, text=True, env=run_env, cwd=tmp_path,
                           timeout=600)
        assert p.returncode == 0, p.stderr
        lines.append([line for line in p.stderr.splitlines() if line.strip()])
    assert len(lines[0]) == 1 and "compiling" in lines[0][0], lines[0]
    assert lines[1] == []
    assert lines[2] == [], lines[2]
    assert len(lines[3]) == 1 and "compiling the line kernels" in lines[3][0], lines[3]
    assert lines[4] == []
    assert len(lines[5]) == 1 and "compiling the line kernels" in lines[5][0], lines[5]
    assert lines[6] == [], lines[6]
    assert list(cache.rglob("*.nbi")) and list(cache.rglob("*.nbc"))


def test_the_compile_notice_speaks_once_and_only_for_a_compilation(capsys, monkeypatch):
    """One line when something compiles inside the block (nested blocks included),
    nothing when all it runs is compiled already, nothing when it is turned off."""
    import numba

    monkeypatch.setenv(jitmod.NOTICE_VARIABLE, "1")

    @numba.njit(cache=False)
    def twice(x):
        return 2 * x

    with jitmod.compile_notice("the test kernel"):
        with jitmod.compile_notice("an inner block"):
            assert twice(2) == 4
        assert twice(2.5) == 5.0                       # a second signature: compiled
    with jitmod.compile_notice("the test kernel again"):
        assert twice(3) == 6                           # compiled already: silent
    monkeypatch.setenv(jitmod.NOTICE_VARIABLE, "0")
    with jitmod.compile_notice("a silenced block"):
        assert twice(True) == 2                        # compiles, silenced
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert err == ["bcre-mol: compiling the test kernel (first use; cached for later runs)"]


def test_the_compile_clock_counts_compilations_of_its_thread_once():
    """A real compilation counts; a nested one (mocked: events inside events) once, in
    the outer one; another thread's and a call of compiled code nothing."""
    import threading
    import time

    import numba
    import numba.core.event as ev

    @numba.njit(cache=False)
    def thrice(x):
        return 3 * x

    with jitmod.CompileClock() as clock:
        assert thrice(2) == 6                          # compiles: counted
    assert clock.seconds > 0.0
    with jitmod.CompileClock() as clock:
        assert thrice(3) == 9                          # compiled already: nothing
    assert clock.seconds == 0.0

    def fake_compile(pause):
        with ev.trigger_event("numba:compile", data={}):
            with ev.trigger_event("numba:compile", data={}):   # a callee inside
                time.sleep(pause)

    with jitmod.CompileClock() as clock:
        fake_compile(0.2)
        other = threading.Thread(target=fake_compile, args=(0.5,))
        other.start()
        other.join()
    # 0.2 s once: not twice (the nested event) and without the other thread's 0.5 s; the
    # bounds are those of the sleeps (2 x 0.2, 0.2 + 0.5), not a timing of the machine
    assert 0.2 <= clock.seconds < 0.4


_LOADED = """
import json
import bcre_mol
from bcre_mol.models.line import kernels as K
bcre_mol.simulate(bcre_mol.load_config(None).with_overrides(
    {"grid.cells": 30, "time.t_end": 0.1, "time.outputs": 3}))
print(json.dumps({"diagnostics": len(K.diagnostics.signatures),
                  "jacobian": len(K.jacobian_blocks.signatures),
                  "rhs": K.rhs_kernel.cache_info().currsize}))
"""


def test_a_band_run_loads_only_the_kernels_it_uses():
    """The default run (band solver: CVODE's own difference quotients) loads one
    right-hand side, the diagnostics for one type of array, and no analytic Jacobian."""
    env = {**os.environ, "BCRE_MOL_KERNELS": "specialised"}     # a user's default
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", _LOADED], capture_output=True, text=True,
                         timeout=300, cwd=ROOT, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads(out.stdout.strip().splitlines()[-1]) == {
        "diagnostics": 1, "jacobian": 0, "rhs": 1}


_ONE_TYPE = """
import json
import bcre_mol
from bcre_mol.examples import load_example
from bcre_mol.models.line import kernels as L
from bcre_mol.models.surface import kernels as K
from bcre_mol.models.mixture import kernels as M
bcre_mol.simulate(load_example("table-pile").with_overrides(
    {"grid.cells": [12, 12], "time.t_end": 0.5, "time.outputs": 3}))
bcre_mol.simulate(load_example("silo-segregation").with_overrides(
    {"grid.cells": 20, "time.t_end": 0.2, "time.outputs": 3}))
print(json.dumps({name: len(f.signatures) for name, f in [
    ("surface_rhs", K.surface_rhs), ("surface_diagnostics", K.surface_diagnostics),
    ("surface_jacobian", K.surface_jacobian), ("outflow_jacobian", K.outflow_jacobian),
    ("mixture_diagnostics", M.diagnostics), ("mixture_generic", M.rhs_generic)]}))
"""


def test_each_kernel_of_a_surface_and_a_mixture_run_compiles_for_one_type_of_state():
    """The warm-up, CVODE's callbacks, the Jacobian and the diagnostics hand every
    kernel a read-only state (CVODE's own type): a writable one would compile the same
    kernel a second time (the surface's right-hand side once took 40-70 s more on a
    first run for that).  The mixture runs the generic right-hand side here."""
    env = {**os.environ, "BCRE_MOL_KERNELS": "generic"}
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", _ONE_TYPE], capture_output=True, text=True,
                         timeout=1800, cwd=ROOT, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    counts = json.loads(out.stdout.strip().splitlines()[-1])
    assert counts == {"surface_rhs": 1, "surface_diagnostics": 1, "surface_jacobian": 1,
                      "outflow_jacobian": 1, "mixture_diagnostics": 1,
                      "mixture_generic": 1}, counts


# --- the generic right-hand side against the specialised ones ---------------------------

#: line variants over which the two right-hand sides are compared: between them every
#: exchange law of a line, every velocity law, reconstruction, limiter and slope stencil
#: (the test below checks that none is missing)
GENERIC_LINE = [
    {},
    {"model.exchange": "bcre", "model.velocity": "gradient", "numerics.slope": "central",
     "numerics.limiter": "minmod", "parameters.alpha": -0.2, "parameters.beta": 0.4},
    {"model.exchange": "thermodynamic", "model.velocity": "equivalent",
     "numerics.limiter": "vanleer", "boundary.left": "inflow", "boundary.inflow_flux": 0.2},
    {"model.exchange": "boutreux", "model.velocity": "slope", "numerics.advection": "upwind1",
     "parameters.slope_switch_width": 0.1, "model.rolling": "bcre"},
    {"numerics.advection": "central", "numerics.slope": "eno2", "boundary.left": "periodic",
     "boundary.right": "periodic"},
    {"model.velocity": "descent", "numerics.limiter": "mc", "numerics.slope": "eno2"},
    {"model.exchange": "bcre", "numerics.limiter": "superbee"},
]
#: mixture variants: both rolling equations, every reconstruction and slope stencil
GENERIC_MIXTURE = [
    {},
    {"model.rolling": "makse", "numerics.advection": "upwind1", "numerics.slope": "central"},
    {"numerics.advection": "central", "numerics.limiter": "minmod"},
]


def _both_right_hand_sides(cfg):
    """The specialised and the generic right-hand side of a config's system at a rough
    state (its initial state plus noise of up to 1e-3: every branch of a law and a
    limiter)."""
    problem = variant_of(cfg).build_problem(cfg)
    s = problem.system
    K = importlib.import_module(type(s).__module__.replace(".system", ".kernels"))
    y = problem.y0.copy()
    m = s.layout.nfields * s.layout.cells
    y[:m] += 1e-3 * np.random.default_rng(7).random(m)
    a, b = np.full(s.size, np.nan), np.full(s.size, np.nan)
    K.rhs_kernel(*K.law_key(s.variant))(0.3, y, a, s._fw, s._iw)
    K.rhs_generic(0.3, y, b, s._fw, s._iw)
    return a, b


def test_the_line_variants_compared_cover_every_law_and_stencil():
    from bcre_mol.discretisation.reconstruction import LIMITER_NAMES, SCHEMES
    from bcre_mol.discretisation.stencils import SLOPES
    from bcre_mol.laws.exchange import EXCHANGE_LAWS
    from bcre_mol.laws.velocity import VELOCITY_LAWS
    base = bcre_mol.load_config(None)
    seen = {k: {base.get(k)} | {v.get(k, base.get(k)) for v in GENERIC_LINE}
            for k in ("model.exchange", "model.velocity", "numerics.advection",
                      "numerics.limiter", "numerics.slope")}
    assert seen["model.exchange"] == set(EXCHANGE_LAWS) - {"capture"}   # capture: a mixture
    assert seen["model.velocity"] == set(VELOCITY_LAWS)
    assert seen["numerics.advection"] == set(SCHEMES)
    assert seen["numerics.limiter"] == set(LIMITER_NAMES)
    assert seen["numerics.slope"] == set(SLOPES)


@pytest.mark.parametrize("over", GENERIC_LINE + [dict(v, mixture=True) for v in GENERIC_MIXTURE],
                         ids=[f"line{k}" for k in range(len(GENERIC_LINE))]
                         + [f"mixture{k}" for k in range(len(GENERIC_MIXTURE))])
def test_the_generic_right_hand_side_is_the_specialised_one_bit_for_bit(over):
    """``BCRE_MOL_KERNELS=generic`` (the test suite's choice, tests/conftest.py) reads the
    laws and stencils at run time instead of compiling them in: the same operations in
    the same order, so no tolerance (exact equality, every entry, the mass states too)."""
    over = dict(over)
    if over.pop("mixture", False):
        cfg = bcre_mol.examples.load_example("silo-segregation")
    else:
        cfg = bcre_mol.load_config(None)
    cfg = cfg.with_overrides({"grid.cells": 40, **over})
    a, b = _both_right_hand_sides(cfg)
    assert np.isfinite(a).all()
    assert np.array_equal(a, b)


def test_the_kernel_choice_of_the_environment_is_checked_in_one_line(tmp_path):
    env = {**os.environ, "BCRE_MOL_KERNELS": "fast"}
    out = subprocess.run([sys.executable, "-m", "bcre_mol", "run", "-o",
                          str(tmp_path / "x.nc")], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path, env=env)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "BCRE_MOL_KERNELS='fast'" in lines[0], out.stderr
    assert "'specialised'" in lines[0] and "'generic'" in lines[0]
    assert not list(tmp_path.iterdir())
