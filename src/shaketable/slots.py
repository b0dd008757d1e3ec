"""Named layouts of the flat float64 arrays the compiled kernels share, declared once.

A component's parameters, state or outputs are a list of :class:`Slot` (name, size, unit, what
it is); a :class:`Layout` places them one after the other, checks the placement (unique names,
positive sizes, no overlap, no gap) and derives everything else from it: the index constants the
kernels read (``p[P_R_OHM]``; Numba freezes module-level integers, so a constant index costs
nothing, and so does an attribute of a module-level named tuple of integers, ``p[PID.KP]``),
the array's length, and the names of its entries (the log's signal list).

Flat arrays with constant indices were measured against Numba records (``p.r_ohm``) on a toy
kernel (benchmarks/layout_records_vs_index.py, docs/benchmarks.md): the records were no slower.
Flat arrays were kept because they leave every kernel's arithmetic, and so every run, as it was,
and the log, the rig's datagrams and the dashboard's ring are flat arrays anyway.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

KINDS = ("real", "flag", "count", "index", "code")


@dataclass(frozen=True)
class Slot:
    """One named entry (or run of ``size`` entries) of a flat array.

    Parameters
    ----------
    name : str
        The index constant's name, upper case with the layout's prefix (``"P_R_OHM"``).
    size : int
        Number of consecutive entries.
    unit : str
        SI unit of the entries (``""`` for a number without one).
    doc : str
        What the entries are.
    kind : str
        ``"real"``; ``"flag"`` (0.0 or 1.0); ``"count"`` (a whole number); ``"index"`` (a
        position in another buffer); ``"code"`` (one of a module's named choices).
    parts : tuple of str, optional
        One name per entry where the entries are named (the log's signals).
    """

    name: str
    size: int = 1
    unit: str = ""
    doc: str = ""
    kind: str = "real"
    parts: tuple[str, ...] | None = None

    def entry_names(self) -> tuple[str, ...]:
        if self.parts is not None:
            return self.parts
        base = self.name.lower()
        return (base,) if self.size == 1 else tuple(f"{base}_{i}" for i in range(self.size))


class Layout:
    """Slots placed one after the other from ``start``.

    Parameters
    ----------
    prefix : str
        The prefix every slot's name carries (``"P_"``).
    slots : iterable of Slot
        In order of placement.
    start : int
        Offset of the first slot (a layout may continue another one in the same array).

    Raises
    ------
    ValueError
        On a name without the prefix or used twice, a size below 1, a kind not in
        :data:`KINDS`, or parts whose number is not the size.
    """

    def __init__(self, prefix: str, slots: Iterable[Slot], start: int = 0) -> None:
        self.prefix = prefix
        self.slots: tuple[Slot, ...] = tuple(slots)
        self.start = start
        self.offset: dict[str, int] = {}
        at = start
        for s in self.slots:
            if not s.name.startswith(prefix) or s.name != s.name.upper():
                raise ValueError(f"slot {s.name!r}: expected an upper-case name starting "
                                 f"with {prefix!r}")
            if s.name in self.offset:
                raise ValueError(f"slot {s.name!r} declared twice")
            if s.size < 1:
                raise ValueError(f"slot {s.name!r}: size {s.size}, expected at least 1")
            if s.kind not in KINDS:
                raise ValueError(f"slot {s.name!r}: kind {s.kind!r}, expected one of {KINDS}")
            if s.parts is not None and len(s.parts) != s.size:
                raise ValueError(f"slot {s.name!r}: {len(s.parts)} parts for size {s.size}")
            self.offset[s.name] = at
            at += s.size
        self.end = at

    @property
    def n(self) -> int:
        """Entries from ``start`` to the end of the last slot."""
        return self.end - self.start

    def slot(self, name: str) -> Slot:
        return self.slots[list(self.offset).index(name)]

    def span(self, name: str) -> slice:
        """The entries of slot ``name``."""
        return slice(self.offset[name], self.offset[name] + self.slot(name).size)

    def index(self, typename: str) -> Any:
        """A named tuple of each slot's first index, named without the prefix (``PID.KP``).

        Bound to a module-level name, Numba freezes it into the kernels that read it.
        """
        names = [s.name[len(self.prefix):] for s in self.slots]
        return namedtuple(typename, names)(*(self.offset[s.name] for s in self.slots))

    def zeros(self) -> np.ndarray:
        """A float64 array of the layout's length, zeros."""
        return np.zeros(self.end)

    def constants(self) -> dict[str, int]:
        """Each slot's name bound to its first entry's index (for ``globals().update``)."""
        return dict(self.offset)

    def entry_names(self) -> tuple[str, ...]:
        """One name per entry, in order (a slot's ``parts``, else its name, numbered)."""
        return tuple(n for s in self.slots for n in s.entry_names())

    def owner(self) -> np.ndarray:
        """For each entry from 0 to the end, the position of the slot that holds it (-1: none,
        the entries before ``start``). Every entry from ``start`` has exactly one owner."""
        out = np.full(self.end, -1, dtype=np.int64)
        for i, s in enumerate(self.slots):
            span = self.span(s.name)
            if (out[span] != -1).any():
                raise ValueError(f"slot {s.name!r} overlaps another slot")
            out[span] = i
        return out


def codes(typename: str, names: Iterable[str]) -> Any:
    """A named tuple numbering a module's named choices 0, 1, ... in their order (``FK.FREEZE``).

    The entries of a ``"code"`` slot hold these numbers; bound to a module-level name, Numba
    freezes the tuple into the kernels that compare with it, as it does a layout's index.

    Parameters
    ----------
    typename : str
        The named tuple's type name.
    names : iterable of str
        The choices, each a valid identifier once upper-cased (``"freeze"`` -> ``FREEZE``).
    """
    names = tuple(names)
    return namedtuple(typename, [n.upper() for n in names])(*range(len(names)))
