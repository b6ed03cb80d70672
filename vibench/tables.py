"""Result records -> comparison tables in Markdown, LaTeX and CSV.

:func:`pivot` turns a list of result records (see :mod:`vibench.evaluation.records`) into a
:class:`Table`: one row per value of ``rows`` (default: method), one column group per value of
``cols`` (default: sequence) and, inside each group, one column per quantity of the metric (ATE:
translation, rotation; med: position, orientation; ...), as in the paper's tables. Several records
that land in one cell (several seeds of one method) are aggregated, as mean ± std, as rpg's
"mean, median (min, max)" or as their median.

The renderers :func:`to_markdown`, :func:`to_latex` and :func:`to_csv` mark the best value of each
column in bold and the worst one (italics in Markdown, ``\\dotuline`` in LaTeX), and state the
statistic, the alignment and the association window of the numbers, since a trajectory error means
little without them.

Conventions:

* std over runs is the sample standard deviation (``ddof=1``); a cell of one run shows its value
  alone.
* Records whose statistic is missing or not finite (``null`` in JSON) are left out of their cell.
* Best and worst are decided on the values as displayed (rounded to ``decimals``), so ties shown
  as equal are all marked; a column with fewer than two rows, or whose rows are all equal, has no
  marks.

numpy and pandas are imported inside the functions that need them; this module never imports torch.
"""

from __future__ import annotations

import difflib
import json
import math
import statistics as pystats
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError, UnknownNameError, VibenchError

AGGREGATES = ("mean-std", "rpg", "median")
FORMATS = ("markdown", "latex", "csv")
SUFFIX_FORMATS = {".md": "markdown", ".markdown": "markdown", ".tex": "latex", ".csv": "csv"}
STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max", "sse")
PROTOCOL_KEYS = ("align", "sync", "max_diff")
# Fields that cannot be rows or columns: quantities are the sub-columns, statistics are the values.
_NOT_GROUPABLE = frozenset(("metric", "quantity", "unit", "primary_stat", *STAT_KEYS))
# Numbers a cell reports in CSV, per aggregate, after the plain case of one run per cell.
_CSV_FIELDS = {
    "mean-std": ("mean", "std", "n"),
    "rpg": ("mean", "median", "min", "max", "n"),
    "median": ("median", "n"),
}
_AGGREGATE_TEXT = {"mean-std": "mean ± std", "rpg": "mean, median (min, max)", "median": "median"}
MISSING = "-"

Key = tuple[str, str, str]  # (row label, column label, quantity)


class NotInResultsError(UnknownNameError):
    """A metric, quantity or field that none of the given records has; lists those present."""

    def __init__(
        self, kind: str, name: str, present: Iterable[str], scope: str = "records", plural: str = ""
    ) -> None:
        super().__init__(kind, name, present)
        close = difflib.get_close_matches(name, self.known, n=1, cutoff=0.5)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        listing = ", ".join(self.known) if self.known else "none"
        plural = plural or f"{kind}s"
        self.args = (f"no {scope} have {kind} '{name}'{hint} ({plural} present: {listing})",)


# --------------------------------------------------------------------------------------------
# cells and tables


@dataclass(frozen=True)
class Cell:
    """The values of one (row, column, quantity): one per run, in input order."""

    values: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.values)

    @property
    def mean(self) -> float:
        return pystats.fmean(self.values) if self.values else math.nan

    @property
    def std(self) -> float:
        """Sample standard deviation over runs (``ddof=1``); NaN for fewer than two runs."""
        return pystats.stdev(self.values) if self.n >= 2 else math.nan

    @property
    def median(self) -> float:
        return pystats.median(self.values) if self.values else math.nan

    @property
    def min(self) -> float:
        return min(self.values) if self.values else math.nan

    @property
    def max(self) -> float:
        return max(self.values) if self.values else math.nan

    def central(self, aggregate: str) -> float:
        """The value a cell is ranked by: its median for ``median``, else its mean."""
        return self.median if aggregate == "median" else self.mean


