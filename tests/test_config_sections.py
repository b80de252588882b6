"""The typed config: each section an immutable, hashable object whose attributes have their
final type, validated when it is built (by a file, a mapping or its constructor), the
mapping view kept for old callers, and bundled examples loaded by name."""
import dataclasses
import math
import os
import pickle

import pytest

from bcre_mol.config.schema import (DEFAULTS, FIELDS, SECTIONS, BoundarySection, Config, GridSection,
                             InitialSection, ParametersSection, SolverSection, TimeSection,
                             load_config)
from bcre_mol.errors import ConfigError
from bcre_mol.examples import example_path, list_examples
from bcre_mol.laws.parameters import Parameters


def test_sections_are_attributes_of_their_final_type():
    cfg = load_config("[grid]\nx_min = -1\nx_max = 4\ncells = 50\n"
                      "[parameters]\ngamma = 2\nrepose_angle_deg = 45\n"
                      "[time]\nt_end = 3\noutputs = [0, 1, 2.5]\n"
                      '[solver]\nmax_order = 3\n[initial]\nh = "1 - 0.1 * x"\nr = 0.05')
    assert isinstance(cfg.grid, GridSection) and isinstance(cfg.parameters, ParametersSection)
    assert (cfg.grid.x_min, cfg.grid.x_max, cfg.grid.cells) == (-1.0, 4.0, 50)
    assert type(cfg.grid.x_min) is float and type(cfg.grid.cells) is int
    assert type(cfg.parameters.gamma) is float and cfg.parameters.gamma == 2.0
    assert cfg.parameters.tan_theta_r == math.tan(math.radians(45))
    assert not hasattr(cfg.parameters, "repose_angle_deg")
    assert cfg.time.t_end == 3.0 and type(cfg.time.t_end) is float
    assert cfg.time.outputs == (0.0, 1.0, 2.5)
    assert all(type(t) is float for t in cfg.time.outputs)
    assert cfg.solver.max_order == 3 and load_config().solver.max_order is None
    assert (cfg.initial.S, cfg.initial.h, cfg.initial.R, cfg.initial.r) == (
        None, "1 - 0.1 * x", None, "0.05")
    assert cfg.initial.restart is None and cfg.source.R is None and cfg.source.S is None
    assert cfg.title == "avalanche on a heap" and cfg.model.velocity == "constant"


def _an_integer_in_range(field):
    return next((v for v in (1, 0, -1)
                 if (field.lower is None or v > field.lower
                     or (v == field.lower and not field.lower_open))
                 and (field.upper is None or v < field.upper
                      or (v == field.upper and not field.upper_open))), None)


# the keys that admit an integer (not solver.rtol, in (0, 1)); with what they need
NUMBERS = [(s, k) for s, fields in FIELDS.items() for k, f in fields.items()
           if f.kind == "float" and k != "repose_angle_deg" and _an_integer_in_range(f) is not None]
NEEDS = {"diffusion": {"model": {"rolling": "bcre"}},
         "inflow_flux": {"boundary": {"left": "inflow"}},
         **{key: {"model": {"species": 2}} for key in
            Config.MIXTURE_KEYS["parameters"] + Config.MIXTURE_KEYS["boundary"]},
         **{key: {"model": {"species": 2, "rolling": "makse"}} for key in ("v_1", "v_2")},
         # a surface's keys need a surface (y_max above the y_min given)
         "y_min": {"grid": {"cells": [4, 4], "y_max": 1e7}},
         "y_max": {"grid": {"cells": [4, 4], "y_min": -1e7}},
         **{key: {"grid": {"cells": [4, 4]}} for key in Config.SURFACE_KEYS["boundary"]}}


@pytest.mark.parametrize("section, key", NUMBERS)
def test_every_number_given_as_an_integer_is_a_float(section, key):
    value = _an_integer_in_range(FIELDS[section][key])
    raw = {name: dict(table) for name, table in NEEDS.get(key, {}).items()}
    raw.setdefault(section, {})[key] = value
    kept = getattr(getattr(load_config(raw), section), key)
    assert type(kept) is float and kept == value
    assert len(NUMBERS) > 20


