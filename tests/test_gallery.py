"""docs/gallery.md lists every bundled example as it is now, each with its picture."""
from __future__ import annotations

import importlib.util
import pathlib
import subprocess

from bcre_mol.examples import list_examples

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"


def _maker():
    spec = importlib.util.spec_from_file_location("make_gallery", DOCS / "make_gallery.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_gallery_is_up_to_date():
    text = (DOCS / "gallery.md").read_text(encoding="utf-8")
    assert text == _maker().page_text(), (
        "docs/gallery.md is stale: run `python docs/make_gallery.py`")


def test_every_example_has_its_picture_in_the_repository():
    tracked = subprocess.run(["git", "ls-files", "docs/gallery"], cwd=DOCS.parent,
                             capture_output=True, text=True, timeout=60).stdout.split()
    for name in list_examples():
        assert (DOCS / "gallery" / f"{name}.png").is_file(), name
        if tracked:                   # a git checkout: the picture is committed too
            assert f"docs/gallery/{name}.png" in tracked, name
