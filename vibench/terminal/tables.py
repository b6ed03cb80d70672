"""Terminal tables that fit the console: numbers never wrap, names are shortened from the left,
optional columns are left out before a table splits into blocks (issue #14, #32; the rules are in
:mod:`vibench.terminal.console`'s docstring and docs/terminal.md).

Kept import-light: rich is imported inside the functions, numpy never.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rich.console import JustifyMethod
    from rich.table import Table


@dataclass(frozen=True)
class Column:
    """One table column: ``numeric`` cells never wrap; ``key`` columns repeat in every block;
    ``optional`` columns are left out (rightmost first) where that lets the table fit in one
    block; ``shorten="left"`` cells (paths, names) lose their start ("…/tail") instead of
    folding when the table does not fit at its natural width."""

    name: str
    numeric: bool = False
    key: bool = False
    justify: JustifyMethod = "left"
    optional: bool = False
    shorten: str | None = None


#: Widest a folding text column is planned at when a table has to fit (it may fold narrower).
TEXT_BUDGET = 24


@dataclass(frozen=True)
class _Style:
    """Table decoration and the columns it costs: ``fixed + per_column * n``."""

    boxed: bool
    fixed: int
    per_column: int

    def cost(self, n: int) -> int:
        return self.fixed + self.per_column * n

    def table(self, **kwargs: Any) -> Table:
        from rich import box
        from rich.table import Table

        if self.boxed:
            return Table(**kwargs)
        return Table(box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False, collapse_padding=True, **kwargs)


#: rich's default box (a bar and a blank each side of every cell), and a compact header-rule-only
#: style for tables that would not fit otherwise.
BOXED = _Style(True, 1, 3)
COMPACT = _Style(False, -2, 2)


def _natural(col: Column, cells: list[str]) -> int:
    return max([len(col.name), *(len(c) for c in cells)])


def _planned(columns: Sequence[Column], rows: Sequence[Sequence[str]]) -> list[int]:
    """The width each column is planned at: numbers and ``shorten`` columns (which are cut, not
    folded) at their natural width, other text at most :data:`TEXT_BUDGET`."""
    planned = []
    for i, col in enumerate(columns):
        natural = _natural(col, [str(r[i]) for r in rows])
        planned.append(natural if col.numeric or col.shorten else min(natural, TEXT_BUDGET))
    return planned


def column_blocks(
    columns: Sequence[Column], rows: Sequence[Sequence[str]], width: int, style: _Style = BOXED
) -> list[list[int]]:
    """Indices of the columns of each block: the key columns, then as many others as fit ``width``
    with numeric columns at their full width and text columns at most :data:`TEXT_BUDGET` wide."""
    planned = _planned(columns, rows)
    keys = [i for i, c in enumerate(columns) if c.key]
    others = [i for i, c in enumerate(columns) if not c.key]

    def need(idx: list[int]) -> int:
        return sum(planned[i] for i in idx) + style.cost(len(idx))

    blocks: list[list[int]] = []
    current = list(keys)
    for i in others:
        if need([*current, i]) > width and len(current) > len(keys):
            blocks.append(current)
            current = list(keys)
        current.append(i)
    blocks.append(current)
    return blocks


def _shorten(cell: str, width: int) -> str:
    return "…" + cell[-(width - 1) :] if len(cell) > width else cell


#: Narrowest a ``shorten="left"`` column is cut to before optional columns are left out, and at
#: all when only the required columns are left.
SHORTEN_FLOOR = 16
SHORTEN_LAST = 8


def _squeeze(
    columns: Sequence[Column], cells: Sequence[Sequence[str]], width: int, floor: int
) -> list[list[str]] | None:
    """``cells`` with the ``shorten="left"`` columns cut (not below ``floor``) so that the table
    fits ``width`` in one compact block; None when it cannot."""
    planned = _planned(columns, cells)
    excess = sum(planned) + COMPACT.cost(len(columns)) - width
    out = [list(row) for row in cells]
    for i, col in enumerate(columns):
        if excess <= 0:
            break
        if col.shorten != "left" or col.numeric:
            continue
        target = max(floor, len(col.name), planned[i] - excess)
        for row in out:
            row[i] = _shorten(row[i], target)
        excess -= planned[i] - target
    if excess > 0:
        return None
    return out if len(column_blocks(columns, out, width, COMPACT)) == 1 else None


def _fit_by_leaving_out(
    columns: Sequence[Column], cells: Sequence[Sequence[str]], width: int
) -> tuple[list[int], list[list[str]]] | None:
    """The columns to keep, and their cells, so that the table fits ``width`` in one compact
    block: names shortened from the left, then optional columns left out from the right, then
    names shortened further; None when even that needs several blocks."""
    kept = list(range(len(columns)))
    optional = [i for i in kept if columns[i].optional]
    while True:
        sub_cols = [columns[i] for i in kept]
        sub_cells = [[row[i] for i in kept] for row in cells]
        fitted = _squeeze(sub_cols, sub_cells, width, SHORTEN_FLOOR)
        if fitted is None and not optional:
            fitted = _squeeze(sub_cols, sub_cells, width, SHORTEN_LAST)
        if fitted is not None:
            return kept, fitted
        if not optional:
            return None
        kept.remove(optional.pop())


def print_table(
    out: Any,
    columns: Sequence[Column],
    rows: Sequence[Sequence[Any]],
    *,
    title: str | None = None,
    caption: str | None = None,
) -> None:
    """Print ``rows`` as rich tables that fit ``out.width`` without breaking a number: boxed when
    it fits in one block, else compact blocks, each repeating the key columns."""
    cells = [["" if v is None else str(v) for v in row] for row in rows]
    style = BOXED
    blocks = column_blocks(columns, cells, out.width, style)
    if len(blocks) > 1:
        style = COMPACT
        fit = _fit_by_leaving_out(columns, cells, out.width)
        if fit is not None:
            kept, cells = fit
            if len(kept) < len(columns):
                hidden = ", ".join(c.name for i, c in enumerate(columns) if i not in kept)
                note = f"not shown at {out.width} columns: {hidden} (a wider terminal shows them)"
                caption = f"{caption}\n{note}" if caption else note
            columns = [columns[i] for i in kept]
        else:  # several blocks: names cut to the budget of folding text
            cells = [
                [_shorten(c, TEXT_BUDGET) if col.shorten else c for col, c in zip(columns, row, strict=True)]
                for row in cells
            ]
        blocks = column_blocks(columns, cells, out.width, style)
    if caption:  # caption lines wrap at the console's width
        import textwrap

        caption = "\n".join(textwrap.fill(line, out.width) for line in caption.split("\n"))
    for n, block in enumerate(blocks):
        tab = style.table(
            title=title if n == 0 else None,
            title_justify="left",
            caption=caption if n == len(blocks) - 1 else None,
            caption_justify="left",
        )
        narrowest = []
        for i in block:
            col = columns[i]
            if col.numeric:
                natural = _natural(col, [r[i] for r in cells])
                tab.add_column(col.name, justify="right", no_wrap=True, min_width=natural)
                narrowest.append(natural)
            else:
                tab.add_column(col.name, justify=col.justify, overflow="fold")
                narrowest.append(1)
        for row in cells:
            tab.add_row(*(row[i] for i in block))
        # a block that cannot fit even with its text folded to one character is printed wider
        # than the console rather than squeezing its numbers
        need = sum(narrowest) + style.cost(len(block))
        out.print(tab, width=need if need > out.width else None)
