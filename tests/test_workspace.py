"""The named slots of the kernels' work arrays (:mod:`bcre_mol.discretisation.workspace`)
and the packers that fill them."""
from __future__ import annotations

import numpy as np
import pytest

import bcre_mol
from bcre_mol.discretisation.ghost import GHOST_HEADER, GHOST_SLOTS
from bcre_mol.discretisation.workspace import Slots, WorkArrays
from bcre_mol.examples import load_example
from bcre_mol.laws.capture import MixtureParameters
from bcre_mol.laws.parameters import Parameters
from bcre_mol.models.line import kernels as L
from bcre_mol.models.mixture import kernels as M
from bcre_mol.models.surface import kernels as S
from bcre_mol.pipeline.variants import variant_of

#: every declaration of the kernels: (label, slots, the header it starts after)
DECLARATIONS = [
    ("ghost iw", GHOST_SLOTS, None),
    ("line iw", L.IW, GHOST_SLOTS), ("line fw", L.FW, None),
    ("mixture iw", M.IW, GHOST_SLOTS), ("mixture fw", M.FW, None),
    ("surface iw", S.IW, None), ("surface fw", S.FW, None),
]


@pytest.mark.parametrize("label, slots, after", DECLARATIONS, ids=[d[0] for d in DECLARATIONS])
def test_a_declaration_covers_its_positions_once_without_a_gap(label, slots, after):
    """Each slot starts where the one before it ends, so that the positions from the
    start to ``size`` belong to exactly one slot each; a kernel's ``iw`` starts right
    after the ghost header, every other declaration at 0."""
    owner = {}
    pos = slots.start
    for name, length in slots.slots:
        assert slots[name] == pos, (label, name)
        for k in range(pos, pos + length):
            assert k not in owner, (label, name, owner.get(k))
            owner[k] = name
        pos += length
    assert sorted(owner) == list(range(slots.start, slots.size))
    assert slots.start == (after.size if after is not None else 0)


def test_the_constants_of_the_kernels_are_the_declared_indices():
    """The module constants the compiled code reads are the indices of their slots: the
    ghost header, the line's and the mixture's headers, and the surface's fixed 14 int and
    10 float slots."""
    assert GHOST_HEADER == GHOST_SLOTS.size == 7
    assert (L.I_HEADER, L.F_HEADER) == (L.IW.size, L.FW.size)
    assert (M.I_HEADER, M.F_HEADER) == (M.IW.size, M.FW.size)
    assert (S.NI, S.NFW) == (S.IW.size, S.FW.size) == (14, 10)
    assert L.I_O_SREF == L.IW["o_Sref"] and L.F_INFLOW == L.FW["inflow"]
    assert M.I_O_SPHI == M.IW["o_sphi"] and M.F_FRACTION == M.FW["fraction"]
    assert S.I_TOP == S.IW["top"] and S.F_VHY == S.FW["vhat_y"]
    assert all(type(v) is int for v in (L.I_SLOPE, M.I_MAKSE, S.I_SS, S.F_DX))


@pytest.mark.parametrize("K", [L, M], ids=["line", "mixture"])
def test_the_variant_fields_are_slots_in_their_order(K):
    """The fields of a line's and a mixture's Variant are consecutive scalar slots of
    ``iw``, in the order of the Variant (the generic kernels read them there)."""
    names = K.IW.names
    first = names.index(K.Variant._fields[0])
    assert names[first:first + len(K.Variant._fields)] == K.Variant._fields
    assert all(K.IW.length(f) == 1 for f in K.Variant._fields)


def test_the_parameter_readers_read_every_parameter_slot_in_order():
    """``params`` and ``mixture_params`` read exactly the slots of the parameters,
    ``len(Parameters._fields)`` and ``len(MixtureParameters._fields)`` of them, in order
    (checked at import too: a new parameter not read would take its default)."""
    assert L.FW.length("params") == len(Parameters._fields)
    assert M.FW.length("mixture") == len(MixtureParameters._fields)
    assert M.FW["params"] == L.FW["params"]
    L.FW.check_reader("params", L.params)
    M.FW.check_reader("params", L.params)
    M.FW.check_reader("mixture", M.mixture_params)


