"""Result records -> a :class:`Table`: one metric pivoted into rows, column groups and quantities.

:func:`pivot` turns a list of result records (:mod:`vibench.results.records`) into a
:class:`Table`: one row per value of ``rows`` (default: method), one column group per value of
``cols`` (default: sequence) and, inside each group, one column per quantity of the metric (ATE:
translation, rotation; med: position, orientation; ...), as in the paper's tables. Several records
that land in one cell (several seeds of one method) are kept as the cell's runs; the renderers
(:mod:`vibench.results.formats`) summarise them as mean ± std, as rpg's "mean, median (min, max)"
or as their median, and :mod:`vibench.results.comparison` compares methods over their seeds.

Conventions:

* std over runs is the sample standard deviation (``ddof=1``); a cell of one run shows its value
  alone.
* Records whose statistic is missing or not finite (``null`` in JSON) are left out of their cell.
* A method whose records come from several configurations is one label per configuration, never
  one averaged row (:func:`label_configurations`).

This module imports neither numpy nor pandas at import time, and never torch.
"""

from __future__ import annotations

import math
import re
import statistics as pystats
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from vibench.errors import UnknownNameError, VibenchError
from vibench.results.labels import (
    label_configurations,
    method_axis,
    run_starts,
)
from vibench.results.records import (
    PHYSICS_START_SELECTED,
    PROTOCOL_KEYS,
    START_SELECTED,
    STAT_KEYS,
    NotInResultsError,
)
from vibench.results.records import label as _label

AGGREGATES = ("mean-std", "rpg", "median")
# Fields that cannot be rows or columns: quantities are the sub-columns, statistics are the values.
_NOT_GROUPABLE = frozenset(("metric", "quantity", "unit", "primary_stat", *STAT_KEYS))

Key = tuple[str, str, str]  # (row label, column label, quantity)


# --------------------------------------------------------------------------------------------
# cells and tables


