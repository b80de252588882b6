"""Uniform finite-volume grids, as a tuple of axes.

An :class:`Axis` is one coordinate direction cut into equal cells; a grid is the product
of its axes (:attr:`UniformGrid.axes`, one axis ``x`` for a line).  The stencils act
along one axis at a time, so a grid of more axes applies them along each.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Axis:
    """``cells`` equal cells on ``[lo, hi]`` along the coordinate ``name``.

    ``centres[i] = lo + (i + 1/2) dx`` and ``edges[f] = lo + f dx`` for ``f = 0 ..
    cells``; face ``f`` separates cells ``f - 1`` and ``f``.
    """

    name: str
    lo: float
    hi: float
    cells: int
    dx: float = field(init=False)
    centres: np.ndarray = field(init=False, repr=False)
    edges: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.cells < 1 or not self.hi > self.lo:
            raise ValueError(f"axis {self.name}: need cells >= 1 and hi > lo")
        dx = (self.hi - self.lo) / self.cells
        edges = self.lo + dx * np.arange(self.cells + 1)
        edges[-1] = self.hi
        object.__setattr__(self, "dx", dx)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "centres", 0.5 * (edges[:-1] + edges[1:]))

    @property
    def length(self) -> float:
        """``hi - lo``, the axis' length."""
        return self.hi - self.lo


@dataclass(frozen=True)
class UniformGrid:
    """``cells`` equal cells on ``[x_min, x_max]``: a grid of the one axis ``x``
    (``centres``, ``edges`` and ``dx`` are that axis')."""

    x_min: float
    x_max: float
    cells: int
    axes: tuple[Axis, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.cells < 1 or not self.x_max > self.x_min:
            raise ValueError("need cells >= 1 and x_max > x_min")
        object.__setattr__(self, "axes", (Axis("x", self.x_min, self.x_max, self.cells),))

    @property
    def ndim(self) -> int:
        """1: one axis."""
        return len(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """Cells along each axis (the shape of a field's array)."""
        return tuple(axis.cells for axis in self.axes)

    @property
    def dx(self) -> float:
        """The cell width."""
        return self.axes[0].dx

    @property
    def centres(self) -> np.ndarray:
        """The cell centres."""
        return self.axes[0].centres

    @property
    def edges(self) -> np.ndarray:
        """The cell edges (faces), one more than the cells."""
        return self.axes[0].edges

    @property
    def length(self) -> float:
        """The length of the domain."""
        return self.axes[0].length


@dataclass(frozen=True)
class SurfaceGrid:
    """The product of two axes, ``x`` (``nx`` cells) and ``y`` (``ny`` cells): a rectangle
    ``[x_min, x_max] x [y_min, y_max]`` of ``nx * ny`` equal cells.

    ``table`` (optional, shape ``(ny, nx)``, boolean) marks the cells on the table; the
    rest of the rectangle is off it.  Cells are numbered row by row, ``c = j nx + i``
    (``i`` along ``x``, ``j`` along ``y``): the order of the state and of a field's
    ``(ny, nx)`` array.

    ``rim`` (optional, shape ``(2, 2, ny, nx)``) holds where the table's rim crosses the
    lines between the centres of a cell on the table and of a neighbour off it, as
    fractions of the cell width (:func:`~discretisation.cutcells.rim_crossings`:
    ``rim[axis, side, j, i]``, ``nan`` where no rim is crossed); without it the rim lies
    on the faces of the table's cells.  ``fraction`` (optional, ``(ny, nx)``) is the part
    of each cell's area on the table (:func:`~discretisation.cutcells.volume_fractions`),
    without it the cells on the table.
    """

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    nx: int
    ny: int
    table: np.ndarray | None = field(default=None, repr=False, compare=False)
    rim: np.ndarray | None = field(default=None, repr=False, compare=False)
    fraction: np.ndarray | None = field(default=None, repr=False, compare=False)
    axes: tuple[Axis, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        axes = (Axis("x", self.x_min, self.x_max, self.nx),
                Axis("y", self.y_min, self.y_max, self.ny))
        object.__setattr__(self, "axes", axes)
        if self.table is not None:
            table = np.asarray(self.table, dtype=bool)
            if table.shape != (self.ny, self.nx):
                raise ValueError(f"table of shape {table.shape}, expected {(self.ny, self.nx)}")
            object.__setattr__(self, "table", table)
        if self.rim is not None:
            rim = np.asarray(self.rim, dtype=float)
            if self.table is None or rim.shape != (2, 2, self.ny, self.nx):
                raise ValueError(f"rim of shape {rim.shape} needs a table and the shape "
                                 f"{(2, 2, self.ny, self.nx)}")
            object.__setattr__(self, "rim", rim)
        if self.fraction is not None:
            fraction = np.asarray(self.fraction, dtype=float)
            if fraction.shape != (self.ny, self.nx):
                raise ValueError(f"fraction of shape {fraction.shape}, expected "
                                 f"{(self.ny, self.nx)}")
            object.__setattr__(self, "fraction", fraction)

    @property
    def ndim(self) -> int:
        """2: two axes, ``x`` and ``y``."""
        return 2

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``: the shape of a field's array (``y`` first, rows of ``x``)."""
        return (self.ny, self.nx)

    @property
    def cells(self) -> int:
        """``nx * ny``, every cell of the rectangle (on the table or not)."""
        return self.nx * self.ny

    @property
    def dx(self) -> float:
        """The cell width along ``x``."""
        return self.axes[0].dx

    @property
    def dy(self) -> float:
        """The cell width along ``y``."""
        return self.axes[1].dx

    @property
    def area(self) -> float:
        """Area of one cell, ``dx dy``."""
        return self.dx * self.dy

    @property
    def on_table(self) -> np.ndarray:
        """``(ny, nx)`` booleans: the cells on the table (all of them without a table)."""
        if self.table is None:
            return np.ones(self.shape, dtype=bool)
        return self.table

    @property
    def table_fraction(self) -> np.ndarray:
        """``(ny, nx)``: the part of each cell's area on the table (1 inside, 0 off it,
        between on the rim); the cells on the table where no fractions were given."""
        if self.fraction is None:
            return self.on_table.astype(float)
        return self.fraction

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres ``(X, Y)``, each of shape ``(ny, nx)``."""
        return np.meshgrid(self.axes[0].centres, self.axes[1].centres)