@dataclass(frozen=True)
class Table:
    """A pivoted table of one metric, for :func:`to_markdown`, :func:`to_latex` and :func:`to_csv`.

    ``columns`` lists (column label, quantity) pairs in display order, grouped by column label;
    ``cells`` maps (row label, column label, quantity) to the runs found there (absent: no record).
    ``protocol`` maps ``align``, ``sync`` and ``max_diff`` to the distinct values in the records.
    """

    metric: str
    rows: str
    cols: str
    aggregate: str
    row_labels: tuple[str, ...]
    columns: tuple[tuple[str, str], ...]
    cells: dict[Key, Cell]
    units: dict[str, str]
    stats: dict[str, str]
    protocol: dict[str, tuple[Any, ...]]

    @property
    def quantities(self) -> tuple[str, ...]:
        """The quantities in the table, in display order."""
        return tuple(dict.fromkeys(q for _, q in self.columns))

    @property
    def col_labels(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(c for c, _ in self.columns))

    @property
    def aggregated(self) -> bool:
        """Whether any cell holds more than one run."""
        return any(cell.n > 1 for cell in self.cells.values())

    def cell(self, row: str, col: str, quantity: str) -> Cell:
        return self.cells.get((row, col, quantity), Cell(()))

    def frame(self) -> Any:
        """The table as a pandas DataFrame.

        Index: the row labels (named after ``rows``). Columns: a (column, quantity, field)
        MultiIndex with fields ``mean std median min max n``.
        """
        import pandas as pd

        fields = ("mean", "std", "median", "min", "max", "n")
        data = {
            (col, q, f): [getattr(self.cell(r, col, q), f) for r in self.row_labels]
            for col, q in self.columns
            for f in fields
        }
        index = pd.Index(list(self.row_labels), name=self.rows)
        frame = pd.DataFrame(data, index=index)
        frame.columns = pd.MultiIndex.from_tuples(
            list(data), names=[self.cols, "quantity", "field"]
        )
        return frame


# --------------------------------------------------------------------------------------------
# loading


def find_record_files(paths: Sequence[str | Path]) -> list[tuple[Path, bool]]:
    """Expand paths into JSON files, each with whether it was named explicitly.

    A file is taken as is; a folder is searched recursively for ``*.json`` (``results.json`` of run
    directories included), in sorted order, skipping hidden folders.
    """
    found: list[tuple[Path, bool]] = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            files = sorted(p for p in path.rglob("*.json") if p.is_file() and not _hidden(p, path))
            found.extend((p, False) for p in files)
        elif path.exists():
            found.append((path, True))
        else:
            raise InputFileError(path, "no such file or folder")
    return found


def _hidden(path: Path, root: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(root).parts)


def _looks_like_records(path: Path) -> bool:
    """Whether a JSON file found in a folder is meant as a record file (not e.g. config.json)."""
    if path.name == "results.json":
        return True
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    if isinstance(data, dict):
        data = data.get("records")
    return isinstance(data, list) and all(isinstance(r, dict) and "metric" in r for r in data)


def collect_records(paths: Sequence[str | Path]) -> list[dict[str, Any]]:
    """Read the records of every file and folder given; exact duplicates are dropped.

    Files named explicitly must be record files; in folders, ``results.json`` must be one, and
    other JSON files that are not record lists (``config.json`` of a run) are skipped.
    """
    from vibench.evaluation.records import load_records

    files = find_record_files(paths)
    if not files:
        raise VibenchError("no result files found in " + ", ".join(str(p) for p in paths))
    records: list[dict[str, Any]] = []
    seen: set[str] = set()
    skipped = 0
    for path, explicit in files:
        if not explicit and not _looks_like_records(path):
            skipped += 1
            continue
        for rec in load_records(path):
            fingerprint = json.dumps(rec, sort_keys=True, default=str)
            if fingerprint not in seen:
                seen.add(fingerprint)
                records.append(rec)
    if not records:
        note = f" ({skipped} JSON file(s) there are not record lists)" if skipped else ""
        raise VibenchError("no result records in " + ", ".join(str(p) for p in paths) + note)
    return records


# --------------------------------------------------------------------------------------------
# pivot