def test_the_restart_attribute_is_the_from_key(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = load_config('[initial]\nfrom = "sub/earlier.nc"')
    assert cfg.initial.restart == str(tmp_path / "sub" / "earlier.nc")
    assert cfg.initial.S is None and cfg.initial.R is None
    assert cfg["initial"] == {"from": cfg.initial.restart} == {"from": cfg.get("initial.from")}


def test_sections_and_configs_are_frozen_and_hashable():
    cfg = load_config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.grid.cells = 10
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.grid = GridSection()
    same = load_config(cfg.to_toml())
    assert same == cfg and hash(same) == hash(cfg) and hash(same.grid) == hash(cfg.grid)
    other = cfg.with_overrides({"grid.cells": 100})
    assert len({cfg, same, other}) == 2
    assert {cfg.time: 1}[same.time] == 1
    assert pickle.loads(pickle.dumps(other)) == other          # (sent to Dask workers)


def test_a_section_built_directly_is_validated_and_takes_the_defaults():
    assert GridSection() == load_config().grid
    assert GridSection(cells=100).x_max == 10.0
    assert dataclasses.replace(load_config().grid, cells=800).cells == 800
    with pytest.raises(ConfigError, match=r"^grid.cells = 2: must be an integer >= 3$"):
        GridSection(cells=2)
    with pytest.raises(ConfigError, match=r"^grid.x_max = 0.0: must be greater than"):
        GridSection(x_max=0)
    assert type(GridSection(x_min=1).x_min) is float
    with pytest.raises(ConfigError, match="solver.max_order"):
        SolverSection(max_order=6)
    assert SolverSection(method="adams", max_order=12).max_order == 12
    with pytest.raises(ConfigError, match="boundary.right"):
        BoundarySection(left="periodic")
    with pytest.raises(ConfigError, match="time.outputs"):
        TimeSection(t_end=1, outputs=[0, 2])
    # a pair not given takes the default of its first key; the other key of a pair replaces it
    assert InitialSection() == load_config().initial
    assert InitialSection(h="1").S is None and InitialSection(h="1").R == DEFAULTS["initial"]["R"]
    assert InitialSection(restart="/a.nc").S is None
    with pytest.raises(ConfigError, match="initial.S and initial.h"):
        InitialSection(S="1", h="1")


def test_every_default_passes_its_own_check():
    """The defaults are not checked when filled in: they are checked here, given."""
    assert Config(DEFAULTS) == Config()
    for name, cls in SECTIONS.items():
        assert cls.from_table(DEFAULTS[name]) == getattr(Config(), name), name


def test_the_parameters_are_those_of_the_laws():
    """``[parameters]`` has the names, order and defaults of the laws' Parameters, then
    the keys of a mixture (absent with one species)."""
    params = load_config().parameters
    names = tuple(f.name for f in dataclasses.fields(params))
    assert names == Parameters._fields + Config.MIXTURE_KEYS["parameters"]
    values = dataclasses.asdict(params)
    assert Parameters(**{k: values[k] for k in Parameters._fields}) == Parameters()
    assert all(values[k] is None for k in Config.MIXTURE_KEYS["parameters"])


def test_the_mapping_view_is_read_only_and_in_toml_keys():
    cfg = load_config("[time]\noutputs = [0.0, 5.0]")
    assert cfg["grid"]["cells"] == 400 and cfg["time"]["outputs"] == [0.0, 5.0]
    assert dict(cfg["solver"]) == {k: v for k, v in DEFAULTS["solver"].items()}
    with pytest.raises(TypeError):
        cfg["time"]["t_end"] = 1.0
    with pytest.raises(KeyError):
        cfg["nothing"]
    assert cfg.to_dict()["time"]["outputs"] == [0.0, 5.0]


@pytest.mark.parametrize("name", list_examples())
def test_a_bundled_example_loads_by_name(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_config(name) == load_config(example_path(name))


def test_a_file_of_an_example_name_wins_and_unknown_names_list_the_examples(tmp_path,
                                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "avalanche").write_text("[grid]\ncells = 12\n")
    assert load_config("avalanche").grid.cells == 12
    with pytest.raises(ConfigError) as info:
        load_config("fig9")
    message = str(info.value)
    assert message.startswith("config file 'fig9' not found, nor a bundled example")
    assert all(name in message for name in list_examples()) and "\n" not in message
    assert not os.path.exists("fig9")
    with pytest.raises(ConfigError, match=r"^config file 'sub/avalanche' not found$"):
        load_config("sub/avalanche")