def test_a_reader_that_misses_or_swaps_a_slot_is_refused():
    """:meth:`Slots.check_reader` refuses a reader that skips a position, swaps two,
    reads one too many or one too few, or reads beyond the declaration."""
    fw = Slots(start=0, slots=(("p", 3), ("dx", 1)))
    fw.check_reader("p", lambda a: (a[0], a[1], a[2]))
    for bad in (lambda a: (a[0], a[2], a[1]), lambda a: (a[0], a[1]),
                lambda a: (a[0], a[1], a[2], a[3]), lambda a: (a[1], a[2], a[3]),
                lambda a: (a[0], a[1], a[7])):
        with pytest.raises(ValueError):
            fw.check_reader("p", bad)


def test_a_misdeclared_slot_or_a_value_of_the_wrong_length_raises():
    """A length below 1 or not an int, a repeated or non-identifier name, an unknown name,
    parts that leave a gap or overlap, a header not from 0, a value of another length than
    its slot's (the line's parameters one short among them) and an offset position beyond
    a slot: each raises."""
    for slots in ((("a", 0),), (("a", 1.0),), (("a", 1), ("a", 2)), (("1a", 1),)):
        with pytest.raises(ValueError):
            Slots(start=0, slots=slots)
    head = Slots(start=0, slots=(("n", 1), ("o", 2)))
    with pytest.raises(KeyError):
        head["m"]
    for start in (2, 4):                                 # overlap, gap
        with pytest.raises(ValueError):
            Slots.join((head, Slots(start=start, slots=(("x", 1),))))
    with pytest.raises(ValueError):
        WorkArrays(ints=head.then((("x", 1),)), floats=head)
    work = WorkArrays(ints=head, floats=Slots(start=0, slots=(("p", 3),)))
    with pytest.raises(ValueError):
        work.set_floats(p=(1.0, 2.0))
    with pytest.raises(ValueError):
        work.set_ints(o=5)
    with pytest.raises(IndexError):
        work.append_ints("o", [1], at=2)
    line = WorkArrays(ints=(GHOST_SLOTS, L.IW), floats=L.FW)    # one parameter short
    with pytest.raises(ValueError, match="params"):
        line.set_floats(params=tuple(Parameters())[:-1])


def test_the_packer_writes_named_values_and_records_appended_offsets():
    """Values land in their slots, appended arrays follow the header in order with their
    offsets in the named ``iw`` slots (counted zeros included), and :meth:`arrays`
    refuses while a header slot was never written."""
    ints = Slots(start=0, slots=(("n", 1), ("o_rules", 2))).then((("o_a", 1), ("o_b", 1)))
    work = WorkArrays(ints=(Slots(start=0, slots=(("n", 1), ("o_rules", 2))), ints),
                      floats=Slots(start=0, slots=(("p", 2), ("dx", 1))))
    work.set_ints(n=4)
    work.set_floats(p=(1.5, 2.5), dx=0.25)
    assert work.append_ints("o_rules", [7, 8], at=1) == 5
    with pytest.raises(ValueError, match="o_rules"):
        work.arrays()
    assert work.append_ints("o_rules", [9], at=0) == 7
    assert work.append_floats("o_a", 3) == 3
    assert work.append_floats("o_b", [4.0, 5.0]) == 6
    fw, iw = work.arrays()
    assert iw.dtype == np.int64 and fw.dtype == np.float64
    assert iw.tolist() == [4, 7, 5, 3, 6, 7, 8, 9]
    assert fw.tolist() == [1.5, 2.5, 0.25, 0.0, 0.0, 0.0, 4.0, 5.0]


def _system(cfg):
    """The model system of a config, built by its variant (line, mixture or surface)."""
    return variant_of(cfg).build_problem(cfg).system


def _regions(system, K, lengths):
    """The ``fw`` regions ``[offset, offset + length)`` of the offset slots ``lengths``."""
    return sorted((int(system._iw[K.IW[name]]), length, name) for name, length in lengths.items())


