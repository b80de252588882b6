"""The measured figures of the documentation are those of the benchmarks' JSON files:
``benchmarks/doc_numbers.py --check`` passes on the repository, and fails, naming the
passage, as soon as a JSON value changes and the markdown does not follow."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "doc_numbers.py"


def numbers(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True,
                          text=True, timeout=300)


@pytest.fixture
def copy(tmp_path) -> Path:
    """The repository's markdown files and benchmark JSON files, in a folder of their own."""
    for pattern in ("README.md", "docs/*.md", "benchmarks/*.md", "benchmarks/*.json"):
        for path in ROOT.glob(pattern):
            target = tmp_path / path.relative_to(ROOT)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(path, target)
    return tmp_path


def test_the_repository_is_up_to_date():
    res = numbers("--check")
    assert res.returncode == 0, res.stdout + res.stderr


def test_a_changed_json_value_makes_its_passage_stale(copy):
    """The 10^5-cell wall time of results.json is quoted by the case tables of
    docs/performance.md (once the README's) and of the benchmarks and by docs/model.md (the goal tables quote the goal's own
    value): changed in the JSON only, exactly those passages are stale; rendering makes
    them fresh."""
    path = copy / "benchmarks" / "results.json"
    res = json.loads(path.read_text())
    case = next(c for c in res["cases"] if c["name"] == "avalanche 1e5")
    case["result"]["wall_s"] = 123.456
    path.write_text(json.dumps(res))
    check = numbers("--check", "--root", str(copy))
    assert check.returncode == 1, check.stdout + check.stderr
    stale = sorted(re.findall(r"^stale: (.*)$", check.stdout, flags=re.M))
    assert stale == ["benchmarks/README.md: bench-cases", "docs/model.md: model-smooth-steps",
                     "docs/performance.md: readme-cases"]
    assert numbers("--root", str(copy)).returncode == 0
    assert "| 10^5 | 239 | 393 | 123 |" in (copy / "docs" / "performance.md").read_text()
    assert numbers("--check", "--root", str(copy)).returncode == 0


def test_an_edited_figure_is_stale(copy):
    """The other way round: a figure edited by hand in the markdown is stale too."""
    readme = copy / "docs" / "performance.md"
    text = readme.read_text()
    begin = text.index("<!-- numbers:begin same-10k-ratio -->")
    end = text.index("<!-- numbers:end same-10k-ratio -->")
    readme.write_text(text[:begin] + "<!-- numbers:begin same-10k-ratio -->99x" + text[end:])
    check = numbers("--check", "--root", str(copy))
    assert check.returncode == 1
    assert "stale: docs/performance.md: same-10k-ratio" in check.stdout


@pytest.mark.parametrize("marker, message", [
    ("<!-- numbers:begin no-such-template -->1 s<!-- numbers:end no-such-template -->",
     "unknown numbers template 'no-such-template'"),
    ("<!-- numbers:begin stiff-ratio -->1.3x and no end", "is never ended"),
    ("<!-- numbers:end stiff-ratio -->", "without its begin"),
])
def test_a_bad_marker_is_an_error(copy, marker, message):
    path = copy / "docs" / "design.md"
    path.write_text(path.read_text() + "\n" + marker + "\n")
    for args in (("--check",), ()):
        res = numbers(*args, "--root", str(copy))
        assert res.returncode == 2, res.stdout + res.stderr
        assert message in res.stderr and "docs/design.md:" in res.stderr


def test_a_lost_marker_is_an_error(copy):
    """A template no passage uses any more (its markers deleted with a section) fails."""
    readme = copy / "docs" / "performance.md"
    readme.write_text(readme.read_text().replace("numbers:begin stiff-ratio", "x")
                      .replace("numbers:end stiff-ratio", "x"))
    res = numbers("--check", "--root", str(copy))
    assert res.returncode == 2 and "stiff-ratio" in res.stderr


def test_generated_files_are_not_read(copy):
    """docs/config.md and docs/gallery.md are generated: a marker there is not looked at."""
    path = copy / "docs" / "config.md"
    path.write_text(path.read_text() + "\n<!-- numbers:begin no-such-template -->\n")
    assert numbers("--check", "--root", str(copy)).returncode == 0


def test_no_benchmark_shadows_the_standard_library():
    """A script's folder comes first on ``sys.path``: a ``benchmarks/numbers.py`` would
    be imported by numpy as the standard library's ``numbers`` (and fail)."""
    clashes = [p.name for p in (ROOT / "benchmarks").glob("*.py")
               if p.stem in sys.stdlib_module_names]
    assert clashes == []

