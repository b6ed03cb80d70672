"""The captions of the paper's tables (:mod:`vibench.results.paper.tables`): what a cell holds,
how its runs were trained and on which data, what was left out or cannot be reproduced, and the
paper's own inconsistencies -- so that a reader of the table never takes a number for more than
it is. Plain Python."""

from __future__ import annotations

from typing import TYPE_CHECKING

from vibench.results.paper.published import PublishedColumn
from vibench.results.paper.setup import NOT_REPRODUCIBLE, OFF_PAPER, paper_budget_text

if TYPE_CHECKING:
    from vibench.results.paper.tables import PaperRow, PaperTable


def row_label(row: PaperRow) -> str:
    return row.label + (" (literature)" if row.source.literature else "")


def column_header(table: PaperTable, col: PublishedColumn) -> str:
    datasets = {c.dataset for c in table.source.columns}
    where = col.sequence if len(datasets) == 1 else f"{col.dataset} {col.sequence}"
    extra = " rel. head" if col.predictions == "relative" else ""
    return f"{where} {col.header}{extra} [{col.unit}]"


def caption(table: PaperTable) -> str:
    counts = sorted({len(m.values) for r in table.rows for m in r.measured if m is not None})
    seed_text = ""
    if counts:
        seed_text = f"{counts[0]}-{counts[-1]} seeds" if len(counts) > 1 else f"{counts[0]} seed(s)"
    parts = [
        f"{table.source.title} (the paper's {table.label}).",
        "Each cell: measured here (mean ± std over "
        + (seed_text or "seeds")
        + "; the run's median for e_med/Δe_med, RMSE for ATE/ATLE) / the paper's published value.",
        "Bold: best measured, underlined: second; n.s.: the best's lead over the second is not "
        "significant (Welch's t on log values over seeds, 5 %).",
    ]
    parts += _provenance(table)
    if table.source.notes:
        parts.append(table.source.notes[0].upper() + table.source.notes[1:] + ".")
    if table.not_run:
        parts.append("Not run here: " + "; ".join(table.not_run) + ".")
    several = [
        f"{r.label} ({len(r.others) + 1} configurations; shown {r.config})" for r in table.rows if r.others
    ]
    if several:
        parts.append("Several configurations matched: " + "; ".join(several) + ".")
    return " ".join(parts)


def _provenance(table: PaperTable) -> list[str]:
    """What the measured cells are: how their runs were trained and on which data; what was left
    out, what cannot be reproduced, and the paper's own inconsistencies about a row."""
    parts: list[str] = []
    shown = [
        (r, s) for r in table.rows for m, s in zip(r.measured, r.setups, strict=False) if m is not None and s
    ]
    if shown:
        off = {r.label: s.text() for r, s in shown if not s.paper}
        if off:
            parts.append(
                f"{OFF_PAPER}: not trained the paper's way ({paper_budget_text()}), so not a "
                "reproduction of the published value -- "
                + "; ".join(f"{label}: {text}" for label, text in off.items())
                + "."
            )
        else:
            parts.append(f"Every measured cell's runs were trained the paper's way ({paper_budget_text()}).")
        trained = sorted({s.dataset for _, s in shown if s.dataset})
        paper_data = sorted({c.dataset for c in table.source.columns})
        strange = [d for d in trained if d not in paper_data]
        if strange:
            parts.append(
                f"The runs were trained on {', '.join(strange)}, not on the paper's "
                f"{', '.join(paper_data)}: these are not the paper's numbers on its data."
            )
    left = [f"{r.label} ({' | '.join(r.left_out)})" for r in table.left_out]
    if left:
        parts.append("Left out, not trained the paper's way: " + "; ".join(left) + ".")
    blank = [f"{r.label}: {', '.join(r.ambiguous)}" for r in table.rows if r.ambiguous]
    if blank:
        parts.append(
            "Left blank, runs of several splits test the sequence and the paper does not say which: "
            + "; ".join(blank)
            + "."
        )
    rows = [f"{r.label}: {r.source.reason}" for r in table.rows if not r.source.reproducible]
    cols = list(
        dict.fromkeys(
            f"{column_header(table, c)}: {c.reason}" for c in table.source.columns if not c.reproducible
        )
    )
    if rows or cols:
        parts.append(f"Not reproducible ({NOT_REPRODUCIBLE}): " + "; ".join(rows + cols) + ".")
    notes = [f"{r.label}: {r.source.notes}" for r in table.rows if r.source.notes]
    if notes:
        parts.append(
            "Notes on the rows (which runs they are; the paper's own inconsistencies): "
            + "; ".join(notes)
            + "."
        )
    return parts
