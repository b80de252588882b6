"""Uniform one-dimensional finite-volume grid."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class UniformGrid:
    """``cells`` equal cells on ``[x_min, x_max]``.

    ``centres[i] = x_min + (i + 1/2) dx`` and ``edges[f] = x_min + f dx`` for
    ``f = 0 .. cells``; face ``f`` separates cells ``f - 1`` and ``f``.
    """

    x_min: float
    x_max: float
    cells: int
    dx: float = field(init=False)
    centres: np.ndarray = field(init=False, repr=False)
    edges: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.cells < 1 or not self.x_max > self.x_min:
            raise ValueError("need cells >= 1 and x_max > x_min")
        dx = (self.x_max - self.x_min) / self.cells
        edges = self.x_min + dx * np.arange(self.cells + 1)
        edges[-1] = self.x_max
        object.__setattr__(self, "dx", dx)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "centres", 0.5 * (edges[:-1] + edges[1:]))

    @property
    def length(self) -> float:
        return self.x_max - self.x_min
