"""Config schema, strict validation, overrides, --set parsing and the TOML round trip."""

import math
import os
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bcre_mol.config.schema import DEFAULTS, Config, load_config, parse_set_option
from bcre_mol.errors import ConfigError


# ---- defaults and the round trip -----------------------------------------------------
@pytest.mark.parametrize("source", [None, "", {}])
def test_empty_config_gives_the_defaults(source):
    cfg = load_config(source)
    assert cfg["title"] == "avalanche on a heap"
    assert cfg["grid"]["cells"] == 400
    assert cfg.get("grid.x_max") == 10.0
    assert cfg["model"]["rolling"] == "conservative"
    assert cfg["model"]["exchange"] == "alamino-prado"
    assert cfg.get("parameters.tan_theta_r") == 0.5
    assert "repose_angle_deg" not in cfg["parameters"]
    assert cfg["initial"] == {"S": "0.55 * (10 - x)", "R": "0.3 * exp(-((x - 2) / 0.3)**2)"}
    assert cfg["source"] == {}
    assert cfg["time"]["outputs"] == 51
    assert cfg["solver"]["max_steps"] == 1_000_000
    assert cfg.to_dict() == DEFAULTS


def test_config_is_read_only_and_to_dict_is_a_copy():
    cfg = load_config()
    with pytest.raises(TypeError):
        cfg["grid"]["cells"] = 10
    data = cfg.to_dict()
    data["grid"]["cells"] = 10
    assert cfg.get("grid.cells") == 400
    assert cfg.get("grid.nothing", "fallback") == "fallback"
    assert load_config(cfg) is cfg


def test_ints_become_floats_for_float_keys():
    cfg = load_config("[parameters]\ngamma = 2\n[grid]\nx_max = 4")
    assert cfg.get("parameters.gamma") == 2.0 and isinstance(cfg.get("parameters.gamma"), float)
    assert isinstance(cfg.get("grid.x_max"), float)


def test_round_trip_of_the_defaults():
    cfg = load_config()
    text = cfg.to_toml()
    assert tomllib.loads(text) == cfg.to_dict()
    assert load_config(text) == cfg


def test_round_trip_with_lists_strings_angle_and_sources():
    cfg = load_config({
        "title": 'a "quoted" title \\ with\ttab and é',
        "parameters": {"repose_angle_deg": 30, "kappa": 0.1},
        "initial": {"h": "where(x < 5, 1 - 0.1 * x, 0.5)", "r": 0.05},
        "source": {"R": "0.1 * exp(-(x / 0.2)**2) * (t < 1)"},
        "time": {"t_end": 2, "outputs": [0, 0.1, 1.5, 2]},
        "boundary": {"left": "inflow", "inflow_flux": 0.25, "static_right": "fixed"},
    })
    assert cfg.get("parameters.tan_theta_r") == math.tan(math.radians(30))
    assert "repose_angle_deg" not in cfg["parameters"]
    assert cfg["initial"] == {"h": "where(x < 5, 1 - 0.1 * x, 0.5)", "r": "0.05"}
    assert cfg.get("time.outputs") == [0.0, 0.1, 1.5, 2.0]
    again = load_config(cfg.to_toml())
    assert again == cfg
    assert again["title"] == 'a "quoted" title \\ with\ttab and é'


finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=100, deadline=None)
@given(
    gamma=st.floats(min_value=0, **finite),
    xi=st.floats(min_value=0, exclude_min=True, **finite),
    alpha=st.floats(max_value=0, **finite),
    beta=st.floats(**finite),
    angle=st.floats(min_value=0, max_value=90, exclude_max=True),
    x_min=st.floats(min_value=-1e6, max_value=1e6),
    width=st.floats(min_value=1e-3, max_value=1e6),
    rtol=st.floats(min_value=0, max_value=1, exclude_min=True, exclude_max=True),
)
def test_round_trip_of_random_valid_floats_is_exact(gamma, xi, alpha, beta, angle, x_min,
                                                     width, rtol):
    cfg = load_config({
        "grid": {"x_min": x_min, "x_max": x_min + width},
        "parameters": {"gamma": gamma, "xi": xi, "alpha": alpha, "beta": beta,
                       "repose_angle_deg": angle},
        "solver": {"rtol": rtol},
    })
    again = load_config(cfg.to_toml())
    assert again == cfg
    assert again.get("parameters.gamma") == gamma  # exact, not approximate
    assert again.get("parameters.tan_theta_r") == math.tan(math.radians(angle))


