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


def _matches(rec: dict[str, Any], table: PublishedTable, row: PublishedRow, col: PublishedColumn) -> bool:
    task = row.task or table.task
    return (
        rec.get("method") == row.method
        and rec.get("task") == task
        and rec.get("dataset") == col.dataset
        and rec.get("sequence") == col.sequence
        and (col.split is None or rec.get("split") == col.split)
        and rec.get("metric") == col.metric
        and rec.get("quantity") == col.quantity
        and not rec.get("corruption")
        and (rec.get("scored") or "trajectory") in _scored_as(col)
        and _options_match(rec, row.options)
    )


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


def _row(table: PublishedTable, row: PublishedRow, records: list[dict[str, Any]]) -> PaperRow:
    if row.literature:
        return PaperRow(row, [None] * len(table.columns))
    matched = [[r for r in records if _matches(r, table, row, col)] for col in table.columns]
    settings: dict[str | None, int] = {}
    hashes: dict[str | None, str] = {}
    for cell in matched:
        for r in cell:
            key = _setting(r)
            settings[key] = settings.get(key, 0) + 1
            hashes.setdefault(key, str(r.get("config")))
    if not settings:
        return PaperRow(row, [None] * len(table.columns))
    shown = max(settings, key=lambda c: settings[c])
    others = [hashes[c] for c in settings if c != shown]
    cells = [_measure([r for r in cell if _setting(r) == shown]) for cell in matched]
    return PaperRow(row, cells, hashes[shown], others)


def paper_tables(records: list[dict[str, Any]], labels: list[str] | None = None) -> list[PaperTable]:
    """Every published table (or those of ``labels``) with the records' measured values."""
    tables = published_tables()
    chosen = labels if labels is not None else list(tables)
    return [PaperTable(tables[k], [_row(tables[k], r, records) for r in tables[k].rows]) for k in chosen]


# --------------------------------------------------------------------------------------------
# rendering


def _number(v: float | None, decimals: int) -> str:
    return "-" if v is None else f"{v:.{decimals}f}"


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
    best, second, loose = table.marks()
    header = ["method"] + [column_header(table, c) for c in cols]
    lines = [
        f"### {md_escape(table.label)}: {md_escape(table.source.title)}",
        "",
        md_escape(caption(table)),
        "",
        "| " + " | ".join(md_escape(h) for h in header) + " |",
        "|" + "|".join([":---"] + ["---:"] * len(cols)) + "|",
    ]
    for i, row in enumerate(table.rows):
        cells = [md_escape(row.label + (" (literature)" if row.source.literature else ""))]
        for j in range(len(cols)):
            ours, theirs = cell_texts(row.measured[j], row.source.values[j], decimals)
            if row.measured[j] is not None and (i, j) in best:
                ours = f"**{ours}**" + (" n.s." if (i, j) in loose else "")
            elif row.measured[j] is not None and (i, j) in second:
                ours = f"<u>{ours}</u>"
            cells.append(theirs if row.source.literature else f"{ours} / {theirs}")
        lines.append("| " + " | ".join(cells) + " |")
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
    best, second, loose = table.marks()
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
    for i, row in enumerate(table.rows):
        cells = [latex_escape(row.label + (" (literature)" if row.source.literature else ""))]
        for j in range(len(cols)):
            ours, theirs = (
                latex_escape(t) for t in cell_texts(row.measured[j], row.source.values[j], decimals)
            )
            if row.measured[j] is not None and (i, j) in best:
                ours = rf"\textbf{{{ours}}}" + (" n.s." if (i, j) in loose else "")
            elif row.measured[j] is not None and (i, j) in second:
                ours = rf"\uline{{{ours}}}"
            cells.append(theirs if row.source.literature else f"{ours} / {theirs}")
        lines.append(" & ".join(cells) + r" \\")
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
    built = paper_tables(records, list(labels) if labels else None)
    shown = built if labels else [t for t in built if t.measured]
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
