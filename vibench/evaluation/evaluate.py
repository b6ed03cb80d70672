"""Score estimate trajectories against references: read -> associate -> align -> metrics -> records."""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from vibench import __version__
from vibench.api import AlignedPair, Metric, MetricOptions, MetricValue
from vibench.errors import InputFileError, VibenchError
from vibench.evaluation import align as alignment
from vibench.evaluation.references import (
    TRAJECTORY_SUFFIXES,
    find_reference,
    is_reference_name,
    same_file,
)
from vibench.evaluation.summary import statistics
from vibench.results.record import STAT_KEYS, make_record
from vibench.trajectory import Association, Trajectory, associate, read_trajectory
from vibench.trajectory.bag import is_bag_spec

#: Files in prediction folders that are not trajectories (written beside vibench's predictions).
SIDE_FILES = (".relative.txt", ".variance.txt", "_times.txt")
#: Files of run folders and tools' layouts that are never estimates.
NOT_TRAJECTORIES = ("times.txt", "metrics.csv")
#: rpg_trajectory_evaluation's ground truth beside its ``stamped_traj_estimate*.txt``.
RPG_GROUNDTRUTH = "stamped_groundtruth.txt"


class EvaluationWarning(UserWarning):
    """A trajectory was scored with NaN (degenerate alignment); the batch goes on."""


def is_trajectory_name(name: str) -> bool:
    """Whether a file found in a folder is scored: trajectory suffix, not hidden, not a side file."""
    low = name.lower()
    return (
        low.endswith(TRAJECTORY_SUFFIXES)
        and not low.startswith(".")
        and not low.endswith(SIDE_FILES)
        and low not in NOT_TRAJECTORIES
    )


def _is_run_folder(folder: Path) -> bool:
    """A vibench run folder (``config.json`` beside ``predictions/``)."""
    return (folder / "config.json").is_file() and (folder / "predictions").is_dir()


def _trajectory_files(folder: Path, gt: Path | None) -> list[Path]:
    """The estimates in a folder tree: in vibench run folders only ``predictions/`` is searched;
    side files, ``metrics.csv`` and the references themselves (``--gt`` FILE, files of the ``--gt``
    folder named as ground truth, e.g. ``x_gt.txt``, or rpg's ``stamped_groundtruth.txt`` when it
    is its folder's reference) are skipped."""
    gt_file = gt.resolve() if gt is not None and gt.is_file() else None
    gt_dir = gt.resolve() if gt is not None and gt.is_dir() else None
    found: list[Path] = []
    for root, dirs, files in os.walk(folder):
        here = Path(root)
        if _is_run_folder(here):
            dirs[:] = ["predictions"]
            files = []
        dirs.sort()
        for name in files:
            path = here / name
            if not is_trajectory_name(name) or not path.is_file():
                continue
            if gt_file is not None and path.resolve() == gt_file:
                continue
            if gt_dir is not None and here.resolve() == gt_dir and is_reference_name(path.stem):
                continue  # a reference of the --gt folder that the estimates' folder also holds
            if name == RPG_GROUNDTRUTH and gt is None:
                continue
            found.append(path)
    return sorted(found)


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
    duplicates: str = "keep"  # keep (as evo) | first | error
    options: MetricOptions = field(default_factory=MetricOptions)
    data_root: str | None = None  # for ground truth found through a `# dataset:` header
    datasets_file: str | None = None
    #: "nan": a degenerate alignment (static or collinear positions, too few pairs) gives the
    #: metric's record NaN statistics and a ``note``, with one :class:`EvaluationWarning` naming
    #: the file, and the batch goes on; "error": it stops the evaluation.
    on_degenerate: str = "nan"

    def __post_init__(self) -> None:
        """Settings are checked when made, so every caller (vibench eval, a run's scoring, the
        plots) refuses the same impossible values with the same message."""
        import math

        from vibench.errors import UnknownNameError
        from vibench.trajectory import DUPLICATE_POLICIES, FORMATS, SYNC_MODES

        def number(
            name: str,
            value: float,
            *,
            positive: bool = False,
            non_negative: bool = False,
            finite: bool = False,
        ) -> None:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
                raise VibenchError(f"`{name}` must be a number, got {value!r}")
            if finite and math.isinf(value):
                raise VibenchError(f"`{name}` must be finite, got {value}")
            if positive and value <= 0:
                raise VibenchError(f"`{name}` must be greater than 0, got {value:g}")
            if non_negative and value < 0:
                raise VibenchError(f"`{name}` must be 0 or more, got {value:g}")

        if self.sync not in SYNC_MODES:
            raise UnknownNameError("sync mode", self.sync, SYNC_MODES)
        if self.duplicates not in DUPLICATE_POLICIES:
            raise UnknownNameError("duplicates policy", self.duplicates, DUPLICATE_POLICIES)
        for name in ("est_format", "gt_format"):
            if getattr(self, name) not in (*FORMATS, "bag", "auto"):
                raise UnknownNameError("trajectory format", getattr(self, name), (*FORMATS, "bag", "auto"))
        alignment.check_settings(self.align, self.align_frames)
        if self.on_degenerate not in ("nan", "error"):
            raise UnknownNameError("on_degenerate", self.on_degenerate, ("nan", "error"))
        number("max_diff", self.max_diff, non_negative=True)
        number("t_offset", self.t_offset, finite=True)
        opts = self.options
        if opts.delta_unit not in ("frames", "m"):
            raise UnknownNameError("delta unit", opts.delta_unit, ("frames", "m"))
        number("delta_tol", opts.delta_tol, positive=True, finite=True)
        if opts.delta is not None:
            number("delta", opts.delta, positive=True, finite=True)