# ---- bad input: one line naming the dotted key ---------------------------------------
BAD = [
    ("[grid]\ncellz = 10", "grid.cellz"),
    ("[gird]\ncells = 10", "gird"),
    ('[grid]\ncells = "many"', "grid.cells"),
    ("[grid]\ncells = 10.0", "grid.cells"),
    ("[grid]\ncells = 2", "grid.cells"),
    ("[parameters]\ngamma = true", "parameters.gamma"),
    ("[parameters]\ngamma = -1.0", "parameters.gamma"),
    ("[parameters]\ngamma = nan", "parameters.gamma"),
    ("[parameters]\nxi = 0.0", "parameters.xi"),
    ("[parameters]\nrho_s = -1", "parameters.rho_s"),
    ("[parameters]\nkappa = inf", "parameters.kappa"),
    ("[parameters]\ntan_theta_r = 0.5\nrepose_angle_deg = 20", "repose_angle_deg"),
    ("[parameters]\nrepose_angle_deg = 90", "parameters.repose_angle_deg"),
    ("[parameters]\ndiffusion = 0.1", "parameters.diffusion"),
    ("[grid]\nx_min = 1.0\nx_max = 1.0", "grid.x_max"),
    ("[grid]\nx_max = -5", "grid.x_max"),
    ("[time]\nt_end = 0", "time.t_end"),
    ("[time]\nt_end = -1.0", "time.t_end"),
    ("[time]\noutputs = 1", "time.outputs"),
    ("[time]\noutputs = 2.5", "time.outputs"),
    ("[time]\noutputs = []", "time.outputs"),
    ("[time]\noutputs = [0.0, 2.0, 1.0]", "time.outputs"),
    ("[time]\noutputs = [0.0, 9.0]", "time.outputs"),
    ('[time]\noutputs = [0.0, "one"]', "time.outputs"),
    ('[model]\nexchange = "foo"', "model.exchange"),
    ('[model]\nrolling = 1', "model.rolling"),
    ('[numerics]\nlimiter = "VanLeer"', "numerics.limiter"),
    ("[solver]\nrtol = 1.0", "solver.rtol"),
    ("[solver]\natol = 0.0", "solver.atol"),
    ("[solver]\nmax_steps = 0", "solver.max_steps"),
    ('[initial]\nR = "0.3 * exp(-(x - 2"', "initial.R"),
    ('[initial]\nS = "__import__(\'os\').system(\'ls\')"', "initial.S"),
    ('[initial]\nR = "os"', "initial.R"),
    ('[initial]\nR = true', "initial.R"),
    ('[initial]\nS = "1"\nh = "1"', "initial.h"),
    ('[initial]\nR = "1"\nr = "1"', "initial.r"),
    ('[initial]\nfrom = "run.nc"\nS = "1"', "initial.from"),
    ('[initial]\nfrom = 3', "initial.from"),
    ('[initial]\nT = "1"', "initial.T"),
    ('[source]\nR = "x * y"', "source.R"),
    ('[source]\nQ = "1"', "source.Q"),
    ('[boundary]\nleft = "periodic"', "boundary.right"),
    ('[boundary]\nright = "periodic"', "boundary.left"),
    ("[boundary]\ninflow_flux = 1.0", "boundary.inflow_flux"),
    ('[boundary]\nleft = "inflow"\ninflow_flux = -1.0', "boundary.inflow_flux"),
    ('title = 5', "title"),
    ('grid = 5', "grid"),
]


