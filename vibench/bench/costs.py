"""What one sample costs: the encoders' FLOPs and this machine's seconds, for the cold estimate.

The networks a method runs (:data:`ENCODERS`: GoogLeNet's trunk, FlowNetS, IMUNet's encoder) are
built as :mod:`vibench.nn.backbones` builds them, at the run's input size:

- **FLOPs per sample** (:func:`encoder_flops`): one training step (forward, a loss on a 7-d head,
  backward) and one forward pass under ``torch.utils.flop_counter.FlopCounterMode`` on a batch of
  2, divided by 2; the LSTMs, which FlopCounterMode does not count on CPU, added analytically
  (:func:`lstm_flops`; backward = twice the forward). Counted once per (encoder, size) and kept in
  ``flops-<vibench version>.json`` of the user's cache (``$VIBENCH_CACHE/..`` or
  ``~/.cache/vibench``).
- **seconds per sample on this machine** (:func:`calibrate`): a few timed training steps (forward,
  backward; batch :data:`CALIBRATION_BATCH`) and forward passes (``inference_mode``) at the run's
  size and threads, and one Adam step of the encoder's parameters, charged per batch of the run's
  batch size. Their FLOPs over those seconds are the achieved rate of the layer family, stated
  against the fp32 matmul rate measured in the same call (:func:`matmul_gflops`).

The same FLOPs over a GPU's achieved rate (:class:`GpuSpec`: a stated peak times a stated share)
give the one-GPU and N-GPU estimates (:mod:`vibench.bench.estimate`).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: the encoders the cold model knows, by name (:func:`vibench.bench.estimate.branches`)
ENCODERS = ("googlenet", "flownet", "imu")
#: encoders that read images (their cost depends on the input size)
IMAGE_ENCODERS = ("googlenet", "flownet")
#: IMU samples in a window (vibench.samples.clock.IMU_WINDOW)
IMU_WINDOW = 200
#: images per timed calibration step (IMU windows: 2x as many; 224 px and up: half as many):
#: a 224 px GoogLeNet step in about half a second on 2 idle cores
CALIBRATION_BATCH = 8
#: timed steps per encoder after one untimed warm-up; the fastest is kept: on cores shared with
#: other jobs a step's time is the machine's speed plus whatever else ran meanwhile, and the
#: fastest step is the nearest to the speed (a calibration at load 5 on 2 cores, median of 2
#: steps, took GoogLeNet's steps for 25x slower than the runs that followed)
CALIBRATION_STEPS = 3

#: The GPU of the GPU estimates unless ``--gpu-peak``/``--gpu-util`` say otherwise: an NVIDIA
#: H100 SXM's dense bf16 tensor-core peak (989 TFLOP/s, NVIDIA's data sheet, without sparsity).
GPU_PEAK_TFLOPS = 989.0
#: The achieved share of that peak assumed for vibench's training (bf16 autocast, batch 50,
#: eager PyTorch): MLPerf Training's tuned ResNet-50 (DALI loaders, fused kernels) reaches about
#: 7,000 images/s per H100, 3 x 4.1 GFLOP each: 86 TFLOP/s, 9 % of the peak; GoogLeNet, FlowNetS
#: and IMUNet's LSTMs at batch 50 in eager PyTorch are smaller and less tuned: half that. Measure
#: your GPU's share (``benchmarks/gpu_check.py``) and pass it with ``--gpu-util``.
GPU_UTIL = 0.05


@dataclass(frozen=True)
class Flops:
    """FLOPs of one sample: a training step (forward + backward) and a forward pass."""

    train: float
    forward: float


@dataclass(frozen=True)
class SampleSeconds:
    """Seconds of one sample on this machine at some threads: forward + backward of a training
    sample, a forward pass, and an optimiser step (per batch, whatever its size)."""

    train: float
    forward: float
    optimizer_step: float = 0.0


@dataclass(frozen=True)
class GpuSpec:
    """A GPU of ``peak_tflops`` (its dense peak in the training's precision) of which a training
    achieves ``util``."""

    peak_tflops: float = GPU_PEAK_TFLOPS
    util: float = GPU_UTIL

    @property
    def achieved_flops(self) -> float:
        return self.peak_tflops * 1e12 * self.util

    def describe(self) -> str:
        return (
            f"{self.peak_tflops:g} TFLOP/s peak x {self.util:.0%} achieved = "
            f"{self.peak_tflops * self.util:.4g} TFLOP/s"
        )


def _build(name: str, size: int, batch: int) -> tuple[Any, tuple[Any, ...]]:
    import torch

    from vibench.nn.backbones import FlowNetSEncoder, GoogLeNetTrunk, IMUEncoder

    torch.manual_seed(0)
    if name == "googlenet":
        return GoogLeNetTrunk(3), (torch.randn(batch, 3, size, size),)
    if name == "flownet":
        return FlowNetSEncoder(6), (torch.randn(batch, 6, size, size),)
    if name == "imu":
        return IMUEncoder(), (torch.randn(batch, IMU_WINDOW, 3), torch.randn(batch, IMU_WINDOW, 3))
    raise ValueError(f"unknown encoder {name!r}")


class _Net:
    """An encoder with a 7-d head (a pose) and a loss, as a training step runs it."""

    def __init__(self, name: str, size: int, batch: int) -> None:
        import torch

        self.encoder, self.inputs = _build(name, size, batch)
        self.head = torch.nn.Linear(int(self.encoder.out_channels), 7)
        self.params = [*self.encoder.parameters(), *self.head.parameters()]

    def loss(self) -> Any:
        return self.head(self.encoder(*self.inputs)).square().mean()

    def forward(self) -> Any:
        return self.head(self.encoder(*self.inputs))


def lstm_flops(module: Any, inputs: tuple[Any, ...]) -> float:
    """Forward FLOPs of an ``nn.LSTM`` call: per step, layer and direction, the four gates'
    input and recurrent products (2 x 4 x (in + hidden) x hidden)."""
    x = inputs[0]
    steps = x.shape[1] if module.batch_first else x.shape[0]
    batch = x.shape[0] if module.batch_first else x.shape[1]
    dirs = 2 if module.bidirectional else 1
    total, width = 0.0, module.input_size
    for _ in range(module.num_layers):
        total += 2.0 * 4 * (width + module.hidden_size) * module.hidden_size * steps * batch * dirs
        width = module.hidden_size * dirs
    return total


def count_flops(name: str, size: int) -> Flops:
    """FLOPs per sample of ``name`` at ``size`` px (FlopCounterMode; LSTMs analytically)."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    batch = 2
    net = _Net(name, size, batch)
    lstm = [0.0]
    hooks = [
        m.register_forward_hook(lambda mod, inp, _out: lstm.__setitem__(0, lstm[0] + lstm_flops(mod, inp)))
        for m in net.encoder.modules()
        if isinstance(m, torch.nn.LSTM)
    ]
    try:
        with FlopCounterMode(display=False) as counter:
            net.loss().backward()
        train = counter.get_total_flops() + 3.0 * lstm[0]  # backward = 2 x forward
        lstm[0] = 0.0
        with FlopCounterMode(display=False) as counter, torch.inference_mode():
            net.forward()
        forward = counter.get_total_flops() + lstm[0]
    finally:
        for h in hooks:
            h.remove()
    return Flops(train / batch, forward / batch)


def cache_file() -> Path:
    """``flops-<version>.json`` beside vibench's image cache (``$VIBENCH_CACHE``'s parent)."""
    from vibench import __version__

    env = os.environ.get("VIBENCH_CACHE")
    base = Path(env).expanduser().parent if env else Path("~/.cache/vibench").expanduser()
    return base / f"flops-{__version__}.json"


_FLOPS: dict[tuple[str, int], Flops] = {}


def _size(name: str, size: int) -> int:
    return int(size) if name in IMAGE_ENCODERS else 0


def encoder_flops(name: str, size: int) -> Flops:
    """FLOPs per sample of encoder ``name`` at ``size`` px: counted once per vibench version and
    kept in :func:`cache_file` (an unwritable cache only costs the count again)."""
    key = (name, _size(name, size))
    if key in _FLOPS:
        return _FLOPS[key]
    path = cache_file()
    try:
        stored = json.loads(path.read_text())
    except (OSError, ValueError):
        stored = {}
    text = f"{key[0]}@{key[1]}"
    if isinstance(stored.get(text), list) and len(stored[text]) == 2:
        found = Flops(float(stored[text][0]), float(stored[text][1]))
    else:
        found = count_flops(key[0], max(key[1], 32))
        stored[text] = [found.train, found.forward]
        try:
            from vibench.files.atomic import write_text_atomic

            path.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(path, json.dumps(stored, indent=1, sort_keys=True))
        except Exception:  # a read-only cache: counted again next time
            pass
    _FLOPS[key] = found
    return found


def matmul_gflops(seconds: float = 0.5, size: int = 1024) -> float:
    """fp32 matmul GFLOP/s on torch's current threads (``size`` x ``size`` products, the best of
    short bursts over ``seconds``: a rate, not an average over the probe's own warm-up)."""
    import torch

    a, b = torch.randn(size, size), torch.randn(size, size)
    a @ b
    best, t_end = 0.0, time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        t0 = time.perf_counter()
        for _ in range(3):
            a @ b
        best = max(best, 3 * 2 * size**3 / (time.perf_counter() - t0))
    return best / 1e9


def time_encoder(
    name: str, size: int, batch: int = CALIBRATION_BATCH, steps: int = CALIBRATION_STEPS
) -> SampleSeconds:
    """Seconds per sample of ``name`` at ``size`` px on torch's current threads: the median of
    ``steps`` timed training steps (after one untimed) and forward passes and Adam steps: the
    fastest of each (:data:`CALIBRATION_STEPS`)."""
    import torch

    n = max(1, batch * 2 if name == "imu" else batch // 2 if _size(name, size) >= 160 else batch)
    net = _Net(name, _size(name, size) or 32, n)
    opt = torch.optim.Adam(net.params, lr=1e-4)
    train, fwd, adam = [], [], []
    for k in range(steps + 1):
        opt.zero_grad(set_to_none=True)
        t0 = time.perf_counter()
        net.loss().backward()
        t1 = time.perf_counter()
        opt.step()
        t2 = time.perf_counter()
        with torch.inference_mode():
            net.forward()
        t3 = time.perf_counter()
        if k:
            train.append((t1 - t0) / n)
            adam.append(t2 - t1)
            fwd.append((t3 - t2) / n)
    return SampleSeconds(min(train), min(fwd), min(adam))


@dataclass
class Calibration:
    """Seconds per sample of each (encoder, size) on this machine at ``threads`` threads, timed
    when first asked for (:func:`time_encoder`); ``fixed`` replaces the timing (tests, or a
    calibration recorded elsewhere)."""

    threads: int = 1
    fixed: dict[tuple[str, int], SampleSeconds] = field(default_factory=dict)
    matmul: float | None = None  # fp32 matmul GFLOP/s at these threads, measured with the steps
    timed_s: float = 0.0  # seconds spent timing

    def seconds(self, name: str, size: int) -> SampleSeconds:
        key = (name, _size(name, size))
        if key not in self.fixed:
            self.fixed[key] = self._timed(lambda: time_encoder(name, key[1]))
        return self.fixed[key]

    def _timed(self, fn: Any) -> Any:
        import torch

        before = torch.get_num_threads()
        t0 = time.perf_counter()
        torch.set_num_threads(max(1, self.threads))
        try:
            if self.matmul is None:
                self.matmul = matmul_gflops()
            return fn()
        finally:
            torch.set_num_threads(before)
            self.timed_s += time.perf_counter() - t0

    def rates(self) -> list[tuple[str, int, float, float]]:
        """(encoder, size, achieved training GFLOP/s, its share of the fp32 matmul rate) of
        every (encoder, size) timed so far."""
        out = []
        for (name, size), s in sorted(self.fixed.items()):
            gflops = encoder_flops(name, size).train / max(s.train, 1e-12) / 1e9
            out.append((name, size, gflops, gflops / self.matmul if self.matmul else float("nan")))
        return out


def makespan(jobs: list[tuple[str, float, tuple[str, ...]]], devices: int) -> float:
    """Wall seconds of ``jobs`` -- (key, seconds, keys it waits for), in the order a scheduler
    takes them when ready -- on ``devices`` devices at once: each free device takes the first
    ready job of the list (its dependencies finished), as the bench's executors do (Ray starts a
    fusion run when its baselines, its task's arguments, are done). A dependency outside the list
    is taken as done."""
    import heapq

    keys = {k for k, _, _ in jobs}
    finish: dict[str, float] = {}
    pending = list(jobs)
    running: list[tuple[float, str]] = []
    now, free = 0.0, max(1, int(devices))
    while pending or running:
        started = True
        while started and free:
            started = False
            for i, (key, secs, deps) in enumerate(pending):
                if all(d not in keys or d in finish for d in deps):
                    heapq.heappush(running, (now + max(0.0, secs), key))
                    del pending[i]
                    free -= 1
                    started = True
                    break
        if not running:  # a dependency circle (the plan refuses those): nothing can start
            break
        now, key = heapq.heappop(running)
        finish[key] = now
        free += 1
    return now
