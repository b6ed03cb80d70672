"""Time estimates of planned runs, for ``--dry-run``, the progress ETA and ``bench status``.

A run's wall time is split into a part that grows with its epochs and a fixed part::

    run_s = fixed_s + epochs x epoch_s
    epoch_s = (train samples x train cost + validation samples x validation cost) / speed-up
              + CHECKPOINT_S
    fixed_s = START_S + (initial validation, for a run that starts from trained baselines
              + test samples x prediction cost x (1 + corruptions)) / speed-up

Both parts come, in order, from:

1. **measured**: finished runs in the bench folder of the same *shape* -- method, task, dataset,
   split, the per-epoch engine settings (image size, batch size, samples per epoch, max batches),
   the sample spec (tuple length) and the options that change a sample's cost (``freeze_visual``,
   ``mc_samples``, ``modules``), whatever their epochs or other options: the median of their
   ``metrics.csv`` epoch times, and of their wall time (``bench.log``) less those epochs; scaled
   from the measured runs' threads to this run's;
2. **cold** (nothing of that shape ran yet): per-sample costs of the networks the method runs
   (:data:`ENCODERS`), summed over the branches and the frames of a sample (a fusion method runs
   its visual AND its inertial encoder on every frame of its tuple), counted over the training
   samples, the validation pass of every epoch (each validation batch is predicted and its loss
   computed on one shared forward pass, :class:`vibench.engine.step.shared_forward`; BNN's
   prediction adds its Monte-Carlo dropout passes) and the
   prediction of the test split (again per corruption), and divided by the speed-up of the run's
   threads (:func:`thread_speedup`; ``--jobs N`` gives each run ``cores // N`` threads).

The cold figures are measured on 2-core x86_64 CPUs at one thread per run (see the constants'
comments and ``benchmarks/bench_estimate.py``); on another machine only the measured kind is
right, which is why finished runs of the folder replace it.
"""

from __future__ import annotations

import re
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench.bench import state
from vibench.bench.plan import Run


@dataclass(frozen=True)
class EncoderCost:
    """Seconds per sample of one network at 64x64 input on one thread."""

    train: float  # a training sample: forward, loss, backward and its share of the Adam step
    forward: float  # one forward pass in evaluation mode (a prediction)


#: Per-sample seconds of the encoders at 64x64 on one thread, from the 3-seed reproduction
#: (``vibench bench experiments/synthetic.yaml --jobs 2``, 1 thread per run, 2026-12-15; medians
#: over seeds of each baseline's ``metrics.csv``): ``train`` = 1 / training samples/s (PoseNet 68.4,
#: FlowNet 49.2 pairs/s, IMUNet 92.9 windows/s), ``forward`` = the validation seconds of an epoch
#: (epoch seconds less samples / rate) over twice the validation samples (when the reproduction
#: ran, validation predicted and then computed the loss: two forward passes; it shares one now).
#: A quiet-machine probe of the fusion network's encoders at one thread (inference mode, batches
#: of 32 tuples) gave 5.2, 3.8 and 1.8-1.9 ms per frame, pair and window: the same to within the
#: reproduction's noise.
ENCODERS = {
    "googlenet": EncoderCost(train=1 / 68.4, forward=5.6e-3),  # PoseNet's trunk + FC, per image
    "flownet": EncoderCost(train=1 / 49.2, forward=4.0e-3),  # FlowNetS, per image pair
    "imu": EncoderCost(train=1 / 92.9, forward=2.7e-3),  # IMUNet's encoder, per IMU window
}
#: encoders that read images: their cost scales with (image size / 64)^2
_IMAGE_ENCODERS = ("googlenet", "flownet")
#: One Monte-Carlo dropout pass (BNN's ``mc_samples``: the layers after the encoders, the
#: encoders run once more for them; :meth:`VIFusionNet.dropout_samples`) as a share of a forward
#: pass of the encoders: 16 passes added 26 % (apr) and 31 % (rpr) to an encoder pass in the probe
#: above, 1.6-1.9 % each.
MC_PASS_SHARE = 0.018
#: The trivial references fit nothing (measured 15,000-35,000 samples/s): only START_S counts.
REFERENCES = frozenset(
    {"mean-pose", "zero-motion", "constant-velocity", "gyro-integration", "gyro-calibrated"}
)
#: Wall time of a reference run (measured 4.8 s in the reproduction: the child's interpreter and
#: imports, loading the data, predicting and scoring): the start-up every run pays.
START_S = 5.0
#: Per epoch of a learned run: ``last.pt`` (and ``best.pt`` when the epoch improved), written with
#: fsync (benchmarks/README.md ``bench_run_writes.py``: 0.70 s per PoseNet commit).
CHECKPOINT_S = 1.0
#: How much faster a run is at 2 threads than at 1 (benchmarks/README.md ``bench_jobs.py``, idle
#: 2-core machine: ``--jobs 2`` with 1 thread per run was 1.82x faster than ``--jobs 1`` with 2,
#: so a run at 2 threads took 1/1.82 of the time of two 1-thread runs side by side: 2 / 1.82).
TWO_THREAD_SPEEDUP = 2 / 1.82
#: Amdahl's parallel share that gives TWO_THREAD_SPEEDUP: 1 / ((1 - p) + p / 2) = 1.099.
PARALLEL_SHARE = 2.0 * (1.0 - 1.0 / TWO_THREAD_SPEEDUP)

