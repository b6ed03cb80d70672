"""Time estimates of planned runs, for ``--dry-run``, the progress ETA and ``bench status``.

A run's estimate is ``epochs x seconds per epoch + START_S``. Seconds per epoch come, in order,
from:

1. runs in the bench folder of the same method, task, dataset and split with the same
   per-epoch settings (image size, batch size, samples per epoch, max batches) -- whatever their
   epochs or other options -- as the median of their ``metrics.csv`` epoch times;
2. else the training samples per epoch (``samples_per_epoch``, or the frames of the training
   sequences less the validation share, capped by ``max_batches``) over a reference rate:
   :data:`REFERENCE_RATES`, samples/s measured at 64x64 with the ``quick`` preset on 2 CPU cores
   (benchmarks/README.md), scaled by (64 / image size)^2 for methods that read images. Fusion
   methods take the slowest of their baselines' rates, divided by the frames of their tuples.

The second kind is rough (to within a factor of 2); the first is what this machine did.
"""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

from vibench.bench import state
from vibench.bench.plan import Run

#: samples/s at 64x64, quick preset, 2 CPU cores, uncontended (benchmarks/README.md).
REFERENCE_RATES = {"posenet": 59.0, "imunet": 79.0, "flownet": 36.0, "mean-pose": 1500.0,
                   "zero-motion": 3000.0, "constant-velocity": 3000.0, "gyro-integration": 3000.0}
#: references that read no images (their rate does not scale with the image size)
_IMU_REFERENCES = ("zero-motion", "constant-velocity", "gyro-integration")
#: process start-up, imports, data loading, prediction and scoring of one run (seconds).
START_S = 8.0
_EPOCH_KEYS = ("image_size", "batch_size", "samples_per_epoch", "max_batches")


def _shape(run: Run) -> tuple[Any, ...]:
    return (run.method, run.task, run.dataset, run.split,
            *(run.engine.get(k) for k in _EPOCH_KEYS))


def measured_epoch_seconds(out: Path) -> dict[tuple[Any, ...], list[float]]:
    """Epoch times of every run under a bench folder, by the settings that decide them."""
    import json

    found: dict[tuple[Any, ...], list[float]] = {}
    for cfg_path in Path(out).glob("*/*/*/*/*/seed-*/config.json"):
        try:
            cfg = json.loads(cfg_path.read_text())
            engine = cfg["engine"]
            shape = (cfg["method"], cfg["task"], cfg["dataset"], cfg["split"],
                     *(engine.get(k) for k in _EPOCH_KEYS))
        except (OSError, ValueError, KeyError, TypeError):
            continue
        found.setdefault(shape, []).extend(state.epoch_seconds(cfg_path.parent))
    return found


def _frames(run: Run, cache: dict[tuple[str, str, str], int | None]) -> int | None:
    key = (run.dataset, run.split, run.task)
    if key not in cache:
        try:
            from vibench.data.loaders import open_dataset

            loader = open_dataset(run.dataset)
            split = loader.config.split(run.task, run.split)
            total = 0
            for name in split.train:
                if not loader.is_present(name):
                    raise FileNotFoundError(name)
                cam = loader.sequence(name).camera
                total += len(cam) if cam is not None else len(loader.sequence(name).frame_index())
            cache[key] = int(total * (1.0 - float(run.engine.get("val_fraction", 0.1))))
        except Exception:  # absent or unreadable data: no estimate from frames
            cache[key] = None
    return cache[key]


def _rate(run: Run) -> float | None:
    from vibench import registry

    spec = registry.methods().get(run.method)
    inputs = tuple(spec.extra.get("inputs") or ())
    size = float(run.engine.get("image_size", 64))
    scale = (64.0 / size) ** 2 if "camera" in inputs else 1.0
    if run.method in REFERENCE_RATES:
        return REFERENCE_RATES[run.method] * (1.0 if run.method in _IMU_REFERENCES else scale)
    visual = "posenet" if run.task == "apr" else "flownet"
    rates = []
    if "camera" in inputs:
        rates.append(REFERENCE_RATES[visual] * scale)
    if "imu" in inputs:
        rates.append(REFERENCE_RATES["imunet"])
    if not rates:
        return None
    frames = int(run.options.get("steps", 0) or 0) + 1
    return min(rates) / frames


def estimate(runs: list[Run], out: Path) -> None:
    """Set ``estimate_s`` of each run (None where neither source gives a figure)."""
    measured = measured_epoch_seconds(out)
    frames: dict[tuple[str, str, str], int | None] = {}
    for run in runs:
        epoch_s = None
        seen = measured.get(_shape(run))
        if seen:
            epoch_s = statistics.median(seen)
        else:
            rate = _rate(run)
            samples = int(run.engine.get("samples_per_epoch", 0) or 0) or _frames(run, frames)
            if samples and int(run.engine.get("max_batches", 0) or 0):
                samples = min(samples, int(run.engine["max_batches"]) * int(run.engine["batch_size"]))
            if rate and samples:
                epoch_s = samples / rate
        run.estimate_s = None if epoch_s is None else START_S + run.epochs * epoch_s
