"""The protocol every semi-discrete system speaks: a line, a surface and a mixture alike.

A variant's state is a :class:`discretisation.StateLayout`: its fields interleaved cell by
cell, then a few scalar states (the cumulative masses of the mass balance).  The static
phases are stored as their change since the start, ``s = S - S_ref`` (the reference is the
initial static phase, :meth:`ModelSystem.set_reference`), so that CVODE's error weights
hold the pile where it has not moved to ``atol``.  What a consumer of a result (the
Dataset, the plots, the studies, the cross-checks, a restart) needs it reads through this
protocol only, by name:

========================  ===============================================================
``layout``                the fields and extras of the state (``StateLayout``)
``cell_shape``            ``(n,)`` on a line, ``(ny, nx)`` on a surface
``field_names``           the physical fields, in the state's order (``S`` for ``s`` ...)
``fields(y)``             ``{name: array}`` of a state, or of states in the rows of ``y``
                          (arrays of shape ``(..., *cell_shape)``)
``pack(fields, masses)``  the state of the physical fields and the cumulative masses
``set_reference(fields)``  the static phases the state's changes are measured from
``diagnostics(y)``        ``{name: array}`` at the cell centres (velocities, exchanges)
``mass_states(Y)``        ``{name: value}`` of the cumulative masses (:data:`EXTRAS` of
                          each variant)
``nonnegative()``         the state indices kept ``>= 0`` (the rolling phases)
``rhs``, ``jacobian``,    the right-hand side, the analytic Jacobian into the data of the
``assembler``             assembler's fixed pattern
``warm_up()``             load (or compile) the kernels before the clock starts
========================  ===============================================================

A variant declares :attr:`ModelSystem.STATIC` (stored field -> physical field),
:attr:`ModelSystem.DIAGNOSTICS` and :attr:`ModelSystem.NONNEGATIVE`, and implements
:meth:`ModelSystem.reference` (a view of a static reference) and
:meth:`ModelSystem.diagnose` (its compiled diagnostics of one state).
"""
from __future__ import annotations

import functools
from collections.abc import Callable, Mapping

import numpy as np
import scipy.sparse as sp

from bcre_mol.discretisation import StateLayout

__all__ = ["ModelSystem", "read_only"]


def read_only(y: np.ndarray) -> np.ndarray:
    """``y``, or a read-only view of it: the states the kernels see are read-only (as
    CVODE's are), so that a kernel compiled for one is the kernel every call uses."""
    if not y.flags.writeable:
        return y
    view = y.view()
    view.flags.writeable = False
    return view


