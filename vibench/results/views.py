"""The results wing from Python: records as pandas DataFrames, tables and comparisons that show
themselves (``repr`` and notebooks' Markdown) -- the same pivot, renderers and statistics as
``vibench table``.

:func:`load_records` reads what the command line writes; :func:`table` pivots records (a
DataFrame, a list of records, :class:`~vibench.evaluation.scoring.Scores`, or files and folders);
:func:`compare` sets every method of a table against a baseline over seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vibench.errors import VibenchError


def _records_of(data: Any) -> list[dict[str, Any]]:
    """Records from a DataFrame, a list of dicts, Scores, a path or a list of paths."""
    if hasattr(data, "to_dict") and hasattr(data, "columns"):  # a pandas DataFrame
        rows = data.to_dict("records")
        return [
            {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows
        ]
    if hasattr(data, "records") and not isinstance(data, (list, tuple)):
        return list(data.records)
    if isinstance(data, (str, Path)):
        data = [data]
    items = list(data)
    if items and all(isinstance(x, dict) for x in items):
        return items
    if items and all(isinstance(x, (str, Path)) for x in items):
        from vibench.results.records import collect_records

        return collect_records([Path(x) for x in items])
    raise VibenchError("records: give a DataFrame, a list of records, Scores, or record files and folders")


def load_records(paths: str | Path | Sequence[str | Path], only: Sequence[str] | None = None) -> Any:
    """Every record under ``paths`` (record files, run folders, bench folders -- what ``vibench
    table`` reads) as a pandas DataFrame, one row per record; ``only``: ``--only``'s selection
    (``["task=apr", "method=posenet,mmtm"]``)."""
    from vibench.results.records import collect_records, filter_records

    items = [paths] if isinstance(paths, (str, Path)) else list(paths)
    records = collect_records([Path(p) for p in items])
    if only:
        records = filter_records(records, only)
    return records_frame(records)


def records_frame(records: Sequence[dict[str, Any]]) -> Any:
    """Records as a pandas DataFrame, one row each, the record's fields first in their order."""
    import pandas as pd

    from vibench.results.records import FIELDS

    frame = pd.DataFrame(list(records))
    ordered = [c for c in FIELDS if c in frame.columns]
    return frame[ordered + [c for c in frame.columns if c not in ordered]]


def metric_higher_is_better(metric: str) -> bool:
    """Whether the registered metric is better when higher (False for one not registered)."""
    from vibench import registry

    try:
        return bool(registry.metrics().get(metric).extra.get("higher_is_better", False))
    except VibenchError:
        return False


@dataclass(frozen=True)
class TableView:
    """A pivoted table (:class:`~vibench.results.table.Table`) that renders itself."""

    table: Any
    higher_is_better: bool = False
    decimals: int = 3

    def render(self, fmt: str = "markdown", caption: str | None = None, label: str | None = None) -> str:
        """Markdown, LaTeX or CSV, as ``vibench table --format``."""
        from vibench.results.formats import render

        return render(self.table, fmt, caption, label, self.decimals, self.higher_is_better)

    def to_frame(self) -> Any:
        """The cells as a DataFrame: rows by label, (column, quantity, field) columns."""
        return self.table.frame()

    def __repr__(self) -> str:
        t = self.table
        return (
            f"<Table: {t.metric}, {len(t.row_labels)} {t.rows} x {len(t.col_labels)} {t.cols}>\n"
            + self.render()
        )

    def _repr_markdown_(self) -> str:
        return self.render()


@dataclass(frozen=True)
class ComparisonView:
    """A comparison with a baseline (:class:`~vibench.results.comparison.Comparison`)."""

    comparison: Any

    def render(self, fmt: str = "markdown", decimals: int = 2) -> str:
        """Markdown, LaTeX or CSV, as ``vibench table --baseline`` writes it."""
        from vibench.results.comparison import render_comparison

        return render_comparison(self.comparison, fmt, decimals)

    def __repr__(self) -> str:
        c = self.comparison
        return f"<Comparison with {c.baseline}: {len(c.methods)} method(s)>\n" + self.render()

    def _repr_markdown_(self) -> str:
        return self.render()


def table(
    data: Any,
    metric: str = "ate",
    *,
    rows: str = "method",
    cols: str = "sequence",
    stat: str | None = None,
    quantity: str | None = None,
    aggregate: str = "mean-std",
    ci: float | None = None,
    average: bool | None = None,
    only: Sequence[str] | None = None,
    decimals: int = 3,
    higher_is_better: bool | None = None,
) -> TableView:
    """The table ``vibench table`` renders, of records in any form :func:`_records_of` takes:
    one metric, ``rows`` x ``cols``, each cell the runs there summarised by ``aggregate``;
    ``ci`` adds t-intervals (and, with it, the average over the other axis)."""
    from vibench.results.records import filter_records
    from vibench.results.table import pivot

    if ci is not None and not 0.0 < ci < 100.0:
        raise VibenchError(f"`ci` must be a confidence level in percent, between 0 and 100, not {ci:g}")
    records = _records_of(data)
    if only:
        records = filter_records(records, only)
    if average is None:
        average = ci is not None
    pivoted = pivot(records, rows, cols, metric, stat, quantity, aggregate, ci=ci, average=average)
    better = metric_higher_is_better(metric) if higher_is_better is None else higher_is_better
    return TableView(pivoted, better, decimals)


def compare(
    data: Any,
    baseline: str,
    *,
    metric: str = "ate",
    level: float | None = None,
    min_gain: float | None = None,
    p_values: bool = False,
    **table_options: Any,
) -> ComparisonView:
    """Every method against ``baseline`` over seeds (``vibench table --baseline``): the gain and
    its t-interval, Holm-corrected significance, the exact p, the seeds a row would need.
    ``data``: a :func:`table` result, or records in any form (tabled with ``table_options``)."""
    from vibench.results.comparison import compare as compare_table

    if min_gain is not None and not (min_gain > 0 and min_gain != 1):
        raise VibenchError(f"`min_gain` must be a ratio above 0 other than 1, not {min_gain:g}")
    if isinstance(data, TableView):
        view = data
    else:
        view = table(data, metric, ci=95.0 if level is None else level, **table_options)
    comp = compare_table(
        view.table, baseline, view.higher_is_better, level, min_gain=min_gain, p_values=p_values
    )
    return ComparisonView(comp)
