"""The tutorials run as notebooks: each ``docs/tutorials/*.py`` (jupytext percent format) is
converted to a notebook and executed top to bottom in a fresh kernel of this interpreter,
in a temporary working folder; a cell that raises fails the test.  Each executed notebook
must also show what its prose promises: pictures, the Dataset's rich view, and the numbers
it prints (an observed order, a cone, a segregated deposit) within stated tolerances.

jupytext, nbclient and ipykernel are the ``docs`` extra (``pip install -e '.[docs]'``). They
are imported here at the top; without them every test here *fails* (it does not skip), but
the module is still collected, so that the fast tier, which deselects these tests, runs
without the extra.
"""
from __future__ import annotations

import importlib.util
import json
import pathlib
import re
import sys
import time

import pytest

try:
    import ipykernel  # noqa: F401 - the kernel the notebooks run in
    import jupytext
    import nbclient
except ImportError as exc:          # reported by every test below, as a failure
    MISSING: ImportError | None = exc
else:
    MISSING = None

pytestmark = pytest.mark.slow

TUTORIALS = pathlib.Path(__file__).resolve().parent.parent / "docs" / "tutorials"
NAMES = ["line", "round-table", "silo"]

WIDGET = "application/vnd.jupyter.widget-view+json"


def test_every_tutorial_is_tested():
    assert sorted(p.stem for p in TUTORIALS.glob("*.py")) == sorted(NAMES)


def _kernel_of_this_interpreter(root: pathlib.Path) -> None:
    """A kernelspec ``python3`` that starts this interpreter's ipykernel, first on the
    kernel search path (``JUPYTER_PATH``), whatever else is installed."""
    spec = root / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3", "language": "python"}))


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """``name -> (executed notebook, seconds)``, each notebook run once for the module."""
    if MISSING is not None:
        pytest.fail(f"the tutorials need the docs extra (pip install -e '.[docs]'): "
                    f"{MISSING}", pytrace=False)
    root = tmp_path_factory.mktemp("jupyter")
    _kernel_of_this_interpreter(root)
    mp = pytest.MonkeyPatch()
    mp.setenv("JUPYTER_PATH", str(root))
    before = sorted(p.name for p in TUTORIALS.iterdir())
    out = {}
    try:
        for name in NAMES:
            nb = jupytext.read(TUTORIALS / f"{name}.py")
            work = tmp_path_factory.mktemp(f"run-{name}")
            client = nbclient.NotebookClient(nb, kernel_name="python3", timeout=600,
                                             resources={"metadata": {"path": str(work)}})
            start = time.perf_counter()
            client.execute()          # a cell that raises: CellExecutionError
            out[name] = (nb, time.perf_counter() - start, work)
    finally:
        mp.undo()
    # nothing is written beside the tutorials
    assert sorted(p.name for p in TUTORIALS.iterdir()) == before
    return out


def _outputs(nb, kind=None):
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        for output in cell.get("outputs", []):
            if kind is None or output.get("output_type") == kind:
                yield cell, output


def _text(nb) -> str:
    """Everything the notebook printed on stdout."""
    return "".join(o.get("text", "") for _, o in _outputs(nb, "stream")
                   if o.get("name") == "stdout")


def _number(nb, pattern: str) -> list[float]:
    match = re.search(pattern, _text(nb))
    assert match, f"no line matching {pattern!r} in the output:\n{_text(nb)}"
    return [float(g) for g in match.groups()]


@pytest.mark.parametrize("name", NAMES)
def test_runs_with_pictures_and_the_dataset_view(executed, name):
    nb, seconds, work = executed[name]
    pngs = [o for _, o in _outputs(nb) if "image/png" in o.get("data", {})]
    assert len(pngs) >= 2, f"{name}: {len(pngs)} inline pictures"
    shown = [c for c in nb.cells if c.cell_type == "code"
             and c.source.strip().splitlines()[-1:] == ["ds"]]
    assert shown, f"{name}: no cell ends with the Dataset"
    for cell in shown:
        assert any("text/html" in o.get("data", {}) and "xarray" in o["data"]["text/html"]
                   for o in cell.outputs), f"{name}: the Dataset has no rich (HTML) view"
    errors = [o for _, o in _outputs(nb, "error")]
    assert not errors
    assert not any("Traceback" in o.get("text", "") for _, o in _outputs(nb, "stream"))
    # each runs in well under a minute once the kernels are compiled; a generous bound
    # here, since a cold cache compiles them first
    assert seconds < 600


def test_line_convergence_order(executed):
    nb = executed["line"][0]
    # the smooth bump of fig. 3 on MUSCL: second order (measured 2.21 against the finest
    # grid, a reference that biases the order upwards)
    (p,) = _number(nb, r"observed order of R in L1 [^:]*: ([0-9.]+)")
    assert 1.6 <= p <= 2.8
    # the figures' own numbers (the examples' comments): the front of beta = 2 is
    # downhill, that of beta = -1 uphill, and the slope law holds the grains at the barrier
    down, up = _number(nb, r"beta = 2: downhill ([0-9.]+), uphill ([0-9.]+)")
    assert down > 10 * up
    down, up = _number(nb, r"beta = -1: downhill ([0-9.]+), uphill ([0-9.]+)")
    assert up > 5 * down
    (held,) = _number(nb, r"slope law, v_s = 0.05: ([0-9.]+)")
    (gone,) = _number(nb, r"slope-independent: ([0-9.]+)")
    assert held > 0.3 and gone < 0.01


def test_round_table_cone_and_mass_balance(executed):
    nb = executed["round-table"][0]
    mean, worst = _number(nb, r"\|S - cone\| over the table: mean ([0-9.e+-]+), "
                              r"max ([0-9.e+-]+)")
    assert mean < 5e-3 and worst < 5e-2        # docs/model.md: mean 2.3e-3 on 48^2 cells
    (balance,) = _number(nb, r"largest \|mass_error\|: ([0-9.e+-]+)")
    assert balance < 1e-8


def test_round_table_progress_bar(executed):
    """The run's bar (tqdm.auto) is a widget in the kernel when ipywidgets is there, the
    text bar on stderr (after tqdm's warning) when it is not."""
    nb = executed["round-table"][0]
    cell = next(c for c in nb.cells if c.cell_type == "code" and "progress=True" in c.source)
    kinds = list(cell.outputs)
    if importlib.util.find_spec("ipywidgets") is not None:
        assert any(WIDGET in o.get("data", {}) for o in kinds)
    else:
        stderr = "".join(o.get("text", "") for o in kinds if o.get("name") == "stderr")
        assert "t=20/20" in stderr


def test_silo_segregates(executed):
    nb = executed["silo"][0]
    # silo-segregation's comment: 2 % of species 1 at the pouring point, 87 % at the far end
    pour, wall = _number(nb, r"species 1 in the last deposit: ([0-9]+)% at the pouring "
                             r"point, ([0-9]+)% at the far wall")
    assert pour < 10 and wall > 75
    for a in ("1", "2"):
        poured, held, error = _number(nb, rf"species {a}: poured ([0-9.]+), in the silo "
                                          rf"([0-9.]+), largest \|mass_error_{a}\| "
                                          rf"([0-9.e+-]+)")
        assert poured == pytest.approx(1.0) and abs(poured - held) < 1e-6 and error < 1e-8
