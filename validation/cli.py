"""``bcre-mol validate`` and ``bcre-mol crosscheck``: plugin sub-commands of ``bcre-mol``.

``bcre-mol validate [-o DIR] [--quick] [--cross-check]``

* ``-o DIR``: the report folder (default ``validation-report``): ``report.md``, PNGs,
  ``convergence.csv``;
* ``--quick``: a subset of the manufactured studies and smaller runs (under a minute;
  CI). The committed copy in ``validation/report/`` is made by
  ``bcre-mol validate --quick -o validation/report``;
* ``--cross-check``: only the cross-check against the splitting reference (every full
  or quick report already includes it when ``bcre_mol.validation.crosscheck`` is installed).

Exit status 0 if every check of the report passes, 1 if any fails.

``bcre-mol crosscheck [CONFIG] --dt D1,D2,... [--splitting lie,strang] [--numerics
auto|central|config] [--mol-rtol R] [-o DIR] [--workers N | --scheduler ADDRESS]``: the
splitting reference against the MOL for any config (:func:`bcre_mol.validation.crosscheck.
crosscheck_config`); writes ``DIR/crosscheck.nc``, ``.csv``, ``.png``.  A config the
splitting cannot represent is one line on stderr, exit status 2.

Both are registered through the ``bcre_mol.commands`` entry point (``pyproject.toml``).
"""
from __future__ import annotations

import sys

DEFAULT_OUTPUT = "validation-report"


def register(subparsers) -> None:
    """Add the ``validate`` sub-command to ``bcre-mol``'s sub-parsers."""
    p = subparsers.add_parser(
        "validate", help="run the validation studies and write a report",
        description="Manufactured-solution convergence, tolerance sweep, mass balance, "
                    "cross-check and the paper's figures; writes DIR/report.md. "
                    "Exit status 1 if any check fails.")
    p.add_argument("-o", "--output", default=DEFAULT_OUTPUT, metavar="DIR",
                   help=f"report folder (default: {DEFAULT_OUTPUT})")
    p.add_argument("--quick", action="store_true",
                   help="a subset of the studies on smaller runs (under a minute)")
    p.add_argument("--cross-check", action="store_true",
                   help="only the cross-check against the splitting reference")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    """Build the report for parsed ``args``; 0 if every check passes, else 1."""
    from .report import SECTIONS, build_report

    sections = ("cross-check",) if args.cross_check else SECTIONS
    command = ("bcre-mol validate" + (" --quick" if args.quick else "")
               + (" --cross-check" if args.cross_check else "") + f" -o {args.output}")
    log = None if args.quiet else (lambda message: print(message, file=sys.stderr, flush=True))
    report = build_report(args.output, quick=args.quick, sections=sections, log=log,
                          command=command)
    failing = [row for row in report.rows if not row.passed]
    where = report.files[0] if report.files else args.output
    if failing:
        print(f"validate: {len(failing)} of {len(report.rows)} checks FAIL; see {where}",
              file=sys.stderr)
        return 1
    print(f"validate: all {len(report.rows)} checks pass; report in {where}", file=sys.stderr)
    return 0


def register_crosscheck(subparsers) -> None:
    """Add ``crosscheck``: the splitting reference against the MOL for any config."""
    from bcre_mol.studies.cli import add_study_options

    p = subparsers.add_parser(
        "crosscheck", help="the operator-splitting reference against the MOL for a config "
                           "(Dask)",
        description="One MOL run and one split run per time step and splitting, compared "
                    "at the last output time: differences, observed orders in dt, a plot. "
                    "Where the two semi-discretisations coincide the MOL uses central "
                    "advection and slope, so the difference is the splitting error. A "
                    "config the splitting cannot represent is refused (exit status 2).")
    add_study_options(p)
    p.add_argument("--dt", required=True, metavar="D1,D2,...",
                   help="split time steps, e.g. 0.1,0.05,0.025")
    # (the choices are bcre_mol.validation.splitting.SPLITTINGS, checked when the command runs:
    # importing the splitting module here would slow down every bcre-mol command)
    p.add_argument("--splitting", default="lie,strang", metavar="lie|strang",
                   help="one or both of lie, strang (default: both)")
    p.add_argument("--numerics", default="auto", metavar="auto|central|config",
                   help="the MOL's advection and slope: auto (central where the "
                        "semi-discretisations coincide), central, or the config's")
    p.add_argument("--mol-rtol", type=float, metavar="R",
                   help="the MOL's rtol (default: min(solver.rtol, 1e-9); atol scaled "
                        "alike)")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="output folder (default: <title>-crosscheck)")
    p.set_defaults(func=run_crosscheck)


def run_crosscheck(args) -> int:
    """``bcre-mol crosscheck``: 0 if every run finished, else 1."""
    from pathlib import Path

    import numpy as np
    from bcre_mol.errors import ConfigError
    from bcre_mol.studies.cli import parse_list, slug, study_config

    from .crosscheck import crosscheck_config, format_crosscheck, write_crosscheck

    cfg = study_config(args)
    dts = parse_list(args.dt, "--dt", float)
    splittings = [s.strip() for s in args.splitting.split(",") if s.strip()]
    outdir = Path(args.output) if args.output else Path(f"{slug(cfg.title)}-crosscheck")
    if outdir.exists() and not outdir.is_dir():
        raise ConfigError(f"-o {outdir}: exists and is not a folder")
    ds = crosscheck_config(cfg, dts, splittings=splittings, numerics=args.numerics,
                           mol_rtol=args.mol_rtol, workers=args.workers,
                           scheduler=args.scheduler,
                           progress=not args.quiet and sys.stderr.isatty())
    print(format_crosscheck(ds))
    files = write_crosscheck(ds, outdir)
    if not args.quiet:
        print("wrote " + ", ".join(str(f) for f in files))
    bad = int(np.sum(ds.status.values != "ok")) + (ds.attrs["mol_status"] != "ok")
    if ds.attrs["mol_status"] != "ok":
        print(f"bcre-mol: crosscheck: the MOL run {ds.attrs['mol_status']}: "
              f"{ds.attrs['mol_message']}", file=sys.stderr)
    for s in ds.splitting.values:
        for k, dt in enumerate(ds.dt.values):
            st = ds.status.sel(splitting=s).values[k]
            if st != "ok":
                print(f"bcre-mol: crosscheck: {s} dt = {dt:g}: {st}: "
                      f"{ds.message.sel(splitting=s).values[k]}", file=sys.stderr)
    return 1 if bad else 0
