"""The repository documents itself: the config reference is generated from the schema and up
to date, every relative link of the markdown files resolves, and no text refers to files
outside the repository or to how the work was organised."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from bcre_mol.config.schema import FIELDS, Field, toml_value
from bcre_mol.config.docs import reference_markdown

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "docs" / "config.md"
REGENERATE = "python -m bcre_mol.config.docs -o docs/config.md"


# --------------------------------------------------------------------------------------
# the generated config reference
# --------------------------------------------------------------------------------------
def test_config_reference_is_up_to_date():
    assert REFERENCE.read_text(encoding="utf-8") == reference_markdown(), (
        f"docs/config.md is stale: regenerate it with `{REGENERATE}`")


def _rows(text: str) -> dict[str, list[str]]:
    """``{dotted key: [type, default, allowed, meaning]}`` of the reference's tables."""
    rows = {}
    for line in text.splitlines():
        match = re.match(r"\| `([\w.]+)` \| (.*) \|$", line)
        if match:
            rows[match.group(1)] = [cell.strip() for cell in
                                    re.split(r"(?<!\\)\|", match.group(2))]
    return rows


def test_every_key_is_documented_once_with_a_meaning():
    rows = _rows(reference_markdown())
    expected = {f"{section}.{key}" for section, fields in FIELDS.items()
                for key in fields} | {"title"}
    assert set(rows) == expected
    for key, cells in rows.items():
        assert len(cells) == 4, (key, cells)
        assert all(cells), f"{key}: an empty cell in {cells}"
    for section, fields in FIELDS.items():
        for key, field in fields.items():
            assert field.doc.strip(), f"{section}.{key}: add doc= (one line) to its field"


def test_reference_shows_defaults_and_limits_of_the_schema():
    rows = _rows(reference_markdown())
    assert rows["grid.cells"] == ["integer or list", "`400`",
                                  "integer >= 3, or [nx, ny] with each >= 3 (a surface)",
                                  "number of finite-volume cells; a list [nx, ny] makes the "
                                  "run a surface (x, y)"]
    assert rows["grid.table"][2] == "boolean or numeric expression of x and y"
    assert rows["parameters.xi"][1:3] == ["`0.1`", "> 0"]
    assert rows["parameters.alpha"][2] == "<= 0"
    assert rows["parameters.repose_angle_deg"][1:3] == ["none (optional)", "[0, 90)"]
    assert rows["solver.rtol"][2] == "(0, 1)"
    assert rows["model.exchange"][2] == ("`bcre`, `boutreux`, `alamino-prado`, "
                                         "`thermodynamic`, `capture`")
    assert rows["initial.S"][1] == '`"0.55 * (10 - x)"`'
    for section, fields in FIELDS.items():
        for key, field in fields.items():
            if field.default is not None:
                assert rows[f"{section}.{key}"][1] == f"`{toml_value(field.default)}`"


def test_renderer_takes_new_kinds_of_fields():
    """Fields still to come render without a change to the renderer: an optional integer
    with a range and no default, a choice, a field whose kind it does not know."""
    schema = {name: dict(fields) for name, fields in FIELDS.items()}
    schema["solver"]["max_order"] = Field("int", None, lower=1, upper=5,
                                          doc="BDF order cap; automatic when absent")
    schema["solver"]["method"] = Field("choice", "bdf", choices=("bdf", "adams"),
                                       doc="CVODE's method")
    schema["numerics"]["flag"] = Field("bool", False, doc="a switch | with a bar")
    rows = _rows(reference_markdown(schema))
    assert rows["solver.max_order"] == ["integer", "none (optional)", "[1, 5]",
                                        "BDF order cap; automatic when absent"]
    assert rows["solver.method"] == ["string", '`"bdf"`', "`bdf`, `adams`", "CVODE's method"]
    assert rows["numerics.flag"] == ["bool", "`false`", "any finite bool",
                                     "a switch \\| with a bar"]


def test_configdoc_command_writes_and_checks(tmp_path, capsys):
    from bcre_mol.config import docs as configdoc

    out = tmp_path / "config.md"
    # the command as documented (a subprocess), then its --check in this process
    assert subprocess.run([sys.executable, "-m", "bcre_mol.config.docs", "-o", str(out)],
                          timeout=60).returncode == 0
    assert out.read_text(encoding="utf-8") == reference_markdown()
    assert configdoc.main(["--check", str(out)]) == 0
    out.write_text(out.read_text(encoding="utf-8").replace("`400`", "`401`"))
    assert configdoc.main(["--check", str(out)]) == 1
    assert "stale" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# the repository's own files
