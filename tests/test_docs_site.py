"""The documentation site (``mkdocs.yml``, built from docs/): its API reference lists every
public module and every public name (function, class, a class's method) has a docstring (fast: no MkDocs needed, the sources
are read with ``ast``), and the site builds in strict mode, with no warning (slow: it
needs the ``docs`` extra, which the slow tier of .ci/run installs; without MkDocs that
test fails, it does not skip).

Which modules are public, and so must be listed in the API pages (docs/api/*.md, a
``::: module`` directive each): every module of the installed package ``bcre_mol``
(bcre_mol.discretisation and bcre_mol.validation included, which bcre_mol/ links in), but

* the modules named ``kernels``: the compiled cell loops of a variant, called by its
  system only (their system is listed);
* the modules named ``cli`` and ``__main__``: the command line, whose reference is
  ``bcre-mol --help`` and docs/guide.md;
* a module with a component that starts with ``_`` (private by name);
* a package whose ``__init__`` only names its modules (no ``__all__``, no function or
  class of its own): its modules are listed instead.
"""
from __future__ import annotations

import ast
import importlib
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import bcre_mol

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "bcre_mol"
API = ROOT / "docs" / "api"
NOT_PUBLIC = {"kernels", "cli", "__main__"}
DIRECTIVE = re.compile(r"^:::\s+([\w.]+)\s*$", re.M)


# --------------------------------------------------------------------------------------
# the modules: those of the package, those the API pages list
# --------------------------------------------------------------------------------------
def package_modules(package: Path = PACKAGE, name: str = "bcre_mol") -> dict[str, Path]:
    """``{dotted name: source file}`` of every module under ``package`` (links followed,
    as the installed package has them), ``__init__.py`` standing for its package."""
    modules = {}
    for folder, dirs, files in os.walk(package, followlinks=True):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__"
                         and (Path(folder) / d / "__init__.py").is_file())
        parts = [name, *Path(folder).relative_to(package).parts]
        for file in sorted(files):
            if file.endswith(".py"):
                stem = file[:-3]
                dotted = ".".join(parts if stem == "__init__" else [*parts, stem])
                modules[dotted] = Path(folder) / file
    return modules


def _defines_names(tree: ast.Module) -> bool:
    """A package's ``__init__`` that has an ``__all__`` or a public function or class."""
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
                return True
    return bool(public_definitions(tree))


def public_modules(modules: dict[str, Path] | None = None) -> set[str]:
    """The modules the API reference must list: the rule of this file's docstring."""
    modules = package_modules() if modules is None else modules
    public = set()
    for dotted, path in modules.items():
        parts = dotted.split(".")
        if parts[-1] in NOT_PUBLIC or any(p.startswith("_") for p in parts):
            continue
        if path.name == "__init__.py" and not _defines_names(
                ast.parse(path.read_text(encoding="utf-8"))):
            continue
        public.add(dotted)
    return public


def api_directives() -> list[str]:
    """Every ``::: name`` of docs/api/*.md, in order."""
    return [name for page in sorted(API.glob("*.md"))
            for name in DIRECTIVE.findall(page.read_text(encoding="utf-8"))]


def listed_modules(modules: dict[str, Path] | None = None) -> set[str]:
    """The directives that name a module (the others name an object of one)."""
    modules = package_modules() if modules is None else modules
    return {name for name in api_directives() if name in modules}


# --------------------------------------------------------------------------------------
# docstrings
# --------------------------------------------------------------------------------------
def public_definitions(tree: ast.Module) -> list[ast.FunctionDef | ast.AsyncFunctionDef |
                                                 ast.ClassDef]:
    """The public functions and classes a module defines at its top level (also under a
    top-level ``if`` or ``try``)."""
    found, bodies = [], [tree.body]
    while bodies:
        for node in bodies.pop():
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                if not node.name.startswith("_"):
                    found.append(node)
            elif isinstance(node, ast.If):
                bodies += [node.body, node.orelse]
            elif isinstance(node, ast.Try):
                bodies += [node.body, node.orelse, node.finalbody,
                           *[h.body for h in node.handlers]]
    return found


def _methods(cls: ast.ClassDef) -> list[ast.FunctionDef | ast.AsyncFunctionDef]:
    """The public methods (and properties) a class body defines."""
    return [node for node in cls.body
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and not node.name.startswith("_")]


