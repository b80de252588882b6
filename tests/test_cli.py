"""The command line: runs, overrides, plots, exit statuses, and bad input."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bcre_mol.cli import main
from bcre_mol.io.dataset import open_dataset, write_netcdf

FAST = ["--set", "grid.cells=80", "--set", "time.t_end=0.5", "--set", "time.outputs=3"]


def _files(folder: Path):
    return sorted(p.name for p in folder.iterdir())


def test_default_run_writes_named_file(tmp_path, monkeypatch, capsys):
    """`bcre-mol run` with no config: the built-in avalanche, written to avalanche.nc."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--quiet"]) == 0
    assert _files(tmp_path) == ["avalanche.nc"]
    ds = open_dataset(tmp_path / "avalanche.nc")
    assert ds.attrs["title"] == "avalanche on a heap"
    assert ds.sizes["x"] == 400 and ds.attrs["status"] == "ok"
    assert float(ds.t[-1]) == pytest.approx(5.0)
    assert float(abs(ds.mass_error).max()) < 1e-8 * float(ds.mass[0])


def test_default_names_of_examples_and_files(tmp_path, monkeypatch):
    """An example is written to <example name>.nc, a config file to <its stem>.nc, both
    without spaces; the title does not enter the name."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "fig4-front", "--quiet", *FAST]) == 0
    assert _files(tmp_path) == ["fig4-front.nc"]
    (tmp_path / "fig4-front.nc").unlink()
    cfg = tmp_path / "my first run (v2).toml"
    cfg.write_text('title = "a title with spaces"\n')
    assert main(["run", str(cfg), "--quiet", *FAST]) == 0
    assert _files(tmp_path) == sorted(["my-first-run-v2.nc", cfg.name])


def test_missing_output_folders_are_created(tmp_path, monkeypatch):
    """`-o` and `--plot` into folders that do not exist yet: they are made (docs/guide.md, "Running")."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--quiet", *FAST, "-o", "a/b/out.nc", "--plot", "c/out.png"]) == 0
    assert open_dataset(tmp_path / "a" / "b" / "out.nc").attrs["status"] == "ok"
    assert (tmp_path / "c" / "out.png").stat().st_size > 0
    assert _files(tmp_path) == ["a", "c"]


@pytest.mark.parametrize("text,name", [
    ("avalanche on a heap", "avalanche-on-a-heap"),
    ("fig3-diffusion", "fig3-diffusion"),
    ("run_1.5", "run_1.5"),
    ("  a/b\\c: d  ", "a-b-c-d"),
    ("été 2024", "t-2024"),
    ("...", "bcre-mol"),
    ("", "bcre-mol"),
])
def test_slug(text, name):
    from bcre_mol.cli import slug
    assert slug(text) == name


