"""A griffe extension for the API reference (mkdocs.yml): the docstrings cite other
objects by Sphinx roles (``:func:`run```, ``:mod:`~bcre_mol.studies.engine```), which
Markdown would show as written; this turns each into a code span of the name (the last
component when the role has a ``~``, as Sphinx shows it)."""
from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|class|mod|meth|attr|data|exc|obj|const|ref|term):"
                  r"`(?P<tilde>~?)(?P<name>[^`]+)`")


def plain(text: str) -> str:
    """``text`` with every Sphinx role replaced by a code span of its name."""
    def span(match: re.Match) -> str:
        name = match["name"]
        if match["tilde"]:
            name = name.rsplit(".", 1)[-1]
        return f"`{name}`"
    return ROLE.sub(span, text)


class SphinxRoles(griffe.Extension):
    """Rewrites the roles of every docstring griffe loads."""

    def on_instance(self, *, node: Any, obj: griffe.Object, agent: Any, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = plain(obj.docstring.value)
