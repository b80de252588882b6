"""What compiling the kernels costs a user: the first run of each bundled example with an
empty kernel cache against the same run with the cache warm, and (``--tests``) the fast
test tier cold and warm.

Each measurement runs in a new process with ``NUMBA_CACHE_DIR`` a new empty folder (cold),
then again with that folder filled (warm); the compilation is the difference.  With
``--against PATH`` (another checkout of the package) every row is measured for both
trees in the same run, one after the other, and the ratio printed beside them.

    python benchmarks/compile.py                       # every example, this tree
    python benchmarks/compile.py --against ../other    # side by side with another tree
    python benchmarks/compile.py --tests               # and the fast test tier

Writes ``benchmarks/compile.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _timed(cmd: list[str], env: dict, cwd: pathlib.Path) -> float:
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
    return wall


def cold_and_warm(cmd: list[str], tree: pathlib.Path, work: pathlib.Path) -> dict:
    """Seconds of ``cmd`` with an empty kernel cache, then with it filled."""
    cache = pathlib.Path(tempfile.mkdtemp(prefix="kernels-", dir=work))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(tree),
           "MPLBACKEND": "Agg", "BCRE_MOL_COMPILE_NOTICE": "0"}
    cold = _timed(cmd, env, work)
    warm = _timed(cmd, env, work)
    return {"cold_s": round(cold, 2), "warm_s": round(warm, 2),
            "compile_s": round(cold - warm, 2)}


def examples(tree: pathlib.Path) -> list[str]:
    return sorted(p.stem for p in (tree / "bcre_mol" / "examples").glob("*.toml"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", type=pathlib.Path, default=None,
                    help="another checkout, measured side by side")
    ap.add_argument("--examples", default="", help="comma-separated names (default: all)")
    ap.add_argument("--tests", action="store_true", help="also the fast test tier")
    ap.add_argument("-o", "--output", type=pathlib.Path,
                    default=ROOT / "benchmarks" / "compile.json")
    args = ap.parse_args(argv)
    trees = {"this": ROOT}
    if args.against is not None:
        trees["against"] = args.against.resolve()
    names = [n for n in args.examples.split(",") if n] or examples(ROOT)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = pathlib.Path(tmp)
        for name in names:
            row = {"case": f"run {name}"}
            for label, tree in trees.items():
                out = work / f"{label}-{name}.nc"
                row[label] = cold_and_warm([sys.executable, "-m", "bcre_mol", "run", name,
                                            "--quiet", "-o", str(out)], tree, work)
            rows.append(row)
            _print(row, trees)
        if args.tests:
            row = {"case": "fast test tier"}
            for label, tree in trees.items():
                row[label] = cold_and_warm([sys.executable, "-m", "pytest", "-q", "-x",
                                            "-p", "no:cacheprovider"], tree, tree)
            rows.append(row)
            _print(row, trees)
    args.output.write_text(json.dumps({"python": sys.version.split()[0], "rows": rows},
                                      indent=1) + "\n")
    print(f"wrote {args.output}")
    return 0


def _print(row: dict, trees: dict) -> None:
    parts = [f"{row['case']:34s}"]
    for label in trees:
        r = row[label]
        parts.append(f"{label}: cold {r['cold_s']:7.2f} s  warm {r['warm_s']:6.2f} s  "
                     f"compile {r['compile_s']:7.2f} s")
    if len(trees) == 2:
        a, b = (row[label]["compile_s"] for label in trees)
        parts.append(f"compile ratio {a / b:5.2f}" if b > 0 else "")
    print("  |  ".join(parts), flush=True)


if __name__ == "__main__":
    sys.exit(main())
