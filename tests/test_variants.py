"""One model protocol under every variant, one registry that tells them apart.

- every registered variant's system speaks the protocol of :mod:`bcre_mol.models.base`:
  named fields, masses and diagnostics of the shapes it declares, ``pack`` the exact
  inverse of ``fields`` and ``mass_states``;
- the registry gives each bundled example its variant, and refuses a combination it does
  not have in one line;
- no module outside the registry, the models and the config branches on the variant
  (read from the source: a check that is shown to find what it looks for);
- every variant hands CVODE the bare compiled kernel when its sources do not depend on
  time, and its Python ``rhs`` when they do.
"""
from __future__ import annotations

import ast
import dataclasses
import pathlib

import numpy as np
import pytest

import bcre_mol
from bcre_mol.errors import ConfigError
from bcre_mol.examples import list_examples, load_example
from bcre_mol.models.base import ModelSystem
from bcre_mol.pipeline.variants import VARIANTS, variant_key, variant_of

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: a small config of each variant (fast to build)
SMALL = {
    "line": {"grid": {"cells": 12}},
    "surface": {"grid": {"cells": [6, 5], "y_min": 0.0, "y_max": 1.0}},
    "mixture": {"model": {"species": 2}, "grid": {"cells": 12},
                "initial": {"R1": "0.1 + 0*x", "R2": "0.2 + 0*x", "S": "1 - 0.1*x",
                            "phi": "0.5 + 0*x"}},
}


def _problem(name):
    cfg = bcre_mol.load_config(SMALL[name])
    variant = variant_of(cfg)
    assert variant.name == name
    return variant.build_problem(cfg)


def test_the_registry_is_keyed_by_axes_and_species():
    assert {key: v.name for key, v in VARIANTS.items()} == {
        (1, 1): "line", (2, 1): "surface", (1, 2): "mixture"}
    for (axes, species), v in VARIANTS.items():
        assert (v.axes, v.species) == (axes, species)
        for part in dataclasses.fields(v):
            assert getattr(v, part.name) is not None, (v.name, part.name)


@pytest.mark.parametrize("name", list_examples())
def test_every_bundled_example_has_its_variant(name):
    cfg = load_example(name)
    expected = ("surface" if isinstance(cfg.grid.cells, (list, tuple)) else
                "mixture" if cfg.model.species == 2 else "line")
    assert variant_of(cfg).name == expected
    assert variant_key(cfg) == (variant_of(cfg).axes, variant_of(cfg).species)


def test_a_combination_without_a_variant_is_refused_in_one_line(monkeypatch):
    cfg = bcre_mol.load_config(SMALL["mixture"])
    monkeypatch.delitem(VARIANTS, (1, 2))
    with pytest.raises(ConfigError) as err:
        variant_of(cfg)
    message = str(err.value)
    assert "\n" not in message and "model.species = 2" in message and "grid.cells" in message


@pytest.mark.parametrize("name", list(SMALL))
def test_the_protocol_round_trips_a_state_by_name(name):
    """``pack(fields(y), mass_states(y))`` gives ``y`` back (module doc); the names and
    shapes are the ones the variant declares."""
    pb = _problem(name)
    system = pb.system
    assert isinstance(system, ModelSystem)
    rng = np.random.default_rng(1)
    y = pb.y0 + 0.01 * rng.random(pb.y0.size)
    f = system.fields(y)
    assert tuple(f) == system.field_names
    assert set(system.STATIC.values()) <= set(f)
    for value in f.values():
        assert value.shape == system.cell_shape
    Q = system.mass_states(y)
    assert tuple(Q) == system.layout.extras
    back = system.pack(f, Q)
    static = np.zeros(y.size, bool)
    for stored in system.STATIC:
        static[system.layout.indices(stored)] = True
    # the rolling fields and masses are copied: bit for bit; a static change comes back as
    # (s + S_ref) - S_ref, exact to the rounding of S (|S| <= 2 here: 4 ulps of 2)
    np.testing.assert_array_equal(back[~static], y[~static])
    np.testing.assert_allclose(back[static], y[static], rtol=0, atol=4 * np.spacing(2.0))
    # states in rows: the fields gain the leading axis
    Y = np.stack([y, pb.y0])
    rows = system.fields(Y)
    for key in f:
        assert rows[key].shape == (2,) + system.cell_shape
        np.testing.assert_array_equal(rows[key][0], f[key])


