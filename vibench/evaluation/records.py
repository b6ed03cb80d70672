"""Result records: one flat dict per (estimate, metric, quantity).

This is the one format every consumer reads: ``vibench eval --format json`` prints a list of them,
``results.json`` of a run holds them, ``vibench table`` pivots them. Fields:

=================  ==========================================================================
``estimate``       path of the estimate file as given
``reference``      path of the ground-truth file used
``label``          short name of the estimate (file stem)
``sequence``       sequence name (estimate header ``sequence:``, else the reference/estimate stem)
``method``         method name (header ``method:``, else the label)
``dataset``        header ``dataset:`` or ``null``
``task``           header ``task:`` or ``null``
``seed``           integer seed (header ``seed:`` or a ``seed-<n>`` path component) or ``null``
``metric``         metric name, e.g. ``ate``
``quantity``       ``translation`` | ``rotation`` | ``position`` | ``orientation`` | ...
``unit``           ``m``, ``deg``, ``%``, ``deg/100m``
``primary_stat``   the statistic the metric reports by default (``rmse`` for ate, ``median`` for med)
``align``          alignment mode used (``none``, ``origin``, ``se3``, ``sim3``, ``scale``, ``posyaw``)
``align_frames``   number of first matched pairs the alignment used, ``null`` for all
``scale``          scale factor of the alignment (1.0 unless sim3/scale)
``pairs``          number of associated pose pairs
``count``          number of error values the statistics are over
``sync``           ``nearest`` | ``interpolate`` | ``index``
``max_diff``       association window in seconds
``t_offset``       time offset added to the estimate, seconds
``delta``, ``delta_unit``, ``all_pairs``, ``pairs_from``   relative metrics only, else ``null``
``rmse`` ``mean`` ``median`` ``std`` ``min`` ``max`` ``sse``   statistics (std is population std)
``tool``           ``"vibench <version>"``
=================  ==========================================================================
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max", "sse")

FIELDS = (
    "estimate",
    "reference",
    "label",
    "sequence",
    "method",
    "dataset",
    "task",
    "seed",
    "metric",
    "quantity",
    "unit",
    "primary_stat",
    "align",
    "align_frames",
    "scale",
    "pairs",
    "count",
    "sync",
    "max_diff",
    "t_offset",
    "delta",
    "delta_unit",
    "all_pairs",
    "pairs_from",
    *STAT_KEYS,
    "tool",
)


def statistics(errors: Any) -> dict[str, float]:
    """rmse, mean, median, std, min, max, sse of an error array, as evo computes them."""
    import numpy as np

    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        return {k: math.nan for k in STAT_KEYS}
    sq = e * e
    return {
        "rmse": math.sqrt(float(np.mean(sq))),
        "mean": float(np.mean(e)),
        "median": float(np.median(e)),
        "std": float(np.std(e)),
        "min": float(np.min(e)),
        "max": float(np.max(e)),
        "sse": float(np.sum(sq)),
    }


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def to_json(records: Iterable[dict[str, Any]]) -> str:
    rows = [{k: _clean(r.get(k)) for k in FIELDS} | {k: v for k, v in r.items() if k not in FIELDS}
            for r in records]
    return json.dumps(rows, indent=2) + "\n"


def load_records(path: str | Path) -> list[dict[str, Any]]:
    """Read records from a JSON file (a list, or an object with a ``records`` list)."""
    from vibench.errors import InputFileError

    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputFileError(path, "no such file") from None
    except json.JSONDecodeError as exc:
        raise InputFileError(path, f"not valid JSON ({exc.msg})", line=exc.lineno) from None
    except UnicodeDecodeError:
        raise InputFileError(path, "not a text file (binary, or not UTF-8); expected JSON "
                                   "records") from None
    except IsADirectoryError:
        raise InputFileError(path, "is a folder, not a JSON record file") from None
    if isinstance(data, dict) and isinstance(data.get("records"), list):
        data = data["records"]
    if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
        raise InputFileError(path, "expected a list of result records (vibench eval --format json)")
    for i, rec in enumerate(data):
        missing = [k for k in ("metric", "quantity") if k not in rec]
        if missing:
            raise InputFileError(path, f"record {i} lacks field(s) {', '.join(missing)}")
        for key in STAT_KEYS:  # a number, or null (NaN as written by to_json)
            value = rec.get(key)
            number = isinstance(value, int | float) and not isinstance(value, bool)
            if value is not None and not number:
                raise InputFileError(path, f"record {i} field '{key}' is {value!r}, not a number")
    return data