@dataclass(frozen=True)
class Cell:
    """The values of one (row, column, quantity): one per run, in input order."""

    values: tuple[float, ...]
    #: the seed of each value (None where unknown), in the same order
    seeds: tuple[Any, ...] = ()
    #: why the runs of this cell without a number have none (a record's NaN, e.g. zero motion's
    #: ATE: a degenerate alignment): one reason per such run, from the record's ``note``
    undefined: tuple[str, ...] = ()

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

    def interval(self, level: float) -> tuple[float, float]:
        """Student's t interval of the mean over the cell's runs (:func:`~vibench.results.stats.
        t_interval`); for an average cell its values are per-seed averages, so the interval is
        over seeds, the unit of replication. NaN for fewer than two runs."""
        from vibench.results import stats

        return stats.t_interval(self.values, level)

    def by_seed(self) -> dict[Any, float] | None:
        """Mean value per seed, or None when a seed is unknown."""
        if len(self.seeds) != len(self.values) or any(s is None for s in self.seeds):
            return None
        out: dict[Any, list[float]] = {}
        for seed, value in zip(self.seeds, self.values, strict=True):
            out.setdefault(seed, []).append(value)
        return {k: pystats.fmean(v) for k, v in out.items()}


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
    #: confidence level (percent) of the t-intervals shown, None: none shown
    ci: float | None = None
    #: "rows" or "cols": the axis of the methods; best and worst are marked along it
    method_axis: str = "rows"
    #: labels on the method axis built from fewer runs than the others in some cell
    fewer: frozenset[str] = frozenset()
    #: label of the average over the other axis (a column, or a row when methods are columns)
    average: str | None = None
    #: the presets of the runs in the table (records of ``vibench train``), e.g. ("quick",)
    presets: tuple[str, ...] = ()
    #: labels on the method axis with a run whose reported model is its start (epoch 0 selected,
    #: e.g. a fusion run with ``--epochs 0``: the numbers are its initialisation's)
    start: frozenset[str] = frozenset()
    #: those of :attr:`start` whose runs' start is a physics reference that no trained epoch beat
    #: on validation (``selected: epoch 0 = physics start``)
    physics_start: frozenset[str] = frozenset()
    #: per label on the method axis, the methods its runs started from (a fusion method's
    #: baselines, from the run folders in its options): its seeds pair with theirs
    starts: dict[str, frozenset[str]] = field(default_factory=dict)
    #: labels on the method axis with a run made by other code than the bench's current code,
    #: reused on purpose (``vibench bench --accept-stale``; the record's ``code_stale``)
    stale: frozenset[str] = frozenset()

    @property
    def method_labels(self) -> tuple[str, ...]:
        return self.row_labels if self.method_axis == "rows" else self.col_labels

    def method_cell(self, method: str, other: str, quantity: str) -> Cell:
        """The cell of ``method`` at ``other`` (a label of the other axis), in either layout."""
        if self.method_axis == "rows":
            return self.cell(method, other, quantity)
        return self.cell(other, method, quantity)

    @property
    def other_labels(self) -> tuple[str, ...]:
        """Labels of the axis that is not the methods' (the average excluded)."""
        labels = self.col_labels if self.method_axis == "rows" else self.row_labels
        return tuple(x for x in labels if x != self.average)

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

    @property
    def undefined_reasons(self) -> tuple[str, ...]:
        """The distinct reasons of the cells that have runs but no number (each cell's runs all
        NaN), in order: the footnote of their mark."""
        return tuple(dict.fromkeys(r for c in self.cells.values() if c.n == 0 for r in c.undefined))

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
        if self.ci is not None:
            for col, q in self.columns:
                bounds = [self.cell(r, col, q).interval(self.ci) for r in self.row_labels]
                data[(col, q, "ci_low")] = [b[0] for b in bounds]
                data[(col, q, "ci_high")] = [b[1] for b in bounds]
        index = pd.Index(list(self.row_labels), name=self.rows)
        frame = pd.DataFrame(data, index=index)
        frame.columns = pd.MultiIndex.from_tuples(list(data), names=[self.cols, "quantity", "field"])
        return frame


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
    ci: float | None = None,
    average: bool = False,
) -> Table:
    """Pivot result records of one metric into a :class:`Table`.

    ``rows`` and ``cols`` name record fields (method, sequence, dataset, seed, align, label, ...).
    ``quantity`` picks one quantity of the metric; by default each quantity is a sub-column of
    every column. ``stat`` is the statistic shown (default: each record's ``primary_stat``).
    ``aggregate`` says how several runs in one cell are summarised: ``mean-std``, ``rpg``
    ("mean, median (min, max)") or ``median``.

    Methods are compared along the *method axis*: the columns when ``cols`` is ``method`` (or
    ``label``/``estimate``) and ``rows`` is not, else the rows. A method whose records come from
    several configurations (runs with different resolved settings, see
    :func:`collect_records`) or corruptions gets one label per configuration
    (:func:`label_configurations`),
    never one averaged row. ``ci`` (a level in percent) adds t-intervals of the mean to the cells;
    ``average`` adds the average over the other axis (per seed, then over seeds).
    """
    records = list(records)
    if not records:
        raise VibenchError("no result records to tabulate")
    if aggregate not in AGGREGATES:
        raise UnknownNameError("aggregate", aggregate, AGGREGATES)
    if stat is not None and stat not in STAT_KEYS:
        raise UnknownNameError("statistic", stat, STAT_KEYS)
    _check_fields(records, rows, cols)
    if ci is not None:
        from vibench.results.stats import check_level

        check_level(ci)

    selected = _select(records, metric, quantity)
    axis = method_axis(rows, cols)
    if (rows if axis == "rows" else cols) == "method":
        selected = label_configurations(selected, cols if axis == "rows" else rows)
    cells, row_labels, columns = _group(selected, rows, cols, stat)
    _check_protocol(selected, rows, cols)
    average_label = None
    if average:
        average_label = _average_label(rows if axis == "cols" else cols, row_labels, columns)
        row_labels, columns = _add_average(cells, row_labels, columns, axis, average_label)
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
        ci=ci,
        method_axis=axis,
        fewer=_fewer(cells, row_labels, columns, axis),
        average=average_label,
        presets=_distinct(r.get("preset") for r in selected if r.get("preset")),
        start=frozenset(
            str(r.get(rows if axis == "rows" else cols))
            for r in selected
            if r.get("selected") in (START_SELECTED, PHYSICS_START_SELECTED)
        ),
        physics_start=frozenset(
            str(r.get(rows if axis == "rows" else cols))
            for r in selected
            if r.get("selected") == PHYSICS_START_SELECTED
        ),
        starts=run_starts(selected, rows if axis == "rows" else cols),
        stale=frozenset(
            str(r.get(rows if axis == "rows" else cols)) for r in selected if r.get("code_stale")
        ),
    )


def _average_label(field: str, row_labels: list[str], columns: list[tuple[str, str]]) -> str:
    label = "average" if field != "sequence" else "average over sequences"
    taken = set(row_labels) | {c for c, _ in columns}
    return label if label not in taken else f"{label} *"


