"""Regenerate the config reference: ``python -m bcre_mol.configdoc -o docs/config.md``.

Without ``-o`` the markdown goes to standard output; ``--check FILE`` exits 1 when ``FILE``
differs from what the schema gives (a stale reference).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bcre_mol.config import reference_markdown


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bcre_mol.configdoc",
                                     description="write the config reference (markdown)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-o", "--output", help="file to write (default: standard output)")
    group.add_argument("--check", metavar="FILE", help="exit 1 if FILE is not up to date")
    args = parser.parse_args(argv)
    text = reference_markdown()
    if args.check:
        path = Path(args.check)
        current = path.read_text(encoding="utf-8") if path.is_file() else None
        if current != text:
            print(f"{path} is stale: run python -m bcre_mol.configdoc -o {path}",
                  file=sys.stderr)
            return 1
        return 0
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
