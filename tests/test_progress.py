"""The progress bars (tqdm.auto): outside a Jupyter kernel they are tqdm's text bar on
stderr, over the simulated time and the steps for a run, over the members for a study
(in a kernel they are a widget: tests/test_notebooks.py)."""
from __future__ import annotations

import tqdm
import tqdm.notebook

import bcre_mol
from bcre_mol.pipeline.control import ProgressBar
from bcre_mol.studies.engine import _progress_bar


def test_a_run_draws_the_text_bar_on_stderr(capsys):
    bcre_mol.simulate("avalanche", overrides={"grid.cells": 50, "time.t_end": 1.0},
                      progress=True)
    err = capsys.readouterr().err
    assert "t=1/1" in err and "100%" in err and "steps=" in err


def test_the_bars_are_text_bars_outside_a_kernel(capsys):
    run = ProgressBar(0.0, 2.0)
    study = _progress_bar(3, "sweep", True)
    try:
        for bar in (run.bar, study):
            assert isinstance(bar, tqdm.tqdm)
            assert not isinstance(bar, tqdm.notebook.tqdm)
    finally:
        run.close()
        study.close()
    err = capsys.readouterr().err
    assert "t=0/2" in err and "0/3" in err
    assert _progress_bar(3, "sweep", False) is None