class ModelSystem:
    """The protocol of a semi-discrete system (module doc), with what every variant shares:
    the cheapest callback for CVODE, ``f(t, y)`` as a function, the named fields and
    masses of a state.

    A system whose ``_dynamic`` list of time-dependent sources is empty hands CVODE the
    bare kernel call (:meth:`kernel_call`); any other system hands its :meth:`rhs`."""

    #: stored field -> the physical field it is the change of (``S = S_ref + s``)
    STATIC: Mapping[str, str] = {}
    #: the names of :meth:`diagnostics`, in the order :meth:`diagnose` fills them
    DIAGNOSTICS: tuple[str, ...] = ()
    #: the stored fields kept ``>= 0`` (CVODE's inequality constraints)
    NONNEGATIVE: tuple[str, ...] = ()

    layout: StateLayout
    cell_shape: tuple[int, ...]
    size: int
    n: int
    _dynamic: list = []
    _rhs_k = None

    # ------------------------------------------------------------ to implement
    def reference(self, stored: str) -> np.ndarray:
        """The reference of the stored static field ``stored`` (a flat view over the cells
        that the kernels read)."""
        raise NotImplementedError

    def diagnose(self, y: np.ndarray, *out: np.ndarray) -> None:
        """Fill ``out`` (flat over the cells, in the order of :attr:`DIAGNOSTICS`) with
        the diagnostics of one state ``y``."""
        raise NotImplementedError

    def _source_view(self, key) -> np.ndarray:
        """The flat view over the cells, in the kernels' work array, of the source ``key``
        (the keys a variant gives :meth:`set_sources`)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ sources
    def set_sources(self, sources) -> None:
        """Write the sources ``[(key, fn), ...]`` (``fn(t)``: the source over the cells at
        time ``t``, or ``None``: no such source) at ``t = 0`` into the kernels' work array,
        and keep those that depend on time: :meth:`rhs` rewrites them at every call.  A
        source marked ``constant`` (a ``constant`` attribute that is true) is written
        once, and then CVODE is handed the bare kernel (:meth:`rhs_function`)."""
        sources = [(key, fn) for key, fn in sources if fn is not None]
        self._dynamic = [(key, fn) for key, fn in sources if not getattr(fn, "constant", False)]
        for key, fn in sources:
            self._source_view(key)[:] = np.asarray(fn(0.0), float).ravel()

    def rhs(self, t: float, y: np.ndarray, ydot: np.ndarray) -> None:
        """Write ``f(t, y)`` into ``ydot`` (in place, no allocation): the time-dependent
        sources at ``t``, then one compiled pass (:meth:`kernel_call`) over a read-only
        ``y`` (:func:`read_only`: the type CVODE's states have)."""
        for key, fn in self._dynamic:
            self._source_view(key)[:] = np.asarray(fn(t), float).ravel()
        self._kernel(float(t), read_only(y), ydot)

    @functools.cached_property
    def _kernel(self) -> Callable[[float, np.ndarray, np.ndarray], None]:
        return self.kernel_call()

    # ------------------------------------------------------------------ fields
    @property
    def field_names(self) -> tuple[str, ...]:
        """The physical fields of a state, in the state's order."""
        return tuple(self.STATIC.get(name, name) for name in self.layout.fields)

    def fields(self, y: np.ndarray) -> dict[str, np.ndarray]:
        """``{name: field}`` of a state, or of states in the rows of ``y``; each of shape
        ``(..., *cell_shape)``.  A stored field is a view of ``y``; a static phase
        ``S = S_ref + s`` a new array."""
        lay, out = self.layout, {}
        lead = np.shape(y)[:-1]
        for name in lay.fields:
            value = lay.field(y, name)
            if name in self.STATIC:
                value = value + self.reference(name)
            out[self.STATIC.get(name, name)] = value.reshape(lead + self.cell_shape)
        return out

    def pack(self, fields: Mapping[str, np.ndarray],
             masses: Mapping[str, float] | None = None) -> np.ndarray:
        """The state of the physical ``fields`` (every one of :attr:`field_names`, flat or
        of :attr:`cell_shape`) and the cumulative ``masses`` (names of the layout's
        extras, default zero)."""
        lay = self.layout
        y = np.zeros(self.size)
        for name in lay.fields:
            value = np.asarray(fields[self.STATIC.get(name, name)], float).ravel()
            lay.field(y, name)[:] = (value - self.reference(name) if name in self.STATIC
                                     else value)
        for name, value in (masses or {}).items():
            y[lay.extra_index(name)] = value
        return y

    def set_reference(self, fields: Mapping[str, np.ndarray]) -> None:
        """Make the static phases of ``fields`` (the initial state) the references of the
        state's changes; the other fields are not read."""
        for name, physical in self.STATIC.items():
            self.reference(name)[:] = np.asarray(fields[physical], float).ravel()

    def mass_states(self, Y: np.ndarray) -> dict[str, np.ndarray]:
        """The cumulative masses (the layout's extras) of a state, or of states in the
        rows of ``Y``."""
        return {name: self.layout.extra(Y, name) for name in self.layout.extras}

    def nonnegative(self) -> np.ndarray:
        """The state indices kept ``>= 0`` (:attr:`NONNEGATIVE`)."""
        return np.concatenate([self.layout.indices(name) for name in self.NONNEGATIVE])

    def diagnostics(self, y: np.ndarray) -> dict[str, np.ndarray]:
        """``{name: field}`` of :attr:`DIAGNOSTICS` at the cell centres, of a state or of
        states in the rows of ``y`` (filled row by row, each of shape ``(..., *cell_shape)``)."""
        y = np.ascontiguousarray(y, dtype=float)
        lead = y.shape[:-1]
        out = [np.empty(lead + (self.n,)) for _ in self.DIAGNOSTICS]
        for k in np.ndindex(*lead):
            self.diagnose(y[k], *(a[k] for a in out))
        return {name: a.reshape(lead + self.cell_shape)
                for name, a in zip(self.DIAGNOSTICS, out)}

    # -------------------------------------------------------------- callbacks
    def kernel_call(self) -> Callable[[float, np.ndarray, np.ndarray], None]:
        """``f(t, y, ydot)`` as one call of the compiled kernel with the system's work
        arrays, the sources as they stand (a variant whose kernel is not
        ``_rhs_k(t, y, ydot, fw, iw)`` overrides this)."""
        kernel, fw, iw = self._rhs_k, self._fw, self._iw

        def rhs(t, y, ydot):
            kernel(t, y, ydot, fw, iw)

        return rhs

    def rhs_function(self) -> Callable[[float, np.ndarray, np.ndarray], None]:
        """The cheapest callback for CVODE: the bare kernel call (:meth:`kernel_call`)
        when no source depends on time, else :meth:`rhs` (which updates them first)."""
        return self.rhs if self._dynamic else self.kernel_call()

    def __call__(self, t, y):
        """``f(t, y)`` as a new array (tests, finite differences)."""
        y = np.ascontiguousarray(y, dtype=float)
        out = np.empty_like(y)
        self.rhs(t, y, out)
        return out

    def jacobian_matrix(self, t: float, y: np.ndarray) -> sp.csc_matrix:
        """The analytic Jacobian (:meth:`jacobian` into the data of the system's
        ``assembler``) as a scipy CSC matrix (tests, preconditioners)."""
        a = self.assembler
        data = np.empty(a.nnz)
        self.jacobian(t, np.ascontiguousarray(y, dtype=float), data)
        return sp.csc_matrix((data, a.indices, a.indptr), shape=(self.size, self.size))

    def pattern(self) -> sp.csc_matrix:
        """The sparsity pattern of :meth:`jacobian` (ones)."""
        return self.assembler.pattern()
