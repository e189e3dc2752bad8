"""Array layouts declared once, as rows of (name, size, unit, doc).

A :class:`Layout` numbers its rows in order: each row's offset is the sum of the sizes before it, and the
layout's length is their total.  The layout modules (mc/core/geo_layout.py) turn these into the same
module-level ints the kernels import (``P_MASS = 5``): numba freezes a module-level int into the kernels
as a compile-time constant, so a declared offset costs what a hand-numbered one did, nothing at run time.
docs/ARCHITECTURE.md's layout tables are printed from the same rows (:meth:`Layout.markdown`), and
tests/core/test_layout.py checks that the rows neither overlap nor overflow and that the document matches.

Variable-length blocks after the fixed rows (the nominal program table and the output grid in params,
the per-interval extremes in stats; the tether nodes of issue 27 in the state) are declared as
:class:`Tail` rows: the first tail starts at the layout's fixed length, and its length is a formula of the
run, documented, never a number in the kernels.  An :class:`Alias` names a run of consecutive rows as one
block (``W_ANGLES`` = ``W_ALPHA`` .. ``W_WRAP``); the layout checks that the run exists.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Row", "Tail", "Alias", "Layout"]


def _cell(text):
    """Text for a markdown table cell (its pipes escaped)."""
    return str(text).replace("|", "\\|")


class Row(NamedTuple):
    """One block of a layout: its offset constant's name, its number of entries, their unit, what it is."""

    name: str
    size: int
    unit: str
    doc: str


class Tail(NamedTuple):
    """A variable-length block after a layout's fixed rows: its name (an offset constant where it has a fixed
    offset, else where its offset comes from, e.g. ``out_grid_offset(params)``), its length as a formula of
    the run, its unit and what it is."""

    name: str
    size: str
    unit: str
    doc: str


class Alias(NamedTuple):
    """A name for the consecutive rows first .. last of a layout, as one block."""

    name: str
    first: str
    last: str
    doc: str


class Layout:
    """Rows numbered in order, then tails.

    Parameters
    ----------
    array : str
        What the layout describes, e.g. ``"params"`` (the heading of its table).
    size_name : str
        The constant holding the fixed length (``N_PARAMS_FIXED``).
    rows : sequence of Row
        The fixed rows, in order.
    tails : sequence of Tail
        Variable-length blocks after them (the first at offset ``size``).
    aliases : sequence of Alias
        Names for runs of consecutive rows.
    """

    def __init__(self, array, size_name, rows, tails=(), aliases=()):
        self.array = array
        self.size_name = size_name
        self.rows = tuple(rows)
        self.tails = tuple(tails)
        self.aliases = tuple(aliases)
        self.offsets = {}
        off = 0
        for r in self.rows:
            if r.name in self.offsets or not r.name.isupper() or not (isinstance(r.size, int) and r.size > 0):
                raise ValueError(f"layout {array}: bad or repeated row {r}")
            self.offsets[r.name] = off
            off += r.size
        self.size = off
        names = [r.name for r in self.rows]
        for a in self.aliases:
            if a.first not in names or a.last not in names or names.index(a.last) < names.index(a.first):
                raise ValueError(f"layout {array}: alias {a.name} needs rows {a.first} .. {a.last} in order")

    def alias_span(self, alias):
        """(offset, size) of an Alias: from its first row's offset to the end of its last row."""
        r_last = next(r for r in self.rows if r.name == alias.last)
        start = self.offsets[alias.first]
        return start, self.offsets[alias.last] + r_last.size - start

    def constants(self):
        """The module-level ints of the layout: each row's offset, each alias's, the first tail's (where it
        is a constant name) and the fixed length under ``size_name``."""
        out = dict(self.offsets)
        for a in self.aliases:
            out[a.name] = self.alias_span(a)[0]
        if self.tails and self.tails[0].name.isidentifier() and self.tails[0].name.isupper():
            out[self.tails[0].name] = self.size
        out[self.size_name] = self.size
        return out

    def markdown(self):
        """The layout as a markdown table (offset, constant, size, unit, what), then its aliases and tails."""
        lines = [
            f"**{self.array}**, `{self.size_name}` = {self.size}:",
            "",
            "| offset | constant | size | unit | what |",
            "|---:|---|---:|---|---|",
        ]
        for r in self.rows:
            lines.append(f"| {self.offsets[r.name]} | `{r.name}` | {r.size} | {_cell(r.unit)} | {_cell(r.doc)} |")
        for i, t in enumerate(self.tails):
            start = str(self.size) if i == 0 else "after it"
            lines.append(f"| {start} | `{t.name}` | {_cell(t.size)} | {_cell(t.unit)} | {_cell(t.doc)} |")
        for a in self.aliases:
            off, size = self.alias_span(a)
            lines.append(f"| {off} | `{a.name}` (= `{a.first}` .. `{a.last}`) | {size} | | {_cell(a.doc)} |")
        return "\n".join(lines) + "\n"