def test_console_script_runs(tmp_path):
    exe = Path(sys.executable).with_name("bcre-mol")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "bcre_mol.cli"]
    res = subprocess.run(cmd + ["run", "-o", str(tmp_path / "a.nc"), *FAST], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "wrote" in res.stdout and (tmp_path / "a.nc").is_file()


def test_set_overrides_reach_the_result(tmp_path):
    out = tmp_path / "g.nc"
    assert main(["run", "-o", str(out), "--quiet", *FAST, "--set", "parameters.gamma=0",
                 "--set", "model.exchange=bcre"]) == 0
    ds = open_dataset(out)
    assert "gamma = 0.0" in ds.attrs["config"] and 'exchange = "bcre"' in ds.attrs["config"]
    # gamma = 0 and kappa = 0: no exchange, S unchanged
    np.testing.assert_allclose(ds.S.isel(t=-1), ds.S.isel(t=0), atol=1e-14)


def test_plot_writes_png(tmp_path):
    out = tmp_path / "r.nc"
    assert main(["run", "-o", str(out), "--quiet", *FAST, "--plot", str(tmp_path / "a.png")]) == 0
    assert main(["plot", str(out)]) == 0
    for png in (tmp_path / "a.png", tmp_path / "r.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_examples_listed_and_printed(capsys):
    assert main(["examples"]) == 0
    names = capsys.readouterr().out
    for name in ("avalanche", "open-table", "fig3-diffusion", "fig4-front", "fig5-barrier"):
        assert name in names
    assert main(["example", "fig4-front"]) == 0
    import tomllib
    tomllib.loads(capsys.readouterr().out)      # valid TOML


def test_examples_are_two_aligned_columns_of_whole_descriptions(capsys):
    """`bcre-mol examples`: the name, then its whole description (the first paragraph of the
    file's comment, in one line, not cut off), every description in one column, the name
    not repeated in it."""
    from bcre_mol.examples import example_text, list_examples
    assert main(["examples"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = list_examples()
    assert [line.split()[0] for line in lines] == names
    column = max(map(len, names)) + 2
    for name, line in zip(names, lines):
        assert line[:column].rstrip() == name and line[column - 2:column] == "  "
        description = line[column:]
        assert description and description[0] != " " and description == description.strip()
        assert f"{name}:" not in description
        paragraph = []
        for comment in example_text(name).splitlines():
            if not comment.removeprefix("#").strip():
                break
            paragraph += comment.removeprefix("#").split()
        assert description.split() == paragraph[1:], name    # all of it, name dropped
    long = dict(zip(names, lines))["surface-avalanche"]
    assert long.endswith("turns down the steepest slope.")


def test_failing_integration_writes_partial_result(tmp_path, capsys):
    out = tmp_path / "f.nc"
    code = main(["run", "-o", str(out), "--quiet", *FAST, "--set", "solver.max_steps=10"])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "max_steps" in err[0]
    ds = open_dataset(out)
    assert ds.attrs["status"] == "failed" and float(ds.t[-1]) < 0.5
    assert _files(tmp_path) == ["f.nc"]                  # no temporary left behind


BAD = [
    ("[grid]\ncellz = 3\n", "grid.cellz"),
    ("[gird]\ncells = 3\n", "gird"),
    ("[grid]\ncells = 'many'\n", "grid.cells"),
    ("[grid]\ncells = 2\n", "grid.cells"),
    ("[grid]\nx_min = 5.0\nx_max = 1.0\n", "grid.x_max"),
    ("[time]\nt_end = 0.0\n", "time.t_end"),
    ("[parameters]\ngamma = -1.0\n", "parameters.gamma"),
    ("[parameters]\nkappa = nan\n", "parameters.kappa"),
    ("[parameters]\nalpha = 0.5\n", "parameters.alpha"),
    ("[initial]\nR = 'x - 5'\nS = '1'\n", "initial.R"),
    ("[initial]\nR = '0.1'\nS = 'sqrt(x - 5)'\n", "initial.S"),
    ("[initial]\nR = '0.1 * exp(-(x - 2)**2'\n", "initial.R"),
    ("[initial]\nR = '__import__(\"os\").system(\"touch pwned\")'\n", "initial.R"),
    ("[source]\nR = 'open(x)'\n", "source.R"),
    ("[initial]\nfrom = 'missing.nc'\n", "initial.from"),
    ("[boundary]\nleft = 'periodic'\n", "boundary"),
    ("[solver]\nlinear_solver = 'lu'\n", "solver.linear_solver"),
]


@pytest.mark.parametrize("text,key", BAD)
def test_bad_config_exit_2_one_line_nothing_written(tmp_path, monkeypatch, capsys, text, key):
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    code = main(["run", str(cfg), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and key in err[0], err
    assert "Traceback" not in err[0]
    assert _files(tmp_path) == ["bad.toml"]          # nothing written, not even a temp file


def test_restart_on_another_grid_exit_2(tmp_path, capsys):
    out = tmp_path / "a.nc"
    assert main(["run", "-o", str(out), "--quiet", *FAST]) == 0
    code = main(["run", "-o", str(tmp_path / "b.nc"), "--quiet", *FAST,
                 "--set", f"initial.from='{out}'", "--set", "grid.cells=81",
                 "--set", "time.t_end=1.0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "initial.from" in err[0]
    assert not (tmp_path / "b.nc").exists()


@pytest.mark.parametrize("argv,needle", [
    (["run", "--set", "parameters.gamma"], "KEY=VALUE"),
    (["run", "--set", "parameters.gama=1"], "parameters.gama"),
    (["run", "--bogus"], "--bogus"),
    (["plot", "nonexistent.nc"], "nonexistent.nc"),
    (["example", "nope"], "nope"),
])
def test_bad_arguments_exit_2(tmp_path, monkeypatch, capsys, argv, needle):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(argv))
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and len(err) == 1 and needle in err[0], err
    assert _files(tmp_path) == []


def test_plot_of_a_non_bcre_file_is_exit_2(tmp_path, capsys):
    import xarray as xr
    p = tmp_path / "other.nc"
    write_netcdf(xr.Dataset({"a": ("q", [1.0, 2.0])}), p)
    assert main(["plot", str(p)]) == 2
    assert "not a bcre-mol result" in capsys.readouterr().err
