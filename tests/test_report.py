"""``bcre-mol validate``: the plugin sub-command and the quick report."""
import argparse
import re
import sys

import pytest

from bcre_mol.cli import main
from bcre_mol.validation import cli, report
from bcre_mol.validation.manufactured import BOUNDARIES, quick_cases


def test_register_adds_validate():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    cli.register(sub)
    args = parser.parse_args(["validate", "--quick", "-o", "somewhere"])
    assert args.func is cli.run and args.quick and args.output == "somewhere"
    assert not args.cross_check
    assert parser.parse_args(["validate"]).output == cli.DEFAULT_OUTPUT


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    status = main(["validate", "--quick", "--quiet", "-o", str(out)])
    return status, out


def _table_rows(markdown):
    return [line for line in markdown.splitlines()
            if line.startswith("|") and not re.match(r"^\|[-| ]+\|$", line)]


@pytest.mark.slow
def test_quick_report_runs_and_every_row_passes(quick_report):
    status, out = quick_report
    text = (out / "report.md").read_text()
    assert status == 0
    assert "FAIL" not in text
    body = [r for r in _table_rows(text)                               # manufactured table
            if r.split("|")[2].strip() in BOUNDARIES]
    assert len(body) == len(quick_cases())
    assert all(r.rstrip().endswith("| pass |") for r in body)
    assert re.search(r"\*\*All \d+ checks pass\.\*\*", text)


@pytest.mark.slow
def test_quick_report_files(quick_report):
    _, out = quick_report
    pngs = sorted(out.glob("*.png"))
    names = {p.name for p in pngs}
    assert {"convergence-inflow-outflow-first.png", "convergence-inflow-outflow-second.png",
            "convergence-periodic-second.png", "tolerance-sweep.png",
            "mass-balance.png"} <= names
    for p in pngs:
        assert p.stat().st_size < 400_000, p
    text = (out / "report.md").read_text()
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (out / link).exists(), link                 # every image link resolves
    header = (out / "convergence.csv").read_text().splitlines()[0]
    assert header.startswith("exchange,velocity,rolling,boundary,scheme")


def test_failing_row_gives_exit_status_1(tmp_path, monkeypatch):
    def failing(out, quick, log):
        return "## 4. cross-check\n", [report.Row("cross-check", "forced", False)], []

    monkeypatch.setitem(report._BUILDERS, "cross-check", failing)
    assert main(["validate", "--cross-check", "--quiet", "-o", str(tmp_path)]) == 1
    text = (tmp_path / "report.md").read_text()
    assert "FAIL" in text and "forced" in text


def test_a_broken_installation_is_one_line_and_no_report(tmp_path, monkeypatch, capsys):
    """Every section of the report is part of the validation package: if one of its
    modules cannot be imported (a broken installation), ``validate`` says so in one line,
    exit status 1, and writes no report rather than a partial one."""
    monkeypatch.delitem(sys.modules, "bcre_mol.validation.report", raising=False)
    monkeypatch.setitem(sys.modules, "bcre_mol.validation.crosscheck", None)    # import fails
    assert main(["validate", "--cross-check", "--quiet", "-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bcre_mol.validation.crosscheck" in err[0], err
    assert not (tmp_path / "report.md").exists()
