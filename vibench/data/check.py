"""``vibench data check``: validate a dataset on disk and summarise it, sequence by sequence."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vibench.errors import VibenchError

RATE_TOLERANCE = 0.1  # relative deviation of a measured rate from the declared one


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
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.present and not self.errors

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__} | {"ok": self.ok}


def _rate(t_ns: np.ndarray) -> float | None:
    if len(t_ns) < 2:
        return None
    return 1e9 / float(np.median(np.diff(t_ns)))


def _check_rate(report: SequenceReport, what: str, measured: float | None,
                declared: float | None) -> None:
    if measured is None or not declared:
        return
    if abs(measured - declared) > RATE_TOLERANCE * declared:
        report.errors.append(f"{what} rate {measured:.1f} Hz is far from the declared {declared:g} Hz")


def check_sequence(loader: Any, name: str) -> SequenceReport:
    cfg = loader.config
    rep = SequenceReport(name)
    if not loader.is_present(name):
        rep.present = False
        rep.errors.append(f"missing: {loader.groundtruth_file(name)}")
        return rep
    seq = loader.sequence(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            gt = seq.groundtruth
            rep.gt_poses = len(gt)
            gt_ns = gt.t_ns if gt.t_ns is not None else np.round(gt.t * 1e9).astype(np.int64)
            rep.gt_rate = _rate(gt_ns)
            rep.duration_s = float(gt_ns[-1] - gt_ns[0]) / 1e9
        except VibenchError as exc:
            rep.errors.append(str(exc))
            return rep
        _check_rate(rep, "ground-truth", rep.gt_rate, cfg.rates.get("groundtruth"))
        for kind in ("camera", "imu"):
            try:
                stream = getattr(seq, kind)
            except VibenchError as exc:
                rep.errors.append(str(exc))
                continue
            if stream is None:
                rep.warnings.append(f"no {kind}")
                continue
            n = len(stream)
            rate = _rate(stream.t_ns)
            inside = seq.covered(stream.t_ns)
            coverage = float(inside.mean()) if n else 0.0
            if kind == "camera":
                rep.camera_frames, rep.camera_rate, rep.camera_coverage = n, rate, coverage
                missing = [p for p in stream.paths if not p.exists()]
                if missing:
                    rep.errors.append(f"{len(missing)} of {n} images listed in data.csv are missing "
                                      f"(first: {missing[0]})")
            else:
                rep.imu_samples, rep.imu_rate, rep.imu_coverage = n, rate, coverage
            label = "camera" if kind == "camera" else "IMU"
            _check_rate(rep, label, rate, cfg.rates.get(kind) or stream.rate_hz)
            if n and coverage == 0.0:
                rep.errors.append(f"ground truth does not cover any {label} timestamp")
            elif coverage < 1.0:
                rep.warnings.append(f"{int((~inside).sum())} {label} stamps outside the ground truth "
                                    "(dropped when loading)")
    return rep


def check_dataset(loader: Any, sequences: list[str] | None = None) -> list[SequenceReport]:
    names = sequences or list(loader.config.sequences)
    if not loader.config.root.exists():
        from vibench.data.loaders import require_present

        require_present(loader)  # raises the "where vibench looked, how to set it" error
    for s in names:
        loader.config.folder(s)  # unknown names: clear error with a suggestion
    return [check_sequence(loader, s) for s in names]
