"""``bcre-mol validate``: the validation report, as a plugin sub-command of ``bcre-mol``.

``bcre-mol validate [-o DIR] [--quick] [--cross-check]``

* ``-o DIR``: the report folder (default ``validation-report``): ``report.md``, PNGs,
  ``convergence.csv``;
* ``--quick``: a subset of the manufactured studies and smaller runs (under a minute;
  CI). The committed copy in ``validation/report/`` is made by
  ``bcre-mol validate --quick -o validation/report``;
* ``--cross-check``: only the cross-check against the splitting reference (every full
  or quick report already includes it when ``validation.crosscheck`` is installed).

Exit status 0 if every check of the report passes, 1 if any fails.
Registered through the ``bcre_mol.commands`` entry point (``pyproject.toml``).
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
