"""evo-compatible result zips (``evo_res`` reads them; layout of evo 1.38 ``save_res_file``).

A zip holds ``info.json`` (title, ref_name, est_name, label), ``stats.json`` (rmse, mean, median,
std, min, max, sse), and ``.npy`` arrays: ``error_array``, ``timestamps``, ``seconds_from_start``
and ``alignment_transformation_sim3``. vibench adds ``vibench.json`` with the full record (evo
ignores files it does not know).

``est_name`` is the estimate's readable name, ``<method>, <sequence>, seed <n>`` (see
:func:`estimate_name`), unique among the zips of one metric written together, so ``evo_res``
labels its tables and plots by method and sequence without ``--use_filenames`` (every vibench
prediction of a sequence has the same file name, ``<sequence>.tum``).
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from vibench.files.atomic import atomic_open
from vibench.results.records import STAT_KEYS

_TITLES = {
    "ate": "APE w.r.t. translation part (m)",
    "are": "APE w.r.t. rotation angle in degrees (deg)",
    "rpe": "RPE w.r.t. translation part (m)",
    "rre": "RPE w.r.t. rotation angle in degrees (deg)",
}
_ALIGN_TITLES = {
    "se3": "(with SE(3) Umeyama alignment)",
    "sim3": "(with Sim(3) Umeyama alignment)",
    "scale": "(scale corrected)",
    "origin": "(with origin alignment)",
    "posyaw": "(with 4-DoF position + yaw alignment)",
    "none": "(not aligned)",
}


def title(record: dict[str, Any]) -> str:
    metric = record["metric"]
    head = _TITLES.get(metric, f"{metric} {record['quantity']} ({record['unit']})")
    if record.get("delta") is not None:
        head += f"\nfor delta = {record['delta']:g} ({record['delta_unit']})"
        head += " using all pairs" if record.get("all_pairs") else " using consecutive pairs"
    return f"{head}\n{_ALIGN_TITLES.get(record['align'], '(' + record['align'] + ')')}"


def estimate_name(record: dict[str, Any]) -> str:
    """``<method>, <sequence>[, seed <n>]``: the estimate as a legend names it (the method
    carries its corruption, e.g. ``posenet (blur:3)``); one part when method and sequence are the
    same (a file without vibench's header lines is named by its stem). No ``/``: evo labels a
    result by ``os.path.basename(est_name)``."""
    method = str(record.get("method") or record["label"])
    sequence = str(record.get("sequence") or record["label"])
    parts = [method] if method == sequence else [method, sequence]
    if record.get("seed") is not None:
        parts.append(f"seed {record['seed']}")
    return ", ".join(parts).replace("/", "-")


def _parts(result: Any, est_name: str | None) -> tuple[dict[str, str], dict[str, Any], dict[str, np.ndarray]]:
    """The info, stats and arrays of an evo result for one EvalResult."""
    rec = result.record
    label_kind = "RPE" if rec["metric"] in ("rpe", "rre", "rel", "kitti") else "APE"
    info = {
        "title": title(rec),
        "ref_name": rec["reference"],
        "est_name": est_name or estimate_name(rec),
        "label": f"{label_kind} ({rec['unit']})",
    }
    stats = {k: rec[k] for k in STAT_KEYS}
    arrays: dict[str, np.ndarray] = {"error_array": np.asarray(result.value.errors, dtype=float)}
    if result.value.timestamps is not None:
        stamps = np.asarray(result.value.timestamps, dtype=float)
        arrays["timestamps"] = stamps
        arrays["seconds_from_start"] = stamps - result.association.est.t[0]
    arrays["alignment_transformation_sim3"] = result.alignment.matrix()
    return info, stats, arrays


def to_evo_result(result: Any, est_name: str | None = None) -> Any:
    """One :class:`~vibench.evaluation.evaluate.EvalResult` as evo's ``evo.core.result.Result``
    (the object ``evo_res`` and ``evo.tools.file_interface.save_res_file`` work with)."""
    from evo.core.result import Result

    info, stats, arrays = _parts(result, est_name)
    out = Result()
    out.add_info(info)
    out.add_stats({k: v for k, v in stats.items() if v is not None})
    for name, array in arrays.items():
        out.add_np_array(name, array)
    return out


def write_zip(path: str | Path, result: Any, est_name: str | None = None) -> None:
    """Write one :class:`~vibench.evaluation.evaluate.EvalResult` as an evo result zip."""
    rec = result.record
    info, stats, arrays = _parts(result, est_name)
    with atomic_open(path, "wb") as fh, zipfile.ZipFile(fh, "w") as archive:
        archive.writestr("info.json", json.dumps(info))
        archive.writestr("stats.json", json.dumps(stats))
        for name, array in arrays.items():
            buf = io.BytesIO()
            np.save(buf, array)
            archive.writestr(f"{name}.npy", buf.getvalue())
        archive.writestr("vibench.json", json.dumps(rec, default=str))


def file_safe(text: str) -> str:
    """``text`` with every run of characters other than letters, digits, ``.+-_`` as ``_``."""
    return re.sub(r"[^\w.+-]+", "_", text)


def zip_name(record: dict[str, Any]) -> str:
    parts = [record.get("method") or record["label"], record["sequence"]]
    if record.get("seed") is not None:
        parts.append(f"seed-{record['seed']}")
    parts.append(f"{record['metric']}-{record['quantity']}")
    raw = "__".join(str(p) for p in parts if p)
    return file_safe(raw) + ".zip"


def unique_name(name: str, used: set[str], pattern: str) -> str:
    """``name``, or ``pattern`` filled with 2, 3, ... until unused; marks the result used."""
    out, k = name, 1
    while out in used:
        k += 1
        out = pattern.format(name=name, k=k)
    used.add(out)
    return out


def save_all(folder: str | Path, results: list[Any]) -> list[Path]:
    """One zip per result; file names and, per metric and quantity, ``est_name`` are unique
    (a repeated one gets `` (2)``, `` (3)``... in the order of ``results``)."""
    folder = Path(folder)
    used_files: set[str] = set()
    used_names: dict[tuple[str, str], set[str]] = {}
    written = []
    for res in results:
        name = zip_name(res.record)
        name = unique_name(name[:-4], used_files, "{name}-{k}") + ".zip"
        key = (res.record["metric"], res.record["quantity"])
        est_name = unique_name(estimate_name(res.record), used_names.setdefault(key, set()), "{name} ({k})")
        write_zip(folder / name, res, est_name)
        written.append(folder / name)
    return written
