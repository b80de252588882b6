"""The layers of the code are a contract: no import circle, each module importing only
from the layers below it (the import-linter contracts in pyproject.toml), no
function-local import of a package module outside the command line's sub-commands (which
load the solver only when they run, so that ``--help`` stays fast), and no private name
taken from another module."""
from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: the repository's folders of package code; the last two are installed as
#: ``bcre_mol.discretisation`` and ``bcre_mol.validation`` (bcre_mol/ links to each)
FOLDERS = ("bcre_mol", "discretisation", "validation")
#: first names of the package's modules (a bare ``discretisation`` would be a second copy)
PACKAGES = FOLDERS
#: modules whose functions may import package modules: the command line's sub-commands
LAZY_ALLOWED = {"bcre_mol/cli.py", "bcre_mol/studies/cli.py", "validation/cli.py"}


def _sources():
    """``(path, source)`` of every module, each once (not again through bcre_mol's links)."""
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if folder == "bcre_mol" and rel.split("/")[1] in FOLDERS[1:]:
                continue
            yield rel, path.read_text(encoding="utf-8")


def _module_name(rel: str) -> str:
    """The installed module name of a repository path (``discretisation/grid.py`` is
    ``bcre_mol.discretisation.grid``)."""
    parts = rel[:-3].split("/")
    if parts[0] != "bcre_mol":
        parts = ["bcre_mol", *parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def bare_imports(rel: str, source: str) -> list[str]:
    """``"path:line module"`` for every import of ``discretisation`` or ``validation`` by
    its folder's name instead of its installed one (``bcre_mol.discretisation``): from a
    checkout that would load a second copy of its modules, and an install has no such
    name."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level == 0:
            names = [node.module or ""]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        found += [f"{rel}:{node.lineno} {name}" for name in names
                  if name.split(".")[0] in FOLDERS[1:]]
    return found


def _absolute(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    base = base[:len(base) - node.level + (1 if is_package else 0)]
    return ".".join(base + ([node.module] if node.module else []))


def function_local_package_imports(rel: str, source: str) -> list[str]:
    """``"path:line module"`` for every import of a package module inside a function."""
    module, found = _module_name(rel), []
    tree = ast.parse(source)
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.ImportFrom):
                target = _absolute(module, node, rel.endswith("__init__.py"))
            elif isinstance(node, ast.Import):
                target = node.names[0].name
            else:
                continue
            if target.split(".")[0] in PACKAGES:
                found.append(f"{rel}:{node.lineno} {target}")
    return found


def private_names_taken(rel: str, source: str) -> list[str]:
    """``"path:line module._name"`` for every ``from <package module> import _name``."""
    module, found = _module_name(rel), []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            target = _absolute(module, node, rel.endswith("__init__.py"))
            if target.split(".")[0] not in PACKAGES:
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"{rel}:{node.lineno} {target}.{alias.name}")
    return found


def test_the_checks_find_what_they_look_for():
    """Self-test: a function-local import and a private name are reported."""
    source = "from .config import _secret\n\ndef f():\n    from .problem import build\n"
    assert function_local_package_imports("bcre_mol/x.py", source) == [
        "bcre_mol/x.py:4 bcre_mol.problem"]
    assert private_names_taken("bcre_mol/x.py", source) == ["bcre_mol/x.py:1 bcre_mol.config._secret"]
    assert function_local_package_imports("bcre_mol/x.py", "def f():\n    import numpy\n") == []


def test_the_bare_import_check_finds_one():
    """Self-test of :func:`bare_imports`."""
    source = "import discretisation.grid\nfrom validation import report\nimport bcre_mol.validation\n"
    assert bare_imports("tests/x.py", source) == ["tests/x.py:1 discretisation.grid",
                                                  "tests/x.py:2 validation"]


def test_discretisation_and_validation_are_imported_by_their_installed_names():
    """Package, tests, benchmarks and docs scripts alike."""
    paths = [p for p in sorted(ROOT.rglob("*.py"))
             if not any(part.startswith(".") or part in ("build", "site") for part in
                        p.relative_to(ROOT).parts)]
    found = [hit for p in paths
             for hit in bare_imports(p.relative_to(ROOT).as_posix(), p.read_text("utf-8"))]
    assert found == []


def test_no_function_local_import_of_a_package_module():
    found = [hit for rel, src in _sources() if rel not in LAZY_ALLOWED
             for hit in function_local_package_imports(rel, src)]
    assert found == []


def test_no_private_name_taken_from_another_module():
    found = [hit for rel, src in _sources() for hit in private_names_taken(rel, src)]
    assert found == []


def test_import_linter_contracts_are_kept():
    """``lint-imports`` with the contracts of pyproject.toml: the layers of bcre_mol,
    the discretisation without the model, the model without the validation."""
    proc = subprocess.run([sys.executable, "-c", "import sys; from importlinter.cli import "
                           "lint_imports; sys.exit(lint_imports(no_cache=True))"],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "BROKEN" not in proc.stdout and "KEPT" in proc.stdout
