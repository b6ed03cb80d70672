"""Score estimate trajectories against references: read -> associate -> align -> metrics -> records."""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from vibench import __version__
from vibench.api import AlignedPair, Metric, MetricOptions, MetricValue
from vibench.errors import InputFileError, VibenchError
from vibench.evaluation import align as alignment
from vibench.evaluation.records import statistics
from vibench.trajectory import Association, Trajectory, associate, read_trajectory

TRAJECTORY_SUFFIXES = (".tum", ".txt", ".csv")
#: Files in prediction folders that are not trajectories (written beside vibench's predictions).
SIDE_FILES = (".relative.txt", ".variance.txt", "_times.txt")


def is_trajectory_name(name: str) -> bool:
    """Whether a file found in a folder is scored: trajectory suffix, not hidden, not a side file."""
    low = name.lower()
    return (low.endswith(TRAJECTORY_SUFFIXES) and not low.startswith(".")
            and not low.endswith(SIDE_FILES) and low != "times.txt")


@dataclass
class EvalSettings:
    metrics: Sequence[str] = ("ate",)
    align: str | None = None  # None: each metric's default
    align_frames: int | None = None
    max_diff: float = 0.01
    t_offset: float = 0.0
    sync: str = "nearest"
    est_format: str = "auto"
    gt_format: str = "auto"
    est_times: str | None = None
    gt_times: str | None = None
    duplicates: str = "error"
    options: MetricOptions = field(default_factory=MetricOptions)
    data_root: str | None = None  # for ground truth found through a `# dataset:` header
    datasets_file: str | None = None
    #: "error": a degenerate alignment stops the evaluation (the CLI); "nan": the metric's record
    #: gets NaN statistics and a ``note`` (scoring runs of trivial references, static estimates).
    on_degenerate: str = "error"


@dataclass
class EvalResult:
    """One (estimate, metric, quantity): the record plus what evo result zips need."""

    record: dict[str, Any]
    value: MetricValue
    alignment: alignment.Alignment
    association: Association


# ----------------------------------------------------------------------------- inputs


def expand_estimates(paths: Iterable[str | Path]) -> list[Path]:
    """Files as given; folders give their trajectory files (recursively, sorted)."""
    out: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            found = sorted(f for f in p.rglob("*") if f.is_file() and is_trajectory_name(f.name))
            if not found:
                raise InputFileError(p, "folder holds no trajectory files (*.tum, *.txt, *.csv)")
            out.extend(found)
        elif not p.exists():
            raise InputFileError(p, "no such file")
        else:
            out.append(p)
    return out


_GT_INSIDE = (
    "mav0/state_groundtruth_estimate0/data.csv",
    "state_groundtruth_estimate0/data.csv",
    "groundtruth.txt",
    "groundtruth.tum",
    "pose.txt",
    "data.csv",
)
_GT_SUFFIXES = ("", "_gt", "_groundtruth", "-groundtruth", ".gt")


def find_reference(gt_dir: Path, sequence: str) -> Path:
    """The ground-truth file for ``sequence`` in a folder (by file stem or sub-folder name)."""
    from vibench.data.config import path_component

    path_component(sequence, "sequence name (a '# sequence:' header or the file name)")
    hits: list[Path] = []
    for suffix in _GT_SUFFIXES:
        for ext in TRAJECTORY_SUFFIXES:
            cand = gt_dir / f"{sequence}{suffix}{ext}"
            if cand.is_file():
                hits.append(cand)
    sub = gt_dir / sequence
    if sub.is_dir():
        hits.extend(sub / rel for rel in _GT_INSIDE if (sub / rel).is_file())
    if not hits:
        raise InputFileError(
            gt_dir,
            f"no ground truth for sequence '{sequence}' (looked for {sequence}.txt/.tum/.csv, "
            f"{sequence}_gt.*, and {sequence}/mav0/state_groundtruth_estimate0/data.csv, "
            f"{sequence}/pose.txt)",
        )
    return hits[0]


def _seed_of(path: Path, meta: dict[str, str]) -> int | None:
    if "seed" in meta:
        try:
            return int(meta["seed"])
        except ValueError:
            return None
    for part in reversed(path.parts):
        m = re.fullmatch(r"seed[-_]?(\d+)", part)
        if m:
            return int(m.group(1))
    return None


# ----------------------------------------------------------------------------- scoring


def load_metric(name: str) -> tuple[str, Metric, dict[str, Any]]:
    from vibench import registry

    spec = registry.metrics().get(name)
    target = spec.load()
    metric = target() if isinstance(target, type) else target
    if not isinstance(metric, Metric):
        raise VibenchError(
            f"metric '{spec.name}' from plugin '{spec.source}' is not a vibench.api.Metric "
            f"({spec.target})"
        )
    return spec.name, metric, spec.extra


