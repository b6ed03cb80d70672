"""The result record: its typed shape (:class:`Record`) and its one constructor
(:func:`make_record`). One flat record per (estimate, metric, quantity); every consumer reads this
shape (``vibench eval --format json``, a run's ``results.json``, ``vibench table``), and
:mod:`vibench.evaluation` builds records only through :func:`make_record`. The fields are
described in :mod:`vibench.results.records`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, TypedDict

if TYPE_CHECKING:
    from typing_extensions import Unpack

STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max", "sse")


class Record(TypedDict, total=False):
    """A result record. Metrics may add fields of their own (``scored``, ``note``, ...), and
    reading a run folder adds its configuration (``config``, ``config_values``, ``preset``)."""

    estimate: str
    reference: str
    label: str
    sequence: str
    method: str
    corruption: str | None
    dataset: str | None
    task: str | None
    seed: int | None
    metric: str
    quantity: str
    unit: str
    primary_stat: str
    align: str
    align_frames: int | None
    scale: float
    pairs: int
    count: int
    sync: str
    max_diff: float
    t_offset: float
    delta: float | None
    delta_unit: str | None
    all_pairs: bool | None
    pairs_from: str | None
    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    sse: float
    tool: str


#: The record's fields in the order files list them.
FIELDS = tuple(k for k in Record.__annotations__ if k != "corruption")
#: What every record names: without these a record cannot be tabled or compared.
REQUIRED = ("estimate", "reference", "label", "sequence", "method", "metric", "quantity", "unit")


def make_record(
    stats: dict[str, float], extra: dict[str, Any] | None = None, **fields: Unpack[Record]
) -> dict[str, Any]:
    """A record of ``fields`` (the names of :class:`Record`), the error statistics ``stats``
    (:data:`STAT_KEYS`) and what the metric adds (``extra``), in the order of :data:`FIELDS`.
    A missing required field or an unknown one is a programming error (``TypeError``)."""
    unknown = sorted(set(fields) - set(Record.__annotations__))
    missing = [k for k in REQUIRED if fields.get(k) is None]
    if unknown or missing:
        raise TypeError(f"record: unknown fields {unknown}, missing {missing}")
    if set(stats) != set(STAT_KEYS):
        raise TypeError(f"record: statistics {sorted(stats)}, expected {list(STAT_KEYS)}")
    out: dict[str, Any] = {**fields, **stats}
    out.update(extra or {})
    return out
