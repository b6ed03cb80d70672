"""Result records: the one schema, and reading them from files.

One flat dict per (estimate, metric, quantity).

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
``primary_stat``   the statistic the metric reports by default (``rmse``: ate; ``median``: med)
``align``          alignment used (``none``, ``origin``, ``se3``, ``sim3``, ``scale``, ``posyaw``)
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

import difflib
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError, UnknownNameError, VibenchError
from vibench.results.record import FIELDS as FIELDS
from vibench.results.record import STAT_KEYS as STAT_KEYS


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def to_json(records: Iterable[dict[str, Any]]) -> str:
    rows = [
        {k: _clean(r.get(k)) for k in FIELDS} | {k: v for k, v in r.items() if k not in FIELDS}
        for r in records
    ]
    return json.dumps(rows, indent=2) + "\n"


def load_records(path: str | Path) -> list[dict[str, Any]]:
    """Read records from a JSON file (a list, or an object with a ``records`` list)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputFileError(path, "no such file") from None
    except json.JSONDecodeError as exc:
        raise InputFileError(path, f"not valid JSON ({exc.msg})", line=exc.lineno) from None
    except UnicodeDecodeError:
        raise InputFileError(path, "not a text file (binary, or not UTF-8); expected JSON records") from None
    except IsADirectoryError:
        raise InputFileError(path, "is a folder, not a JSON record file") from None
    if isinstance(data, dict) and isinstance(data.get("records"), list):
        data = data["records"]
    if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
        raise InputFileError(path, "expected a list of result records (as vibench eval writes in json)")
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


#: Record fields that say how the numbers were computed; a table refuses to mix them in a cell.
PROTOCOL_KEYS = ("align", "sync", "max_diff")
#: ``selected`` of a record whose run reports its initialisation (see vibench.engine.predict)
START_SELECTED = "epoch 0 = start"
#: ``selected`` of a record whose run reports its untrained model, a physics reference: no trained
#: epoch beat it on validation (:attr:`vibench.api.Method.physics_start`)
PHYSICS_START_SELECTED = "epoch 0 = physics start"
MISSING = "-"


def label(value: Any) -> str:
    """A field's value as a row or column label (``-`` for none)."""
    return MISSING if value is None else str(value)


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


#: in a run folder: the bench reused this run although other code made it (vibench.bench.state)
STALE_ACCEPTED = "bench-stale-accepted.json"


def _stale_note(run: Path) -> str | None:
    """The differences of a stale run the bench reused on purpose (None: not such a run)."""
    try:
        info = json.loads((run / STALE_ACCEPTED).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    diffs = info.get("differences") if isinstance(info, dict) else None
    return ", ".join(map(str, diffs)) if isinstance(diffs, list) and diffs else "other code"


def _run_config(path: Path) -> dict[str, Any] | None:
    """The fields the records of the run whose results file ``path`` is get from the
    ``config.json`` beside it (see :mod:`vibench.identity` and :func:`collect_records`);
    None outside a run folder."""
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
    from vibench.identity import config_hash, flat_values

    fields: dict[str, Any] = {
        "config": config_hash(cfg),
        "config_values": flat_values(cfg),
        "paper_setup": cfg.get("paper_setup") if isinstance(cfg.get("paper_setup"), dict) else None,
    }
    if cfg.get("preset"):
        fields["preset"] = str(cfg["preset"])
    if cfg.get("variant"):
        fields["variant"] = str(cfg["variant"])
    return fields


def collect_records(paths: Sequence[str | Path]) -> list[dict[str, Any]]:
    """Read the records of every file and folder given; exact duplicates are dropped.

    Files named explicitly must be record files; in folders, ``results.json`` must be one, and
    other JSON files that are not record lists (``config.json`` of a run) are skipped. Records of
    a run folder get ``config`` (the hash of its resolved configuration) and ``config_values``
    (its engine values and options), so that :func:`pivot` keeps configurations apart,
    ``preset`` (the preset it was trained with) and ``paper_setup`` (the values a run of its
    method holds when trained the paper's way, :func:`vibench.engine.config.paper_setup`; null
    for runs older than that field), and ``variant`` where the run names one (a ``vibench
    bench`` experiment's variant).
    """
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
                    rec = {**rec, **config}
                    stale = _stale_note(path.parent)
                    if stale:
                        rec["code_stale"] = stale
                records.append(rec)
    if not records:
        note = f" ({skipped} JSON file(s) there are not record lists)" if skipped else ""
        raise VibenchError("no result records in " + ", ".join(str(p) for p in paths) + note)
    return records


def parse_only(items: Sequence[str] | None) -> dict[str, set[str]]:
    """The one selection grammar of ``--only`` (``vibench table``, ``report``, ``bench``):
    ``FIELD=VALUE[,VALUE...][,FIELD=VALUE...]``, repeatable -- ``["method=mmtm,ssf,task=rpr"]``
    and ``["method=mmtm,ssf", "task=rpr"]`` both give ``{"method": {"mmtm", "ssf"}, "task":
    {"rpr"}}``: a part without ``=`` adds a value to the field before it. Several values of a
    field: any of them; several fields: all of them."""
    out: dict[str, set[str]] = {}
    for item in items or []:
        key: str | None = None
        for part in (p.strip() for p in item.split(",")):
            if not part:
                continue
            if "=" in part:
                key, _, value = part.partition("=")
                key, value = key.strip(), value.strip()
                if not key or not value:
                    raise VibenchError(
                        f"`only` expects FIELD=VALUE[,VALUE...][,FIELD=VALUE...], got '{item}'"
                    )
            elif key is None:
                raise VibenchError(f"`only` expects FIELD=VALUE[,VALUE...][,FIELD=VALUE...], got '{item}'")
            else:
                value = part
            out.setdefault(key, set()).add(value)
    return out


def filter_records(records: list[dict[str, Any]], where: Sequence[str]) -> list[dict[str, Any]]:
    """Records whose fields have the values given (:func:`parse_only`'s grammar:
    ``["task=apr", "sequence=MH_02,MH_04"]`` or ``["task=apr,sequence=MH_02,MH_04"]``)."""
    wanted = parse_only(where)
    present = {k for r in records for k in r}
    for name in wanted:
        if name not in present:
            raise NotInResultsError("field", name, present)
    kept = [r for r in records if all(label(r.get(k)) in v for k, v in wanted.items())]
    if not kept:
        raise VibenchError("`only` " + " ".join(where) + ": no record matches")
    return kept
