"""What the plain install (`pip install .`) brings is enough for every command, including the
`validate` plugin: every third-party module imported at module level by the three packages is a
core dependency in pyproject.toml."""
from __future__ import annotations

import ast
import importlib.metadata
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

from bcre_mol.discretisation.jit import KERNEL_SOURCES

ROOT = Path(__file__).resolve().parents[1]
#: the repository's folders of package code (installed as bcre_mol, bcre_mol.discretisation
#: and bcre_mol.validation)
PACKAGES = ("bcre_mol", "discretisation", "validation")


def _requirement_name(requirement: str) -> str:
    name = re.match(r"[A-Za-z0-9._-]+", requirement).group(0)
    return re.sub(r"[-_.]+", "-", name).lower()


def _core_dependencies() -> set[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return {_requirement_name(item) for item in project["dependencies"]}


def _module_level_imports(path: Path) -> set[str]:
    """Top-level names imported by the module's own statements (not inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_module_level_imports_are_core_dependencies():
    core = _core_dependencies()
    providers = importlib.metadata.packages_distributions()
    missing = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for name in _module_level_imports(path):
                if name in sys.stdlib_module_names or name == "bcre_mol" or name == "__future__":
                    continue
                dists = {_requirement_name(d) for d in providers.get(name, [name])}
                if not dists & core:
                    missing.setdefault(name, []).append(str(path.relative_to(ROOT)))
    assert missing == {}, f"imported but not in [project] dependencies: {missing}"


def test_sympy_is_a_core_dependency():
    """`bcre-mol validate` derives its manufactured sources with sympy."""
    assert "sympy" in _core_dependencies()


def test_validate_plugin_loads():
    """The real `validate` command is registered (not the stand-in that explains why a
    plugin could not be imported)."""
    exe = Path(sys.executable).with_name("bcre-mol")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "bcre_mol"]
    res = subprocess.run(cmd + ["validate", "--help"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert "--quick" in res.stdout and "--cross-check" in res.stdout
    assert "unavailable" not in res.stdout + res.stderr


def test_the_wheel_installs_only_the_package_name(tmp_path):
    """``pip install .`` puts one top-level package into site-packages, ``bcre_mol`` (with
    its ``.dist-info``), and its ``discretisation`` and ``validation`` inside it: no name
    that another distribution may own.  Read from the wheel pip builds."""
    source = tmp_path / "source"          # a copy: setuptools builds in the source tree
    source.mkdir()
    for name in ("pyproject.toml", "README.md", *PACKAGES):
        copy = shutil.copytree if (ROOT / name).is_dir() else shutil.copy2
        copy(ROOT / name, source / name, **({"symlinks": True, "ignore": shutil.ignore_patterns(
            "__pycache__")} if (ROOT / name).is_dir() else {}))
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                          "--wheel-dir", str(tmp_path), str(source)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    (wheel,) = tmp_path.glob("bcre_mol-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/")[0] for name in names}
    assert top == {"bcre_mol", next(t for t in top if t.endswith(".dist-info"))}, top
    for module in ("bcre_mol/discretisation/grid.py", "bcre_mol/validation/splitting.py",
                   "bcre_mol/validation/cli.py", "bcre_mol/examples/avalanche.toml"):
        assert module in names, module
    # the kernel cache's stamp reads its sources relative to the installed package
    missing = [rel for rel in KERNEL_SOURCES if f"bcre_mol/{rel}" not in names]
    assert missing == []