@dataclass
class EvalResult:
    """One (estimate, metric, quantity): the record plus what evo result zips need."""

    record: dict[str, Any]
    value: MetricValue
    alignment: alignment.Alignment
    association: Association


# ----------------------------------------------------------------------------- inputs


def expand_estimates(paths: Iterable[str | Path], gt: str | Path | None = None) -> list[Path]:
    """Files as given; folders give their trajectory files (recursively, sorted; see
    :func:`_trajectory_files` for what is skipped). ``gt``: the ``--gt`` argument."""
    out: list[Path] = []
    gt_path = Path(gt) if gt is not None else None
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            found = _trajectory_files(p, gt_path)
            if not found:
                raise InputFileError(p, "folder holds no trajectory files (*.tum, *.txt, *.csv)")
            out.extend(found)
        elif is_bag_spec(p):
            out.append(p)  # a ROS bag's topic, BAG:/TOPIC
        elif not p.exists():
            raise InputFileError(p, "no such file")
        else:
            out.append(p)
    return out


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
            f"metric '{spec.name}' from plugin '{spec.source}' is not a vibench.api.Metric ({spec.target})"
        )
    return spec.name, metric, spec.extra


class Evaluator:
    """Scores many estimates in one process; reference files are read once and cached."""

    def __init__(self, settings: EvalSettings) -> None:
        self.settings = settings
        self.metrics = [load_metric(name) for name in settings.metrics]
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
        if sequence in (".", "..") or any(c in sequence for c in "/\\") or "\0" in sequence:
            raise InputFileError(
                est_path,
                f"header 'sequence: {sequence}' is not a plain name "
                "(no path separators, '.' or '..'): it names a ground-truth file",
            )
        if gt is None and est.meta.get("dataset") and est.meta.get("sequence"):
            return self.reference_from_dataset(est_path, est.meta["dataset"], sequence)
        rpg = est_path.parent / RPG_GROUNDTRUTH
        if gt is None and rpg.is_file() and est_path.name != RPG_GROUNDTRUTH:
            return rpg  # rpg_trajectory_evaluation's layout
        if gt is None:
            raise VibenchError(
                f"{est_path}: no ground truth given; name a file or folder with `gt` "
                f"(sequence '{sequence}'), or give the file '# dataset:' and '# sequence:' header lines"
            )
        if gt.is_dir():
            return find_reference(
                gt, sequence, est.meta.get("dataset"), self.settings.datasets_file, estimate=est_path
            )
        if not gt.exists() and not is_bag_spec(gt):
            raise InputFileError(gt, "no such file")
        if same_file(gt, est_path):
            raise InputFileError(
                est_path, f"is its own ground truth ({gt}): an estimate is never scored against itself"
            )
        return gt

    def reference_from_dataset(self, est_path: Path, dataset: str, sequence: str) -> Path:
        """Ground truth named by the estimate's ``# dataset:`` / ``# sequence:`` header lines."""
        from vibench.data.loaders import open_dataset

        key = (dataset, self.settings.data_root, self.settings.datasets_file)
        if key not in self._loaders:
            self._loaders[key] = open_dataset(
                dataset, data_root=self.settings.data_root, user_file=self.settings.datasets_file
            )
        loader = self._loaders[key]
        if sequence not in loader.config.sequences:
            from vibench.errors import UnknownNameError

            raise UnknownNameError(
                f"sequence of dataset '{dataset}' (header of {est_path})", sequence, loader.config.sequences
            )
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

    def evaluate_association(self, assoc: Association, est_path: Path, ref_path: Path) -> list[EvalResult]:
        s = self.settings
        # mode -> (alignment, aligned pair, note): a degenerate mode is tried (and reported) once
        aligned: dict[str, tuple[alignment.Alignment, AlignedPair, str | None]] = {}
        results: list[EvalResult] = []
        for name, metric, _extra in self.metrics:
            mode = s.align or metric.default_align
            if mode not in aligned:
                try:
                    al = alignment.estimate(assoc, mode, s.align_frames)
                except alignment.AlignmentError as exc:
                    if s.on_degenerate != "nan":
                        raise VibenchError(f"{est_path}: {exc}") from None
                    warnings.warn(
                        f"{est_path}: {exc}; its {mode}-aligned records are NaN",
                        EvaluationWarning,
                        stacklevel=2,
                    )
                    al = replace(alignment.estimate(assoc, "none"), mode=mode)
                    aligned[mode] = (al, AlignedPair(assoc, al), str(exc))
                else:
                    aligned[mode] = (al, AlignedPair(replace(assoc, est=al.apply(assoc.est)), al), None)
            al, pair, note = aligned[mode]
            for value in metric.compute(pair, s.options):
                rec = self._record(est_path, ref_path, assoc, name, metric, al, value)
                if note is not None:
                    rec.update({k: float("nan") for k in STAT_KEYS})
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
        return make_record(
            statistics(value.errors),
            value.extra,
            estimate=str(est_path),
            reference=str(ref_path),
            label=label,
            sequence=meta.get("sequence") or assoc.ref.meta.get("sequence") or label,
            # corrupted-input predictions are their own rows in tables, e.g. "posenet (blur:3)"
            method=(meta.get("method") or label)
            + (f" ({meta['corruption']})" if meta.get("corruption") else ""),
            corruption=meta.get("corruption"),
            dataset=meta.get("dataset"),
            task=meta.get("task"),
            seed=_seed_of(est_path, meta),
            metric=metric_name,
            quantity=value.quantity,
            unit=value.unit,
            primary_stat=metric.primary_stat,
            align=al.mode,
            align_frames=al.frames if al.mode not in ("none", "origin") else None,
            scale=float(al.scale),
            pairs=int(assoc.pairs),
            count=int(np.size(value.errors)),
            sync=assoc.sync,
            max_diff=float(s.max_diff),
            t_offset=float(s.t_offset),
            delta=(1.0 if opts.delta is None else float(opts.delta)) if relative else None,
            delta_unit=opts.delta_unit if relative else None,
            all_pairs=bool(opts.all_pairs) if relative else None,
            pairs_from=("reference" if opts.pairs_from_reference else "estimate") if relative else None,
            tool=f"vibench {__version__}",
        )


def evaluate(
    estimates: Iterable[str | Path],
    gt: str | Path | None,
    settings: EvalSettings,
    progress: Callable[[int, int, Path], None] | None = None,
) -> list[EvalResult]:
    """Score every estimate file (folders expanded, :func:`expand_estimates`); raises a
    :class:`VibenchError` naming the first bad input."""
    return evaluate_files(expand_estimates(estimates, gt), gt, settings, progress)


def evaluate_files(
    paths: Sequence[Path],
    gt: str | Path | None,
    settings: EvalSettings,
    progress: Callable[[int, int, Path], None] | None = None,
) -> list[EvalResult]:
    """Score estimate files already expanded by :func:`expand_estimates`."""
    evaluator = Evaluator(settings)
    gt_path = Path(gt) if gt is not None else None
    out: list[EvalResult] = []
    for k, path in enumerate(paths):
        out.extend(evaluator.evaluate_file(path, gt_path))
        if progress is not None:
            progress(k + 1, len(paths), path)
    return out