_EPOCH_KEYS = ("image_size", "batch_size", "samples_per_epoch", "max_batches")
#: method options that change what one sample costs
_COST_OPTIONS = ("freeze_visual", "mc_samples", "modules")
#: the options by which a run starts from trained baselines (validated once before training)
_INIT_OPTIONS = ("init_visual", "init_imu")


def thread_speedup(threads: int) -> float:
    """How much faster a run is at ``threads`` threads than at one (Amdahl, PARALLEL_SHARE)."""
    t = max(1, int(threads))
    return 1.0 / ((1.0 - PARALLEL_SHARE) + PARALLEL_SHARE / t)


# ----------------------------------------------------------------------------- cold model


@dataclass(frozen=True)
class SampleCost:
    """Seconds of one sample on one thread: training, a prediction, a validation sample."""

    train: float
    predict: float
    validate: float


def branches(run: Run, inputs: tuple[str, ...]) -> list[tuple[str, int, bool]] | None:
    """(encoder, passes per sample, trained) of each branch the run's method runs on a sample,
    from its sample spec; None for a sample kind this model does not know."""
    kind = run.samples.get("kind")
    opts = run.samples.get("options") or {}
    visual = "googlenet" if run.task == "apr" else "flownet"
    frozen = bool(run.options.get("freeze_visual"))
    if kind == "apr":  # one image, or MapNet's tuple of `steps`
        return [("googlenet", max(1, int(opts.get("steps", 1) or 1)), True)]
    if kind == "rpr_v":  # an image pair (and, with_imu, the interval's window)
        out = [("flownet", 1, True)]
        return out + [("imu", 1, True)] if opts.get("with_imu") else out
    if kind == "rpr_i":
        return [("imu", 1, True)]
    if kind == "fusion":  # apr: every frame of the tuple; rpr: every interval
        steps = max(2, int(opts.get("steps", 2) or 2))
        n = steps if opts.get("imu_per_frame") else steps - 1
        out = []
        if "camera" in inputs:
            out.append((visual, n, not frozen))
        if "imu" in inputs:
            out.append(("imu", n, True))
        return out or None
    return None


def sample_cost(run: Run, inputs: tuple[str, ...]) -> SampleCost | None:
    """Per-sample seconds at one thread of a learned run (None: a sample kind not modelled)."""
    parts = branches(run, inputs)
    if parts is None:
        return None
    scale = (float(run.engine.get("image_size", 64) or 64) / 64.0) ** 2
    train = forward = 0.0
    for name, n, trained in parts:
        cost = ENCODERS[name]
        s = scale if name in _IMAGE_ENCODERS else 1.0
        forward += n * cost.forward * s
        # a frozen branch (quick apr's PoseNet) only runs forward: no gradient flows into it
        train += n * (cost.train if trained else cost.forward) * s
    passes = int(run.options.get("mc_samples", 0) or 0)
    # BNN's prediction: the encoders once more for its dropout passes, then the passes
    predict = forward * (1.0 + (1.0 + passes * MC_PASS_SHARE if passes else 0.0))
    # validation predicts and takes the loss on one forward pass (engine.step.shared_forward)
    return SampleCost(train=train, predict=predict, validate=predict)


