"""A misspelt name gets the nearest allowed one, in one line, exit status 2: keys,
sections, bundled examples, choice values and sub-commands, through the command line and
through ``bcre_mol.load_config``."""
import os

import pytest

import bcre_mol
from bcre_mol.cli import main
from bcre_mol.config.schema import did_you_mean

#: (what is misspelt, ``bcre-mol`` arguments, the suggestion)
CLI = [
    ("key", ["run", "--set", "parameters.gama=2"], "did you mean 'gamma'?"),
    ("key", ["run", "--set", "grid.cels=50"], "did you mean 'cells'?"),
    ("key", ["run", "--set", "parameters.repose_angle=30"],
     "did you mean 'repose_angle_deg'?"),
    ("key without its section", ["run", "--set", "gama=2"],
     "did you mean 'parameters.gamma'?"),
    ("section", ["run", "--set", "paramters.gamma=2"], "did you mean 'parameters'?"),
    ("section", ["run", "--set", "solvr.rtol=1e-5"], "did you mean 'solver'?"),
    ("example", ["run", "avalanch"], "did you mean 'avalanche'?"),
    ("example", ["run", "silo-segregaton"], "did you mean 'silo-segregation'?"),
    ("example", ["example", "fig4_front"], "did you mean 'fig4-front'?"),
    ("choice", ["run", "--set", "model.exchange=alamino_prado"],
     "did you mean 'alamino-prado'?"),
    ("choice", ["run", "--set", "model.velocity=Constant"], "did you mean 'constant'?"),
    ("choice", ["run", "--set", "numerics.limiter=minmood"], "did you mean 'minmod'?"),
    ("choice", ["run", "--set", "boundary.right=outlfow"], "did you mean 'outflow'?"),
    ("sub-command", ["exampels"], "did you mean 'examples'?"),
]


@pytest.mark.parametrize("what, argv, hint", CLI, ids=[f"{c[0]}:{c[1][-1]}" for c in CLI])
def test_command_line_names_the_nearest_allowed_name(what, argv, hint, capsys, tmp_path,
                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        status = main(argv)
    except SystemExit as exc:          # argparse's own errors
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert hint in err
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == []      # nothing started, nothing written


#: (TOML text or a name for load_config, the start of the message, the suggestion)
LOAD = [
    ("[parameters]\ngama = 2", "unknown key 'parameters.gama'", "'gamma'"),
    ("[parameters]\nGamma = 2", "unknown key 'parameters.Gamma'", "'gamma'"),
    ("[grid]\ncellz = 10", "unknown key 'grid.cellz'", "'cells'"),
    ("[gird]\ncells = 10", "unknown section 'gird'", "'grid'"),
    ("[numeric]\nadvection = 'muscl'", "unknown section 'numeric'", "'numerics'"),
    ("fig3-difusion", "config file 'fig3-difusion' not found, nor a bundled example of that "
     "name", "'fig3-diffusion'"),
    ("tablepile", "config file 'tablepile' not found, nor a bundled example of that name",
     "'table-pile'"),
    ('[model]\nrolling = "conservativ"', "model.rolling = 'conservativ'", "'conservative'"),
    ('[solver]\nlinear_solver = "bnad"', "solver.linear_solver = 'bnad'", "'band'"),
    ('[boundary]\nleft = "Wall"', "boundary.left = 'Wall'", "'wall'"),
]


@pytest.mark.parametrize("source, start, hint", LOAD, ids=[c[1] for c in LOAD])
def test_load_config_names_the_nearest_allowed_name(source, start, hint, tmp_path,
                                                    monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(bcre_mol.ConfigError) as info:
        bcre_mol.load_config(source)
    message = str(info.value)
    assert message.startswith(start + ": did you mean " + hint + "? ("), message
    assert "\n" not in message


def test_a_name_far_from_every_allowed_one_gets_no_guess():
    for text in ("[parameters]\nzzz = 2", "[qqq]\na = 1", '[model]\nexchange = "foo"'):
        with pytest.raises(bcre_mol.ConfigError) as info:
            bcre_mol.load_config(text)
        assert "did you mean" not in str(info.value)
    with pytest.raises(bcre_mol.ConfigError, match=r"^model.exchange = 'foo': must be one "
                                                   r"of bcre, boutreux, "):
        bcre_mol.load_config('[model]\nexchange = "foo"')


def test_did_you_mean():
    assert did_you_mean("gama", ["gamma", "kappa"]) == " did you mean 'gamma'?"
    assert did_you_mean("GAMMA", ["gamma"]) == " did you mean 'gamma'?"
    assert did_you_mean("nothing-like", ["gamma"]) == ""
    assert did_you_mean(3, ["gamma"]) == "" and did_you_mean("", ["gamma"]) == ""


def test_study_options_name_the_nearest_allowed_name():
    from bcre_mol.studies.functionals import check_functionals
    with pytest.raises(bcre_mol.ConfigError, match=r"^--functionals R_mx: unknown functional; "
                                                   r"did you mean 'R_max'\? \(allowed: "):
        check_functionals(["R_mx"])
