"""``bcre-mol sweep`` and ``bcre-mol converge``: studies of any config on Dask.

``bcre-mol sweep [CONFIG] --vary KEY=V1,V2,... [--vary ...] [--zip] [-o OUT.nc] [--resume]``
``bcre-mol converge [CONFIG] --cells 100,200,400,800 | --rtol 1e-4,1e-6,1e-8 [-o DIR]``
(on a surface ``--cells`` counts the cells along x; each grid keeps the config's aspect
ratio, ``grid.cells = [N, N ny / nx]``)

Both take ``--workers N`` (a local cluster of N worker processes, default the number
of cores) or ``--scheduler tcp://host:port`` (an existing cluster), ``--set KEY=VALUE``
(as ``bcre-mol run``) and ``--quiet``.  Every argument is checked, and every member's
config validated, before a cluster starts: a bad one is one line on stderr and exit
status 2.  Exit status 1 if a member did not finish ``ok`` (the others are written).
``SIGINT`` or ``SIGTERM`` (a batch scheduler's time limit) during a sweep writes the
members finished so far (the others ``not-run``, for ``--resume``) and exits 130 / 143.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from bcre_mol.config.schema import load_config, parse_set_option, slug
from bcre_mol.errors import ConfigError
from bcre_mol.examples import DEFAULT as DEFAULT_EXAMPLE
from bcre_mol.pipeline.control import exit_status, signal_name

__all__ = ["register", "add_study_options", "study_config", "parse_list", "slug"]


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: must be >= 1")
    return n


def add_study_options(p: argparse.ArgumentParser) -> None:
    """The options every study command shares (config, cluster, overrides, quiet)."""
    p.add_argument("config", nargs="?", metavar="CONFIG",
                   help="TOML config file or bundled example name (default: the built-in "
                        "'avalanche' example)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                   help="override one key of the config for every member (value as TOML)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_workers, metavar="N",
                       help="worker processes of the local Dask cluster (default: the "
                            "number of cores)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://host:8786")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary lines")


def study_config(args):
    """The config of a study command: file or example, with its ``--set`` overrides."""
    cfg = load_config(args.config or DEFAULT_EXAMPLE)
    if args.set:
        cfg = cfg.with_overrides(dict(parse_set_option(item) for item in args.set))
    return cfg


def parse_list(text: str, option: str, kind=float) -> list:
    """``"100,200,400"`` -> ``[100, 200, 400]`` (``kind`` int or float)."""
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            if kind is int:
                out.append(int(part))
            else:
                value = float(part)
                out.append(value)
        except ValueError:
            raise ConfigError(f"{option} {text}: {part!r} is not "
                              f"{'an integer' if kind is int else 'a number'}") from None
    return out


def _progress(args) -> bool:
    return not args.quiet and sys.stderr.isatty()


def _log(args):
    if args.quiet:
        return None
    return lambda message: print(f"bcre-mol: {message}", file=sys.stderr)


def _point(summary, flat: int) -> str:
    """``key=value, ...`` of the member at flat index ``flat`` of the summary."""
    import numpy as np
    status = summary["status"]
    point = summary.isel(dict(zip(status.dims, np.unravel_index(flat, status.shape))))
    return ", ".join(f"{k}={point[k].values.item()}" for k in point.coords if k != "member")


def cmd_sweep(args) -> int:
    import numpy as np

    from bcre_mol.studies.functionals import Functionals, check_functionals
    from bcre_mol.studies.sweeps import SweepInterrupted, parse_vary, sweep

    cfg = study_config(args)
    vary = parse_vary(args.vary)
    scalars = None
    if args.functionals:
        names = check_functionals([s.strip() for s in args.functionals.split(",")])
        scalars = Functionals(names)
    out = Path(args.output) if args.output else Path(f"{slug(cfg.title)}-sweep.nc")
    start = time.perf_counter()
    received = []

    def terminate(signum, frame):      # SIGTERM stops a sweep as Ctrl-C does
        received.append(signum)
        signal.signal(signum, previous)  # a second SIGTERM: the default (end at once)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        tree = sweep(cfg, vary, zip=args.zip, output=out, resume=args.resume,
                     workers=args.workers, scheduler=args.scheduler, scalars=scalars,
                     progress=_progress(args), log=_log(args))
    except SweepInterrupted as stop:
        signum = received[0] if received else signal.SIGINT
        a = stop.tree.dataset.attrs
        print(f"bcre-mol: interrupted by {signal_name(signum)}: "
              f"{a['members'] - a['members_not_run']} of {a['members']} members written "
              f"to {out}; --resume runs the others", file=sys.stderr)
        return exit_status(signum)
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = tree.dataset
    status = np.asarray(summary["status"].values).ravel()
    message = np.asarray(summary["message"].values).ravel()
    counts = {s: int(np.sum(status == s)) for s in ("ok", "failed", "error") if
              np.any(status == s)}
    if not args.quiet:
        print(f"wrote {out}: {status.size} members ("
              + ", ".join(f"{n} {s}" for s, n in counts.items())
              + f") in {time.perf_counter() - start:.3g} s")
    bad = [i for i in range(status.size) if status[i] != "ok"]
    for i in bad[:20]:
        print(f"bcre-mol: sweep member {_point(summary, i)}: {status[i]}: {message[i]}",
              file=sys.stderr)
    if len(bad) > 20:
        print(f"bcre-mol: ... and {len(bad) - 20} more members not ok (see the summary's "
              f"status and message)", file=sys.stderr)
    return 1 if bad else 0


def cmd_converge(args) -> int:
    import numpy as np

    from bcre_mol.studies.convergence import converge, format_table, write_outputs
    from bcre_mol.studies.functionals import check_functionals

    cfg = study_config(args)
    cells = parse_list(args.cells, "--cells", int) if args.cells is not None else None
    rtols = parse_list(args.rtol, "--rtol", float) if args.rtol is not None else None
    fields = [s.strip() for s in args.fields.split(",") if s.strip()]
    functionals = check_functionals([s.strip() for s in args.functionals.split(",")
                                     if s.strip()])
    outdir = Path(args.output) if args.output else Path(f"{slug(cfg.title)}-convergence")
    if outdir.exists() and not outdir.is_dir():
        raise ConfigError(f"-o {outdir}: exists and is not a folder")
    ds = converge(cfg, cells=cells, rtols=rtols, fields=fields, functionals=functionals,
                  time=args.time, workers=args.workers, scheduler=args.scheduler,
                  progress=_progress(args))
    print(format_table(ds))
    files = write_outputs(ds, outdir)
    if not args.quiet:
        print("wrote " + ", ".join(str(f) for f in files))
    status = np.asarray(ds["status"].values)
    bad = np.flatnonzero(status != "ok")
    for k in bad:
        print(f"bcre-mol: converge member {ds[ds.status.dims[0]].values[k]}: {status[k]}: "
              f"{ds['message'].values[k]}", file=sys.stderr)
    return 1 if bad.size else 0


def register(subparsers) -> None:
    """Add ``sweep`` and ``converge`` to ``bcre-mol``'s sub-commands."""
    from bcre_mol.studies.functionals import DEFAULT_FUNCTIONALS, FUNCTIONALS

    s = subparsers.add_parser(
        "sweep", help="run a config for every combination of some keys' values (Dask)",
        description="Each member is an ordinary run of CONFIG with one value of each "
                    "--vary key (the product of the lists; with --zip, the lists taken "
                    "together). One netCDF file: the summary (one dimension per key) and "
                    "every member's Dataset as a group under members/.")
    add_study_options(s)
    s.add_argument("--vary", action="append", metavar="KEY=V1,V2,...", default=[],
                   required=True, help="a key and its values (TOML), e.g. "
                                       "parameters.gamma=0.5,1,2; repeat for more keys")
    s.add_argument("--zip", action="store_true",
                   help="take the --vary lists together (same lengths) instead of their "
                        "product")
    s.add_argument("-o", "--output", metavar="OUT.nc",
                   help="output file (default: <title>-sweep.nc)")
    s.add_argument("--resume", action="store_true",
                   help="keep the members of OUT.nc that finished (ok or failed); run "
                        "the rest")
    s.add_argument("--functionals", metavar="F1,F2",
                   help="extra summary scalars at the last time: "
                        + ", ".join(FUNCTIONALS))
    s.set_defaults(func=cmd_sweep)

    c = subparsers.add_parser(
        "converge", help="grid (or tolerance) convergence of a config, no exact solution "
                         "needed (Dask)",
        description="Runs CONFIG on nested grids (--cells) or at several tolerances on "
                    "one grid (--rtol), compares every member with the finest (fine cells "
                    "averaged onto the coarse ones), prints the errors and observed "
                    "orders, Richardson estimates of functionals, and writes "
                    "DIR/convergence.nc, .csv and .png.")
    add_study_options(c)
    c.add_argument("--cells", metavar="N1,N2,...",
                   help="grid ladder, each a multiple of the one before, e.g. "
                        "100,200,400,800; on a surface the cells along x, each grid "
                        "keeping the config's aspect ratio ([N, N ny/nx] cells)")
    c.add_argument("--rtol", metavar="R1,R2,...",
                   help="tolerance ladder on the config's grid, e.g. 1e-4,1e-6,1e-8 "
                        "(atol scaled alike)")
    c.add_argument("--fields", default="R,S", metavar="R,S",
                   help="fields whose errors are measured (R, S, h, r, v, exchange; "
                        "a surface: v_x, v_y in place of v)")
    c.add_argument("--functionals", default=",".join(DEFAULT_FUNCTIONALS),
                   metavar="F1,F2", help="functionals to extrapolate: "
                                         + ", ".join(FUNCTIONALS))
    c.add_argument("--time", type=float, metavar="T",
                   help="compare at this output time (default: the last)")
    c.add_argument("-o", "--output", metavar="DIR",
                   help="output folder (default: <title>-convergence)")
    c.set_defaults(func=cmd_converge)
