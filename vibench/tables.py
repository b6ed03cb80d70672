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
    #: the seed of each value (None where unknown), in the same order
    seeds: tuple[Any, ...] = ()
    #: an average cell's values per sequence (the strata of its bootstrap); () for a plain cell
    strata: tuple[tuple[float, ...], ...] = ()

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
        """Bootstrap interval of the mean (:func:`vibench.stats.bootstrap_ci`): over the runs, or
        for an average cell stratified over its sequences."""
        from vibench import stats

        if not self.values:
            return math.nan, math.nan
        return stats.bootstrap_ci(self.strata or (self.values,), level)

    def by_seed(self) -> dict[Any, float] | None:
        """Mean value per seed, or None when a seed is unknown."""
        if len(self.seeds) != len(self.values) or any(s is None for s in self.seeds):
            return None
        out: dict[Any, list[float]] = {}
        for seed, value in zip(self.seeds, self.values):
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
    #: confidence level (percent) of the bootstrap intervals shown, None: none shown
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


def _run_config(path: Path) -> tuple[str, dict[str, Any]] | None:
    """(configuration hash, its values) of the run whose results file ``path`` is, from the
    ``config.json`` beside it (see :mod:`vibench.bench.identity`); None outside a run folder."""
    if not (path.name == "results.json" or path.name.startswith("results.")):
        return None
    cfg_path = path.parent / "config.json"
    if not cfg_path.exists():
        return None
    try:
        cfg = json.loads(cfg_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(cfg, dict):
        return None
    from vibench.bench.identity import config_hash, flat_values

    return config_hash(cfg), flat_values(cfg)


def collect_records(paths: Sequence[str | Path]) -> list[dict[str, Any]]:
    """Read the records of every file and folder given; exact duplicates are dropped.

    Files named explicitly must be record files; in folders, ``results.json`` must be one, and
    other JSON files that are not record lists (``config.json`` of a run) are skipped. Records of
    a run folder get ``config`` (the hash of its resolved configuration) and ``config_values``
    (its engine values and options), so that :func:`pivot` keeps configurations apart.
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
        config = _run_config(path)
        for rec in load_records(path):
            fingerprint = json.dumps(rec, sort_keys=True, default=str)
            if fingerprint not in seen:
                seen.add(fingerprint)
                if config is not None:
                    rec = {**rec, "config": config[0], "config_values": config[1]}
                records.append(rec)
    if not records:
        note = f" ({skipped} JSON file(s) there are not record lists)" if skipped else ""
        raise VibenchError("no result records in " + ", ".join(str(p) for p in paths) + note)
    return records


def filter_records(records: list[dict[str, Any]], where: Sequence[str]) -> list[dict[str, Any]]:
    """Records whose fields have the values given: ``["task=apr", "sequence=MH_02,MH_04"]``
    (several values of one field: any of them; several fields: all of them)."""
    wanted: dict[str, set[str]] = {}
    for item in where:
        field_name, sep, values = item.partition("=")
        if not sep or not field_name.strip() or not values.strip():
            raise VibenchError(f"--only expects FIELD=VALUE[,VALUE...], got '{item}'")
        wanted.setdefault(field_name.strip(), set()).update(
            v.strip() for v in values.split(",") if v.strip())
    present = {k for r in records for k in r}
    for name in wanted:
        if name not in present:
            raise NotInResultsError("field", name, present)
    kept = [r for r in records if all(_label(r.get(k)) in v for k, v in wanted.items())]
    if not kept:
        raise VibenchError("--only " + " ".join(where) + ": no record matches")
    return kept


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
    :func:`collect_records`) or corruptions gets one label per configuration (:func:`label_configurations`),
    never one averaged row. ``ci`` (a level in percent) adds bootstrap intervals to the cells;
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
        from vibench.stats import _check_level

        _check_level(ci)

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
        start=frozenset(str(r.get(rows if axis == "rows" else cols)) for r in selected
                        if r.get("selected") == START_SELECTED),
    )


#: Record fields that name methods: the axis along which best and worst are marked.
METHOD_FIELDS = ("method", "label", "estimate")


def method_axis(rows: str, cols: str) -> str:
    """``"cols"`` when the columns are methods and the rows are not, else ``"rows"``."""
    return "cols" if cols in METHOD_FIELDS and rows not in METHOD_FIELDS else "rows"


def _short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, str) else value
    return text if len(text) <= 24 else "..." + text[-21:]


def label_configurations(records: list[dict[str, Any]], other: str) -> list[dict[str, Any]]:
    """Records with ``method`` made distinct per configuration and corruption.

    A method keeps its name unless records of several of its configurations would share a cell
    (the same value of ``other``, the field of the other axis, and quantity). Then each label
    names the values that differ (``posenet (lr=0.0003)``; the task first when it differs, up to
    three values, else the configuration hash), so runs of different settings are never averaged
    together. Records of a corrupted test split whose method does not name the corruption yet
    add ``[blur:3]``.
    """
    variants: dict[str, dict[Any, dict[str, Any]]] = {}
    cells: dict[tuple[str, str, str], set[Any]] = {}
    for rec in records:
        method = str(rec.get("method"))
        variants.setdefault(method, {}).setdefault(rec.get("config"), rec.get("config_values") or {})
        cell = (method, _label(rec.get(other)), str(rec.get("quantity")))
        cells.setdefault(cell, set()).add(rec.get("config"))
    collide = {m for (m, _, _), configs in cells.items() if len(configs) > 1}
    names: dict[tuple[str, Any], str] = {}
    for method, configs in variants.items():
        if method not in collide:
            continue
        keys = list(dict.fromkeys(k for v in configs.values() for k in v))
        differing = [k for k in keys if k != "data" and len({
            json.dumps(v.get(k), sort_keys=True, default=str) for v in configs.values()}) > 1]
        for config, values in configs.items():
            if differing and len(differing) <= 3:
                text = ", ".join(f"{k}={_short(values.get(k))}" for k in differing)
            elif "task" in differing:
                text = f"task={values.get('task')}, config {config}"
            else:
                text = f"config {config}" if config else "no config"
            names[(method, config)] = f"{method} ({text})"
    out = []
    for rec in records:
        method = str(rec.get("method"))
        label = names.get((method, rec.get("config")), method)
        corruption = rec.get("corruption")
        if corruption and str(corruption) not in method:  # eval names it already: "m (blur:3)"
            label += f" [{corruption}]"
        out.append({**rec, "method": label})
    return out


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
    those per-seed averages (so its ± is the spread over seeds) and keeps each label's runs as the
    strata of its bootstrap interval. Without seeds, the mean of the cell means (one value). A
    method missing at some label gets no average.
    """
    quantities = list(dict.fromkeys(q for _, q in columns))
    col_labels = list(dict.fromkeys(c for c, _ in columns))
    methods, others = (row_labels, col_labels) if axis == "rows" else (col_labels, row_labels)
    for m in methods:
        for q in quantities:
            key = (lambda o: (m, o, q)) if axis == "rows" else (lambda o: (o, m, q))
            line = [cells.get(key(o), Cell(())) for o in others if (key(o) in cells)]
            if len(line) != len(others) or any(c.n == 0 for c in line):
                continue
            per_seed = [c.by_seed() for c in line]
            common = (set.intersection(*(set(p) for p in per_seed))
                      if all(p is not None for p in per_seed) else set())
            if common:
                order = sorted(common, key=str)
                values = tuple(pystats.fmean(p[s] for p in per_seed) for s in order)  # type: ignore[index]
                seeds: tuple[Any, ...] = tuple(order)
            else:
                values, seeds = (pystats.fmean(c.mean for c in line),), ()
            cells[key(label)] = Cell(values, seeds, tuple(c.values for c in line))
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
    seeds: dict[Key, list[Any]] = {}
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
    cells = {k: Cell(tuple(v), tuple(seeds[k])) for k, v in values.items()}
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


def cell_text(cell: Cell, aggregate: str, decimals: int, ci: float | None = None) -> str:
    """A cell as text: one run alone; several as ``mean ± std``, rpg's form, or their median;
    with ``ci`` (a level in percent) the bootstrap interval of the mean after it, ``[low, high]``.
    """
    if cell.n == 0:
        return MISSING
    interval = ""
    if ci is not None and (cell.n > 1 or len(cell.strata) > 1):
        low_ci, high_ci = cell.interval(ci)
        interval = f" [{_fmt(low_ci, decimals)}, {_fmt(high_ci, decimals)}]"
    if cell.n == 1:
        return _fmt(cell.values[0], decimals) + interval
    mean, std, median, low, high = (
        _fmt(v, decimals) for v in (cell.mean, cell.std, cell.median, cell.min, cell.max)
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


def table_marks(
    table: Table, decimals: int, higher_is_better: bool = False
) -> tuple[set[Key], set[Key]]:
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
#: ``selected`` of a record whose run reports its initialisation (see vibench.engine.predict)
START_SELECTED = "epoch 0 = start"


def _method_label(table: Table, label: str) -> str:
    """A label of the method axis, with † when its runs are fewer than the others' and ‡ when a
    run reports its start (epoch 0) instead of a trained model."""
    if label in table.fewer:
        label = f"{label} {FEWER_MARK}"
    if label.split(f" {FEWER_MARK}")[0] in table.start:
        label = f"{label} {START_MARK}"
    return label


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
        how = _AGGREGATE_TEXT[table.aggregate].replace("std", "sample std")
        text += f"; {how} over {n} runs"

    proto = table.protocol
    align = ", ".join(map(str, proto["align"])) or "unknown"
    sync = ", ".join(map(str, proto["sync"])) or "unknown"
    window = ", ".join(f"{_number(v)} s" for v in proto["max_diff"]) or "unknown"
    text += f"; alignment {align}; association {sync}, max_diff {window}."
    if table.ci is not None:
        text += (f" [{_number(table.ci)}% bootstrap interval of the mean, resampling runs"
                 + ("; stratified by sequence for the average]." if table.average else "]."))
    if table.average:
        text += f" {table.average.capitalize()}: the mean over them per seed, then over seeds."
    if table.fewer:
        text += f" {FEWER_MARK}: fewer runs than the other methods in some cell."
    if table.start:
        text += (f" {START_MARK}: selected epoch 0 = start, the reported model is the run's"
                 " initialisation (e.g. its baselines), not a trained one.")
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
    by_col = table.method_axis == "cols"
    header = [table.rows] + [
        (_method_label(table, c) if by_col else c)
        + ("" if single else f" {_quantity_header(table, q)}")
        for c, q in table.columns
    ]
    lines = [
        _caption(table, caption, higher_is_better, "_italics_", _md_escape),
        "",
        _md_row(header),
        "|" + "|".join([":---"] + ["---:"] * len(table.columns)) + "|",
    ]
    best, worst = table_marks(table, decimals, higher_is_better)
    for row in table.row_labels:
        cells = [_md_escape(row if by_col else _method_label(table, row))]
        for col, q in table.columns:
            text = cell_text(table.cell(row, col, q), table.aggregate, decimals, table.ci)
            key = (row, col, q)
            cells.append(f"**{text}**" if key in best else f"_{text}_" if key in worst else text)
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
    "†": r"$^\dagger$",
    "‡": r"$^\ddagger$",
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
    best, worst = table_marks(table, decimals, higher_is_better)
    by_col = table.method_axis == "cols"
    for row in table.row_labels:
        cells = [latex_escape(row if by_col else _method_label(table, row))]
        for col, q in table.columns:
            text = latex_escape(
                cell_text(table.cell(row, col, q), table.aggregate, decimals, table.ci)
            )
            key = (row, col, q)
            cells.append(
                rf"\textbf{{{text}}}"
                if key in best
                else rf"\dotuline{{{text}}}"
                if key in worst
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
        by_col = table.method_axis == "cols"
        sub = [latex_escape(_method_label(table, c) if by_col else c) for c in table.col_labels]
        return top + rules + [" & ".join([latex_escape(table.rows), *sub]) + r" \\"]
    groups: list[tuple[str, int]] = []
    for col, _ in table.columns:
        if table.method_axis == "cols":
            col = _method_label(table, col)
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
    if table.aggregated or table.ci is not None:
        fields = _CSV_FIELDS[table.aggregate] + (("ci_low", "ci_high") if table.ci is not None else ())
        picked = frame.loc[:, [(c, q, f) for c, q in table.columns for f in fields]]
        picked.columns = ["/".join(map(str, key)) for key in picked.columns]
    else:
        picked = frame.loc[:, [(c, q, "mean") for c, q in table.columns]]
        picked.columns = [f"{c}/{q}" for c, q in table.columns]
    return str(picked.to_csv(lineterminator="\n"))


RENDERERS = {"markdown": to_markdown, "latex": to_latex, "csv": to_csv}


# --------------------------------------------------------------------------------------------
# paired comparison with a baseline


@dataclass(frozen=True)
class Comparison:
    """Every method of a table against one baseline, per quantity (:func:`compare`)."""

    table: Table
    baseline: str
    methods: tuple[str, ...]
    results: dict[tuple[str, str], Any]  # (method, quantity) -> vibench.stats.Paired
    higher_is_better: bool
    level: float


def find_method(table: Table, name: str) -> str:
    """The method label ``name`` is: itself, or the one configuration of that method."""
    labels = table.method_labels
    if name in labels:
        return name
    matches = [x for x in labels if x.startswith(f"{name} (") or x.startswith(f"{name} [")]
    if len(matches) == 1:
        return matches[0]
    if len(matches) > 1:
        raise VibenchError(
            f"--baseline {name}: the records hold several configurations of it ("
            + "; ".join(f"'{m}'" for m in matches)
            + "); give one of these labels"
        )
    raise NotInResultsError("method", name, labels, "records", "methods")


def _pairs(base: Cell, other: Cell) -> list[tuple[float, float]]:
    """(method, baseline) values of the same seeds; without seeds, two single runs pair."""
    a, b = other.by_seed(), base.by_seed()
    if a is not None and b is not None:
        return [(a[s], b[s]) for s in sorted(set(a) & set(b), key=str)]
    if other.n == 1 and base.n == 1:
        return [(other.values[0], base.values[0])]
    return []


def compare(
    table: Table, baseline: str, higher_is_better: bool = False, level: float | None = None
) -> Comparison:
    """Each method against ``baseline`` on the (sequence, seed) cells both have, per quantity:
    the gain (> 1: better), its stratified bootstrap interval, the probability of improvement
    (:func:`vibench.stats.paired_gain`). The average column/row of the table is not a stratum."""
    from vibench import stats

    level = 95.0 if level is None else level
    base = find_method(table, baseline)
    methods = tuple(m for m in table.method_labels if m != base)
    results = {}
    for m in methods:
        for q in table.quantities:
            strata = [
                _pairs(table.method_cell(base, o, q), table.method_cell(m, o, q))
                for o in table.other_labels
            ]
            results[(m, q)] = stats.paired_gain(
                [p for p in strata if p], higher_is_better=higher_is_better, level=level
            )
    return Comparison(table, base, methods, results, higher_is_better, level)


NOT_SIGNIFICANT = "n.s."


#: the most decimals a significant gain is printed with so that its interval visibly excludes 1
_GAIN_EXTRA_DECIMALS = 6


def gain_decimals(low: float, high: float, decimals: int) -> int:
    """``decimals``, or more where the interval [low, high] excludes 1 but would print touching
    it ("1.00x [1.00, 1.01]" reads as no change): the fewest decimals at which the printed bound
    nearer 1 is no longer 1 (at most ``decimals`` + 6)."""
    if not (math.isfinite(low) and math.isfinite(high)) or low <= 1.0 <= high:
        return decimals
    near = low if low > 1.0 else high
    for d in range(decimals, decimals + _GAIN_EXTRA_DECIMALS + 1):
        if float(f"{near:.{d}f}") != 1.0:
            return d
    return decimals + _GAIN_EXTRA_DECIMALS


def _gain_text(paired: Any, decimals: int) -> str:
    if not paired.pairs:
        return MISSING
    d = gain_decimals(paired.low, paired.high, decimals) if paired.significant else decimals
    text = f"{paired.gain:.{d}f}x [{paired.low:.{d}f}, {paired.high:.{d}f}]"
    return text if paired.significant else f"{text} {NOT_SIGNIFICANT}"


def comparison_caption(comp: Comparison) -> str:
    t = comp.table
    what = _metric_header(t) if len(t.quantities) == 1 else t.metric.upper()
    stats_used = "/".join(dict.fromkeys(t.stats.values()))
    ratio = f"method / {comp.baseline}" if comp.higher_is_better else f"{comp.baseline} / method"
    over = t.cols if t.method_axis == "rows" else t.rows
    return (
        f"Paired comparison with {comp.baseline} on {what} ({stats_used}): gain = {ratio}, "
        f"> 1 is better, over the ({over}, seed) cells both have (mean over {over}s of the "
        f"means over seeds); [{_number(comp.level)}% bootstrap interval, resampling seeds within "
        f"each {over}]; {NOT_SIGNIFICANT}: the interval includes 1. P(better): share of the "
        "paired cells where the method is better."
    )


def comparison_cells(comp: Comparison, method: str, quantity: str, decimals: int = 2) -> list[str]:
    """The texts of one method and quantity in a comparison table: gain with its interval (and
    "n.s."), P(better), pairs."""
    p = comp.results[(method, quantity)]
    return [_gain_text(p, decimals), _fmt(p.p_better, 2) if p.pairs else MISSING, str(p.pairs)]


def comparison_markdown(comp: Comparison, decimals: int = 2) -> str:
    qs = comp.table.quantities
    header = ["method"]
    for q in qs:
        prefix = "" if len(qs) == 1 else f"{q} "
        header += [f"{prefix}gain vs {comp.baseline}", f"{prefix}P(better)", f"{prefix}pairs"]
    lines = [_md_escape(comparison_caption(comp)), "", _md_row(header),
             "|" + "|".join([":---"] + ["---:"] * (len(header) - 1)) + "|"]
    for m in comp.methods:
        cells = [_md_escape(m)]
        for q in qs:
            cells += comparison_cells(comp, m, q, decimals)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def comparison_latex(comp: Comparison, decimals: int = 2) -> str:
    qs = comp.table.quantities
    n = 3 * len(qs)
    lines = [r"\begin{table}[t]", r"\centering",
             r"\caption{" + latex_escape(comparison_caption(comp)) + "}",
             rf"\begin{{tabular}}{{l{'r' * n}}}", r"\toprule"]
    if len(qs) > 1:
        lines.append(" & " + " & ".join(rf"\multicolumn{{3}}{{c}}{{{latex_escape(q)}}}"
                                        for q in qs) + r" \\")
    sub = [f"gain vs {comp.baseline}", "P(better)", "pairs"] * len(qs)
    lines += [" & ".join(["method", *map(latex_escape, sub)]) + r" \\", r"\midrule"]
    for m in comp.methods:
        cells = [latex_escape(m)]
        for q in qs:
            cells += [latex_escape(c) for c in comparison_cells(comp, m, q, decimals)]
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def comparison_csv(comp: Comparison) -> str:
    import pandas as pd

    data: dict[str, list[Any]] = {}
    for q in comp.table.quantities:
        for field in ("gain", "low", "high", "p_better", "pairs", "significant"):
            data[f"{q}/{field}"] = [
                getattr(comp.results[(m, q)], field) for m in comp.methods
            ]
    frame = pd.DataFrame(data, index=pd.Index(list(comp.methods), name="method"))
    return str(frame.to_csv(lineterminator="\n"))


def render_comparison(comp: Comparison, fmt: str = "markdown", decimals: int = 2) -> str:
    if fmt == "csv":
        return comparison_csv(comp)
    if fmt == "latex":
        return comparison_latex(comp, decimals)
    return comparison_markdown(comp, decimals)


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
