"""The output follows CF 1.10: the IOOS compliance checker finds nothing to flag; the rolling
height is ``rolling_height`` (unique without regard to case), files with the old name ``r``
are still read; ``history`` says what made the file."""
from __future__ import annotations

import re
import shlex
import shutil
import warnings

import netCDF4
import numpy as np
import pytest

import bcre_mol
from bcre_mol.cli import main
from bcre_mol.io.dataset import write_netcdf

SMALL = ["--quiet", "--set", "grid.cells=30", "--set", "time.t_end=0.4",
         "--set", "time.outputs=4"]
STAMP = r"\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}Z "
# the checker's priorities: 3 = error ("high"), 2 = warning ("medium"), 1 = information
ERROR, WARNING = 3, 2


def cf_findings(path) -> list[tuple[int, str, str]]:
    """``(priority, check, message)`` for every check of the IOOS compliance checker (CF 1.10,
    its Python API) that ``path`` does not fully pass."""
    from compliance_checker.runner import CheckSuite

    suite = CheckSuite()
    with warnings.catch_warnings():      # other checkers' deprecation notices, not ours
        warnings.simplefilter("ignore", DeprecationWarning)
        suite.load_all_available_checkers()
    groups, crashed = suite.run_all(suite.load_dataset(str(path)), ["cf:1.10"],
                                    skip_checks=[])["cf:1.10"]
    assert not crashed, crashed          # a check that raised is a finding too

    def walk(results):
        for result in results:
            yield result
            yield from walk(result.children)

    findings = []
    for result in walk(groups):
        value = result.value
        passed = value if isinstance(value, bool) else value[0] == value[1]
        if not passed:
            findings.append((result.weight, result.name, "; ".join(result.msgs)))
    return findings


@pytest.fixture(scope="module")
def default_output(tmp_path_factory):
    """A fresh result of the default example (small grid), written by the command line."""
    folder = tmp_path_factory.mktemp("cf")
    out = folder / "avalanche.nc"
    argv = ["run", "-o", str(out), *SMALL]
    assert main(argv) == 0
    return out, argv


def test_default_output_passes_the_cf_checker(default_output):
    out, _ = default_output
    findings = cf_findings(out)
    assert [f for f in findings if f[0] >= WARNING] == []


def test_the_checker_flags_the_old_layout(default_output, tmp_path):
    """The check above can fail: the layout of earlier versions (``r`` next to ``R``, no
    ``history``) gets the two warnings the checker gave it."""
    old = tmp_path / "old.nc"
    shutil.copy(default_output[0], old)
    with netCDF4.Dataset(old, "a") as nc:
        nc.renameVariable("rolling_height", "r")
        nc.delncattr("history")
    warnings = [f for f in cf_findings(old) if f[0] >= WARNING]
    text = " ".join(message for _, _, message in warnings)
    assert len(warnings) == 2
    assert "not case sensitive" in text and "history" in text


def test_python_api_output_passes_the_cf_checker(tmp_path):
    ds = bcre_mol.simulate({"grid": {"cells": 20}, "time": {"t_end": 0.2, "outputs": 3},
                            "model": {"exchange": "boutreux", "velocity": "gradient"},
                            "parameters": {"alpha": -0.1}})
    out = write_netcdf(ds, tmp_path / "api.nc")
    assert [f for f in cf_findings(out) if f[0] >= WARNING] == []


def test_names_unique_without_regard_to_case(default_output):
    ds = bcre_mol.open_dataset(default_output[0])
    names = [str(name) for name in ds.variables]
    assert len({name.lower() for name in names}) == len(names)
    assert "rolling_height" in names and "r" not in names
    assert re.search(r"\br\b", ds["rolling_height"].attrs["long_name"])   # the paper's symbol
    np.testing.assert_array_equal(ds["rolling_height"], ds["R"] / 1.0)    # rho_r = 1


def test_history_of_the_command_line(default_output):
    out, argv = default_output
    history = bcre_mol.open_dataset(out).attrs["history"]
    assert re.fullmatch(STAMP + re.escape(shlex.join(["bcre-mol", *argv])), history), history


def test_history_of_the_python_call():
    ds = bcre_mol.simulate({"title": "tiny", "grid": {"cells": 10},
                            "time": {"t_end": 0.1, "outputs": 2}})
    assert re.fullmatch(STAMP + re.escape("bcre_mol.simulate(<config 'tiny'>)"),
                        ds.attrs["history"]), ds.attrs["history"]


def test_open_dataset_reads_the_old_name(default_output, tmp_path):
    old = tmp_path / "old.nc"
    shutil.copy(default_output[0], old)
    with netCDF4.Dataset(old, "a") as nc:
        nc.renameVariable("rolling_height", "r")
    new, back = bcre_mol.open_dataset(default_output[0]), bcre_mol.open_dataset(old)
    assert "r" not in back.variables
    np.testing.assert_array_equal(back["rolling_height"], new["rolling_height"])
    # and such a file still restarts a run
    cont = tmp_path / "cont.nc"
    assert main(["run", "-o", str(cont), *SMALL, "--set", f"initial.from='{old}'",
                 "--set", "time.t_end=0.6"]) == 0
    ds = bcre_mol.open_dataset(cont)
    assert float(ds.t[0]) == pytest.approx(0.4)
    np.testing.assert_array_equal(ds["R"].isel(t=0), new["R"].isel(t=-1))


def test_mixture_output_passes_the_cf_checker(tmp_path):
    """A mixture's file (its species' fields, deposit_fraction with NaN where nothing was
    laid down, the per-species balances) is as clean as one species'."""
    out = tmp_path / "silo.nc"
    assert main(["run", "silo-segregation", "-o", str(out), "--quiet", "--set",
                 "grid.cells=30", "--set", "time.t_end=2.0", "--set", "time.outputs=5"]) == 0
    assert [f for f in cf_findings(out) if f[0] >= WARNING] == []