# --------------------------------------------------------------------------------------
def _tracked_files() -> list[Path]:
    """The files of the repository: git's list when there is one, else every file under
    the root outside the usual generated folders."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                             timeout=60, check=True).stdout
        names = [name for name in out.decode().split("\0") if name]
        return [ROOT / name for name in names if (ROOT / name).is_file()]
    except (OSError, subprocess.SubprocessError):
        skip = {".git", "build", "dist", ".venv", ".venv-ci", ".hypothesis", "__pycache__",
                ".pytest_cache"}
        return [p for p in ROOT.rglob("*") if p.is_file()
                and not skip & set(p.relative_to(ROOT).parts)
                and not p.name.endswith(".egg-info")]


def _text_files() -> list[Path]:
    files = []
    for path in _tracked_files():
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue                          # binary (PNG, netCDF)
        try:
            data.decode("utf-8")
        except UnicodeDecodeError:
            continue
        files.append(path)
    return files


def _slug(heading: str) -> str:
    """The anchor a markdown renderer (GitHub's) gives a heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(markdown: str) -> set[str]:
    anchors, seen = set(), {}
    in_code = False
    for line in markdown.splitlines():
        if line.startswith("```"):
            in_code = not in_code
        match = re.match(r"(#{1,6})\s+(.*?)\s*#*\s*$", line)
        if match and not in_code:
            slug = _slug(match.group(2))
            count = seen.get(slug, 0)
            seen[slug] = count + 1
            anchors.add(slug if count == 0 else f"{slug}-{count}")
    return anchors


LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)|!\[[^\]]*\]\(([^)\s]+)\)")


def _relative_links(path: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)                   # code spans are not links
    links = [a or b for a, b in LINK.findall(text)]
    return [link for link in links if not re.match(r"[a-z][a-z0-9+.-]*:", link)]


MARKDOWN = sorted(p for p in _tracked_files() if p.suffix == ".md")


def test_there_are_markdown_files_with_links():
    names = {p.relative_to(ROOT).as_posix() for p in MARKDOWN}
    assert {"README.md", "docs/model.md", "docs/config.md"} <= names
    assert _relative_links(ROOT / "README.md")


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(path):
    broken = []
    for link in _relative_links(path):
        target, _, anchor = link.partition("#")
        file = (path.parent / target).resolve() if target else path
        if not file.exists() or ROOT not in (file, *file.parents):
            broken.append(f"{link} (no such file in the repository)")
        elif anchor and file.suffix == ".md" and anchor not in _anchors(
                file.read_text(encoding="utf-8")):
            broken.append(f"{link} (no heading '#{anchor}' in {file.name})")
    assert broken == []


def test_link_checker_finds_a_broken_link(tmp_path):
    page = tmp_path / "page.md"
    (tmp_path / "other.md").write_text("# A heading (with `code`)\n")
    page.write_text("[ok](other.md#a-heading-with-code) [bad](missing.md) "
                    "[web](https://example.org) `[not](a-link.md)`\n")
    assert _relative_links(page) == ["other.md#a-heading-with-code", "missing.md"]
    assert "a-heading-with-code" in _anchors((tmp_path / "other.md").read_text())


# Texts that point outside the repository or speak of how the work was organised.
FORBIDDEN = {
    "a path outside the repository": r"\.\./shared|\bshared/(?:spec|paper)\b|/work/|/tmp/",
    "a specification file": r"\b(?:MODEL|INTERFACE|QUALITY)\.md\b",
    "an issue number": r"(?i)\bissues?\s*#?\s*\d+",
    # (pytest's "session" scope of a fixture is not a work session)
    "the organisation of the work": (r"(?i)\bthe\s+lead\b|\blead's\b|"
                                     r"(?<!scope=\")\bsessions?\b(?![- ]scope)|"
                                     r"\bbriefs?\b|\bworktrees?\b|\bscratch\s+scripts?\b"),
}
# this file, which names what it looks for
EXCEPTIONS = {"tests/test_docs.py"}


def _findings(path: Path) -> list[str]:
    found = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        for what, pattern in FORBIDDEN.items():
            match = re.search(pattern, line)
            if match:
                found.append(f"{path}:{number}: {what}: {match.group(0)!r}")
    return found


def test_no_text_refers_outside_the_repository_or_to_its_making():
    files = [p for p in _text_files() if p.relative_to(ROOT).as_posix() not in EXCEPTIONS]
    assert len(files) > 50
    assert [f for path in files for f in _findings(path)] == []


@pytest.mark.parametrize("line", [
    "details in ../shared/spec/MODEL.md", "see INTERFACE.md", "scripts in /tmp/bx",
    "the goals of issue 5", "as in issue #12", "with the lead's OK", "of this session",
])
def test_reference_check_can_fail(tmp_path, line):
    path = tmp_path / "probe.txt"
    path.write_text(f"text\n{line}\n")
    assert _findings(path), line
