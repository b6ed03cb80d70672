"""The paper's tables from vibench's records, with the published values beside them.

:func:`paper_tables` lays the records of a bench folder (or any records) into every table of
``vibench/published.yaml`` (:mod:`vibench.results.published`): the paper's rows and columns, and
per cell the measured value -- the run's primary statistic (median for ``med``/``rel``, RMSE for
``ate``/``atle``), its mean and spread over seeds -- beside the paper's number. A row is measured
where the records have its method with the row's options (``modules=F--``, ``auxnet=conv``) for
the column's task, dataset, split (any split testing the sequence where the paper names none),
sequence, metric and quantity, scored on what the column scores (the relative head's chained poses
for the MMTM table's relative ATE/ATLE). What a table lacks is listed (:attr:`PaperTable.not_run`),
never left silently blank. Where several configurations of a method match, the one with the
most runs is shown and the others named.

Best and second (lowest mean over seeds, per column, among measured rows) are marked as the paper
marks them; a best whose lead over the second is not significant (Welch's t on the log values
over seeds, 5 %) carries "n.s." -- with a few seeds, a ranking is often not a finding.

:func:`paper_markdown` and :func:`paper_latex` render one table. Plain Python (numpy, scipy via
:mod:`vibench.results.stats`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from vibench.results.labels import RELATIVE_HEAD
from vibench.results.published import PublishedColumn, PublishedRow, PublishedTable, published_tables


@dataclass(frozen=True)
class Measured:
    """A column's measured values of one row: one per seed (mean over the seed's records)."""

    values: tuple[float, ...]
    seeds: tuple[Any, ...]

    @property
    def mean(self) -> float:
        return sum(self.values) / len(self.values)

    @property
    def std(self) -> float:
        n = len(self.values)
        if n < 2:
            return math.nan
        m = self.mean
        return math.sqrt(sum((v - m) ** 2 for v in self.values) / (n - 1))


@dataclass
class PaperRow:
    source: PublishedRow
    measured: list[Measured | None]
    config: str | None = None  # the configuration hash shown, where records name one
    others: list[str] = field(default_factory=list)  # other matching configurations, not shown

    @property
    def label(self) -> str:
        return self.source.label


@dataclass
class PaperTable:
    source: PublishedTable
    rows: list[PaperRow]

    @property
    def label(self) -> str:
        return self.source.label

    def row_of(self, label: str) -> PaperRow:
        """The row of the paper's label ``label``."""
        for row in self.rows:
            if row.label == label:
                return row
        raise KeyError(f"{self.label} has no row '{label}'")

    @property
    def measured(self) -> bool:
        return any(m is not None for r in self.rows for m in r.measured)

    @property
    def not_run(self) -> list[str]:
        """The paper's rows (with a vibench method) that have no measured cell here."""
        return [r.label for r in self.rows if not r.source.literature and all(m is None for m in r.measured)]

    def marks(self) -> tuple[set[tuple[int, int]], set[tuple[int, int]], set[tuple[int, int]]]:
        """(best, second, best-not-significant) as (row index, column index) of measured cells."""
        from vibench.results.stats import unpaired_gain

        best: set[tuple[int, int]] = set()
        second: set[tuple[int, int]] = set()
        loose: set[tuple[int, int]] = set()
        for j in range(len(self.source.columns)):
            ranked = sorted((m.mean, i) for i, r in enumerate(self.rows) if (m := r.measured[j]) is not None)
            if len(ranked) < 2:
                continue
            (_, first), (_, runner_up) = ranked[0], ranked[1]
            best.add((first, j))
            second.add((runner_up, j))
            a, b = self.rows[first].measured[j], self.rows[runner_up].measured[j]
            assert a is not None and b is not None
            gain = unpaired_gain(a.values, b.values)
            if not gain.significant:
                loose.add((first, j))
        return best, second, loose


def _scored_as(column: PublishedColumn) -> set[str]:
    if column.predictions == "relative":
        return {RELATIVE_HEAD}
    if column.metric == "rel":  # an apr model's relative error is its head's (vibench predict)
        return {RELATIVE_HEAD, "trajectory"}
    return {"trajectory"}


def _options_match(rec: dict[str, Any], options: dict[str, Any]) -> bool:
    if not options:
        return True
    values = rec.get("config_values")
    if not isinstance(values, dict):
        return False
    return all(str(values.get(k)).lower() == str(v).lower() for k, v in options.items())


#: (method, task, dataset, sequence, metric, quantity): a record's cell, a column's for a row
CellKey = tuple[Any, Any, Any, Any, Any, Any]
_KEY_FIELDS = ("method", "task", "dataset", "sequence", "metric", "quantity")


