"""The cross-check study (validation/crosscheck.py): its measures, and the quick report
that ``bcre-mol validate --cross-check`` writes."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from bcre_mol.validation import crosscheck
from bcre_mol.validation.crosscheck import norms, observed_orders, restrict


def test_norms_of_a_known_field():
    d = np.full(50, -0.2)
    L1, L2, Linf = norms(d, 2.0 / 50)           # domain length 2
    assert L1 == pytest.approx(0.4) and L2 == pytest.approx(0.2 * np.sqrt(2.0))
    assert Linf == pytest.approx(0.2)


def test_observed_orders():
    h = np.array([0.1, 0.05, 0.025])
    e = np.stack([3.0 * h ** 2, 0.5 * h], axis=-1)
    p = observed_orders(h, e)
    assert np.all(np.isnan(p[0]))
    assert np.allclose(p[1:], [[2.0, 1.0], [2.0, 1.0]])


def test_restrict_takes_block_averages():
    fine = np.arange(12.0)
    assert np.array_equal(restrict(fine, 4), [1.5, 5.5, 9.5])


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("crosscheck")
    return out, crosscheck.cross_check(out, quick=True)


@pytest.mark.slow
def test_quick_report_files_and_verdict(quick):
    out, report = quick
    names = sorted(p.name for p in report.files)
    assert names == ["crosscheck.md", "crosscheck.nc", "crosscheck.png"]
    assert all(p.parent == out and p.stat().st_size > 0 for p in report.files)
    assert (out / "crosscheck.md").read_text() == report.markdown
    assert (out / "crosscheck.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*tmp"))                       # nothing half-written left
    assert report.passed is True and report.passed == all(report.checks.values())
    assert len(report.checks) == 3


@pytest.mark.slow
def test_quick_report_tables(quick):
    _, report = quick
    md = report.markdown
    for heading in ("## 1. Time step", "## 2. Grid", "## 3. Time step", "## Checks"):
        assert heading in md
    header = "| splitting | dt | R L1 | R L2 | R Linf | S L1 | S L2 | S Linf | order R | order S |"
    assert header in md
    st = crosscheck.SETTINGS[True]
    assert md.count("\n| lie |") == len(st["matched_steps"]) + len(st["paper_steps"])
    assert md.count("\n| strang |") == len(st["matched_steps"]) + len(st["paper_steps"])
    for n in st["grid_cells"]:
        assert f"\n| {n} |" in md
    assert "Overall: PASS" in md


@pytest.mark.slow
def test_quick_report_netcdf(quick):
    out, report = quick
    ds = xr.load_dataset(out / "crosscheck.nc")
    assert list(ds.field.values) == ["R", "S"] and list(ds.norm.values) == ["L1", "L2", "Linf"]
    assert list(ds.splitting.values) == ["lie", "strang"]
    assert ds.dt_difference.dims == ("splitting", "dt", "field", "norm")
    assert np.all(np.isfinite(ds.dt_difference.values))
    j = list(ds.norm.values).index("L2")
    assert np.all(ds.dt_order.values[0, 1:, :, j] > 0.8)      # Lie
    assert np.all(ds.dt_order.values[1, 1:, :, j] > 1.7)      # Strang
    assert np.all(ds.grid_order.values[1:, :, j] > 1.7)       # same grid, dx -> 0
    assert ds.attrs["passed"] == 1 and "MC + alamino-prado" in ds.attrs["paper_config"]


@pytest.mark.slow
def test_checks_fail_when_an_order_is_missed(quick):
    _, report = quick
    ds = report.dataset.copy(deep=True)
    ds["dt_order"][1, 1:] = 1.0                     # Strang only first order
    checks = crosscheck._checks(ds)
    failed = [name for name, ok in checks.items() if not ok]
    assert len(failed) == 1 and "strang" in failed[0]
