"""The paper's tables from vibench's records, with the published values beside them.

:func:`paper_tables` lays the records of a bench folder (or any records) into every table of
``published.yaml`` beside it (:mod:`vibench.results.paper.published`): the paper's rows and
columns, and per cell the measured value -- the run's primary statistic (median for ``med``/``rel``, RMSE for
``ate``/``atle``), its mean and spread over seeds -- beside the paper's number. A row is measured
where the records have its method with the row's options (``modules=F--``, ``auxnet=conv``) for
the column's task, dataset, split (any split testing the sequence where the paper names none),
sequence, metric and quantity, scored on what the column scores (the relative head's chained poses
for the MMTM table's relative ATE/ATLE). What a table lacks is listed (:attr:`PaperTable.not_run`),
never left silently blank. Where several configurations of a method match, the one with the
most runs is shown and the others named.

A cell holds only runs trained the paper's way (:mod:`vibench.results.paper.setup`: preset
``paper``, its epochs, input size and budget, the method's paper options); the others are left
out and the caption says so. With ``any_preset`` they are shown, each such cell marked ``§`` and
the caption naming the preset, epochs and input size of its runs; runs of different set-ups in
one cell are refused (:class:`~vibench.results.paper.setup.MixedSetupError`). A row or column the
paper does not describe well enough (``reproducible: false`` in the published file) shows
``n/r`` and its reason; a column that names no split is left blank where runs of several splits
test its sequence (the paper does not say which), and the caption says which.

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
from vibench.results.paper.captions import caption, column_header, row_label
from vibench.results.paper.published import PublishedColumn, PublishedRow, PublishedTable, published_tables
from vibench.results.paper.setup import (
    NOT_REPRODUCIBLE,
    OFF_PAPER,
    MixedSetupError,
    Setup,
    paper_budget_text,
    setup_of,
)

__all__ = ["caption", "column_header", "row_label"]  # rendered here, written in paper_captions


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
    setups: list[Setup | None] = field(default_factory=list)  # per column: its runs' set-up
    left_out: list[str] = field(default_factory=list)  # set-ups of runs left out (not the paper's)
    ambiguous: list[str] = field(default_factory=list)  # "MH_02 (default, loo-MH_02)": left blank

    @property
    def label(self) -> str:
        return self.source.label


@dataclass
class PaperTable:
    source: PublishedTable
    rows: list[PaperRow]
    any_preset: bool = False  # runs not trained the paper's way are shown (marked), not left out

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
        """The paper's rows (with a vibench method, reproducible) that have no measured cell here
        and no run left out."""
        return [
            r.label
            for r in self.rows
            if not r.source.literature
            and r.source.reproducible
            and not r.left_out
            and all(m is None for m in r.measured)
        ]

    @property
    def left_out(self) -> list[PaperRow]:
        """The rows some of whose runs were left out, not trained the paper's way."""
        return [r for r in self.rows if r.left_out]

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

        self.setups: dict[int, Setup] = {id(r): setup_of(r) for rs in self.cells.values() for r in rs}

    def matching(
        self, table: PublishedTable, row: PublishedRow, col: PublishedColumn
    ) -> list[dict[str, Any]]:
        import fnmatch

        key = (row.method, row.task or table.task, col.dataset, col.sequence, col.metric, col.quantity)
        split = row.split or col.split

        def split_ok(name: Any) -> bool:
            if split is not None:
                return name == split
            return not table.splits or any(fnmatch.fnmatchcase(str(name), p) for p in table.splits)

        return [
            r
            for r in self.cells.get(key, ())
            if split_ok(r.get("split"))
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


def _cells(
    table: PublishedTable, row: PublishedRow, index: _Index, any_preset: bool
) -> tuple[list[list[dict[str, Any]]], list[str], list[str]]:
    """Per column the records that may fill the row's cell, the set-ups left out (runs not
    trained the paper's way, unless ``any_preset``) and the columns left blank because runs of
    several splits test their sequence."""
    left_out: dict[str, None] = {}
    ambiguous: list[str] = []
    cells: list[list[dict[str, Any]]] = []
    for col in table.columns:
        cell = index.matching(table, row, col) if col.reproducible else []
        if not any_preset:
            for r in cell:
                if not index.setups[id(r)].paper:
                    left_out[index.setups[id(r)].text()] = None
            cell = [r for r in cell if index.setups[id(r)].paper]
        setups = sorted({index.setups[id(r)].text() for r in cell})
        if len(setups) > 1:
            raise MixedSetupError(
                f"{table.label}, row '{row.label}', column {col.sequence} {col.header}: runs of "
                f"{len(setups)} training set-ups in one cell ({' | '.join(setups)}); keep one with "
                "`only=preset=paper` (or another preset)"
            )
        splits = sorted({str(r.get("split")) for r in cell})
        if row.split is None and col.split is None and len(splits) > 1:
            ambiguous.append(f"{col.sequence} ({', '.join(splits)})")
            cell = []
        cells.append(cell)
    return cells, list(left_out), list(dict.fromkeys(ambiguous))


def _row(table: PublishedTable, row: PublishedRow, index: _Index, any_preset: bool = False) -> PaperRow:
    empty: list[Measured | None] = [None] * len(table.columns)
    if row.literature or not row.reproducible:
        return PaperRow(row, empty)
    matched, left_out, ambiguous = _cells(table, row, index, any_preset)
    settings: dict[str | None, int] = {}
    hashes: dict[str | None, str] = {}
    for cell in matched:
        for r in cell:
            key = index.settings[id(r)]
            settings[key] = settings.get(key, 0) + 1
            hashes.setdefault(key, str(r.get("config")))
    if not settings:
        return PaperRow(row, empty, left_out=left_out, ambiguous=ambiguous)
    shown = max(settings, key=lambda c: settings[c])
    others = [hashes[c] for c in settings if c != shown]
    kept = [[r for r in cell if index.settings[id(r)] == shown] for cell in matched]
    setups = [index.setups[id(cell[0])] if cell else None for cell in kept]
    return PaperRow(
        row, [_measure(cell) for cell in kept], hashes[shown], others, setups, left_out, ambiguous
    )


def paper_tables(
    records: list[dict[str, Any]], labels: list[str] | None = None, any_preset: bool = False
) -> list[PaperTable]:
    """Every published table (or those of ``labels``) with the records' measured values: only
    runs trained the paper's way, unless ``any_preset`` (then marked)."""
    import warnings

    tables = published_tables()
    chosen = labels if labels is not None else list(tables)
    index = _Index(records)
    built = [
        PaperTable(tables[k], [_row(tables[k], r, index, any_preset) for r in tables[k].rows], any_preset)
        for k in chosen
    ]
    left = sum(len(t.left_out) for t in built)
    if left:
        warnings.warn(
            f"{left} row(s) of the paper's tables have runs not trained the paper's way, left out "
            "(`any_preset` shows them, marked)",
            stacklevel=2,
        )
    return built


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
            if not (row.source.reproducible and table.source.columns[j].reproducible):
                ours = NOT_REPRODUCIBLE
            setup = row.setups[j] if row.setups else None
            if measured is not None and setup is not None and not setup.paper:
                ours += f" {OFF_PAPER}"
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


def cell_texts(m: Measured | None, published: float | None, decimals: int) -> tuple[str, str]:
    """(measured text, published text)."""
    if m is None:
        ours = "not run"
    elif len(m.values) > 1:
        ours = f"{m.mean:.{decimals}f} ± {m.std:.{decimals}f}"
    else:
        ours = f"{m.mean:.{decimals}f}"
    return ours, _number(published, decimals + 1)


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
    records: list[dict[str, Any]],
    fmt: str,
    labels: list[str] | None = None,
    decimals: int = 3,
    any_preset: bool = False,
) -> str:
    """Markdown or LaTeX of the paper's tables: those of ``labels`` (run or not), else every
    table with a measured cell, then a line naming the tables with none."""
    return render_paper(build_paper(records, labels, any_preset), fmt, bool(labels), decimals, records)


