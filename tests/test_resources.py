"""Refusing up front: the memory estimate against measured peaks, the refusal of runs that
cannot fit, and output paths that cannot be written."""
import itertools
import subprocess
import sys
import tracemalloc

import pytest

import bcre_mol
from bcre_mol.cli import main
from bcre_mol.errors import ConfigError
from bcre_mol.pipeline.problem import build_problem
from bcre_mol.pipeline.resources import MEMORY_FRACTION, available_memory, check_writable
from bcre_mol.pipeline.variants import check_memory, estimate_memory
from bcre_mol.pipeline.control import RunControl
from bcre_mol.pipeline.runner import write_result
from bcre_mol.pipeline.runner import solve


def _config(cells, outputs, linear_solver, periodic=False):
    over = {"grid.cells": cells, "time.t_end": 0.002, "time.outputs": outputs,
            "solver.linear_solver": linear_solver}
    if periodic:
        over.update({"boundary.left": "periodic", "boundary.right": "periodic"})
    return bcre_mol.load_config(None).with_overrides(over)


def _run_with_checkpoints(cfg, folder):
    """The run as ``bcre-mol run`` does it, with checkpoints every few steps (the worst
    case: a Dataset built while the solver lives), then the final write."""
    problem = build_problem(cfg)
    ticks = itertools.count()
    control = RunControl(lambda r: write_result(problem, r, folder / "ck.nc"), every=1.0,
                         clock=lambda: float(next(ticks)))
    with control:
        result = solve(problem, None, control.monitor)
    write_result(problem, result, folder / "out.nc")
    assert result.status == "ok" and control.checkpoints >= 1
    return result


