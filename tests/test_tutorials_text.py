"""The tutorials (docs/tutorials/*.py) as text, without running them: each is a jupytext
percent-format script that parses as Python, opens with a title and an introduction, and
uses the public API only (``bcre_mol``'s exports, :mod:`bcre_mol.studies` and
:mod:`bcre_mol.plotting`), never a private name or an inner layer of the package, so that
a tutorial cannot drift to internals unnoticed.  The slow tier runs them
(tests/test_notebooks.py).
"""
from __future__ import annotations

import ast
import importlib
import pathlib

import pytest

TUTORIALS = sorted((pathlib.Path(__file__).resolve().parent.parent
                    / "docs" / "tutorials").glob("*.py"))
HEADER = "# ---\n# jupyter:\n#   jupytext:\n#     formats: py:percent\n"
#: the packages a tutorial may import from, with their submodules
PUBLIC_PACKAGES = ("bcre_mol.studies", "bcre_mol.plotting")


def test_there_are_tutorials():
    assert {p.stem for p in TUTORIALS} >= {"line", "round-table", "silo"}


def _public_module(name: str) -> bool:
    return name == "bcre_mol" or any(name == p or name.startswith(p + ".")
                                     for p in PUBLIC_PACKAGES)


def _is_module(name: str) -> bool:
    try:
        importlib.import_module(name)
    except ModuleNotFoundError:
        return False
    return True


def _exports(module: str) -> set[str]:
    mod = importlib.import_module(module)
    return set(getattr(mod, "__all__", ()))


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_percent_format_with_an_introduction(path):
    text = path.read_text()
    assert text.startswith(HEADER), f"{path.name}: no jupytext percent-format header"
    assert "\n# ---\n" in text[len(HEADER):], f"{path.name}: the header is not closed"
    cells = text.split("\n# %%")
    assert len(cells) > 3
    first = cells[1]
    assert first.startswith(" [markdown]\n# # "), f"{path.name}: no title cell first"
    assert len(first.splitlines()) > 5, f"{path.name}: no introduction under the title"
    # the text points at nothing outside the repository
    assert "../" not in text


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_public_api_only(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    modules: dict[str, str] = {}          # a local name -> the bcre_mol module it is
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] != "bcre_mol":
                    continue
                assert _public_module(alias.name), f"{path.name}: import {alias.name}"
                if alias.asname:
                    modules[alias.asname] = alias.name
                else:
                    modules["bcre_mol"] = "bcre_mol"
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path.name}: a relative import"
            if node.module.split(".")[0] != "bcre_mol":
                continue
            assert _public_module(node.module), f"{path.name}: from {node.module} import"
            exports = _exports(node.module)
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                assert not alias.name.startswith("_"), f"{path.name}: imports {full}"
                if _public_module(full) and _is_module(full):
                    modules[alias.asname or alias.name] = full      # a public module
                else:
                    assert alias.name in exports, f"{path.name}: {full} is not exported"
        elif isinstance(node, ast.Attribute):
            assert not node.attr.startswith("_"), (
                f"{path.name}, line {node.lineno}: a private name .{node.attr}")
    # bcre_mol.X and studies.X name exports of those modules (or their public modules)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in modules):
            module = modules[node.value.id]
            full = f"{module}.{node.attr}"
            assert node.attr in _exports(module) or _public_module(full), (
                f"{path.name}, line {node.lineno}: {full} is not public")
    assert modules, f"{path.name} does not use bcre_mol"


def test_the_check_catches_internals(tmp_path):
    """The check above refuses an inner layer, a private name, a name not exported."""
    for source in ("from bcre_mol.models.line import LineModel\n",
                   "import bcre_mol.pipeline.runner\n",
                   "import bcre_mol\nbcre_mol._EXPORTS\n",
                   "import bcre_mol\nbcre_mol.importlib\n",
                   "from bcre_mol.studies.engine import _progress_bar\n"):
        bad = tmp_path / "bad.py"
        bad.write_text(HEADER + "# ---\n")
        bad.write_text(bad.read_text() + source)
        with pytest.raises(AssertionError):
            test_public_api_only(bad)