def build_paper(
    records: list[dict[str, Any]], labels: list[str] | None = None, any_preset: bool = False
) -> list[PaperTable]:
    """:func:`paper_tables` of the labels given (each checked), else of every table."""
    from vibench.errors import UnknownNameError

    known = published_tables()
    for label in labels or ():
        if label not in known:
            raise UnknownNameError("table of the paper", label, known)
    return paper_tables(records, list(labels) if labels else None, any_preset)


def render_paper(
    built: list[PaperTable],
    fmt: str,
    every: bool = False,
    decimals: int = 3,
    records: list[dict[str, Any]] | None = None,
) -> str:
    """Markdown or LaTeX of built tables: all of them (``every``), else those with a measured
    cell, then a line naming the others (and the datasets of ``records`` where none matched)."""
    shown = built if every else [t for t in built if t.measured]
    render = paper_markdown if fmt == "markdown" else paper_latex
    parts = [render(t, decimals) for t in shown]
    lines = []
    left = [t.label for t in built if not t.measured and t not in shown and t.left_out]
    if left:
        lines.append(
            "The paper's tables whose runs here were all left out, not trained the paper's way "
            f"({paper_budget_text()}): " + ", ".join(left) + "."
        )
    missing = [t.label for t in built if not t.measured and t not in shown and not t.left_out]
    if missing:
        lines.append(
            "The paper's tables with no runs in these records (not run): " + ", ".join(missing) + "."
        )
    if not shown:
        lines.insert(0, "No run in these records matches a table of the paper." + data_note(built, records))
    for note in lines:
        parts.append(note + "\n" if fmt == "markdown" else f"% {note}\n")
    return "\n".join(parts)


def data_note(built: list[PaperTable], records: list[dict[str, Any]] | None) -> str:
    """Where records are on datasets none of the paper's tables is: say so."""
    mine = sorted({str(r.get("dataset")) for r in records or () if r.get("dataset")})
    paper = sorted({c.dataset for t in built for c in t.source.columns})
    others = [d for d in mine if d not in paper]
    if not others:
        return ""
    return (
        f" Their runs are on {', '.join(others)}; the paper's tables are on {', '.join(paper)}, "
        "so nothing here reproduces a published number."
    )