class _Index:
    """The clean (uncorrupted) records by method, task, dataset, sequence, metric and quantity,
    each with its row setting (:func:`_setting`) computed once."""

    def __init__(self, records: list[dict[str, Any]]) -> None:
        self.cells: dict[CellKey, list[dict[str, Any]]] = {}
        self.settings: dict[int, str | None] = {}
        for rec in records:
            if rec.get("corruption"):
                continue
            key: CellKey = tuple(rec.get(k) for k in _KEY_FIELDS)  # type: ignore[assignment]
            self.cells.setdefault(key, []).append(rec)
            self.settings[id(rec)] = _setting(rec)

    def matching(
        self, table: PublishedTable, row: PublishedRow, col: PublishedColumn
    ) -> list[dict[str, Any]]:
        key = (row.method, row.task or table.task, col.dataset, col.sequence, col.metric, col.quantity)
        return [
            r
            for r in self.cells.get(key, ())
            if (col.split is None or r.get("split") == col.split)
            and (r.get("scored") or "trajectory") in _scored_as(col)
            and _options_match(r, row.options)
        ]


def _value(rec: dict[str, Any]) -> float | None:
    stat = rec.get("primary_stat") or "median"
    v = rec.get(stat)
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def _measure(records: list[dict[str, Any]]) -> Measured | None:
    by_seed: dict[Any, list[float]] = {}
    for rec in records:
        v = _value(rec)
        if v is not None:
            by_seed.setdefault(rec.get("seed"), []).append(v)
    if not by_seed:
        return None
    seeds = tuple(sorted(by_seed, key=str))
    return Measured(tuple(sum(by_seed[s]) / len(by_seed[s]) for s in seeds), seeds)


#: configuration values that differ between the columns of one row (a cross-validated row trains
#: once per split): left out when telling a row's configurations apart
_PER_COLUMN = ("task", "dataset", "split", "data")


def _setting(rec: dict[str, Any]) -> str | None:
    """A row's configuration across its columns: the run's values but the dataset and split,
    a baseline run folder given as an option counted by its method (each split starts from its
    own baseline runs)."""
    import json

    from vibench.results.labels import RUN_FOLDER

    values = rec.get("config_values")
    if not isinstance(values, dict):
        return rec.get("config")
    kept = {}
    for k, v in values.items():
        if k in _PER_COLUMN:
            continue
        match = RUN_FOLDER.search(v) if isinstance(v, str) else None
        kept[k] = f"run of {match.group(1)}" if match else v
    return json.dumps(kept, sort_keys=True, default=str)


def _row(table: PublishedTable, row: PublishedRow, index: _Index) -> PaperRow:
    if row.literature:
        return PaperRow(row, [None] * len(table.columns))
    matched = [index.matching(table, row, col) for col in table.columns]
    settings: dict[str | None, int] = {}
    hashes: dict[str | None, str] = {}
    for cell in matched:
        for r in cell:
            key = index.settings[id(r)]
            settings[key] = settings.get(key, 0) + 1
            hashes.setdefault(key, str(r.get("config")))
    if not settings:
        return PaperRow(row, [None] * len(table.columns))
    shown = max(settings, key=lambda c: settings[c])
    others = [hashes[c] for c in settings if c != shown]
    cells = [_measure([r for r in cell if index.settings[id(r)] == shown]) for cell in matched]
    return PaperRow(row, cells, hashes[shown], others)


def paper_tables(records: list[dict[str, Any]], labels: list[str] | None = None) -> list[PaperTable]:
    """Every published table (or those of ``labels``) with the records' measured values."""
    tables = published_tables()
    chosen = labels if labels is not None else list(tables)
    index = _Index(records)
    return [PaperTable(tables[k], [_row(tables[k], r, index) for r in tables[k].rows]) for k in chosen]


# --------------------------------------------------------------------------------------------
# rendering


def _number(v: float | None, decimals: int) -> str:
    return "-" if v is None else f"{v:.{decimals}f}"


def marked_cells(table: PaperTable, decimals: int) -> list[list[tuple[str, str, str]]]:
    """Per row, per column: (measured text, published text, mark), the mark ``best``,
    ``best n.s.``, ``second`` or ``""``; the renderers only wrap them."""
    best, second, loose = table.marks()
    out = []
    for i, row in enumerate(table.rows):
        cells = []
        for j, measured in enumerate(row.measured):
            ours, theirs = cell_texts(measured, row.source.values[j], decimals)
            mark = ""
            if measured is not None and (i, j) in best:
                mark = "best n.s." if (i, j) in loose else "best"
            elif measured is not None and (i, j) in second:
                mark = "second"
            cells.append((ours, theirs, mark))
        out.append(cells)
    return out


