"""``vibench report DIR --paper``: the paper's tables (measured beside published) and its gate
analysis figure, as a section of the HTML report and as Markdown and LaTeX files beside it."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

from vibench.files.atomic import write_text_atomic


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def paper_table_html(table: Any, decimals: int = 3) -> str:
    """A :class:`~vibench.results.paper.tables.PaperTable` as HTML: per cell the measured value
    (best bold, second underlined, "n.s." where the best's lead is not significant) and the
    published one."""
    from vibench.results.paper.tables import caption, column_header, marked_cells, render_cell, row_label

    cols = table.source.columns
    head = "".join(f"<th>{_e(column_header(table, c))}</th>" for c in cols)
    out = [
        f"<h3>{_e(table.label)}: {_e(table.source.title)}</h3>",
        f'<p class="caption">{_e(caption(table))}</p>',
        f"<table><thead><tr><th>method</th>{head}</tr></thead><tbody>",
    ]
    for row, cells in zip(table.rows, marked_cells(table, decimals), strict=True):
        lit = row.source.literature
        texts = [render_cell(_e(o), _e(t), m, lit, "<b>{}</b>", "<u>{}</u>") for o, t, m in cells]
        out.append(
            f"<tr><th>{_e(row_label(row))}</th>"
            + "".join(f'<td class="num">{t}</td>' for t in texts)
            + "</tr>"
        )
    out.append("</tbody></table>")
    return "".join(out)


def paper_section(
    page: Any, records: list[dict[str, Any]], runs: list[Any], out: Path | None, any_preset: bool = False
) -> None:
    """The section, first on the page; with ``out``, ``<out>.paper.md`` and ``.paper.tex`` too."""
    import functools

    from vibench.plot.gate_counts import counts_figure, counts_markdown, gate_counts
    from vibench.results.paper.tables import data_note, paper_tables, render_paper

    page.section("paper", "The paper's tables")
    built = paper_tables(records, any_preset=any_preset)
    measured = [t for t in built if t.measured]
    if not measured:
        page.note(
            "No run here matches a table of the paper (its datasets, splits, methods and options, "
            "trained the paper's way)." + data_note(built, records)
        )
    for table in measured:
        page.add(paper_table_html(table))
    left = [f"{t.label} ({t.source.title})" for t in built if not t.measured and t.left_out]
    if left:
        page.add(f"<p>Runs left out, not trained the paper's way: {_e('; '.join(left))}.</p>")
    missing = [f"{t.label} ({t.source.title})" for t in built if not t.measured and not t.left_out]
    if missing:
        page.add(f"<p>Not run here: {_e('; '.join(missing))}.</p>")
    counts = gate_counts([r for r in runs if r.method == "mmtm"])
    if counts:
        page.add("<h3>Gate analysis: MMTM gates above 0.5 (third module)</h3>")
        page.figure(
            "MMTM's third module: channels with a sigmoid gate above 0.5 per test frame, visual and "
            "inertial branch, clean and under each image corruption (mean over runs; bars: std)",
            functools.partial(counts_figure, counts, "mmtm3"),
        )
        moved = [
            f"{c.task} {c.modality} {c.margin:.3f}" for c in counts if c.condition == "clean" and c.margins
        ]
        page.add(
            "<p>How far the gates are from 0.5 on clean test frames (mean |sigmoid - 0.5| over frames "
            f"and channels; 0 is an identity-started module before training): {_e(', '.join(moved))}.</p>"
        )
    else:
        page.note(
            "Gate analysis: no MMTM run here recorded its gates (record_gates: true in the experiment)."
        )
    if out is None:
        return
    for fmt, suffix in (("markdown", ".md"), ("latex", ".tex")):
        text = render_paper(built, fmt, records=records)
        if counts and fmt == "markdown":
            text += "\n### Gate analysis: MMTM gates above 0.5 (third module, per test frame)\n\n"
            text += counts_markdown(counts)
        path = out.with_name(f"{out.stem}.paper{suffix}")
        write_text_atomic(path, text)
