"""Named slots of a compiled kernel's work arrays.

A kernel takes its settings in one float and one int work array (``fw``, ``iw``): a
header of fixed slots, then arrays whose lengths depend on the grid, each found through
an offset stored in a header slot of ``iw``.  :class:`Slots` declares a header once, as an
ordered list of named slots, and gives each slot's index as a plain ``int``: bound to a
module-level constant, numba compiles it as a constant.  :class:`WorkArrays` fills the
two arrays of a declaration by the names::

    IW = Slots(start=0, slots=(("n", 1), ("o_scratch", 1)))
    FW = Slots(start=0, slots=(("params", 3), ("dx", 1)))
    I_N, I_O_SCRATCH, F_DX = IW["n"], IW["o_scratch"], FW["dx"]

    work = WorkArrays(ints=IW, floats=FW)
    work.set_ints(n=10)
    work.set_floats(params=(1.0, 2.0, 3.0), dx=0.1)
    work.append_floats("o_scratch", 12)       # 12 zeros; iw[I_O_SCRATCH] = their offset
    fw, iw = work.arrays()
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import numpy as np

__all__ = ["Slots", "WorkArrays"]


@dataclass(frozen=True)
class Slots:
    """Consecutive named slots of a work array from index ``start``: ``slots`` is the
    ordered declaration ``((name, length), ...)``, a scalar of length 1.  Slot ``name``
    spans ``self[name] .. self[name] + self.length(name) - 1``; the next free index is
    :attr:`size`."""

    start: int
    slots: tuple[tuple[str, int], ...]
    _index: dict[str, tuple[int, int]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "slots", tuple((name, length) for name, length in self.slots))
        if type(self.start) is not int or self.start < 0:
            raise ValueError(f"start must be an int >= 0, got {self.start!r}")
        index: dict[str, tuple[int, int]] = {}
        pos = self.start
        for name, length in self.slots:
            if not isinstance(name, str) or not name.isidentifier():
                raise ValueError(f"slot name {name!r} is not an identifier")
            if name in index:
                raise ValueError(f"slot {name!r} is declared twice")
            if type(length) is not int or length < 1:
                raise ValueError(f"slot {name!r}: length must be an int >= 1, got {length!r}")
            index[name] = (pos, length)
            pos += length
        object.__setattr__(self, "_index", index)

    def __getitem__(self, name: str) -> int:
        """The index of the first position of slot ``name``."""
        try:
            return self._index[name][0]
        except KeyError:
            raise KeyError(f"no slot {name!r} (declared: {', '.join(self.names)})") from None

    def __contains__(self, name: object) -> bool:
        """Whether a slot ``name`` is declared."""
        return name in self._index

    def __len__(self) -> int:
        """The number of slots (not of positions: see :attr:`size`)."""
        return len(self.slots)

    @property
    def names(self) -> tuple[str, ...]:
        """The slots' names, in the declared order."""
        return tuple(name for name, _ in self.slots)

    def length(self, name: str) -> int:
        """The number of positions of slot ``name``."""
        self[name]                              # the error of an unknown name
        return self._index[name][1]

    @property
    def size(self) -> int:
        """The index after the last slot: the length of a header that starts at 0 and
        ends with these slots."""
        return self.start + sum(length for _, length in self.slots)

    def check_reader(self, name: str, read: Callable[[np.ndarray], Sequence[float]]) -> None:
        """Check that ``read(array)`` returns the values of slot ``name``, every one of
        them and in order: :class:`ValueError` if not.  ``read`` (a compiled function is
        run as plain Python) is called on an array of :attr:`size` whose position ``k``
        holds ``k + 0.25`` (a value no default of a field is likely to equal)."""
        fn = getattr(read, "py_func", read)
        label = getattr(fn, "__name__", repr(fn))
        try:
            got = tuple(float(x) for x in fn(np.arange(self.size, dtype=np.float64) + 0.25))
        except IndexError as exc:
            raise ValueError(f"{label!r} reads beyond the {self.size} slots declared") from exc
        first, length = self[name], self.length(name)
        want = tuple(k + 0.25 for k in range(first, first + length))
        if got != want:
            seen = [int(x) if x - int(x) == 0.25 else f"not an index: {x}" for x in got]
            raise ValueError(f"{label!r} reads {seen}, not the positions of slot {name!r} "
                             f"({first} .. {first + length - 1})")

    def then(self, slots: Iterable[tuple[str, int]]) -> "Slots":
        """The slots declared right after these (from :attr:`size` on)."""
        return Slots(start=self.size, slots=tuple(slots))

    @staticmethod
    def join(parts: Sequence["Slots"]) -> "Slots":
        """One declaration of consecutive parts (each starting where the one before it
        ends); :class:`ValueError` if they leave a gap, overlap or repeat a name."""
        if not parts:
            raise ValueError("no slots to join")
        for a, b in zip(parts, parts[1:]):
            if b.start != a.size:
                raise ValueError(f"slots from {b.start} do not follow slots ending at {a.size}")
        return Slots(start=parts[0].start, slots=tuple(s for p in parts for s in p.slots))