@pytest.mark.parametrize("cells,outputs,linear_solver,periodic", [
    (20_000, 21, "band", False),
    (20_000, 2, "sparse", False),
    (5_000, 41, "gmres", True),
])
def test_numpy_part_of_the_estimate_matches_the_tracemalloc_peak(
        tmp_path, cells, outputs, linear_solver, periodic):
    cfg = _config(cells, outputs, linear_solver, periodic)
    est = estimate_memory(cfg)
    solve(build_problem(cfg.with_overrides({"grid.cells": 50})))   # imports, caches
    tracemalloc.start()
    try:
        _run_with_checkpoints(cfg, tmp_path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # measured 1.0 - 1.2 (the estimate rounds its parts up): 0.8 - 1.5 leaves room for
    # other numpy/xarray versions without letting a missing part (>= 20%) through
    assert 0.8 * peak <= est.traced <= 1.5 * peak, (est.traced, peak, est.numpy_parts)


_RSS = """\
import itertools, sys, pathlib
import bcre_mol, sksundae.cvode, scipy.sparse.linalg
from bcre_mol.pipeline.problem import build_problem
from bcre_mol.pipeline.runner import solve
from bcre_mol.pipeline.variants import estimate_memory
from bcre_mol.pipeline.control import RunControl
from bcre_mol.pipeline.runner import write_result
def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024
cells, solver, folder = int(sys.argv[1]), sys.argv[2], pathlib.Path(sys.argv[3])
cfg = bcre_mol.load_config(None).with_overrides({"grid.cells": cells, "time.t_end": 0.002,
    "time.outputs": 3, "solver.linear_solver": solver})
est = estimate_memory(cfg)
solve(build_problem(cfg.with_overrides({"grid.cells": 50})))
base = status("VmRSS")
problem = build_problem(cfg)
ticks = itertools.count()
control = RunControl(lambda r: write_result(problem, r, folder / "ck.nc"), every=1.0,
                     clock=lambda: float(next(ticks)))
with control:
    result = solve(problem, None, control.monitor)
write_result(problem, result, folder / "out.nc")
print(est.total, status("VmHWM") - base)
"""


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
@pytest.mark.parametrize("linear_solver", ["band", "sparse"])
def test_whole_estimate_matches_the_resident_memory_of_a_run(tmp_path, linear_solver):
    """SUNDIALS allocates in C (not traced): compare the total with the growth of the
    peak resident memory of a fresh process (10^5 cells: ~100-250 MB)."""
    res = subprocess.run([sys.executable, "-c", _RSS, "100000", linear_solver, str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    est, grown = map(int, res.stdout.split())
    # measured 0.9 (sparse) - 1.05 (band); 0.7 - 1.5 allows for the allocator's slack
    assert 0.7 * grown <= est <= 1.5 * grown, (est, grown)


def test_a_grid_far_too_big_is_refused_with_exit_2_touching_no_memory(tmp_path, monkeypatch,
                                                                      capsys):
    monkeypatch.chdir(tmp_path)
    tracemalloc.start()
    try:
        code = main(["run", "--quiet", "--set", "grid.cells=1000000000000"])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("bcre-mol: error: grid.cells = 1000000000000:")
    assert " TB " in err[0] or " PB " in err[0]
    assert peak < 20 * 2**20            # a state of 10^12 cells is 16 TB: nothing allocated
    assert list(tmp_path.iterdir()) == []


def test_too_many_outputs_name_time_outputs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--quiet", "--set", "time.outputs=10000000000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "time.outputs = 10000000000 (with grid.cells = 400)" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_check_memory_compares_with_the_given_available_memory():
    cfg = _config(10_000, 51, "auto")
    est = estimate_memory(cfg)
    assert est.linear_solver == "band"
    assert check_memory(cfg, (int(est.total / MEMORY_FRACTION) + 1, "test")).total == est.total
    with pytest.raises(ConfigError, match=r"^time\.outputs = 51 .*available \(test\)"):
        check_memory(cfg, (int(est.total_with_outputs(2) / MEMORY_FRACTION) + 1, "test"))
    with pytest.raises(ConfigError, match=r"^grid\.cells = 10000:"):
        check_memory(cfg, (est.total_with_outputs(2) // 2, "test"))


@pytest.mark.parametrize("linear_solver", ["band", "sparse", "gmres"])
def test_estimate_is_linear_in_cells(linear_solver):
    a, b = (estimate_memory(_config(n, 11, linear_solver, linear_solver == "gmres"))
            for n in (10_000, 1_000_000))
    assert b.total / a.total == pytest.approx(100, rel=0.01)   # nothing quadratic


def test_estimate_grows_by_two_states_and_five_fields_per_output():
    a, c = (estimate_memory(_config(10_000, m, "band")) for m in (11, 101))
    per_output = (c.total - a.total) / 90
    assert per_output == pytest.approx(7 * 8 * 10_000, rel=0.01)   # 2 states + 5 fields


def test_available_memory_is_read():
    found = available_memory()
    if sys.platform.startswith("linux"):
        assert found is not None and found[0] > 0 and found[1]


def _under_a_file(folder):
    (folder / "file.txt").write_text("x")
    return folder / "file.txt" / "sub" / "out.nc"


@pytest.mark.parametrize("make,needle", [
    (lambda d: d, "is a folder"),
    (_under_a_file, "file.txt' is a file, not a folder"),
])
def test_unwritable_paths_are_refused_and_nothing_is_left(tmp_path, make, needle):
    path = make(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(ConfigError, match=needle):
        check_writable(path, "-o")
    assert sorted(tmp_path.rglob("*")) == before


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs /proc")
def test_a_folder_where_no_file_can_be_created_is_refused():
    with pytest.raises(ConfigError, match=r"^--plot /proc/x\.png: cannot create this file"):
        check_writable("/proc/x.png", "--plot")


def test_missing_folders_are_fine_and_not_created_by_the_check(tmp_path):
    check_writable(tmp_path / "a" / "b" / "out.nc", "-o")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs /proc")
@pytest.mark.parametrize("argv,needle", [
    (["-o", "/proc/out.nc"], "-o /proc/out.nc"),
    (["--plot", "/proc/out.png"], "--plot /proc/out.png"),
    (["--checkpoint-every", "-5"], "--checkpoint-every"),
    (["--checkpoint-every", "nan"], "--checkpoint-every"),
])
def test_cli_refuses_bad_paths_before_running(tmp_path, monkeypatch, capsys, argv, needle):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert list(tmp_path.iterdir()) == []          # not even the -o file of the run


def test_a_file_name_too_long_is_refused(tmp_path, monkeypatch, capsys):
    """An output name the file system refuses (longer than its 255 bytes) is refused before
    the run, not after it."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--quiet", "-o", f"{'a' * 300}.nc"]) == 2
    line = capsys.readouterr().err.strip()
    assert "\n" not in line and line.startswith("bcre-mol: error: -o aaaa") and "too long" in line
    assert list(tmp_path.iterdir()) == []


def test_the_cgroup_files_are_found_once_and_read_every_time(monkeypatch, tmp_path):
    """Where this process's memory cgroup lives is looked up once; its limit and usage
    are read at every check (they change)."""
    from bcre_mol.pipeline import resources

    limit, used = tmp_path / "memory.max", tmp_path / "memory.current"
    limit.write_text("1000000\n")
    used.write_text("250000\n")
    monkeypatch.setattr(resources, "_cgroup_files", lambda: ((str(limit), str(used)),))
    assert resources._cgroup() == 750000
    used.write_text("400000\n")
    assert resources._cgroup() == 600000
    limit.write_text("max\n")                      # no limit
    assert resources._cgroup() is None
