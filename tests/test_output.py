"""The output Dataset layout, the atomic netCDF writer and the restart reader."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from bcre_mol.io import dataset as output
from bcre_mol.errors import ConfigError
from bcre_mol.io.dataset import build_dataset, last_state, open_dataset, write_netcdf

N, M = 20, 5
RHO_S, RHO_R = 1.6, 0.8


def synthetic(*, leak: float = 0.0, n: int = N, x_max: float = 10.0, **attrs) -> xr.Dataset:
    """A moving gaussian R over a ramp S; inflow/outflow/source chosen so that
    mass_error = leak * t exactly (zero for ``leak = 0``)."""
    x_edges = np.linspace(0.0, x_max, n + 1)
    x = 0.5 * (x_edges[1:] + x_edges[:-1])
    dx = x_edges[1] - x_edges[0]
    t = np.linspace(0.0, 2.0, M)
    R = 0.3 * np.exp(-(((x[None, :] - 2.0 - t[:, None]) / 0.8) ** 2))
    S = 0.55 * (x_max - x)[None, :] * (1.0 + 0.01 * t[:, None])
    mass = np.sum(R + S, axis=1) * dx
    change = mass - mass[0]
    inflow, outflow = 0.5 * t, 0.2 * t
    source = change - inflow + outflow - leak * t
    return build_dataset(
        x=x, x_edges=x_edges, t=t, R=R, S=S,
        v=np.ones((M, n)), exchange=np.gradient(S, t, axis=0),
        inflow=inflow, outflow=outflow, source=source,
        rho_s=RHO_S, rho_r=RHO_R, dx=dx,
        attrs={"title": "synthetic", "config": 'title = "synthetic"\n', "status": "success",
               "message": None, "steps": np.int64(12), "rhs_evals": 40, "jac_evals": 3,
               "wall_time_s": 0.25, "converged": True, **attrs},
    )


def test_layout():
    ds = synthetic()
    assert set(ds.data_vars) == {"R", "S", "h", "rolling_height", "v", "exchange",
                                 "mass", "inflow", "outflow", "source", "mass_error"}
    assert set(ds.coords) == {"t", "x", "x_edges"}
    assert dict(ds.sizes) == {"t": M, "x": N, "x_face": N + 1}
    for name in ("R", "S", "h", "rolling_height", "v", "exchange"):
        assert ds[name].dims == ("t", "x")
    for name in ("mass", "inflow", "outflow", "source", "mass_error"):
        assert ds[name].dims == ("t",)
        assert ds[name].attrs["description"]
    assert ds["x_edges"].dims == ("x_face",)
    for name in ds.variables:
        assert ds[name].attrs["units"] == "1"
        assert ds[name].attrs["long_name"]


def test_derived_fields():
    ds = synthetic()
    np.testing.assert_allclose(ds["h"], ds["S"] / RHO_S, rtol=0, atol=0)
    np.testing.assert_allclose(ds["rolling_height"], ds["R"] / RHO_R, rtol=0, atol=0)
    dx = float(ds["x_edges"][1] - ds["x_edges"][0])
    np.testing.assert_allclose(ds["mass"], (ds["R"] + ds["S"]).sum("x") * dx, rtol=1e-14)


def test_mass_error_formula():
    np.testing.assert_allclose(synthetic()["mass_error"], 0.0, atol=1e-12)
    ds = synthetic(leak=1e-3)
    np.testing.assert_allclose(ds["mass_error"], 1e-3 * ds["t"], rtol=1e-9, atol=1e-12)
    expected = ds["mass"] - ds["mass"][0] - ds["inflow"] + ds["outflow"] - ds["source"]
    np.testing.assert_array_equal(ds["mass_error"], expected)


def test_attrs():
    ds = synthetic()
    assert ds.attrs["Conventions"] == "CF-1.10"
    for key in ("bcre_mol", "sksundae", "numpy"):
        assert isinstance(ds.attrs[key], str) and ds.attrs[key]
    assert ds.attrs["numpy"] == np.__version__
    assert ds.attrs["title"] == "synthetic"
    assert ds.attrs["converged"] == 1 and type(ds.attrs["converged"]) is int
    assert ds.attrs["message"] == ""
    assert ds.attrs["steps"] == 12 and type(ds.attrs["steps"]) is int
    assert all(isinstance(v, (str, int, float)) for v in ds.attrs.values())


def test_bad_shapes():
    ds = synthetic()
    with pytest.raises(ValueError, match="R has shape"):
        build_dataset(x=ds.x.values, x_edges=ds.x_edges.values, t=ds.t.values,
                      R=ds.R.values[:, :-1], S=ds.S.values, v=ds.v.values,
                      exchange=ds.exchange.values, inflow=ds.inflow.values,
                      outflow=ds.outflow.values, source=ds.source.values,
                      rho_s=1.0, rho_r=1.0, dx=0.5, attrs={})


def test_round_trip(tmp_path):
    ds = synthetic()
    path = write_netcdf(ds, tmp_path / "new" / "run.nc")
    assert path == tmp_path / "new" / "run.nc" and path.is_file()
    assert [p.name for p in path.parent.iterdir()] == ["run.nc"]
    back = open_dataset(path)
    xr.testing.assert_identical(back, ds)
    # the file is closed: it can be overwritten by a second run
    write_netcdf(synthetic(leak=1e-3), path)
    xr.testing.assert_allclose(open_dataset(path), synthetic(leak=1e-3))


def test_atomic_write_failure_leaves_target(tmp_path, monkeypatch):
    path = tmp_path / "run.nc"
    write_netcdf(synthetic(), path)
    before = path.read_bytes()

    real = output.to_netcdf4

    def half_written(ds, target):
        real(ds.isel(t=slice(0, 1)), target)
        raise OSError("disk full")

    monkeypatch.setattr(output, "to_netcdf4", half_written)
    with pytest.raises(OSError, match="disk full"):
        write_netcdf(synthetic(leak=1.0), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.nc"]


def test_atomic_path_interrupt(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with output.atomic_path(target, ".tmp") as tmp:
            tmp.write_text("new, half")
            raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_last_state(tmp_path):
    ds = synthetic()
    path = write_netcdf(ds, tmp_path / "run.nc")
    t, R, S = last_state(path, x_expected=ds["x"].values.copy())
    assert t == pytest.approx(2.0) and isinstance(t, float)
    np.testing.assert_array_equal(R, ds["R"].values[-1])
    np.testing.assert_array_equal(S, ds["S"].values[-1])
    t2, R2, _ = last_state(path)
    assert t2 == t and np.array_equal(R2, R)


def test_last_state_missing(tmp_path):
    with pytest.raises(ConfigError, match="initial.from") as info:
        last_state(tmp_path / "nope.nc")
    assert "nope.nc" in str(info.value) and "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_last_state_unreadable(tmp_path):
    path = tmp_path / "junk.nc"
    path.write_text("this is not netCDF\n")
    with pytest.raises(ConfigError, match="initial.from") as info:
        last_state(path)
    assert "\n" not in str(info.value)


def test_last_state_not_bcre_mol(tmp_path):
    path = tmp_path / "other.nc"
    xr.Dataset({"T": ("time", np.arange(3.0))}).to_netcdf(path)
    with pytest.raises(ConfigError, match="initial.from.*not a bcre-mol"):
        last_state(path)


@pytest.mark.parametrize("n, x_max", [(N + 1, 10.0), (N, 10.5)])
def test_last_state_other_grid(tmp_path, n, x_max):
    path = write_netcdf(synthetic(), tmp_path / "run.nc")
    x_edges = np.linspace(0.0, x_max, n + 1)
    x_expected = 0.5 * (x_edges[1:] + x_edges[:-1])
    with pytest.raises(ConfigError, match="initial.from.*another grid") as info:
        last_state(path, x_expected=x_expected)
    message = str(info.value)
    assert f"{N} cells" in message and f"{n} cells" in message and "\n" not in message


def test_last_state_grid_tolerance(tmp_path):
    ds = synthetic()
    path = write_netcdf(ds, tmp_path / "run.nc")
    x = ds["x"].values
    last_state(path, x_expected=x + 1e-14)
    with pytest.raises(ConfigError, match="another grid"):
        last_state(path, x_expected=x + 1e-9)


def _xarray_file(ds: xr.Dataset, path) -> bytes:
    ds.to_netcdf(path, mode="w", format="NETCDF4", engine="netcdf4",
                 encoding={name: {"_FillValue": None} for name in ds.variables})
    return path.read_bytes()


@pytest.mark.parametrize("name", ["result", "ints and float32", "loose coordinate",
                                  "coordinate on a data dimension", "bool", "empty"])
def test_the_file_is_the_one_xarray_writes(tmp_path, name):
    """The writer gives the bytes xarray's to_netcdf gives (the same netCDF calls in the
    same order), whether it writes the Dataset itself or hands it to xarray."""
    ds = {
        "result": lambda: synthetic(),
        "ints and float32": lambda: xr.Dataset(
            {"a": ("q", np.arange(4)), "b": (("q", "r"), np.ones((4, 2), np.float32),
                                             {"note": "é ü"})},
            attrs={"n": 3, "f": 1.5, "s": "x"}),
        "loose coordinate": lambda: xr.Dataset(
            {"a": ("q", np.arange(4.0))}, coords={"q": np.arange(4.0), "e": ("w", [1.0])}),
        "coordinate on a data dimension": lambda: xr.Dataset(
            {"a": ("q", np.arange(4.0))}, coords={"w": ("q", np.arange(4.0) * 2)}),
        "bool": lambda: xr.Dataset({"a": ("q", np.array([True, False]))}),
        "empty": lambda: xr.Dataset(),
    }[name]()
    output.to_netcdf4(ds, tmp_path / "new.nc")
    assert (tmp_path / "new.nc").read_bytes() == _xarray_file(ds, tmp_path / "xarray.nc")


def test_results_are_written_without_xarray_s_writer(tmp_path, monkeypatch):
    """A result goes to the file directly (xarray's writer asks dask for its scheduler,
    which imports dask.array and distributed); a Dataset it does not cover goes through
    xarray."""
    calls = []
    real = xr.Dataset.to_netcdf
    monkeypatch.setattr(xr.Dataset, "to_netcdf",
                        lambda self, *a, **k: calls.append(1) or real(self, *a, **k))
    write_netcdf(synthetic(), tmp_path / "a.nc")
    assert calls == []
    write_netcdf(xr.Dataset({"a": ("q", np.array([True, False]))}), tmp_path / "b.nc")
    assert calls == [1]


def test_versions_are_read_once(monkeypatch):
    """The versions in the attributes come from a per-process cache, not from the
    installed metadata at every Dataset."""
    output.versions()
    monkeypatch.setattr(output.importlib.metadata, "version",
                        lambda name: (_ for _ in ()).throw(AssertionError(name)))
    ds = synthetic()
    assert ds.attrs["bcre_mol"] == output.versions()["bcre_mol"]


_WRITE_A_RESULT = """
import sys
import bcre_mol
from bcre_mol.pipeline.runner import solve, write_result
from bcre_mol.pipeline.problem import build_problem
cfg = bcre_mol.load_config(None).with_overrides(
    {"grid.cells": 20, "time.t_end": 0.05, "time.outputs": 3})
problem = build_problem(cfg)
write_result(problem, solve(problem), sys.argv[1])
print(" ".join(m for m in ("dask.array", "distributed") if m in sys.modules))
"""


def test_a_result_is_built_and_written_without_dask_arrays_or_distributed(tmp_path):
    """Only the studies need dask.array and distributed: building and writing a result
    imports neither (a fresh process; they cost 0.4 s of a cold start)."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _WRITE_A_RESULT, str(tmp_path / "r.nc")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == ""
    assert (tmp_path / "r.nc").is_file()
