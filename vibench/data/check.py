"""``vibench data check``: validate a dataset on disk and summarise it, sequence by sequence.

Besides files, rates and coverage, it says which kinds of method each sequence can feed: visual
methods need camera images, inertial ones IMU data, fusion methods both. A sequence without IMU is
not usable by inertial methods, and the report names the file where the data was expected. A sample
of the images is decoded, so corrupt image files are found before a training run trips on them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vibench.errors import VibenchError

RATE_TOLERANCE = 0.1  # relative deviation of a measured rate from the declared one
IMAGE_SAMPLE = 5  # images decoded per sequence (evenly spaced, first and last included)

#: Method kinds by the inputs they need (``inputs`` of a registered method).
KINDS: dict[str, tuple[str, ...]] = {
    "visual": ("camera",),
    "inertial": ("imu",),
    "visual-inertial": ("camera", "imu"),
}
_LABEL = {"camera": "camera images", "imu": "IMU data"}


@dataclass
class SequenceReport:
    name: str
    present: bool = True
    camera_frames: int = 0
    camera_rate: float | None = None
    imu_samples: int = 0
    imu_rate: float | None = None
    gt_poses: int = 0
    gt_rate: float | None = None
    duration_s: float | None = None
    camera_coverage: float | None = None  # fraction of frames inside the ground-truth span
    imu_coverage: float | None = None
    images_decoded: int = 0
    missing_inputs: dict[str, str] = field(default_factory=dict)  # "camera"/"imu" -> expected path
    usable_by: dict[str, bool] = field(default_factory=dict)  # method kind -> has its inputs
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Present, readable and consistent (see ``usable_by`` for what each method kind needs)."""
        return self.present and not self.errors

    def ok_for(self, inputs: tuple[str, ...] | list[str]) -> bool:
        return self.present and not self.errors and not set(inputs) & set(self.missing_inputs)

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__} | {"ok": self.ok}


def _rate(t_ns: np.ndarray) -> float | None:
    if len(t_ns) < 2:
        return None
    return 1e9 / float(np.median(np.diff(t_ns)))


def _check_rate(report: SequenceReport, what: str, measured: float | None, declared: float | None) -> None:
    if measured is None or not declared:
        return
    if abs(measured - declared) > RATE_TOLERANCE * declared:
        report.errors.append(f"{what} rate {measured:.1f} Hz is far from the declared {declared:g} Hz")


def expected_file(seq: Any, modality: str) -> Path:
    """Where the loader looks for a sequence's camera or IMU data (for the report)."""
    layout = seq.meta.get("layout")
    if layout == "euroc" and seq.meta.get("mav0"):
        return Path(seq.meta["mav0"]) / ("cam0" if modality == "camera" else "imu0") / "data.csv"
    if layout == "penncosyvio":
        return Path(seq.root) / ("timestamps_cameras.txt" if modality == "camera" else "imu.txt")
    return Path(seq.root)


def decode_sample(paths: list[Path], count: int = IMAGE_SAMPLE) -> tuple[int, list[str]]:
    """Decode up to ``count`` evenly spaced images; return (decoded, problems)."""
    import cv2

    present = [p for p in paths if p.exists()]
    if not present:
        return 0, []
    picks = sorted({int(round(i)) for i in np.linspace(0, len(present) - 1, min(count, len(present)))})
    problems, decoded = [], 0
    for i in picks:
        path = present[i]
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None or image.size == 0:
            problems.append(f"image {path} cannot be decoded (corrupt or not an image)")
        else:
            decoded += 1
    return decoded, problems


def check_sequence(loader: Any, name: str, whole_only: bool = False) -> SequenceReport:
    """The report on one sequence. ``whole_only``: only what makes it whole -- present, its ground
    truth and streams readable, the images its data.csv lists there -- not rates, coverage or the
    decoding of images (what ``vibench data fetch`` checks in staging, before placing it)."""
    cfg = loader.config
    rep = SequenceReport(name)
    if not loader.is_present(name):
        rep.present = False
        rep.errors.append(f"missing: {loader.groundtruth_file(name)}")
        rep.usable_by = {kind: False for kind in KINDS}
        return rep
    seq = loader.sequence(name)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _check_streams(rep, seq, cfg, whole_only)
    for w in caught:
        text = str(w.message)
        if text not in rep.warnings and not any(text in e for e in rep.errors):
            rep.warnings.append(text)
    rep.usable_by = {kind: rep.ok_for(inputs) for kind, inputs in KINDS.items()}
    return rep


def _check_streams(rep: SequenceReport, seq: Any, cfg: Any, whole_only: bool = False) -> None:
    try:
        gt = seq.groundtruth
        rep.gt_poses = len(gt)
        gt_ns = gt.t_ns if gt.t_ns is not None else np.round(gt.t * 1e9).astype(np.int64)
        rep.gt_rate = _rate(gt_ns)
        rep.duration_s = float(gt_ns[-1] - gt_ns[0]) / 1e9
    except VibenchError as exc:
        rep.errors.append(str(exc))
        return
    declared_gt = cfg.rates.get("groundtruth")
    if (
        not whole_only
        and rep.gt_rate is not None
        and declared_gt
        and abs(rep.gt_rate - declared_gt) > RATE_TOLERANCE * declared_gt
    ):
        # only interpolation between poses depends on it (every stream is looked up by time):
        # a warning, not an error -- e.g. ground truth resampled at the camera's stamps
        rep.warnings.append(
            f"ground-truth rate {rep.gt_rate:.1f} Hz differs from the declared {declared_gt:g} Hz "
            "(poses are interpolated between its rows)"
        )
    for kind in ("camera", "imu"):
        try:
            stream = getattr(seq, kind)
        except VibenchError as exc:
            rep.errors.append(str(exc))
            continue
        if stream is None or len(stream) == 0:
            where = expected_file(seq, kind)
            rep.missing_inputs[kind] = str(where)
            users = [k for k, inputs in KINDS.items() if kind in inputs]
            rep.warnings.append(
                f"no {_LABEL[kind]} (expected {where}): not usable by {' or '.join(users)} methods"
            )
            continue
        n = len(stream)
        rate = _rate(stream.t_ns)
        inside = seq.covered(stream.t_ns)
        coverage = float(inside.mean()) if n else 0.0
        if kind == "camera":
            rep.camera_frames, rep.camera_rate, rep.camera_coverage = n, rate, coverage
            missing = [p for p in stream.paths if not p.exists()]
            if missing:
                rep.errors.append(
                    f"{len(missing)} of {n} images listed in data.csv are missing (first: {missing[0]})"
                )
            if whole_only:
                continue
            rep.images_decoded, problems = decode_sample(list(stream.paths))
            rep.errors.extend(problems)
        else:
            rep.imu_samples, rep.imu_rate, rep.imu_coverage = n, rate, coverage
            if whole_only:
                continue
        label = "camera" if kind == "camera" else "IMU"
        _check_rate(rep, label, rate, cfg.rates.get(kind) or stream.rate_hz)
        if n and coverage == 0.0:
            rep.errors.append(f"ground truth does not cover any {label} timestamp")
        elif coverage < 1.0:
            rep.warnings.append(
                f"{int((~inside).sum())} {label} stamps outside the ground truth (dropped when loading)"
            )


def check_dataset(loader: Any, sequences: list[str] | None = None) -> list[SequenceReport]:
    names = sequences or list(loader.config.sequences)
    if not loader.config.root.exists():
        loader.require_present()  # raises the "where vibench looked, how to set it" error
    for s in names:
        loader.config.folder(s)  # unknown names: clear error with a suggestion
    return [check_sequence(loader, s) for s in names]