@dataclass(frozen=True)
class Frames:
    """Samples of a run's split: training (before samples_per_epoch), validation, test."""

    train: int
    val: int
    test: int


def _count(loader: Any, names: tuple[str, ...] | list[str]) -> int:
    total = 0
    for name in names:
        if not loader.is_present(name):
            raise FileNotFoundError(name)
        seq = loader.sequence(name)
        total += len(seq.camera) if seq.camera is not None else len(seq.frame_index())
    return total


def split_frames(run: Run, cache: dict[tuple[str, str, str, float], Frames | None]) -> Frames | None:
    """Frames of the run's training, validation and test sequences (None: data not on disk)."""
    fraction = float(run.engine.get("val_fraction", 0.1))
    key = (run.dataset, run.split, run.task, fraction)
    if key not in cache:
        try:
            from vibench.data.loaders import config_of, open_dataset

            loader = open_dataset(run.dataset)
            split = config_of(loader).split(run.task, run.split)
            train = _count(loader, split.train)
            if split.val:
                val = _count(loader, split.val)
            else:
                val = int(train * fraction + 0.5)
                train -= val
            cache[key] = Frames(train, val, _count(loader, split.test))
        except Exception:  # absent or unreadable data: no estimate from frames
            cache[key] = None
    return cache[key]


def _inputs(method: str) -> tuple[str, ...]:
    from vibench import registry

    try:
        return tuple(registry.methods().get(method).extra.get("inputs") or ())
    except Exception:
        return ()


@dataclass(frozen=True)
class Parts:
    """A run's estimate: ``fixed + epochs x epoch`` seconds."""

    fixed: float
    epoch: float

    def total(self, epochs: int) -> float:
        return self.fixed + epochs * self.epoch


def cold_parts(run: Run, frames: Frames | None, threads: int) -> Parts | None:
    """The cold model's fixed and per-epoch seconds of ``run`` at ``threads`` threads."""
    if run.method in REFERENCES:
        return Parts(START_S, 0.0)
    if frames is None:
        return None
    cost = sample_cost(run, _inputs(run.method))
    if cost is None:
        return None
    speed = thread_speedup(threads)
    samples = int(run.engine.get("samples_per_epoch", 0) or 0)
    train = min(samples, frames.train) if samples else frames.train
    if int(run.engine.get("max_batches", 0) or 0):
        train = min(train, int(run.engine["max_batches"]) * int(run.engine["batch_size"]))
    val_s = frames.val * cost.validate
    epoch = (train * cost.train + val_s) / speed + CHECKPOINT_S
    initialised = any(run.options.get(k) for k in _INIT_OPTIONS)
    predict_s = frames.test * cost.predict * (1 + len(run.corruptions))
    fixed = START_S + ((val_s if initialised else 0.0) + predict_s) / speed
    return Parts(fixed, epoch)


# ----------------------------------------------------------------------------- measured runs


@dataclass
class MeasuredRun:
    """What a finished run of a bench folder took."""

    path: Path
    epoch_s: list[float]
    wall_s: float | None  # start to end of the attempt that trained it from scratch
    threads: int | None

    @property
    def fixed_s(self) -> float | None:
        return None if self.wall_s is None else max(0.0, self.wall_s - sum(self.epoch_s))


_ATTEMPT = re.compile(r"^--- (\d{4}-\d\d-\d\d \d\d:\d\d:\d\d) ", re.M)
_DONE = re.compile(r": done in ([0-9.]+) s$", re.M)


