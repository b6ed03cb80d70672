"""Trajectories named for ``evo_traj`` legends (``vibench eval --save-trajectories DIR``).

``evo_traj`` labels a trajectory by its file's stem (``evo.cli.traj.to_compact_name``:
``Path(name).stem`` unless ``--show_full_names``), and every vibench prediction of a sequence
is ``<sequence>.tum`` in its own run folder, so ``evo_traj tum runs/*/.../MH_01.tum`` shows one
legend ``MH_01`` N times. This writes what ``vibench eval`` scored under names that tell the
estimates apart:

- each estimate as ``DIR/<method>-<sequence>-seed<n>.tum`` (:func:`trajectory_stem`; the method
  carries its corruption, e.g. ``posenet_blur_3``; a repeated name gets ``-2``, ``-3``, ...),
- each ground truth as ``DIR/groundtruth/<sequence>.tum``, for ``evo_traj``'s ``--ref``.

Both are TUM with the source's ``# key: value`` header lines and exact timestamps (nanoseconds
where the source has them), read as ``vibench eval`` read them (format, times file, duplicates
policy), so ``evo_traj tum DIR/*-MH_01-*.tum --ref DIR/groundtruth/MH_01.tum -p`` works without
flags.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from vibench.evaluation.evo_results import file_safe, unique_name

GROUNDTRUTH = "groundtruth"


def trajectory_stem(record: dict[str, Any]) -> str:
    """``<method>-<sequence>[-seed<n>]`` (one part when method and sequence are the same, as for
    a file without vibench's header lines), file-safe."""
    method = str(record.get("method") or record["label"])
    sequence = str(record.get("sequence") or record["label"])
    parts = [method] if method == sequence else [method, sequence]
    if record.get("seed") is not None:
        parts.append(f"seed{record['seed']}")
    return "-".join(file_safe(p).strip("_") or "_" for p in parts)


def save_trajectories(folder: str | Path, results: list[Any], settings: Any) -> list[Path]:
    """Write every estimate of ``results`` (once, however many metrics scored it) and every
    ground truth under evo_traj-friendly names; returns the estimate files written, in order."""
    from vibench.trajectory import read_trajectory, write_tum

    folder = Path(folder)
    firsts: dict[str, dict[str, Any]] = {}
    for res in results:
        firsts.setdefault(res.record["estimate"], res.record)
    used: set[str] = set()
    used_gt: set[str] = set()
    gt_names: dict[str, str] = {}
    written = []
    with warnings.catch_warnings():  # vibench eval showed the warnings of these files already
        warnings.simplefilter("ignore")
        for est_path, rec in firsts.items():
            est = read_trajectory(est_path, settings.est_format, settings.est_times, settings.duplicates)
            path = folder / (unique_name(trajectory_stem(rec), used, "{name}-{k}") + ".tum")
            write_tum(path, est)
            written.append(path)
            ref_key = str(Path(rec["reference"]).resolve())
            if ref_key not in gt_names:
                gt_names[ref_key] = unique_name(
                    file_safe(str(rec["sequence"])).strip("_") or "_", used_gt, "{name}-{k}"
                )
                ref = read_trajectory(
                    rec["reference"], settings.gt_format, settings.gt_times, settings.duplicates
                )
                write_tum(folder / GROUNDTRUTH / f"{gt_names[ref_key]}.tum", ref)
    return written
