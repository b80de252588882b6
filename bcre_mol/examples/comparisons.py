"""Running the comparison examples: every variant of :data:`EXAMPLE_VARIANTS`."""
from __future__ import annotations

from typing import Any

from bcre_mol.pipeline.runner import simulate
from bcre_mol.examples import EXAMPLE_VARIANTS, load_example

__all__ = ["run_comparison"]


def run_comparison(name: str, *, cells: int | None = None,
                   t_end: float | None = None) -> dict:
    """Run every variant of the example ``name``: ``{label: Dataset}`` in the order of
    :data:`EXAMPLE_VARIANTS` (the example file first). ``cells`` and ``t_end`` override the
    grid and the end time of every variant. An example without variants gives one entry,
    labelled with its title.
    """
    base = load_example(name)
    variants = EXAMPLE_VARIANTS.get(name, {base.title: {}})
    common: dict[str, Any] = {}
    if cells is not None:
        common["grid.cells"] = cells
    if t_end is not None:
        common["time.t_end"] = t_end
    return {label: simulate(base.with_overrides({**overrides, **common}))
            for label, overrides in variants.items()}
