"""The observed temporal order of every ``solver.method`` (bcre_mol.validation.temporal),
and its section of the validation report.

The tolerances are the module's (:data:`bcre_mol.validation.temporal.TOLERANCE`, its
docstring says why): a fixed-step ladder (erk, ssp) within 0.3 below and 1.0 above the
design order; a tolerance ladder at a fixed order cap (bdf 2 and 5, adams 4) within 0.5
below and 2.0 above.  Measured (Python 3.12): erk 5.77, ssp 2.98, bdf2 2.04, bdf5 5.54,
adams4 5.13.  A method one order low fails the lower bound of each; on Python 3.11 the
ARKODE ladders are reported as skipped.
"""
from __future__ import annotations

import pytest

from bcre_mol.integrators import arkode
from bcre_mol.validation.report import build_report
from bcre_mol.validation.temporal import TOLERANCE, temporal_orders

pytestmark = pytest.mark.slow          # about 5-20 s on the shared cores


def test_each_method_reaches_its_design_order():
    results = temporal_orders()
    assert {r.method for r in results} == {"erk", "ssp", "bdf", "adams"}
    for r in results:
        if r.skipped:
            assert not arkode.available() and r.method in arkode.METHODS
            continue
        below, above = TOLERANCE[r.kind]
        assert r.design - below <= r.observed <= r.design + above, (r.label, r.observed)
        assert r.passed
        # the error falls on every rung: no floor of the reference inside the ladder
        assert all(b < a for a, b in zip(r.errors, r.errors[1:])) or r.kind == "tolerance"


def test_the_report_has_a_section_for_it(tmp_path):
    report = build_report(tmp_path, quick=True, sections=("temporal",))
    assert "## 2b. Time integration: the observed order of each method" in report.markdown
    assert (tmp_path / "temporal-order.png").exists()
    assert report.passed
    assert len(report.rows) == (5 if arkode.available() else 3)