class Evaluator:
    """Scores many estimates in one process; reference files are read once and cached."""

    def __init__(self, settings: EvalSettings) -> None:
        self.settings = settings
        self.metrics = [load_metric(name) for name in settings.metrics]
        if settings.align is not None and settings.align not in alignment.ALIGN_MODES:
            from vibench.errors import UnknownNameError

            raise UnknownNameError("alignment", settings.align, alignment.ALIGN_MODES)
        self._refs: dict[tuple[str, str | None], Trajectory] = {}
        self._loaders: dict[tuple[Any, ...], Any] = {}

    def read_reference(self, path: Path) -> Trajectory:
        key = (str(path.resolve()), self.settings.gt_times)
        if key not in self._refs:
            self._refs[key] = read_trajectory(
                path, self.settings.gt_format, self.settings.gt_times, self.settings.duplicates
            )
        return self._refs[key]

    def resolve_reference(self, est_path: Path, est: Trajectory, gt: Path | None) -> Path:
        sequence = est.meta.get("sequence") or est_path.stem
        if gt is None and est.meta.get("dataset") and est.meta.get("sequence"):
            return self.reference_from_dataset(est_path, est.meta["dataset"], sequence)
        if gt is None:
            raise VibenchError(
                f"{est_path}: no ground truth given; pass --gt FILE or --gt FOLDER "
                f"(sequence '{sequence}'), or give the file '# dataset:' and '# sequence:' header lines"
            )
        if gt.is_dir():
            return find_reference(gt, sequence)
        if not gt.exists():
            raise InputFileError(gt, "no such file")
        return gt

    def reference_from_dataset(self, est_path: Path, dataset: str, sequence: str) -> Path:
        """Ground truth named by the estimate's ``# dataset:`` / ``# sequence:`` header lines."""
        from vibench.data.loaders import open_dataset

        key = (dataset, self.settings.data_root, self.settings.datasets_file)
        if key not in self._loaders:
            self._loaders[key] = open_dataset(dataset, data_root=self.settings.data_root,
                                              user_file=self.settings.datasets_file)
        loader = self._loaders[key]
        if sequence not in loader.config.sequences:
            from vibench.errors import UnknownNameError

            raise UnknownNameError(f"sequence of dataset '{dataset}' (header of {est_path})",
                                   sequence, loader.config.sequences)
        path = Path(loader.groundtruth_file(sequence))
        if not path.exists():
            loader.prepare()
        return path

    def evaluate_file(self, est_path: Path, gt: Path | None) -> list[EvalResult]:
        s = self.settings
        est = read_trajectory(est_path, s.est_format, s.est_times, s.duplicates)
        ref_path = self.resolve_reference(est_path, est, gt)
        ref = self.read_reference(ref_path)
        assoc = associate(ref, est, max_diff=s.max_diff, t_offset=s.t_offset, sync=s.sync)
        return self.evaluate_association(assoc, est_path, ref_path)

    def evaluate_association(
        self, assoc: Association, est_path: Path, ref_path: Path
    ) -> list[EvalResult]:
        s = self.settings
        aligned: dict[str, tuple[alignment.Alignment, AlignedPair]] = {}
        results: list[EvalResult] = []
        for name, metric, extra in self.metrics:
            mode = s.align or metric.default_align
            note = None
            if mode not in aligned:
                try:
                    al = alignment.estimate(assoc, mode, s.align_frames)
                except alignment.AlignmentError as exc:
                    if s.on_degenerate != "nan":
                        raise
                    note = str(exc)
                    al = replace(alignment.estimate(assoc, "none"), mode=mode)
                else:
                    pair = AlignedPair(replace(assoc, est=al.apply(assoc.est)), al)
                    aligned[mode] = (al, pair)
            if note is not None:
                pair = AlignedPair(assoc, al)
            else:
                al, pair = aligned[mode]
            for value in metric.compute(pair, s.options):
                rec = self._record(est_path, ref_path, assoc, name, metric, al, value)
                if note is not None:
                    rec.update({k: float("nan") for k in ("rmse", "mean", "median", "std", "min",
                                                          "max", "sse")})
                    rec["note"] = note
                results.append(EvalResult(rec, value, al, pair.association))
        return results

    def _record(
        self,
        est_path: Path,
        ref_path: Path,
        assoc: Association,
        metric_name: str,
        metric: Metric,
        al: alignment.Alignment,
        value: MetricValue,
    ) -> dict[str, Any]:
        s = self.settings
        meta = assoc.est.meta
        label = est_path.stem
        relative = metric.relative
        opts = s.options
        rec: dict[str, Any] = {
            "estimate": str(est_path),
            "reference": str(ref_path),
            "label": label,
            "sequence": meta.get("sequence") or assoc.ref.meta.get("sequence") or label,
            # corrupted-input predictions are their own rows in tables, e.g. "posenet (blur:3)"
            "method": (meta.get("method") or label)
            + (f" ({meta['corruption']})" if meta.get("corruption") else ""),
            "corruption": meta.get("corruption"),
            "dataset": meta.get("dataset"),
            "task": meta.get("task"),
            "seed": _seed_of(est_path, meta),
            "metric": metric_name,
            "quantity": value.quantity,
            "unit": value.unit,
            "primary_stat": metric.primary_stat,
            "align": al.mode,
            "align_frames": al.frames if al.mode not in ("none", "origin") else None,
            "scale": float(al.scale),
            "pairs": int(assoc.pairs),
            "count": int(np.size(value.errors)),
            "sync": assoc.sync,
            "max_diff": float(s.max_diff),
            "t_offset": float(s.t_offset),
            "delta": (1.0 if opts.delta is None else float(opts.delta)) if relative else None,
            "delta_unit": opts.delta_unit if relative else None,
            "all_pairs": bool(opts.all_pairs) if relative else None,
            "pairs_from": ("reference" if opts.pairs_from_reference else "estimate")
            if relative
            else None,
        }
        rec.update(statistics(value.errors))
        rec["tool"] = f"vibench {__version__}"
        rec.update(value.extra)
        return rec


def evaluate(
    estimates: Iterable[str | Path],
    gt: str | Path | None,
    settings: EvalSettings,
    progress: Callable[[int, int, Path], None] | None = None,
) -> list[EvalResult]:
    """Score every estimate file; raises a :class:`VibenchError` naming the first bad input."""
    paths = expand_estimates(estimates)
    evaluator = Evaluator(settings)
    gt_path = Path(gt) if gt is not None else None
    out: list[EvalResult] = []
    for k, path in enumerate(paths):
        out.extend(evaluator.evaluate_file(path, gt_path))
        if progress is not None:
            progress(k + 1, len(paths), path)
    return out