@pytest.mark.parametrize("text, key", BAD)
def test_bad_input_names_the_key(text, key):
    with pytest.raises(ConfigError) as info:
        load_config(text)
    message = str(info.value)
    assert key in message
    assert "\n" not in message and "Traceback" not in message


def test_messages_say_what_is_allowed():
    with pytest.raises(ConfigError, match=r"^unknown key 'grid.cellz': did you mean 'cells'\? "
                                          r"\(allowed in \[grid\]: x_min, x_max, cells, "
                                          r"y_min, y_max, table\)$"):
        load_config("[grid]\ncellz = 10")
    with pytest.raises(ConfigError, match=r"^unknown section 'gird': did you mean 'grid'\? "
                                          r"\(allowed: title, grid, "):
        load_config("[gird]\ncells = 10")
    with pytest.raises(ConfigError, match=r"^model.exchange = 'foo': must be one of bcre, "
                                          r"boutreux, alamino-prado, thermodynamic, capture$"):
        load_config('[model]\nexchange = "foo"')
    with pytest.raises(ConfigError, match=r"^initial.R: name 'os' is not allowed"):
        load_config('[initial]\nR = "os"')
    with pytest.raises(ConfigError, match=r"^initial.R: cannot parse expression"):
        load_config('[initial]\nR = "x +"')


def test_alpha_above_zero_is_refused_as_backward_diffusion():
    with pytest.raises(ConfigError, match=r"^parameters.alpha = 0.5: must be <= 0 .*"
                                          r"backward diffusion, ill-posed"):
        load_config("[parameters]\nalpha = 0.5")
    assert load_config("[parameters]\nalpha = -0.5").get("parameters.alpha") == -0.5


def test_valid_combinations_are_accepted():
    cfg = load_config('[model]\nrolling = "bcre"\n[parameters]\ndiffusion = 0.2\n'
                      '[boundary]\nleft = "periodic"\nright = "periodic"\n'
                      '[time]\noutputs = [5.0]')
    assert cfg.get("parameters.diffusion") == 0.2
    assert cfg.get("boundary.left") == cfg.get("boundary.right") == "periodic"
    assert cfg.get("time.outputs") == [5.0]
    assert load_config('[boundary]\nleft = "inflow"\ninflow_flux = 1').get(
        "boundary.inflow_flux") == 1.0


def test_beta_e_must_be_positive_for_equivalent_velocity():
    with pytest.raises(ConfigError, match="parameters.beta_e"):
        load_config('[model]\nvelocity = "equivalent"\n[parameters]\nbeta_e = 0.0')
    assert load_config("[parameters]\nbeta_e = 0.0").get("parameters.beta_e") == 0.0


def test_one_of_each_initial_pair_and_defaults_only_for_missing_pairs():
    cfg = load_config('[initial]\nh = "1 - 0.1 * x"')
    assert cfg["initial"] == {"h": "1 - 0.1 * x", "R": "0.3 * exp(-((x - 2) / 0.3)**2)"}
    cfg = load_config("[initial]\nr = 0")
    assert cfg["initial"] == {"S": "0.55 * (10 - x)", "r": "0"}


# ---- files and the restart path ------------------------------------------------------
def test_load_from_file_resolves_from_against_the_file_folder(tmp_path, monkeypatch):
    folder = tmp_path / "runs"
    folder.mkdir()
    path = folder / "restart.toml"
    path.write_text('title = "restart"\n[initial]\nfrom = "earlier.nc"\n')
    monkeypatch.chdir(tmp_path)
    for source in (path, str(path), os.path.relpath(path)):
        cfg = load_config(source)
        assert cfg["initial"] == {"from": str(folder / "earlier.nc")}
        assert cfg["title"] == "restart"
    again = load_config(cfg.to_toml())
    assert again == cfg


def test_text_resolves_from_against_the_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = load_config('[initial]\nfrom = "sub/earlier.nc"')
    assert cfg.get("initial.from") == str(tmp_path / "sub" / "earlier.nc")


def test_missing_file_and_bad_toml():
    with pytest.raises(ConfigError, match=r"^config file 'x.toml' not found$"):
        load_config("x.toml")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config("[grid\ncells = 3")
    with pytest.raises(ConfigError, match="config"):
        load_config(42)