def _add_average(
    cells: dict[Key, Cell],
    row_labels: list[str],
    columns: list[tuple[str, str]],
    axis: str,
    label: str,
) -> tuple[list[str], list[tuple[str, str]]]:
    """Add the average over the other axis for every method and quantity (in ``cells``).

    Per seed that every label of the other axis has, the mean over those labels; the cell holds
    those per-seed averages (so its ± and its interval are over seeds). Without seeds, the mean of
    the cell means (one value). A method missing at some label gets no average.
    """
    quantities = list(dict.fromkeys(q for _, q in columns))
    col_labels = list(dict.fromkeys(c for c, _ in columns))
    methods, others = (row_labels, col_labels) if axis == "rows" else (col_labels, row_labels)
    for m in methods:
        for q in quantities:
            keys = {o: (m, o, q) if axis == "rows" else (o, m, q) for o in others}
            line = [cells[keys[o]] for o in others if keys[o] in cells]
            if len(line) != len(others):
                continue
            key = (m, label, q) if axis == "rows" else (label, m, q)
            if any(c.n == 0 for c in line):
                reasons = tuple(r for c in line if c.n == 0 for r in c.undefined)
                if all(c.n == 0 and c.undefined for c in line):  # no value anywhere: say why
                    cells[key] = Cell((), (), reasons)
                continue
            by_seed = [c.by_seed() for c in line]
            per_seed = [p for p in by_seed if p is not None]
            common = set.intersection(*(set(p) for p in per_seed)) if len(per_seed) == len(by_seed) else set()
            if common:
                order = sorted(common, key=str)
                values = tuple(pystats.fmean(p[s] for p in per_seed) for s in order)
                seeds: tuple[Any, ...] = tuple(order)
            else:
                values, seeds = (pystats.fmean(c.mean for c in line),), ()
            cells[key] = Cell(values, seeds)
    if axis == "rows":
        columns = columns + [(label, q) for q in quantities]
    else:
        row_labels = row_labels + [label]
    return row_labels, columns


def _fewer(
    cells: dict[Key, Cell], row_labels: list[str], columns: list[tuple[str, str]], axis: str
) -> frozenset[str]:
    """Method labels with a cell of fewer runs than another method's at the same place."""
    lines: dict[tuple[str, str], list[tuple[str, int]]] = {}
    for (r, c, q), cell in cells.items():
        if not cell.n:
            continue
        method, place = (r, (c, q)) if axis == "rows" else (c, (r, q))
        lines.setdefault(place, []).append((method, cell.n))
    out = set()
    for entries in lines.values():
        most = max(n for _, n in entries)
        out |= {m for m, n in entries if n < most}
    return frozenset(out)


def _check_fields(records: list[dict[str, Any]], rows: str, cols: str) -> None:
    present = {k for r in records for k in r} - _NOT_GROUPABLE
    for option, name in (("rows", rows), ("cols", cols)):
        if name in _NOT_GROUPABLE:
            raise VibenchError(
                f"`{option}` cannot be '{name}': quantities are sub-columns and statistics are the "
                "values (pick them with `quantity` and `stat`)"
            )
        if name not in present:
            raise NotInResultsError("field", name, present)
    if rows == cols:
        raise VibenchError(f"`rows` and `cols` are both '{rows}'; pick two different fields")


def _select(records: list[dict[str, Any]], metric: str, quantity: str | None) -> list[dict[str, Any]]:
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
            f"record of {record.get('estimate', '?')} has no primary_stat; name a `stat` "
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


def undefined_reason(record: dict[str, Any]) -> str:
    """Why a record has no number: its ``note`` without the figures in brackets (``degenerate
    alignment: the matched positions are static or collinear; use --align none/origin ...``)."""
    note = str(record.get("note") or "").strip()
    return re.sub(r" \([^()]*\)", "", note) if note else "the record's value is not a number"


def _group(
    records: list[dict[str, Any]], rows: str, cols: str, stat: str | None
) -> tuple[dict[Key, Cell], list[str], list[tuple[str, str]]]:
    """Cells keyed by (row, col, quantity); labels in order of first appearance."""
    values: dict[Key, list[float]] = {}
    seeds: dict[Key, list[Any]] = {}
    undefined: dict[Key, list[str]] = {}
    row_labels: dict[str, None] = {}
    col_labels: dict[str, None] = {}
    quantities: dict[str, None] = {}
    for rec in records:
        key = (_label(rec.get(rows)), _label(rec.get(cols)), str(rec["quantity"]))
        row_labels.setdefault(key[0])
        col_labels.setdefault(key[1])
        quantities.setdefault(key[2])
        bucket = values.setdefault(key, [])
        seed_bucket = seeds.setdefault(key, [])
        value = _value(rec, stat)
        if value is not None:
            bucket.append(value)
            seed_bucket.append(rec.get("seed"))
        else:
            undefined.setdefault(key, []).append(undefined_reason(rec))
    cells = {k: Cell(tuple(v), tuple(seeds[k]), tuple(undefined.get(k, ()))) for k, v in values.items()}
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
                    f"{k} the rows or columns (`rows={k}`)"
                )


def _per_quantity(records: list[dict[str, Any]], get: Callable[[dict[str, Any]], str]) -> dict[str, str]:
    out: dict[str, dict[str, None]] = {}
    for rec in records:
        out.setdefault(str(rec["quantity"]), {}).setdefault(get(rec))
    return {q: "/".join(v for v in vals if v) for q, vals in out.items()}


def _distinct(values: Iterable[Any]) -> tuple[Any, ...]:
    return tuple(dict.fromkeys(v for v in values if v is not None))
