"""The generic right-hand side of a line and a mixture against the specialised one, side
by side in one process: nanoseconds per cell of one call of each on the same state, their
ratio, and whether the two results are equal bit for bit.

The specialised kernel (``rhs_kernel``: the laws and stencils of the run compiled in as
constants) is what a run uses by default; the generic one (``rhs_generic``: the same
code with those switches read from the work array at run time, one compilation for
every combination) is what ``BCRE_MOL_KERNELS=generic`` chooses (docs/model.md,
"Discretisation").  Each case is a bundled example with overrides; the state is its
initial one plus uniform noise of up to 1e-3 (every branch of the laws and limiters);
the time is the best of ``--repeat`` blocks of 10 calls, after one call of each (the
compilation, or the load from the cache, stays out).

    python benchmarks/generic_kernels.py
    python benchmarks/generic_kernels.py --cases "avalanche,grid.cells=100000" --repeat 15
"""
from __future__ import annotations

import argparse
import importlib
import time

import numpy as np

from bcre_mol.examples import load_example
from bcre_mol.pipeline.variants import variant_of

CASES = ("avalanche,grid.cells=100000", "fig3-diffusion,grid.cells=100000",
         "fig4-front,grid.cells=100000", "silo-segregation,grid.cells=50000")


def best_of(fn, args, repeat: int, inner: int = 10) -> float:
    """The least seconds per call over ``repeat`` blocks of ``inner`` calls."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(inner):
            fn(*args)
        best = min(best, (time.perf_counter() - start) / inner)
    return best


def parse_case(case: str):
    """``"name,key=value,..."`` -> the example's config with those overrides (integers
    where the value is one)."""
    name, *pairs = case.split(",")
    over = {}
    for pair in pairs:
        key, value = pair.split("=")
        over[key] = int(value) if value.lstrip("-").isdigit() else value
    return load_example(name).with_overrides(over)


def measure(case: str, repeat: int) -> dict:
    cfg = parse_case(case)
    problem = variant_of(cfg).build_problem(cfg)
    s = problem.system
    K = importlib.import_module(type(s).__module__.replace(".system", ".kernels"))
    y = problem.y0.copy()
    m = s.layout.nfields * s.layout.cells
    y[:m] += 1e-3 * np.random.default_rng(0).random(m)
    specialised = K.rhs_kernel(*K.law_key(s.variant))
    a, b = np.zeros(s.size), np.zeros(s.size)
    specialised(0.0, y, a, s._fw, s._iw)
    K.rhs_generic(0.0, y, b, s._fw, s._iw)
    t_spec = best_of(specialised, (0.0, y, a, s._fw, s._iw), repeat)
    t_gen = best_of(K.rhs_generic, (0.0, y, b, s._fw, s._iw), repeat)
    return {"case": case, "cells": s.n, "specialised_ns": t_spec / s.n * 1e9,
            "generic_ns": t_gen / s.n * 1e9, "ratio": t_gen / t_spec,
            "bit_for_bit": bool(np.array_equal(a, b))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default=";".join(CASES),
                    help="';'-separated cases, each 'example,key=value,...'")
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args(argv)
    print("| case | cells | specialised ns/cell | generic ns/cell | generic / specialised "
          "| bit for bit |")
    print("|---|---|---|---|---|---|")
    for case in args.cases.split(";"):
        r = measure(case, args.repeat)
        print(f"| {r['case']} | {r['cells']} | {r['specialised_ns']:.1f} | "
              f"{r['generic_ns']:.1f} | {r['ratio']:.2f} | "
              f"{'yes' if r['bit_for_bit'] else 'NO'} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
