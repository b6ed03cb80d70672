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
2. **cold** (nothing of that shape ran yet): per-sample costs of the networks the method runs,
   summed over the branches and the frames of a sample (a fusion method runs its visual AND its
   inertial encoder on every frame of its tuple), counted over the training samples (and an
   optimiser step per batch), the validation pass of every epoch (each validation batch is
   predicted and its loss computed on one shared forward pass,
   :class:`vibench.engine.step.shared_forward`; BNN's prediction adds its Monte-Carlo dropout
   passes) and the prediction of the test split (again per corruption). The per-sample seconds
   come from a :class:`vibench.bench.costs.Calibration` -- the encoders' training steps and
   forward passes timed on this machine at the run's input size and threads, as ``bench`` and
   ``bench --dry-run`` do -- or, without one, from :data:`ENCODERS`, constants measured on a
   2-core machine at one thread and 64 px, scaled by the pixels and by :func:`thread_speedup`
   (3-6x pessimistic elsewhere: the reason the calibration replaced them).

The frames of a split come from the data on disk, else from :data:`NOMINAL_FRAMES` (the paper's
datasets' published counts), so the paper's grid has an estimate before it is fetched.

The same samples at their encoders' FLOPs (:func:`run_flops`; :mod:`vibench.bench.costs`) give
the GPU estimate (:func:`gpu_parts`: FLOPs over a stated peak times a stated achieved share) and,
scheduled over N GPUs with the plan's dependencies (:func:`totals`), the makespan of a cluster.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench.bench import state
from vibench.bench.frames import NOMINAL_FRAMES as NOMINAL_FRAMES
from vibench.bench.frames import Frames, split_frames
from vibench.bench.plan import Run
from vibench.bench.state import wall_seconds as wall_seconds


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
    """One sample's cost (seconds on one thread, or FLOPs): training, a prediction, a validation
    sample; and seconds per optimiser step (per batch, whatever its size)."""

    train: float
    predict: float
    validate: float
    step: float = 0.0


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


def _reference_cost(name: str, size: int) -> tuple[float, float, float]:
    """(train, forward, optimiser step) seconds of :data:`ENCODERS` at ``size`` px, one thread."""
    cost = ENCODERS[name]
    s = (size / 64.0) ** 2 if name in _IMAGE_ENCODERS else 1.0
    return cost.train * s, cost.forward * s, 0.0


def sample_cost(run: Run, inputs: tuple[str, ...], encoder: Any = None) -> SampleCost | None:
    """Per-sample cost of a learned run (None: a sample kind not modelled), from ``encoder(name,
    size)`` = (train, forward, optimiser step) of one pass of each encoder: seconds at one thread
    of :data:`ENCODERS` by default; :func:`calibrated_cost` (seconds on this machine) or
    :func:`flops_cost` (FLOPs) give the others."""
    parts = branches(run, inputs)
    if parts is None:
        return None
    encoder = encoder or _reference_cost
    size = int(run.engine.get("image_size", 64) or 64)
    train = forward = step = 0.0
    for name, n, trained in parts:
        tr, fw, opt = encoder(name, size)
        forward += n * fw
        # a frozen branch (quick apr's PoseNet) only runs forward: no gradient flows into it
        train += n * (tr if trained else fw)
        step += opt if trained else 0.0
    passes = int(run.options.get("mc_samples", 0) or 0)
    # BNN's prediction: the encoders once more for its dropout passes, then the passes
    predict = forward * (1.0 + (1.0 + passes * MC_PASS_SHARE if passes else 0.0))
    # validation predicts and takes the loss on one shared forward pass (engine.step.shared_forward)
    return SampleCost(train=train, predict=predict, validate=predict, step=step)


def calibrated_cost(calibration: Any) -> Any:
    """``encoder(name, size)`` of :func:`sample_cost` from a :class:`vibench.bench.costs.Calibration`:
    seconds on this machine at the calibration's threads."""

    def encoder(name: str, size: int) -> tuple[float, float, float]:
        s = calibration.seconds(name, size)
        return s.train, s.forward, s.optimizer_step

    return encoder


def flops_cost(name: str, size: int) -> tuple[float, float, float]:
    """``encoder(name, size)`` of :func:`sample_cost` in FLOPs (:func:`vibench.bench.costs.encoder_flops`)."""
    from vibench.bench.costs import encoder_flops

    f = encoder_flops(name, size)
    return f.train, f.forward, 0.0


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


@dataclass(frozen=True)
class Work:
    """The samples a run goes through: per epoch ``train`` (in ``batches`` optimiser steps) and
    ``val``; once ``fixed_val`` (the validation of a start from trained baselines) and
    ``predict`` (the test split, clean and per corruption)."""

    train: int
    batches: int
    val: int
    fixed_val: int
    predict: int


def work(run: Run, frames: Frames) -> Work:
    samples = int(run.engine.get("samples_per_epoch", 0) or 0)
    train = min(samples, frames.train) if samples else frames.train
    batch = max(1, int(run.engine.get("batch_size", 1) or 1))
    if int(run.engine.get("max_batches", 0) or 0):
        train = min(train, int(run.engine["max_batches"]) * batch)
    initialised = any(run.options.get(k) for k in _INIT_OPTIONS)
    return Work(
        train=train,
        batches=-(-train // batch),
        val=frames.val,
        fixed_val=frames.val if initialised else 0,
        predict=frames.test * (1 + len(run.corruptions)),
    )


def cold_parts(run: Run, frames: Frames | None, threads: int, calibration: Any = None) -> Parts | None:
    """The cold model's fixed and per-epoch seconds of ``run`` at ``threads`` threads: from the
    per-sample seconds of :data:`ENCODERS` and the threads' speed-up, or, with ``calibration``
    (:class:`vibench.bench.costs.Calibration`, timed at ``threads``), from this machine's."""
    if run.method in REFERENCES:
        return Parts(START_S, 0.0)
    if frames is None:
        return None
    encoder = calibrated_cost(calibration) if calibration is not None else None
    cost = sample_cost(run, _inputs(run.method), encoder)
    if cost is None:
        return None
    speed = thread_speedup(threads) if calibration is None else 1.0
    w = work(run, frames)
    compute = w.train * cost.train + w.batches * cost.step + w.val * cost.validate
    epoch = compute / speed + CHECKPOINT_S
    fixed = START_S + (w.fixed_val * cost.validate + w.predict * cost.predict) / speed
    return Parts(fixed, epoch)


def run_flops(run: Run, frames: Frames | None) -> tuple[float, float] | None:
    """(fixed, per epoch) FLOPs of ``run``: the same samples as :func:`cold_parts`, each at its
    encoders' FLOPs (:func:`flops_cost`); (0, 0) for a reference; None where unknown."""
    if run.method in REFERENCES:
        return 0.0, 0.0
    if frames is None:
        return None
    cost = sample_cost(run, _inputs(run.method), flops_cost)
    if cost is None:
        return None
    w = work(run, frames)
    return (
        w.fixed_val * cost.validate + w.predict * cost.predict,
        w.train * cost.train + w.val * cost.validate,
    )


def gpu_parts(run: Run, frames: Frames | None, gpu: Any) -> Parts | None:
    """Seconds of ``run`` on one GPU of ``gpu`` (:class:`vibench.bench.costs.GpuSpec`): its FLOPs
    over the GPU's achieved rate, with the run's start and checkpoint writes as on a CPU."""
    flops = run_flops(run, frames)
    if flops is None:
        return None
    if run.method in REFERENCES:
        return Parts(START_S, 0.0)
    rate = gpu.achieved_flops
    return Parts(START_S + flops[0] / rate, flops[1] / rate + CHECKPOINT_S)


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
    """Estimates of runs of one bench folder at ``threads`` threads per run; ``calibration``
    (:class:`vibench.bench.costs.Calibration`): the cold model from this machine's timed steps
    instead of :data:`ENCODERS`."""

    threads: int = 1
    measured: dict[tuple[Any, ...], list[MeasuredRun]] = field(default_factory=dict)
    frames: dict[tuple[str, str, str, float], Frames | None] = field(default_factory=dict)
    calibration: Any = None

    def parts(self, run: Run) -> Parts | None:
        frames = split_frames(run, self.frames)
        seen = self.measured.get(shape(run))
        if seen:
            return measured_parts(seen, self.threads, cold_parts(run, frames, self.threads))
        return cold_parts(run, frames, self.threads, self.calibration)

    def seconds(self, run: Run) -> float | None:
        parts = self.parts(run)
        return None if parts is None else parts.total(run.epochs)

    def flops(self, run: Run) -> float | None:
        f = run_flops(run, split_frames(run, self.frames))
        return None if f is None else f[0] + run.epochs * f[1]

    def gpu_seconds(self, run: Run, gpu: Any) -> float | None:
        parts = gpu_parts(run, split_frames(run, self.frames), gpu)
        return None if parts is None else parts.total(run.epochs)

    def nominal(self, run: Run) -> bool:
        frames = split_frames(run, self.frames)
        return frames is not None and frames.nominal


def estimate(runs: list[Run], out: Path, *, threads: int = 1, calibration: Any = None) -> Estimator:
    """Set ``estimate_s`` of each run (None where neither source gives a figure), for runs of
    ``threads`` threads each; the estimator used is returned."""
    est = Estimator(threads=threads, measured=measured_runs(out), calibration=calibration)
    for run in runs:
        run.estimate_s = est.seconds(run)
    return est


@dataclass
class Totals:
    """A grid's estimate: on this machine, on one GPU, and on ``gpus`` GPUs at once."""

    cpu_s: float  # the runs' seconds one after the other, this machine
    cpu_makespan_s: float  # with --jobs, dependencies respected
    unknown: int  # runs without a CPU estimate
    flops: float
    gpu_s: float  # GPU-seconds: the runs one after the other on one GPU
    gpu_makespan_s: float  # on `gpus` GPUs, dependencies respected
    gpu_unknown: int
    nominal: list[str]  # datasets counted from NOMINAL_FRAMES


def totals(runs: list[Run], todo: set[str], est: Estimator, *, jobs: int, gpus: int, gpu: Any) -> Totals:
    """The estimates of the runs of ``todo`` (keys; the others are done: no time), in the plan's
    order; the makespans schedule the runs over ``jobs`` processes / ``gpus`` GPUs, each run
    after the runs it starts from (:func:`vibench.bench.costs.makespan`)."""
    from vibench.bench.costs import makespan

    cpu: list[tuple[str, float, tuple[str, ...]]] = []
    gpu_jobs: list[tuple[str, float, tuple[str, ...]]] = []
    cpu_s = gpu_s = flops = 0.0
    unknown = gpu_unknown = 0
    nominal: set[str] = set()
    for run in runs:
        if run.key not in todo:
            continue
        c = run.estimate_s
        g = est.gpu_seconds(run, gpu)
        f = est.flops(run)
        unknown += c is None
        gpu_unknown += g is None
        cpu_s += c or 0.0
        gpu_s += g or 0.0
        flops += f or 0.0
        if est.nominal(run):
            nominal.add(run.dataset)
        cpu.append((run.key, c or 0.0, run.deps))
        gpu_jobs.append((run.key, g or 0.0, run.deps))
    return Totals(
        cpu_s=cpu_s,
        cpu_makespan_s=makespan(cpu, jobs),
        unknown=unknown,
        flops=flops,
        gpu_s=gpu_s,
        gpu_makespan_s=makespan(gpu_jobs, gpus),
        gpu_unknown=gpu_unknown,
        nominal=sorted(nominal),
    )
