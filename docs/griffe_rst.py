"""A griffe extension for the API reference (mkdocs.yml): the docstrings are written for
reading in the source, with two pieces of reStructuredText that Markdown would garble, and
this turns each into its Markdown form before the docstrings are rendered:

* a Sphinx role (``:func:`run```, ``:mod:`~bcre_mol.studies.engine```) becomes a code
  span of the name (the last component when the role has a ``~``, as Sphinx shows it);
* a simple table (columns between borders of ``====  ====``) becomes a preformatted
  block, laid out as in the source (Markdown would read its borders as headings);
* the ``::`` that introduces a literal block (the indented lines after it, which Markdown
  shows as code as they are) becomes ``:``, or nothing on a line of its own.
"""
from __future__ import annotations

import re
from typing import Any

try:
    from griffe import Extension, Object
except ImportError:     # tests/test_docs_site.py checks the functions without the docs extra
    Extension, Object = object, Any

ROLE = re.compile(r":(?:py:)?(?:func|class|mod|meth|attr|data|exc|obj|const|ref|term):"
                  r"`(?P<tilde>~?)(?P<name>[^`]+)`")
BORDER = re.compile(r"^\s*=+(?:\s+=+)+\s*$")
LITERAL = re.compile(r"(?<=\S)::[ \t]*$", re.M)
LITERAL_ALONE = re.compile(r"^[ \t]*::[ \t]*$", re.M)


def roles(text: str) -> str:
    """``text`` with every Sphinx role replaced by a code span of its name."""
    def span(match: re.Match) -> str:
        name = match["name"]
        if match["tilde"]:
            name = name.rsplit(".", 1)[-1]
        return f"`{name}`"
    return ROLE.sub(span, text)


def tables(text: str) -> str:
    """``text`` with every simple table fenced as a ``text`` block: from a border line to
    the border that ends the table (one followed by a blank line or the end)."""
    lines, out, i = text.split("\n"), [], 0
    while i < len(lines):
        if not BORDER.match(lines[i]):
            out.append(lines[i])
            i += 1
            continue
        end = i + 1
        while end < len(lines) and not (BORDER.match(lines[end]) and (
                end + 1 == len(lines) or not lines[end + 1].strip())):
            end += 1
        if end == len(lines):                  # no closing border: not a table
            out.append(lines[i])
            i += 1
            continue
        out += ["```text", *lines[i:end + 1], "```"]
        i = end + 1
    return "\n".join(out)


def literals(text: str) -> str:
    """``text`` with the ``::`` of each literal block as ``:`` (or dropped alone)."""
    return LITERAL.sub(":", LITERAL_ALONE.sub("", text))


def markdown(text: str) -> str:
    """A docstring's text as the Markdown the API reference renders."""
    return literals(roles(tables(text)))


class RstToMarkdown(Extension):
    """Rewrites the roles and tables of every docstring griffe loads."""

    def on_instance(self, *, node: Any, obj: Object, agent: Any, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
