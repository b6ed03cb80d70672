"""A :class:`~vibench.results.table.Table` as Markdown, LaTeX or CSV, with the sentence that says
what its numbers are.

The renderers :func:`to_markdown`, :func:`to_latex` and :func:`to_csv` mark the best value of each
column in bold and the worst one (italics in Markdown, ``\\dotuline`` in LaTeX), and state the
statistic, the alignment and the association window of the numbers (:func:`describe`), since a
trajectory error means little without them. Best and worst are decided on the values as
displayed (rounded to ``decimals``), so ties shown as equal are all marked; a column with fewer
than two rows, or whose rows are all equal, has no marks.

pandas is imported inside the functions that need it; this module never imports torch.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vibench.errors import UnknownNameError, VibenchError
from vibench.results.records import MISSING
from vibench.results.table import Cell, Key, Table

FORMATS = ("markdown", "latex", "csv")
SUFFIX_FORMATS = {".md": "markdown", ".markdown": "markdown", ".tex": "latex", ".csv": "csv"}
# Numbers a cell reports in CSV, per aggregate, after the plain case of one run per cell.
_CSV_FIELDS = {
    "mean-std": ("mean", "std", "n"),
    "rpg": ("mean", "median", "min", "max", "n"),
    "median": ("median", "n"),
}
_AGGREGATE_TEXT = {"mean-std": "mean ± std", "rpg": "mean, median (min, max)", "median": "median"}


# --------------------------------------------------------------------------------------------
# text shared by the renderers


def value_text(value: float, decimals: int) -> str:
    return MISSING if not math.isfinite(value) else f"{value:.{decimals}f}"


def cell_text(cell: Cell, aggregate: str, decimals: int, ci: float | None = None) -> str:
    """A cell as text: one run alone; several as ``mean ± std``, rpg's form, or their median;
    with ``ci`` (a level in percent) the t-interval of the mean after it, ``[low, high]``.
    """
    if cell.n == 0:
        return f"n/a {UNDEFINED_MARK}" if cell.undefined else MISSING
    interval = ""
    if ci is not None and cell.n > 1:
        low_ci, high_ci = cell.interval(ci)
        interval = f" [{value_text(low_ci, decimals)}, {value_text(high_ci, decimals)}]"
    if cell.n == 1:
        return value_text(cell.values[0], decimals) + interval
    mean, std, median, low, high = (
        value_text(v, decimals) for v in (cell.mean, cell.std, cell.median, cell.min, cell.max)
    )
    if aggregate == "rpg":
        return f"{mean}, {median} ({low}, {high})" + interval
    if aggregate == "median":
        return median + interval
    return f"{mean} ± {std}" + interval


def marks(
    table: Table, col: str, quantity: str, decimals: int, higher_is_better: bool = False
) -> tuple[set[str], set[str]]:
    """Row labels of the best and of the worst value of one column (ties: all of them).

    Values are compared as displayed (rounded to ``decimals``). No marks when fewer than two rows
    have a value, or when they are all equal.
    """
    ranked = {
        r: round(table.cell(r, col, quantity).central(table.aggregate), decimals)
        for r in table.row_labels
        if table.cell(r, col, quantity).n
    }
    return _best_worst(ranked, higher_is_better)


def _best_worst(ranked: dict[str, float], higher_is_better: bool) -> tuple[set[str], set[str]]:
    if len(ranked) < 2:
        return set(), set()
    low, high = min(ranked.values()), max(ranked.values())
    if low == high:
        return set(), set()
    best, worst = (high, low) if higher_is_better else (low, high)
    return {r for r, v in ranked.items() if v == best}, {r for r, v in ranked.items() if v == worst}


def table_marks(table: Table, decimals: int, higher_is_better: bool = False) -> tuple[set[Key], set[Key]]:
    """Cells (row, col, quantity) of the best and of the worst method, compared along the method
    axis: within each column when methods are rows, within each row (per quantity) when methods
    are columns. Same rules as :func:`marks`."""
    best: set[Key] = set()
    worst: set[Key] = set()
    if table.method_axis == "rows":
        for col, q in table.columns:
            b, w = marks(table, col, q, decimals, higher_is_better)
            best |= {(r, col, q) for r in b}
            worst |= {(r, col, q) for r in w}
        return best, worst
    for row in table.row_labels:
        for q in table.quantities:
            ranked = {
                c: round(table.cell(row, c, q).central(table.aggregate), decimals)
                for c, cq in table.columns
                if cq == q and table.cell(row, c, q).n
            }
            b, w = _best_worst(ranked, higher_is_better)
            best |= {(row, c, q) for c in b}
            worst |= {(row, c, q) for c in w}
    return best, worst


FEWER_MARK = "†"
START_MARK = "‡"
#: a cell whose runs all have no number (NaN), with the reason in the caption
UNDEFINED_MARK = "§"
#: a method with a run made by other code than now, reused with ``vibench bench --accept-stale``
STALE_MARK = "(stale code)"


def undefined_note(table: Table) -> str:
    """The footnote of :data:`UNDEFINED_MARK` (empty when no cell needs it)."""
    reasons = table.undefined_reasons
    if not reasons:
        return ""
    return f"{UNDEFINED_MARK} n/a: runs without a number (NaN): " + "; or ".join(reasons) + "."


def method_label(table: Table, label: str) -> str:
    """A label of the method axis, with † when its runs are fewer than the others' and ‡ when a
    run reports its start (epoch 0) instead of a trained model."""
    if label in table.fewer:
        label = f"{label} {FEWER_MARK}"
    bare = label.split(f" {FEWER_MARK}")[0]
    if bare in table.start:
        label = f"{label} {START_MARK}"
    if bare in table.stale:
        label = f"{label} {STALE_MARK}"
    return label


def quantity_header(table: Table, quantity: str) -> str:
    unit = table.units.get(quantity, "")
    return f"{quantity} [{unit}]" if unit else quantity


def metric_header(table: Table) -> str:
    """``ATE translation [m]``: the metric with its one quantity and unit."""
    (quantity,) = table.quantities
    return f"{table.metric.upper()} {quantity_header(table, quantity)}"


def number_text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def describe(table: Table) -> str:
    """One sentence on what the numbers are: metric, statistic, aggregation, alignment, association.

    e.g. ``ATE translation [m], rmse; mean ± std over 3 runs; alignment se3; association nearest,
    max_diff 0.01 s.``
    """
    what = metric_header(table) if len(table.quantities) == 1 else table.metric.upper()
    stats = list(dict.fromkeys(table.stats.values()))
    if len(stats) == 1:
        text = f"{what}, {stats[0]}"
    else:
        text = f"{what}, " + ", ".join(f"{s} ({q})" for q, s in table.stats.items())
    runs = sorted({c.n for c in table.cells.values() if c.n})
    if table.aggregated:
        n = str(runs[0]) if len(runs) == 1 else f"{runs[0]}-{runs[-1]}"
        how = _AGGREGATE_TEXT[table.aggregate].replace("std", "sample std")
        text += f"; {how} over {n} runs"

    proto = table.protocol
    align = ", ".join(map(str, proto["align"])) or "unknown"
    sync = ", ".join(map(str, proto["sync"])) or "unknown"
    window = ", ".join(f"{number_text(v)} s" for v in proto["max_diff"]) or "unknown"
    text += f"; alignment {align}; association {sync}, max_diff {window}."
    if table.ci is not None:
        text += f" [{number_text(table.ci)}% t-interval of the mean over runs, n - 1 degrees of freedom" + (
            "; for the average, over its per-seed averages]." if table.average else "]."
        )
    if table.average:
        text += f" {table.average.capitalize()}: the mean over them per seed, then over seeds."
    if table.fewer:
        text += f" {FEWER_MARK}: fewer runs than the other methods in some cell."
    if table.start - table.physics_start:
        text += (
            f" {START_MARK}: selected epoch 0 = start, the reported model is the run's"
            " initialisation (e.g. its baselines), not a trained one."
        )
    if table.physics_start:
        text += (
            f" {START_MARK} on {', '.join(sorted(table.physics_start))}: selected epoch 0 = physics"
            " start in some runs: no trained epoch beat the untrained model, a physics reference,"
            " on validation, so it is the reported model."
        )
    if table.stale:
        text += (
            f" {STALE_MARK}: some runs were made by other code than the bench's current code and"
            " reused with --accept-stale (vibench bench status names the difference)."
        )
    if table.undefined_reasons:
        text += " " + undefined_note(table)
    if table.presets:
        text += f" Preset: {', '.join(map(str, table.presets))}."
    return text


def _caption(
    table: Table,
    caption: str | None,
    higher_is_better: bool,
    worst: str,
    escape: Callable[[str], str],
) -> str:
    """The user's caption, then :func:`describe`, then the legend of the marks.

    ``escape`` is applied to the text; ``worst`` (the marked word of the legend) is inserted as is.
    """
    text = describe(table)
    if caption:
        caption = caption.rstrip()
        text = caption + ("" if caption.endswith((".", "!", "?", ":")) else ".") + " " + text
    better = "highest" if higher_is_better else "lowest"
    per = "column" if table.method_axis == "rows" else "row"
    return escape(f"{text} Bold: best ({better}) per {per}; ") + worst + escape(": worst.")


# --------------------------------------------------------------------------------------------
# Markdown


def md_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace("|", "\\|")


def to_markdown(
    table: Table,
    caption: str | None = None,
    decimals: int = 3,
    higher_is_better: bool = False,
) -> str:
    """A GitHub-flavoured Markdown table (no tabulate): best ``**bold**``, worst ``_italics_``.

    The caption (``caption`` followed by :func:`describe`) is a paragraph above the table.
    """
    single = len(table.quantities) == 1
    by_col = table.method_axis == "cols"
    header = [table.rows] + [
        (method_label(table, c) if by_col else c) + ("" if single else f" {quantity_header(table, q)}")
        for c, q in table.columns
    ]
    lines = [
        _caption(table, caption, higher_is_better, "_italics_", md_escape),
        "",
        md_row(header),
        "|" + "|".join([":---"] + ["---:"] * len(table.columns)) + "|",
    ]
    best, worst = table_marks(table, decimals, higher_is_better)
    for row in table.row_labels:
        cells = [md_escape(row if by_col else method_label(table, row))]
        for col, q in table.columns:
            text = cell_text(table.cell(row, col, q), table.aggregate, decimals, table.ci)
            key = (row, col, q)
            cells.append(f"**{text}**" if key in best else f"_{text}_" if key in worst else text)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def md_row(cells: list[str]) -> str:
    return "| " + " | ".join(md_escape(c) for c in cells) + " |"


# --------------------------------------------------------------------------------------------
# LaTeX

_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "±": r"$\pm$",
    "†": r"$^\dagger$",
    "‡": r"$^\ddagger$",
    "Δ": r"$\Delta$",
    "×": r"$\times$",
    "°": r"$^\circ$",
    "≥": r"$\geq$",
    "≤": r"$\leq$",
    "§": r"\S{}",
}


def latex_escape(text: str) -> str:
    """Escape LaTeX's specials (``& % $ # _ { } ~ ^ \\``) and write ``±``, ``Δ``, ``×``, ``°``
    and the daggers in math mode (pdflatex's default fonts have no such characters)."""
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in text)


