"""The figures are written as non-empty PNG files, atomically."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import xarray as xr

from bcre_mol.io.dataset import build_dataset
from bcre_mol.plotting.figures import plot_comparison, plot_dataset

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def synthetic(*, shift: float = 0.0, m: int = 5, t_end: float = 2.0, title: str = "synthetic",
              status: str = "success") -> xr.Dataset:
    n = 20
    x_edges = np.linspace(0.0, 10.0, n + 1)
    x = 0.5 * (x_edges[1:] + x_edges[:-1])
    t = np.linspace(0.0, t_end, m)
    R = 0.3 * np.exp(-(((x[None, :] - 2.0 - shift - t[:, None]) / 0.8) ** 2))
    S = 0.55 * (10.0 - x)[None, :] + 0.0 * t[:, None]
    zeros = np.zeros(m)
    return build_dataset(
        x=x, x_edges=x_edges, t=t, R=R, S=S, v=np.ones((m, n)), exchange=np.zeros((m, n)),
        inflow=zeros, outflow=zeros, source=zeros, rho_s=1.0, rho_r=1.0, dx=0.5,
        attrs={"title": title, "status": status},
    )


def assert_png(path, folder):
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 1000
    assert [p.name for p in folder.iterdir()] == [path.name]


@pytest.mark.parametrize("times", [1, 4, 10])
def test_plot_dataset(tmp_path, times):
    out = plot_dataset(synthetic(), tmp_path / "figs" / "run.png", times=times)
    assert out == tmp_path / "figs" / "run.png"
    assert_png(out, tmp_path / "figs")


def test_plot_dataset_failed_run_single_time(tmp_path):
    out = plot_dataset(synthetic(m=1, status="failed"), tmp_path / "run.png")
    assert_png(out, tmp_path)


def test_plot_dataset_leaves_pyplot_alone(tmp_path):
    plot_dataset(synthetic(), tmp_path / "run.png")
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


def test_plot_overwrites_and_keeps_old_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "run.png"
    plot_dataset(synthetic(), path)
    before = path.read_bytes()
    from matplotlib.figure import Figure

    def broken(self, fname, **kwargs):
        with open(fname, "wb") as f:
            f.write(b"half")
        raise RuntimeError("renderer broke")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="renderer broke"):
        plot_dataset(synthetic(shift=1.0), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.png"]


def test_plot_comparison(tmp_path):
    datasets = {"alpha = 0": synthetic(), "alpha = -0.5": synthetic(shift=1.0),
                "beta = 1": synthetic(shift=2.0, t_end=3.0, m=7), "v_s = 0.1": synthetic()}
    out = plot_comparison(datasets, tmp_path / "cmp.png", title="figure 3")
    assert_png(out, tmp_path)
    out = plot_comparison(dict(list(datasets.items())[:2]), tmp_path / "cmp.png", time=1.0)
    assert_png(out, tmp_path)


def test_plot_comparison_empty(tmp_path):
    with pytest.raises(ValueError, match="no datasets"):
        plot_comparison({}, tmp_path / "cmp.png")
