"""The canvas every picture is drawn on: a matplotlib ``Figure`` on the Agg canvas (no
pyplot, so nothing global changes and no window opens), and its atomic PNG writer."""
from __future__ import annotations

import os
import pathlib

from bcre_mol.io.dataset import atomic_path

__all__ = ["DPI", "new_figure", "save_figure"]

#: the resolution of every saved picture
DPI = 120


def new_figure(width: float, height: float):
    """A figure of ``width x height`` inches, constrained layout, on its own Agg canvas
    (matplotlib is imported on first use, so that importing the package stays fast)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: str | os.PathLike) -> pathlib.Path:
    """Write ``fig`` to ``path`` as a PNG, atomically (a partial file never stands at
    ``path``), and free it; return the path."""
    target = pathlib.Path(path)
    try:
        with atomic_path(target, ".png.tmp") as tmp:
            fig.savefig(tmp, format="png", dpi=DPI)
    finally:
        fig.clear()
    return target