def to_latex(
    table: Table,
    caption: str | None = None,
    label: str | None = None,
    decimals: int = 3,
    higher_is_better: bool = False,
) -> str:
    """A booktabs ``table`` float, best in ``\\textbf``, worst in ``\\dotuline`` (package ulem).

    The caption is ``caption`` followed by :func:`describe` (statistic, alignment, association
    window). The first line is a comment naming the packages the table needs.
    """
    n = len(table.columns)
    lines = [
        r"% needs \usepackage{booktabs} and \usepackage[normalem]{ulem} (\dotuline: worst value)",
        r"\begin{table}[t]",
        r"\centering",
        r"\caption{" + _caption(table, caption, higher_is_better, r"\dotuline{dotted}", latex_escape) + "}",
    ]
    if label:
        lines.append(rf"\label{{{label}}}")
    lines += [rf"\begin{{tabular}}{{l{'r' * n}}}", r"\toprule", *_latex_header(table), r"\midrule"]
    best, worst = table_marks(table, decimals, higher_is_better)
    by_col = table.method_axis == "cols"
    for row in table.row_labels:
        cells = [latex_escape(row if by_col else method_label(table, row))]
        for col, q in table.columns:
            text = latex_escape(cell_text(table.cell(row, col, q), table.aggregate, decimals, table.ci))
            key = (row, col, q)
            cells.append(
                rf"\textbf{{{text}}}" if key in best else rf"\dotuline{{{text}}}" if key in worst else text
            )
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def _latex_header(table: Table) -> list[str]:
    """Two header rows: column groups over quantities, or the metric over the columns."""
    n = len(table.columns)
    if len(table.quantities) == 1:
        top = [rf" & \multicolumn{{{n}}}{{c}}{{{latex_escape(metric_header(table))}}} \\"]
        rules = [rf"\cmidrule(lr){{2-{n + 1}}}"]
        by_col = table.method_axis == "cols"
        sub = [latex_escape(method_label(table, c) if by_col else c) for c in table.col_labels]
        return top + rules + [" & ".join([latex_escape(table.rows), *sub]) + r" \\"]
    groups: list[tuple[str, int]] = []
    for col, _ in table.columns:
        if table.method_axis == "cols":
            col = method_label(table, col)
        if groups and groups[-1][0] == col:
            groups[-1] = (col, groups[-1][1] + 1)
        else:
            groups.append((col, 1))
    top, rules, start = [""], [], 2
    for col, width in groups:
        top.append(rf"\multicolumn{{{width}}}{{c}}{{{latex_escape(col)}}}")
        rules.append(rf"\cmidrule(lr){{{start}-{start + width - 1}}}")
        start += width
    sub = [latex_escape(quantity_header(table, q)) for _, q in table.columns]
    return [
        " & ".join(top) + r" \\",
        " ".join(rules),
        " & ".join([latex_escape(table.rows), *sub]) + r" \\",
    ]