def pivot(
    records: Iterable[dict[str, Any]],
    rows: str = "method",
    cols: str = "sequence",
    metric: str = "ate",
    stat: str | None = None,
    quantity: str | None = None,
    aggregate: str = "mean-std",
) -> Table:
    """Pivot result records of one metric into a :class:`Table`.

    ``rows`` and ``cols`` name record fields (method, sequence, dataset, seed, align, label, ...).
    ``quantity`` picks one quantity of the metric; by default each quantity is a sub-column of
    every column. ``stat`` is the statistic shown (default: each record's ``primary_stat``).
    ``aggregate`` says how several runs in one cell are summarised: ``mean-std``, ``rpg``
    ("mean, median (min, max)") or ``median``.
    """
    records = list(records)
    if not records:
        raise VibenchError("no result records to tabulate")
    if aggregate not in AGGREGATES:
        raise UnknownNameError("aggregate", aggregate, AGGREGATES)
    if stat is not None and stat not in STAT_KEYS:
        raise UnknownNameError("statistic", stat, STAT_KEYS)
    _check_fields(records, rows, cols)

    selected = _select(records, metric, quantity)
    cells, row_labels, columns = _group(selected, rows, cols, stat)
    _check_protocol(selected, rows, cols)
    return Table(
        metric=metric,
        rows=rows,
        cols=cols,
        aggregate=aggregate,
        row_labels=tuple(row_labels),
        columns=tuple(columns),
        cells=cells,
        units=_per_quantity(selected, lambda r: str(r.get("unit") or "")),
        stats=_per_quantity(selected, lambda r: _stat_of(r, stat)),
        protocol={k: _distinct(r.get(k) for r in selected) for k in PROTOCOL_KEYS},
    )


def _check_fields(records: list[dict[str, Any]], rows: str, cols: str) -> None:
    present = {k for r in records for k in r} - _NOT_GROUPABLE
    for option, name in (("rows", rows), ("cols", cols)):
        if name in _NOT_GROUPABLE:
            raise VibenchError(
                f"--{option} cannot be '{name}': quantities are sub-columns and statistics are the "
                "values (use --quantity and --stat to pick them)"
            )
        if name not in present:
            raise NotInResultsError("field", name, present)
    if rows == cols:
        raise VibenchError(f"--rows and --cols are both '{rows}'; pick two different fields")


def _select(
    records: list[dict[str, Any]], metric: str, quantity: str | None
) -> list[dict[str, Any]]:
    of_metric = [r for r in records if r.get("metric") == metric]
    if not of_metric:
        raise NotInResultsError("metric", metric, (str(r.get("metric")) for r in records))
    if quantity is None:
        return of_metric
    chosen = [r for r in of_metric if r.get("quantity") == quantity]
    if not chosen:
        present = (str(r["quantity"]) for r in of_metric)
        raise NotInResultsError("quantity", quantity, present, f"{metric} records", "quantities")
    return chosen


def _stat_of(record: dict[str, Any], stat: str | None) -> str:
    name = stat or record.get("primary_stat")
    if not name:
        raise VibenchError(
            f"record of {record.get('estimate', '?')} has no primary_stat; pass --stat "
            f"({', '.join(STAT_KEYS)})"
        )
    if name not in STAT_KEYS:
        raise UnknownNameError("statistic", str(name), STAT_KEYS)
    return str(name)


def _value(record: dict[str, Any], stat: str | None) -> float | None:
    value = record.get(_stat_of(record, stat))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def _label(value: Any) -> str:
    return MISSING if value is None else str(value)


def _group(
    records: list[dict[str, Any]], rows: str, cols: str, stat: str | None
) -> tuple[dict[Key, Cell], list[str], list[tuple[str, str]]]:
    """Cells keyed by (row, col, quantity); labels in order of first appearance."""
    values: dict[Key, list[float]] = {}
    row_labels: dict[str, None] = {}
    col_labels: dict[str, None] = {}
    quantities: dict[str, None] = {}
    for rec in records:
        key = (_label(rec.get(rows)), _label(rec.get(cols)), str(rec["quantity"]))
        row_labels.setdefault(key[0])
        col_labels.setdefault(key[1])
        quantities.setdefault(key[2])
        bucket = values.setdefault(key, [])
        value = _value(rec, stat)
        if value is not None:
            bucket.append(value)
    cells = {k: Cell(tuple(v)) for k, v in values.items()}
    present = {(c, q) for _, c, q in cells}
    columns = [(c, q) for c in col_labels for q in quantities if (c, q) in present]
    return cells, list(row_labels), columns