class WorkArrays:
    """The work arrays of a kernel being packed: a header of zeros for the declarations
    ``ints`` (of ``iw``) and ``floats`` (of ``fw``), each a :class:`Slots` or a sequence
    of consecutive ones (:meth:`Slots.join`) that starts at 0, then the arrays appended
    by :meth:`append_ints` and :meth:`append_floats` (zeros are only counted until
    :meth:`arrays` allocates them: a scratch array over a million cells costs no list)."""

    def __init__(self, ints: Slots | Sequence[Slots], floats: Slots | Sequence[Slots]) -> None:
        self.ints = ints if isinstance(ints, Slots) else Slots.join(ints)
        self.floats = floats if isinstance(floats, Slots) else Slots.join(floats)
        for what, slots in (("ints", self.ints), ("floats", self.floats)):
            if slots.start != 0:
                raise ValueError(f"{what}: a work array's header starts at 0, "
                                 f"not {slots.start}")
        self._iw: list[int] = [0] * self.ints.size
        self._fw_header: list[float] = [0.0] * self.floats.size
        self._fw_parts: list[tuple[int, list[float] | None]] = []   # (offset, values or zeros)
        self._fw_size = self.floats.size
        self._written: tuple[set[int], set[int]] = (set(), set())     # iw, fw

    @property
    def int_size(self) -> int:
        """The length of ``iw`` so far."""
        return len(self._iw)

    @property
    def float_size(self) -> int:
        """The length of ``fw`` so far."""
        return self._fw_size

    @staticmethod
    def _write(slots: Slots, array: list, written: set[int], values: dict,
               cast: type) -> None:
        for name, value in values.items():
            o, length = slots[name], slots.length(name)
            items = [value] if np.ndim(value) == 0 else list(value)
            if len(items) != length:
                raise ValueError(f"slot {name!r} holds {length} value(s), got {len(items)}")
            array[o:o + length] = [cast(x) for x in items]
            written.update(range(o, o + length))

    def set_ints(self, **values: int | Sequence[int]) -> None:
        """Write header slots of ``iw`` by name: a scalar, or exactly as many values as
        the slot's length (:class:`ValueError` otherwise)."""
        self._write(self.ints, self._iw, self._written[0], values, int)

    def set_floats(self, **values: float | Sequence[float]) -> None:
        """Write header slots of ``fw`` by name (as :meth:`set_ints`)."""
        self._write(self.floats, self._fw_header, self._written[1], values, float)

    def _offset_slot(self, name: str, at: int, offset: int) -> None:
        """Store ``offset`` in position ``at`` of the ``iw`` slot ``name``."""
        if not 0 <= at < self.ints.length(name):
            raise IndexError(f"slot {name!r} has {self.ints.length(name)} position(s), "
                             f"not {at + 1}")
        self._iw[self.ints[name] + at] = offset
        self._written[0].add(self.ints[name] + at)

    def append_ints(self, name: str, values: Sequence[int], at: int = 0) -> int:
        """Append ``values`` to ``iw`` and store their offset in position ``at`` of the
        ``iw`` slot ``name``; returns the offset."""
        offset = len(self._iw)
        self._offset_slot(name, at, offset)
        self._iw += [int(x) for x in values]
        return offset

    def append_floats(self, name: str, values: Sequence[float] | int, at: int = 0) -> int:
        """Append ``values`` (an int: that many zeros) to ``fw`` and store their offset in
        position ``at`` of the ``iw`` slot ``name``; returns the offset."""
        offset = self._fw_size
        self._offset_slot(name, at, offset)
        if isinstance(values, (int, np.integer)):
            if values < 0:
                raise ValueError(f"slot {name!r}: {values} zeros")
            self._fw_parts.append((offset, None))
            self._fw_size += int(values)
        else:
            part = [float(x) for x in values]
            self._fw_parts.append((offset, part))
            self._fw_size += len(part)
        return offset

    def unwritten(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The header slots of ``iw`` and of ``fw`` with a position not yet written."""
        return tuple(tuple(name for name in slots.names
                           if not set(range(slots[name], slots[name] + slots.length(name)))
                           <= written)
                     for slots, written in ((self.ints, self._written[0]),
                                            (self.floats, self._written[1])))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(fw, iw)`` as the kernels take them: ``float64`` and ``int64`` arrays;
        :class:`ValueError` if a header slot was never written (a slot declared and
        forgotten by the packer)."""
        ints, floats = self.unwritten()
        if ints or floats:
            raise ValueError(f"slots never written: iw {list(ints)}, fw {list(floats)}")
        fw = np.zeros(self._fw_size, dtype=np.float64)
        fw[:len(self._fw_header)] = self._fw_header
        for offset, part in self._fw_parts:
            if part is not None:
                fw[offset:offset + len(part)] = part
        return fw, np.array(self._iw, dtype=np.int64)
