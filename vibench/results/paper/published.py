"""The paper's published results (``published.yaml`` beside this module): reference values to
lay beside vibench's own runs, never computed by vibench.

The file holds, per table of the paper (by its LaTeX label), the columns -- dataset, split and
sequence, the vibench metric and quantity, unit, the paper's header -- and the rows: the paper's
row label and the vibench method (with options, and the split where the row's own differs from
its table's) that reproduces it, or ``literature`` for the other works the paper quotes. A row or
a column the paper does not describe well enough to reproduce says so (``reproducible: false``
and its ``reason``); ``notes`` keep what the paper itself gets inconsistent. :func:`published_tables`
reads and checks it. Plain Python and PyYAML (``yaml.safe_load``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError

SHIPPED = "vibench/results/paper/published.yaml"  # the origin named in errors about the shipped file
QUANTITIES = ("position", "orientation", "translation")


def _metric_names() -> list[str]:
    """The metrics a column may name: those registered (``vibench metrics``), not a copy."""
    from vibench import registry

    return registry.metrics().names()


@dataclass(frozen=True)
class PublishedColumn:
    dataset: str
    split: str | None  # None: any split that tests ``sequence`` (the paper does not say which)
    sequence: str
    metric: str  # med | rel | ate | atle
    quantity: str  # position | orientation (med, rel) | translation (ate, atle)
    unit: str
    header: str  # the paper's column header (e_med,p, Δe_med,q, e_ATE, ...)
    predictions: str = ""  # "relative": scored on the trajectory of the relative head
    reproducible: bool = True  # False: the paper does not say enough to make its runs
    reason: str = ""  # why not reproducible


@dataclass(frozen=True)
class PublishedRow:
    label: str  # the paper's row label
    values: tuple[float | None, ...]  # in column order; None where the paper prints none
    method: str | None = None  # the vibench method; None for a literature row
    task: str | None = None  # where it differs from the table's (IMUNet's rpr row in an apr table)
    options: dict[str, Any] = field(default_factory=dict)
    split: str | None = None  # the row's own split, where it is not its columns' (Table 1's IMUNet)
    reproducible: bool = True  # False: the paper does not say enough to make its runs
    reason: str = ""  # why not reproducible
    notes: str = ""  # the paper's own inconsistencies about this row

    @property
    def literature(self) -> bool:
        return self.method is None


@dataclass(frozen=True)
class PublishedTable:
    label: str  # the paper's LaTeX label (table_results1, ...)
    title: str
    task: str
    columns: tuple[PublishedColumn, ...]
    rows: tuple[PublishedRow, ...]
    notes: str = ""
    #: for columns that name no split: the splits (fnmatch patterns) that may fill them; () any
    splits: tuple[str, ...] = ()

    def row(self, label: str) -> PublishedRow:
        for r in self.rows:
            if r.label == label:
                return r
        raise KeyError(f"{self.label} has no row '{label}'")


def _fail(where: str, message: str, origin: str) -> InputFileError:
    return InputFileError(Path(origin), f"{where}: {message}")


def _column(raw: Any, table: dict[str, Any], where: str, origin: str) -> PublishedColumn:
    if not isinstance(raw, dict):
        raise _fail(where, "expected a mapping", origin)
    values = {k: raw.get(k, table.get(k)) for k in ("dataset", "split")}
    for key in ("sequence", "metric", "quantity", "unit", "header"):
        if not isinstance(raw.get(key), str):
            raise _fail(f"{where}.{key}", "missing (a text)", origin)
    if not isinstance(values["dataset"], str):
        raise _fail(f"{where}.dataset", "missing, in the column or its table", origin)
    known = _metric_names()
    if raw["metric"] not in known:
        raise _fail(
            f"{where}.metric", f"unknown metric '{raw['metric']}' (known: {', '.join(known)})", origin
        )
    if raw["quantity"] not in QUANTITIES:
        raise _fail(f"{where}.quantity", f"expected one of {', '.join(QUANTITIES)}", origin)
    return PublishedColumn(
        dataset=values["dataset"],
        split=values["split"],
        sequence=raw["sequence"],
        metric=raw["metric"],
        quantity=raw["quantity"],
        unit=raw["unit"],
        header=raw["header"],
        predictions=str(raw.get("predictions") or ""),
        **_reproducible(raw, where, origin),
    )


def _reproducible(raw: dict[str, Any], where: str, origin: str) -> dict[str, Any]:
    """``reproducible`` (default true) and its ``reason``, which a false one must give."""
    flag = raw.get("reproducible", True)
    if not isinstance(flag, bool):
        raise _fail(f"{where}.reproducible", "expected true or false", origin)
    reason = raw.get("reason") or ""
    if not flag and not (isinstance(reason, str) and reason.strip()):
        raise _fail(f"{where}.reason", "a row or column that is not reproducible says why", origin)
    return {"reproducible": flag, "reason": str(reason)}


def _row(raw: Any, n: int, where: str, origin: str) -> PublishedRow:
    if not isinstance(raw, dict) or not isinstance(raw.get("label"), str):
        raise _fail(where, "expected a mapping with a label", origin)
    values = raw.get("values")
    if not isinstance(values, list) or len(values) != n:
        raise _fail(f"{where}.values", f"expected {n} values (one per column)", origin)
    if not all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values):
        raise _fail(f"{where}.values", "expected numbers or null", origin)
    literature = bool(raw.get("literature"))
    method = raw.get("method")
    if literature == isinstance(method, str):
        raise _fail(where, "a row names its vibench method or says literature: true", origin)
    options = raw.get("options") or {}
    if not isinstance(options, dict):
        raise _fail(f"{where}.options", "expected a mapping", origin)
    for key in ("split", "notes"):
        if raw.get(key) is not None and not isinstance(raw[key], str):
            raise _fail(f"{where}.{key}", "expected a text", origin)
    return PublishedRow(
        label=raw["label"],
        values=tuple(None if v is None else float(v) for v in values),
        method=None if literature else method,
        task=raw.get("task"),
        options=dict(options),
        split=raw.get("split"),
        notes=str(raw.get("notes") or ""),
        **_reproducible(raw, where, origin),
    )


def parse_published(text: str, origin: str = SHIPPED) -> dict[str, PublishedTable]:
    """The tables of a published-results file, by label; errors name the file and the field."""
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputFileError(Path(origin), f"not valid YAML ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("tables"), list):
        raise InputFileError(Path(origin), "expected a mapping with a list of tables")
    out: dict[str, PublishedTable] = {}
    for i, raw in enumerate(data["tables"]):
        where = f"tables[{i}]"
        if not isinstance(raw, dict) or not isinstance(raw.get("label"), str):
            raise _fail(where, "expected a mapping with a label", origin)
        where = f"tables.{raw['label']}"
        columns = tuple(
            _column(c, raw, f"{where}.columns[{j}]", origin) for j, c in enumerate(raw.get("columns") or [])
        )
        if not columns:
            raise _fail(f"{where}.columns", "missing", origin)
        rows = tuple(
            _row(r, len(columns), f"{where}.rows[{j}]", origin) for j, r in enumerate(raw.get("rows") or [])
        )
        out[raw["label"]] = PublishedTable(
            label=raw["label"],
            title=str(raw.get("title") or raw["label"]),
            task=str(raw.get("task") or ""),
            columns=columns,
            rows=rows,
            notes=str(raw.get("notes") or ""),
            splits=tuple(str(p) for p in raw.get("splits") or ()),
        )
    return out


@cache
def published_tables() -> dict[str, PublishedTable]:
    """The shipped file's tables, by the paper's labels (read once)."""
    from importlib import resources

    text = resources.files("vibench.results.paper").joinpath("published.yaml").read_text(encoding="utf-8")
    return parse_published(text)
