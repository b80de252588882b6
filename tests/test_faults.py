"""Faults after the start: what was computed is written and said in one line, exit 1,
never a traceback from the command line."""
import dataclasses

import numpy as np
import pytest

import bcre_mol
from bcre_mol.cli import main
from bcre_mol.io.dataset import open_dataset

FAST = ["--set", "grid.cells=60", "--set", "time.t_end=0.5", "--set", "time.outputs=6"]


def _one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


def test_a_source_that_turns_bad_during_the_run_keeps_the_partial_result(tmp_path, capsys):
    """``sqrt(0.2 - t)`` is finite at the start (so the config is valid) and NaN after
    t = 0.2: the run stops there with status 'failed', every output before is written."""
    out = tmp_path / "s.nc"
    code = main(["run", "-o", str(out), "--quiet", *FAST,
                 "--set", "source.R='0.01 * sqrt(0.2 - t)'"])
    line = _one_line(capsys)
    assert code == 1 and "source.R" in line and "partial result" in line
    ds = open_dataset(out)
    assert ds.attrs["status"] == "failed" and "source.R" in ds.attrs["message"]
    assert float(ds.t[-1]) <= 0.2 and 0.1 in ds.t.values
    assert [p.name for p in tmp_path.iterdir()] == ["s.nc"]


def test_when_the_whole_result_cannot_be_built_the_last_state_is_kept(tmp_path, capsys,
                                                                      monkeypatch):
    import bcre_mol.pipeline.runner as pipeline
    build = pipeline.to_dataset

    def no_memory_for_many_rows(problem, result, **kw):
        if result.t.size > 1:
            raise MemoryError("Unable to allocate 3.1 TiB")
        return build(problem, result, **kw)

    monkeypatch.setattr(pipeline, "to_dataset", no_memory_for_many_rows)
    out = tmp_path / "m.nc"
    code = main(["run", "-o", str(out), "--quiet", *FAST])
    line = _one_line(capsys)
    assert code == 1 and "only the last state (t = 0.5)" in line and "MemoryError" in line
    ds = open_dataset(out)
    assert ds.sizes["t"] == 1 and float(ds.t[0]) == 0.5
    assert ds.attrs["status"] == "failed" and "MemoryError" in ds.attrs["message"]
    # enough to go on: a restart from it
    monkeypatch.setattr(pipeline, "to_dataset", build)
    more = bcre_mol.load_config(ds.attrs["config"]).with_overrides(
        {"initial.from": str(out), "time.t_end": 0.6, "time.outputs": 2})
    res = bcre_mol.simulate(more)
    np.testing.assert_array_equal(res.R.values[0], ds.R.values[0])


def test_when_nothing_can_be_written_it_says_so_in_one_line(tmp_path, capsys, monkeypatch):
    import bcre_mol.io.dataset as output

    def full_disk(ds, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(output, "to_netcdf4", full_disk)    # what write_netcdf calls
    code = main(["run", "-o", str(tmp_path / "d.nc"), "--quiet", *FAST])
    line = _one_line(capsys)
    assert code == 1 and "No space left on device" in line and "nothing was written" in line
    assert list(tmp_path.iterdir()) == []


def test_a_plot_that_fails_after_the_run_keeps_the_result(tmp_path, capsys, monkeypatch):
    import bcre_mol.plotting.figures as plotting

    def broken(ds, path, **kw):
        raise RuntimeError("font cache is corrupt")

    monkeypatch.setattr(plotting, "plot_dataset", broken)
    out = tmp_path / "p.nc"
    code = main(["run", "-o", str(out), "--quiet", *FAST, "--plot", str(tmp_path / "p.png")])
    line = _one_line(capsys)
    assert code == 1 and "font cache is corrupt" in line and str(out) in line
    assert open_dataset(out).attrs["status"] == "ok"


@pytest.mark.parametrize("argv", [["examples"], ["run", "--quiet", *FAST]])
def test_an_unexpected_exception_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch, argv):
    import bcre_mol.examples as examples
    import bcre_mol.pipeline.variants as variants

    def bug(*args, **kwargs):
        raise TypeError("unsupported operand type(s) for +: 'int' and 'NoneType'")

    monkeypatch.setattr(examples, "list_examples", bug)
    monkeypatch.setitem(variants.VARIANTS, (1, 1),
                        dataclasses.replace(variants.LINE, build_problem=bug))
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 1
    line = _one_line(capsys)
    assert line.startswith(f"bcre-mol: error: {argv[0]} failed: TypeError: unsupported")