def undocumented(path: Path, dotted: str) -> list[str]:
    """The module itself, its public functions and classes and the public methods of
    those classes that have no docstring."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    missing = [] if (ast.get_docstring(tree) or "").strip() else [f"{dotted} (the module)"]
    for node in public_definitions(tree):
        members = [(node.name, node)]
        if isinstance(node, ast.ClassDef):
            members += [(f"{node.name}.{m.name}", m) for m in _methods(node)]
        missing += [f"{dotted}.{name} ({path.name}:{member.lineno})"
                    for name, member in members
                    if not (ast.get_docstring(member) or "").strip()]
    return missing


def test_every_name_of_the_top_level_api_has_a_docstring():
    missing = []
    for name in bcre_mol.__all__:
        if name == "__version__":                       # a string, described in the page
            continue
        value = getattr(bcre_mol, name)
        if not (value.__doc__ or "").strip():           # its own, not a base class's
            missing.append(name)
    assert missing == []


def test_every_public_function_class_and_method_of_the_api_modules_has_a_docstring():
    modules = package_modules()
    missing = [m for name in sorted(listed_modules(modules))
               for m in undocumented(modules[name], name)]
    assert missing == [], "add a docstring (what it is, the paper's equation if any) to:\n" + \
        "\n".join(missing)


def test_the_docstring_check_finds_what_is_missing(tmp_path):
    module = tmp_path / "probe.py"
    module.write_text('"""A module."""\n\ndef documented():\n    """Yes."""\n\n\n'
                      'def forgotten():\n    return 1\n\n\nclass Bare:\n    pass\n\n\n'
                      'class Documented:\n    """Yes."""\n\n    def method(self):\n'
                      '        pass\n\n    def _helper(self):\n        pass\n\n\n'
                      'def _private():\n    pass\n\n\ntry:\n    def fallback():\n'
                      '        pass\nexcept ImportError:\n    pass\n')
    found = undocumented(module, "probe")
    assert [f.split(" ")[0] for f in found] == ["probe.forgotten", "probe.Bare",
                                                "probe.Documented.method", "probe.fallback"]
    module.write_text("def f():\n    '''Doc.'''\n")
    assert [f.split(" ")[0] for f in undocumented(module, "probe")] == ["probe"]


# --------------------------------------------------------------------------------------
# the API pages
# --------------------------------------------------------------------------------------
def test_every_listed_module_exists():
    modules = package_modules()
    names = api_directives()
    assert names, "docs/api/*.md: no ::: directive"
    unknown = [name for name in names if name not in modules and
               name.rpartition(".")[0] not in modules]
    assert unknown == [], f"docs/api: no such module (or object of one): {unknown}"
    for name in names:                      # an object's directive names a real object
        if name not in modules:
            owner, _, attribute = name.rpartition(".")
            assert hasattr(importlib.import_module(owner), attribute), name


def test_every_public_module_is_listed_once():
    listed = [name for name in api_directives() if name in package_modules()]
    assert len(listed) == len(set(listed)), "a module listed twice in docs/api"
    forgotten = sorted(public_modules() - set(listed))
    assert forgotten == [], (f"list these modules in docs/api/*.md (`::: name`), or make "
                             f"them private by the rule of {Path(__file__).name}: {forgotten}")
    private = sorted(set(listed) - public_modules())
    assert private == [], f"docs/api lists modules that are not public: {private}"


def test_the_rule_counts_the_modules_a_user_or_extender_touches():
    public = public_modules()
    for name in ("bcre_mol", "bcre_mol.models.base", "bcre_mol.integrators.base",
                 "bcre_mol.integrators.cvode", "bcre_mol.integrators.arkode",
                 "bcre_mol.laws.exchange", "bcre_mol.laws.velocity", "bcre_mol.laws.rolling",
                 "bcre_mol.laws.capture", "bcre_mol.laws.parameters", "bcre_mol.io.dataset",
                 "bcre_mol.studies", "bcre_mol.studies.sweeps",
                 "bcre_mol.studies.convergence", "bcre_mol.discretisation",
                 "bcre_mol.discretisation.grid", "bcre_mol.discretisation.ghost",
                 "bcre_mol.discretisation.stencils", "bcre_mol.discretisation.reconstruction",
                 "bcre_mol.discretisation.layout", "bcre_mol.discretisation.sparsity",
                 "bcre_mol.discretisation.lines", "bcre_mol.validation.splitting",
                 "bcre_mol.validation.manufactured", "bcre_mol.validation.convergence",
                 "bcre_mol.validation.crosscheck", "bcre_mol.validation.report"):
        assert name in public, name
    for name in ("bcre_mol.__main__", "bcre_mol.cli", "bcre_mol.models.line.kernels",
                 "bcre_mol.studies.cli", "bcre_mol.validation.cli", "bcre_mol.laws"):
        assert name not in public, name


def test_the_module_rule_sees_a_new_module(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text('"""Names only."""\n')
    (package / "sub" / "__init__.py").write_text("__all__ = ['f']\n")
    for name in ("new.py", "kernels.py", "cli.py", "__main__.py", "_private.py"):
        (package / "sub" / name).write_text("")
    modules = package_modules(package, "pkg")
    assert set(modules) == {"pkg", "pkg.sub", "pkg.sub.new", "pkg.sub.kernels",
                            "pkg.sub.cli", "pkg.sub.__main__", "pkg.sub._private"}
    assert public_modules(modules) == {"pkg.sub", "pkg.sub.new"}


def test_the_top_level_page_shows_every_name_of_the_api():
    page = (API / "bcre_mol.md").read_text(encoding="utf-8")
    directives = set(DIRECTIVE.findall(page))
    for name in bcre_mol.__all__:
        if name == "__version__":
            assert "`__version__`" in page
        else:
            assert f"bcre_mol.{name}" in directives, name


def test_the_nav_has_every_api_page():
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in API.glob("*.md"):
        assert f"api/{page.name}" in config, page.name


def _griffe_rst():
    spec = importlib.util.spec_from_file_location("griffe_rst", ROOT / "docs" / "griffe_rst.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_docstrings_rst_becomes_markdown():
    """docs/griffe_rst.py: roles to code spans, simple tables fenced, ``::`` to ``:``."""
    rst = _griffe_rst()
    text = ("See :func:`run` and :mod:`~bcre_mol.studies.engine`, state::\n\n    y\n\n"
            "::\n\n    z\n\n====  ====\nkey   meaning\n====  ====\n``a``  one\n"
            "====  ====\n\nafter")
    assert rst.markdown(text) == (
        "See `run` and `engine`, state:\n\n    y\n\n\n\n    z\n\n```text\n====  ====\n"
        "key   meaning\n====  ====\n``a``  one\n====  ====\n```\n\nafter")
    assert rst.tables("====  ====\nno closing border") == "====  ====\nno closing border"


def test_ci_installs_the_docs_extra_where_the_slow_tier_runs():
    """.ci/run: the venv of the slow tier gets ``.[test,docs]`` (the site build below fails
    without MkDocs), the python3 venv of the fast tier alone ``.[test]``, the README's."""
    script = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert 'python -m pip install --quiet ".[$extras]"' in script
    assert 'tier .venv-ci-new "$newer" test,docs' in script          # both tiers, >= 3.12
    assert 'tier .venv-ci "python3" test ' in script                 # the fast tier only
    assert 'tier .venv-ci "python3" test,docs' in script             # both, no 3.12 there
    for extra in ("test", "docs"):
        assert f"\n{extra} = [" in (ROOT / "pyproject.toml").read_text(encoding="utf-8")


