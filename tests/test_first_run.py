"""The test command says, in its first line, that the kernels compile on first use, and the
README gives the same cost of a first run."""
import re
import subprocess
import sys
from pathlib import Path

from conftest import COMPILE_LINE

ROOT = Path(__file__).resolve().parents[1]


def test_the_test_command_starts_by_saying_that_kernels_compile():
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "--collect-only",
                          "-p", "no:cacheprovider", "tests/test_api.py"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300).stdout
    assert out.splitlines()[0] == COMPILE_LINE
    assert "compile on first use" in COMPILE_LINE


def test_the_readme_states_the_first_run_cost_the_test_command_gives():
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert "compile on first use" in text
    figures = re.findall(r"about (\d+) minutes", COMPILE_LINE)
    assert len(figures) == 2
    for minutes in figures:
        assert f"about {minutes} minutes" in text, minutes
    # and each for the same run: the first one, then a rerun
    first, rerun = figures
    assert f"about {first} minutes on two cores" in COMPILE_LINE
    assert f"about {first} minutes on two cores" in text
    assert f"a rerun about {rerun} minutes" in COMPILE_LINE
    assert f"a rerun takes about {rerun} minutes" in text
