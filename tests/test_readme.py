"""Every code block of README.md runs as written: in order, in an empty folder, with the
installed ``bcre-mol`` on ``PATH``.

The blocks are the fenced code blocks of README.md, numbered from 1 in the order they
appear (indented ones, inside a list item, included). Their language tag says what is done
with them:

* ``bash``, ``sh``: a bash script, run by ``bash -euo pipefail``: every command must
  succeed. Lines that show output start with ``#``, comments to bash.
* ``console``: the lines after a ``$ `` prompt are the commands (run as above), the other
  lines are output.
* ``python``: a script of its own, written into the folder and run by the installed
  Python as ``python readme-block-N.py``. A script per block, not one interpreter for all:
  a reader pastes a snippet into a fresh interpreter or a script, the snippets hand their
  results on as files (``avalanche.nc``, ``out.nc``, ``gamma.nc``), not as variables, and
  the studies snippet spawns Dask worker processes that import the script it runs in
  (its ``if __name__ == "__main__":``), which needs a real script file.
* ``text``, ``toml``: shown, not run (a picture, a table of output, a config).
* no tag: an error (say what a block is).

The one exception is explicit: a block that runs ``pip install`` is not run (the first
block installs the package and runs this test suite, which would reinstall the package
under test and recurse). Exactly one such block exists, the first.

Running the blocks is the slow tier (the studies start Dask clusters, ``validate --quick``
takes half a minute); the checks of the blocks' tags and of the exception rule are fast.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

SHELL = {"bash", "sh"}
CONSOLE = {"console"}
PYTHON = {"python"}
SHOWN = {"text", "toml"}
FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[^`\s]*)\s*$")
# the rule for the one block not run: it installs (and would run this suite again)
INSTALLS = re.compile(r"\bpip install\b")
# a guard against a hung block, not a measurement: far beyond any block's run
TIMEOUT_S = 3600


@dataclass(frozen=True)
class Block:
    number: int          # 1, 2, ... in the order of README.md
    line: int            # line of the opening fence
    lang: str            # the language tag, "" when there is none
    text: str            # the content, the fence's indentation removed

    @property
    def runs(self) -> bool:
        return self.lang in SHELL | CONSOLE | PYTHON and not self.installs

    @property
    def installs(self) -> bool:
        return bool(INSTALLS.search(self.text))


def code_blocks(markdown: str) -> list[Block]:
    """The fenced code blocks of ``markdown``, numbered in order."""
    blocks, lines = [], markdown.splitlines()
    i = 0
    while i < len(lines):
        opening = FENCE.match(lines[i])
        if not opening:
            i += 1
            continue
        indent = len(opening["indent"])
        body, j = [], i + 1
        while j < len(lines) and lines[j].strip() != "```":
            body.append(lines[j][indent:] if lines[j][:indent].strip() == "" else lines[j])
            j += 1
        assert j < len(lines), f"README.md:{i + 1}: a code block that is never closed"
        blocks.append(Block(len(blocks) + 1, i + 1, opening["lang"].lower(),
                            "\n".join(body) + "\n"))
        i = j + 1
    return blocks


def console_commands(text: str) -> str:
    """The commands of a ``console`` block: the lines after a ``$ `` prompt."""
    return "".join(line[2:] + "\n" for line in text.splitlines() if line.startswith("$ "))


BLOCKS = code_blocks(README.read_text(encoding="utf-8"))


# --------------------------------------------------------------------------------------
# fast: the blocks say what they are, and the exception is the install block alone
# --------------------------------------------------------------------------------------
def test_every_block_has_a_known_language_tag():
    unknown = [f"block {b.number} (README.md:{b.line}): tag {b.lang or 'none'!r}"
               for b in BLOCKS if b.lang not in SHELL | CONSOLE | PYTHON | SHOWN]
    assert unknown == [], "tag each README code block: bash, python, or text if not run"


def test_only_the_first_block_is_left_out_and_it_installs():
    assert [b.number for b in BLOCKS if b.installs] == [1]
    first = BLOCKS[0].text
    assert "pip install . && bcre-mol run" in first
    assert "pip install '.[test]' && python -m pytest -q" in first
    # everything else that looks like code runs: the shell and Python blocks
    ran = [b for b in BLOCKS if b.runs]
    assert {b.lang for b in ran} >= {"bash", "python"} and len(ran) >= 8


def test_extraction_of_blocks():
    markdown = ("# title\n```bash\necho 1\n```\ntext\n- item:\n\n  ```python\n"
                "  import os\n  if True:\n      pass\n  ```\n```\npicture\n```\n"
                "```console\n$ echo 2\n2\n```\n")
    blocks = code_blocks(markdown)
    assert [(b.number, b.line, b.lang) for b in blocks] == [
        (1, 2, "bash"), (2, 8, "python"), (3, 13, ""), (4, 16, "console")]
    assert blocks[1].text == "import os\nif True:\n    pass\n"
    assert console_commands(blocks[3].text) == "echo 2\n"
    assert [b.runs for b in blocks] == [True, True, False, True]
    assert Block(1, 1, "bash", "pip install . && x\n").runs is False


# --------------------------------------------------------------------------------------
# slow: run them
# --------------------------------------------------------------------------------------
def _environment() -> dict[str, str]:
    env = dict(os.environ)
    bindir = str(Path(sys.executable).parent)        # the installed bcre-mol and python
    env["PATH"] = bindir + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONPATH", None)                      # the installed package, not a checkout
    return env


def _run(block: Block, folder: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    if block.lang in PYTHON:
        script = folder / f"readme-block-{block.number}.py"
        script.write_text(block.text, encoding="utf-8")
        cmd = [sys.executable, script.name]
    else:
        script = folder / f"readme-block-{block.number}.sh"
        text = console_commands(block.text) if block.lang in CONSOLE else block.text
        script.write_text(text, encoding="utf-8")
        cmd = ["bash", "-euo", "pipefail", script.name]
    try:
        return subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True,
                              timeout=TIMEOUT_S)
    finally:
        script.unlink()


@pytest.mark.slow
def test_readme_blocks_run_in_order_in_an_empty_folder(tmp_path):
    env = _environment()
    ran = []
    for block in BLOCKS:
        if not block.runs:
            continue
        res = _run(block, tmp_path, env)
        if res.returncode != 0:
            pytest.fail(f"README block {block.number} ({block.lang}, README.md:{block.line})"
                        f" failed with exit status {res.returncode}; its stderr:\n"
                        f"{res.stderr[-20000:]}\n--- the block:\n{block.text}",
                        pytrace=False)
        ran.append(block.number)
    assert len(ran) == sum(b.runs for b in BLOCKS)
    # what the README says the snippets write is there
    written = ["avalanche.nc", "my.toml", "out.nc", "out.png", "out.gif", "fig4-front.nc",
               "validation/report/report.md", "out/crosscheck.nc", "gamma.nc", "conv/convergence.nc",
               "conv/convergence.csv", "conv/convergence.png", "smooth-crosscheck",
               "kappa.nc"]
    missing = [name for name in written if not (tmp_path / name).exists()]
    assert missing == [], f"not written by the README's blocks: {missing}"
