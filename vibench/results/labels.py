"""Labels of table rows: a method per configuration (never two settings averaged into one row),
the runs each configuration started from, and which axis names the methods."""

from __future__ import annotations

import json
import re
from typing import Any

from vibench.results.records import label as _label

#: a run folder given as an option: ``.../<task>/<method>/seed-*`` (seed folded by the identity)
RUN_FOLDER = re.compile(r"([^/\\]+)[/\\]seed-(\d+|\*)[/\\]?$")


def run_starts(records: list[dict[str, Any]], field_name: str) -> dict[str, frozenset[str]]:
    """Per method label, the methods named by the run folders in its configuration's values
    (``init_visual=.../posenet/seed-*``): the runs it started from."""
    out: dict[str, set[str]] = {}
    for rec in records:
        found = out.setdefault(str(rec.get(field_name)), set())
        for value in (rec.get("config_values") or {}).values():
            match = RUN_FOLDER.search(value) if isinstance(value, str) else None
            if match:
                found.add(match.group(1))
    return {k: frozenset(v) for k, v in out.items()}


#: ``scored`` of the records of an apr model's relative head (``vibench predict``); its relative
#: error is the model's, its ATE/ATLE rows of their own (``method [relative head]``)
RELATIVE_HEAD = "relative head"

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
    is the configuration's variant where every configuration has a name of its own (``mmtm@F--``,
    a ``vibench bench`` experiment's variants), else names the values that differ (``posenet
    (lr=0.0003)``; the task first when it differs, up to three values, else the configuration
    hash), so runs of different settings are never averaged together. Records of a corrupted
    test split whose method does not name the corruption yet add ``[blur:3]``; the ATE and ATLE
    records of an apr model's relative head ``[relative head]``.
    """
    variants: dict[str, dict[Any, dict[str, Any]]] = {}
    named: dict[str, dict[Any, set[str]]] = {}  # method -> config -> its variant names
    cells: dict[tuple[str, str, str], set[Any]] = {}
    for rec in records:
        method = str(rec.get("method"))
        values = rec.get("config_values") or {}
        variants.setdefault(method, {}).setdefault(rec.get("config"), values)
        named.setdefault(method, {}).setdefault(rec.get("config"), set()).add(str(rec.get("variant") or ""))
        cell = (method, _label(rec.get(other)), str(rec.get("quantity")))
        cells.setdefault(cell, set()).add(rec.get("config"))
    collide = {m for (m, _, _), configs in cells.items() if len(configs) > 1}
    names: dict[tuple[str, Any], str] = {}
    for method, configs in variants.items():
        if method not in collide:
            continue
        names_of = named[method]
        own = [next(iter(n)) for n in names_of.values() if len(n) == 1 and "" not in n]
        if len(own) == len(configs) and len(set(own)) == len(own):
            for config, n in names_of.items():
                names[(method, config)] = f"{method}@{next(iter(n))}"
            continue
        keys = list(dict.fromkeys(k for v in configs.values() for k in v))
        differing = [
            k
            for k in keys
            if k != "data"
            and len({json.dumps(v.get(k), sort_keys=True, default=str) for v in configs.values()}) > 1
        ]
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
        if rec.get("scored") == RELATIVE_HEAD and rec.get("metric") != "rel":
            label += f" [{RELATIVE_HEAD}]"  # an apr model's relative head, chained: its own row
        out.append({**rec, "method": label})
    return out