def _check_protocol(records: list[dict[str, Any]], rows: str, cols: str) -> None:
    """Refuse to aggregate runs scored with different alignment or association into one cell."""
    seen: dict[Key, dict[str, Any]] = {}
    for rec in records:
        key = (_label(rec.get(rows)), _label(rec.get(cols)), str(rec["quantity"]))
        proto = {k: rec.get(k) for k in PROTOCOL_KEYS if k not in (rows, cols)}
        first = seen.setdefault(key, proto)
        for k, v in proto.items():
            if first[k] != v:
                raise VibenchError(
                    f"cell ({rows}={key[0]}, {cols}={key[1]}, {key[2]}) mixes {k} "
                    f"'{first[k]}' and '{v}'; give only results of one protocol, or make "
                    f"{k} the rows or columns (--rows {k})"
                )


def _per_quantity(
    records: list[dict[str, Any]], get: Callable[[dict[str, Any]], str]
) -> dict[str, str]:
    out: dict[str, dict[str, None]] = {}
    for rec in records:
        out.setdefault(str(rec["quantity"]), {}).setdefault(get(rec))
    return {q: "/".join(v for v in vals if v) for q, vals in out.items()}


def _distinct(values: Iterable[Any]) -> tuple[Any, ...]:
    return tuple(dict.fromkeys(v for v in values if v is not None))


# --------------------------------------------------------------------------------------------
# text shared by the renderers


def _fmt(value: float, decimals: int) -> str:
    return MISSING if not math.isfinite(value) else f"{value:.{decimals}f}"


def cell_text(cell: Cell, aggregate: str, decimals: int) -> str:
    """A cell as text: one run alone; several as ``mean ± std``, rpg's form, or their median."""
    if cell.n == 0:
        return MISSING
    if cell.n == 1:
        return _fmt(cell.values[0], decimals)
    mean, std, median, low, high = (
        _fmt(v, decimals) for v in (cell.mean, cell.std, cell.median, cell.min, cell.max)
    )
    if aggregate == "rpg":
        return f"{mean}, {median} ({low}, {high})"
    if aggregate == "median":
        return median
    return f"{mean} ± {std}"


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
    if len(ranked) < 2:
        return set(), set()
    low, high = min(ranked.values()), max(ranked.values())
    if low == high:
        return set(), set()
    best, worst = (high, low) if higher_is_better else (low, high)
    return {r for r, v in ranked.items() if v == best}, {r for r, v in ranked.items() if v == worst}


def _quantity_header(table: Table, quantity: str) -> str:
    unit = table.units.get(quantity, "")
    return f"{quantity} [{unit}]" if unit else quantity


def _metric_header(table: Table) -> str:
    """``ATE translation [m]``: the metric with its one quantity and unit."""
    (quantity,) = table.quantities
    return f"{table.metric.upper()} {_quantity_header(table, quantity)}"


