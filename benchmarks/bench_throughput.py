"""Training throughput of the baselines as a share of the machine's limit, side by side in one run.

    python benchmarks/bench_throughput.py [--methods posenet,flownet,imunet,mmtm:apr]
        [--variants default,nchw_pool,loop_adam,channels_last,batch_x2,amp]
        [--steps 6] [--warmup 2] [--threads N] [--val-samples 256]

For each method, built as the ``quick`` preset builds it (synthetic dataset, the engine's input
size, batch size, optimiser and loss; ``vibench.engine.train.build_training_data`` gives the
samples), this measures:

- model FLOPs per training sample: one engine training step (forward, loss, backward, optimiser)
  under ``torch.utils.flop_counter.FlopCounterMode``, divided by the batch size; and the forward
  alone (``method.predict``);
- training samples/s of the engine's loop: batches from the engine's loader
  (``vibench.engine.train.epoch_loader``), each through ``vibench.engine.step.train_step`` -- the call
  ``vibench train`` makes -- timed from asking the loader for the batch to the end of the step;
  warm-up steps excluded; variants measured round-robin (one step of each in turn), so that a
  change in the machine's load hits all of them alike; the rate is the median step's;
- achieved GFLOP/s = FLOPs per sample x samples/s, and its share of the fp32 matrix-multiply
  rate torch reaches on the same threads (2048 x 2048 @ 2048 x 2048, median of 10);
- where a step's time goes: the loader, the method's ``loss`` (forward), the optimiser's
  ``step``, and the rest (backward, ``zero_grad``, clipping);
- validation and prediction: ``method.predict`` batches (``eval_batch_size``) under
  ``torch.no_grad`` and under ``torch.inference_mode`` (what the engine uses), and the engine's
  ``validate`` (prediction and loss of every batch) on the first ``--val-samples`` validation
  samples; with the quick preset's epoch (``samples_per_epoch`` training samples, the whole
  validation part), the share of an epoch spent validating.

Variants (``+`` combines them): ``default`` (the engine as it trains), ``channels_last`` /
``contiguous`` (layout of images and convolution weights), ``loop_adam`` / ``foreach_adam`` /
``fused_adam`` (the method's Adam groups with torch's per-parameter loop -- torch's CPU default,
the engine's before it used :func:`vibench.api.adam` -- / ``foreach=True`` / ``fused=True``, the
engine's default now), ``batch_x2`` (twice the preset's batch), ``amp`` (bf16 autocast, as
``--set amp=true``; CPUs with native bf16 only), ``nchw_pool`` (GoogLeNet's max pools on
torch's contiguous CPU kernel instead of :class:`vibench.nn.backbones.MaxPool2d`'s channels_last
one, the engine's before), ``compile`` (``torch.compile`` of the network; slow to start, not in
the default list). FlowNet is measured in its pose epochs (after the warp
pre-training). The CPU's bf16 support and the machine's load average are printed with the table.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from typing import Any

import torch
from torch.utils.data import Subset
from torch.utils.flop_counter import FlopCounterMode

from vibench.engine import step as engine_step
from vibench.engine.batches import image_channels
from vibench.engine.session import RunRequest, open_session
from vibench.engine.train import build_training_data, epoch_loader, validate
from vibench.nn.backbones import MaxPool2d

DEFAULT_METHODS = "posenet,flownet,imunet,mmtm:apr"
DEFAULT_VARIANTS = "default,nchw_pool,loop_adam,channels_last,batch_x2,amp"
KNOWN = (
    "default",
    "channels_last",
    "contiguous",
    "loop_adam",
    "foreach_adam",
    "fused_adam",
    "batch_x2",
    "amp",
    "nchw_pool",
    "compile",
)

#: What issue #12 quotes for this machine (PoseNet, quick preset, 2 threads).
REFERENCE = {
    "forward GFLOP/sample": 0.244,
    "train GFLOP/sample": 0.73,
    "samples/s": 128.0,
    "GFLOP/s": 94.0,
    "matmul GFLOP/s": 310.0,
    "share": 0.30,
}


def matmul_rate(n: int = 2048, dtype: torch.dtype = torch.float32, reps: int = 10) -> float:
    """GFLOP/s of an ``n x n`` matrix product on the current threads (median of ``reps``)."""
    a, b = torch.randn(n, n).to(dtype), torch.randn(n, n).to(dtype)
    for _ in range(2):
        a @ b
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t0)
    return 2 * n**3 / statistics.median(times) / 1e9


class Setup:
    """One method as the quick preset trains it: session, samples, and a model per variant."""

    def __init__(self, name: str) -> None:
        method, _, task = name.partition(":")
        req = RunRequest(
            method=method, dataset="synthetic", task=task or None, preset="quick", quiet=True, evaluate=False
        )
        self.name = name
        self.session = open_session(req)
        self.method = self.session.method
        self.train_set, self.val_set, self.stats = build_training_data(self.session)
        self.channels = image_channels(self.train_set)
        engine = self.session.engine
        self.batch_size = int(engine["batch_size"])
        self.eval_batch_size = int(engine["eval_batch_size"])
        self.lr = float(engine["lr"])
        self.grad_clip = float(engine["grad_clip"])
        self.samples_per_epoch = int(engine["samples_per_epoch"]) or len(self.train_set)
        pretrain = int(self.method.opts.get("pretrain_epochs", 0) or 0)
        self.epoch = pretrain  # FlowNet: its pose epochs, after the warp pre-training

    def model(self, memory_format: str) -> torch.nn.Module:
        torch.manual_seed(0)
        net = self.method.build(self.session.model_context(self.stats, self.channels))
        return engine_step.prepare_model(net, torch.device("cpu"), memory_format)

    def loader(self, batch_size: int, epoch: int) -> Any:
        return epoch_loader(
            self.train_set,
            batch_size,
            shuffle=True,
            seed=0,
            epoch=epoch,
            workers=0,
            pin=False,
            samples=self.samples_per_epoch,
        )


def adam_as(optimizer: torch.optim.Optimizer, implementation: str) -> torch.optim.Optimizer:
    """The same Adam groups (rates, betas, eps) with ``implementation`` ("loop": one parameter at
    a time; "foreach": multi-tensor, the same numbers bit for bit on CPU; "fused": one kernel,
    float32 rounding apart)."""
    if type(optimizer) is not torch.optim.Adam:
        raise ValueError(f"{implementation}_adam: the method's optimiser is {type(optimizer).__name__}")
    groups = [{k: v for k, v in g.items() if k not in ("foreach", "fused")} for g in optimizer.param_groups]
    if implementation == "loop":
        return torch.optim.Adam(groups, foreach=False, fused=False)
    return torch.optim.Adam(groups, **{implementation: True})


class Variant:
    """A model, optimiser and loader trained with one set of settings, step by step."""

    def __init__(self, setup: Setup, spec: str) -> None:
        parts = spec.split("+")
        unknown = [p for p in parts if p not in KNOWN]
        if unknown:
            raise SystemExit(f"unknown variant '{unknown[0]}' (known: {', '.join(KNOWN)})")
        self.spec, self.setup = spec, setup
        self.memory_format = engine_step.MEMORY_FORMAT
        for layout in ("channels_last", "contiguous"):
            if layout in parts:
                self.memory_format = layout
        self.amp = engine_step.check_amp("amp" in parts, torch.device("cpu"))
        self.batch_size = setup.batch_size * (2 if "batch_x2" in parts else 1)
        self.net = setup.model(self.memory_format)
        self.optimizer = setup.method.configure_optimizer(self.net, setup.lr)
        for implementation in ("loop", "foreach", "fused"):
            if f"{implementation}_adam" in parts:
                self.optimizer = adam_as(self.optimizer, implementation)
        self.pool_layout = "contiguous" if "nchw_pool" in parts else MaxPool2d.layout
        self.model: Any = self.net
        if "compile" in parts:
            self.model = torch.compile(self.net)
        self.net.train()
        self.epoch = 0
        self.batches = iter(setup.loader(self.batch_size, self.epoch))
        self.data_s: list[float] = []
        self.step_s: list[float] = []

    def next_batch(self) -> dict[str, Any]:
        try:
            return next(self.batches)
        except StopIteration:
            self.epoch += 1
            self.batches = iter(self.setup.loader(self.batch_size, self.epoch))
            return next(self.batches)

    def step(self, record: bool = True) -> None:
        method = self.setup.method
        method.epoch, method.grad_clip = self.setup.epoch, self.setup.grad_clip
        t0 = time.perf_counter()
        batch = self.next_batch()
        t1 = time.perf_counter()
        engine_pool, MaxPool2d.layout = MaxPool2d.layout, self.pool_layout  # a class attribute
        try:
            engine_step.train_step(
                method,
                self.model,
                batch,
                self.optimizer,
                torch.device("cpu"),
                amp=self.amp,
                memory_format=self.memory_format,
            )
        finally:
            MaxPool2d.layout = engine_pool
        t2 = time.perf_counter()
        if record:
            self.data_s.append(t1 - t0)
            self.step_s.append(t2 - t1)

    def rate(self) -> float:
        """Samples/s of the median step (loader and step)."""
        totals = [d + s for d, s in zip(self.data_s, self.step_s, strict=False)]
        return self.batch_size / statistics.median(totals)


def count_flops(setup: Setup) -> tuple[float, float]:
    """(training, forward) FLOPs per sample of one engine step / one ``predict``."""
    variant = Variant(setup, "default")
    batch = variant.next_batch()
    setup.method.epoch = setup.epoch
    with FlopCounterMode(display=False) as counter:
        engine_step.train_step(
            setup.method,
            variant.model,
            batch,
            variant.optimizer,
            torch.device("cpu"),
            memory_format=variant.memory_format,
        )
    train = counter.get_total_flops() / variant.batch_size
    variant.net.eval()
    batch = engine_step.prepare_batch(batch, torch.device("cpu"), variant.memory_format)
    with FlopCounterMode(display=False) as counter, torch.inference_mode():
        setup.method.predict(variant.model, batch)
    return train, counter.get_total_flops() / variant.batch_size


def breakdown(setup: Setup, steps: int) -> dict[str, float]:
    """Median seconds per batch of the loader, the method's ``loss`` (forward), the optimiser's
    ``step`` and the rest of the engine step (backward, zero_grad, clipping)."""
    variant = Variant(setup, "default")
    method = setup.method
    marks: dict[str, float] = {}
    loss_fn = method.loss

    def timed_loss(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        out = loss_fn(*args, **kwargs)
        marks["loss"] = marks.get("loss", 0.0) + time.perf_counter() - t0
        return out

    def pre(*_: Any) -> None:
        marks["opt0"] = time.perf_counter()

    def post(*_: Any) -> None:
        marks["opt"] = marks.get("opt", 0.0) + time.perf_counter() - marks["opt0"]

    handles = [variant.optimizer.register_step_pre_hook(pre), variant.optimizer.register_step_post_hook(post)]
    method.loss = timed_loss  # type: ignore[method-assign]
    rows: dict[str, list[float]] = {"data": [], "forward": [], "optimizer": [], "rest": []}
    try:
        for k in range(steps + 2):
            marks.clear()
            variant.data_s, variant.step_s = [], []
            variant.step()
            if k < 2:
                continue
            fwd, opt = marks.get("loss", 0.0), marks.get("opt", 0.0)
            rows["data"].append(variant.data_s[0])
            rows["forward"].append(fwd)
            rows["optimizer"].append(opt)
            rows["rest"].append(variant.step_s[0] - fwd - opt)
    finally:
        del method.loss
        for h in handles:
            h.remove()
    return {k: statistics.median(v) for k, v in rows.items()}


def prediction(setup: Setup, val_samples: int, reps: int = 3) -> dict[str, float]:
    """Samples/s of ``predict`` under no_grad and inference_mode, and of the engine's
    ``validate`` (prediction and loss), on the first ``val_samples`` validation samples."""
    subset = Subset(setup.val_set, range(min(val_samples, len(setup.val_set))))
    net = setup.model(engine_step.MEMORY_FORMAT).eval()
    device = torch.device("cpu")
    batches = [
        engine_step.prepare_batch(b, device, engine_step.MEMORY_FORMAT)
        for b in epoch_loader(
            subset, setup.eval_batch_size, shuffle=False, seed=0, epoch=0, workers=0, pin=False
        )
    ]
    n = len(subset)
    out: dict[str, list[float]] = {"no_grad": [], "inference_mode": [], "validate": []}
    for rep in range(reps + 1):
        for mode, ctx in (("no_grad", torch.no_grad), ("inference_mode", torch.inference_mode)):
            t0 = time.perf_counter()
            with ctx():
                for b in batches:
                    setup.method.predict(net, b)
            if rep:
                out[mode].append(n / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        validate(setup.session, net, subset, device)
        if rep:
            out["validate"].append(n / (time.perf_counter() - t0))
    return {k: statistics.median(v) for k, v in out.items()}


def measure(setup: Setup, specs: list[str], steps: int, warmup: int) -> list[Variant]:
    variants = []
    for spec in specs:
        try:
            variants.append(Variant(setup, spec))
        except Exception as exc:  # a variant this CPU or method cannot run is reported, not fatal
            print(f"  {setup.name} {spec}: skipped ({str(exc).splitlines()[0][:120]})", file=sys.stderr)
    for _ in range(warmup):
        for v in variants:
            v.step(record=False)
    for _ in range(steps):
        for v in variants:
            v.step()
    return variants


def pool_kernels(batch: int = 32, size: int = 64, reps: int = 10) -> list[tuple]:
    """GoogLeNet's max pools at ``size``x``size`` input (their input shapes, found by running
    the trunk): ms per forward with indices (what training runs) on torch's contiguous CPU kernel
    and through :class:`~vibench.nn.backbones.MaxPool2d` (channels_last and back), and whether
    both give the same maxima."""
    from vibench.nn.backbones import GoogLeNetTrunk

    trunk = GoogLeNetTrunk(3).eval()
    shapes: list[tuple] = []
    hooks = [
        m.register_forward_hook(lambda mod, i, _o: shapes.append((mod, tuple(i[0].shape))))
        for m in trunk.modules()
        if isinstance(m, MaxPool2d)
    ]
    with torch.no_grad():
        trunk(torch.randn(1, 3, size, size))
    for h in hooks:
        h.remove()
    rows = []
    for mod, shape in shapes:
        x = torch.randn(batch, *shape[1:]).relu().requires_grad_()
        times = {}
        for layout in ("contiguous", "channels_last"):
            engine_pool, MaxPool2d.layout = MaxPool2d.layout, layout
            try:
                mod(x)
                t0 = time.perf_counter()
                for _ in range(reps):
                    out = mod(x)
                times[layout] = (time.perf_counter() - t0) / reps
                times[layout + "_out"] = out.detach()
            finally:
                MaxPool2d.layout = engine_pool
        same = torch.equal(times["contiguous_out"], times["channels_last_out"])
        rows.append(
            (
                f"{mod.kernel_size}/{mod.stride}",
                (batch, *shape[1:]),
                1e3 * times["contiguous"],
                1e3 * times["channels_last"],
                same,
            )
        )
    return rows


def has_conv2d(setup: Setup) -> bool:
    return any(isinstance(m, torch.nn.Conv2d) for m in setup.model("contiguous").modules())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default=DEFAULT_METHODS, help="method[:task],... (quick preset)")
    ap.add_argument("--variants", default=DEFAULT_VARIANTS, help="comma-separated, + combines")
    ap.add_argument("--steps", type=int, default=6, help="timed steps per variant")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps per variant first")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (default: all cores)")
    ap.add_argument("--val-samples", type=int, default=256)
    args = ap.parse_args()
    torch.set_num_threads(args.threads or os.cpu_count() or 1)
    threads = torch.get_num_threads()
    load0 = os.getloadavg()
    t_start = time.perf_counter()
    mm32 = matmul_rate()
    mm16 = matmul_rate(dtype=torch.bfloat16) if engine_step.cpu_has_bf16() else float("nan")
    specs = [s.strip() for s in args.variants.split(",") if s.strip()]
    results, parts, preds = [], [], []
    googlenet = False  # whether a measured model pools with GoogLeNet's MaxPool2d
    for name in [m.strip() for m in args.methods.split(",") if m.strip()]:
        print(f"{name}: building", file=sys.stderr)
        setup = Setup(name)
        train_flops, fwd_flops = count_flops(setup)
        mine = [
            s
            for s in specs
            if has_conv2d(setup) or not any(p in ("channels_last", "contiguous") for p in s.split("+"))
        ]
        print(f"{name}: {len(mine)} variants x {args.steps} steps", file=sys.stderr)
        variants = measure(setup, mine, args.steps, args.warmup)
        googlenet |= any(isinstance(m, MaxPool2d) for m in variants[0].net.modules())
        base = next((v.rate() for v in variants if v.spec == "default"), float("nan"))
        for v in variants:
            results.append((name, v, train_flops, fwd_flops, v.rate(), base))
            print(
                f"  {name} {v.spec}: {v.rate():.1f} samples/s, {train_flops * v.rate() / 1e9:.1f} GFLOP/s",
                file=sys.stderr,
                flush=True,
            )
        print(f"{name}: where the time goes, prediction", file=sys.stderr)
        parts.append((name, setup.batch_size, breakdown(setup, args.steps)))
        pred = prediction(setup, args.val_samples)
        train_rate = base
        epoch_train = setup.samples_per_epoch / train_rate
        epoch_val = len(setup.val_set) / pred["validate"]
        preds.append(
            (
                name,
                setup.eval_batch_size,
                pred,
                setup.samples_per_epoch,
                len(setup.val_set),
                epoch_val / (epoch_train + epoch_val),
            )
        )
    pools = pool_kernels() if googlenet else []
    load1 = os.getloadavg()

    print(
        f"## Training throughput on this CPU ({threads} threads; fp32 matmul 2048² "
        f"{mm32:.0f} GFLOP/s, bf16 {mm16:.0f} GFLOP/s)\n"
    )
    print(
        "| method | variant | batch | train GFLOP/sample | fwd GFLOP/sample | samples/s | "
        "vs default | GFLOP/s | share of fp32 matmul |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    ref = REFERENCE
    print(
        f"| posenet (issue #12) | reference | 32 | {ref['train GFLOP/sample']:.3f} | "
        f"{ref['forward GFLOP/sample']:.3f} | {ref['samples/s']:.0f} | - | "
        f"{ref['GFLOP/s']:.0f} | {100 * ref['share']:.0f} % (of {ref['matmul GFLOP/s']:.0f}) |"
    )
    for name, v, tf, ff, rate, base in results:
        gflops = tf * rate / 1e9
        print(
            f"| {name} | {v.spec} | {v.batch_size} | {tf / 1e9:.3f} | {ff / 1e9:.3f} | "
            f"{rate:.1f} | {rate / base:.2f}x | {gflops:.1f} | {100 * gflops / mm32:.1f} % |"
        )
    print("\n## Where a training step's time goes (default variant, median ms per batch)\n")
    print(
        "| method | batch | loader | forward + loss | backward (+ zero_grad, clip) | optimiser step "
        "| total | loader share |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, bs, p in parts:
        total = sum(p.values())
        print(
            f"| {name} | {bs} | {1e3 * p['data']:.1f} | {1e3 * p['forward']:.1f} | "
            f"{1e3 * p['rest']:.1f} | {1e3 * p['optimizer']:.1f} | {1e3 * total:.1f} | "
            f"{100 * p['data'] / total:.1f} % |"
        )
    print(f"\n## Validation and prediction (first {args.val_samples} validation samples, samples/s)\n")
    print(
        "| method | eval batch | predict, no_grad | predict, inference_mode | validate() "
        "(predict + loss) | quick epoch: train / val samples | epoch share validating |"
    )
    print("|---|---:|---:|---:|---:|---|---:|")
    for name, ebs, p, n_train, n_val, share in preds:
        print(
            f"| {name} | {ebs} | {p['no_grad']:.1f} | {p['inference_mode']:.1f} | "
            f"{p['validate']:.1f} | {n_train} / {n_val} | {100 * share:.1f} % |"
        )
    if pools:
        print("\n## GoogLeNet's max pools, 64x64 input, batch 32 (ms per forward with indices)\n")
        print(
            "| pool (kernel/stride) | input | torch contiguous | vibench MaxPool2d (channels_last) "
            "| speed-up | same maxima |"
        )
        print("|---|---|---:|---:|---:|---|")
        for kind, shape, t_nchw, t_cl, same in pools:
            print(
                f"| {kind} | {'x'.join(map(str, shape))} | {t_nchw:.2f} | {t_cl:.2f} | "
                f"{t_nchw / t_cl:.1f}x | {same} |"
            )
    print(
        f"\nmachine: {os.cpu_count()} CPUs ({platform.processor() or platform.machine()}), "
        f"torch {torch.__version__}, {threads} threads, CPU capability "
        f"{torch.backends.cpu.get_cpu_capability()}, native bf16: {engine_step.cpu_has_bf16()}; "
        f"load average {load0[0]:.2f} before, {load1[0]:.2f} after; "
        f"total {time.perf_counter() - t_start:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