@pytest.mark.parametrize("name", list(SMALL))
def test_the_static_reference_moves_the_stored_change_not_the_field(name):
    pb = _problem(name)
    system = pb.system
    f = system.fields(pb.y0)
    shifted = {key: (value + 0.25 if key in system.STATIC.values() else value)
               for key, value in f.items()}
    y = system.pack(f)
    system.set_reference(shifted)          # the references rise by 0.25
    y2 = system.pack(f)
    for stored in system.STATIC:
        np.testing.assert_allclose(system.layout.field(y2, stored),
                                   system.layout.field(y, stored) - 0.25, rtol=0, atol=1e-14)
    for key, value in system.fields(y2).items():
        np.testing.assert_allclose(value, f[key], rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", list(SMALL))
def test_diagnostics_are_named_and_row_by_row_as_one_by_one(name):
    pb = _problem(name)
    system = pb.system
    one = system.diagnostics(pb.y0)
    assert tuple(one) == system.DIAGNOSTICS
    rows = system.diagnostics(np.stack([pb.y0, pb.y0]))
    for key, value in one.items():
        assert value.shape == system.cell_shape
        assert rows[key].shape == (2,) + system.cell_shape
        np.testing.assert_array_equal(rows[key][1], value)


@pytest.mark.parametrize("name", list(SMALL))
def test_nonnegative_indices_are_the_rolling_fields(name):
    pb = _problem(name)
    system = pb.system
    idx = system.nonnegative()
    lay = system.layout
    expected = np.sort(np.concatenate([lay.indices(f) for f in system.NONNEGATIVE]))
    np.testing.assert_array_equal(np.sort(idx), expected)
    assert all(name.startswith("R") for name in system.NONNEGATIVE)


# ------------------------------------------------------ no branch on the variant elsewhere
#: where telling the variants apart belongs: the registry, the models, the config (which
#: validates which keys a variant takes)
ALLOWED = ("bcre_mol/pipeline/variants.py", "bcre_mol/models/", "bcre_mol/config/")
BRANCH_CALLS = {"is_surface", "is_mixture"}


def branches_on_the_variant(rel: str, source: str) -> list[str]:
    """``"path:line what"`` for every read of ``.species``, of ``<...>.grid.surface``, or
    call of ``is_surface`` / ``is_mixture``: how a module would tell a config's variant."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute):
            if node.attr == "species":
                found.append(f"{rel}:{node.lineno} .species")
            elif (node.attr == "surface" and isinstance(node.value, ast.Attribute)
                  and node.value.attr == "grid"):
                found.append(f"{rel}:{node.lineno} .grid.surface")
        elif isinstance(node, ast.Call):
            fn = node.func
            name = fn.id if isinstance(fn, ast.Name) else getattr(fn, "attr", None)
            if name in BRANCH_CALLS:
                found.append(f"{rel}:{node.lineno} {name}()")
    return sorted(found, key=lambda hit: int(hit.split(":")[1].split()[0]))


def test_the_branch_check_finds_what_it_looks_for():
    source = ("if cfg.model.species == 2:\n    pass\n"
              "surface = cfg.grid.surface\n"
              "x = pipeline.is_mixture(cfg)\n"
              "grid.surface_area = 1\n")
    assert branches_on_the_variant("m.py", source) == [
        "m.py:1 .species", "m.py:3 .grid.surface", "m.py:4 is_mixture()"]


def test_no_module_outside_the_registry_branches_on_the_variant():
    found = []
    for package in ("bcre_mol", "validation", "discretisation"):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith(ALLOWED):
                continue
            found += branches_on_the_variant(rel, path.read_text(encoding="utf-8"))
    assert found == []


# ------------------------------------------------------------ constant sources, bare kernel
SOURCES = {
    "line": ({"source": {"R": "0.01*exp(-x**2)"}},
             {"source": {"R": "0.01*exp(-x**2)*(1 + t)"}}),
    "surface": ({"source": {"R": "0.01 + 0*x*y"}}, {"source": {"R": "0.01*(1 + t) + 0*x*y"}}),
    "mixture": ({"source": {"R1": "0.01*exp(-x**2)"}},
                {"source": {"R1": "0.01*exp(-x**2)*(1 + t)"}}),
}


def _with(name, extra):
    base = {k: dict(v) for k, v in SMALL[name].items()}
    for section, keys in extra.items():
        base.setdefault(section, {}).update(keys)
    cfg = bcre_mol.load_config(base)
    return variant_of(cfg).build_problem(cfg)


@pytest.mark.parametrize("name", list(SMALL))
def test_a_time_independent_source_hands_cvode_the_bare_kernel(name):
    constant, varying = SOURCES[name]
    pb = _with(name, constant)
    fn = pb.system.rhs_function()
    assert getattr(fn, "__self__", None) is not pb.system      # not the bound Python rhs
    ydot_kernel, ydot_rhs = np.empty(pb.y0.size), np.empty(pb.y0.size)
    fn(0.5, pb.y0, ydot_kernel)
    pb.system.rhs(0.5, pb.y0, ydot_rhs)
    np.testing.assert_array_equal(ydot_kernel, ydot_rhs)       # the same f, bit for bit
    pb = _with(name, varying)
    assert pb.system.rhs_function() == pb.system.rhs           # copies s(t) each call
