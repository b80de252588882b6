"""``benchmarks/config_typing.py`` compares like with like: its pydantic models accept and
refuse what the config's dataclasses accept and refuse, and its translation of pydantic's
errors is bcre-mol's one line naming the key. No timing is asserted."""
from __future__ import annotations

import importlib.util
import os
import tomllib

import pytest
from pydantic import ValidationError   # a test dependency: the benchmark's other design

from bcre_mol.config.schema import FIELDS, ConfigError, load_config
from bcre_mol.examples import example_text, list_examples

HERE = os.path.dirname(os.path.abspath(__file__))


def _benchmark(name: str):
    spec = importlib.util.spec_from_file_location(
        name, os.path.join(HERE, "..", "benchmarks", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ct = _benchmark("config_typing")
MODELS, CONFIG_MODEL = ct.pydantic_models()


def _verdicts(raw):
    try:
        load_config(raw)
        ours = None
    except ConfigError as exc:
        ours = str(exc)
    try:
        CONFIG_MODEL.model_validate(raw)
        theirs = None
    except ValidationError as exc:
        theirs = ct.translate(exc, MODELS)
    return ours, theirs


def _wrong_values():
    """For every key: a value of the wrong type, and one out of range where there is one."""
    cases = []
    for section, fields in FIELDS.items():
        for key, field in fields.items():
            cases.append((section, key, [1.0] if field.kind != "outputs" else "many"))
            if field.lower is not None:
                cases.append((section, key, field.lower - 1))
            if field.upper is not None:
                cases.append((section, key, field.upper + 1))
            if field.kind == "choice":
                cases.append((section, key, field.choices[0].upper()))
    return cases


@pytest.mark.parametrize("name", list_examples())
def test_both_designs_accept_the_examples_to_equal_values(name):
    raw = tomllib.loads(example_text(name))
    ours, theirs = load_config(raw), CONFIG_MODEL.model_validate(raw)
    assert theirs.title == ours.title
    for section, fields in FIELDS.items():
        for key in fields:
            if key != "repose_angle_deg":        # (given as tan_theta_r by both)
                mine = getattr(getattr(ours, section), "restart" if key == "from" else key)
                other = getattr(getattr(theirs, section), "from_" if key == "from" else key)
                assert other == mine and type(other) is type(mine), (section, key)


@pytest.mark.parametrize("section, key, value", _wrong_values(),
                         ids=lambda v: v if isinstance(v, str) else repr(v))
def test_both_designs_refuse_a_wrong_value_of_every_key_in_one_line_naming_it(section, key,
                                                                              value):
    ours, theirs = _verdicts({section: {key: value}})
    assert ours is not None and theirs is not None
    for message in (ours, theirs):
        assert "\n" not in message and f"{section}.{key}" in message, message


@pytest.mark.parametrize("text", ct.BAD)
def test_the_translation_matches_the_dataclass_message_for_unknown_keys_and_choices(text):
    ours, theirs = _verdicts(tomllib.loads(text))
    assert ours is not None and theirs is not None
    if "unknown" in ours or "must be one of" in ours:
        assert theirs == ours
