"""The results wing: result records -> tables -> text, and inference over seeds.

- :mod:`.records` -- the one schema of a result record, reading record files and run folders,
  filtering them (``--only``).
- :mod:`.table` -- :func:`~.table.pivot`: records of one metric -> a :class:`~.table.Table` of
  cells (a cell holds the runs of one method at one sequence, by seed).
- :mod:`.formats` -- a table as Markdown, LaTeX or CSV, with the sentence that says what its
  numbers are.
- :mod:`.comparison` -- every method of a table against a baseline over seeds, with Holm's
  correction and the seeds a row would need.
- :mod:`.stats` -- the inference itself (t-intervals, paired and Welch t-tests, exact
  permutation p-values, Holm, power); :mod:`.calibration` shows on simulated grids that it holds
  its level.

numpy, scipy and pandas only, each imported where needed; never torch.
"""

from vibench.results.comparison import Comparison, compare, render_comparison
from vibench.results.formats import FORMATS, describe, format_for, render
from vibench.results.records import (
    NotInResultsError,
    collect_records,
    filter_records,
    find_record_files,
    load_records,
)
from vibench.results.table import Cell, Table, pivot

__all__ = [
    "FORMATS",
    "Cell",
    "Comparison",
    "NotInResultsError",
    "Table",
    "collect_records",
    "compare",
    "describe",
    "filter_records",
    "find_record_files",
    "format_for",
    "load_records",
    "pivot",
    "render",
    "render_comparison",
]
