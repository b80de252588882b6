"""The ``bcre-mol`` command line.

``bcre-mol run [CONFIG] [-o OUT.nc] [--set KEY=VALUE ...] [--plot OUT.png]
[--animate OUT.gif] [--quiet]``
``bcre-mol examples`` | ``bcre-mol example NAME`` | ``bcre-mol plot OUT.nc [-o OUT.png]``
``bcre-mol sweep`` | ``bcre-mol converge``: studies on Dask (:mod:`bcre_mol.studies.cli`)

``bcre-mol animate OUT.nc [-o OUT.gif|OUT.mp4|OUT.html] [--fps FPS] [--frames N]``
``bcre-mol schema [-o FILE]``: the JSON Schema of a config file (:mod:`bcre_mol.config.docs`)

Without ``-o``, ``run`` writes ``<name>.nc`` in the current folder: the example's name for a
bundled example (``avalanche.nc`` for the default run), else the config file's name without
its suffix, each reduced to letters, digits, ``.``, ``_`` and ``-`` (other runs of characters
become one ``-``), so the name has no spaces.

Other packages add sub-commands through the ``bcre_mol.commands`` entry-point
group (``bcre_mol.validation`` adds ``validate``), so this module never imports them.

Exit status: 0 success; 2 bad config or arguments (one line on stderr naming the
key, nothing written), including a run too big for the available memory and an
output or plot path that cannot be written; 1 the integrator failed (the partial
result is written, with ``status = "failed"``) or anything else went wrong after the
start (one line, what was computed is kept); 130 / 143 interrupted by SIGINT /
SIGTERM (the result so far is written, ``status = "interrupted"``; a second signal
stops at once, leaving the last checkpoint).  ``bcre-mol run`` rewrites its output
with the result so far every ``--checkpoint-every`` seconds (default 60, ``0``: never).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import shlex
import sys
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from bcre_mol import examples
from bcre_mol.config.schema import did_you_mean, parse_set_option, slug
from bcre_mol.config.docs import json_schema
from bcre_mol.discretisation.jit import specialised_kernels
from bcre_mol.errors import ConfigError, one_line
from bcre_mol.pipeline.control import DEFAULT_CHECKPOINT_EVERY
from bcre_mol.studies.cli import register as register_studies

DEFAULT_EXAMPLE = examples.DEFAULT

PROG = "bcre-mol"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if choice:       # a misspelt sub-command: the nearest one
            hint = did_you_mean(choice[1], re.findall(r"'([^']*)'", choice[2]))
            message = message.replace(f"'{choice[1]}' (", f"'{choice[1]}'"
                                      f"{':' if hint else ''}{hint} (", 1)
        print(f"{PROG}: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def _default_output(config: str | None) -> Path:
    """``<name>.nc`` in the current folder for a config argument (see module doc)."""
    return Path(f"{slug(Path(config or DEFAULT_EXAMPLE).stem)}.nc")


def _command_line(args) -> str:
    """The command as typed (for the ``history`` attribute of the output)."""
    return shlex.join([PROG, *getattr(args, "argv", [])])


def _say(line: str) -> None:
    print(f"{PROG}: {line}", file=sys.stderr, flush=True)


def _noted(exc) -> str:
    return f"; {exc.note}" if exc.note else ""


def cmd_run(args) -> int:
    """``bcre-mol run``: the arguments to :func:`bcre_mol.pipeline.runner.run`, its outcome to
    the terminal and the exit status."""
    from bcre_mol.pipeline.runner import IntegrationError, Interrupted, OutputError, run
    from bcre_mol.plotting.figures import animate_dataset, check_animation_path, plot_dataset
    from bcre_mol.pipeline.resources import check_output_path, check_writable
    from bcre_mol.pipeline.control import Aborted

    out = Path(args.output) if args.output else _default_output(args.config)
    every = args.checkpoint_every
    if not (math.isfinite(every) and every >= 0):
        raise ConfigError(f"--checkpoint-every {every:g}: must be a number of seconds >= 0 "
                          f"(0: no checkpoints)")
    check_output_path(out, "-o")                      # before any work: refused, not lost
    pictures = [(path, "--" + kind) for path, kind in ((args.plot, "plot"),
                                                       (args.animate, "animate")) if path]
    for path, option in pictures:
        (check_writable if option == "--plot" else check_animation_path)(path, option)
    try:
        ds = run(args.config or DEFAULT_EXAMPLE, output=out,
                 overrides=dict(parse_set_option(item) for item in args.set),
                 progress=not (args.quiet or not sys.stderr.isatty()),
                 checkpoint_every=every, history=_command_line(args), notify=_say)
    except Interrupted as exc:
        what = "the whole result" if exc.complete else "the result so far"
        _say(f"{exc}: {what} (t <= {float(exc.dataset['t'].values[-1]):.6g}, status "
             f"'{exc.dataset.attrs['status']}') written to {out}{_noted(exc)}; continue "
             f"with --set \"initial.from='{out}'\"")
        return exc.exit_status
    except IntegrationError as exc:
        if exc.reached_end:
            _say(f"error: the run reached t_end but {exc.note} ({out})")
        else:
            _say(f"integration failed: {exc}; partial result (t <= "
                 f"{float(exc.dataset['t'].values[-1]):.6g}) written to {out}{_noted(exc)}")
        return 1
    except OutputError as exc:
        _say(f"error: {exc}")
        return 1
    except Aborted as exc:
        _say(f"{exc}: stopped at once; {exc.kept}")
        return exc.exit_status
    written = [str(out)]
    for path, option in pictures:
        try:
            (plot_dataset if option == "--plot" else animate_dataset)(ds, path)
        except Exception as exc:
            what = "plot" if option == "--plot" else "animation"
            _say(f"error: {what} to {path} failed ({one_line(exc)}); the result is in {out}")
            return 1
        written.append(str(path))
    if not args.quiet:
        a = ds.attrs
        cells = " x ".join(str(n) for n in reversed(ds["R"].shape[1:]))  # nx (x ny)
        print(f"wrote {', '.join(written)}: {ds['t'].size} times x {cells} cells, "
              f"{a['steps']} steps, {a['rhs_evals']} RHS "
              f"evaluations, {a['jac_evals']} Jacobians ({a['linear_solver']}), "
              f"{a['wall_time_s']:.3g} s integrating (kernels: "
              f"{a.get('compile_time_s', 0.0):.3g} s loading or compiling), max |mass_error| = "
              f"{float(np.max(np.abs(ds['mass_error'].values))):.3g}"
              + (f"; solver.method = 'auto' ran {a['method']}: {a['auto_reason']}"
                 if "auto_reason" in a else ""))
    return 0


def cmd_examples(args) -> int:
    """``bcre-mol examples``: two columns, each example's name and its description."""
    names = examples.list_examples()
    width = max(map(len, names))
    for name in names:
        print(f"{name:<{width}}  {examples.describe_example(name)}")
    return 0