def _check_regions(system, K, lengths):
    """The arrays named in ``iw`` lie after the header, end to end, and fill ``fw`` to
    its end."""
    regions = _regions(system, K, lengths)
    assert regions[0][0] >= K.F_HEADER
    for (o, n, a), (p, _, b) in zip(regions, regions[1:]):
        assert o + n == p, (a, b)
    assert regions[-1][0] + regions[-1][1] == system._fw.size


def test_a_line_packer_writes_the_declared_header():
    """A line system's ``iw`` and ``fw`` hold, at the declared slots, its parameters,
    grid and Variant; its scratch arrays, sources and ``S_ref`` lie end to end after the
    ghost weights, and the block and ``Q_out`` slot tables after the ghost rules."""
    cfg = bcre_mol.load_config(None).with_overrides({"grid.cells": 40,
                                                     "boundary.left": "inflow"})
    s = _system(cfg)
    fw, iw = s._fw, s._iw
    assert tuple(fw[L.FW["params"]:L.FW["params"] + L.NP]) == tuple(s.p)
    assert (fw[L.F_DX], fw[L.F_EPS], fw[L.F_FLOOR]) == (s.dx, s.eps, s.floor)
    assert fw[L.F_INFLOW] == s.bc.inflow_flux
    assert [int(iw[L.IW[f]]) for f in L.Variant._fields] == [int(x) for x in s.variant]
    assert iw[GHOST_SLOTS["n"]] == s.n
    m = s.n + 2 * L.G
    _check_regions(s, L, {"o_Re": m, "o_Se": m, "o_sR": s.n, "o_sS": s.n, "o_Sref": s.n})
    assert iw[L.I_O_SLOT] >= L.I_HEADER and iw[L.I_O_QSLOT] == iw[L.I_O_SLOT] + len(L.CELL_BLOCKS)
    assert iw.size == iw[L.I_O_QSLOT] + 8
    np.testing.assert_array_equal(s.S_ref, fw[iw[L.I_O_SREF]:iw[L.I_O_SREF] + s.n])


def test_a_mixture_packer_writes_the_declared_header():
    """A mixture system's header holds both parameter sets, the inflow fraction and its
    Variant at the declared slots; its eleven arrays lie end to end after the header."""
    s = _system(load_example("silo-segregation").with_overrides({"grid.cells": 30}))
    fw, iw = s._fw, s._iw
    assert tuple(fw[M.FW["params"]:M.FW["params"] + M.NP]) == tuple(s.p)
    assert tuple(fw[M.F_MIXTURE:M.F_MIXTURE + M.NM]) == tuple(s.m)
    assert fw[M.F_FRACTION] == s.bc.inflow_fraction and fw[M.F_DX] == s.dx
    assert [int(iw[M.IW[f]]) for f in M.Variant._fields] == [int(x) for x in s.variant]
    n, m = s.n, s.n + 2 * M.G
    _check_regions(s, M, {"o_R1e": m, "o_R2e": m, "o_Se": m, "o_sR1": n, "o_sR2": n,
                          "o_ref1": n, "o_ref2": n, "o_JL": M.NF * M.NF * 5, "o_sS1": n,
                          "o_sS2": n, "o_sphi": n})
    np.testing.assert_array_equal(s.S_ref[0], fw[iw[M.I_O_REF1]:iw[M.I_O_REF1] + n])


def test_a_surface_packer_writes_exactly_the_declared_slots():
    """A surface system's work arrays are the 14 int and 10 float slots declared, holding
    its grid, laws, edges and widths by name."""
    s = _system(load_example("table-pile").with_overrides({"grid.cells": [8, 6]}))
    fw, iw = s._fw, s._iw
    assert (iw.size, fw.size) == (S.IW.size, S.FW.size)
    assert (iw[S.I_NX], iw[S.I_NY]) == (s.nx, s.ny)
    assert (fw[S.F_DX], fw[S.F_DY]) == (s.dx, s.dy)
    assert iw[S.I_EX] == s.exchange_law.kind and iw[S.I_VEL] == s.velocity_law.kind
