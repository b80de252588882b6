"""The public Python API: what ``dir(bcre_mol)`` shows, and ``run`` and ``simulate`` agreeing
with each other and with the guide's Python API (docs/guide.md) on their keywords and
defaults."""
import ast
import inspect
import re
from pathlib import Path

import bcre_mol
from bcre_mol.pipeline.control import DEFAULT_CHECKPOINT_EVERY

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guide.md"


def test_dir_shows_only_the_public_api():
    names = dir(bcre_mol)
    assert names == sorted(bcre_mol.__all__)
    for helper in ("Any", "TYPE_CHECKING", "importlib", "annotations"):
        assert helper not in names
    for name in ("run", "simulate", "load_config", "Config", "ConfigError",
                 "IntegrationError", "Interrupted", "open_dataset", "__version__"):
        assert name in names
        getattr(bcre_mol, name)                         # and each one is there
    assert dir(bcre_mol) == names                       # loading them adds nothing


def _parameters(function):
    return inspect.signature(function).parameters


def test_simulate_takes_the_keywords_of_run_it_shares():
    run, simulate = _parameters(bcre_mol.run), _parameters(bcre_mol.simulate)
    assert {"config", "overrides", "progress", "monitor"} <= set(simulate)
    for name, p in simulate.items():
        assert name in run, name
        assert (p.kind, p.default, p.annotation) == (run[name].kind, run[name].default,
                                                     run[name].annotation), name
    assert set(run) - set(simulate) >= {"output", "checkpoint_every"}   # a file's only


def test_the_signature_carries_the_real_checkpoint_default():
    assert _parameters(bcre_mol.run)["checkpoint_every"].default == DEFAULT_CHECKPOINT_EVERY
    assert DEFAULT_CHECKPOINT_EVERY == 60.0


def test_the_guide_states_the_signatures_defaults():
    """Each ``bcre_mol.run(...)`` / ``bcre_mol.simulate(...)`` signature in the guide's
    Python API list gives only keywords the function has, with the function's defaults."""
    text = GUIDE.read_text(encoding="utf-8")
    for function in (bcre_mol.run, bcre_mol.simulate):
        found = re.search(rf"^- `bcre_mol\.{function.__name__}\((.*?)\)( -> [\w.]+)?`",
                          text, re.M | re.S)
        assert found, function.__name__
        documented = ast.parse(f"def f({' '.join(found[1].split())}): pass").body[0].args
        actual = _parameters(function)
        names = [a.arg for a in documented.args + documented.kwonlyargs]
        defaults = documented.defaults + documented.kw_defaults
        assert len(defaults) == len(names)              # every default written out
        for name, default in zip(names, defaults):
            assert name in actual, (function.__name__, name)
            assert ast.literal_eval(default) == actual[name].default, (function.__name__,
                                                                       name)


def test_simulate_applies_overrides():
    ds = bcre_mol.simulate("avalanche", overrides={"grid.cells": 40, "time.t_end": 0.2,
                                                   "time.outputs": 2})
    assert ds.sizes["x"] == 40 and float(ds.t[-1]) == 0.2
    assert bcre_mol.load_config(ds.attrs["config"]).grid.cells == 40