def cmd_example(args) -> int:
    sys.stdout.write(examples.example_text(args.name))
    return 0


def cmd_schema(args) -> int:
    text = json.dumps(json_schema(), indent=2) + "\n"
    if not args.output:
        sys.stdout.write(text)
        return 0
    try:
        Path(args.output).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"-o {args.output}: cannot write it ({exc.strerror or exc})") from None
    print(f"wrote {args.output}")
    return 0


def _read_result(path: str, command: str):
    """The bcre-mol result in ``path`` (:func:`bcre_mol.open_dataset`), or a one-line
    :class:`ConfigError` naming ``command``."""
    from bcre_mol.io.dataset import open_dataset
    src = Path(path)
    if not src.is_file():
        raise ConfigError(f"{command}: file '{src}' not found")
    try:
        ds = open_dataset(src)
    except Exception as exc:  # a netCDF library error: a bad argument, not a crash
        raise ConfigError(f"{command}: cannot read '{src}' as netCDF: {exc}") from None
    for name in ("R", "S", "h", "rolling_height", "mass_error"):
        if name not in ds:
            raise ConfigError(f"{command}: '{src}' is not a bcre-mol result "
                              f"(no variable {name})")
    return src, ds


def cmd_plot(args) -> int:
    from bcre_mol.plotting.figures import plot_dataset
    src, ds = _read_result(args.file, "plot")
    out = Path(args.output) if args.output else src.with_suffix(".png")
    plot_dataset(ds, out)
    print(f"wrote {out}")
    return 0


def cmd_animate(args) -> int:
    from bcre_mol.plotting.figures import animate_dataset, check_animation_path
    out = Path(args.output) if args.output else Path(args.file).with_suffix(".gif")
    check_animation_path(out, "-o")                  # before reading or drawing anything
    if not (args.fps > 0 and args.fps <= 1000):
        raise ConfigError(f"--fps {args.fps:g}: must be a number in (0, 1000]")
    if args.frames is not None and args.frames < 1:
        raise ConfigError(f"--frames {args.frames}: must be an integer >= 1")
    _, ds = _read_result(args.file, "animate")
    animate_dataset(ds, out, frames=args.frames, fps=args.fps)
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="BCRE granular surface flows by the method of lines "
                "(SUNDIALS CVODE, BDF).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a config (default: the built-in 'avalanche' example)")
    r.add_argument("config", nargs="?", help="TOML config file or bundled example name")
    r.add_argument("-o", "--output", help="output netCDF file (default: <name>.nc, the "
                   "example's name or the config file's name, without spaces)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                   help="override one key, e.g. --set parameters.gamma=2 (value as TOML)")
    r.add_argument("--plot", metavar="OUT.png", help="also plot the result")
    r.add_argument("--animate", metavar="OUT.gif", help="also animate the result "
                   "(.gif, .mp4 with ffmpeg, or .html)")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    r.add_argument("--checkpoint-every", type=float, default=DEFAULT_CHECKPOINT_EVERY,
                   metavar="SECONDS",
                   help="rewrite the output with the result so far every SECONDS of wall "
                        f"time, from the first SECONDS on (default {DEFAULT_CHECKPOINT_EVERY:g}; "
                        "0: never)")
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
    an = sub.add_parser("animate", help="animate a result file: the profile at every "
                        "output time (.gif, .mp4 with ffmpeg, .html)")
    an.add_argument("file", metavar="OUT.nc")
    an.add_argument("-o", "--output", help="OUT.gif, OUT.mp4 or OUT.html (default: OUT.gif)")
    an.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    an.add_argument("--frames", type=int, metavar="N", help="at most N frames, evenly "
                    "spread over the output times (default: every output time, at most 300)")
    an.set_defaults(func=cmd_animate)
    sc = sub.add_parser("schema", help="print the JSON Schema of a config file (for editors: "
                        "'#:schema ./bcre-mol.schema.json' as a config's first line)")
    sc.add_argument("-o", "--output", help="file to write (default: standard output)")
    sc.set_defaults(func=cmd_schema)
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
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        try:
            specialised_kernels()       # an environment the kernels cannot take: say so now
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:     # a fault, not a mistake of the user: one line, no traceback
        print(f"{PROG}: error: {args.command} failed: {type(exc).__name__}: "
              f"{' '.join(str(exc).split()) or 'no message'}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