def wall_seconds(run_path: Path) -> float | None:
    """Wall time of a run from its ``bench.log``: the last attempt's start line (written by the
    parent before the child starts) to the log's last write, when that attempt trained from
    scratch and finished ("done in"); else None (a resumed or unfinished run). The child's own
    "done in" figure, which leaves out its interpreter start, is the fallback for a log whose
    modification time was not kept."""
    log = Path(run_path) / state.LOG
    try:
        text = log.read_text(encoding="utf-8", errors="replace")
        mtime = log.stat().st_mtime
    except OSError:
        return None
    starts = list(_ATTEMPT.finditer(text))
    if not starts:
        return None
    last = text[starts[-1].end() :]
    done = _DONE.search(last)
    if done is None or " training in " not in last:
        return None
    child = float(done.group(1))
    began = time.mktime(time.strptime(starts[-1].group(1), "%Y-%m-%d %H:%M:%S"))
    wall = mtime - began
    # the start stamp has whole seconds; a copied log loses its modification time
    return wall if child - 1.0 <= wall <= child + 60.0 else child


def _shape_of(
    method: str,
    task: str,
    dataset: str,
    split: str,
    engine: dict[str, Any],
    samples: dict[str, Any],
    options: dict[str, Any],
) -> tuple[Any, ...]:
    import json

    return (
        method,
        task,
        dataset,
        split,
        *(engine.get(k) for k in _EPOCH_KEYS),
        json.dumps(samples or {}, sort_keys=True, default=str),
        *(options.get(k) for k in _COST_OPTIONS),
    )


def shape(run: Run) -> tuple[Any, ...]:
    return _shape_of(run.method, run.task, run.dataset, run.split, run.engine, run.samples, run.options)


def measured_runs(out: Path) -> dict[tuple[Any, ...], list[MeasuredRun]]:
    """The finished (or partly trained) runs under a bench folder, by shape."""
    import json

    found: dict[tuple[Any, ...], list[MeasuredRun]] = {}
    for cfg_path in Path(out).glob("*/*/*/*/*/seed-*/config.json"):
        folder = cfg_path.parent
        try:
            cfg = json.loads(cfg_path.read_text())
            key = _shape_of(
                cfg["method"],
                cfg["task"],
                cfg["dataset"],
                cfg["split"],
                cfg["engine"],
                cfg.get("samples") or {},
                cfg.get("options") or {},
            )
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            continue
        epochs = state.epoch_seconds(folder)
        if not epochs:
            continue
        try:
            threads = int(json.loads((folder / state.JOB).read_text())["threads"])
        except (OSError, ValueError, KeyError, TypeError):
            threads = None
        wall = wall_seconds(folder) if (folder / "results.json").exists() else None
        found.setdefault(key, []).append(MeasuredRun(folder, epochs, wall, threads))
    return found


def measured_parts(seen: list[MeasuredRun], threads: int, cold: Parts | None) -> Parts:
    """``fixed + epochs x epoch`` from finished runs of the same shape, scaled from their threads
    to ``threads``; the fixed part from the cold model (else START_S) when no wall time is known."""

    def scaled(run: MeasuredRun) -> float:
        return 1.0 if run.threads is None else thread_speedup(run.threads) / thread_speedup(threads)

    epoch = statistics.median(s * scaled(r) for r in seen for s in r.epoch_s)
    fixed = [r.fixed_s * scaled(r) for r in seen if r.fixed_s is not None]
    if fixed:
        return Parts(statistics.median(fixed), epoch)
    return Parts(cold.fixed if cold is not None else START_S, epoch)


@dataclass
class Estimator:
    """Estimates of runs of one bench folder at ``threads`` threads per run."""

    threads: int = 1
    measured: dict[tuple[Any, ...], list[MeasuredRun]] = field(default_factory=dict)
    frames: dict[tuple[str, str, str, float], Frames | None] = field(default_factory=dict)

    def parts(self, run: Run) -> Parts | None:
        cold = cold_parts(run, split_frames(run, self.frames), self.threads)
        seen = self.measured.get(shape(run))
        return measured_parts(seen, self.threads, cold) if seen else cold

    def seconds(self, run: Run) -> float | None:
        parts = self.parts(run)
        return None if parts is None else parts.total(run.epochs)


def estimate(runs: list[Run], out: Path, *, threads: int = 1) -> None:
    """Set ``estimate_s`` of each run (None where neither source gives a figure), for runs of
    ``threads`` threads each."""
    est = Estimator(threads=threads, measured=measured_runs(out))
    for run in runs:
        run.estimate_s = est.seconds(run)