def test_bad_toml_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[grid]\ncells = = 3\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert "bad.toml" in str(info.value) and "line 2" in str(info.value)
    assert "\n" not in str(info.value)


# ---- overrides -----------------------------------------------------------------------
def test_with_overrides_valid():
    cfg = load_config()
    new = cfg.with_overrides({"parameters.gamma": 2, "model.exchange": "bcre", "title": "t2"})
    assert new.get("parameters.gamma") == 2.0
    assert new.get("model.exchange") == "bcre"
    assert new["title"] == "t2"
    assert cfg.get("parameters.gamma") == 1.0  # the original is unchanged
    assert new != cfg


def test_with_overrides_unknown_or_invalid():
    cfg = load_config()
    with pytest.raises(ConfigError, match="parameters.gama"):
        cfg.with_overrides({"parameters.gama": 2})
    with pytest.raises(ConfigError, match="foo"):
        cfg.with_overrides({"foo.bar": 1})
    with pytest.raises(ConfigError, match="gamma"):
        cfg.with_overrides({"gamma": 1})
    with pytest.raises(ConfigError, match="parameters.alpha"):
        cfg.with_overrides({"parameters.alpha": 1.0})
    with pytest.raises(ConfigError, match="grid.cells"):
        cfg.with_overrides({"grid.cells": 2.5})


def test_with_overrides_replaces_exclusive_keys():
    cfg = load_config()
    angle = cfg.with_overrides({"parameters.repose_angle_deg": 45.0})
    assert angle.get("parameters.tan_theta_r") == math.tan(math.radians(45.0))
    assert "repose_angle_deg" not in angle["parameters"]
    with pytest.raises(ConfigError, match="repose_angle_deg"):
        cfg.with_overrides({"parameters.repose_angle_deg": 45.0, "parameters.tan_theta_r": 1})
    h = cfg.with_overrides({"initial.h": "2 - 0.2 * x"})
    assert h["initial"] == {"h": "2 - 0.2 * x", "R": cfg.get("initial.R")}
    r = cfg.with_overrides({"initial.r": "0.1"})
    assert r["initial"] == {"S": cfg.get("initial.S"), "r": "0.1"}
    restart = cfg.with_overrides({"initial.from": "/data/run.nc"})
    assert restart["initial"] == {"from": os.path.normpath("/data/run.nc")}
    back = restart.with_overrides({"initial.S": "1"})
    assert back["initial"] == {"S": "1", "R": "0.3 * exp(-((x - 2) / 0.3)**2)"}


def test_config_constructor_validates():
    with pytest.raises(ConfigError, match="grid.cells"):
        Config({"grid": {"cells": 1}})
    assert Config({}) == load_config()


# ---- --set ---------------------------------------------------------------------------
@pytest.mark.parametrize("item, expected", [
    ("parameters.gamma=2", ("parameters.gamma", 2)),
    ("parameters.gamma = 2.5", ("parameters.gamma", 2.5)),
    ("model.exchange=bcre", ("model.exchange", "bcre")),
    ('model.exchange="bcre"', ("model.exchange", "bcre")),
    ("time.outputs=[0.5, 1.0]", ("time.outputs", [0.5, 1.0])),
    ("initial.R=0.3*exp(-(x-2)**2)", ("initial.R", "0.3*exp(-(x-2)**2)")),
    ("title=my run", ("title", "my run")),
    ("initial.S=a=b", ("initial.S", "a=b")),
    ("grid.cells=10\nx = 3", ("grid.cells", "10\nx = 3")),
])
def test_parse_set_option(item, expected):
    assert parse_set_option(item) == expected


@pytest.mark.parametrize("item", ["parameters.gamma", "=2", " = 2", ""])
def test_parse_set_option_needs_key_and_value(item):
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_set_option(item)


def test_set_option_feeds_with_overrides():
    key, value = parse_set_option("grid.cells=100")
    assert load_config().with_overrides({key: value}).get("grid.cells") == 100