def render_cell(ours: str, theirs: str, mark: str, literature: bool, bold: str, under: str) -> str:
    """``ours / theirs`` with the mark as ``bold`` / ``under`` format strings ({} the text);
    a literature row shows the published value only."""
    if literature:
        return theirs
    if mark.startswith("best"):
        ours = bold.format(ours) + (" n.s." if mark == "best n.s." else "")
    elif mark == "second":
        ours = under.format(ours)
    return f"{ours} / {theirs}"


def row_label(row: PaperRow) -> str:
    return row.label + (" (literature)" if row.source.literature else "")


def cell_texts(m: Measured | None, published: float | None, decimals: int) -> tuple[str, str]:
    """(measured text, published text)."""
    if m is None:
        ours = "not run"
    elif len(m.values) > 1:
        ours = f"{m.mean:.{decimals}f} ± {m.std:.{decimals}f}"
    else:
        ours = f"{m.mean:.{decimals}f}"
    return ours, _number(published, decimals + 1)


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


def paper_markdown(table: PaperTable, decimals: int = 3) -> str:
    from vibench.results.formats import md_escape

    cols = table.source.columns
    header = ["method"] + [column_header(table, c) for c in cols]
    lines = [
        f"### {md_escape(table.label)}: {md_escape(table.source.title)}",
        "",
        md_escape(caption(table)),
        "",
        "| " + " | ".join(md_escape(h) for h in header) + " |",
        "|" + "|".join([":---"] + ["---:"] * len(cols)) + "|",
    ]
    for row, cells in zip(table.rows, marked_cells(table, decimals), strict=True):
        lit = row.source.literature
        texts = [render_cell(o, t, m, lit, "**{}**", "<u>{}</u>") for o, t, m in cells]
        lines.append("| " + " | ".join([md_escape(row_label(row)), *texts]) + " |")
    return "\n".join(lines) + "\n"


def column_header(table: PaperTable, col: PublishedColumn) -> str:
    datasets = {c.dataset for c in table.source.columns}
    where = col.sequence if len(datasets) == 1 else f"{col.dataset} {col.sequence}"
    extra = " rel. head" if col.predictions == "relative" else ""
    return f"{where} {col.header}{extra} [{col.unit}]"


def paper_latex(table: PaperTable, decimals: int = 3) -> str:
    """A ``table*`` float (booktabs, ulem's ``\\uline`` for the second best): measured / paper."""
    from vibench.results.formats import latex_escape

    cols = table.source.columns
    lines = [
        r"% needs \usepackage{booktabs} and \usepackage[normalem]{ulem}",
        r"\begin{table*}[t]",
        r"\centering",
        r"\scriptsize",
        r"\caption{" + latex_escape(caption(table)) + "}",
        rf"\label{{vibench-{table.label.replace('_', '-')}}}",
        rf"\begin{{tabular}}{{l{'r' * len(cols)}}}",
        r"\toprule",
        " & ".join(["method"] + [latex_escape(column_header(table, c)) for c in cols]) + r" \\",
        r"\midrule",
    ]
    for row, cells in zip(table.rows, marked_cells(table, decimals), strict=True):
        lit = row.source.literature
        texts = [
            render_cell(latex_escape(o), latex_escape(t), m, lit, r"\textbf{{{}}}", r"\uline{{{}}}")
            for o, t, m in cells
        ]
        lines.append(" & ".join([latex_escape(row_label(row)), *texts]) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table*}"]
    return "\n".join(lines) + "\n"


def paper_text(
    records: list[dict[str, Any]], fmt: str, labels: list[str] | None = None, decimals: int = 3
) -> str:
    """Markdown or LaTeX of the paper's tables: those of ``labels`` (run or not), else every
    table with a measured cell, then a line naming the tables with none."""
    from vibench.errors import UnknownNameError

    known = published_tables()
    for label in labels or ():
        if label not in known:
            raise UnknownNameError("table of the paper", label, known)
    return render_paper(paper_tables(records, list(labels) if labels else None), fmt, bool(labels), decimals)


def render_paper(built: list[PaperTable], fmt: str, every: bool = False, decimals: int = 3) -> str:
    """Markdown or LaTeX of built tables: all of them (``every``), else those with a measured
    cell, then a line naming the others."""
    shown = built if every else [t for t in built if t.measured]
    render = paper_markdown if fmt == "markdown" else paper_latex
    parts = [render(t, decimals) for t in shown]
    missing = [t.label for t in built if not t.measured and t not in shown]
    if missing:
        note = "The paper's tables with no runs in these records (not run): " + ", ".join(missing) + "."
        parts.append(note + "\n" if fmt == "markdown" else f"% {note}\n")
    if not shown:
        parts.insert(
            0, "No run in these records matches a table of the paper.\n" if fmt == "markdown" else ""
        )
    return "\n".join(parts)