def _number(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def describe(table: Table) -> str:
    """One sentence on what the numbers are: metric, statistic, aggregation, alignment, association.

    e.g. ``ATE translation [m], rmse; mean ± std over 3 runs; alignment se3; association nearest,
    max_diff 0.01 s.``
    """
    what = _metric_header(table) if len(table.quantities) == 1 else table.metric.upper()
    stats = list(dict.fromkeys(table.stats.values()))
    if len(stats) == 1:
        text = f"{what}, {stats[0]}"
    else:
        text = f"{what}, " + ", ".join(f"{s} ({q})" for q, s in table.stats.items())
    runs = sorted({c.n for c in table.cells.values() if c.n})
    if table.aggregated:
        n = str(runs[0]) if len(runs) == 1 else f"{runs[0]}-{runs[-1]}"
        text += f"; {_AGGREGATE_TEXT[table.aggregate]} over {n} runs"
    proto = table.protocol
    align = ", ".join(map(str, proto["align"])) or "unknown"
    sync = ", ".join(map(str, proto["sync"])) or "unknown"
    window = ", ".join(f"{_number(v)} s" for v in proto["max_diff"]) or "unknown"
    return text + f"; alignment {align}; association {sync}, max_diff {window}."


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
    return escape(f"{text} Bold: best ({better}) per column; ") + worst + escape(": worst.")


# --------------------------------------------------------------------------------------------
# Markdown


def _md_escape(text: str) -> str:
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
    header = [table.rows] + [
        c if single else f"{c} {_quantity_header(table, q)}" for c, q in table.columns
    ]
    lines = [
        _caption(table, caption, higher_is_better, "_italics_", _md_escape),
        "",
        _md_row(header),
        "|" + "|".join([":---"] + ["---:"] * len(table.columns)) + "|",
    ]
    column_marks = [marks(table, c, q, decimals, higher_is_better) for c, q in table.columns]
    for row in table.row_labels:
        cells = [_md_escape(row)]
        for (col, q), (best, worst) in zip(table.columns, column_marks, strict=True):
            text = cell_text(table.cell(row, col, q), table.aggregate, decimals)
            cells.append(f"**{text}**" if row in best else f"_{text}_" if row in worst else text)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _md_row(cells: list[str]) -> str:
    return "| " + " | ".join(_md_escape(c) for c in cells) + " |"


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
}


def latex_escape(text: str) -> str:
    """Escape LaTeX's specials (``& % $ # _ { } ~ ^ \\``) and write ``±`` as ``$\\pm$``."""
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
        r"\caption{"
        + _caption(table, caption, higher_is_better, r"\dotuline{dotted}", latex_escape)
        + "}",
    ]
    if label:
        lines.append(rf"\label{{{label}}}")
    lines += [rf"\begin{{tabular}}{{l{'r' * n}}}", r"\toprule", *_latex_header(table), r"\midrule"]
    column_marks = [marks(table, c, q, decimals, higher_is_better) for c, q in table.columns]
    for row in table.row_labels:
        cells = [latex_escape(row)]
        for (col, q), (best, worst) in zip(table.columns, column_marks, strict=True):
            text = latex_escape(cell_text(table.cell(row, col, q), table.aggregate, decimals))
            cells.append(
                rf"\textbf{{{text}}}"
                if row in best
                else rf"\dotuline{{{text}}}"
                if row in worst
                else text
            )
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def _latex_header(table: Table) -> list[str]:
    """Two header rows: column groups over quantities, or the metric over the columns."""
    n = len(table.columns)
    if len(table.quantities) == 1:
        top = [rf" & \multicolumn{{{n}}}{{c}}{{{latex_escape(_metric_header(table))}}} \\"]
        rules = [rf"\cmidrule(lr){{2-{n + 1}}}"]
        sub = [latex_escape(c) for c in table.col_labels]
        return top + rules + [" & ".join([latex_escape(table.rows), *sub]) + r" \\"]
    groups: list[tuple[str, int]] = []
    for col, _ in table.columns:
        if groups and groups[-1][0] == col:
            groups[-1] = (col, groups[-1][1] + 1)
        else:
            groups.append((col, 1))
    top, rules, start = [""], [], 2
    for col, width in groups:
        top.append(rf"\multicolumn{{{width}}}{{c}}{{{latex_escape(col)}}}")
        rules.append(rf"\cmidrule(lr){{{start}-{start + width - 1}}}")
        start += width
    sub = [latex_escape(_quantity_header(table, q)) for _, q in table.columns]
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
    if table.aggregated:
        fields = _CSV_FIELDS[table.aggregate]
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
        raise VibenchError(f"--decimals must be 0 or more, not {decimals}")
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
            f"{', '.join(SUFFIX_FORMATS)}); pass --format"
        )
    return SUFFIX_FORMATS[suffix]
