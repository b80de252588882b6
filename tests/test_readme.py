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

A ``text`` block right after a block that runs, with the line :data:`OUTPUT_MARKER` between
the two, is that block's sample output, and the slow run compares it with what the block
prints (its stdout): line by line, ``...`` standing for any number of lines left out; in
each line the words (labels, headers, ``-``, ``ok``) exactly and the numbers to a relative
:data:`SAMPLE_RTOL`, or one unit of their last printed digit, whichever is larger (a
table printed to 4 digits flips its last digit on a difference far below the solver's
tolerance, e.g. another machine's rounding).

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
#: the line between a block and the ``text`` block of its sample output
OUTPUT_MARKER = "<!-- the output of the block above (tests/test_readme.py compares it) -->"
#: how close a number of a sample output is to the printed one (relative): the runs are
#: deterministic, so only the last printed digit may differ (allowed apart)
SAMPLE_RTOL = 1e-6
#: a line of a sample output that stands for any number of lines of the real one
ELLIPSIS = "..."


@dataclass(frozen=True)
class Block:
    number: int          # 1, 2, ... in the order of README.md
    line: int            # line of the opening fence
    lang: str            # the language tag, "" when there is none
    text: str            # the content, the fence's indentation removed
    sample: bool = False  # the sample output of the block before it (OUTPUT_MARKER)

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
        sample = i > 0 and lines[i - 1].strip() == OUTPUT_MARKER
        blocks.append(Block(len(blocks) + 1, i + 1, opening["lang"].lower(),
                            "\n".join(body) + "\n", sample))
        i = j + 1
    return blocks


def console_commands(text: str) -> str:
    """The commands of a ``console`` block: the lines after a ``$ `` prompt."""
    return "".join(line[2:] + "\n" for line in text.splitlines() if line.startswith("$ "))


def _number(word: str) -> float | None:
    try:
        return float(word)
    except ValueError:
        return None


def _last_digit(word: str) -> float:
    """One unit of the last digit of a printed number: 1e-3 for ``1.234``, 1e-5 for
    ``1.234e-02``, 1 for ``1600``."""
    mantissa, _, exponent = word.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def line_differences(sample: str, printed: str) -> str:
    """``""`` when the line ``printed`` is the line ``sample`` (module doc), else why not."""
    a, b = sample.split(), printed.split()
    if len(a) != len(b):
        return f"{len(a)} words against {len(b)}"
    for x, y in zip(a, b):
        u, v = _number(x), _number(y)
        if u is None or v is None:
            if x != y:
                return f"{x!r} against {y!r}"
        elif abs(u - v) > max(SAMPLE_RTOL * abs(v), _last_digit(x) * (1 + 1e-9)):
            return f"{x} against {y}"
    return ""


def sample_differences(sample: str, printed: str) -> list[str]:
    """Why ``printed`` (a command's stdout) is not what the ``sample`` output shows: ``[]``
    when every line of the sample is the next line printed, :data:`ELLIPSIS` lines
    skipping any number of printed lines (the first printed line that matches is taken)."""
    want = sample.rstrip("\n").splitlines()
    got = printed.rstrip("\n").splitlines()
    j, skipping = 0, False
    for i, line in enumerate(want):
        if line.strip() == ELLIPSIS:
            skipping = True
            continue
        if skipping:
            while j < len(got) and line_differences(line, got[j]):
                j += 1
            if j == len(got):
                return [f"sample line {i + 1} is not printed after the lines above it: "
                        f"{line!r}"]
        elif j >= len(got):
            return [f"sample line {i + 1} is beyond the {len(got)} printed lines: {line!r}"]
        elif why := line_differences(line, got[j]):
            return [f"sample line {i + 1}: {why}\n  sample:  {line}\n  printed: {got[j]}"]
        j, skipping = j + 1, False
    if not skipping and j < len(got):
        return [f"{len(got) - j} printed lines after the sample's last (end it with "
                f"{ELLIPSIS!r} to leave them out): {got[j]!r}"]
    return []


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


def test_sample_outputs_follow_a_block_that_runs():
    samples = [b for b in BLOCKS if b.sample]
    assert samples, f"README.md: no sample output marked with {OUTPUT_MARKER}"
    lines = README.read_text(encoding="utf-8").splitlines()
    for b in samples:
        before = BLOCKS[b.number - 2]
        assert b.lang == "text" and before.runs, (b.number, b.line)
        assert lines[b.line - 3].strip() == "```", f"README.md:{b.line}: not right after a block"


def test_comparison_of_a_sample_with_the_output():
    printed = ("errors\n   cells  L1 error   p L1  status\n     100  6.610e-02      -  ok\n"
               "     200  2.452e-02   1.43  ok\n     400  7.868e-03   1.64  ok\ndone\n")
    assert sample_differences(printed, printed) == []
    assert sample_differences("errors\n...\n400 7.868e-03 1.64 ok\n...\n", printed) == []
    # the last printed digit may differ by one, not by two, nor a label
    assert sample_differences(printed.replace("6.610e-02", "6.611e-02"), printed) == []
    assert sample_differences(printed.replace("1.43", "1.44"), printed) == []
    assert sample_differences(printed.replace("6.610e-02", "6.612e-02"), printed)
    assert sample_differences(printed.replace("1.43", "1.45"), printed)
    assert sample_differences(printed.replace("L1 error", "L2 error"), printed)
    assert sample_differences(printed.replace("  ok\n     200", "  failed\n     200"), printed)
    # the shape: a row left out without an ellipsis, a row too many, output left over
    assert sample_differences(printed.replace("     200  2.452e-02   1.43  ok\n", ""), printed)
    assert sample_differences(printed + "     800  1.0e-03   2.0  ok\n", printed)
    assert sample_differences("errors\n", printed)
    assert sample_differences("errors\n...\n", printed) == []


def test_extraction_of_a_sample_output():
    markdown = f"```bash\necho 1\n```\n{OUTPUT_MARKER}\n```text\n1\n```\n```text\nx\n```\n"
    assert [b.sample for b in code_blocks(markdown)] == [False, True, False]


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
    ran, compared = [], []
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
        after = BLOCKS[block.number] if block.number < len(BLOCKS) else None
        if after is not None and after.sample:
            wrong = sample_differences(after.text, res.stdout)
            if wrong:
                pytest.fail(f"README block {after.number} (README.md:{after.line}) is not "
                            f"what block {block.number} prints: {wrong[0]}\n--- printed:\n"
                            f"{res.stdout}", pytrace=False)
            compared.append(after.number)
    assert len(ran) == sum(b.runs for b in BLOCKS)
    assert compared == [b.number for b in BLOCKS if b.sample]
    # what the README says the snippets write is there
    written = ["avalanche.nc", "my.toml", "out.nc", "out.png", "out.gif", "fig4-front.nc",
               "validation/report/report.md", "out/crosscheck.nc", "gamma.nc", "conv/convergence.nc",
               "conv/convergence.csv", "conv/convergence.png", "smooth-crosscheck",
               "kappa.nc"]
    missing = [name for name in written if not (tmp_path / name).exists()]
    assert missing == [], f"not written by the README's blocks: {missing}"
