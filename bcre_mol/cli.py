"""The ``bcre-mol`` command line.

``bcre-mol run [CONFIG] [-o OUT.nc] [--set KEY=VALUE ...] [--plot OUT.png] [--quiet]``
``bcre-mol examples`` | ``bcre-mol example NAME`` | ``bcre-mol plot OUT.nc [-o OUT.png]``
``bcre-mol sweep`` | ``bcre-mol converge``: studies on Dask (:mod:`bcre_mol.studies.cli`)

Other packages add sub-commands through the ``bcre_mol.commands`` entry-point
group (``validation`` adds ``validate``), so this module never imports them.

Exit status: 0 success; 2 bad config or arguments (one line on stderr naming the
key, nothing written); 1 the integrator failed (the partial result is written,
with ``status = "failed"``).
"""
from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import entry_points
from pathlib import Path

from .errors import ConfigError

PROG = "bcre-mol"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        print(f"{PROG}: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def _default_output(title: str) -> Path:
    """``<title>.nc`` in the current folder (path separators replaced)."""
    name = "".join("_" if c in "/\\\0" else c for c in title).strip() or "bcre-mol"
    return Path(f"{name}.nc")


def _resolve_config(arg: str | None):
    """A config file path, or the name of a bundled example, or the default example."""
    from . import examples
    if arg is None:
        return examples.example_path(examples.DEFAULT)
    if not os.path.exists(arg) and arg in examples.list_examples():
        return examples.example_path(arg)
    return Path(arg)


class _Progress:
    """tqdm bar over simulated time, with the solver's step count."""

    def __init__(self, t0: float, t_end: float, enabled: bool):
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=t_end - t0, unit="t", file=sys.stderr, dynamic_ncols=True,
                            bar_format="{l_bar}{bar}| t={n:.4g}/{total:.4g} [{elapsed}<{remaining}]{postfix}")
        self.t0 = t0
        self.last = t0

    def __call__(self, t: float, steps: int) -> None:
        if self.bar is not None:
            self.bar.update(t - self.last)
            self.last = t
            if steps % 20 == 0:
                self.bar.set_postfix_str(f"steps={steps}", refresh=False)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def cmd_run(args) -> int:
    from .config import load_config, parse_set_option
    from .output import write_netcdf
    from .problem import build_problem
    from .simulation import solve, to_dataset

    cfg = load_config(_resolve_config(args.config))
    if args.set:
        cfg = cfg.with_overrides(dict(parse_set_option(item) for item in args.set))
    out = Path(args.output) if args.output else _default_output(cfg["title"])
    if out.is_dir():
        raise ConfigError(f"-o {out}: is a folder; give a file name such as {out / 'run.nc'}")
    problem = build_problem(cfg)                       # every input error surfaces here
    quiet = args.quiet or not sys.stderr.isatty()
    bar = _Progress(float(problem.t_out[0]), float(problem.t_out[-1]), not quiet)
    try:
        result = solve(problem, bar)
    finally:
        bar.close()
    ds = to_dataset(problem, result)
    write_netcdf(ds, out)
    if args.plot:
        from .plotting import plot_dataset
        plot_dataset(ds, args.plot)
    a = ds.attrs
    if not result.success:
        print(f"{PROG}: integration failed: {result.message}; partial result "
              f"(t <= {float(ds.t[-1]):.6g}) written to {out}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"wrote {out}: {int(ds.sizes['t'])} times x {int(ds.sizes['x'])} cells, "
              f"{a['steps']} steps, {a['rhs_evals']} RHS, {a['jac_evals']} Jacobians, "
              f"{a['wall_time_s']:.3g} s ({a['linear_solver']}), "
              f"max |mass_error| = {float(abs(ds.mass_error).max()):.3g}")
    return 0


def cmd_examples(args) -> int:
    from . import examples
    for name in examples.list_examples():
        first = next((ln.lstrip("# ").strip() for ln in examples.example_text(name).splitlines()
                      if ln.startswith("#")), "")
        print(f"{name:16s} {first}")
    return 0


def cmd_example(args) -> int:
    from . import examples
    sys.stdout.write(examples.example_text(args.name))
    return 0


def cmd_plot(args) -> int:
    from .output import open_dataset
    from .plotting import plot_dataset
    src = Path(args.file)
    if not src.is_file():
        raise ConfigError(f"plot: file '{src}' not found")
    try:
        ds = open_dataset(src)
    except Exception as exc:  # a netCDF library error: a bad argument, not a crash
        raise ConfigError(f"plot: cannot read '{src}' as netCDF: {exc}") from None
    for name in ("R", "S", "h", "r", "mass_error"):
        if name not in ds:
            raise ConfigError(f"plot: '{src}' is not a bcre-mol result (no variable {name})")
    out = Path(args.output) if args.output else src.with_suffix(".png")
    plot_dataset(ds, out)
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="BCRE granular surface flows by the method of lines "
                "(SUNDIALS CVODE, BDF).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a config (default: the built-in 'avalanche' example)")
    r.add_argument("config", nargs="?", help="TOML config file or bundled example name")
    r.add_argument("-o", "--output", help="output netCDF file (default: <title>.nc)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                   help="override one key, e.g. --set parameters.gamma=2 (value as TOML)")
    r.add_argument("--plot", metavar="OUT.png", help="also plot the result")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    r.set_defaults(func=cmd_run)
    e = sub.add_parser("examples", help="list the bundled examples")
    e.set_defaults(func=cmd_examples)
    e1 = sub.add_parser("example", help="print a bundled example as TOML")
    e1.add_argument("name")
    e1.set_defaults(func=cmd_example)
    pl = sub.add_parser("plot", help="plot a result file")
    pl.add_argument("file", metavar="OUT.nc")
    pl.add_argument("-o", "--output", help="PNG file (default: OUT.png)")
    pl.set_defaults(func=cmd_plot)
    from .studies.cli import register as register_studies
    register_studies(sub)                       # sweep, converge (Dask)
    for ep in entry_points(group="bcre_mol.commands"):
        try:
            register = ep.load()
        except ImportError as exc:   # keep the command, explain why it cannot run
            _unavailable(sub, ep.name, exc)
            continue
        register(sub)
    return p


def _unavailable(sub, name: str, exc: Exception) -> None:
    def fail(args, _msg=f"{name}: unavailable ({exc.__class__.__name__}: {exc})"):
        raise ConfigError(_msg)
    q = sub.add_parser(name, help=f"(unavailable: {exc})")
    q.add_argument("rest", nargs=argparse.REMAINDER)
    q.set_defaults(func=fail)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
