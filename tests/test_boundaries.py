"""One code per kind of boundary edge (bcre_mol.discretisation.boundaries), used by every
kernel and by the config: a line, a mixture and a surface compare against the same names,
and no module keeps a numbering of its own."""
from __future__ import annotations

import ast
import pathlib

from bcre_mol.config.schema import BoundarySection
from bcre_mol.discretisation import boundaries
from bcre_mol.models.line.system import LEFT_KINDS, RIGHT_KINDS

ROOT = pathlib.Path(__file__).resolve().parents[1]
NAMES = {"OUTFLOW", "WALL", "INFLOW", "PERIODIC"}
EDGES = {"LEFT", "RIGHT", "BOTTOM", "TOP", "EDGE"}


def numbered_edge_kinds(source: str) -> list[str]:
    """Names of edge kinds given a number by an assignment in ``source`` (``WALL = 1``,
    ``LEFT_WALL, LEFT_INFLOW = 0, 1``)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Assign):
            for target in node.targets:
                names = target.elts if isinstance(target, ast.Tuple) else [target]
                found += [n.id for n in names if isinstance(n, ast.Name)
                          and (n.id in NAMES or (n.id.split("_", 1)[0] in EDGES
                                                 and n.id.split("_", 1)[-1] in NAMES))]
    return found


def test_the_check_finds_a_numbering():
    assert numbered_edge_kinds("LEFT_WALL, LEFT_INFLOW = 0, 1\nWALL = 1\nF_INFLOW = 3\n") == [
        "LEFT_WALL", "LEFT_INFLOW", "WALL"]


def test_the_kinds_are_numbered_in_one_module():
    found = {}
    for folder in ("bcre_mol", "discretisation", "validation"):
        for path in (ROOT / folder).rglob("*.py"):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith(("bcre_mol/discretisation/", "bcre_mol/validation/")):
                continue                                    # the links: seen as folders
            names = numbered_edge_kinds(path.read_text("utf-8"))
            if names and rel != "discretisation/boundaries.py":
                found[rel] = names
    assert found == {}


def test_the_codes_are_distinct_and_cover_every_config_choice():
    assert len(set(boundaries.KINDS.values())) == len(boundaries.KINDS) == 4
    assert set(BoundarySection.EDGES) == set(boundaries.KINDS)
    left = BoundarySection.__dataclass_fields__["left"].metadata
    right = BoundarySection.__dataclass_fields__["right"].metadata
    # a line's edges: every choice the config allows on a line has a code
    assert set(LEFT_KINDS) | {"outflow"} == set(left["field"].choices)
    assert set(RIGHT_KINDS) | {"inflow"} == set(right["field"].choices)
    assert LEFT_KINDS["wall"] == RIGHT_KINDS["wall"] == boundaries.WALL


def test_an_interior_face_is_one_no_edge_rule_applies_to():
    """The codes a surface gives the line's face stencil to evaluate an interior face:
    neither end may be a wall or an inflow (the stencil would return the edge's flux)."""
    assert {boundaries.INTERIOR_LOW, boundaries.INTERIOR_HIGH}.isdisjoint(
        {boundaries.WALL, boundaries.INFLOW})