# --------------------------------------------------------------------------------------
# slow: the site builds in strict mode
# --------------------------------------------------------------------------------------
def _mkdocs() -> list[str]:
    """The ``mkdocs`` command of this Python; a failure (not a skip) when it is missing:
    the slow tier runs with the ``docs`` extra installed."""
    if importlib.util.find_spec("mkdocs") is None:
        pytest.fail("mkdocs is not installed: pip install '.[docs]' (the slow tier needs "
                    "the docs extra)", pytrace=False)
    return [sys.executable, "-m", "mkdocs"]


def _build(config: Path, site: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", NO_MKDOCS_2_WARNING="1")
    res = subprocess.run([*_mkdocs(), "build", "--strict", "-f", str(config), "-d", str(site)],
                         cwd=cwd, env=env, capture_output=True, text=True, timeout=1800)
    # MkDocs's own warnings (a kernel's log lines, "[IPKernelApp] WARNING | ...", are not)
    warnings = [line for line in res.stderr.splitlines() if re.match(r"WARNING\s+-", line)]
    assert res.returncode == 0 and warnings == [], (
        f"mkdocs build --strict: exit status {res.returncode}, {len(warnings)} warnings:\n"
        + "\n".join(warnings) + "\n--- stderr:\n" + res.stderr[-20000:])
    return res


@pytest.mark.slow
def test_the_site_builds_in_strict_mode(tmp_path):
    site = tmp_path / "site"
    _build(ROOT / "mkdocs.yml", site, ROOT)
    for page in ("index.html", "model.html", "config.html", "design.html", "gallery.html",
                 "guide.html", "output.html", "performance.html", "api/index.html",
                 "benchmarks/work-precision.png", "gallery/table-pile.png"):
        assert (site / page).is_file(), page
    top = (site / "api" / "bcre_mol.html").read_text(encoding="utf-8")
    for name in bcre_mol.__all__:
        if name != "__version__":
            assert f'id="bcre_mol.{name}"' in top, name
    # the linked-in packages are read through bcre_mol
    assert 'id="bcre_mol.discretisation.grid.UniformGrid"' in (
        site / "api" / "discretisation.html").read_text(encoding="utf-8")
    assert 'id="bcre_mol.validation.splitting.simulate"' in (
        site / "api" / "validation.html").read_text(encoding="utf-8")
    # the gallery's generator and the build's own helpers are no pages and no files
    for name in ("make_gallery", "griffe_rst", "hooks"):
        assert not list(site.rglob(f"{name}*")), name
    # the tutorials (jupytext notebooks) are pages of the nav, their cells run at build
    # time: each page holds the pictures its cells drew (the text has none of its own)
    for name in ("line", "round-table", "silo"):
        page = (site / "tutorials" / f"{name}.html").read_text(encoding="utf-8")
        assert page.count("data:image/png") >= 2, name