# ------------------------------------------------- what the fuzz test of configs found
@pytest.mark.parametrize("grid", [
    {"x_min": 0.0, "x_max": 1e-300, "cells": 3},      # 1 / dx**2 overflowed: ZeroDivisionError
    {"x_min": -1e308, "x_max": 1e308, "cells": 4},    # the width overflowed to inf
    {"x_min": 1e6, "x_max": 1e6 + 1e-9, "cells": 3},  # cells narrower than the spacing of x
])
def test_a_grid_whose_cells_the_stencils_cannot_use_is_refused(grid):
    with pytest.raises(bcre_mol.ConfigError, match=r"^grid\.x_min = .*grid\.cells = \d+: cells"):
        bcre_mol.load_config({"grid": grid})
    bcre_mol.load_config({"grid": {"x_min": 1e6, "x_max": 1e6 + 1.0, "cells": 3}})   # fine


@pytest.mark.parametrize("time,key", [
    ({"t_end": 5.0, "outputs": [2.225073858507203e-309]}, "time.outputs"),  # heap corruption
    ({"t_end": 1e-200, "outputs": 2}, "time.t_end"),
    ({"t_end": 1.0, "outputs": [1.0 - 1e-15]}, "time.outputs"),
])
def test_output_times_too_close_for_cvode_are_refused_up_front(time, key):
    with pytest.raises(bcre_mol.ConfigError, match=rf"^{key}\b.*too close"):
        bcre_mol.simulate({"grid": {"cells": 5}, "time": time})


def test_a_time_dependent_source_not_finite_at_the_start_is_refused_up_front(tmp_path,
                                                                            capsys):
    code = main(["run", "-o", str(tmp_path / "s.nc"), "--quiet", *FAST,
                 "--set", "source.R='1 / t'"])
    line = _one_line(capsys)
    assert code == 2 and line.startswith("bcre-mol: error: source.R: not finite") and "t = 0" in line
    assert list(tmp_path.iterdir()) == []


_FAIL_AT_ONCE = """\
import gc, sys
import numpy as np, scipy.sparse as sp
from bcre_mol.integrators.cvode import integrate
def rhs(t, y, yp):
    raise ValueError("no")
for jac in (None, lambda t, y, JJ: JJ.fill(-1.0)):
    res = integrate(rhs, np.ones(3), [0.0, 1.0], linear_solver="sparse",
                    pattern=sp.identity(3, format="csc"), jac=jac)
    print(res.status, res.steps)
    del res
    gc.collect()
def interrupted(t, y, yp):
    raise KeyboardInterrupt
try:
    integrate(interrupted, np.ones(3), [0.0, 1.0], linear_solver="sparse",
              pattern=sp.identity(3, format="csc"))
except KeyboardInterrupt:
    gc.collect()
    print("interrupted")
print("survived")
"""


def test_the_sparse_solver_failing_before_its_first_step_does_not_abort_the_process():
    """scikit-sundae 1.2 corrupted the heap freeing a SuperLU_MT solver that was never
    set up ('free(): invalid pointer', the process aborted); the driver now sets it up."""
    import subprocess
    import sys
    res = subprocess.run([sys.executable, "-c", _FAIL_AT_ONCE], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr[-500:]
    assert res.stdout.split("\n")[:4] == ["failed 0", "failed 0", "interrupted", "survived"]


def test_a_title_with_a_nul_character_is_refused():
    """netCDF cut the title attribute at the NUL: the file's title differed from its config."""
    with pytest.raises(bcre_mol.ConfigError, match=r"^title = .*NUL"):
        bcre_mol.load_config({"title": "a\x00b"})
