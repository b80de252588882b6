"""The ``bcre-mol`` command line.

``bcre-mol run [CONFIG] [-o OUT.nc] [--set KEY=VALUE ...] [--plot OUT.png]
[--animate OUT.gif] [--quiet]``
``bcre-mol examples`` | ``bcre-mol example NAME`` | ``bcre-mol plot OUT.nc [-o OUT.png]``
``bcre-mol sweep`` | ``bcre-mol converge``: studies on Dask (:mod:`bcre_mol.studies.cli`)

``bcre-mol animate OUT.nc [-o OUT.gif|OUT.mp4|OUT.html] [--fps FPS] [--frames N]``
``bcre-mol schema [-o FILE]``: the JSON Schema of a config file (:mod:`bcre_mol.configdoc`)

Without ``-o``, ``run`` writes ``<name>.nc`` in the current folder: the example's name for a
bundled example (``avalanche.nc`` for the default run), else the config file's name without
its suffix, each reduced to letters, digits, ``.``, ``_`` and ``-`` (other runs of characters
become one ``-``), so the name has no spaces.

Other packages add sub-commands through the ``bcre_mol.commands`` entry-point
group (``validation`` adds ``validate``), so this module never imports them.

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
import math
import os
import re
import shlex
import sys
from importlib.metadata import entry_points
from pathlib import Path

from .errors import ConfigError
from .runcontrol import DEFAULT_CHECKPOINT_EVERY

PROG = "bcre-mol"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        print(f"{PROG}: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def slug(text: str) -> str:
    """``text`` as a file name without spaces: every run of characters other than ASCII
    letters, digits, ``.``, ``_`` and ``-`` becomes one ``-``; ``bcre-mol`` if nothing is
    left. ``slug("avalanche on a heap")`` is ``"avalanche-on-a-heap"``."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.")
    return name or PROG


def _default_output(source) -> Path:
    """``<name>.nc`` in the current folder for the config ``source`` (see module doc)."""
    return Path(f"{slug(Path(source).stem)}.nc")


def _resolve_config(arg: str | None):
    """A config file path, or the name of a bundled example, or the default example."""
    from . import examples
    if arg is None:
        return examples.example_path(examples.DEFAULT)
    if not os.path.exists(arg) and arg in examples.list_examples():
        return examples.example_path(arg)
    return Path(arg)


def _command_line(args) -> str:
    """The command as typed (for the ``history`` attribute of the output)."""
    return shlex.join([PROG, *getattr(args, "argv", [])])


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
    from .problem import build_problem
    from .resources import check_memory, check_writable
    from .runcontrol import Aborted, RunControl, exit_status, signal_name, write_result
    from .simulation import solve

    source = _resolve_config(args.config)
    cfg = load_config(source)
    if args.set:
        cfg = cfg.with_overrides(dict(parse_set_option(item) for item in args.set))
    out = Path(args.output) if args.output else _default_output(source)
    every = args.checkpoint_every
    if not (math.isfinite(every) and every >= 0):
        raise ConfigError(f"--checkpoint-every {every:g}: must be a number of seconds >= 0 "
                          f"(0: no checkpoints)")
    check_writable(out, "-o")                         # before any work: refused, not lost
    if args.plot:
        check_writable(args.plot, "--plot")
    if args.animate:
        from .plotting import check_animation_path
        check_animation_path(args.animate, "--animate")
    check_memory(cfg)                                 # grid.cells / time.outputs too big
    problem = build_problem(cfg)                      # every input error surfaces here
    quiet = args.quiet or not sys.stderr.isatty()
    bar = _Progress(float(problem.t_out[0]), float(problem.t_out[-1]), not quiet)

    history = _command_line(args)

    def checkpoint(res):
        write_result(problem, res, out, history=history, extra_attrs={"message": (
            f"checkpoint at t = {float(res.t[-1]):.6g} after {res.steps} steps; the run "
            f"was still going (continue it with initial.from)")})

    def checkpoint_failed(exc):
        print(f"{PROG}: warning: checkpoint to {out} failed ({type(exc).__name__}: "
              f"{' '.join(str(exc).split())}); the run goes on", file=sys.stderr)

    control = RunControl(checkpoint, every=every, on_error=checkpoint_failed)
    try:
        with control:
            try:
                result = solve(problem, bar, control.monitor)
            finally:
                bar.close()
            if control.signal is not None:
                print(f"{PROG}: {signal_name(control.signal)}: writing the result so far "
                      f"to {out} (send it again to abort)", file=sys.stderr, flush=True)
            try:
                ds, note = write_result(problem, result, out, history=history)
            except Exception as exc:
                kept = (f"the last checkpoint (t = {control.checkpoint_t:.6g}) is in {out}"
                        if control.checkpoints else "nothing was written")
                print(f"{PROG}: error: cannot write the result to {out} "
                      f"({type(exc).__name__}: {' '.join(str(exc).split())}); {kept}",
                      file=sys.stderr)
                return 1
    except Aborted as exc:
        kept = (f"{out} holds the last checkpoint (t = {control.checkpoint_t:.6g})"
                if control.checkpoints else f"{out} was not written")
        print(f"{PROG}: {exc}: stopped at once; {kept}", file=sys.stderr)
        return exc.exit_status
    note = f"; {note}" if note else ""
    t_last = float(ds.t[-1])
    if control.signal is not None:       # (a signal after the last step: all is there)
        what = "the whole result" if result.success else "the result so far"
        print(f"{PROG}: interrupted by {signal_name(control.signal)}: {what} "
              f"(t <= {t_last:.6g}, status '{ds.attrs['status']}') written to {out}{note}; "
              f"continue with --set \"initial.from='{out}'\"", file=sys.stderr)
        return exit_status(control.signal)
    if args.plot:
        from .plotting import plot_dataset
        try:
            plot_dataset(ds, args.plot)
        except Exception as exc:
            print(f"{PROG}: error: plot to {args.plot} failed ({type(exc).__name__}: "
                  f"{' '.join(str(exc).split())}); the result is in {out}", file=sys.stderr)
            return 1
    if args.animate:
        from .plotting import animate_dataset
        try:
            animate_dataset(ds, args.animate)
        except Exception as exc:
            print(f"{PROG}: error: animation to {args.animate} failed "
                  f"({type(exc).__name__}: {' '.join(str(exc).split())}); the result is in "
                  f"{out}", file=sys.stderr)
            return 1
    a = ds.attrs
    if not result.success:
        print(f"{PROG}: integration failed: {result.message}; partial result "
              f"(t <= {t_last:.6g}) written to {out}{note}", file=sys.stderr)
        return 1
    if note:
        print(f"{PROG}: error: the run reached t_end but {note[2:]} ({out})", file=sys.stderr)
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


def cmd_schema(args) -> int:
    import json

    from .configdoc import json_schema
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
    from .output import open_dataset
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
    from .plotting import plot_dataset
    src, ds = _read_result(args.file, "plot")
    out = Path(args.output) if args.output else src.with_suffix(".png")
    plot_dataset(ds, out)
    print(f"wrote {out}")
    return 0


def cmd_animate(args) -> int:
    from .plotting import animate_dataset, check_animation_path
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
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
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