# --------------------------------------------------------------------------------------------
# CSV


def to_csv(table: Table) -> str:
    """Plain numbers at full precision, one row per row label.

    Columns are ``<col>/<quantity>`` when every cell holds at most one run; otherwise
    ``<col>/<quantity>/<field>`` with the fields of the aggregate (``mean std n``; rpg:
    ``mean median min max n``; median: ``median n``). Missing values are empty.
    """
    frame = table.frame()
    if table.aggregated or table.ci is not None:
        bounds = ("ci_low", "ci_high") if table.ci is not None else ()
        fields = _CSV_FIELDS[table.aggregate] + bounds
        picked = frame.loc[:, [(c, q, f) for c, q in table.columns for f in fields]]
        picked.columns = ["/".join(map(str, key)) for key in picked.columns]
    else:
        picked = frame.loc[:, [(c, q, "mean") for c, q in table.columns]]
        picked.columns = [f"{c}/{q}" for c, q in table.columns]
    return str(picked.to_csv(lineterminator="\n"))


RENDERERS = {"markdown": to_markdown, "latex": to_latex, "csv": to_csv}


def render(
    table: Table,
    fmt: str = "markdown",
    caption: str | None = None,
    label: str | None = None,
    decimals: int = 3,
    higher_is_better: bool = False,
) -> str:
    """Render ``table`` in ``fmt`` (markdown, latex or csv); CSV ignores the display options."""
    if fmt not in RENDERERS:
        raise UnknownNameError("format", fmt, FORMATS)
    if decimals < 0:
        raise VibenchError(f"`decimals` must be 0 or more, not {decimals}")
    if fmt == "csv":
        return to_csv(table)
    if fmt == "latex":
        return to_latex(table, caption, label, decimals, higher_is_better)
    return to_markdown(table, caption, decimals, higher_is_better)


def format_for(path: str | Path) -> str:
    """The format an output file's suffix implies (``.md``, ``.tex``, ``.csv``)."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIX_FORMATS:
        raise VibenchError(
            f"cannot tell the table format from '{path}' (known suffixes: "
            f"{', '.join(SUFFIX_FORMATS)}); name the format (`fmt`)"
        )
    return SUFFIX_FORMATS[suffix]
